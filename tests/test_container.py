"""The Dockerfile: linted, and its install steps run on a clean virtual environment (Docker
itself does not run here): the files it copies, the command it runs, the service it starts and
the health check it declares."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.service.server import REPO, Server

DOCKERFILE = REPO / "Dockerfile"


def instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) with continuation lines joined and comments dropped."""
    out: list[tuple[str, str]] = []
    pending = ""
    for line in DOCKERFILE.read_text().splitlines():
        if not pending and (not line.strip() or line.lstrip().startswith("#")):
            continue
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        full = (pending + line).strip()
        pending = ""
        word, _, rest = full.partition(" ")
        out.append((word.upper(), rest.strip()))
    return out


def env_of(args: str) -> dict[str, str]:
    return dict(item.split("=", 1) for item in shlex.split(args))


def test_dockerfile_passes_hadolint() -> None:
    hadolint = shutil.which("hadolint", path=os.path.dirname(sys.executable))
    assert hadolint, "hadolint comes with the test dependencies"
    done = subprocess.run([hadolint, str(DOCKERFILE)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_dockerfile_runs_unprivileged_with_a_health_check() -> None:
    steps = instructions()
    users = [args for word, args in steps if word == "USER"]
    assert users and users[-1] not in ("root", "0")
    health = [args for word, args in steps if word == "HEALTHCHECK"]
    assert len(health) == 1 and "/healthz" in health[0]
    env: dict[str, str] = {}
    for word, args in steps:
        if word == "ENV":
            env.update(env_of(args))
    assert env["REACHPLAN_HOST"] == "0.0.0.0" and int(env["REACHPLAN_WORKERS"]) >= 1
    assert json.loads(next(a for w, a in steps if w == "CMD")) == ["reachplan", "serve"]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The image's file system, as far as the service needs it: the COPY lines staged into a
    build folder and the RUN install step executed on it, into a new virtual environment."""
    root = tmp_path_factory.mktemp("image")
    steps = instructions()
    workdir = next(Path(a) for w, a in steps if w == "WORKDIR")
    build = root / "src"
    for word, args in steps:
        if word == "COPY":
            *sources, dest = shlex.split(args)
            target = build / (Path(dest).relative_to(".") if not dest.startswith("/")
                              else Path(dest).relative_to(workdir))
            for source in sources:
                origin = REPO / source
                if origin.is_dir():
                    shutil.copytree(origin, target, ignore=shutil.ignore_patterns(
                        "__pycache__"))
                else:
                    place = target / origin.name if dest.endswith("/") else target
                    place.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(origin, place)
    (run,) = [a for w, a in steps if w == "RUN" and "install-service" in a]
    command = shlex.split(run)
    venv = root / "venv"
    mapping = {"/opt/reachplan": str(venv), str(workdir): str(build)}
    command = [mapping.get(part, part) for part in command]
    done = subprocess.run(command, cwd=build, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return {"venv": venv, "root": root}


def test_install_steps_give_a_working_service(installed: dict[str, Path]) -> None:
    venv, root = installed["venv"], installed["root"]
    data = root / "data"
    data.mkdir()
    steps = instructions()
    env: dict[str, str] = {}
    for word, args in steps:
        if word == "ENV":
            env.update(env_of(args))
    env = {k: v for k, v in env.items() if k.startswith("REACHPLAN_")}
    env.update(REACHPLAN_HOST="127.0.0.1", REACHPLAN_DATA_DIR=str(data))
    env.pop("REACHPLAN_PORT")
    with Server(data, command=[str(venv / "bin" / "reachplan"), "serve"], cwd=data,
                **env) as server:
        health = next(a for w, a in steps if w == "HEALTHCHECK")
        check = json.loads(health[health.index("CMD") + 3:].strip())
        assert check[0] == "python"
        done = subprocess.run([str(venv / "bin" / "python"), *check[1:]], timeout=30,
                              env={**os.environ, "REACHPLAN_PORT": str(server.port)})
        assert done.returncode == 0
        plan = server.client.post("/v1/plans", json={"goal": {"position": [0.4, 0.2, 0.5]}})
        assert plan.status_code == 200, plan.text
        # The viewer's files are package data: installed, not read from a checkout.
        assert server.client.get("/viewer/viewer.js").status_code == 200
        # The image has no source tree: the package answers from the environment.
        assert (server.client.get("/readyz").json()["workers"]
                == int(env["REACHPLAN_WORKERS"]))
