"""The certified cover of a motion: is a joint-space path free at every point, not only at
the configurations checked?

:class:`CollisionWorld` adds these checks to the world's queries at single configurations
(:class:`core.collision.state.StateQueries`). A path is measured by a bound on how far any
robot point moves along it (per joint: :attr:`~core.collision.state.StateQueries.motion_radii`;
direction-aware: the twist of each link, compiled in :mod:`core.collision._kernels`), and
covered by balls that configurations certify: the spheres' clearance bound, Coal's distances
or a margin check at a configuration certify the stretch within that clearance of it; the
rest is halved until it is shorter than the resolution.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable, Iterable

import numpy as np
import pinocchio as pin

from core.collision._kernels import (
    chain_arc,
    chain_clearance_bound,
    chain_speed_bounds,
    pair_weights,
)
from core.collision.revolved import RevolvedPair
from core.collision.state import StateQueries
from core.errors import InvalidInputError

__all__ = ["CollisionWorld"]


def _coarse_to_fine(n: int) -> list[int]:
    """The points ``1 .. n - 1`` that cut a stretch into ``n`` equal parts, coarse to fine:
    those whose index has the most factors of two first (4, 2, 6, then the odd ones, for
    ``n = 8``), in order among equals."""
    return sorted(range(1, n), key=lambda i: -(i & -i))


#: Where a path's plain probes go (:meth:`CollisionWorld._probe`), in eighths of its length.
_PROBES = tuple(_coarse_to_fine(8))


def _check_resolution(resolution_m: float) -> None:
    """A motion check's resolution must be a positive length."""
    if not (math.isfinite(resolution_m) and resolution_m > 0.0):
        raise InvalidInputError("must be a positive length in m", field="resolution_m")


def _remeasured(at: Callable[[float], tuple[float, np.ndarray]], marks: list[float],
                own: list[float]) -> Callable[[float], tuple[float, np.ndarray]]:
    """``at`` of a polyline whose rows lie at measures ``marks``, taken by another measure
    that reaches them at ``own``: both grow linearly along a segment."""
    last = len(own) - 2

    def at_own(v: float) -> tuple[float, np.ndarray]:
        i = max(0, min(bisect.bisect_right(own, v) - 1, last))
        span = own[i + 1] - own[i]
        f = 0.0 if span <= 0.0 else min(1.0, max(0.0, (v - own[i]) / span))
        return at(marks[i] + f * (marks[i + 1] - marks[i]))

    return at_own


class CollisionWorld(StateQueries):
    """Collision queries for ``robot`` among ``obstacles``: those at single configurations
    (:class:`~core.collision.state.StateQueries`, whose arguments it takes) and the certified
    checks of motions: :meth:`motion_is_free`, :meth:`path_is_free` and
    :meth:`path_collision`, :meth:`single_joint_motion_is_free` (the lattice's edges)."""

    #: Margins (m) of the certified motion checks, largest first: each halves the one before.
    CERTIFY_MARGINS_M: tuple[float, ...] = (0.16, 0.08, 0.04, 0.02, 0.01, 0.005, 0.0025)
    #: The largest margin a path's cover tries unless told otherwise (see :meth:`path_collision`).
    MAX_MARGIN_M = 0.01

    def single_joint_motion_is_free(self, x: np.ndarray, joint: int, delta: float, *,
                                    resolution_m: float, radii: np.ndarray | None = None,
                                    clear_ends: tuple[float, float] = (0.0, 0.0)) -> bool:
        """Is the motion of ``joint`` alone by ``delta`` from the free configuration ``x`` free?
        The end configuration is assumed checked; the motion is certified as by
        :meth:`path_is_free` with the exact per-axis bound (``single_joint_radii``) as its
        weight. ``clear_ends``: lower bounds on the clearance at ``x`` and at the end (m, as
        :meth:`clearance_bounds` gives them): no point moves farther than the per-axis bound
        times the angle, so the stretches that near either end need no check."""
        radius = (radii if radii is not None else self.single_joint_radii(x))[joint]
        _check_resolution(resolution_m)
        if self.static_collisions:
            return False
        # The one weighted segment of path_is_free, straight to its cover: the same measure
        # (the other joints' terms are zero) and the same checks, without the polyline's
        # layers, which cost a third of a lattice edge's check.
        a = np.asarray(x, dtype=float)
        y = a.copy()
        y[joint] += delta
        d = y - a
        scales = None
        if self._inverse_pair_radii is not None and self._n_self and radius > 0.0:
            # The self pairs this joint does not move apart from each other keep their
            # distance (infinite weight); the others move at most their own radius about it.
            # (The plain weights are 1 wherever the pair radii are derived: serial chains.)
            scales = np.maximum(1.0, float(radius) * self._inverse_pair_radii[joint])
        return self._segment_cover(a, d, abs(float(d[joint])) * float(radius), resolution_m,
                                   self.MAX_MARGIN_M, clear_ends, scales, moved=joint) is None

    def _pair_scales(self, steps: np.ndarray, measure: np.ndarray) -> np.ndarray | None:
        """The self pairs' weights for the cover of a polyline whose segments move the joints
        by ``steps`` ``(K - 1, dof)`` and are measured ``measure`` ``(K - 1,)`` (each a bound
        on every robot point's displacement, uniform along its segment): a pair moves
        relative to itself by at most ``sum_k pair_radii[k] |step_k|`` on a segment
        (:func:`core.collision.layout.self_pair_radii`), so its distance counts the least
        ratio of the measure to that, if more than 1 (infinite where no segment moves it).
        None where every weight stays the plain one, or the robot is not a serial chain."""
        radii = self._pair_radii
        if radii is None or not self._n_self:
            return None
        # Compiled (core.collision._kernels.pair_weights): this runs once per path. (The
        # plain weights are 1 wherever the pair radii are derived: serial chains.)
        weights, above = pair_weights(np.ascontiguousarray(steps, dtype=float),
                                      np.ascontiguousarray(measure, dtype=float), radii)
        return weights if above else None

    # ------------------------------------------------------------ certified motion checks
    def _speed_bounds(self, Y: np.ndarray, at: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """At configurations ``Y[at[n]]`` (``Y``: ``(M, dof)``), with the joints moving at
        ``rates[n]``: a bound on the speed of every robot point (if there are obstacles) and
        of every self pair's mover relative to the other geometry, ``(N,)``.

        A geometry's link moves with a twist ``(v, w)`` (world frame, linear part at the world
        origin: the joints carrying it, summed), so a point p of it at ``v + w x p``, at most
        ``|v + w x c| + r |w|`` within its bounding sphere (centre c, radius r); for a self
        pair the same with the difference of the two links' twists. Joints moving against
        each other cancel here, which the per-joint bound (:attr:`motion_radii`) cannot see.
        Compiled on the chain (:func:`core.collision._kernels.chain_speed_bounds`).
        """
        assert self._chain is not None and self._radii_arrays is not None
        return chain_speed_bounds(np.ascontiguousarray(Y, dtype=float),
                                  np.asarray(at, dtype=np.int64),
                                  np.ascontiguousarray(rates, dtype=float), bool(self._n_env),
                                  *self._chain.arrays, *self._radii_arrays,
                                  np.ascontiguousarray(self._self_cols, dtype=np.int64))

    def _arc(self, X: np.ndarray, loose: np.ndarray, tight: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The polyline ``X`` as rows ``Y``, a displacement bound ``s`` at each (m, from the
        first row) and each row's fractional index in ``X``: between two rows of ``Y`` no
        robot point moves, and no self pair's mover moves relative to the other geometry,
        by more than the difference in ``s``.

        Per segment the bound is the smaller of the per-joint one (:attr:`motion_radii`) and
        the direction-aware one: speeds from :meth:`_speed_bounds` at a few points of the
        segment, each holding within the curvature bound A
        (:func:`core.collision._kernels.curvature_bound`) times the distance to the point
        (between two points at speeds u0, u1, the speed is at most ``(u0 + u1 + A h) / 2`` over the
        interval h), on the segments flagged ``tight``; the
        others keep the per-joint bound ``loose`` (per segment), as every segment does on a
        robot the direction-aware bound is not derived for. Compiled on the chain
        (:func:`core.collision._kernels.chain_arc`, tested against the plain statement).
        """
        rows = np.arange(len(X), dtype=float)
        if not self._direction_aware:
            return X, np.concatenate([[0.0], np.cumsum(loose)]), rows
        assert self._chain is not None and self._radii_arrays is not None
        return chain_arc(np.ascontiguousarray(X, dtype=float),
                         np.ascontiguousarray(loose, dtype=float),
                         np.ascontiguousarray(tight, dtype=np.bool_), self._motion_radii,
                         bool(self._n_env), *self._chain.arrays, *self._radii_arrays,
                         np.ascontiguousarray(self._self_cols, dtype=np.int64))

    def _probe(self, X: np.ndarray, loose: np.ndarray, resolution_m: float) -> float | None:
        """Plain checks of the polyline ``X`` at its middle, quarters and eighths (by the
        per-joint measure ``loose`` at its rows), in that order: the fractional row index of
        the first one in collision, or None. Paths shorter than eight resolutions get none."""
        length = float(loose[-1])
        if length <= 8.0 * resolution_m:
            return None
        if len(X) == 2:
            # One segment (a connection): each probe made only when the one before it is
            # free, as np.interp and the general case below would place it, to the last bit.
            slope, a, d = 1.0 / length, X[0], X[1] - X[0]
            probes: Iterable[tuple[float, np.ndarray]] = (
                (row, a + row * d) for row in (slope * (k / 8.0 * length) for k in _PROBES))
        else:
            rows = np.arange(len(X), dtype=float)
            at = np.interp(np.array(_PROBES) / 8.0 * length, loose, rows)
            i = np.minimum(at.astype(int), len(X) - 2)
            probes = zip(at.tolist(), X[i] + (at - i)[:, None] * (X[i + 1] - X[i]),
                         strict=True)
        # Those the spheres hold clear of the obstacles need no check (a tiny cap: only the
        # sign matters; the kernel straight, as these configurations are made here). The
        # probes look for obstacles, which refuse most paths; the self pairs are left to the
        # cover that follows, which certifies every pair (on arms whose near self pairs the
        # spheres never hold apart, the UR10's, each probe would otherwise be a full check).
        # One at a time: most refused paths are found by the first or second probe, and the
        # bound of one configuration costs about a fifth of the batch of seven.
        arrays = self._bound_arrays
        for row, x in probes:
            if arrays is not None:
                self.bounds += 1
                if chain_clearance_bound(x, 1e-6, 1e-6, *arrays, self.margin_m,
                                         self._obstacles_only) >= 1e-6:
                    continue
            if not self._coal_free(x):
                return row
        return None

    def segment_screen(self, a: np.ndarray, b: np.ndarray, spacing_m: float) -> bool:
        """Plain checks of the straight motion from ``a`` to ``b`` (both known free) at
        evenly spaced points, no two neighbours farther apart than ``spacing_m`` by the
        per-joint measure (:attr:`motion_radii`), coarse to fine; a point the spheres hold
        clear needs no check. False at the first point in collision. Not a certificate:
        between the points the motion is not looked at (:meth:`path_is_free` certifies)."""
        if self.static_collisions:
            return False
        d = b - a
        length = float(np.abs(d) @ self._motion_radii)
        if length <= spacing_m:
            return True
        n = 1 << max(1, math.ceil(math.log2(length / spacing_m)))
        X = a + (np.array(_coarse_to_fine(n), dtype=float) / n)[:, None] * d
        # (-inf where the spheres' bound is not derived: every point then a check.)
        bounds = self.clearance_bounds(X, 1e-6, floor=1e-6).tolist()
        for x, bound in zip(X, bounds, strict=True):
            if bound < 1e-6 and not self._coal_free(x):
                return False
        return True

    def path_is_free(self, X: np.ndarray, *, resolution_m: float,
                     weights: np.ndarray | None = None, ends_free: bool = False,
                     max_margin_m: float = MAX_MARGIN_M) -> bool:
        """Is the joint-space polyline through the rows of ``X`` ``(K, dof)`` free?
        See :meth:`path_collision`."""
        return self.path_collision(X, resolution_m=resolution_m, weights=weights,
                                   ends_free=ends_free, max_margin_m=max_margin_m) is None

    def path_collision(self, X: np.ndarray, *, resolution_m: float,
                       weights: np.ndarray | None = None, ends_free: bool = False,
                       max_margin_m: float = MAX_MARGIN_M) -> float | None:
        """Where the joint-space polyline through the rows of ``X`` ``(K, dof)`` collides, as
        a fractional row index (``2.5``: halfway between rows 2 and 3), or None when free.
        The collision returned is the first one the check met, not necessarily the earliest.

        The path is measured by a bound ``s`` on robot-point displacement along it: with
        ``weights``, ``s = sum_k w_k |dx_k|`` (a single-joint move may pass that joint's exact
        radius); by default the direction-aware bound of :meth:`_arc`, never looser than the
        per-joint one (:attr:`motion_radii`, valid for any motion). A configuration that is free
        with every pair held ``m`` apart certifies the whole stretch within ``m`` of it in
        ``s``: no point there has moved by more than ``m`` (for a self pair, relative to the
        other geometry: the joints between the two carry the moved one). So the check covers
        the path with such balls, coarse to fine (a midpoint with the margin that would cover
        its whole interval, else the largest one of :attr:`CERTIFY_MARGINS_M` up to
        ``max_margin_m``, and the rest recursively). Where a margin check fails, the same
        point is checked without margin (a collision ends the check) and the interval is
        halved. An interval no longer than ``resolution_m`` between free configurations counts
        as free, as in :meth:`motion_is_free`: every point of the motion is then within
        ``resolution_m / 2`` of where it was at a free configuration, and elsewhere the motion
        keeps clear of everything. ``ends_free``: the first and last rows are known free (not
        re-checked).

        Large margins pay in open space, where they hold, and cost a wasted check near
        obstacles, where they fail: the planner's motions run close to the goal's clutter
        (default 0.01 m), a timed table's rows mostly through open space (0.04 m there).
        Where the world measures distances (:attr:`exact`, chains) there are no margin
        checks: a midpoint's clearance as Coal measures it (:meth:`exact_clearance`, up to
        half its interval) certifies its stretch, however near or far the obstacles are, and
        ``max_margin_m`` has no part.
        """
        _check_resolution(resolution_m)
        X = np.asarray(X, dtype=float)
        if self.static_collisions:
            return 0.0
        if not ends_free:
            for k in (len(X) - 1, 0):
                if not self.is_free(X[k], validate=False):
                    return float(k)
        if len(X) < 2:
            return None
        if weights is not None and len(X) == 2:
            d = X[1] - X[0]
            total = float(np.abs(d) @ np.asarray(weights, dtype=float))
            return self._segment_cover(X[0], d, total, resolution_m, max_margin_m,
                                       scales=self._pair_scales(d[None, :], np.array([total])))
        w = self._motion_radii if weights is None else np.asarray(weights, dtype=float)
        # (Row differences as np.diff makes them, without its call's overhead: a refused
        # connection costs little more than its bookkeeping.)
        per_segment = np.abs(X[1:] - X[:-1]) @ w
        # (One segment, a connection: its measure without cumsum's and concatenate's calls,
        # the same numbers.)
        s = (np.array([0.0, float(per_segment[0])]) if len(per_segment) == 1
             else np.concatenate([[0.0], np.cumsum(per_segment)]))
        # The direction-aware measure costs a few Jacobians per segment, which only pays where
        # the per-joint bound would need checks inside it: on paths longer than one ball of
        # the largest margin by that bound. A ball spans many short segments of a dense
        # polyline (a timed table's rows), so it is the whole path's length that decides,
        # and then every segment is measured so. And before it is computed, a path that
        # collides in the middle (most refused ones) is looked for by plain checks.
        long = float(s[-1]) > max(resolution_m, 2.0 * max_margin_m)
        if weights is None and self._direction_aware and long:
            hit = self._probe(X, s, resolution_m)
            if hit is not None:
                return hit
            X, s, rows = self._arc(X, per_segment, np.ones(len(per_segment), dtype=bool))
        else:
            rows = np.arange(len(X), dtype=float)
        if s[-1] <= resolution_m:
            return None

        # Plain floats and the row differences up front: this runs once per check.
        marks, places, steps = s.tolist(), rows.tolist(), X[1:] - X[:-1]
        last = len(marks) - 2

        def at(u: float) -> tuple[float, np.ndarray]:
            i = max(0, min(bisect.bisect_right(marks, u) - 1, last))
            span = marks[i + 1] - marks[i]
            f = 0.0 if span <= 0.0 else min(1.0, max(0.0, (u - marks[i]) / span))
            return places[i] + f * (places[i + 1] - places[i]), X[i] + f * steps[i]

        own = None
        if self._own_pairs and self._own_radii is not None:
            # The pairs certified on their own get their own measure along the polyline: a
            # pair moves relative to itself by at most sum_k pair_radii[k] |step_k| on a
            # segment, often much less than the segment's measure.
            own = np.abs(steps) @ self._own_radii
        return self._cover(float(s[-1]), at, resolution_m, max_margin_m,
                           scales=self._pair_scales(steps, s[1:] - s[:-1]), own_measure=own,
                           marks=marks, rows=X)

    def _segment_cover(self, a: np.ndarray, d: np.ndarray, total: float, resolution_m: float,
                       max_margin_m: float, clear_ends: tuple[float, float] = (0.0, 0.0),
                       scales: np.ndarray | None = None, moved: int | None = None
                       ) -> float | None:
        """:meth:`path_collision` of one weighted segment from ``a`` along ``d``, measured
        ``total``, with free ends (the lattice's edges): the same checks in the same order,
        without the polyline's bookkeeping, which costs as much as a check on a segment this
        short. ``clear_ends``: the measure that each end's known clearance covers;
        ``scales``: the self pairs' weights (:meth:`_pair_scales`); ``moved``: the one joint
        the segment turns, from a free ``a`` (its checks: :meth:`is_free_moved`)."""
        lo, hi = max(0.0, clear_ends[0]), total - max(0.0, clear_ends[1])
        if total <= resolution_m or hi <= lo:
            return None

        def at(u: float) -> tuple[float, np.ndarray]:
            f = min(1.0, max(0.0, u / total))
            return f, a + f * d

        return self._cover(total, at, resolution_m, max_margin_m, lo, hi, scales, moved=moved)

    def _cover(self, length: float, at: Callable[[float], tuple[float, np.ndarray]],
               resolution_m: float, max_margin_m: float, lo: float = 0.0,
               hi: float | None = None, scales: np.ndarray | None = None,
               own_measure: np.ndarray | None = None, marks: list[float] | None = None,
               moved: int | None = None, rows: np.ndarray | None = None) -> float | None:
        """The covering of :meth:`path_collision`: ``at(u)`` gives the fractional row index
        and the configuration at measure ``u`` in ``[0, length]``; only ``[lo, hi]`` needs
        covering (the rest is known clear; by default the whole path). ``scales``: the self
        pairs' weights for this path (:meth:`_pair_scales`): a pair the path moves less than
        its measure says certifies more of it, and one it cannot move (its relative pose the
        same as at the free ends) needs no certifying.

        Level by level (breadth first: the whole path coarse to fine, so a hit comes early),
        each level's midpoints first get the spheres' clearance bound
        (:meth:`clearance_bounds`, one call for the level): a midpoint with a positive bound
        is free, and the bound itself certifies the stretch within it, so in open space one
        bound covers as much as many margin checks. Where it does not cover the interval,
        Coal's distances for the pairs it could not hold apart (:meth:`exact_clearance`), or
        without them a margin check, may still cover more; where that is not positive either,
        the plain check decides."""
        # The self pairs certified on their own: left out here (infinite weight), each
        # covered after the rest, at its own weight (_pair_cover).
        own = self._own_pairs
        if own:
            base = self._self_scales if scales is None else scales
            own_weights = base[list(own)].tolist()
            scales = base.copy()
            scales[list(own)] = math.inf
        # The margin checks' levels, where the world does not measure distances (an edge's
        # cover runs a hundred times a plan: no need to make them otherwise).
        margins = () if self.exact else (
            tuple(m for m in self.CERTIFY_MARGINS_M if m <= max_margin_m + 1e-12)
            or self.CERTIFY_MARGINS_M[-1:])
        level = [(lo, length if hi is None else hi)]
        while level:
            level = [(a, b) for a, b in level if b - a > resolution_m]
            if not level:
                break
            points = [at(0.5 * (a + b)) for a, b in level]
            if len(level) == 1:  # a call of one costs half as much without the arrays
                bounds = [self.clearance_bound(points[0][1], 0.5 * (level[0][1] - level[0][0]),
                                               floor=0.0, self_scales=scales)]
            else:
                bounds = self.clearance_bounds(np.array([x for _, x in points]),
                                               np.array([0.5 * (b - a) for a, b in level]),
                                               floor=0.0, self_scales=scales).tolist()
            following: list[tuple[float, float]] = []
            for (a, b), (row, x), bound in zip(level, points, bounds, strict=True):
                c = 0.5 * (a + b)
                need = 0.5 * (b - a) - 0.5 * resolution_m  # leftovers this short count as free
                cover = bound if bound > 0.0 else 0.0
                if cover < need and need > 0.5 * resolution_m:
                    if self.exact:
                        # Coal's distances where the spheres fell short: they cover as far as
                        # the robot really keeps clear, up to the whole interval.
                        cover = max(cover, self.exact_clearance(x, need,
                                                                self_scales=scales))
                    else:
                        # The smallest margin that covers the interval, else the largest
                        # there is.
                        m = next((v for v in reversed(margins) if v >= need), margins[0])
                        if m > cover and self._free_with_margin(x, m):
                            cover = m
                if cover <= 0.0 and not (self._coal_free(x) if moved is None
                                         else self._coal_free_moved(x, moved)):
                    return row
                if cover >= need:
                    continue
                cover *= 1.0 - 1e-9
                if c - cover > a:
                    following.append((a, c - cover))
                if c + cover < b:
                    following.append((c + cover, b))
            level = following
        for j, pair in enumerate(own):
            if own_measure is not None and marks is not None:
                # A polyline (``marks``: its rows' measure): the pair covered in its own.
                # (The running sums in Python, once: the same sums as numpy's, in order,
                # at a seventh of its calls' cost on a connection's two rows.)
                knots = list(itertools.accumulate(own_measure[:, j].tolist(), initial=0.0))
                hit = self._pair_cover(pair, 1.0, _remeasured(at, marks, knots),
                                       resolution_m, 0.0, knots[-1], knots=knots, rows=rows)
            elif math.isfinite(own_weights[j]):
                hit = self._pair_cover(pair, own_weights[j], at, resolution_m, lo,
                                       length if hi is None else hi)
            else:
                continue
            if hit is not None:
                return hit
        return None

    def _pair_cover(self, pair: int, weight: float,
                    at: Callable[[float], tuple[float, np.ndarray]], resolution_m: float,
                    lo: float, hi: float, knots: list[float] | None = None,
                    rows: np.ndarray | None = None) -> float | None:
        """:meth:`_cover` of ``[lo, hi]`` for the self pair ``pair`` alone, whose distance
        counts ``weight`` times in the path's measure (:meth:`_pair_scales`): see
        :meth:`_stretch_cover`. ``knots``: the measures at which ``at`` reaches the rows of
        a polyline, ``rows`` ``(K, dof)``, from the first (``lo = 0``) to the last (``hi``);
        by default ``at`` runs straight from ``lo`` to ``hi``.

        A pair mapped over one joint (:mod:`core.collision.revolved`) is certified by its map
        on every segment whose two ends lie inside the same interval of the map (the joint's
        angle moves straight between them, so it stays inside): only its rest, where it has
        one, is covered there; the other segments are covered as any pair's."""
        mapped = self._revolved_of.get(pair)
        if mapped is None:
            return self._stretch_cover(weight, at, resolution_m, lo, hi,
                                       *self._pair_queries(pair))
        if knots is None or rows is None:
            marks = [lo, hi]
            angles = [float(at(u)[1][mapped.column]) for u in marks]
        else:
            marks, angles = knots, rows[:, mapped.column].tolist()
        side = [mapped.interval(angle) for angle in angles]
        pieces: list[tuple[float, float, bool]] = []
        for n in range(len(marks) - 1):
            held = side[n] is not None and side[n] == side[n + 1]
            if pieces and pieces[-1][2] == held:
                pieces[-1] = (pieces[-1][0], marks[n + 1], held)
            else:
                pieces.append((marks[n], marks[n + 1], held))
        for a, b, held in pieces:
            if held and mapped.rest is None:
                continue
            queries = self._rest_queries(pair, mapped) if held else self._pair_queries(pair)
            hit = self._stretch_cover(weight, at, resolution_m, a, b, *queries)
            if hit is not None:
                return hit
        return None

    def _pair_queries(self, pair: int) -> tuple[Callable[[np.ndarray], float],
                                                 Callable[[np.ndarray], bool]]:
        """A self pair's distance (as the distance model bounds it, placements updated at
        Pinocchio's ``q``) and its meshes' check, for :meth:`_stretch_cover`."""
        gm, gdata = self._distance_model, self._distance_data

        def distance(q: np.ndarray) -> float:
            pin.updateGeometryPlacements(self.model, self.data, gm, gdata, q)
            return self._bounding_distance(pair)

        return distance, lambda q: self._pair_touches(pair, q)

    def _rest_queries(self, pair: int, mapped: RevolvedPair
                      ) -> tuple[Callable[[np.ndarray], float], Callable[[np.ndarray], bool]]:
        """:meth:`_pair_queries` for a mapped pair's rest against the pair's other geometry:
        the rest's hull against the other's distance geometry (no distance where the rest
        has no hull), and the rest's triangles checked."""
        tiny = self._rest_distance.get(pair)

        def distance(q: np.ndarray) -> float:
            if tiny is None:
                return -math.inf
            pin.updateGeometryPlacements(self.model, self.data, tiny[0], tiny[1], q)
            return pin.computeDistance(tiny[0], tiny[1], 0).min_distance

        rest = self._rest_pairs[pair]

        def touches(q: np.ndarray) -> bool:
            self.checks += 1
            pin.updateGeometryPlacements(self.model, self.data, self._mapped_model,
                                         self._mapped_data, q)
            return bool(pin.computeCollision(self._mapped_model, self._mapped_data, rest))

        return distance, touches

    def _stretch_cover(self, weight: float, at: Callable[[float], tuple[float, np.ndarray]],
                       resolution_m: float, lo: float, hi: float,
                       distance: Callable[[np.ndarray], float],
                       touches: Callable[[np.ndarray], bool]) -> float | None:
        """:meth:`_cover` of ``[lo, hi]`` for one self pair (or a mapped pair's rest),
        through its ``distance`` (a lower bound, never more than the meshes' distance) and
        its meshes' check ``touches`` (both at Pinocchio's coordinates): where the distance
        keeps the pair apart, it certifies its stretch; the rest is halved, the meshes
        checked at each midpoint, and once a distance there certified nothing, checked at
        even points (:meth:`_pair_checks`), until no stretch between two checked points moves
        the pair by more than ``resolution_m`` (a measure of ``resolution_m`` times the
        weight). The same guarantee as the whole robot's cover, for this pair, at the cost of
        its own queries: a pair whose hulls or pieces overlap while its meshes keep a few
        millimetres apart (a UR5's base and upper arm) would otherwise bring the whole
        robot's cover down to the resolution, each point a check of every pair."""
        step = resolution_m * max(1.0, weight)
        slack = max(1.0, weight) * self.DISTANCE_SLACK_M
        # Each interval says whether its distance is worth asking: not next to a point
        # whose distance certified nothing (the pair is kept on its own where that is common).
        level = [(lo, hi, self.exact)]
        while level:
            following: list[tuple[float, float, bool]] = []
            for a, b, measure in level:
                if b - a <= step:
                    continue
                if not measure:
                    # Checks alone from here: evenly spaced, no two more than ``step`` apart
                    # (halving would leave up to twice as many), coarse to fine.
                    hit = self._pair_checks(touches, at, a, b, math.ceil((b - a) / step))
                    if hit is not None:
                        return hit
                    continue
                c = 0.5 * (a + b)
                row, x = at(c)
                need = 0.5 * (b - a) - 0.5 * step  # leftovers this short count as free
                q = self.robot.to_q(x)
                cover = 0.0
                if need > 0.5 * step:
                    self.distances += 1
                    cover = max(0.0, weight * distance(q) - slack)
                    measure = cover > 0.0
                if cover <= 0.0 and touches(q):
                    return row
                if cover >= need:
                    continue
                cover *= 1.0 - 1e-9
                if c - cover > a:
                    following.append((a, c - cover, measure))
                if c + cover < b:
                    following.append((c + cover, b, measure))
            level = following
        return None

    def _pair_checks(self, touches: Callable[[np.ndarray], bool],
                     at: Callable[[float], tuple[float, np.ndarray]],
                     a: float, b: float, n: int) -> float | None:
        """Check a self pair's meshes (``touches``) at the ``n - 1`` points that cut
        ``[a, b]`` into ``n`` equal stretches, coarse to fine (:func:`_coarse_to_fine`):
        where it is in contact, the fractional row index of the first point found; else
        None."""
        width = (b - a) / n
        for i in _coarse_to_fine(n):
            row, x = at(a + i * width)
            if touches(self.robot.to_q(x)):
                return row
        return None

    def _pair_touches(self, pair: int, q: np.ndarray) -> bool:
        """Do self pair ``pair``'s meshes touch at ``q`` (Pinocchio's coordinates)? One check."""
        self.checks += 1
        pin.updateGeometryPlacements(self.model, self.data, self._check_model, self._check_data,
                                     q)
        return bool(pin.computeCollision(self._check_model, self._check_data, pair))

    def motion_samples(self, x_from: np.ndarray, x_to: np.ndarray, *,
                       resolution_m: float) -> np.ndarray:
        """Configurations ``(K, dof)`` along the straight joint-space segment, both ends
        included, spaced so that no robot point moves more than ``resolution_m`` between two
        consecutive samples (bound: :attr:`motion_radii`)."""
        _check_resolution(resolution_m)
        a, b = self._check_dof(x_from), self._check_dof(x_to)
        sweep = float(np.dot(self._motion_radii, np.abs(b - a)))
        n = max(1, math.ceil(sweep / resolution_m))
        if n > 1_000_000:
            raise InvalidInputError("segment needs more than a million checks at this resolution",
                                    field="resolution_m")
        s = np.linspace(0.0, 1.0, n + 1)[:, None]
        return a + s * (b - a)

    def motion_is_free(self, x_from: np.ndarray, x_to: np.ndarray, *,
                       resolution_m: float) -> bool:
        """True when the straight joint-space motion from ``x_from`` to ``x_to`` (both ends
        included) is certified free by :meth:`path_is_free`.

        Every robot point stays within ``resolution_m / 2`` of where it was at a free
        configuration (and where margin checks certified the motion, clear of everything): a
        motion reported free comes no deeper than ``resolution_m / 2`` into anything, and with
        ``margin_m`` at least ``resolution_m / 2`` it touches no obstacle at all.
        """
        a, b = self._check_dof(x_from), self._check_dof(x_to)
        return self.path_is_free(np.array([a, b]), resolution_m=resolution_m)
