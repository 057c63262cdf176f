# posebench as a Kubernetes Indexed Job: one shard per completion index, outputs on a shared volume.
#
#   kubectl apply -f deploy/k8s-indexed-job.yaml
#   # when the job has completed:
#   posebench merge /runs/zs20/shard-* --out /runs/zs20/merged
#
# The image needs the posebench binary, the repository's suites/ and the shared asset pack, and Mesa's
# CPU drivers (mesa-vulkan-drivers) or a GPU. `--resume` makes a retried pod keep finished scenes.
apiVersion: batch/v1
kind: Job
metadata:
  name: posebench-zero-shot-20
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: posebench
          image: posebench:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              posebench run suites/zero-shot-20.toml --predictor geometric
              --shard ${JOB_COMPLETION_INDEX}/4 --resume --out /runs/zs20/shard-${JOB_COMPLETION_INDEX}
          env:
            - name: XDG_RUNTIME_DIR
              value: /tmp
          resources:
            requests: { cpu: "4", memory: 8Gi }
          volumeMounts:
            - { name: runs, mountPath: /runs }
      volumes:
        - name: runs
          persistentVolumeClaim:
            claimName: posebench-runs
