"""Time-optimal, rest-to-rest timing of a smoothed path under joint velocity and acceleration
limits.

The path q(u) (``core.smoothing.SmoothPath``, u the node index) is followed with a speed
profile u(t). On a grid of u the square speed x = (du/dt)^2 is bounded by the velocity limits
(|q'_k| sqrt(x) <= v_k) and by the acceleration limits, which with u'' = dx/du / 2 read
|q'_k u'' + q''_k x| <= a_k. A forward pass accelerates as hard as the limits allow from rest,
a backward pass brakes into rest, and the smaller of the two is the fastest profile that keeps
every limit on the grid (the phase-plane method in its reachability form: the backward pass
computes, per grid point, the largest speed from which rest at the end can still be reached,
the forward pass accelerates within it; between grid points the acceleration of u is
constant). The limits are met with a small margin
(``limit_fraction``) so that the sampled table, checked afterwards, stays within them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.errors import InvalidInputError, ReachplanError
from core.smoothing import SmoothPath

__all__ = ["MAX_DURATION_S", "TimedPath", "time_path"]

#: A profile slower than this has stalled (a numerical standstill), not planned a motion.
MAX_DURATION_S = 3600.0


@dataclass(frozen=True)
class TimedPath:
    """The speed profile on the grid and the table sampled from it.

    ``t`` ``(N,)`` s strictly increasing from 0; ``q``, ``qd``, ``qdd`` ``(N, dof)``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    duration_s: float


def _check_limits(limits: np.ndarray, dof: int, field: str) -> np.ndarray:
    limits = np.asarray(limits, dtype=float)
    if limits.shape != (dof,) or not np.all(np.isfinite(limits)) or not np.all(limits > 0):
        raise InvalidInputError(f"expected {dof} positive finite values", field=field)
    return limits


def _acc_bounds(d1: np.ndarray, d2: np.ndarray, x: np.ndarray, a: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Range [lo, hi] of u'' at square speeds ``x`` ``(K,)`` (d1, d2: ``(K, dof)``)."""
    lo = np.full(len(x), -np.inf)
    hi = np.full(len(x), np.inf)
    centrifugal = d2 * x[:, None]
    moving = np.abs(d1) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(moving, (a - centrifugal) / d1, np.inf)
        down = np.where(moving, (-a - centrifugal) / d1, -np.inf)
    # Dividing by a negative q' swaps the two bounds. A joint standing still (q' = 0, at a
    # cusp of the path) leaves u'' free but still needs |q'' x| <= a.
    still_ok = np.abs(centrifugal) <= a
    upper = np.where(d1 > 0, up, np.where(moving, down, np.where(still_ok, np.inf, -np.inf)))
    lower = np.where(d1 > 0, down, np.where(moving, up, np.where(still_ok, -np.inf, np.inf)))
    hi = np.min(upper, axis=1)
    lo = np.max(lower, axis=1)
    return lo, hi


def _max_speed_curve(d1: np.ndarray, d2: np.ndarray, v: np.ndarray, a: np.ndarray
                     ) -> np.ndarray:
    """Largest square speed at each grid point that the velocity limits and the acceleration
    limits (a non-empty range of u'') both allow."""
    with np.errstate(divide="ignore"):
        vel = np.min(np.where(np.abs(d1) > 1e-12, (v / np.abs(d1)) ** 2, np.inf), axis=1)
    # Bisection on x, all grid points at once: feasibility is monotone in x.
    lo_x = np.zeros(len(d1))
    hi_x = np.minimum(vel, 1e12)
    ok = _feasible(d1, d2, hi_x, a)
    lo_x = np.where(ok, hi_x, lo_x)
    for _ in range(60):
        mid = 0.5 * (lo_x + hi_x)
        feasible = _feasible(d1, d2, mid, a)
        lo_x = np.where(feasible, mid, lo_x)
        hi_x = np.where(feasible, hi_x, mid)
        if np.all(hi_x - lo_x <= 1e-9 * np.maximum(1.0, hi_x)):
            break
    return lo_x


def _feasible(d1: np.ndarray, d2: np.ndarray, x: np.ndarray, a: np.ndarray) -> np.ndarray:
    lo, hi = _acc_bounds(d1, d2, x, a)
    return lo <= hi + 1e-12


def time_path(path: SmoothPath, *, velocity: np.ndarray, acceleration: np.ndarray,
              sample_period_s: float = 0.01, grid_per_node: int = 20,
              limit_fraction: float = 0.98, ramp_nodes: float = 0.1) -> TimedPath:
    """See :func:`_time_path`; retimed with a smaller share of the limits until the sampled
    table itself stays within them (the grid keeps them, the samples in between may not)."""
    v = np.asarray(velocity, dtype=float)
    a = np.asarray(acceleration, dtype=float)
    fraction, grid = limit_fraction, grid_per_node
    for _ in range(8):
        timed = _time_path(path, velocity=v, acceleration=a, sample_period_s=sample_period_s,
                           grid_per_node=grid, limit_fraction=fraction, ramp_nodes=ramp_nodes)
        worst = max(float(np.max(np.abs(timed.qd) / v)), float(np.max(np.abs(timed.qdd) / a)))
        if worst <= 1.0:
            return timed
        # A finer grid (the samples fall between grid points) and a smaller share.
        fraction *= 0.995 / worst
        grid = min(4 * grid_per_node, 2 * grid)
    raise ReachplanError("the timed table could not be kept within the limits",
                         code="timing_failed")


def _time_path(path: SmoothPath, *, velocity: np.ndarray, acceleration: np.ndarray,
               sample_period_s: float, grid_per_node: int, limit_fraction: float,
               ramp_nodes: float) -> TimedPath:
    """Rest-to-rest, time-optimal timing of ``path`` under per-joint limits, sampled every
    ``sample_period_s`` (the last sample falls on the end of the motion).

    Args:
        velocity: rad/s per joint, ``(dof,)``.
        acceleration: rad/s^2 per joint, ``(dof,)``.
        grid_per_node: grid points of u per plan node (at least 100 in all).
        limit_fraction: share of each limit the profile may use on the grid.
        ramp_nodes: over this many nodes at each end the acceleration limit ramps up from
            zero (as a constant-jerk start would), so the motion starts and ends with zero
            velocity and (up to the first grid step's small remainder, rounded to zero in the
            table's end rows) zero acceleration.
    """
    dof = path.nodes.shape[1]
    v = _check_limits(velocity, dof, "velocity") * limit_fraction
    a = _check_limits(acceleration, dof, "acceleration") * limit_fraction
    if not (math.isfinite(sample_period_s) and 1e-4 <= sample_period_s <= 1.0):
        raise InvalidInputError("must lie in [0.0001, 1] s", field="sample_period_s")
    U = path.length_u
    K0 = max(100, int(grid_per_node * U))
    u = np.linspace(0.0, U, K0 + 1)
    d1 = path.evaluate(u, 1)
    d2 = path.evaluate(u, 2)
    # Where the path bends sharply for how fast it moves (|q''| / |q'| large), one grid step
    # would change the speed bound by more than it allows (the step map x -> x + 2 du u''
    # turns decreasing once 2 du |q''/q'| > 1): refine the grid there.
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(np.abs(d1) > 1e-12, np.abs(d2) / np.abs(d1), 0.0).max(axis=1)
    bend = np.maximum(ratio[:-1], ratio[1:]) * 2.0 * (U / K0)
    parts = np.clip(np.ceil(bend / 0.25), 1, 64).astype(int)
    if np.any(parts > 1):
        u = np.concatenate([np.linspace(u[i], u[i + 1], parts[i] + 1)[:-1]
                            for i in range(K0)] + [u[-1:]])
        d1 = path.evaluate(u, 1)
        d2 = path.evaluate(u, 2)
    K = len(u) - 1
    du = np.diff(u)
    mvc = _max_speed_curve(d1, d2, v, a)
    # The acceleration limit of each grid interval, ramped at the ends (at the interval's
    # middle, so the first interval still lets the motion start).
    middle = 0.5 * (u[:-1] + u[1:])
    # Cube root: with the acceleration limit growing as (distance)^(1/3) the start is that of
    # a constant-jerk ramp (u = j t^3 / 6 gives u'' = j (6 u / j)^(1/3)), which takes a short,
    # finite time; a linear ramp would take far longer to leave the start.
    ramp = np.clip(np.minimum(middle, U - middle) / max(ramp_nodes, 1e-9), 0.0, 1.0)
    ramp = ramp ** (1.0 / 3.0)

    # Backward: the largest square speed at each grid point from which the motion can still
    # brake into rest at the end (the "controllable" set). The braking bound u'' >= lo(x) is
    # the largest of per-joint affine functions alpha_k + beta_k x, so one step solves in
    # closed form: x (1 + 2 du beta_k) <= x_next - 2 du alpha_k for every joint k.
    moving = np.abs(d1) > 1e-12
    safe = np.where(moving, d1, 1.0)
    beta = np.where(moving, -d2 / safe, 0.0)
    reach = np.empty(K + 1)
    reach[K] = 0.0
    for i in range(K, 0, -1):
        h = du[i - 1]
        alpha = np.where(moving[i - 1], -(a * ramp[i - 1]) / np.abs(safe[i - 1]), -np.inf)
        slope = 1.0 + 2.0 * h * beta[i - 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            limit = np.where(moving[i - 1] & (slope > 0),
                             (reach[i] - 2.0 * h * alpha) / slope, np.inf)
            # And the hardest acceleration allowed, A / |q'| + beta x, must not take the
            # square speed below zero within the step (too fast to follow the path there).
            stall = np.where(moving[i - 1] & (slope < 0), -2.0 * h * alpha / -slope, np.inf)
        reach[i - 1] = min(mvc[i - 1], float(np.min(limit)), float(np.min(stall)))
    reach[0] = 0.0
    # Forward: accelerate as hard as allowed, never leaving the controllable set.
    x = np.empty(K + 1)
    x[0] = 0.0
    for i in range(K):
        _, hi = _acc_bounds(d1[i:i + 1], d2[i:i + 1], x[i:i + 1], a * ramp[i])
        x[i + 1] = max(0.0, min(reach[i + 1], x[i] + 2.0 * du[i] * float(hi[0])))
    speed = np.sqrt(np.maximum(x, 0.0))
    # Constant u'' between grid points: dt = 2 du / (speed_i + speed_{i+1}).
    dt = 2.0 * du / np.maximum(speed[:-1] + speed[1:], 1e-12)
    t_grid = np.concatenate([[0.0], np.cumsum(dt)])
    duration = float(t_grid[-1])
    if not math.isfinite(duration) or duration > MAX_DURATION_S:
        raise ReachplanError("the speed profile came to a standstill inside the path",
                             code="timing_failed")
    n = max(2, math.ceil(duration / sample_period_s) + 1)
    t = np.minimum(np.arange(n) * sample_period_s, duration)
    t[-1] = duration
    if n > 2 and t[-2] >= duration:
        t = t[:-1]
    seg = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, K - 1)
    tau = t - t_grid[seg]
    acc = (x[seg + 1] - x[seg]) / (2.0 * du[seg])
    us = np.clip(u[seg] + speed[seg] * tau + 0.5 * acc * tau**2, 0.0, U)
    ud = np.maximum(speed[seg] + acc * tau, 0.0)
    ud[0] = ud[-1] = 0.0
    q = path.evaluate(us)
    qd = path.evaluate(us, 1) * ud[:, None]
    qdd = path.evaluate(us, 1) * acc[:, None] + path.evaluate(us, 2) * (ud**2)[:, None]
    q[0], q[-1] = path.nodes[0], path.nodes[-1]
    qd[0] = qd[-1] = 0.0
    qdd[0] = qdd[-1] = 0.0
    return TimedPath(t=t, q=q, qd=qd, qdd=qdd, duration_s=duration)
