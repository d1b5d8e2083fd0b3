"""Circular moves (the JARA revision's moveCircularCartesianAbs/Rel): an arc through a via point.

The control point travels on the circle through three positions: the start of the motion,
the via point and the target, leaving the start towards the via point and passing it on the
way to the target. The orientation turns from the start's to the target's by slerp, as in a
linear move; the via pose's orientation, elbow and structFlag are not used (as KUKA's CIRC
ignores its auxiliary point's orientation). The path parameter s is the fraction of the
arc's length, so the linear moves' sampling, IK tracking, checks and timing law
(Planner._linear) run on the arc unchanged: the arc is handed to them in place of the
straight line.

Three positions define no circle when two of them coincide or all three lie on one line;
those are refused with a PlanError (the controller's VALUE_ERR) naming the points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mciscript.mcitypes import CarPosWithElbow, HgMatrix
from mciscript.numtext import format_number
from mciscript.planner.planner import BoxWatch, Plan, PlanError, Planner, StraightLine, _along

# Two positions closer than this are the same point, and three whose triangle is lower than
# this (the smallest of its heights) lie on one line: no circle passes through them.
COINCIDENT_MM = 1e-3


@dataclass(frozen=True)
class ArcPath:
    """The control point's path of a circular move (the members a StraightLine has)."""

    start: HgMatrix
    end: HgMatrix
    center: tuple[float, float, float]
    radius: float  # mm
    u: tuple[float, float, float]  # unit vector from the centre to the start
    v: tuple[float, float, float]  # unit vector in the circle's plane, 90 degrees ahead of u
    sweep: float  # radians from the start to the target
    via_s: float  # the path parameter at the via point
    kind = "circular"  # for messages: "the circular path", "a circular move"
    noun = "arc"

    @property
    def length(self) -> float:
        """mm along the arc"""
        return self.radius * self.sweep

    @property
    def angle(self) -> float:
        """degrees the orientation turns"""
        return StraightLine(self.start, self.end).angle

    def position_at(self, s: float) -> tuple[float, float, float]:
        phi = self.sweep * s
        c, r = np.array(self.center), self.radius
        p = c + r * (math.cos(phi) * np.array(self.u) + math.sin(phi) * np.array(self.v))
        return (float(p[0]), float(p[1]), float(p[2]))

    def chord_error(self, ds: float) -> float:
        """mm: how far the arc, at constant speed, strays from the chord between two of its
        points ds apart, run at constant speed too (its acceleration r·φ² over 8)."""
        return self.radius * (self.sweep * ds) ** 2 / 8.0

    def at(self, s: float) -> HgMatrix:
        rotation = StraightLine(self.start, self.end).at(s).rotation
        return HgMatrix.from_parts(rotation, self.position_at(s))


def _xyz(p) -> str:
    return "(" + ", ".join(format_number(float(v)) for v in p) + ")"


def _check_distinct(start, via, target) -> None:
    pairs = (("the target", target, "the start", start), ("the via point", via, "the start", start),
             ("the via point", via, "the target", target))
    for name_a, a, name_b, b in pairs:
        if np.linalg.norm(a - b) < COINCIDENT_MM:
            raise PlanError(f"{name_a} is at the same position as {name_b} {_xyz(a)} mm: "
                            f"a circle needs three distinct points")


def _check_not_on_a_line(start, via, target) -> None:
    sides = (np.linalg.norm(via - start), np.linalg.norm(target - via), np.linalg.norm(target - start))
    height = np.linalg.norm(np.cross(via - start, target - start)) / max(sides)
    if height < COINCIDENT_MM:
        raise PlanError(f"the start {_xyz(start)}, the via point {_xyz(via)} and the target {_xyz(target)} mm "
                        f"lie on one line (within {format_number(COINCIDENT_MM)} mm): no circle passes through "
                        f"them, and a linear move goes along the line")


def arc_through(start: HgMatrix, via_xyz, target: HgMatrix) -> ArcPath:
    """The arc from start's position through via_xyz to target's (mm); PlanError when the three
    positions define no circle."""
    p0, p1, p2 = (np.array(p, dtype=float) for p in (start.translation, via_xyz, target.translation))
    with np.errstate(all="ignore"):  # huge coordinates overflow: refused below, not warned about
        _check_distinct(p0, p1, p2)
        _check_not_on_a_line(p0, p1, p2)
        a, b = p1 - p0, p2 - p0
        normal = np.cross(a, b)
        # The circumcentre of the triangle p0, p1, p2.
        center = p0 + np.cross(a @ a * b - b @ b * a, normal) / (2.0 * (normal @ normal))
        radius = float(np.linalg.norm(p0 - center))
    if not (math.isfinite(radius) and radius > 0.0 and np.isfinite(center).all()):
        raise PlanError(f"the circle through the start {_xyz(p0)}, the via point {_xyz(p1)} and the target "
                        f"{_xyz(p2)} mm is too large to plan")
    u = (p0 - center) / radius
    # Seen from `normal`, p0 -> p1 -> p2 runs counterclockwise: v is u turned that way.
    v = np.cross(normal / np.linalg.norm(normal), u)

    def turn(p) -> float:
        """The angle from the start to p about the centre, in [0, 2 pi)."""
        d = p - center
        return math.atan2(d @ v, d @ u) % (2.0 * math.pi)

    sweep = turn(p2)
    return ArcPath(start, target, tuple(map(float, center)), radius, tuple(map(float, u)), tuple(map(float, v)),
                   sweep, turn(p1) / sweep)


def _check_ends(planner: Planner, start, start_pose: HgMatrix, via: CarPosWithElbow, target: CarPosWithElbow,
                settings) -> None:
    """What is wrong with the target or the via point itself is said before what is wrong with
    the circle through them (Planner._linear checks the target again, on the way)."""
    box = settings.soft_limit_cartesian
    planner._check_point_in_box(target.carPos.translation, box, "the target")
    planner.check_struct_flag(target.structFlag)
    planner._solve(target, start, settings)
    # On the arc, so checked there too; said here by name, unless the arm starts outside the box.
    BoxWatch(planner, box, start_pose.translation).check(via.carPos.translation, "the via point")


def plan_circular(planner: Planner, start: tuple[float, ...], via: CarPosWithElbow, target: CarPosWithElbow,
                  settings) -> Plan:
    """The arc from the start joints' pose through via's position to target, checked all along
    and timed as a linear move is (the target's elbow and structFlag as a linear move takes them)."""
    start_pose = planner.kinematics.control_point(start, settings.base_offset, settings.control_point_offset)
    _check_ends(planner, start, start_pose, via, target, settings)
    arc = arc_through(start_pose, via.carPos.translation, target.carPos)
    return planner.linear_collision_checked(start, target, settings, arc, lambda s: _along(arc.length, arc.angle, s))
