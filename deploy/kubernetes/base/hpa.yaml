# Planning is CPU-bound: scale on CPU. Each replica's workers use up to its CPU request.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: reachplan
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: reachplan
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
