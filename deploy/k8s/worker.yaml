# Workers that pull trials from the supervisor (supervisor-job.yaml) through the router: each
# pod runs `explore worker` with one slot per requested CPU, sends every result and its files
# back to the supervisor, and keeps only scratch files itself. A worker exits when the
# experiment is done (the Deployment then starts a new one, which waits --patience-s for the
# next supervisor); scale it to 0 when there is none: kubectl scale deployment/explore-worker
# --replicas=0. Workers may come and go at any time: the supervisor hands a lost trial out again.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: explore-worker
  labels:
    app.kubernetes.io/name: frontier-explore
    app.kubernetes.io/component: worker
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: frontier-explore
      app.kubernetes.io/component: worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: frontier-explore
        app.kubernetes.io/component: worker
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
      containers:
        - name: worker
          image: frontier-explore:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["explore"]
          args:
            - worker
            - --connect=tcp/zenoh-router:7447
            - --slots=1
            - --out=/scratch
            - --id=$(POD_NAME)
            - --patience-s=600
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              memory: 2Gi
          volumeMounts:
            - name: scratch
              mountPath: /scratch
      volumes:
        - name: scratch
          emptyDir: {}
