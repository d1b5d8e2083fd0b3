"""The collision pre-flight: would a planned path bring the arm into itself, the floor or a fixed box?

The robot's own collision geometry (the URDF's <collision> elements) is loaded
with Pinocchio into a coal GeometryModel, each mesh as the convex hulls of its
parts, as PyBullet collides them; the gripper's fingers are the hull of every
opening they can have, so that a path is safe however the gripper moves
meanwhile. The floor is the plane z = 0 of the arm's base frame, and each
fixed box of the scene a coal box. Pairs that are checked: every arm link
with the floor (except the links before the first joint, which stand on it),
with each fixed box, and with every other link more than two moving joints
away that is not part of the same hand (the rule of the simulator's alarms).

A path is walked by conservative advancement: at each checked configuration
the distance of every pair is computed, and the next configuration is as far
along as the pair nearest its limit allows, from a bound of how far any point
of a link can move for a given turn of the joints. So no contact between two
checked configurations is missed, and a path far from everything costs a few
queries. The safety margin (profile `planner.collision_margin`) is the
closest two checked things may come; a pair that is already closer at the
start of a motion (the arm stopped near the floor) may move apart, not closer.

A PTP move's path, one straight line in joint space, is first given a cheaper
proof: from the distances at its start and its end (and, for the pairs that
need it, at its middle, quarters and eighths) and the bound on how far each
pair can approach along the line, every pair is shown to stay clear of its
limit all the way (for the pairs with the floor, the bound leaves out a first
joint that turns about a vertical axis: it moves nothing up or down). A line
the proof does not clear is walked by the steps of any path, in plain floats
(numpy's overhead on a few dozen pairs was most of the pre-flight's time): a
refusal is the walk's, the same configuration, pair and distance. A sampled
path (a linear or circular move: straight lines in joint space between its
samples) is given the same proof, each pair's travel bound between two of its
points summed over the lines between them, before the general walk.

Boxes that are not fixed are objects to pick: the gripper may touch them and
they move, so they are not part of the pre-flight (the simulator's alarms
watch them). Everything here is in metres and radians; the messages in mm.
"""

from __future__ import annotations

import functools
import math
import os
from bisect import bisect_right
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from mciscript.planner.batch_fk import revolute_axis
from mciscript.planner.kinematics import ModelError, urdf_path
from mciscript.profile import RobotProfile
from mciscript.quiet import quiet

# Between two checked configurations no point moves more than a pair's spare clearance, nor less
# than this: a pair that moves along its limit is checked at least every RESOLUTION of motion.
RESOLUTION = 1e-3  # m
# A pair closer than the margin at the start may not come closer than this much below where it was.
START_TOLERANCE = 1e-4  # m
# The proof that a PTP move is clear (CollisionModel._line_clear) counts each distance it computes
# as this much shorter than it is: coal's GJK stops within a relative 1e-6 of the true distance,
# a few micrometres at an arm's few metres.
PROOF_SLACK = 1e-4  # m
PROOF_HALVINGS = 3  # the proof looks at the move's end, then its middle, quarters and eighths
# A line the walk would start across in steps shorter than half the proof's finest piece (of the
# line's length) is left to the walk: some pair is too close for its travel for the proof to
# clear it.
PROOF_MIN_STEP = 2.0 ** -(PROOF_HALVINGS + 1)
FINGER_OPENINGS = 5  # samples of the gripper's travel, for the hull of a revolute finger's sweep
CYLINDER_SIDES = 24  # a cylinder's points, for a finger's hull (circumscribed: never smaller)
MAX_CHECKS = 20000  # configurations per path; a path that needs more is refused as too long to check
# A line whose travel bound is longer than this may need MAX_CHECKS steps: not for the proof.
PROOF_MAX_TRAVEL = MAX_CHECKS * RESOLUTION / 2  # m


@dataclass(frozen=True)
class Collision:
    """The first checked configuration of a path that comes too close: where (s) and what."""

    s: float
    first: str
    second: str
    distance: float  # mm; 0 or less: they touch
    margin: float  # mm


class CollisionModel:
    """The arm's collision geometry, the floor and the fixed boxes, and the pairs to check."""

    def __init__(self, profile: RobotProfile, boxes=(), margin: float = 0.0):
        """boxes: objects with name, size (mm), position (mm, arm base frame) and yaw (degrees)."""
        self.margin = margin / 1000.0
        full, full_geometry = _load(profile)
        arm = [j.urdf_name for j in profile.joints]
        locked = [i for i in range(1, full.njoints) if full.names[i] not in arm]
        self.model, geometry = _reduced(full, full_geometry, locked, pin.neutral(full))
        self.index = np.array([self.model.joints[self.model.getJointId(n)].idx_q for n in arm])
        self.geometry = pin.GeometryModel()
        self.names: list[str] = []
        fingers = list(profile.gripper.joints) if profile.gripper else []
        parts_of = [self._add_link(full, full_geometry, geometry, locked, n, fingers)
                    for n in range(len(geometry.geometryObjects))]
        moving = [n for n, obj in enumerate(full_geometry.geometryObjects) if obj.parentJoint != 0]
        floor = self._add("the floor", 0, pin.SE3.Identity(), coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0))
        obstacles = [floor] + [self._add_box(box) for box in boxes]
        pairs = [(part, obstacle) for obstacle in obstacles for n in moving for part in parts_of[n]]
        hand = _hand_geometry(full, full_geometry, profile.flange_frame)
        for a in moving:
            for b in moving:
                if a < b and not _touch_by_design(full, full_geometry, a, b, hand):
                    pairs += [(pa, pb) for pa in parts_of[a] for pb in parts_of[b]]
        for a, b in pairs:
            self.geometry.addCollisionPair(pin.CollisionPair(a, b))
        self.pairs = pairs
        self.data = self.model.createData()
        self.geometry_data = self.geometry.createData()
        self._walk_queries = _Queries(self.geometry_data)
        self._results = self._walk_queries.results
        # The proof's queries go to data of their own: coal warm-starts a pair's query from its
        # last one, so a walk that follows a proof that failed computes what it would without it.
        self._proof_queries = _Queries(self.geometry.createData())
        # Per pair and joint: metres a point of the pair can move, relative to the other, per radian.
        # A joint up the chain of both moves them together: it does not change their distance.
        radius = self._reach_bounds()
        chains = [self._chain(obj.parentJoint) for obj in self.geometry.geometryObjects]
        self._reach = np.array([(radius[a] + radius[b]) * ~(chains[a] & chains[b]) for a, b in pairs])
        self._joint_reach = self._reach[:, self.index].T  # (joint, pair): per radian of each arm joint
        self._proof_reach = self._floor_turns_left_out(self._joint_reach, [b == floor for _, b in pairs], arm)

    # ---- building ---------------------------------------------------------------------------

    def _add_link(self, full, full_geometry, geometry, locked, n: int, fingers) -> list[int]:
        """The shapes of collision element n (a finger: the hull of its sweep); their indices."""
        source, obj = full_geometry.geometryObjects[n], geometry.geometryObjects[n]
        if full.names[source.parentJoint] in fingers:
            shapes = [(pin.SE3.Identity(), _hull(self._finger_sweep(full, full_geometry, locked, n, fingers)))]
        else:
            shapes = [(obj.placement, shape) for shape in _shapes(obj)]
        return [self._add(_link_name(source.name), obj.parentJoint, placement, shape) for placement, shape in shapes]

    def _add_box(self, box) -> int:
        placement = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, math.radians(box.yaw)), np.array(box.position) / 1000.0)
        return self._add(box.name, 0, placement, coal.Box(*(np.array(box.size) / 1000.0)))

    def _add(self, name: str, joint: int, placement: pin.SE3, shape) -> int:
        self.names.append(name)
        obj = pin.GeometryObject(f"{name}#{len(self.names)}", joint, placement, shape)
        return self.geometry.addGeometryObject(obj)

    def _finger_sweep(self, full, full_geometry, locked, n: int, fingers) -> np.ndarray:
        """The points of finger geometry n at every opening, in the frame of the joint it rides on."""
        points = []
        q = pin.neutral(full)
        ids = [full.getJointId(f) for f in fingers]
        for k in range(FINGER_OPENINGS):
            for j in ids:
                i = full.joints[j].idx_q
                q[i] = full.lowerPositionLimit[i] + (full.upperPositionLimit[i] - full.lowerPositionLimit[i]) * k / (FINGER_OPENINGS - 1)
            _, geometry = _reduced(full, full_geometry, locked, q)
            obj = geometry.geometryObjects[n]
            points.append(_points(obj.geometry) @ obj.placement.rotation.T + obj.placement.translation)
        return np.vstack(points)

    def _floor_turns_left_out(self, reach: np.ndarray, with_floor: list[bool], arm: list[str]) -> np.ndarray:
        """The reach without, for the pairs with the floor, the joints that turn about a fixed
        vertical axis (a first joint standing on the floor): such a turn keeps every point at its
        height, so it cannot bring anything nearer the floor. (For the proof only: the walk's
        steps stay those of the reach it always had.)"""
        reach = reach.copy()
        data = self.model.createData()
        for k, name in enumerate(arm):
            joint = self.model.getJointId(name)
            axis = revolute_axis(self.model, data, joint)
            if self.model.parents[joint] == 0 and axis is not None:
                vertical = self.model.jointPlacements[joint].rotation @ axis
                if abs(abs(vertical[2]) - 1.0) < 1e-12:
                    reach[k, with_floor] = 0.0
        return reach

    def _chain(self, joint: int) -> np.ndarray:
        """Per q index: is that joint this one or up the chain from it?"""
        chain = np.zeros(self.model.nq, dtype=bool)
        while joint:
            chain[self.model.joints[joint].idx_q] = True
            joint = self.model.parents[joint]
        return chain

    def _reach_bounds(self) -> list[np.ndarray]:
        """For each geometry, per joint of the arm, the farthest any of its points can be from that
        joint's axis: the joint origins down the chain, plus the geometry's own extent."""
        model = self.model
        bounds = []
        for obj in self.geometry.geometryObjects:
            bound = np.zeros(model.nq)
            joint = obj.parentJoint
            if joint:
                extent = float(np.max(np.linalg.norm(_points(obj.geometry) @ obj.placement.rotation.T
                                                      + obj.placement.translation, axis=1)))
                length = extent
                while joint:
                    prismatic = "P" in model.joints[joint].shortname()  # moves points 1 m per m
                    bound[model.joints[joint].idx_q] = 1.0 if prismatic else length
                    length += float(np.linalg.norm(model.jointPlacements[joint].translation))
                    joint = model.parents[joint]
            bounds.append(bound)
        return bounds

    # ---- checking ---------------------------------------------------------------------------

    def _q(self, joints_deg) -> np.ndarray:
        q = np.zeros(self.model.nq)
        q[self.index] = np.radians(joints_deg)
        return q

    def distances(self, joints_deg) -> np.ndarray:
        """The distance of every pair (m; negative: they overlap) at one configuration."""
        pin.computeDistances(self.model, self.data, self.geometry, self.geometry_data, self._q(joints_deg))
        return np.array([r.min_distance for r in self._results])

    def check_path(self, path) -> Collision | None:
        """The first configuration of a path (planner/paths.py) that comes too close, or None."""
        if not self.pairs:  # a URDF without collision elements
            return None
        if getattr(path, "samples", None) is None:  # a JointPath: one straight line
            return self._check_line(path.start, path.end)
        knots = _knots(path)
        joints = np.radians(np.array([q for _, q in knots]))
        self._place_rad(self._walk_queries, joints[0].tolist())  # as _distances_at(joints, 0, 0.0)
        d = [r.min_distance for r in self._results]
        path_knots = self._knots_checked(knots, joints, d)
        if not path_knots.active or self._path_clear(path_knots):
            return None
        return self._walk_path(knots, joints, np.array(d))

    def _knots_checked(self, knots, joints: np.ndarray, d: list[float]) -> _Knots:
        """The path for the proof, with the general walk's broad phase (in plain floats; its
        travel bounds summed over the pieces at once: the same up to rounding, a bound either
        way)."""
        turned = abs(joints[1:] - joints[:-1])
        total = turned.sum(axis=0)
        travel = total.dot(self._joint_reach).tolist()
        margin, limit, active = self.margin, [], []
        for p, (v, t) in enumerate(zip(d, travel)):
            here = v - START_TOLERANCE  # already closer at the start: no closer
            if here > margin:
                here = margin
            limit.append(here)
            if v - t <= here + RESOLUTION:
                active.append(p)
        return _Knots([s for s, _ in knots], joints, turned, self._proof_reach, total.dot(self._proof_reach).tolist(),
                      travel, d, limit, active)

    def _walk_path(self, knots, joints: np.ndarray, d: np.ndarray) -> Collision | None:
        """The general walk of a path from its start's distances d (already computed)."""
        positions = np.array([s for s, _ in knots])
        # travel[k, p]: how far pair p can have moved towards each other from the start to knot k (m).
        steps = np.abs(np.diff(joints, axis=0)) @ self._joint_reach
        travel = np.vstack([np.zeros(len(self.pairs)), np.cumsum(steps, axis=0)])
        limit = np.minimum(self.margin, d - START_TOLERANCE)  # already closer at the start: no closer
        # Broad phase: a pair whose clearance at the start exceeds all it can travel along the
        # path stays clear throughout and never limits a step (its reach is past the end); it is
        # left out of the distance calls for this path (its last distance stands, above its limit).
        safe = np.flatnonzero(d - travel[-1] > limit + RESOLUTION)
        for p in safe:
            self.geometry_data.deactivateCollisionPair(int(p))
        try:
            active = [int(p) for p in np.flatnonzero(d - travel[-1] <= limit + RESOLUTION)]
            return self._walk(joints, positions, travel, d, limit, active)
        finally:
            for p in safe:
                self.geometry_data.activateCollisionPair(int(p))

    def _walk(self, joints, positions, travel, d, limit, active) -> Collision | None:
        segment, f = 0, 0.0
        d = d.copy()
        results = self._results
        last = len(positions) - 1
        for _ in range(MAX_CHECKS):
            segment, f = _advance(travel, segment, f, np.maximum(d - limit, RESOLUTION))
            self._place(joints, segment, f)
            for p in active:
                d[p] = results[p].min_distance
            close = d < limit
            if close.any():
                worst = int(np.argmax(close))
                a, b = self.pairs[worst]
                s = positions[segment] + f * (positions[min(segment + 1, last)] - positions[segment])
                return Collision(float(s), self.names[a], self.names[b], float(d[worst]) * 1000.0, self.margin * 1000.0)
            if segment >= last:
                return None
        raise OverflowError(f"the path needs more than {MAX_CHECKS} collision checks")

    def _distances_at(self, joints: np.ndarray, segment: int, f: float) -> np.ndarray:
        self._place(joints, segment, f)
        return np.fromiter((r.min_distance for r in self._results), float, len(self.pairs))

    # ---- one straight line in joint space (a PTP move) ---------------------------------------

    def _check_line(self, start, end) -> Collision | None:
        """check_path for the straight joint-space line from start to end (degrees): the general
        walk's start and broad phase for its two knots; then the line proven clear (_line_clear),
        or walked as the general walk would, in plain floats (_walk_line)."""
        j0, j1 = [math.radians(v) for v in start], [math.radians(v) for v in end]  # as np.radians
        turns = np.array([[abs(b - a) for a, b in zip(j0, j1)]])  # as np.abs(np.diff(...)): the same matmul
        travel = (turns @ self._joint_reach)[0]
        self._place_rad(self._walk_queries, [a + 0.0 * (b - a) for a, b in zip(j0, j1)])  # as _distances_at(0, 0.0)
        d = np.array([r.min_distance for r in self._results])
        limit = np.minimum(self.margin, d - START_TOLERANCE)  # the general walk's broad phase
        active = np.flatnonzero(d - travel <= limit + RESOLUTION).tolist()
        if not active:  # every pair is clear by the broad phase: the walk's one step finds nothing
            return None
        line = _Line(j0, j1, travel.tolist(), d.tolist(), limit.tolist(), active)
        if self._line_clear(line, (turns @ self._proof_reach)[0].tolist()):
            return None
        try:
            return self._walk_line(line)
        finally:
            self._walk_queries.compute_only(range(len(self.pairs)))  # as the general walk expects

    def _walk_line(self, line: _Line) -> Collision | None:
        """_walk and _advance on one segment, over the pairs the broad phase left: every step and
        comparison in the same arithmetic on the same numbers (a pair cleared by the broad phase
        never limits a step nor comes close, so it is left out of both)."""
        queries = self._walk_queries
        queries.compute_only(line.active)
        watched = [(p, queries.results[p], line.travel[p], line.limit[p]) for p in line.active]
        f, following = 0.0, _advance_line(0.0, line.travel, line.d, line.limit, line.active)
        for _ in range(MAX_CHECKS):
            at_end = following is None
            if at_end:
                self._place_rad(queries, line.end)
            else:
                f = following
                self._place_rad(queries, line.at(f))
            fraction = math.inf
            for p, result, total, limit in watched:  # in pair order: the first one too close is named
                d = result.min_distance
                if d < limit:
                    a, b = self.pairs[p]
                    return Collision(1.0 if at_end else f, self.names[a], self.names[b], d * 1000.0, self.margin * 1000.0)
                here = f * total  # the next step, as _advance_line
                reach = here + max(d - limit, RESOLUTION)
                if total > reach:
                    step = (reach - here) / (total - here)
                    if step < fraction:
                        fraction = step
            if at_end:
                return None
            following = None if fraction == math.inf else f + fraction * (1.0 - f)
        raise OverflowError(f"the path needs more than {MAX_CHECKS} collision checks")

    def _line_clear(self, line: _Line, travel: list[float]) -> bool:
        """_proven_clear for one straight line in joint space (a PTP move): between two fractions
        a and b of the line a pair's travel bound is its bound for the whole line (travel: per
        pair, _proof_reach's, at most the walk's) times b - a."""
        return self._proven_clear(line, travel, lambda p, a, b: travel[p] * (b - a))

    def _path_clear(self, path: _Knots) -> bool:
        """_proven_clear for a path of straight lines between knots (a linear or circular move's
        samples): a pair's travel bound between two points is the sum of its bounds over the
        pieces between them (path.proof_travel). The walk's steps may each be limited by another
        pair, each step a pair's RESOLUTION of travel at least: the active pairs' travel bounds,
        added up, bound how many steps it takes."""
        if sum(path.travel[p] for p in path.active) > PROOF_MAX_TRAVEL:
            return False
        return self._proven_clear(path, path.proof_total, path.proof_travel)

    def _proven_clear(self, line, travel: list[float], between) -> bool:
        """A proof that no pair the broad phase left comes within its limit anywhere on the line
        (a _Line or _Knots). Along it a pair's distance changes by at most its travel bound over
        the part moved, between(p, a, b) from a to b (fractions, or s), so between two points a and
        b it stays above (d_a + d_b - between(p, a, b)) / 2; a pair that neither the start's
        distance alone (travel: per pair, the bound over the whole line) nor this from the line's
        ends clears is looked at in the middle of the piece, up to PROOF_HALVINGS times. Every
        distance counts PROOF_SLACK less than computed, and a pair is cleared only above zero,
        not only above its limit: so every distance the walk would compute is above its limit,
        and the walk, whose steps are at least RESOLUTION of travel, ends within MAX_CHECKS: True
        means it would accept the line. False: not proven (the walk decides)."""
        d, limit, walk_travel = line.d, line.limit, line.travel
        need = [0.0] * len(d)
        pairs = []  # those the start's distance alone does not clear
        for p in line.active:
            need[p] = max(limit[p], 0.0) + PROOF_SLACK
            if not d[p] > need[p] or walk_travel[p] > PROOF_MAX_TRAVEL:
                return False
            if max(d[p] - limit[p], RESOLUTION) < PROOF_MIN_STEP * walk_travel[p]:
                return False  # the walk's first step would be shorter than PROOF_MIN_STEP
            if not d[p] - travel[p] > need[p]:
                pairs.append(p)
        if not pairs:
            return True
        end = self._proof_distances(line.end, pairs)
        return self._piece_clear(line, between, need, 0.0, d, 1.0, end, pairs, PROOF_HALVINGS)

    def _piece_clear(self, line, between, need: list[float], a: float, da: list[float], b: float,
                     db: list[float], pairs: list[int], halvings: int) -> bool:
        """_proven_clear on the piece of the line from a to b, with the pairs' distances there."""
        left = [p for p in pairs if not (da[p] + db[p] - between(p, a, b)) / 2.0 > need[p]]
        if not left:
            return True
        if not halvings:
            return False
        m = (a + b) / 2.0
        dm = self._proof_distances(line.at(m), left)
        if not all(dm[p] > need[p] for p in left):
            return False
        return (self._piece_clear(line, between, need, a, da, m, dm, left, halvings - 1)
                and self._piece_clear(line, between, need, m, dm, b, db, left, halvings - 1))

    def _proof_distances(self, joints_rad: list[float], pairs: list[int]) -> list[float]:
        """The distances of these pairs at a configuration (radians), by pair index (the others NaN)."""
        queries = self._proof_queries
        queries.compute_only(pairs)
        self._place_rad(queries, joints_rad)
        results, distances = queries.results, [math.nan] * len(self.pairs)
        for p in pairs:
            distances[p] = results[p].min_distance
        return distances

    def _place_rad(self, queries: _Queries, joints_rad: list[float]) -> None:
        """The distances of the pairs the queries compute, at a configuration (radians, profile order)."""
        q = np.zeros(self.model.nq)
        q[self.index] = joints_rad
        pin.computeDistances(self.model, self.data, self.geometry, queries.geometry_data, q)

    # ---- any path -------------------------------------------------------------------------------

    def _place(self, joints: np.ndarray, segment: int, f: float) -> None:
        """The distances of the active pairs at a point of the path, into geometry_data."""
        q = np.zeros(self.model.nq)
        if segment >= len(joints) - 1:
            q[self.index] = joints[-1]
        else:
            q[self.index] = joints[segment] + f * (joints[segment + 1] - joints[segment])
        pin.computeDistances(self.model, self.data, self.geometry, self.geometry_data, q)


class _Queries:
    """Distance queries into one GeometryData: the pairs computeDistances computes (all, when it
    is made), and each pair's result, held once (a lookup by index in Pinocchio's data costs as
    much as a distance query; the elements are references, updated by every computeDistances)."""

    def __init__(self, geometry_data):
        self.geometry_data = geometry_data
        self.results = list(geometry_data.distanceResults)
        self.computed = set(range(len(self.results)))

    def compute_only(self, pairs) -> None:
        """Let computeDistances compute these pairs only (switching as few as needed)."""
        wanted = set(pairs)
        data = self.geometry_data
        for p in self.computed - wanted:
            data.deactivateCollisionPair(p)
        for p in wanted - self.computed:
            data.activateCollisionPair(p)
        self.computed = wanted


@dataclass(frozen=True)
class _Line:
    """A straight line in joint space being checked: its ends (radians), and per pair the travel
    bound over the whole line, the distance at the start and the limit (m); the pairs the broad
    phase left."""

    start: list[float]
    end: list[float]
    travel: list[float]
    d: list[float]
    limit: list[float]
    active: list[int]

    def at(self, f: float) -> list[float]:
        """The joints a fraction f along (as the general walk's _place computes them)."""
        return [a + f * (b - a) for a, b in zip(self.start, self.end)]


class _Knots:
    """A path of straight lines in joint space being checked (paths.SampledPath): the knots' s and
    joints (radians); per pair the proof's and the walk's travel bounds over the whole path, the
    distance at the start and the limit (m); the pairs the broad phase left. A pair's proof travel
    bound from the start to each knot is computed when the proof first needs it."""

    def __init__(self, positions, joints: np.ndarray, turned: np.ndarray, proof_reach: np.ndarray,
                 proof_total: list[float], travel, d, limit, active):
        self.positions, self._joints, self._turned, self._proof_reach = positions, joints, turned, proof_reach
        self.proof_total, self.travel, self.d, self.limit, self.active = proof_total, travel, d, limit, active
        self._rows: list[list[float]] | None = None
        self._knot_proof: list[list[float]] | None = None

    @property
    def end(self) -> list[float]:
        return self._joints[-1].tolist()

    def _piece(self, s: float) -> tuple[int, float]:
        """The piece that s is on, and how far along it."""
        k = min(max(bisect_right(self.positions, s) - 1, 0), len(self.positions) - 2)
        a, b = self.positions[k], self.positions[k + 1]
        return k, (s - a) / (b - a)

    def at(self, s: float) -> list[float]:
        if self._rows is None:
            self._rows = self._joints.tolist()
        k, f = self._piece(s)
        return [a + f * (b - a) for a, b in zip(self._rows[k], self._rows[k + 1])]

    def proof_travel(self, p: int, a: float, b: float) -> float:
        """Pair p's proof travel bound from s = a to s = b."""
        if self._knot_proof is None:
            steps = (self._turned @ self._proof_reach).tolist()
            self._knot_proof = knot = [[0.0] * len(self.d)]
            for row in steps:
                knot.append([t + v for t, v in zip(knot[-1], row)])
        return self._proof_at(p, b) - self._proof_at(p, a)

    def _proof_at(self, p: int, s: float) -> float:
        k, f = self._piece(s)
        t0, t1 = self._knot_proof[k][p], self._knot_proof[k + 1][p]
        return t0 + f * (t1 - t0)


def _advance_line(f: float, travel: list[float], d: list[float], limit: list[float], active: list[int]) -> float | None:
    """_advance on a path of one segment, from the fraction f: the next fraction, or None when
    the end is within every pair's budget. (The travel to f is f * travel exactly, as _advance's
    0 + f * (travel - 0).)"""
    fraction = math.inf
    for p in active:
        total = travel[p]
        here = f * total
        reach = here + max(d[p] - limit[p], RESOLUTION)
        if total > reach:
            step = (reach - here) / (total - here)
            if step < fraction:
                fraction = step
    return None if fraction == math.inf else f + fraction * (1.0 - f)


def _advance(travel: np.ndarray, segment: int, f: float, budget: np.ndarray) -> tuple[int, float]:
    """The farthest point from here (segment, fraction) at which no pair can have used up its
    budget of clearance; (last knot, 0) when the end of the path is within reach."""
    last = len(travel) - 1
    if segment >= last:
        return last, 0.0
    here = travel[segment] + f * (travel[segment + 1] - travel[segment])
    reach = here + budget
    beyond = np.any(travel[segment + 1:] > reach, axis=1)
    if not beyond.any():
        return last, 0.0
    end = segment + 1 + int(np.argmax(beyond))  # the first knot out of reach; its segment starts one before
    start = end - 1
    base = travel[start] if start > segment else here
    step = travel[end] - base
    over = travel[end] > reach
    fraction = float(np.min((reach[over] - base[over]) / step[over]))
    if start > segment:
        return start, fraction
    return segment, f + fraction * (1.0 - f)


def _knots(path) -> list[tuple[float, tuple[float, ...]]]:
    """(s, joints) where the path's straight pieces in joint space meet, from s = 0 to 1."""
    samples = getattr(path, "samples", None)
    if samples is None:  # a JointPath: one straight line
        return [(0.0, path.start), (1.0, path.end)]
    if path.positions is not None:  # (a linear move sampled where its bounds need it)
        return list(zip(path.positions, samples))
    last = len(samples) - 1
    return [(i / last, q) for i, q in enumerate(samples)]


def _load(profile: RobotProfile):
    """The URDF's model and collision geometry, with Pinocchio (coal shapes, meshes as BVH); read
    once per process and file version (a REPL, the tests and the fuzzer make many planners)."""
    path = urdf_path(profile)
    try:
        return _load_urdf(path, os.stat(path).st_mtime_ns)
    except Exception as e:  # Pinocchio raises plain ValueError/RuntimeError for bad files and meshes
        raise ModelError(f"{profile.source}: the collision geometry of {path} could not be read: {e}") from None


@functools.lru_cache(maxsize=8)
def _load_urdf(path: str, version: int):
    with quiet(2):  # urdfdom and assimp print their own complaints on fd 2
        full = pin.buildModelFromUrdf(path)
        return full, pin.buildGeomFromUrdf(full, path, pin.COLLISION, package_dirs=_package_dirs(path))


def _reduced(full, geometry, locked, q):
    if not locked:
        return full, geometry
    return pin.buildReducedModel(full, geometry, locked, q)


def _package_dirs(urdf: str) -> list[str]:
    """Where `package://` mesh names are looked for: the URDF's folder and the folders above it."""
    folder = os.path.dirname(os.path.abspath(urdf))
    dirs = [folder]
    for _ in range(3):
        folder = os.path.dirname(folder)
        dirs.append(folder)
    return dirs


def _link_name(geometry_name: str) -> str:
    """Pinocchio names a link's n-th collision element LINK_n."""
    base, _, number = geometry_name.rpartition("_")
    return base if number.isdigit() else geometry_name


def _hand_geometry(full, geometry, flange: str) -> set[int]:
    """The geometries of the flange's link and everything beyond it: one rigid hand."""
    hand = set()
    flange_id = full.getFrameId(flange) if full.existFrame(flange) else -1
    for n, obj in enumerate(geometry.geometryObjects):
        frame = obj.parentFrame
        while frame > 0 and frame != flange_id:
            frame = full.frames[frame].parentFrame
        if frame == flange_id:
            hand.add(n)
    return hand


def _touch_by_design(full, geometry, a: int, b: int, hand: set[int]) -> bool:
    """Parts of the hand, and links at most two moving joints apart (as a wrist's), touch by design."""
    if a in hand and b in hand:
        return True
    ja, jb = geometry.geometryObjects[a].parentJoint, geometry.geometryObjects[b].parentJoint
    return jb in _near(full, ja) or ja in _near(full, jb)


def _near(full, joint: int) -> set[int]:
    near = {joint}
    for _ in range(2):
        if joint == 0:
            break
        joint = full.parents[joint]
        near.add(joint)
    return near


def _shapes(obj) -> list:
    """The coal shapes of one collision element: a mesh as the convex hulls of its parts."""
    shape = obj.geometry
    if not isinstance(shape, coal.BVHModelBase):
        return [shape]
    key = (obj.meshPath, os.stat(obj.meshPath).st_mtime_ns, tuple(obj.meshScale))
    if key not in _MESH_HULLS:
        _MESH_HULLS[key] = _mesh_hulls(obj.meshPath, key[2], shape)
    return list(_MESH_HULLS[key])


# Hulls of the meshes loaded in this process, by (path, modification time, scale): a process that
# opens the same arm again (a server, the fuzzer, the tests) does not compute them again.
_MESH_HULLS: dict[tuple, tuple] = {}


def _mesh_hulls(path: str, scale: tuple[float, float, float], shape) -> tuple:
    """One hull per part of an OBJ file with several; else the hull of Pinocchio's (scaled) vertices."""
    parts = _obj_parts(path) if path.lower().endswith(".obj") else []
    if len(parts) < 2:
        return (_hull(np.asarray(shape.vertices())),)
    return tuple(_hull(points * np.array(scale)) for points in parts)


def _obj_parts(path: str) -> list[np.ndarray]:
    """The vertices of each part (o or g group) of an OBJ file, as PyBullet collides a convex hull
    of each; [] for a file of one part."""
    with open(path, encoding="utf-8", errors="replace") as f:
        lines = f.read().splitlines()
    if sum(line.startswith(("o ", "g ")) for line in lines) < 2:
        return []
    vertices, parts, current = [], [], set()
    for line in lines:
        if line.startswith("v "):
            vertices.append([float(v) for v in line.split()[1:4]])
        elif line.startswith(("o ", "g ")) and current:
            parts.append(current)
            current = set()
        elif line.startswith("f "):
            for corner in line.split()[1:]:
                index = int(corner.split("/")[0])
                current.add(index - 1 if index > 0 else len(vertices) + index)
    if current:
        parts.append(current)
    vertices = np.array(vertices)
    return [vertices[sorted(p)] for p in parts if len(p) >= 4]


def _points(shape) -> np.ndarray:
    """Points whose convex hull holds the shape."""
    if isinstance(shape, coal.Box):
        h = shape.halfSide
        return np.array([[x, y, z] for x in (-h[0], h[0]) for y in (-h[1], h[1]) for z in (-h[2], h[2])])
    if isinstance(shape, coal.Cylinder):
        r = shape.radius / math.cos(math.pi / CYLINDER_SIDES)
        angles = np.linspace(0.0, 2 * math.pi, CYLINDER_SIDES, endpoint=False)
        ring = np.column_stack([r * np.cos(angles), r * np.sin(angles)])
        return np.vstack([np.column_stack([ring, np.full(len(ring), z)]) for z in (-shape.halfLength, shape.halfLength)])
    if isinstance(shape, coal.Sphere):
        r = shape.radius
        return np.array([[x, y, z] for x in (-r, r) for y in (-r, r) for z in (-r, r)])
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points())
    if isinstance(shape, coal.BVHModelBase):
        return np.asarray(shape.vertices())
    raise ModelError(f"a collision shape of type {type(shape).__name__} is not supported")


def _hull(points: np.ndarray):
    vertices = coal.StdVec_Vec3s()
    for p in np.asarray(points, dtype=float):
        vertices.append(p)
    return coal.Convex.convexHull(vertices, False, None)
