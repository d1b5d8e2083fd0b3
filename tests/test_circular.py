"""Circular moves' geometry and planning (mciscript/planner/circular.py): the arc through three
points, its orientation law, the positions that define no circle, and the linear moves'
checks and timing law applied to the arc."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mciscript.backends.scene import Box
from mciscript.controller.settings import Settings
from mciscript.mcitypes import FREE, CarPosWithElbow, HgMatrix, LimitValue
from mciscript.planner.circular import COINCIDENT_MM, arc_through, plan_circular
from mciscript.planner.planner import Planner, PlanError, StraightLine
from mciscript.planner.timing import PathLimits
from mciscript.profile import load_profile

PANDA = load_profile("panda")


def frame(x, y, z, roll=180, pitch=0, yaw=0) -> HgMatrix:
    """(numbers as floats, as the interpreter gives them to the controller)"""
    return HgMatrix.from_xyz_rpy(*(float(v) for v in (x, y, z, roll, pitch, yaw)))


def pose(x, y, z, roll=180, pitch=0, yaw=0) -> CarPosWithElbow:
    return CarPosWithElbow(frame(x, y, z, roll, pitch, yaw), FREE, 0)


def angle_between(a, b) -> float:
    """degrees between two rotation matrices"""
    r = np.array(a).T @ np.array(b)
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0))))


# A tilted circle: the three points are not in a coordinate plane.
START = frame(100, 20, 300, 180, 0, 0)
VIA = (160.0, 90.0, 340.0)
TARGET = frame(230, 10, 280, 150, 20, 60)


# ---- the arc's geometry -------------------------------------------------------------------


def test_the_arc_starts_at_the_start_passes_the_via_point_and_ends_at_the_target():
    arc = arc_through(START, VIA, TARGET)
    assert arc.position_at(0.0) == pytest.approx(START.translation, abs=1e-9)
    assert arc.position_at(1.0) == pytest.approx(TARGET.translation, abs=1e-9)
    assert 0.0 < arc.via_s < 1.0
    assert arc.position_at(arc.via_s) == pytest.approx(VIA, abs=1e-9)


def test_every_point_of_the_arc_is_on_the_circle_through_the_three_points():
    arc = arc_through(START, VIA, TARGET)
    points = [np.array(p) for p in (START.translation, VIA, TARGET.translation)]
    center = np.array(arc.center)
    for p in points:  # the centre is equidistant from the three points
        assert np.linalg.norm(p - center) == pytest.approx(arc.radius, abs=1e-9)
    normal = np.cross(points[1] - points[0], points[2] - points[0])
    for s in np.linspace(0.0, 1.0, 101):
        p = np.array(arc.position_at(float(s)))
        assert np.linalg.norm(p - center) == pytest.approx(arc.radius, abs=1e-9)
        assert (p - center) @ normal == pytest.approx(0.0, abs=1e-6)  # in the three points' plane


def test_the_parameter_is_the_fraction_of_the_arc_length():
    arc = arc_through(START, VIA, TARGET)
    steps = np.linspace(0.0, 1.0, 1001)
    points = [np.array(arc.position_at(float(s))) for s in steps]
    chords = [np.linalg.norm(b - a) for a, b in zip(points, points[1:])]
    assert max(chords) == pytest.approx(min(chords), rel=1e-9)  # evenly spaced in s
    assert sum(chords) == pytest.approx(arc.length, rel=1e-6)
    assert arc.length == pytest.approx(arc.radius * arc.sweep)


def test_a_semicircle_and_the_via_point_picks_the_side():
    start, target = frame(100, 0, 0), frame(-100, 0, 0)
    left = arc_through(start, (0, 100, 0), target)
    assert left.center == pytest.approx((0, 0, 0), abs=1e-9)
    assert left.radius == pytest.approx(100)
    assert left.sweep == pytest.approx(math.pi)
    assert left.via_s == pytest.approx(0.5)
    assert left.position_at(0.25) == pytest.approx((100 / math.sqrt(2), 100 / math.sqrt(2), 0), abs=1e-9)
    right = arc_through(start, (0, -100, 0), target)
    assert right.position_at(0.5) == pytest.approx((0, -100, 0), abs=1e-9)


def test_a_via_point_past_the_target_gives_the_long_way_round():
    start, target = frame(100, 0, 0), frame(0, 100, 0)
    arc = arc_through(start, (-100, 0, 0), target)  # a quarter apart, the via point half way round
    assert arc.sweep == pytest.approx(1.5 * math.pi)
    assert arc.via_s == pytest.approx(2 / 3)
    assert arc.position_at(1 / 3) == pytest.approx((0, -100, 0), abs=1e-9)


def test_the_orientation_turns_from_the_start_to_the_target_as_in_a_linear_move():
    arc = arc_through(START, VIA, TARGET)
    line = StraightLine(START, TARGET)
    assert arc.angle == pytest.approx(line.angle)
    for s in np.linspace(0.0, 1.0, 11):
        assert angle_between(arc.at(float(s)).rotation, line.at(float(s)).rotation) == pytest.approx(0.0, abs=1e-4)
        assert arc.at(float(s)).translation == pytest.approx(arc.position_at(float(s)))
    assert angle_between(arc.at(1.0).rotation, TARGET.rotation) == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize(
    "via, target, message",
    [
        ((100, 20, 300), TARGET, "the via point is at the same position as the start (100, 20, 300) mm"),
        ((100, 20, 300.0005), TARGET, "the via point is at the same position as the start"),
        ((230, 10, 280), TARGET, "the via point is at the same position as the target (230, 10, 280) mm"),
        (VIA, frame(100, 20, 300, 0, 0, 90), "the target is at the same position as the start (100, 20, 300) mm"),
        ((165, 15, 290), TARGET, "lie on one line"),  # half way between start and target
        ((360, 0, 260), TARGET, "lie on one line"),  # on the line, beyond the target
        ((35, 25, 310), TARGET, "lie on one line"),  # on the line, behind the start
    ],
)
def test_three_positions_that_define_no_circle_are_refused(via, target, message):
    with pytest.raises(PlanError) as refused:
        arc_through(START, via, target)
    assert message in str(refused.value)
    assert "circle" in str(refused.value)


@pytest.mark.parametrize("via", [(1e300, 0, 0), (1e200, 1e200, 0), (1e155, -1e155, 1e155)])
def test_a_circle_whose_numbers_overflow_is_refused(via):
    with pytest.raises(PlanError, match=r"^the circle through the start \(100, 20, 300\), the via point .* and the "
                                        r"target \(230, 10, 280\) mm is too large to plan$"):
        arc_through(START, via, TARGET)


def test_the_tolerance_of_the_line_test():
    start, target = frame(0, 0, 0), frame(100, 0, 0)
    with pytest.raises(PlanError, match="lie on one line"):
        arc_through(start, (50, 0.5 * COINCIDENT_MM, 0), target)
    arc = arc_through(start, (50, 2 * COINCIDENT_MM, 0), target)  # a very flat arc, but a circle
    assert arc.length == pytest.approx(100.0, abs=1e-6)


# ---- planning the arc on the arm ----------------------------------------------------------


@pytest.fixture(scope="module")
def planner():
    return Planner(PANDA)


@pytest.fixture(scope="module")
def settings():
    return Settings.from_profile(PANDA)


def start_pose(planner, settings) -> HgMatrix:
    return planner.kinematics.control_point(PANDA.start, settings.base_offset, settings.control_point_offset)


def semicircle(planner, settings):
    """From the ready pose 100 mm along x, bulging 50 mm towards +y; the hand turns 30 degrees."""
    x, _, z = start_pose(planner, settings).translation
    return pose(x + 50, 50, z, 0, 90, 0), pose(x + 100, 0, z, 180, 0, 30)


def test_the_planned_arc_follows_the_circle_and_the_orientation_law(planner, settings):
    via, target = semicircle(planner, settings)
    plan = plan_circular(planner, PANDA.start, via, target, settings)
    arc = arc_through(start_pose(planner, settings), via.carPos.translation, target.carPos)
    assert plan.kind == "circular"
    samples = plan.path.samples
    assert samples[0] == PANDA.start
    positions = plan.path.positions or [i / (len(samples) - 1) for i in range(len(samples))]
    for s, joints in zip(positions, samples):
        m = planner.kinematics.control_point(joints, settings.base_offset, settings.control_point_offset)
        assert np.linalg.norm(np.array(m.translation) - np.array(arc.center)) == pytest.approx(arc.radius, abs=0.01)
        assert m.translation == pytest.approx(arc.position_at(s), abs=0.01)
        assert angle_between(m.rotation, arc.at(s).rotation) == pytest.approx(0.0, abs=0.01)
    end = planner.kinematics.control_point(plan.target, settings.base_offset, settings.control_point_offset)
    assert end.translation == pytest.approx(target.carPos.translation, abs=0.01)
    assert angle_between(end.rotation, target.carPos.rotation) == pytest.approx(0.0, abs=0.01)
    at_via = planner.kinematics.control_point(plan.path.joints_at(arc.via_s), settings.base_offset,
                                              settings.control_point_offset)
    assert at_via.translation == pytest.approx(via.carPos.translation, abs=0.05)


def test_the_via_pose_orientation_elbow_and_flag_are_not_used(planner, settings):
    via, target = semicircle(planner, settings)
    other = CarPosWithElbow(HgMatrix.from_parts(frame(0, 0, 0, 10, 20, 30).rotation, via.carPos.translation), 12.0, 5)
    assert plan_circular(planner, PANDA.start, via, target, settings) == plan_circular(
        planner, PANDA.start, other, target, settings)


def test_the_arc_is_timed_as_a_linear_move_of_its_length(planner, settings):
    via, target = semicircle(planner, settings)
    plan = plan_circular(planner, PANDA.start, via, target, settings)
    length = 50 * math.pi  # a semicircle of radius 50 mm
    speed = settings.max_speed_cartesian.translation * settings.speed_ratio_cartesian / 100
    # 157 mm at 125 mm/s takes longer than 30 degrees at 45 degree/s: the translation limits.
    assert 30 / (settings.max_speed_cartesian.rotation * settings.speed_ratio_cartesian / 100) < length / speed
    expected = PathLimits.from_speed(speed / length, settings.accel_time_cartesian)
    assert plan.limits.velocity == pytest.approx(expected.velocity, rel=1e-6)
    assert plan.limits.acceleration == pytest.approx(expected.acceleration, rel=1e-6)
    assert plan.limits.jerk == pytest.approx(expected.jerk, rel=1e-6)


def test_an_arc_outside_the_soft_limits_is_refused_though_its_ends_and_via_point_are_inside(planner, settings):
    x, _, z = start_pose(planner, settings).translation
    via, target = pose(x + 10, 30, z), pose(x + 100, 0, z)  # on the half circle of radius 50 about x + 50
    box = (LimitValue(-1000.0, 1000.0), LimitValue(-1000.0, 45.0), LimitValue(-1000.0, 1000.0))  # y at most 45 mm
    narrow = Settings(**{**settings.__dict__, "soft_limit_cartesian": box})
    with pytest.raises(PlanError, match=r"mm along the path: the control point would be at y = ([\d.]+) mm, "
                                        r"outside the Cartesian soft limit -1000\.\.45$") as refused:
        plan_circular(planner, PANDA.start, via, target, narrow)
    y = float(str(refused.value).split("y = ")[1].split(" mm")[0])
    assert 45 < y < 45 + PANDA.planner.linear_step  # the first sample past the limit
    planner.linear(PANDA.start, target, narrow)  # the straight line between the same ends is inside


def test_a_via_point_outside_the_soft_limits_is_refused_by_name(planner, settings):
    via, target = semicircle(planner, settings)  # the via point at y = 50
    box = (LimitValue(-1000.0, 1000.0), LimitValue(-1000.0, 45.0), LimitValue(-1000.0, 1000.0))
    narrow = Settings(**{**settings.__dict__, "soft_limit_cartesian": box})
    with pytest.raises(PlanError, match=r"^the via point: the control point would be at y = 50 mm, outside the "
                                        r"Cartesian soft limit -1000\.\.45$"):
        plan_circular(planner, PANDA.start, via, target, narrow)


def test_an_arc_through_a_fixed_box_is_refused_with_the_mm_along_the_arc(settings):
    planner = Planner(PANDA)
    x, _, z = start_pose(planner, settings).translation
    wall = Box("the wall", (30.0, 30.0, 30.0), (x + 50, 105.0, z), fixed=True)  # beside the arc's top
    blocked = Planner(PANDA, (wall,))
    via, target = semicircle(planner, settings)
    with pytest.raises(PlanError, match=r"^(\d+\.?\d*) mm along the path: panda_\w+ would come [\d.]+ mm from the wall") as refused:
        plan_circular(blocked, PANDA.start, via, target, settings)
    along = float(str(refused.value).split(" mm")[0])
    assert 0 < along < 50 * math.pi  # along the arc, which is longer than the 100 mm chord
    blocked.linear(PANDA.start, target, settings)  # the straight line keeps clear of the wall


def test_an_arc_beyond_the_arms_reach_is_refused_where_it_leaves_it(planner, settings):
    x, _, z = start_pose(planner, settings).translation
    # Both ends within reach, 200 mm apart; the via point makes the arc rise 300 mm up over them.
    with pytest.raises(PlanError, match=r"^the arc leaves the arm's reach [\d.]+ mm along the path$"):
        plan_circular(planner, PANDA.start, pose(x + 100, 0, z + 300), pose(x + 200, 0, z), settings)
    planner.linear(PANDA.start, pose(x + 200, 0, z), settings)
