"""A real reachplan server in a subprocess on a free 127.0.0.1 port, started the way the README
starts it (``reachplan serve``), with its settings in environment variables."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    """``with Server(tmp_path, REACHPLAN_WORKERS="1") as server: server.client.get(...)``."""

    def __init__(self, data_dir: Path, *, ready: bool = True,
                 command: list[str] | None = None, cwd: Path = REPO, **env: str):
        self.port = free_port()
        self.command = (command or [sys.executable, "-m", "service.cli", "serve"]) + [
            "--port", str(self.port)]
        self.cwd = cwd
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = {**os.environ, "REACHPLAN_DATA_DIR": str(data_dir),
                    "REACHPLAN_LOG_LEVEL": "warning", **env}
        self.wait_ready = ready
        self.readyz_before_ready: list[int] = []
        self.process: subprocess.Popen[bytes] | None = None
        self.log = data_dir / f"server-{self.port}.log"

    def __enter__(self) -> Server:
        self._log_file = open(self.log, "wb")
        self.process = subprocess.Popen(self.command, cwd=self.cwd, env=self.env,
                                        stdout=self._log_file, stderr=subprocess.STDOUT)
        self.client = httpx.Client(base_url=self.url, timeout=120.0)
        try:
            self._wait_started()
        except BaseException:
            self.__exit__()  # a server that never came up is stopped all the same
            raise
        return self

    def _wait_started(self) -> None:
        assert self.process is not None
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"the server exited: {self.log.read_text()[-2000:]}")
            try:
                if self.client.get("/healthz").status_code == 200:
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.05)
        while self.wait_ready and time.monotonic() < deadline:
            status = self.client.get("/readyz").status_code
            if status == 200:
                break
            self.readyz_before_ready.append(status)
            time.sleep(0.1)
        else:
            if self.wait_ready:
                raise RuntimeError("the server did not become ready")

    def wait_until_ready(self, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.client.get("/readyz").status_code == 200:
                return
            time.sleep(0.1)
        raise RuntimeError("the server did not become ready again")

    def descendants(self) -> dict[int, int]:
        """Every process below the server: pid -> depth (1: children, 2: grandchildren)."""
        assert self.process is not None
        parents: dict[int, int] = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    stat = Path(f"/proc/{entry}/stat").read_text()
                except OSError:
                    continue
                parents[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
        depth = {self.process.pid: 0}
        changed = True
        while changed:
            changed = False
            for pid, ppid in parents.items():
                if ppid in depth and pid not in depth:
                    depth[pid] = depth[ppid] + 1
                    changed = True
        depth.pop(self.process.pid)
        return depth

    def stop(self) -> int:
        """SIGTERM, as a container runtime stops it; the exit status."""
        assert self.process is not None
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode

    def __exit__(self, *exc: object) -> None:
        self.client.close()
        self.stop()
        self._log_file.close()
