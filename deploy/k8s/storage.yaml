# The shared volume every trial writes to (runs/<experiment>/trials/<index>/, results.jsonl,
# report.md). ReadWriteMany, so that trial pods on different nodes can mount it at once; with a
# single-node cluster or a storage class without RWX, ReadWriteOnce works when every pod lands
# on the same node.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: explore-runs
  labels:
    app.kubernetes.io/name: frontier-explore
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 10Gi
