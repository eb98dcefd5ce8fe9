"""Time-optimal, rest-to-rest timing of a smoothed path under joint velocity and acceleration
limits.

The path q(u) (``core.motion.smoothing.SmoothPath``, u the node index) is followed with a speed
profile u(t). On a grid of u the square speed x = (du/dt)^2 is bounded by the velocity limits
(|q'_k| sqrt(x) <= v_k) and by the acceleration limits, which with u'' = dx/du / 2 read
|q'_k u'' + q''_k x| <= a_k. A forward pass accelerates as hard as the limits allow from rest,
a backward pass brakes into rest, and the smaller of the two is the fastest profile that keeps
every limit on the grid (the phase-plane method in its reachability form: the backward pass
computes, per grid point, the largest speed from which rest at the end can still be reached,
the forward pass accelerates within it; between grid points the acceleration of u is
constant). The limits are met with a small margin
(``limit_fraction``) so that the sampled table, checked afterwards, stays within them.

That profile switches its acceleration abruptly (bang-bang), so the path speed is then passed
through a moving average of width ``tau`` (a finite-impulse-response filter, as motion
controllers use to limit jerk): the filtered position is u_f(t) = (1/tau) integral of u over
[t - tau, t], its speed (u(t) - u(t - tau)) / tau and its acceleration (u'(t) - u'(t - tau)) /
tau. The filtered motion keeps the path, ends exactly where the unfiltered one did, takes tau
longer, has continuous acceleration and a jerk bounded by the change of u'' over tau, and
starts and ends with velocity and acceleration exactly zero (u' is zero before the start and
after the end). tau is two sample periods at least, and long enough for the jerk limits where
they are given; the sampled table is checked against every limit and retimed until it keeps
them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from core.errors import InvalidInputError, ReachplanError
from core.motion._kernels import max_speed_curve, speed_profile
from core.motion.smoothing import SmoothPath

__all__ = ["MAX_DURATION_S", "TimedPath", "table_jerk", "time_path"]

#: A profile slower than this has stalled (a numerical standstill), not planned a motion.
MAX_DURATION_S = 3600.0

#: A sampled table that breaks a limit by more than this factor is refused, not retimed: the
#: grid does not see the curve there (one that creeps through nodes where it barely moves;
#: smoothed plans break theirs by 1.4 times at most), and a share cut by the factor would
#: make the whole table that much slower. The pipeline times such a path in parts.
MAX_EXCESS = 4.0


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


def table_jerk(t: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """The jerk a controller following the table meets: the change of qdd from one row to the
    next over their time step, ``(N - 1, dof)``."""
    return np.diff(qdd, axis=0) / np.diff(t)[:, None]


def _check_limits(limits: np.ndarray, dof: int, field: str) -> np.ndarray:
    limits = np.asarray(limits, dtype=float)
    if limits.shape != (dof,) or not np.all(np.isfinite(limits)) or not np.all(limits > 0):
        raise InvalidInputError(f"expected {dof} positive finite values", field=field)
    return limits


def _max_speed_curve(d1: np.ndarray, d2: np.ndarray, v: np.ndarray, a: np.ndarray
                     ) -> np.ndarray:
    """Largest square speed x at each grid point that the velocity limits allow
    (|q'_k| sqrt(x) <= v_k) and the acceleration limits leave room for: some u'' with
    |q'_k u'' + q''_k x| <= a_k for every joint k.

    A moving joint allows u'' in [-c_k - b_k x, c_k - b_k x] (c_k = a_k / |q'_k|,
    b_k = q''_k / q'_k); two such intervals overlap while (b_j - b_i) x <= c_i + c_j, so the
    largest x is the least (c_i + c_j) / |b_i - b_j| over pairs of moving joints, in closed
    form. A joint standing still (a cusp: q' zero up to rounding, of either sign) leaves u''
    free but needs |q''_k| x <= a_k.

    Compiled per grid point (:func:`core.motion._kernels.max_speed_curve`, tested against
    this statement in NumPy): the arrays of all joint pairs at every grid point cost more
    than the rest of the profile.
    """
    return max_speed_curve(np.ascontiguousarray(d1, dtype=float),
                           np.ascontiguousarray(d2, dtype=float),
                           np.ascontiguousarray(v, dtype=float),
                           np.ascontiguousarray(a, dtype=float))


@dataclass(frozen=True)
class _Profile:
    """The unfiltered profile: grid ``u`` ``(K + 1,)``, square speed ``x``, grid times."""

    u: np.ndarray
    x: np.ndarray
    t: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])

    @functools.cached_property
    def _intervals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Speed at the grid points, u'' in each interval, and the integral of u up to each
        grid point (u is quadratic in each interval's own time)."""
        u, x = self.u, self.x
        speed = np.sqrt(np.maximum(x, 0.0))
        acc = (x[1:] - x[:-1]) / (2.0 * np.diff(u))
        dt = np.diff(self.t)
        area = u[:-1] * dt + speed[:-1] * dt**2 / 2.0 + acc * dt**3 / 6.0
        return speed, acc, np.concatenate([[0.0], np.cumsum(area)])

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position u, speed u' and the integral of u from 0, at times ``t`` (any reals: at
        rest at u = 0 before the start and at the end after it)."""
        u, tg = self.u, self.t
        K = len(u) - 1
        speed, acc, cum = self._intervals
        T = self.duration_s
        tc = np.clip(t, 0.0, T)
        seg = np.clip(np.searchsorted(tg, tc, side="right") - 1, 0, K - 1)
        r = tc - tg[seg]
        pos = np.minimum(u[seg] + speed[seg] * r + 0.5 * acc[seg] * r**2, u[-1])
        vel = np.maximum(speed[seg] + acc[seg] * r, 0.0)
        integral = (cum[seg] + u[seg] * r + speed[seg] * r**2 / 2.0 + acc[seg] * r**3 / 6.0
                    + u[-1] * np.maximum(t - T, 0.0))
        before, after = t <= 0.0, t >= T
        pos = np.where(before, 0.0, np.where(after, u[-1], pos))
        vel = np.where(before | after, 0.0, vel)
        integral = np.where(before, 0.0, integral)
        return pos, vel, integral


def time_path(path: SmoothPath, *, velocity: np.ndarray, acceleration: np.ndarray,
              jerk: np.ndarray | None = None, sample_period_s: float = 0.01,
              grid_per_node: int = 20, limit_fraction: float = 0.98,
              ramp_nodes: float = 0.0) -> TimedPath:
    """Rest-to-rest timing of ``path`` within per-joint velocity, acceleration and (where
    given) jerk limits, sampled every ``sample_period_s``; see the module docstring.

    The jerk limits hold for the table as a controller follows it: the change of ``qdd``
    from one row to the next over their time step (:func:`table_jerk`).
    The table is retimed with a smaller share of the limit it broke, a finer grid or a
    longer filter until it keeps them all (the grid keeps them, the samples in between may
    not); one that breaks a limit more than :data:`MAX_EXCESS` times over is refused.

    Args:
        velocity, acceleration, jerk: per joint, ``(dof,)``: rad/s, rad/s^2, rad/s^3.
        grid_per_node: grid points of u per plan node (at least 100 in all).
        limit_fraction: share of each limit the profile may use on the grid at first.
        ramp_nodes: over this many nodes at each end the acceleration limit ramps up from
            zero (as a constant-jerk start would); 0: none, the filter smooths the ends.
    """
    dof = path.nodes.shape[1]
    v = _check_limits(velocity, dof, "velocity")
    a = _check_limits(acceleration, dof, "acceleration")
    j = None if jerk is None else _check_limits(jerk, dof, "jerk")
    if not (math.isfinite(sample_period_s) and 1e-4 <= sample_period_s <= 1.0):
        raise InvalidInputError("must lie in [0.0001, 1] s", field="sample_period_s")
    # Shares of the velocity and acceleration limits the profile may use, and the filter's
    # width: a jerk limit is met by trading between the last two (the filter's jerk is about
    # the acceleration swing over its width, so halving one or doubling the other halves it).
    vshare = ashare = limit_fraction
    grid = grid_per_node
    window = 2.0 * sample_period_s
    profile: _Profile | None = None
    for attempt in range(16):
        if profile is None:
            profile = _profile(path, velocity=v * vshare, acceleration=a * ashare,
                               grid_per_node=grid, ramp_nodes=ramp_nodes)
        timed = _sample(path, profile, sample_period_s, window)
        worst_v = float(np.max(np.abs(timed.qd) / v))
        worst_a = float(np.max(np.abs(timed.qdd) / a))
        worst = max(worst_v, worst_a)
        worst_jerk = 0.0
        if j is not None:
            worst_jerk = float(np.max(np.abs(table_jerk(timed.t, timed.qdd)) / j))
        if worst <= 1.0 and worst_jerk <= 1.0:
            return timed
        if worst_jerk > 1.0:
            # The filter's jerk is about the acceleration swing over its width: lower the
            # acceleration share by x and widen the filter by r / x (r: the excess). With the
            # profile's duration T growing as sqrt(x) (acceleration-bound motion) and the
            # filter adding its width w, T sqrt(x) + w r / x is least at
            # x = (2 w r / T)^(2/3); x = 1 (the filter alone) while that is below 1.
            r = 1.05 * worst_jerk
            x = max(1.0, (2.0 * window * r / profile.duration_s) ** (2.0 / 3.0))
            window *= r / x
            if x > 1.0:
                ashare /= x
                profile = None
            if attempt >= 8:
                # What the path's own bends add (its higher derivatives times powers of the
                # speed) falls with the speed only.
                vshare *= 0.95
                profile = None
        if worst > MAX_EXCESS:
            raise ReachplanError("the timed table broke its limits between the timing's grid "
                                 f"points {worst:.0f} times over", code="timing_failed")
        if worst > 1.0:
            # A finer grid (the samples fall between grid points) and a smaller share of the
            # limit the samples broke, that one only: most excesses are accelerations where
            # the filter averages the path speed's changes over a stretch whose bend changes
            # faster (a velocity share lowered with them made those tables up to 12% longer,
            # no fewer retimings).
            if worst_v > 1.0:
                vshare *= 0.995 / worst_v
            if worst_a > 1.0:
                ashare *= 0.995 / worst_a
            grid = min(4 * grid_per_node, 2 * grid)
            profile = None
    raise ReachplanError("the timed table could not be kept within the limits",
                         code="timing_failed")


def _profile(path: SmoothPath, *, velocity: np.ndarray, acceleration: np.ndarray,
             grid_per_node: int, ramp_nodes: float) -> _Profile:
    """The time-optimal, rest-to-rest profile of ``path`` on a grid of u under the given
    per-joint limits (already the share the caller allows)."""
    v, a = velocity, acceleration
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
        # Interval i split into parts[i] equal pieces, all at once.
        first = np.repeat(np.arange(K0), parts)
        k = np.arange(len(first)) - np.repeat(np.cumsum(parts) - parts, parts)
        u = np.concatenate([u[first] + k * (np.diff(u) / parts)[first], u[-1:]])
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
    ramp = np.ones(K)
    if ramp_nodes > 0.0:
        ramp = np.clip(np.minimum(middle, U - middle) / ramp_nodes, 0.0, 1.0) ** (1.0 / 3.0)

    # Backward: the largest square speed at each grid point from which the motion can still
    # brake into rest at the end (the "controllable" set). The braking bound u'' >= lo(x) is
    # the largest of per-joint affine functions alpha_k + beta_k x (alpha_k = -A_k / |q'_k|,
    # beta_k = -q''_k / q'_k, A_k the interval's acceleration limit), so one step solves in
    # closed form: x (1 + 2 du beta_k) <= x_next - 2 du alpha_k for every joint k; and the
    # hardest acceleration allowed, A / |q'| + beta x, must not take the square speed below
    # zero within the step (too fast to follow the path there). Forward: accelerate as hard as
    # allowed, never leaving the controllable set: the largest u'' at square speed x is
    # min_k (A_k / |q'_k| + beta_k x) over the moving joints; a joint standing still (a cusp)
    # allows no x with |q''_k| x above its limit. Both passes carry one number from grid
    # point to grid point, a compiled loop (core.motion._kernels.speed_profile), since a NumPy
    # call per step costs more than the arithmetic.
    x = speed_profile(np.ascontiguousarray(d1, dtype=float), np.ascontiguousarray(d2, dtype=float),
                      np.ascontiguousarray(du), np.ascontiguousarray(a, dtype=float),
                      np.ascontiguousarray(ramp, dtype=float), mvc)
    speed = np.sqrt(np.maximum(x, 0.0))
    # Constant u'' between grid points: dt = 2 du / (speed_i + speed_{i+1}).
    dt = 2.0 * du / np.maximum(speed[:-1] + speed[1:], 1e-12)
    t_grid = np.concatenate([[0.0], np.cumsum(dt)])
    duration = float(t_grid[-1])
    if not math.isfinite(duration) or duration > MAX_DURATION_S:
        raise ReachplanError("the speed profile came to a standstill inside the path",
                             code="timing_failed")
    return _Profile(u=u, x=x, t=t_grid)


def _sample(path: SmoothPath, profile: _Profile, period: float, window: float) -> TimedPath:
    """The profile through the moving average of width ``window`` (s), sampled every
    ``period`` s (the last sample on the end of the motion)."""
    duration = profile.duration_s + window
    n = max(2, math.ceil(duration / period) + 1)
    t = np.minimum(np.arange(n) * period, duration)
    t[-1] = duration
    if n > 2 and t[-2] >= duration:
        t = t[:-1]
    pos, vel, integral = profile.at(t)
    pos_w, vel_w, integral_w = profile.at(t - window)
    us = np.clip((integral - integral_w) / window, 0.0, profile.u[-1])
    ud = np.maximum((pos - pos_w) / window, 0.0)
    udd = (vel - vel_w) / window
    # At the last row the window lies wholly after the end (t - window = T up to rounding):
    # speed and acceleration are exactly zero there, as at the first row.
    ud[-1] = udd[-1] = 0.0
    d1 = path.evaluate(us, 1)
    q = path.evaluate(us)
    qd = d1 * ud[:, None]
    qdd = d1 * udd[:, None] + path.evaluate(us, 2) * (ud**2)[:, None]
    q[0], q[-1] = path.nodes[0], path.nodes[-1]
    return TimedPath(t=t, q=q, qd=qd, qdd=qdd, duration_s=duration)
