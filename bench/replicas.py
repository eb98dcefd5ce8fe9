"""Replicas on one machine, for real: several ``reachplan serve`` processes on loopback ports
sharing one data folder, behind HAProxy (Debian's package), one of them killed under load.

    python bench/replicas.py [--replicas 3] [--requests 400] [--clients 6] [--kill-after 0.3] \\
        [--out docs/replicas.md]

Uploads a robot through one replica and plans with it through the others (the store is
shared); then sends a fixed number of requests through the load balancer from concurrent
clients (plans with the uploaded robot and with a built-in one, reads of the robot, and new
uploads), and SIGKILLs one replica (its server process, as a crashed node would end) once a
share of them is answered. Checks, and exits 1 if any fails: every request got a declared
answer (200/201, or 502/503 only within the killed replica's window: sent before the load
balancer's health checks took it out; or, for a request in flight on the killed replica when
it died, no answer at all: the balancer may drop the client's connection then, as a client of
any crashed node must expect), every upload answered 201 reads back whole through every
survivor, and the survivors went on serving. Bounded in requests and time; stops by
itself. The test suite runs a short version (``tests/service/test_replicas.py``).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit, nearest_rank  # noqa: E402

#: After the kill, how long the balancer may still send to the dead replica: its health checks
#: (every 0.3 s, two failures) plus a margin for requests already in flight.
KILL_WINDOW_S = 3.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def arm_urdf(length: float) -> str:
    """A one-link arm (a link of ``length`` m turning about z, its tip frame at the end)."""
    return f"""<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="link">
    <inertial><origin xyz="{length / 2} 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="{length / 2} 0 0"/>
      <geometry><box size="{length} 0.05 0.05"/></geometry></collision>
  </link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2.0" effort="20"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="link"/><child link="tip"/>
    <origin xyz="{length} 0 0"/></joint>
</robot>
"""


def upload_body(length: float) -> dict:
    return {"urdf": arm_urdf(length), "ee_frame": "tip",
            "joint_limits": {"joint_limits": {"j1": {"has_acceleration_limits": True,
                                                     "max_acceleration": 2.0}}}}


def plan_body(robot: str, length: float) -> dict:
    return {"robot": robot, "goal": {"position": [0.0, length, 0.0]}}


HAPROXY_CONFIG = """global
    maxconn 256
defaults
    mode http
    timeout connect 1s
    timeout client 120s
    timeout server 120s
    retries 2
    option redispatch
    option http-buffer-request
    retry-on conn-failure empty-response
frontend planning
    bind 127.0.0.1:{port}
    default_backend replicas
backend replicas
    balance roundrobin
    option httpchk GET /readyz
{servers}
"""


class Replicas:
    """``n`` servers sharing ``data_dir``, and HAProxy in front of them (``url``)."""

    def __init__(self, n: int, data_dir: str, *, workers: int = 1):
        self.data_dir = data_dir
        self.ports = [free_port() for _ in range(n)]
        self.urls = [f"http://127.0.0.1:{p}" for p in self.ports]
        env = {**os.environ, "REACHPLAN_DATA_DIR": data_dir, "REACHPLAN_LOG_LEVEL": "warning",
               "REACHPLAN_WORKERS": str(workers)}
        self.servers = [subprocess.Popen(
            [sys.executable, "-m", "service.cli", "serve", "--port", str(port)], cwd=ROOT,
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for port in self.ports]
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.config = os.path.join(data_dir, "..", f"haproxy-{self.port}.cfg")
        servers = "\n".join(f"    server r{i} 127.0.0.1:{p} check inter 300ms fall 2 rise 1"
                            for i, p in enumerate(self.ports))
        with open(self.config, "w", encoding="utf-8") as f:
            f.write(HAPROXY_CONFIG.format(port=self.port, servers=servers))
        self.balancer: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> Replicas:
        try:
            for url in self.urls:
                wait_ready(url)
            haproxy = shutil.which("haproxy") or "/usr/sbin/haproxy"
            self.balancer = subprocess.Popen([haproxy, "-f", self.config, "-db"],
                                             stdout=subprocess.DEVNULL,
                                             stderr=subprocess.DEVNULL)
            wait_ready(self.url)
        except BaseException:
            self.__exit__()
            raise
        return self

    def kill(self, i: int) -> float:
        """SIGKILL replica ``i``'s server process; returns the time it was sent."""
        t = time.monotonic()
        self.servers[i].send_signal(signal.SIGKILL)
        self.servers[i].wait(30)
        return t

    def __exit__(self, *exc: object) -> None:
        if self.balancer is not None:
            self.balancer.terminate()
            self.balancer.wait(30)
        for server in self.servers:
            if server.poll() is None:
                server.send_signal(signal.SIGTERM)
        for server in self.servers:
            try:
                server.wait(60)
            except subprocess.TimeoutExpired:
                server.kill()


def wait_ready(url: str, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/readyz", timeout=5).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"{url} did not become ready")


@dataclass
class Answer:
    kind: str
    sent: float
    done: float
    status: int
    code: str = ""
    robot: str = ""


@dataclass
class Run:
    """What a load run saw: answers, the kill time, the uploads, and the checks' failures."""

    answers: list[Answer] = field(default_factory=list)
    killed_at: float = 0.0
    uploads: dict[str, float] = field(default_factory=dict)  # id -> arm length
    failures: list[str] = field(default_factory=list)

    def by_code(self) -> collections.Counter[str]:
        return collections.Counter(f"{a.status} {a.code}".strip() for a in self.answers)


def send(http: httpx.Client, kind: str, robot: str, length: float) -> httpx.Response:
    if kind == "plan:uploaded":
        return http.post("/v1/plans", json=plan_body(robot, 0.6))
    if kind == "plan:panda":
        return http.post("/v1/plans", json={"goal": {"position": [0.4, 0.2, 0.5]}})
    if kind == "read":
        return http.get(f"/v1/robots/{robot}")
    return http.post("/v1/robots", json=upload_body(length))


def load(replicas: Replicas, *, requests: int, clients: int, kill_after: float,
         victim: int) -> Run:
    """Upload through one replica, plan through the others, then the load with the kill (see
    the module docstring); the checks' failures are in the answer."""
    run = Run()
    seed = httpx.post(replicas.urls[0] + "/v1/robots", json=upload_body(0.6), timeout=120)
    if seed.status_code != 201:
        run.failures.append(f"the first upload answered {seed.status_code}")
        return run
    robot = seed.json()["id"]
    run.uploads[robot] = 0.6
    for url in replicas.urls[1:]:
        shared = httpx.post(url + "/v1/plans", json=plan_body(robot, 0.6), timeout=120)
        if shared.status_code != 200:
            run.failures.append(f"a plan with the shared robot through {url} answered "
                                f"{shared.status_code}")
    kinds = ["plan:uploaded", "plan:panda", "read", "plan:uploaded", "upload"]
    lock = threading.Lock()
    counter = iter(range(requests))
    kill_at = int(kill_after * requests)
    done = [0]

    def client() -> None:
        with httpx.Client(base_url=replicas.url, timeout=120) as http:
            for i in counter:
                kind = kinds[i % len(kinds)]
                length = 0.3 + 0.001 * i
                t0 = time.monotonic()
                try:
                    r = send(http, kind, robot, length)
                except httpx.TransportError as exc:  # no answer at all: never a declared one
                    with lock:
                        run.answers.append(Answer(kind, t0, time.monotonic(), 0,
                                                  type(exc).__name__))
                        done[0] += 1
                    continue
                code = ""
                if r.status_code >= 400:
                    try:
                        code = r.json()["error"]["code"]
                    except (ValueError, KeyError, TypeError):
                        code = "(not the service's body)"
                answer = Answer(kind, t0, time.monotonic(), r.status_code, code)
                with lock:
                    run.answers.append(answer)
                    if kind == "upload" and r.status_code == 201:
                        run.uploads[r.json()["id"]] = length
                    done[0] += 1
                    kill_now = done[0] == kill_at
                if kill_now:
                    run.killed_at = replicas.kill(victim)

    threads = [threading.Thread(target=client) for _ in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(600)
    check(replicas, run, victim)
    return run


def check(replicas: Replicas, run: Run, victim: int) -> None:
    for a in run.answers:
        ok = a.status in (200, 201)
        in_window = (run.killed_at and a.done >= run.killed_at
                     and a.sent <= run.killed_at + KILL_WINDOW_S)
        # (Seen once in many runs: HAProxy closed a client's connection whose plan had been
        # sent to the victim 0.04 s before the kill, without an answer.)
        in_flight = run.killed_at and a.sent <= run.killed_at <= a.done
        if not ok and not ((a.status in (502, 503) and in_window)
                           or (a.status == 0 and in_flight)):
            run.failures.append(f"{a.kind} answered {a.status} {a.code} "
                                f"{a.sent - run.killed_at:+.2f} s from the kill")
    survivors = [u for i, u in enumerate(replicas.urls) if i != victim]
    for url in survivors:
        if httpx.get(url + "/readyz", timeout=30).status_code != 200:
            run.failures.append(f"survivor {url} is not ready")
        for robot_id in run.uploads:
            r = httpx.get(f"{url}/v1/robots/{robot_id}", timeout=120)
            if r.status_code != 200:
                run.failures.append(f"upload {robot_id[:20]} reads {r.status_code} via {url}")
    folder = Path(replicas.data_dir) / "robots"
    for record in folder.glob("*.json"):
        try:
            json.loads(record.read_text())
        except ValueError:
            run.failures.append(f"record {record.name} is not whole")
    after = [httpx.post(replicas.url + "/v1/plans", json={"goal": {"position": [0.4, 0.2, 0.5]}},
                        timeout=120).status_code for _ in range(4)]
    if after != [200] * 4:
        run.failures.append(f"after the kill the balancer answered {after}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--replicas", type=int, default=3)
    parser.add_argument("--requests", type=int, default=400)
    parser.add_argument("--clients", type=int, default=6)
    parser.add_argument("--kill-after", type=float, default=0.3,
                        help="share of the requests answered before the kill")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    root = tempfile.mkdtemp(prefix="reachplan-replicas-")
    data = os.path.join(root, "data")
    os.makedirs(data)
    t0 = time.monotonic()
    with Replicas(args.replicas, data) as replicas:
        started = time.monotonic() - t0
        run = load(replicas, requests=args.requests, clients=args.clients,
                   kill_after=args.kill_after, victim=args.replicas - 1)
    shutil.rmtree(root, ignore_errors=True)
    window = [a for a in run.answers if a.done >= run.killed_at
              and a.sent <= run.killed_at + KILL_WINDOW_S]
    latencies = collections.defaultdict(list)
    for a in run.answers:
        latencies[a.kind].append(a.done - a.sent)
    lines = [
        "# Replicas behind HAProxy, one killed under load", "",
        f"{args.replicas} `reachplan serve` processes (one worker each) sharing one data folder "
        f"behind HAProxy (round robin, health checks on /readyz every 0.3 s), started in "
        f"{started:.1f} s; {args.requests} requests from {args.clients} clients; replica "
        f"{args.replicas - 1} SIGKILLed after {int(args.kill_after * args.requests)} answers.",
        "", "| answer | count |", "|---|---|",
        *(f"| {k} | {v} |" for k, v in sorted(run.by_code().items())), "",
        f"Answered while the killed replica was going down (sent up to {KILL_WINDOW_S:g} s "
        f"after the kill and done after it): {len(window)}, of which "
        f"{sum(a.status >= 500 for a in window)} were 502/503.", "",
        "| request | count | median ms | p95 ms |", "|---|---|---|---|",
        *(f"| {k} | {len(v)} | {1e3 * sorted(v)[len(v) // 2]:.0f} | "
          f"{1e3 * nearest_rank(v, 0.95):.0f} |" for k, v in sorted(latencies.items())), "",
        f"Uploads answered 201: {len(run.uploads)}, every one read back through every survivor"
        if not any("upload" in f for f in run.failures) else "Uploads: see the failures", "",
        "Checks: " + ("all passed" if not run.failures else "; ".join(run.failures[:20])), ""]
    emit(lines, args.out)
    sys.exit(1 if run.failures else 0)


if __name__ == "__main__":
    main()
