# Settings of every process (services/settings.py reads GD_*). Secrets are not here: create
#   kubectl create secret generic garment-digitizer \
#     --from-literal=GD_API_KEYS=acme:<sha256> --from-literal=GD_METRICS_TOKEN=<token> \
#     --from-literal=GD_S3_ACCESS_KEY_ID=<id> --from-literal=GD_S3_SECRET_ACCESS_KEY=<key>
apiVersion: v1
kind: ConfigMap
metadata:
  name: garment-digitizer
  labels: {app.kubernetes.io/name: garment-digitizer}
data:
  GD_ENVIRONMENT: production
  GD_LOG_FORMAT: json
  GD_REDIS_URL: redis://valkey:6379/0
  GD_S3_BUCKET: garment-digitizer
  # An S3-compatible store of your own (SeaweedFS, Garage, AWS S3: unset for AWS).
  GD_S3_ENDPOINT_URL: http://s3:9000
  GD_WEBHOOK_ALLOW_NETWORKS: ""
