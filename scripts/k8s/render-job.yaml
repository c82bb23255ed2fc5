# A render spread over a Kubernetes Indexed Job: pod I of 8 renders its
# share of the sample range as /data/parts/part-I.npz. Pods only get
# JOB_COMPLETION_INDEX, so the count is given: `--shard auto/8`, with 8 =
# completions (change both together). Then, when the Job is complete:
#
#   kubectl apply -f render-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/voltrace-render
#   kubectl apply -f merge-job.yaml
#
# A part is reproducible bytes: a failed index is retried by Kubernetes
# (backoffLimitPerIndex) and writes the same file; with --resume auto a
# retried pod continues its part-I.partial.npz (written on SIGTERM, e.g. an
# eviction, and every 600 s) and a finished part is left as it is. The image and the
# volume are placeholders: an image with `voltrace` on the PATH and the
# scene under /data, and a ReadWriteMany claim shared by every pod.
apiVersion: batch/v1
kind: Job
metadata:
  name: voltrace-render
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2     # Kubernetes >= 1.29; older: backoffLimit
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: render
          image: voltrace:latest
          command: ["voltrace", "render", "/data/scene.toml", "--spp", "4096",
                    "--shard", "auto/8", "--resume", "auto", "--checkpoint-every", "600",
                    "--threads", "4", "--progress", "none",
                    "--out", "/data/parts/part-$(JOB_COMPLETION_INDEX).npz"]
          resources:
            requests: { cpu: "4" }
            limits: { cpu: "4" }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: voltrace-data }
