# In-cluster address of rotation-service: http://rotation-service/ (port 80 -> container 8080).
---
apiVersion: v1
kind: Service
metadata:
  name: rotation-service
  labels:
    app.kubernetes.io/name: rotation-service
    app.kubernetes.io/component: api
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: rotation-service
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
