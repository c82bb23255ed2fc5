# The merge of render-job.yaml's parts, applied once that Job is complete
# (Kubernetes has no dependency between Jobs: `kubectl wait` is the
# `afterok`). Refuses, naming them, missing or overlapping parts.
apiVersion: batch/v1
kind: Job
metadata:
  name: voltrace-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: voltrace:latest
          command: ["sh", "-c", "voltrace merge $(ls /data/parts/part-*.npz | grep -v '[.]partial[.]npz$') --out /data/render.exr"]
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: voltrace-data }
