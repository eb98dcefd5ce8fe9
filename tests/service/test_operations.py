"""The service under stress: a full queue, a job past its deadline, a worker that dies, a body
too large, start-up and shutdown. Each on a real server in a subprocess."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.service.server import Server
from tests.service.test_api import error_of

# About 10 ms a configuration with the point sweep: a job of a few seconds.
SLOW_JOB = {"configurations": [[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]] * 2000,
            "method": "point_sweep",
            "obstacles": [{"type": "box", "size": [0.6, 0.8, 0.04], "position": [0.5, 0, 0.3]}]}
PLAN = {"goal": {"position": [0.4, 0.2, 0.5]}}


def in_thread(call) -> tuple[threading.Thread, list]:
    out: list = []
    thread = threading.Thread(target=lambda: out.append(call()))
    thread.start()
    return thread, out


def worker_pids(server: Server) -> list[int]:
    """The planning workers, as /readyz names them; each is a process below the server's."""
    pids = server.client.get("/readyz").json()["worker_pids"]
    assert set(pids) <= set(server.descendants())
    return pids


def cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def plan_once_served(server: Server) -> httpx.Response:
    """A plan, retried while the server answers 503 (its worker is being replaced)."""
    deadline = time.monotonic() + 30
    while (response := server.client.post("/v1/plans", json=PLAN)).status_code == 503:
        assert time.monotonic() < deadline
        time.sleep(0.2)
    return response


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One worker, no queue, a 2 s job limit, 200 kB bodies; it preloads every built-in arm,
    so its start-up is long enough to be seen."""
    with Server(tmp_path_factory.mktemp("small"), REACHPLAN_WORKERS="1",
                REACHPLAN_QUEUE_SIZE="0", REACHPLAN_JOB_TIMEOUT_S="2",
                REACHPLAN_MAX_BODY_BYTES="200000",
                REACHPLAN_PRELOAD="panda,ur5,ur10,xarm7") as s:
        yield s


def test_not_ready_until_the_workers_pass_their_self_test(small: Server) -> None:
    # The server answered /healthz before its worker was ready, and /readyz said so.
    assert small.readyz_before_ready and set(small.readyz_before_ready) == {503}


def test_a_full_queue_answers_503_with_retry_after(small: Server) -> None:
    thread, out = in_thread(lambda: small.client.post("/v1/collisions", json=SLOW_JOB))
    time.sleep(0.5)
    busy = small.client.post("/v1/plans", json=PLAN)
    error_of(busy, 503, "overloaded")
    assert int(busy.headers["Retry-After"]) >= 1
    thread.join()
    # The slow job itself ran past the 2 s limit: its worker was killed and replaced.
    error_of(out[0], 504, "planning_timeout")
    small.wait_until_ready()
    assert plan_once_served(small).status_code == 200


def test_a_plan_past_its_timeout_is_stopped_with_504(small: Server) -> None:
    """Building a world of 1000 distant boxes, then timing, checking and answering a motion
    this slow (10 mrad/s) sampled every millisecond (66k rows) takes about a second; the
    search itself ends well inside its budget (given the whole deadline, so that it cannot
    answer 422 first): the worker is killed at the request's timeout_s, a fraction of that."""
    small.wait_until_ready()
    far = [{"type": "box", "size": [0.05, 0.05, 0.05], "position": [3.0 + 0.1 * (i % 10),
                                                                    0.1 * (i // 10), 0.0]}
           for i in range(1000)]
    slow = PLAN | {"velocity_limit": [0.01] * 7, "sample_period_s": 0.001, "timeout_s": 0.3,
                   "search_timeout_s": 0.3, "obstacles": far}
    t0 = time.monotonic()
    error_of(small.client.post("/v1/plans", json=slow), 504, "planning_timeout")
    assert time.monotonic() - t0 < 1.5  # stopped at its own 0.3 s, not the 2 s job limit
    small.wait_until_ready()
    assert plan_once_served(small).status_code == 200


def test_a_worker_that_dies_costs_its_request_only(small: Server) -> None:
    small.wait_until_ready()
    thread, out = in_thread(lambda: small.client.post("/v1/collisions", json=SLOW_JOB))
    time.sleep(0.5)
    (pid,) = worker_pids(small)
    os.kill(pid, signal.SIGSEGV)  # as a native crash would
    thread.join()
    error_of(out[0], 500, "worker_crashed")
    assert plan_once_served(small).status_code == 200
    assert worker_pids(small) != [pid]


def test_a_body_too_large_is_refused_before_parsing(small: Server) -> None:
    big = {"goal": {"position": [0.4, 0.2, 0.5]},
           "obstacles": [{"type": "sphere", "radius": 0.01, "position": [5.0, 5.0, 5.0]}] * 4000}
    error_of(small.client.post("/v1/plans", json=big), 413, "body_too_large")

    def chunks() -> Iterator[bytes]:  # no Content-Length: counted as it arrives
        yield b'{"goal": {"position": [0.4, 0.2, 0.5]}, "obstacles": ['
        for _ in range(4000):
            yield b'{"type": "sphere", "radius": 0.01, "position": [5, 5, 5]},'
        yield b"]}"

    response = small.client.post("/v1/plans", content=chunks(),
                                 headers={"Content-Type": "application/json"})
    error_of(response, 413, "body_too_large")


def test_others_in_flight_are_unaffected_by_a_crash(tmp_path: Path) -> None:
    """Two workers: the one busy with a slow job dies; a plan on the other one succeeds."""
    with Server(tmp_path, REACHPLAN_WORKERS="2") as server:
        slow, slow_out = in_thread(lambda: server.client.post("/v1/collisions", json=SLOW_JOB))
        time.sleep(0.5)
        pids = worker_pids(server)
        before = {pid: cpu_ticks(pid) for pid in pids}
        time.sleep(0.4)
        busy = max(pids, key=lambda pid: cpu_ticks(pid) - before[pid])
        plan, plan_out = in_thread(lambda: server.client.post("/v1/plans", json=PLAN))
        os.kill(busy, signal.SIGKILL)
        slow.join()
        plan.join()
        error_of(slow_out[0], 500, "worker_crashed")
        assert plan_out[0].status_code == 200
        # Shutdown (SIGTERM) lets an in-flight request finish; the server then exits by the
        # signal it was sent (uvicorn re-raises it), not by a kill.
        server.wait_until_ready()
        last, last_out = in_thread(lambda: server.client.post("/v1/plans", json=PLAN))
        time.sleep(0.2)
        assert server.stop() in (0, -signal.SIGTERM)
        last.join()
        assert last_out[0].status_code == 200
        with pytest.raises(httpx.TransportError):
            httpx.get(server.url + "/healthz", timeout=2.0)


def test_a_worker_stays_within_its_memory_limit(tmp_path: Path) -> None:
    """A 720 MB address-space limit (a worker starts at about 600 MB, a third of it the
    kernel compiler's libraries): a point sweep that needs more is refused as too_large, and
    the same worker goes on serving."""
    with Server(tmp_path, REACHPLAN_WORKERS="1", REACHPLAN_WORKER_MEMORY_MB="720") as server:
        (pid,) = worker_pids(server)
        hungry = {"configurations": [[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]],
                  "method": "point_sweep", "spacing_m": 0.0025,
                  "obstacles": [{"type": "box", "size": [0.38, 0.38, 0.38],
                                 "position": [3.0, 0.0, 0.0]}]}
        error_of(server.client.post("/v1/collisions", json=hungry), 422, "too_large")
        assert server.client.post("/v1/plans", json=PLAN).status_code == 200
        assert worker_pids(server) == [pid]
