# Voluntary disruptions (node drains, cluster upgrades) take down at most one pod at a time.
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: rotation-service
  labels:
    app.kubernetes.io/name: rotation-service
    app.kubernetes.io/component: api
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: rotation-service
