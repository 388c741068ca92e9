# Scales rotation-service on CPU: every request is pure computation and the pods share nothing,
# so CPU is the signal and more pods is the remedy.
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: rotation-service
  labels:
    app.kubernetes.io/name: rotation-service
    app.kubernetes.io/component: api
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: rotation-service
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          # Of the container's CPU request (500m).
          averageUtilization: 70
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 0
      policies:
        - type: Percent
          value: 100
          periodSeconds: 30
    scaleDown:
      # Avoid flapping after bursts of large batches.
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
