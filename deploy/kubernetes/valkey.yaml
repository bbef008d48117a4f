# Job records, idempotency keys and queued tasks: an append-only file on a volume, never evicted.
apiVersion: v1
kind: Service
metadata:
  name: valkey
  labels: {app.kubernetes.io/name: valkey}
spec:
  selector: {app.kubernetes.io/name: valkey}
  ports: [{name: redis, port: 6379, targetPort: 6379}]
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: valkey
  labels: {app.kubernetes.io/name: valkey}
spec:
  serviceName: valkey
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: valkey}
  template:
    metadata:
      labels: {app.kubernetes.io/name: valkey}
    spec:
      containers:
        - name: valkey
          image: valkey/valkey:8
          args: ["valkey-server", "--appendonly", "yes", "--maxmemory-policy", "noeviction"]
          ports: [{containerPort: 6379, name: redis}]
          readinessProbe:
            exec: {command: ["valkey-cli", "ping"]}
            periodSeconds: 5
          resources:
            requests: {cpu: 100m, memory: 256Mi}
            limits: {memory: 1Gi}
          volumeMounts: [{name: data, mountPath: /data}]
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests: {storage: 5Gi}
