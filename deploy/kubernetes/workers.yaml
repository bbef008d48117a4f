# Digitization workers (scaled by KEDA on the digitize queue: keda.yaml), a webhooks worker
# (threads: deliveries wait on the network) and exactly one beat (webhook retries, the reaper,
# the artifact purge).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: worker
  labels: {app.kubernetes.io/name: worker}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: worker}
  template:
    metadata:
      labels: {app.kubernetes.io/name: worker}
    spec:
      securityContext: {runAsNonRoot: true, runAsUser: 10001}
      # A warm shutdown lets the running job end; a job still running after it is given its next
      # attempt by the reaper.
      terminationGracePeriodSeconds: 120
      containers:
        - name: worker
          image: garment-digitizer:latest
          command: ["celery", "-A", "workers.celery_app", "--quiet", "worker", "-Q", "digitize", "-c", "1",
                    "--without-gossip", "--without-mingle", "-l", "info"]
          envFrom:
            - configMapRef: {name: garment-digitizer}
            - secretRef: {name: garment-digitizer}
          # One pool process: about 0.2 GB idle, the worst accepted upload 0.7 GB more (make bench-memory).
          resources:
            requests: {cpu: "1", memory: 1Gi}
            limits: {memory: 1536Mi}
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: webhooks
  labels: {app.kubernetes.io/name: webhooks}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: webhooks}
  template:
    metadata:
      labels: {app.kubernetes.io/name: webhooks}
    spec:
      securityContext: {runAsNonRoot: true, runAsUser: 10001}
      containers:
        - name: webhooks
          image: garment-digitizer:latest
          command: ["celery", "-A", "workers.celery_app", "--quiet", "worker", "-Q", "webhooks", "-P", "threads",
                    "-c", "4", "--without-gossip", "--without-mingle", "-l", "info"]
          envFrom:
            - configMapRef: {name: garment-digitizer}
            - secretRef: {name: garment-digitizer}
          resources:
            requests: {cpu: 100m, memory: 256Mi}
            limits: {memory: 512Mi}
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: beat
  labels: {app.kubernetes.io/name: beat}
spec:
  replicas: 1
  strategy: {type: Recreate}  # never two beats at once
  selector:
    matchLabels: {app.kubernetes.io/name: beat}
  template:
    metadata:
      labels: {app.kubernetes.io/name: beat}
    spec:
      securityContext: {runAsNonRoot: true, runAsUser: 10001}
      containers:
        - name: beat
          image: garment-digitizer:latest
          command: ["celery", "-A", "workers.celery_app", "--quiet", "beat", "-s", "/tmp/beat/schedule", "-l", "info"]
          envFrom:
            - configMapRef: {name: garment-digitizer}
            - secretRef: {name: garment-digitizer}
          volumeMounts: [{name: schedule, mountPath: /tmp/beat}]
          resources:
            requests: {cpu: 50m, memory: 128Mi}
            limits: {memory: 256Mi}
      volumes: [{name: schedule, emptyDir: {}}]
