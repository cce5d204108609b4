# The supervisor of an experiment run by remote workers (worker.yaml) through the router
# (router.yaml): `explore experiment --workers 0` runs no trial itself, hands them to whichever
# workers come, retries lost ones, and writes runs/quick-workers/ (results.jsonl, trials/,
# report.md) on the shared volume. It joins the router as a Zenoh client (the configuration
# below); --resume lets a restarted pod continue where the last one stopped.
apiVersion: v1
kind: ConfigMap
metadata:
  name: explore-zenoh-client
  labels:
    app.kubernetes.io/name: frontier-explore
data:
  client.json5: |
    {
      mode: "client",
      connect: { endpoints: ["tcp/zenoh-router:7447"] },
      scouting: { multicast: { enabled: false } },
    }
---
apiVersion: batch/v1
kind: Job
metadata:
  name: explore-supervisor
  labels:
    app.kubernetes.io/name: frontier-explore
    app.kubernetes.io/component: supervisor
spec:
  backoffLimit: 3
  template:
    metadata:
      labels:
        app.kubernetes.io/name: frontier-explore
        app.kubernetes.io/component: supervisor
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
        fsGroup: 1000
      containers:
        - name: supervisor
          image: frontier-explore:0.1.0
          imagePullPolicy: IfNotPresent
          workingDir: /data
          command: ["explore"]
          args:
            - experiment
            - /opt/explore/config/experiments/quick.toml
            - --workers=0
            - --zenoh-config=/etc/explore/client.json5
            - --out=runs/quick-workers
            - --resume
            - --quiet
          resources:
            requests:
              cpu: 200m
              memory: 256Mi
          volumeMounts:
            - name: runs
              mountPath: /data
            - name: zenoh
              mountPath: /etc/explore
              readOnly: true
      volumes:
        - name: runs
          persistentVolumeClaim:
            claimName: explore-runs
        - name: zenoh
          configMap:
            name: explore-zenoh-client
