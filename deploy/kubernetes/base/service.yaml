apiVersion: v1
kind: Service
metadata:
  name: reachplan
spec:
  selector:
    app.kubernetes.io/component: planner
  ports:
    - name: http
      port: 80
      targetPort: http
