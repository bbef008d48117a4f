"""Celery workers (digitization and webhook queues); built with the service issue."""
