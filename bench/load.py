"""A bounded load test on 127.0.0.1: concurrent clients, mixed valid and invalid requests.

    python bench/load.py [--clients 6] [--seconds 60] [--workers 2] [--queue 2]
                         [--kill-every 20] [--out docs/load-test.md]

Starts its own server (``reachplan serve``), runs ``--clients`` threads that each send requests
drawn from a fixed mix for ``--seconds``, and stops by itself. With ``--kill-every S`` a busy
worker is killed every S seconds (SIGKILL, as a native crash would end it), to show the pool
replacing it under load. A client told 503 waits its Retry-After (at most 2 s), as a polite
client does. Reports requests sent, answers by status and code, latency percentiles per kind,
the pool's counters (restarts, timeouts, rejections) and the peak resident memory a worker
reached, and fails (exit 1) on any 5xx that is not a declared outcome.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import signal
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit, nearest_rank  # noqa: E402
from bench.service import Service, body  # noqa: E402
from core.benchmarks import load_mbm_scene  # noqa: E402

# 5xx answers that are outcomes the API declares, not faults: a job past its deadline, a worker
# the test itself killed, and a full queue.
DECLARED_5XX = {"planning_timeout", "worker_crashed", "overloaded"}


def request_mix() -> list[tuple[str, float, str, str, object]]:
    """(kind, weight, method, path, body)."""
    problems = load_mbm_scene(ROOT / "bench" / "mbm", "table_pick")[:5]
    problems += load_mbm_scene(ROOT / "bench" / "mbm", "box")[:5]
    mix: list[tuple[str, float, str, str, object]] = [
        (f"plan:{p.scene}", 1.0, "POST", "/v1/plans", body(p)) for p in problems]
    mix += [
        ("plan:reference", 2.0, "POST", "/v1/plans", {"goal": {"position": [0.4, 0.2, 0.5]}}),
        ("plan:unreachable", 1.0, "POST", "/v1/plans", {"goal": {"position": [3.0, 0, 0]}}),
        ("plan:bad-field", 2.0, "POST", "/v1/plans", {"goal": {"position": [0.4, 0, 0.4]},
                                                      "weight": 2}),
        ("plan:bad-shape", 1.0, "POST", "/v1/plans", {
            "goal": {"position": [0.4, 0, 0.4]},
            "obstacles": [{"type": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                           "triangles": [[0, 1, 9]]}]}),
        ("plan:not-json", 1.0, "POST", "/v1/plans", '{"goal": '),
        ("collisions", 2.0, "POST", "/v1/collisions", {
            "configurations": [p.start.tolist() for p in problems],
            "obstacles": body(problems[0])["obstacles"]}),
        ("smooth", 1.0, "POST", "/v1/smooth", {
            "points": [[0.1 * i, 0.05 * (i // 3), 0.0] for i in range(20)], "step": 0.1}),
        ("robots", 1.0, "GET", "/v1/robots", None),
        ("unknown-robot", 1.0, "GET", "/v1/robots/r2d2", None),
    ]
    return mix


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--clients", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--queue", type=int, default=2)
    parser.add_argument("--kill-every", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    mix = request_mix()
    weights = [m[1] for m in mix]
    server = Service(args.workers, tempfile.mkdtemp(prefix="reachplan-load-"),
                     queue_size=args.queue)
    results: list[tuple[str, int, str, float]] = []  # kind, status, code, seconds
    lock = threading.Lock()
    stop_at = time.monotonic() + args.seconds

    def client(index: int) -> None:
        rng = random.Random(args.seed * 1000 + index)
        with httpx.Client(base_url=server.url, timeout=120) as http:
            while time.monotonic() < stop_at:
                kind, _, method, path, payload = rng.choices(mix, weights)[0]
                t0 = time.perf_counter()
                if isinstance(payload, str):
                    response = http.request(method, path, content=payload,
                                            headers={"Content-Type": "application/json"})
                else:
                    response = http.request(method, path, json=payload)
                elapsed = time.perf_counter() - t0
                code = ""
                if response.status_code >= 400:
                    code = response.json()["error"]["code"]
                with lock:
                    results.append((kind, response.status_code, code, elapsed))
                if response.status_code == 503:  # as a polite client does, up to 2 s
                    time.sleep(min(2.0, float(response.headers.get("Retry-After", "1"))))

    killed = 0

    def killer() -> None:
        nonlocal killed
        while args.kill_every > 0 and time.monotonic() + args.kill_every < stop_at:
            time.sleep(args.kill_every)
            pids = server.worker_pids()
            if pids:
                os.kill(random.Random(killed).choice(pids), signal.SIGKILL)
                killed += 1

    threads = [threading.Thread(target=client, args=(i,)) for i in range(args.clients)]
    threads.append(threading.Thread(target=killer, daemon=True))
    t_start = time.monotonic()
    for t in threads:
        t.start()
    for t in threads[:-1]:
        t.join()
    wall = time.monotonic() - t_start
    deadline = time.monotonic() + 60  # let the last replacements finish before counting
    while True:
        ready = httpx.get(server.url + "/readyz", timeout=30).json()
        restarts = ready.get("jobs", {}).get("restarts", 0)
        if (restarts >= killed and ready.get("workers") == args.workers) \
                or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    server.close()

    by_answer = collections.Counter((s, c or "ok") for _, s, c, _ in results)
    latencies: dict[str, list[float]] = collections.defaultdict(list)
    for kind, status, _, seconds in results:
        latencies[kind.split(":")[0] + (":ok" if status < 400 else ":error")].append(seconds)
    faults = sum(n for (s, c), n in by_answer.items() if s >= 500 and c not in DECLARED_5XX)
    lines = [
        "# Load test", "",
        f"Command: `python bench/load.py --clients {args.clients} --seconds {args.seconds:g} "
        f"--workers {args.workers} --queue {args.queue} --kill-every {args.kill_every:g}`; "
        f"{os.cpu_count()} CPU cores, server and clients on one machine (127.0.0.1).", "",
        f"{len(results)} requests in {wall:.1f} s ({len(results) / wall:.1f}/s); workers killed "
        f"by the test: {killed}; pool: {json.dumps(ready.get('jobs', {}))}; "
        f"undeclared 5xx: {faults}.", "",
        "| status | code | answers |", "|---|---|---|",
        *[f"| {s} | {c} | {n} |" for (s, c), n in sorted(by_answer.items())], "",
        "| requests | answers | p50 ms | p99 ms | max ms |", "|---|---|---|---|---|",
    ]
    for kind, values in sorted(latencies.items()):
        lines.append(f"| {kind} | {len(values)} | {1000 * statistics.median(values):.0f} "
                     f"| {1000 * nearest_rank(values, 0.99):.0f} | {1000 * max(values):.0f} |")
    emit(lines, args.out)
    return 1 if faults else 0


if __name__ == "__main__":
    sys.exit(main())
