# A study on Kubernetes, as four Jobs applied one after the other, each once
# the one before is complete (the order of docs/CLUSTER.md):
#
#   kubectl apply -f study-jobs.yaml -l step=reference-parts
#   kubectl wait --for=condition=complete --timeout=24h job/voltrace-study-reference
#   kubectl apply -f study-jobs.yaml -l step=reference-merge
#   kubectl wait --for=condition=complete --timeout=1h job/voltrace-study-reference-merge
#   kubectl apply -f study-jobs.yaml -l step=rows
#   kubectl wait --for=condition=complete --timeout=24h job/voltrace-study-rows
#   kubectl apply -f study-jobs.yaml -l step=collect
#
# Indexed Jobs give only JOB_COMPLETION_INDEX: `--shard auto/N` with N =
# completions. Every pod writes only its own files into /data/out, so a
# retried index (backoffLimitPerIndex) redoes only its own renders.
apiVersion: batch/v1
kind: Job
metadata:
  name: voltrace-study-reference
  labels: { step: reference-parts }
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: reference
          image: voltrace:latest
          command: ["voltrace", "study", "/data/study.toml", "--out", "/data/out", "--quiet",
                    "--reference", "--shard", "auto/8", "--threads", "4"]
          resources: { requests: { cpu: "4" }, limits: { cpu: "4" } }
          volumeMounts: [{ name: data, mountPath: /data }]
      volumes: [{ name: data, persistentVolumeClaim: { claimName: voltrace-data } }]
---
apiVersion: batch/v1
kind: Job
metadata:
  name: voltrace-study-reference-merge
  labels: { step: reference-merge }
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: voltrace:latest
          # A time ladder's pilots are measured here: as many threads (and
          # cpus) as each rows pod, or every point's spp is off by the ratio
          # (hostile round 20 F07; the rows tasks warn about a mismatch).
          command: ["voltrace", "study", "/data/study.toml", "--out", "/data/out", "--quiet",
                    "--reference", "--merge", "--threads", "1"]
          resources: { requests: { cpu: "1" }, limits: { cpu: "1" } }
          volumeMounts: [{ name: data, mountPath: /data }]
      volumes: [{ name: data, persistentVolumeClaim: { claimName: voltrace-data } }]
---
apiVersion: batch/v1
kind: Job
metadata:
  name: voltrace-study-rows
  labels: { step: rows }
spec:
  completionMode: Indexed
  completions: 32
  parallelism: 16
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: rows
          image: voltrace:latest
          command: ["voltrace", "study", "/data/study.toml", "--out", "/data/out", "--quiet",
                    "--shard", "auto/32", "--threads", "1"]
          resources: { requests: { cpu: "1" }, limits: { cpu: "1" } }
          volumeMounts: [{ name: data, mountPath: /data }]
      volumes: [{ name: data, persistentVolumeClaim: { claimName: voltrace-data } }]
---
apiVersion: batch/v1
kind: Job
metadata:
  name: voltrace-study-collect
  labels: { step: collect }
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: collect
          image: voltrace:latest
          command: ["voltrace", "study", "/data/study.toml", "--out", "/data/out", "--quiet",
                    "--collect"]
          volumeMounts: [{ name: data, mountPath: /data }]
      volumes: [{ name: data, persistentVolumeClaim: { claimName: voltrace-data } }]
