"""The service's cost over a direct library call, and its throughput with 1 and 2 workers.

    python bench/service.py [--problems 8] [--rounds 3] [--out docs/service-benchmark.md]

For MotionBenchMaker problems (the first ``--problems`` of each scene class that the planner
solves), the same request is timed three ways, interleaved problem by problem so that machine
noise falls on all of them alike:

- direct: ``CollisionWorld`` + ``plan_motion`` in this process (the robot loaded once), what the
  worker does for the request;
- service, 1 worker: ``POST /v1/plans`` to a real server on 127.0.0.1, one request at a time,
  client wall time (JSON encoding, HTTP, the pipe to the worker and back included);
- the overhead: client wall time minus the job's own time in the worker (``metrics.total_time_s``
  of the answer), per request: what the service adds, free of the planner's run-to-run noise;
  and service over direct, per problem (planning noise included).

Throughput: every problem sent ``--rounds`` times by 4 concurrent clients, to a server with 1
worker and then with 2, requests per second over the whole batch. Prints Markdown.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit, nearest_rank  # noqa: E402
from core.benchmarks import MBM_SCENES, MbmProblem, load_mbm_scene  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.model.scene import obstacle_to_dict  # noqa: E402
from core.pipeline import plan_motion  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402


def body(problem: MbmProblem) -> dict:
    return {"robot": "panda", "start": problem.start.tolist(),
            "goal": {"position": problem.goal_point.tolist()},
            "obstacles": [obstacle_to_dict(ob) for ob in problem.obstacles]}


class Service:
    """``reachplan serve`` with ``workers`` workers on a free loopback port."""

    def __init__(self, workers: int, data_dir: str, *, queue_size: int = 64):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        env = {**os.environ, "REACHPLAN_WORKERS": str(workers), "REACHPLAN_DATA_DIR": data_dir,
               "REACHPLAN_LOG_LEVEL": "warning", "REACHPLAN_QUEUE_SIZE": str(queue_size)}
        self.process = subprocess.Popen(
            [sys.executable, "-m", "service.cli", "serve", "--port", str(self.port)], cwd=ROOT,
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.url = f"http://127.0.0.1:{self.port}"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                if httpx.get(self.url + "/readyz").status_code == 200:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        raise RuntimeError("the service did not start")

    def worker_pids(self) -> list[int]:
        answer = httpx.get(self.url + "/readyz", timeout=30)
        return answer.json().get("worker_pids", []) if answer.status_code == 200 else []

    def close(self) -> None:
        self.process.send_signal(signal.SIGTERM)
        self.process.wait(60)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=8, help="per scene class")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    panda = load_builtin("panda")
    problems = [p for scene in MBM_SCENES
                for p in load_mbm_scene(ROOT / "bench" / "mbm", scene)[: args.problems]]
    data_dir = tempfile.mkdtemp(prefix="reachplan-bench-")
    direct: list[float] = []
    served: list[float] = []
    added: list[float] = []
    kept: list[MbmProblem] = []
    one = Service(1, data_dir)
    try:
        with httpx.Client(base_url=one.url, timeout=300) as client:
            client.post("/v1/plans", json=body(problems[0]))  # warm both sides
            for problem in problems:
                t0 = time.perf_counter()
                motion = plan_motion(CollisionWorld(panda, problem.obstacles),
                                     problem.goal_point, problem.start)
                t_direct = time.perf_counter() - t0
                t0 = time.perf_counter()
                response = client.post("/v1/plans", json=body(problem))
                t_served = time.perf_counter() - t0
                if not motion.solved or response.status_code != 200:
                    continue
                kept.append(problem)
                direct.append(t_direct)
                served.append(t_served)
                added.append(t_served - response.json()["metrics"]["total_time_s"])
        throughput = {1: batch(one.url, kept, args.rounds)}
    finally:
        one.close()
    two = Service(2, data_dir)
    try:
        throughput[2] = batch(two.url, kept, args.rounds)
    finally:
        two.close()
    ratio = [s / d for s, d in zip(served, direct, strict=True)]
    cores = os.cpu_count()
    lines = [
        "# Service benchmark: overhead over a direct call, throughput", "",
        f"{len(kept)} solved MotionBenchMaker problems (first {args.problems} per scene class), "
        f"Panda, default options; {cores} CPU cores. Command: `python bench/service.py "
        f"--problems {args.problems} --rounds {args.rounds}`.", "",
        "| measure | median | 95th percentile |", "|---|---|---|",
        f"| direct `plan_motion`, s | {statistics.median(direct):.3f} "
        f"| {nearest_rank(direct, 0.95):.3f} |",
        f"| `POST /v1/plans`, 1 worker, s | {statistics.median(served):.3f} "
        f"| {nearest_rank(served, 0.95):.3f} |",
        f"| overhead (client wall - worker job time), ms | {1000 * statistics.median(added):.1f} "
        f"| {1000 * nearest_rank(added, 0.95):.1f} |",
        f"| ratio service / direct | {statistics.median(ratio):.3f} "
        f"| {nearest_rank(ratio, 0.95):.3f} |", "",
        "| workers | requests | wall s | requests/s | speed-up |", "|---|---|---|---|---|",
    ]
    for workers, (n, wall) in throughput.items():
        lines.append(f"| {workers} | {n} | {wall:.1f} | {n / wall:.2f} "
                     f"| {(n / wall) / (throughput[1][0] / throughput[1][1]):.2f} |")
    emit(lines, args.out)


def batch(url: str, problems: list[MbmProblem], rounds: int) -> tuple[int, float]:
    """(requests answered 200, wall seconds) for every problem ``rounds`` times, 4 clients."""
    bodies = [body(p) for p in problems] * rounds
    with httpx.Client(base_url=url, timeout=600) as client:
        t0 = time.perf_counter()
        with ThreadPoolExecutor(max_workers=4) as pool:
            codes = list(pool.map(lambda b: client.post("/v1/plans", json=b).status_code,
                                  bodies))
        wall = time.perf_counter() - t0
    return sum(c == 200 for c in codes), wall


if __name__ == "__main__":
    main()
