"""Service settings, read from environment variables once at start-up.

Only ``service/`` reads the environment; everything below it takes plain values.

| variable | default | meaning |
|---|---|---|
| ``REACHPLAN_HOST`` | ``127.0.0.1`` | address to listen on (``0.0.0.0`` in the container) |
| ``REACHPLAN_PORT`` | ``8000`` | TCP port |
| ``REACHPLAN_WORKERS`` | CPU count, at most 4 | planning worker processes |
| ``REACHPLAN_QUEUE_SIZE`` | ``16`` | requests that may wait for a worker; more get 503 |
| ``REACHPLAN_JOB_TIMEOUT_S`` | ``60`` | wall-clock limit of one job (then its worker is killed) |
| ``REACHPLAN_MAX_BODY_BYTES`` | ``33554432`` (32 MiB) | larger request bodies get 413 |
| ``REACHPLAN_WORKER_MEMORY_MB`` | ``4096`` | address-space limit of each worker (0: none) |
| ``REACHPLAN_DATA_DIR`` | ``$XDG_DATA_HOME/reachplan`` (``~/.local/share/reachplan``) | uploads |
| ``REACHPLAN_PRELOAD`` | ``panda`` | built-in robots each worker loads before it reports ready |
| ``REACHPLAN_LOG_LEVEL`` | ``info`` | logging level |
| ``REACHPLAN_API_KEYS`` | unset | comma-separated keys: ``/v1/`` then needs one as bearer |
| ``REACHPLAN_API_KEYS_FILE`` | unset | a file of keys, one a line (``#`` comments skipped) |
| ``REACHPLAN_MAX_STORED_ROBOTS`` | ``200`` | uploads the store holds; past it 507 |
| ``REACHPLAN_MAX_STORED_MB`` | ``2048`` | MB the store may take; past it 507 |
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass

from core.errors import InvalidInputError

__all__ = ["Settings"]


def _default_data_dir(env: Mapping[str, str]) -> str:
    home = env.get("HOME") or os.path.expanduser("~")
    base = env.get("XDG_DATA_HOME") or os.path.join(home, ".local", "share")
    return os.path.join(base, "reachplan")


def _number(env: Mapping[str, str], name: str, default: float, lo: float, hi: float,
            kind: type = float) -> float:
    raw = env.get(name)
    if raw is None or raw == "":
        return default
    try:
        value = kind(raw)
    except ValueError:
        raise InvalidInputError(f"expected {'an integer' if kind is int else 'a number'}, got "
                                f"{raw[:40]!r}", field=name) from None
    if not lo <= value <= hi:
        raise InvalidInputError(f"must lie in [{lo}, {hi}]", field=name)
    return value


def _int(env: Mapping[str, str], name: str, default: int, lo: int, hi: int) -> int:
    return int(_number(env, name, default, lo, hi, int))


def _api_keys(env: Mapping[str, str]) -> tuple[str, ...]:
    """The keys of ``REACHPLAN_API_KEYS`` and of the file ``REACHPLAN_API_KEYS_FILE`` names."""
    keys = [k.strip() for k in env.get("REACHPLAN_API_KEYS", "").split(",")]
    path = env.get("REACHPLAN_API_KEYS_FILE", "")
    if path:
        try:
            with open(path, encoding="utf-8") as f:
                keys += [line.strip() for line in f if not line.lstrip().startswith("#")]
        except OSError as exc:
            raise InvalidInputError(f"cannot read the file ({exc.strerror})",
                                    field="REACHPLAN_API_KEYS_FILE") from None
    keys = [k for k in keys if k]
    if any(len(k) < 16 or any(c.isspace() or not c.isprintable() for c in k) for k in keys):
        raise InvalidInputError("every key needs at least 16 printable characters and no "
                                "spaces", field="REACHPLAN_API_KEYS")
    return tuple(dict.fromkeys(keys))


@dataclass(frozen=True, kw_only=True)
class Settings:
    host: str = "127.0.0.1"
    port: int = 8000
    workers: int = 2
    queue_size: int = 16
    job_timeout_s: float = 60.0
    max_body_bytes: int = 32 * 1024 * 1024
    worker_memory_mb: int = 4096
    data_dir: str = ""
    preload: tuple[str, ...] = ("panda",)
    log_level: str = "info"
    api_keys: tuple[str, ...] = ()  # empty: every route is open
    max_stored_robots: int = 200
    max_stored_mb: int = 2048

    def __repr__(self) -> str:  # never the keys, wherever settings are logged
        return f"Settings({self.host}:{self.port}, {len(self.api_keys)} API keys)"

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None) -> Settings:
        """Settings from ``env`` (default ``os.environ``); a bad value names its variable."""
        env = os.environ if env is None else env
        workers_default = max(1, min(4, os.cpu_count() or 1))
        preload = tuple(n for n in env.get("REACHPLAN_PRELOAD", "panda").split(",") if n.strip())
        level = env.get("REACHPLAN_LOG_LEVEL", "info").lower()
        if level not in ("critical", "error", "warning", "info", "debug"):
            raise InvalidInputError("expected critical, error, warning, info or debug",
                                    field="REACHPLAN_LOG_LEVEL")
        return cls(
            api_keys=_api_keys(env),
            max_stored_robots=_int(env, "REACHPLAN_MAX_STORED_ROBOTS", 200, 0, 10**7),
            max_stored_mb=_int(env, "REACHPLAN_MAX_STORED_MB", 2048, 0, 10**8),
            host=env.get("REACHPLAN_HOST", "127.0.0.1"),
            port=_int(env, "REACHPLAN_PORT", 8000, 1, 65535),
            workers=_int(env, "REACHPLAN_WORKERS", workers_default, 1, 64),
            queue_size=_int(env, "REACHPLAN_QUEUE_SIZE", 16, 0, 10_000),
            job_timeout_s=_number(env, "REACHPLAN_JOB_TIMEOUT_S", 60.0, 0.1, 3600.0),
            max_body_bytes=_int(env, "REACHPLAN_MAX_BODY_BYTES", 32 * 1024 * 1024, 1024,
                                1024**3),
            worker_memory_mb=_int(env, "REACHPLAN_WORKER_MEMORY_MB", 4096, 0, 1024**2),
            data_dir=env.get("REACHPLAN_DATA_DIR") or _default_data_dir(env),
            preload=tuple(n.strip() for n in preload),
            log_level=level,
        )
