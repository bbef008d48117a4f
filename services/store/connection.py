"""The Redis client of the job store."""

import redis

from services.settings import Settings


def redis_client(settings: Settings) -> redis.Redis:
    """A client with a connection pool (redis-py re-creates the pool after a fork)."""
    return redis.Redis.from_url(settings.redis_url, socket_timeout=5, socket_connect_timeout=5,
                                health_check_interval=30)
