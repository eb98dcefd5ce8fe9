# The robot store every replica shares (REACHPLAN_DATA_DIR): uploads are content-addressed and
# written by atomic renames, so replicas may read and write it at once. It needs a storage
# class that mounts ReadWriteMany (NFS, CephFS, a cloud file share).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: reachplan-robots
spec:
  accessModes:
    - ReadWriteMany
  resources:
    requests:
      storage: 4Gi
