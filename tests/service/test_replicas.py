"""Three replicas on loopback ports sharing one data folder behind HAProxy (Debian's package):
an upload through one is planned with through the others, and one replica killed under load
leaves only declared answers (or none, for a request in flight on the killed replica), whole
uploads and survivors that go on serving (``bench/replicas.py`` runs the longer version)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from bench.replicas import Replicas, load


def test_three_replicas_share_the_store_and_survive_a_kill(tmp_path: Path) -> None:
    if shutil.which("haproxy") is None and not Path("/usr/sbin/haproxy").exists():
        pytest.skip("HAProxy is not installed (Debian package haproxy)")
    data = tmp_path / "data"
    data.mkdir()
    with Replicas(3, str(data)) as replicas:
        run = load(replicas, requests=45, clients=3, kill_after=0.3, victim=2)
        assert replicas.servers[2].poll() is not None  # the victim is dead
    assert not run.failures, run.failures
    assert len(run.answers) == 45
    assert run.killed_at and sum(a.sent > run.killed_at for a in run.answers) >= 10
    assert len(run.uploads) >= 9  # the first, then one in five of the load's requests
    statuses = {a.status for a in run.answers}
    # (0: no answer, which the checks allow only for a request in flight at the kill.)
    assert statuses <= {0, 200, 201, 502, 503}, run.by_code()
