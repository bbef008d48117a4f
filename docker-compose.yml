# Production: Valkey (job store and broker), the gateway, the workers (scalable:
# `docker compose up -d --scale worker=4`), one beat (webhook retries, the reaper, artifact
# purge), and SeaweedFS's S3 server, which holds the artifacts (inputs and outputs, one key
# prefix per job). `.env.example` lists the settings; copy it to `.env`.
#
#   docker compose up -d --build      with, in .env or the environment:
#   GD_API_KEYS=acme:<sha256 of the key>[,...]   (python -m services.gateway.apikeys hash TOKEN;
#                 an entry ending in ":admin" lists every tenant and opens the dashboard)
#   GD_S3_ACCESS_KEY_ID=...  GD_S3_SECRET_ACCESS_KEY=...  (the service's S3 identity)
#   GD_S3_BUCKET=garment-digitizer                        (optional)
#
# `s3-init` runs once the S3 server is healthy: it creates the bucket, and the gateway and the
# workers start after it; the server knows one identity, the service's, limited to that bucket. No container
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
    GD_METRICS_TOKEN: ${GD_METRICS_TOKEN:?set GD_METRICS_TOKEN (the bearer token for GET /metrics)}
    GD_WEBHOOK_ALLOW_NETWORKS: ${GD_WEBHOOK_ALLOW_NETWORKS:-}
    GD_S3_ENDPOINT_URL: http://s3:9000
    GD_S3_BUCKET: ${GD_S3_BUCKET:-garment-digitizer}
    GD_S3_ACCESS_KEY_ID: ${GD_S3_ACCESS_KEY_ID:?set GD_S3_ACCESS_KEY_ID (the service's S3 identity)}
    GD_S3_SECRET_ACCESS_KEY: ${GD_S3_SECRET_ACCESS_KEY:?set GD_S3_SECRET_ACCESS_KEY (8 characters at least)}
  depends_on:
    valkey:
      condition: service_healthy
    s3-init:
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
              "--workers", "2", "--http", "services.gateway.protocol:ProblemHttpToolsProtocol"]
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

  s3:
    # SeaweedFS (Apache-2.0, actively released) serves the S3 API: MinIO's images left Docker
    # Hub in September 2026 and its community edition is archived. One identity only, the
    # service's, allowed to read, write and list its own bucket (no administrator key exists).
    image: chrislusf/seaweedfs:4.47
    environment:
      GD_S3_BUCKET: ${GD_S3_BUCKET:-garment-digitizer}
      GD_S3_ACCESS_KEY_ID: ${GD_S3_ACCESS_KEY_ID:?set GD_S3_ACCESS_KEY_ID}
      GD_S3_SECRET_ACCESS_KEY: ${GD_S3_SECRET_ACCESS_KEY:?set GD_S3_SECRET_ACCESS_KEY}
    entrypoint: ["/bin/sh", "-ec"]
    command:
      - |
        mkdir -p /data/config
        cat > /data/config/s3.json <<EOF
        {"identities": [{"name": "garment-digitizer",
          "credentials": [{"accessKey": "$$GD_S3_ACCESS_KEY_ID", "secretKey": "$$GD_S3_SECRET_ACCESS_KEY"}],
          "actions": ["Read:$$GD_S3_BUCKET", "Write:$$GD_S3_BUCKET", "List:$$GD_S3_BUCKET"]}]}
        EOF
        exec weed server -dir=/data -s3 -s3.port=9000 -s3.config=/data/config/s3.json -master.volumeSizeLimitMB=1024
    ports: ["127.0.0.1:9000:9000"]
    volumes:
      - s3-data:/data
    restart: unless-stopped
    healthcheck:
      test: ["CMD-SHELL", "wget -q -O /dev/null http://127.0.0.1:9333/cluster/healthz && wget -q -O /dev/null http://127.0.0.1:9000/healthz"]
      interval: 10s
      timeout: 5s
      retries: 6
      start_period: 20s

  s3-init:
    # The bucket, created through the cluster's shell (no S3 credentials needed). Idempotent:
    # every `up` runs it again.
    image: chrislusf/seaweedfs:4.47
    depends_on:
      s3:
        condition: service_healthy
    environment:
      GD_S3_BUCKET: ${GD_S3_BUCKET:-garment-digitizer}
    entrypoint: ["/bin/sh", "-ec"]
    command:
      - |
        if echo "s3.bucket.list" | weed shell -master=s3:9333 | grep -qx "  $$GD_S3_BUCKET"; then exit 0; fi
        echo "s3.bucket.create -name $$GD_S3_BUCKET" | weed shell -master=s3:9333
    restart: "no"

volumes:
  valkey-data:
  beat:
  s3-data:
