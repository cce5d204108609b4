# The Zenoh router the supervisor and the workers meet at. `explore` has no stand-alone router
# mode (its launcher and its supervisor embed a router only while they run), so this is Eclipse
# Zenoh's own router, zenohd, from its image, at the version of the zenoh crate in Cargo.lock.
apiVersion: v1
kind: ConfigMap
metadata:
  name: zenoh-router
  labels:
    app.kubernetes.io/name: frontier-explore
    app.kubernetes.io/component: router
data:
  router.json5: |
    {
      mode: "router",
      listen: { endpoints: ["tcp/0.0.0.0:7447"] },
      // Every process names its endpoint; pods cannot multicast to each other anyway.
      scouting: { multicast: { enabled: false } },
    }
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: zenoh-router
  labels:
    app.kubernetes.io/name: frontier-explore
    app.kubernetes.io/component: router
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: frontier-explore
      app.kubernetes.io/component: router
  template:
    metadata:
      labels:
        app.kubernetes.io/name: frontier-explore
        app.kubernetes.io/component: router
    spec:
      containers:
        - name: zenohd
          image: eclipse/zenoh:1.10.2
          imagePullPolicy: IfNotPresent
          args: ["--config", "/etc/zenoh/router.json5"]
          ports:
            - name: zenoh
              containerPort: 7447
              protocol: TCP
          readinessProbe:
            tcpSocket:
              port: zenoh
            periodSeconds: 5
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
          volumeMounts:
            - name: config
              mountPath: /etc/zenoh
              readOnly: true
      volumes:
        - name: config
          configMap:
            name: zenoh-router
---
apiVersion: v1
kind: Service
metadata:
  name: zenoh-router
  labels:
    app.kubernetes.io/name: frontier-explore
    app.kubernetes.io/component: router
spec:
  selector:
    app.kubernetes.io/name: frontier-explore
    app.kubernetes.io/component: router
  ports:
    - name: zenoh
      port: 7447
      targetPort: zenoh
      protocol: TCP
