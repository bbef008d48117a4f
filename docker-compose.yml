# Production: Valkey (job store and broker), the gateway, the workers (scalable:
# `docker compose up -d --scale worker=4`), one beat (webhook retries, artifact purge), MinIO.
#
#   docker compose up -d --build      with, in .env or the environment:
#   GD_API_KEYS=acme:<sha256 of the key>[,...]   (python -m services.gateway.apikeys hash TOKEN;
#                 an entry ending in ":admin" lists every tenant and opens the dashboard)
#   MINIO_ROOT_USER=...  MINIO_ROOT_PASSWORD=...
#
# Artifacts live on the shared volume `artifacts`, mounted by the gateway and the workers, so
# every container must run on one host for now. The S3-compatible artifact store (on the
# `minio` service, which runs already but holds nothing yet) is the next step; the
# ArtifactStore interface is ready for it.
# Development needs only `docker compose up valkey` (127.0.0.1:6379) or `make run`.

x-service: &service
  build: .
  image: garment-digitizer:latest
  restart: unless-stopped
  environment: &environment
    GD_ENVIRONMENT: production
    GD_LOG_FORMAT: json
    GD_REDIS_URL: redis://valkey:6379/0
    GD_STORAGE_DIR: /var/lib/garment-digitizer/artifacts
    GD_API_KEYS: ${GD_API_KEYS:?set GD_API_KEYS to tenant:sha256[:admin] entries, comma separated}
    GD_WEBHOOK_ALLOW_NETWORKS: ${GD_WEBHOOK_ALLOW_NETWORKS:-}
  volumes:
    - artifacts:/var/lib/garment-digitizer/artifacts
  depends_on:
    valkey:
      condition: service_healthy

services:
  valkey:
    image: valkey/valkey:8
    # Job records, idempotency keys and queued tasks must never be evicted; AOF keeps them
    # across restarts.
    command: ["valkey-server", "--appendonly", "yes", "--maxmemory-policy", "noeviction"]
    ports: ["127.0.0.1:6379:6379"]
    volumes:
      - valkey-data:/data
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "valkey-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 5

  gateway:
    <<: *service
    command: ["uvicorn", "--factory", "services.gateway.app:create_app", "--host", "0.0.0.0", "--port", "8000",
              "--workers", "2"]
    ports: ["8000:8000"]
    healthcheck:
      # /readyz: the job store answers and the artifact volume takes writes.
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s

  worker:
    <<: *service
    # Both queues; each container runs two pool processes, each loading the networks once.
    # --quiet: no start-up banner, so that the output is JSON lines only.
    command: ["celery", "-A", "workers.celery_app", "--quiet", "worker", "-Q", "digitize,webhooks", "-c", "2",
              "-n", "worker@%h", "--without-gossip", "--without-mingle", "-l", "info"]
    # A warm shutdown lets running jobs end; a job still running after this is requeued by the
    # broker's visibility timeout (GD_VISIBILITY_TIMEOUT_S) and counted as an attempt.
    stop_grace_period: 2m
    healthcheck:
      # The worker answers a remote-control ping addressed to its own node name.
      test: ["CMD-SHELL", "celery -A workers.celery_app inspect ping -d worker@$$HOSTNAME --timeout 5 | grep -q pong"]
      interval: 30s
      timeout: 15s
      retries: 3
      start_period: 60s

  beat:
    <<: *service
    # Exactly one: it queues due webhook retries (webhooks.scan) and the artifact purge.
    command: ["celery", "-A", "workers.celery_app", "--quiet", "beat", "-s", "/var/lib/garment-digitizer/beat/schedule",
              "-l", "info"]
    volumes:
      - beat:/var/lib/garment-digitizer/beat
    healthcheck:
      # Beat writes its schedule file at least every 3 minutes (Celery's beat_sync_every)
      # while it sends tasks, and it sends webhooks.scan every 15 s.
      test: ["CMD-SHELL", "find /var/lib/garment-digitizer/beat -name 'schedule*' -mmin -5 | grep -q ."]
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 30s

  minio:
    image: minio/minio:latest
    command: ["server", "/data", "--console-address", ":9001"]
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD}
    ports: ["127.0.0.1:9000:9000", "127.0.0.1:9001:9001"]
    volumes:
      - minio-data:/data
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 10s
      timeout: 5s
      retries: 5

volumes:
  valkey-data:
  artifacts:
  beat:
  minio-data:
