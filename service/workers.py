"""Planning worker processes: a fixed number of them, each with its own robot registry.

Pinocchio and Coal are native code that can crash, hang or hold the GIL, so every job runs in a
worker process started by ``forkserver`` (``spawn`` where there is none; never ``fork``, which
hangs after Pinocchio's OpenMP code). The pool

- gives each job to an idle worker; at most ``queue_size`` requests wait for one, the next gets
  ``503 overloaded`` with ``Retry-After``;
- kills a worker whose job runs past ``job_timeout_s`` (``504 planning_timeout``) and replaces it;
- replaces a worker that died during a job (``500 worker_crashed``) while the others carry on;
- limits each worker's address space (``RLIMIT_AS``) and turns core dumps off.

A worker reports ready after its self-test (load the preloaded robots, one forward kinematics,
one collision check); ``/readyz`` answers from that.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import multiprocessing as mp
import os
import resource
import signal
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from core.errors import ReachplanError
from service.errors import ApiError
from service.jobs import PlanFailedError, SelfTestJob
from service.settings import Settings

__all__ = ["WorkerPool"]

logger = logging.getLogger(__name__)

# How long a new worker may take to import, load its robots and pass the self-test.
START_TIMEOUT_S = 120.0


class _JobTimeoutError(Exception):
    pass


class _WorkerDiedError(Exception):
    pass


def _limit_resources(memory_mb: int) -> None:
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    if memory_mb > 0:
        limit = memory_mb * 1024 * 1024
        _, hard = resource.getrlimit(resource.RLIMIT_AS)
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


def _answer(job: Any, registry: Any) -> tuple[Any, ...]:
    try:
        return ("ok", job.run(registry))
    except PlanFailedError as exc:
        return ("error", exc.code, exc.message, exc.field, exc.details)
    except ReachplanError as exc:
        return ("error", exc.code, exc.message, exc.field, None)
    except MemoryError:
        return ("error", "too_large", "the job needs more memory than a worker may use",
                None, None)
    except Exception:
        logger.exception("job %s failed", type(job).__name__)
        return ("error", "internal_error", "internal error", None, None)


def _worker_main(conn: Connection, data_dir: str, memory_mb: int, preload: tuple[str, ...],
                 log_level: str, quotas: tuple[int, int]) -> None:
    """A worker's life: self-test, then one job at a time until its pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server stops the workers itself
    logging.basicConfig(level=log_level.upper(),
                        format="%(asctime)s worker %(process)d %(levelname)s %(message)s")
    _limit_resources(memory_mb)
    from robots.registry import RobotRegistry

    registry = RobotRegistry(data_dir=data_dir, max_robots=quotas[0],
                             max_bytes=quotas[1] * 1024 * 1024)
    checks = [_answer(SelfTestJob(robot=name), registry) for name in preload]
    failed = [c for c in checks if c[0] != "ok"]
    conn.send(("failed", failed[0][2]) if failed else ("ready", os.getpid()))
    if failed:
        return
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        conn.send(_answer(job, registry))


def _context() -> Any:
    methods = mp.get_all_start_methods()
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        # The fork server imports the method once (it never runs a collision check, so forking
        # from it is safe); each worker then starts in about the time it takes to load a robot.
        ctx.set_forkserver_preload(["service.jobs", "robots.registry"])
        return ctx
    return mp.get_context("spawn")


class _Worker:
    def __init__(self, ctx: Any, settings: Settings):
        parent, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_worker_main, name="reachplan-worker", daemon=True,
            args=(child, settings.data_dir, settings.worker_memory_mb, settings.preload,
                  settings.log_level, (settings.max_stored_robots, settings.max_stored_mb)))
        self.process.start()
        child.close()
        self.conn: Connection = parent
        self.pid = self.process.pid

    def wait_ready(self, timeout_s: float) -> None:
        if not self.conn.poll(timeout_s):
            self.kill()
            raise RuntimeError("a worker did not pass its self-test in time")
        try:
            state, info = self.conn.recv()
        except (EOFError, OSError):
            self.kill()
            raise RuntimeError("a worker died during its self-test") from None
        if state != "ready":
            self.kill()
            raise RuntimeError(f"a worker failed its self-test: {info}")

    def call(self, job: Any, timeout_s: float) -> tuple[Any, ...]:
        try:
            self.conn.send(job)
            if not self.conn.poll(timeout_s):
                raise _JobTimeoutError
            return self.conn.recv()
        except (EOFError, OSError, BrokenPipeError):
            raise _WorkerDiedError from None

    def kill(self) -> None:
        with contextlib.suppress(Exception):
            self.process.kill()
        self.process.join(5)
        with contextlib.suppress(Exception):
            self.conn.close()

    def stop(self, timeout_s: float) -> None:
        with contextlib.suppress(Exception):
            self.conn.send(None)
        self.process.join(timeout_s)
        if self.process.is_alive():
            self.kill()


@dataclass
class PoolStats:
    """Counts since start-up, for /readyz and the load test."""

    completed: int = 0  # jobs answered by a worker (errors the job raised included)
    timeouts: int = 0
    crashes: int = 0
    rejected: int = 0  # 503 overloaded
    restarts: int = 0  # workers replaced
    busy_s: float = 0.0
    peak_worker_rss_mb: float = 0.0  # the largest resident set a worker has reached

    def as_dict(self) -> dict[str, float]:
        return {"completed": self.completed, "timeouts": self.timeouts,
                "crashes": self.crashes, "rejected": self.rejected, "restarts": self.restarts,
                "peak_worker_rss_mb": round(self.peak_worker_rss_mb, 1)}


def _peak_rss_mb(pid: int | None) -> float:
    """The process's high-water resident set (Linux /proc); 0 where it cannot be read."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError):
        pass
    return 0.0


class WorkerPool:
    """``await pool.run(job)`` runs ``job`` in a worker; see the module docstring."""

    def __init__(self, settings: Settings):
        self.settings = settings
        self.stats = PoolStats()
        self._ctx = _context()
        self._idle: asyncio.Queue[_Worker] = asyncio.Queue()
        self._all: set[_Worker] = set()
        self._waiting = 0
        self._tasks: set[asyncio.Task[Any]] = set()
        self._ready = False
        self._closing = False
        # One thread per worker waits on its pipe; queued requests wait on _idle, not a thread.
        self._threads = ThreadPoolExecutor(max_workers=settings.workers + 2,
                                           thread_name_prefix="reachplan-pipe")

    @property
    def ready(self) -> bool:
        return self._ready and not self._closing

    @property
    def pids(self) -> list[int]:
        return sorted(w.pid for w in self._all if w.pid is not None and w.process.is_alive())

    def _spawn(self) -> _Worker:
        worker = _Worker(self._ctx, self.settings)
        worker.wait_ready(START_TIMEOUT_S)
        return worker

    async def start(self) -> None:
        """Start the workers; each joins the pool once it passed its self-test."""
        # Workers do their numerical work on one core each.
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
        loop = asyncio.get_running_loop()

        async def one() -> None:
            worker = await loop.run_in_executor(self._threads, self._spawn)
            if self._closing:
                worker.stop(1.0)
                return
            self._all.add(worker)
            self._idle.put_nowait(worker)

        try:
            await asyncio.gather(*[one() for _ in range(self.settings.workers)])
        except RuntimeError:
            logger.exception("the workers failed to start; the service stays not ready")
            return
        self._ready = True
        logger.info("%d workers ready (pids %s)", len(self._all), self.pids)

    async def close(self) -> None:
        self._closing = True
        loop = asyncio.get_running_loop()
        await asyncio.gather(*[loop.run_in_executor(None, w.stop, 5.0) for w in self._all])
        self._all.clear()
        self._threads.shutdown(wait=False, cancel_futures=True)

    def _retry_after_s(self) -> int:
        mean = self.stats.busy_s / self.stats.completed if self.stats.completed else 1.0
        return max(1, math.ceil(mean * (self._waiting + 1) / self.settings.workers))

    async def _replace(self, worker: _Worker) -> None:
        self._all.discard(worker)
        loop = asyncio.get_running_loop()
        await loop.run_in_executor(None, worker.kill)
        if self._closing:
            return
        try:
            fresh = await loop.run_in_executor(None, self._spawn)
        except RuntimeError:
            logger.exception("a replacement worker failed to start")
            self._ready = False
            return
        if self._closing:
            fresh.stop(1.0)
            return
        self.stats.restarts += 1
        self._all.add(fresh)
        self._idle.put_nowait(fresh)

    def _background(self, coro: Any) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)  # held until done: the loop keeps only weak references
        task.add_done_callback(self._tasks.discard)

    def _settle(self, worker: _Worker, future: asyncio.Future[Any]) -> None:
        """Return ``worker`` to the pool, or replace it when its job timed out or crashed."""
        error = future.exception() if not future.cancelled() else _WorkerDiedError()
        if error is None:
            self._idle.put_nowait(worker)
        else:
            self._background(self._replace(worker))

    async def run(self, job: Any, *, timeout_s: float | None = None) -> dict[str, Any]:
        """The job's answer; ``ApiError`` for an error the job raised or the pool's own."""
        if not self.ready:
            raise ApiError("not_ready", "the workers are starting; retry shortly",
                           headers={"Retry-After": "2"})
        if self._idle.empty() and self._waiting >= self.settings.queue_size:
            self.stats.rejected += 1
            raise ApiError("overloaded", "every worker is busy and the queue is full",
                           headers={"Retry-After": str(self._retry_after_s())})
        self._waiting += 1
        try:
            worker = await self._idle.get()
            while not worker.process.is_alive():
                # It died while idle (killed from outside, out of memory): replace it rather
                # than fail the request that happened to draw it.
                self.stats.crashes += 1
                self._background(self._replace(worker))
                worker = await self._idle.get()
        finally:
            self._waiting -= 1
        limit = self.settings.job_timeout_s if timeout_s is None else timeout_s
        loop = asyncio.get_running_loop()
        t0 = time.perf_counter()
        future = loop.run_in_executor(self._threads, worker.call, job, limit)
        try:
            answer = await asyncio.shield(future)
        except asyncio.CancelledError:
            future.add_done_callback(lambda f: self._settle(worker, f))
            raise
        except _JobTimeoutError:
            self.stats.timeouts += 1
            self._background(self._replace(worker))
            raise ApiError("planning_timeout", f"the job ran past its limit of {limit:g} s; "
                           "it was stopped") from None
        except _WorkerDiedError:
            self.stats.crashes += 1
            self._background(self._replace(worker))
            logger.error("worker %s died during a %s job", worker.pid, type(job).__name__)
            raise ApiError("worker_crashed", "the worker died during this job; it has "
                           "been replaced") from None
        self._idle.put_nowait(worker)
        self.stats.completed += 1
        self.stats.busy_s += time.perf_counter() - t0
        self.stats.peak_worker_rss_mb = max(self.stats.peak_worker_rss_mb,
                                            _peak_rss_mb(worker.pid))
        if answer[0] == "ok":
            return answer[1]
        _, code, message, field, details = answer
        raise ApiError(code, message, field=field, details=details)
