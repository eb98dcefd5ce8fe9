# The service's settings (service/settings.py). The Deployment's resources are sized from
# REACHPLAN_WORKERS and REACHPLAN_WORKER_MEMORY_MB: change them together.
apiVersion: v1
kind: ConfigMap
metadata:
  name: reachplan-settings
data:
  REACHPLAN_WORKERS: "2"
  REACHPLAN_WORKER_MEMORY_MB: "2048"
  REACHPLAN_QUEUE_SIZE: "16"
  REACHPLAN_JOB_TIMEOUT_S: "60"
  REACHPLAN_MAX_STORED_ROBOTS: "200"
  REACHPLAN_MAX_STORED_MB: "2048"
  REACHPLAN_LOG_LEVEL: "info"
