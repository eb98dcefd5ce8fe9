# reachplan on Kubernetes: the base (deploy/kubernetes renders it as it is); see
# docs/deploy.md. An overlay (overlays/example) sets the image, the namespace and the keys.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/name: reachplan
      app.kubernetes.io/part-of: reachplan
    includeSelectors: true
resources:
  - configmap.yaml
  - pvc.yaml
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
