# `kubectl kustomize deploy/kubernetes`: the base as it is (docs/deploy.md). A cluster deploys
# an overlay of it, such as overlays/example.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - base
