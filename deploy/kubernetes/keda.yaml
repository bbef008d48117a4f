# The digitize workers follow the queue: KEDA's Redis list scaler reads the length of the
# Celery list "digitize" (kombu's bare queue name) on the broker; one worker per 4 waiting jobs,
# up to 20, none when the queue has been empty for 5 minutes.
apiVersion: keda.sh/v1alpha1
kind: ScaledObject
metadata:
  name: worker
  labels: {app.kubernetes.io/name: worker}
spec:
  scaleTargetRef:
    name: worker
  minReplicaCount: 0
  maxReplicaCount: 20
  cooldownPeriod: 300
  triggers:
    - type: redis
      metadata:
        address: valkey:6379
        listName: digitize
        listLength: "4"
        databaseIndex: "0"
