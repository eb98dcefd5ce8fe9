"""The Kubernetes manifests (deploy/kubernetes): every object validates offline against the
Kubernetes API's schemas, kustomize renders the base and the example overlay (where kubectl is
installed: Debian's package), and the Deployment matches the service it runs: probes on its
health routes, resources sized from its own settings, a read-only root filesystem with every
path it writes mounted, time for running jobs to finish, and the keys from a Secret."""

from __future__ import annotations

import copy
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml

from service.settings import Settings
from tests.service.server import REPO

kubernetes_validate = pytest.importorskip("kubernetes_validate")

DEPLOY = REPO / "deploy" / "kubernetes"
#: The oldest Kubernetes release the manifests are for (the preStop sleep action needs 1.30).
KUBERNETES = "1.30.0"


def documents(text: str) -> list[dict[str, Any]]:
    return [d for d in yaml.safe_load_all(text) if d]


def base_objects() -> list[dict[str, Any]]:
    """The base's objects from its files, as kustomize lists them."""
    listed = yaml.safe_load((DEPLOY / "base" / "kustomization.yaml").read_text())["resources"]
    return [d for name in listed for d in documents((DEPLOY / "base" / name).read_text())]


def by_kind(objects: list[dict[str, Any]], kind: str) -> dict[str, Any]:
    found = [o for o in objects if o["kind"] == kind]
    assert len(found) == 1, kind
    return found[0]


def kustomize(path: Path) -> list[dict[str, Any]]:
    kubectl = shutil.which("kubectl")
    if kubectl is None:
        pytest.skip("kubectl is not installed (Debian package kubectl)")
    done = subprocess.run([kubectl, "kustomize", str(path)], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    return documents(done.stdout)


def validate(objects: list[dict[str, Any]]) -> None:
    for obj in objects:
        kubernetes_validate.validate(obj, KUBERNETES, strict=True)


def test_every_base_object_validates_and_a_broken_one_does_not() -> None:
    objects = base_objects()
    assert {o["kind"] for o in objects} == {"ConfigMap", "PersistentVolumeClaim", "Deployment",
                                            "Service", "HorizontalPodAutoscaler",
                                            "PodDisruptionBudget"}
    validate(objects)
    broken = copy.deepcopy(by_kind(objects, "Deployment"))
    broken["spec"]["replicas"] = "two"
    with pytest.raises(kubernetes_validate.ValidationError):
        kubernetes_validate.validate(broken, KUBERNETES, strict=True)
    unknown = copy.deepcopy(by_kind(objects, "Service"))
    unknown["spec"]["colour"] = "red"
    with pytest.raises(kubernetes_validate.ValidationError):
        kubernetes_validate.validate(unknown, KUBERNETES, strict=True)


@pytest.mark.parametrize("path", [DEPLOY, DEPLOY / "overlays" / "example"])
def test_kustomize_renders_objects_that_validate(path: Path) -> None:
    objects = kustomize(path)
    validate(objects)
    kinds = {o["kind"] for o in objects}
    assert {"Deployment", "Service", "HorizontalPodAutoscaler", "PodDisruptionBudget",
            "PersistentVolumeClaim", "ConfigMap"} <= kinds
    if path.name == "example":
        assert "Secret" in kinds and "Namespace" in kinds
        assert {o["metadata"].get("namespace") for o in objects
                if o["kind"] != "Namespace"} == {"robotics"}
        secret = by_kind(objects, "Secret")
        deployment = by_kind(objects, "Deployment")
        volumes = {v["name"]: v for v in deployment["spec"]["template"]["spec"]["volumes"]}
        assert volumes["api-keys"]["secret"]["secretName"] == secret["metadata"]["name"]


def quantity_mib(value: str) -> float:
    number, unit = re.fullmatch(r"([0-9.]+)([A-Za-z]*)", str(value)).groups()
    return float(number) * {"": 1 / 2**20, "Mi": 1, "Gi": 1024, "M": 1e6 / 2**20,
                            "G": 1e9 / 2**20}[unit]


def cpus(value: str) -> float:
    value = str(value)
    return float(value[:-1]) / 1000 if value.endswith("m") else float(value)


def test_the_deployment_fits_the_service_it_runs() -> None:
    objects = base_objects()
    settings_data = by_kind(objects, "ConfigMap")["data"]
    deployment = by_kind(objects, "Deployment")
    pod = deployment["spec"]["template"]["spec"]
    container = next(c for c in pod["containers"] if c["name"] == "reachplan")
    env = {e["name"]: e["value"] for e in container["env"]}
    # The ConfigMap's settings and the container's own are settings the service accepts.
    settings = Settings.from_env(settings_data | {k: v for k, v in env.items()
                                                  if k != "REACHPLAN_API_KEYS_FILE"})
    # Probes on the health routes the service answers.
    assert container["readinessProbe"]["httpGet"]["path"] == "/readyz"
    assert container["livenessProbe"]["httpGet"]["path"] == "/healthz"
    port = container["ports"][0]
    assert port["containerPort"] == settings.port
    # Resources from REACHPLAN_WORKERS x REACHPLAN_WORKER_MEMORY_MB: a CPU a worker, and
    # memory for every worker's address-space limit plus the server process.
    resources = container["resources"]
    assert cpus(resources["requests"]["cpu"]) == settings.workers
    assert quantity_mib(resources["limits"]["memory"]) >= (
        settings.workers * settings.worker_memory_mb + 256)
    assert quantity_mib(resources["requests"]["memory"]) <= quantity_mib(
        resources["limits"]["memory"])
    # Unprivileged, read-only root; every path the service writes is a mounted volume.
    assert pod["securityContext"]["runAsNonRoot"] is True
    assert pod["securityContext"]["runAsUser"] == 10001  # the Dockerfile's USER
    security = container["securityContext"]
    assert security["readOnlyRootFilesystem"] is True
    assert security["allowPrivilegeEscalation"] is False
    assert security["capabilities"]["drop"] == ["ALL"]
    mounts = {m["mountPath"]: m["name"] for m in container["volumeMounts"]}
    for writable in (env["REACHPLAN_DATA_DIR"], "/tmp", env["NUMBA_CACHE_DIR"]):
        assert writable in mounts, writable
    volumes = {v["name"]: v for v in pod["volumes"]}
    claim = volumes[mounts[env["REACHPLAN_DATA_DIR"]]]["persistentVolumeClaim"]["claimName"]
    pvc = by_kind(objects, "PersistentVolumeClaim")
    assert claim == pvc["metadata"]["name"] and pvc["spec"]["accessModes"] == ["ReadWriteMany"]
    # The keys file lies in the Secret's mount.
    keys = Path(env["REACHPLAN_API_KEYS_FILE"])
    assert "secret" in volumes[mounts[str(keys.parent)]]
    assert volumes[mounts[str(keys.parent)]]["secret"]["items"][0]["path"] == keys.name
    # A stopping pod keeps serving while it leaves the Service, then finishes its jobs.
    pre_stop = container["lifecycle"]["preStop"]["sleep"]["seconds"]
    assert pod["terminationGracePeriodSeconds"] >= pre_stop + settings.job_timeout_s + 10
    # The Service, the autoscaler and the budget all find these pods.
    labels = deployment["spec"]["template"]["metadata"]["labels"]
    for kind in ("Service", "PodDisruptionBudget"):
        spec = by_kind(objects, kind)["spec"]
        selector = spec["selector"].get("matchLabels", spec["selector"])
        assert selector.items() <= labels.items(), kind
    hpa = by_kind(objects, "HorizontalPodAutoscaler")["spec"]
    assert hpa["scaleTargetRef"]["name"] == deployment["metadata"]["name"]
    assert hpa["metrics"][0]["resource"]["name"] == "cpu"
    assert hpa["minReplicas"] >= 2  # with minAvailable 1, a drained node leaves one serving
    assert by_kind(objects, "PodDisruptionBudget")["spec"]["minAvailable"] == 1
