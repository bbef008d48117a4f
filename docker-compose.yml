# Production: Valkey (job store and broker), the gateway, the workers (scalable:
# `docker compose up -d --scale worker=4`), one beat (webhook retries, artifact purge), and
# MinIO, which holds the artifacts (inputs and outputs, one key prefix per job).
#
#   docker compose up -d --build      with, in .env or the environment:
#   GD_API_KEYS=acme:<sha256 of the key>[,...]   (python -m services.gateway.apikeys hash TOKEN;
#                 an entry ending in ":admin" lists every tenant and opens the dashboard)
#   MINIO_ROOT_USER=...  MINIO_ROOT_PASSWORD=...          (MinIO's administrator: minio-init only)
#   GD_S3_ACCESS_KEY_ID=...  GD_S3_SECRET_ACCESS_KEY=...  (the service's own MinIO user)
#   GD_S3_BUCKET=garment-digitizer                        (optional)
#
# `minio-init` runs once MinIO is healthy: it creates the bucket and the service's user with a
# policy limited to that bucket, and the gateway and the workers start after it. No container
# shares a volume with another but for beat's schedule, so workers may run on other hosts.
# Development needs only `docker compose up valkey` (127.0.0.1:6379) or `make run` (artifacts
# in a local folder, GD_STORAGE_DIR).

x-service: &service
  build: .
  image: garment-digitizer:latest
  restart: unless-stopped
  environment: &environment
    GD_ENVIRONMENT: production
    GD_LOG_FORMAT: json
    GD_REDIS_URL: redis://valkey:6379/0
    GD_API_KEYS: ${GD_API_KEYS:?set GD_API_KEYS to tenant:sha256[:admin] entries, comma separated}
    GD_WEBHOOK_ALLOW_NETWORKS: ${GD_WEBHOOK_ALLOW_NETWORKS:-}
    GD_S3_ENDPOINT_URL: http://minio:9000
    GD_S3_BUCKET: ${GD_S3_BUCKET:-garment-digitizer}
    GD_S3_ACCESS_KEY_ID: ${GD_S3_ACCESS_KEY_ID:?set GD_S3_ACCESS_KEY_ID (the service's MinIO user)}
    GD_S3_SECRET_ACCESS_KEY: ${GD_S3_SECRET_ACCESS_KEY:?set GD_S3_SECRET_ACCESS_KEY (8 characters at least)}
  depends_on:
    valkey:
      condition: service_healthy
    minio-init:
      condition: service_completed_successfully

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
      # /readyz: the job store answers and the bucket takes writes (a probe object).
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

  minio-init:
    # The bucket, and the service's user with a policy limited to it (the gateway and the
    # workers never hold the root credentials). Idempotent: every `up` runs it again.
    image: minio/mc:latest
    depends_on:
      minio:
        condition: service_healthy
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD}
      GD_S3_BUCKET: ${GD_S3_BUCKET:-garment-digitizer}
      GD_S3_ACCESS_KEY_ID: ${GD_S3_ACCESS_KEY_ID:?set GD_S3_ACCESS_KEY_ID}
      GD_S3_SECRET_ACCESS_KEY: ${GD_S3_SECRET_ACCESS_KEY:?set GD_S3_SECRET_ACCESS_KEY}
    entrypoint: ["/bin/sh", "-ec"]
    command:
      - |
        mc alias set local http://minio:9000 "$$MINIO_ROOT_USER" "$$MINIO_ROOT_PASSWORD"
        mc mb --ignore-existing "local/$$GD_S3_BUCKET"
        cat > /tmp/policy.json <<EOF
        {"Version": "2012-10-17", "Statement": [
          {"Effect": "Allow", "Action": ["s3:ListBucket"], "Resource": ["arn:aws:s3:::$$GD_S3_BUCKET"]},
          {"Effect": "Allow", "Action": ["s3:GetObject", "s3:PutObject", "s3:DeleteObject"],
           "Resource": ["arn:aws:s3:::$$GD_S3_BUCKET/*"]}]}
        EOF
        mc admin policy create local garment-digitizer /tmp/policy.json
        mc admin user add local "$$GD_S3_ACCESS_KEY_ID" "$$GD_S3_SECRET_ACCESS_KEY"
        mc admin policy attach local garment-digitizer --user "$$GD_S3_ACCESS_KEY_ID" \
          || mc admin user info local "$$GD_S3_ACCESS_KEY_ID" | grep -q garment-digitizer
    restart: "no"

volumes:
  valkey-data:
  beat:
  minio-data:
