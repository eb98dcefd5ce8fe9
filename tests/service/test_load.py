"""The load test runs and stops by itself: a few seconds of mixed traffic, a worker killed under
load, no 5xx that is not a declared outcome."""

from __future__ import annotations

import subprocess
import sys

from tests.service.server import REPO


def test_a_short_load_run_has_no_undeclared_faults() -> None:
    done = subprocess.run([sys.executable, str(REPO / "bench" / "load.py"), "--clients", "3",
                           "--seconds", "8", "--kill-every", "3"],
                          capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "undeclared 5xx: 0" in done.stdout
    assert "| 200 | ok |" in done.stdout and "| 422 | invalid_input |" in done.stdout
    killed = int(done.stdout.split("workers killed by the test: ")[1].split(";")[0])
    restarts = int(done.stdout.split('"restarts": ')[1].split(",")[0])
    assert killed >= 1 and restarts >= killed  # every killed worker was replaced
