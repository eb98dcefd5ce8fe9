"""Self pairs two turning joints apart, mapped over one of them: a state check that skips
their meshes where a proof says they keep apart.

A self pair's relative placement depends on the joints between its two geometries. Where
there are two, both turning, one geometry sits beside one of them: the joint it hangs from,
or, for the geometry up the chain, the first joint below it. That joint's axis is fixed in the
geometry's own frame, and the geometry turned about it sweeps a solid of revolution that holds
it at every angle of the joint: the pair of that solid and the other geometry no longer depends
on the joint, only on the other one. A stack of cylinders about the axis holds the solid (per
slab along the axis, the farthest corner of any triangle that reaches into the slab: a
triangle's points are never farther from the axis than its farthest corner). Over the other
joint's range, the stack's distance ``d`` to the other geometry (Coal, the meshes' own
triangles) at an angle certifies every angle within ``d / R``, where R bounds how fast the
joint moves either side's points (their farthest distance from its axis); intervals are halved
until certified or too narrow (:data:`MIN_WIDTH_RAD`). Where the stack keeps apart, so do the
geometry's triangles it holds.

A geometry that is round about its axis but for a bump (a UR5's base and its cable outlet) would
sweep the bump all the way round: its triangles farther from the axis than a core radius stay
out of the stack and are kept as a small mesh of their own, the rest, checked against the other
geometry as any pair is (the rest's triangles are the geometry's, so where they touch, the
geometry does). A few core radii (quantiles of the triangles' distance from the axis) and both
ways to sweep are tried at a few angles, and the one certified that touches at the fewest of
them for the fewest triangles left out.

So a state check leaves the pair's meshes out wherever its angle lies inside a certified
interval and checks the rest instead, and the pair's meshes as before elsewhere: the verdicts
are the meshes' (:class:`core.collision.state.StateQueries`). A motion's cover certifies such
a pair's stretch as far as the angle stays inside its interval and the rest keeps clear
(:class:`core.collision.cover.CollisionWorld`). Made once per collision model and limits, for
the pairs a world certifies on their own (:func:`core.collision.hulls.loose_pairs`): on the
UR5 its base and upper arm (the whole range of the shoulder's lift certified, 23 of the base's
578 triangles left out) and its forearm and second wrist.
"""

from __future__ import annotations

import bisect
import math
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from core.collision.apart import _ancestors, _from_axis, _points
from core.collision.hulls import (
    SAMPLES,
    _hull_of,
    _obb_mesh,
    distance_model,
    mesh_triangles,
    per_collision_model,
    robot_hulls,
    spans_volume,
)
from core.collision.pairs import plain_geometry_data
from core.model.kinematics import Chain

if TYPE_CHECKING:
    from core.model.robot import Robot

__all__ = ["RevolvedPair", "near_pairs", "revolved_pairs"]

#: Slabs of the stack of cylinders along the axis, each at least this thick (m).
SLABS = 12
MIN_SLAB_M = 1e-4
#: Intervals of the angle narrower than this (rad) are not halved again.
MIN_WIDTH_RAD = 0.005
#: Where the stack touches at an interval's middle, intervals this many times the least
#: width are not halved again either (most of such an interval touches).
TOUCH_WIDTHS = 8
#: Distances measured to certify a pair's map before it is left as it stands.
MAX_EVALUATIONS = 600
#: Core radii tried: these quantiles of the triangles' distance from the axis.
CORE_QUANTILES = (1.0, 0.95, 0.8)
#: Angles at which each way to sweep and core radius is tried before the best is certified.
ESTIMATE_POINTS = 48
#: A map is kept only where it certifies at least this share of the angle's range.
MIN_COVERED = 0.5
#: Per triangle left out of the stack, the score counts this share of the range as lost.
REST_WEIGHT = 0.5
#: A side is not turned where its stack would hold more than this many times its box's
#: volume: a long link turned about a crossing axis sweeps a disc.
MAX_SWELL = 3.0
#: Taken off Coal's distances before they certify (m), as in the world's cover.
_SLACK_M = 1e-5
#: A self pair is near (:func:`near_pairs`) where its hulls come within this distance (m)
#: of each other at more than :data:`NEAR_SHARE` of :data:`NEAR_SAMPLES` seeded
#: configurations (the first of those the hulls' own tests draw; on a Centauro, 200 of them
#: took a second).
NEAR_M = 0.02
NEAR_SHARE = 0.5
NEAR_SAMPLES = 50

#: Guards the maps kept per collision model.
_lock = threading.Lock()


@dataclass(frozen=True)
class RevolvedPair:
    """A self pair mapped over one joint. ``first``, ``second``: the pair's geometries (robot
    collision model indices); ``turned``: the one swept about its joint; ``column``: the
    joint (coordinate) the map is over; ``starts``/``ends``: the certified intervals of its
    angle, sorted, disjoint; ``covered``: their share of the range mapped; ``rest``: the
    turned geometry's triangles left out of the stack (a mesh for collision checks, in the
    geometry's own frame), None where none is; ``rest_hull``: their hull for distances,
    None where Coal has none (the rest then certifies no stretch of a motion)."""

    first: int
    second: int
    turned: int
    column: int
    starts: tuple[float, ...]
    ends: tuple[float, ...]
    covered: float
    rest: Any | None
    rest_hull: Any | None

    @property
    def other(self) -> int:
        return self.second if self.turned == self.first else self.first

    def interval(self, angle: float) -> int | None:
        """The index of the certified interval that holds ``angle`` strictly inside it, or
        None."""
        i = bisect.bisect_right(self.starts, angle) - 1
        return i if i >= 0 and self.starts[i] < angle < self.ends[i] else None

    def slack(self, angle: float) -> float:
        """How far (rad) ``angle`` lies inside a certified interval: every angle nearer than
        that is certified; 0 where it lies in none."""
        i = self.interval(angle)
        return 0.0 if i is None else min(angle - self.starts[i], self.ends[i] - angle)


def _to_z(axis: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis to the unit ``axis``."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    s, c = float(np.linalg.norm(v)), float(z @ axis)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k * ((1.0 - c) / s**2)


@dataclass(frozen=True)
class _Sweep:
    """One geometry of a pair and the joint it is swept about: the axis (origin and unit
    direction in the geometry's joint frame), the geometry's triangles (vertices in that
    frame) and each triangle's span along the axis and farthest corner from it."""

    geometry: int
    joint: int  # the joint swept about (its angle drops out)
    remaining: int  # the other joint between the pair: the map's
    origin: np.ndarray
    axis: np.ndarray
    local: np.ndarray  # the mesh's vertices in its own frame
    triangles: np.ndarray
    low: np.ndarray
    high: np.ndarray
    radius: np.ndarray

    @classmethod
    def around(cls, geometry: int, joint: int, remaining: int, origin: np.ndarray,
               axis: np.ndarray, local: np.ndarray, placed: np.ndarray,
               triangles: np.ndarray) -> _Sweep:
        """The sweep of a mesh (``local`` its vertices in its own frame, ``placed`` the same
        in the joint frame, ``triangles`` ``(T, 3)``) about the axis through ``origin`` along
        the unit ``axis`` (joint frame)."""
        rel = placed - origin
        along = rel @ axis
        away = np.linalg.norm(rel - np.outer(along, axis), axis=1)
        span = along[triangles]
        return cls(geometry=geometry, joint=joint, remaining=remaining, origin=origin,
                   axis=axis, local=local, triangles=triangles, low=span.min(axis=1),
                   high=span.max(axis=1), radius=away[triangles].max(axis=1))

    def stack(self, core: float) -> list[tuple[Any, pin.SE3]]:
        """Cylinders (shape and placement in the joint frame) that hold every triangle
        whose farthest corner lies within ``core`` of the axis, swept about it."""
        keep = self.radius <= core
        low, high, radius = self.low[keep], self.high[keep], self.radius[keep]
        if not len(radius):
            return []
        # (A mesh flat across the axis still gets slabs of some thickness.)
        bottom, top = float(low.min()), float(high.max())
        pad = max(0.0, 0.5 * (MIN_SLAB_M * SLABS - (top - bottom)))
        edges = np.linspace(bottom - pad, top + pad, SLABS + 1)
        reach = np.zeros(SLABS)
        first = np.clip(np.searchsorted(edges, low, side="right") - 1, 0, SLABS - 1)
        last = np.clip(np.searchsorted(edges, high, side="left") - 1, first, SLABS - 1)
        for a, b, r in zip(first.tolist(), last.tolist(), radius.tolist(), strict=True):
            reach[a:b + 1] = np.maximum(reach[a:b + 1], r)
        turn = _to_z(self.axis)
        out = []
        for n in range(SLABS):
            if reach[n] <= 0.0:
                continue
            centre = self.origin + self.axis * 0.5 * (edges[n] + edges[n + 1])
            out.append((coal.Cylinder(float(reach[n]), float(edges[n + 1] - edges[n])),
                        pin.SE3(turn, centre)))
        return out


def _sweeps(robot: Robot, chain: Chain, first: int, second: int) -> list[_Sweep]:
    """The ways to sweep one of the pair's geometries: those whose mesh the swept stack
    would not swell past :data:`MAX_SWELL` times its box."""
    model, geom = robot.model, robot.collision_model
    objs = geom.geometryObjects[first], geom.geometryObjects[second]
    up = [_ancestors(model, o.parentJoint) for o in objs]
    only = ([j for j in up[0] if j not in up[1]], [j for j in up[1] if j not in up[0]])
    joints = only[0] + only[1]
    if len(joints) != 2 or any(robot.joint_kinds[j - 1].value == "prismatic" for j in joints):
        return []
    out = []
    for side, g in enumerate((first, second)):
        obj, own, other = objs[side], only[side], only[1 - side]
        if not isinstance(obj.geometry, coal.BVHModelBase) or not obj.geometry.num_tris:
            continue
        if own:  # the joint it hangs from: its axis through the frame's origin
            joint, origin, axis = own[0], np.zeros(3), np.asarray(chain.axes[own[0]])
        else:  # the first joint below it, placed in its frame
            joint = other[-1]
            placement = model.jointPlacements[joint]
            origin = np.asarray(placement.translation, dtype=float)
            axis = np.asarray(placement.rotation) @ np.asarray(chain.axes[joint])
        vertices, triangles = mesh_triangles(obj.geometry)
        placed = (vertices @ np.asarray(obj.placement.rotation).T
                  + np.asarray(obj.placement.translation))
        sweep = _Sweep.around(g, joint, next(j for j in joints if j != joint), origin, axis,
                              vertices, placed, triangles)
        extent = placed.max(axis=0) - placed.min(axis=0)
        box = float(np.prod(np.maximum(extent, 1e-3)))
        whole = sweep.stack(float(sweep.radius.max()))
        swept = sum(math.pi * c.radius**2 * 2.0 * c.halfLength for c, _ in whole)
        if whole and swept <= MAX_SWELL * box:  # (none where the mesh lies on the axis)
            out.append(sweep)
    return out


def _probe(robot: Robot, chain: Chain, sweep: _Sweep, other: int,
           stack: list[tuple[Any, pin.SE3]]
           ) -> tuple[Callable[[float], float], float, float, float]:
    """The distance of ``stack`` (one of ``sweep``'s) to geometry ``other`` (less the slack)
    as a function of the remaining joint's angle; how fast that joint can close it (m/rad);
    the angle's range within the limits."""
    model, geom = robot.model, robot.collision_model
    turned, partner = geom.geometryObjects[sweep.geometry], geom.geometryObjects[other]
    pair = pin.GeometryModel()
    ids = [pair.addGeometryObject(pin.GeometryObject(f"slab{n}", turned.parentJoint,
                                                     turned.parentFrame, placement, shape))
           for n, (shape, placement) in enumerate(stack)]
    # The other geometry twice: its hull (a cheap lower bound per slab) and its triangles.
    shapes = (robot_hulls(robot).get(other), partner.geometry)
    sides = [pair.addGeometryObject(pin.GeometryObject(f"other{m}", partner.parentJoint,
                                                       partner.parentFrame, partner.placement,
                                                       shape))
             for m, shape in enumerate(shapes) if shape is not None]
    for side in sides:
        for n in ids:
            pair.addCollisionPair(pin.CollisionPair(n, side))
    n_slabs = len(ids)
    bounded = len(sides) == 2
    data, gdata = model.createData(), plain_geometry_data(pair)
    column = sweep.remaining - 1
    x = np.array(robot.reference, dtype=float)
    pin.forwardKinematics(model, data, robot.to_q(x))
    pin.updateGeometryPlacements(model, data, pair, gdata)
    # How fast the joint moves the two sides about its axis: by the other geometry's
    # points, or by the stack's (each cylinder within its bounding sphere).
    joint = data.oMi[sweep.remaining]
    origin = np.asarray(joint.translation)
    axis = np.asarray(joint.rotation) @ np.asarray(chain.axes[sweep.remaining])
    moved = data.oMi[partner.parentJoint]
    partner_points = (_points(partner) @ np.asarray(moved.rotation).T
                      + np.asarray(moved.translation))
    by_other = _from_axis(partner_points, origin, axis)
    by_stack = max((_from_axis(np.asarray(gdata.oMg[n].translation)[None, :], origin, axis)
                    + math.hypot(shape.radius, shape.halfLength)
                    for n, (shape, _) in zip(ids, stack, strict=True)), default=0.0)
    rate = max(min(by_other, by_stack), 1e-9)

    def distance(angle: float) -> float:
        x[column] = angle
        pin.updateGeometryPlacements(model, data, pair, gdata, robot.to_q(x))
        if not bounded:
            return min(pin.computeDistance(pair, gdata, p).min_distance
                       for p in range(n_slabs)) - _SLACK_M
        # The triangles' distance slab by slab, nearest hull first, until a hull's bound
        # reaches the least distance found (no slab after it can come nearer).
        hulls = sorted((pin.computeDistance(pair, gdata, p).min_distance, p)
                       for p in range(n_slabs))
        best = math.inf
        for bound, p in hulls:
            if bound >= best:
                break
            best = min(best, pin.computeDistance(pair, gdata, n_slabs + p).min_distance)
        return best - _SLACK_M

    lower, upper = robot.limits_around(robot.reference)
    return distance, rate, float(lower[column]), float(upper[column])


def _estimate(probe: tuple[Callable[[float], float], float, float, float]) -> float:
    """The share of :data:`ESTIMATE_POINTS` evenly spread angles where the stack keeps
    apart: what a map of it could certify at most, about."""
    distance, _, lo, hi = probe
    width = (hi - lo) / ESTIMATE_POINTS
    return sum(distance(lo + (n + 0.5) * width) > 0.0
               for n in range(ESTIMATE_POINTS)) / ESTIMATE_POINTS


def _certify(probe: tuple[Callable[[float], float], float, float, float]
             ) -> tuple[list[tuple[float, float]], float]:
    """The intervals of the angle where the stack keeps apart from the other geometry,
    certified, and their share of the range."""
    distance, rate, lo, hi = probe
    found: list[tuple[float, float]] = []
    todo = [(lo, hi)]
    evaluations = 0
    while todo and evaluations < MAX_EVALUATIONS:
        a, b = todo.pop()
        c = 0.5 * (a + b)
        d = distance(c)
        evaluations += 1
        if d > 0.0 and rate * 0.5 * (b - a) < d:
            found.append((a, b))
            continue
        if b - a < MIN_WIDTH_RAD or (d <= 0.0 and b - a < TOUCH_WIDTHS * MIN_WIDTH_RAD):
            continue
        todo += [(c, b), (a, c)]
    found.sort()
    return found, sum(b - a for a, b in found) / max(hi - lo, 1e-12)


def _merged(intervals: Iterable[tuple[float, float]]) -> tuple[list[float], list[float]]:
    starts: list[float] = []
    ends: list[float] = []
    for a, b in intervals:
        if ends and a <= ends[-1] + 1e-12:
            ends[-1] = max(ends[-1], b)
        else:
            starts.append(a)
            ends.append(b)
    return starts, ends


def _mapped(robot: Robot, chain: Chain, first: int, second: int) -> RevolvedPair | None:
    """The best map of the pair, None where none certifies :data:`MIN_COVERED` of its range.
    Each way to sweep a geometry and each core radius gets a coarse estimate
    (:func:`_estimate`, scored by the share it leaves uncovered and the triangles it leaves
    out of the stack); only the best is certified."""
    options = []
    for sweep in _sweeps(robot, chain, first, second):
        other = second if sweep.geometry == first else first
        for core in sorted({float(np.quantile(sweep.radius, q)) for q in CORE_QUANTILES},
                           reverse=True):
            stack = sweep.stack(core)
            if not stack:
                continue
            probe = _probe(robot, chain, sweep, other, stack)
            share = float(np.mean(sweep.radius > core))
            options.append(((1.0 - _estimate(probe)) + REST_WEIGHT * share, sweep, core,
                            probe))
    if not options:
        return None
    _, sweep, core, probe = min(options, key=lambda o: o[0])
    intervals, covered = _certify(probe)
    if covered < MIN_COVERED:
        return None
    left = sweep.radius > core
    rest = rest_hull = None
    if np.any(left):
        kept = sweep.triangles[left]
        used = np.unique(kept)
        index = np.full(len(sweep.local), -1, dtype=np.int64)
        index[used] = np.arange(len(used))
        rest = _obb_mesh(sweep.local[used], index[kept])
        corners = sweep.local[used]
        rest_hull = _hull_of(corners) if spans_volume(corners) else None
    starts, ends = _merged(intervals)
    return RevolvedPair(first=first, second=second, turned=sweep.geometry,
                        column=sweep.remaining - 1, starts=tuple(starts), ends=tuple(ends),
                        covered=covered, rest=rest, rest_hull=rest_hull)


def near_pairs(robot: Robot) -> frozenset[tuple[int, int]]:
    """The self pairs (geometry indices of the robot's collision model) whose hulls (the
    geometries themselves where they are not meshes) come within :data:`NEAR_M` of each other
    at more than :data:`NEAR_SHARE` of :data:`NEAR_SAMPLES` configurations drawn (seeded)
    within the limits: those whose check costs every state check a narrow
    phase (a UR arm's forearm and second wrist, 1-2 cm apart at every posture). Found once
    per collision model."""
    geom = robot.collision_model

    def make() -> frozenset[tuple[int, int]]:
        if not len(geom.collisionPairs):
            return frozenset()
        hulls = distance_model(geom, robot_hulls(robot))
        model, data, gdata = robot.model, robot.model.createData(), plain_geometry_data(hulls)
        lower, upper = robot.limits_around(robot.reference)
        near = np.zeros(len(geom.collisionPairs))
        drawn = np.random.default_rng(0).uniform(lower, upper, size=(SAMPLES, robot.dof))
        for x in drawn[:NEAR_SAMPLES]:
            pin.updateGeometryPlacements(model, data, hulls, gdata, robot.to_q(x))
            near += [pin.computeDistance(hulls, gdata, k).min_distance < NEAR_M
                     for k in range(len(geom.collisionPairs))]
        return frozenset((p.first, p.second) for p, n in zip(geom.collisionPairs,
                                                             near.tolist(), strict=True)
                         if n > NEAR_SHARE * NEAR_SAMPLES)

    return per_collision_model(geom, "near pairs", make)


def revolved_pairs(robot: Robot, pairs: Iterable[tuple[int, int]]
                   ) -> dict[tuple[int, int], RevolvedPair]:
    """The maps of those of ``pairs`` (geometry indices of the robot's collision model) that
    have one, by pair. Made once per collision model, limits and pair (a robot whose limits
    lie within those already mapped reuses them)."""
    chain = Chain.of(robot)
    if chain is None:
        return {}
    geom = robot.collision_model
    lower, upper = robot.limits_around(robot.reference)
    kept = per_collision_model(geom, "revolved", list)
    wanted = sorted(set(pairs))
    with _lock:
        for lo, hi, maps in kept:
            if np.all(lower >= lo) and np.all(upper <= hi) and all(p in maps for p in wanted):
                return {p: m for p in wanted if (m := maps[p]) is not None}
        maps = {p: _mapped(robot, chain, *p) for p in wanted}
        kept.append((lower, upper, maps))
    return {p: m for p, m in maps.items() if m is not None}
