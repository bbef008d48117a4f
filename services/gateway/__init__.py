"""The HTTP gateway (FastAPI): Job API v1, health checks. Never imports the pipeline."""
