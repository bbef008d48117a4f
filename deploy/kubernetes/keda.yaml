# The digitize workers follow the queue: KEDA's Redis list scaler reads the length of each
# Celery list of the digitize queue on the broker (kombu keeps each priority step in a list of
# its own): "digitize" (the bare name: single jobs, priority 0), "digitize\x06\x163" (a tenant's
# single jobs past its fair share), "digitize\x06\x166" and "digitize\x06\x169" (batch jobs).
# One worker per 4 waiting jobs of the longest list, up to 20, none when all have been empty
# for 5 minutes.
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
    - type: redis
      metadata:
        address: valkey:6379
        listName: "digitize\x06\x166"
        listLength: "4"
        databaseIndex: "0"
    - type: redis
      metadata:
        address: valkey:6379
        listName: "digitize\x06\x163"
        listLength: "4"
        databaseIndex: "0"
    - type: redis
      metadata:
        address: valkey:6379
        listName: "digitize\x06\x169"
        listLength: "4"
        databaseIndex: "0"
