# The experiment's trials as an Indexed Job: pod i runs `explore trial` for trial i, which reads
# its index from $JOB_COMPLETION_INDEX (set by the Job controller) and, without --out, writes
# runs/<experiment>/trials/<i>/ under its working directory, the shared volume. `completions`
# must be the number of trials: `explore experiment FILE --list | wc -l` (6 for quick.toml).
# A failed trial is retried up to backoffLimitPerIndex times on its own, without touching the
# other indices. Then run report-job.yaml.
apiVersion: batch/v1
kind: Job
metadata:
  name: explore-trials
  labels:
    app.kubernetes.io/name: frontier-explore
    app.kubernetes.io/component: trials
spec:
  completionMode: Indexed
  completions: 6
  parallelism: 6
  backoffLimitPerIndex: 2
  # Give up on the whole Job only when more than half of the trials failed for good.
  maxFailedIndexes: 3
  template:
    metadata:
      labels:
        app.kubernetes.io/name: frontier-explore
        app.kubernetes.io/component: trials
    spec:
      # backoffLimitPerIndex requires Never: a failed pod is replaced by a new one.
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
        fsGroup: 1000
      containers:
        - name: trial
          image: frontier-explore:0.1.0
          imagePullPolicy: IfNotPresent
          workingDir: /data
          command: ["explore"]
          args: ["trial", "--experiment", "/opt/explore/config/experiments/quick.toml"]
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              memory: 2Gi
          volumeMounts:
            - name: runs
              mountPath: /data
      volumes:
        - name: runs
          persistentVolumeClaim:
            claimName: explore-runs
