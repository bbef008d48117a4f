"""Shared service state: job records and idempotency keys in Redis, artifact storage."""
