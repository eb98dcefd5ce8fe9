# An example overlay: its own namespace, the image from a registry, three replicas at least, and
# the API keys as a Secret made from a file (one key a line: replace the sample key).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: robotics
resources:
  - namespace.yaml
  - ../../base
images:
  - name: reachplan
    newName: registry.example.com/robotics/reachplan
    newTag: 0.1.0
secretGenerator:
  - name: reachplan-api-keys
    files:
      - api-keys=api-keys.txt
    options:
      disableNameSuffixHash: true
patches:
  - target:
      kind: HorizontalPodAutoscaler
      name: reachplan
    patch: |-
      - op: replace
        path: /spec/minReplicas
        value: 3
