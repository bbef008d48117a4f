# The digitize workers follow the queue: KEDA's Redis list scaler reads the length of the
# Celery lists of the digitize queue on the broker: "digitize" (kombu's bare name, single jobs at
# priority 0) and "digitize\x06\x166" (batch jobs, priority 6; kombu keeps each priority step in
# a list of its own). One worker per 4 waiting jobs of the longer list, up to 20, none when both
# have been empty for 5 minutes.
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
