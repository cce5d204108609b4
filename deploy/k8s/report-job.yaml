# The report step, once explore-trials has finished
# (kubectl wait --for=condition=complete job/explore-trials): merges
# runs/quick/trials/*/result.json into runs/quick/results.jsonl and writes report.md and
# figures/ on the shared volume, then lists the trials still without a valid result (none, when
# the Job completed; otherwise resubmit those indices, see deploy/README.md).
apiVersion: batch/v1
kind: Job
metadata:
  name: explore-report
  labels:
    app.kubernetes.io/name: frontier-explore
    app.kubernetes.io/component: report
spec:
  backoffLimit: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: frontier-explore
        app.kubernetes.io/component: report
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
        fsGroup: 1000
      initContainers:
        - name: report
          image: frontier-explore:0.1.0
          imagePullPolicy: IfNotPresent
          workingDir: /data
          command: ["explore"]
          args: ["report", "runs/quick"]
          volumeMounts:
            - name: runs
              mountPath: /data
      containers:
        - name: missing
          image: frontier-explore:0.1.0
          imagePullPolicy: IfNotPresent
          workingDir: /data
          command: ["explore"]
          args: ["experiment", "/opt/explore/config/experiments/quick.toml", "--missing", "--out", "runs/quick"]
          volumeMounts:
            - name: runs
              mountPath: /data
      volumes:
        - name: runs
          persistentVolumeClaim:
            claimName: explore-runs
