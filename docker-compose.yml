# Production services are added with the service issue (gateway, worker, beat, MinIO).
# For now: the job store / broker used in development.
services:
  valkey:
    image: valkey/valkey:8
    ports: ["127.0.0.1:6379:6379"]
    healthcheck:
      test: ["CMD", "valkey-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 5
