"""A linear move's samples (planner._LineWalk, planner/chord.py): far apart where the bounds
prove the executed path near the line, and the same verdicts as the grid of every linear_step mm.

The executed path is what the kinematic backend runs: the joints interpolated linearly between
the samples (paths.SampledPath). Each property compares it with the commanded line, or with the
plan of the same move on the grid alone (the planner as it was before the long steps)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mciscript.mcitypes import FREE, CarPosWithElbow, HgMatrix
from mciscript.planner import planner as planner_module
from mciscript.planner.chord import ChordBounds, SampleFacts, curvatures, manipulability_floor, moment
from mciscript.planner.kinematics import ArmKinematics
from mciscript.planner.planner import PlanError, Planner, StraightLine
from mciscript.profile import load_profile
from mciscript.controller.settings import Settings

PROFILES = {name: load_profile(name) for name in ("panda", "crane_x7", "xarm6")}
PLANNERS = {name: Planner(p) for name, p in PROFILES.items()}
GRID_PLANNERS = {name: Planner(p) for name, p in PROFILES.items()}
for _grid in GRID_PLANNERS.values():
    _grid.kinematics._chain_lengths = None  # no bounds: every sample on the grid, as before the long steps
# The executed path is checked at this many points between two samples.
POINTS_PER_STEP = 8


def _settings(profile):
    return Settings.from_profile(profile)


def _move(name, start_offsets, delta_xyz, delta_rpy):
    """A linear move's start (the profile's start turned by offsets) and target (the start's pose
    moved by delta in the robot frame)."""
    profile = PROFILES[name]
    start = tuple(q + d for q, d in zip(profile.start, start_offsets))
    settings = _settings(profile)
    kin = PLANNERS[name].kinematics
    pose = kin.control_point(start, settings.base_offset, settings.control_point_offset)
    x, y, z = (p + d for p, d in zip(pose.translation, delta_xyz))
    rotation = np.array(HgMatrix.from_xyz_rpy(0, 0, 0, *delta_rpy).rotation) @ np.array(pose.rotation)
    target = HgMatrix.from_parts(tuple(tuple(float(v) for v in row) for row in rotation), (x, y, z))
    return start, CarPosWithElbow(target, FREE, 0), settings


def _verdict(planner, start, target, settings):
    planner.forget_plans()
    try:
        return planner.linear(start, target, settings), None
    except PlanError as e:
        return None, str(e)


def _deviation(kin, plan, start, target, settings):
    """The largest distance (mm) and turn (degrees) of the executed path from the commanded line,
    each point of the path compared with the line's at the same s."""
    base, tool = settings.base_offset, settings.control_point_offset
    line = StraightLine(kin.control_point(start, base, tool), target.carPos)
    path = plan.path
    positions = path.positions or tuple(i / (len(path.samples) - 1) for i in range(len(path.samples)))
    worst_mm = worst_deg = 0.0
    for a, b in zip(positions, positions[1:]):
        for u in np.linspace(0.0, 1.0, POINTS_PER_STEP + 1)[1:-1]:
            s = a + (b - a) * u
            here = kin.control_point(path.joints_at(s), base, tool)
            there = line.at(s)
            worst_mm = max(worst_mm, math.dist(here.translation, there.translation))
            turn = pin.log3(np.array(here.rotation).T @ np.array(there.rotation))
            worst_deg = max(worst_deg, math.degrees(float(np.linalg.norm(turn))))
    return worst_mm, worst_deg


MOVES = st.tuples(
    st.sampled_from(sorted(PROFILES)),
    st.lists(st.floats(-20, 20), min_size=7, max_size=7),
    st.lists(st.floats(-150, 150), min_size=3, max_size=3),
    st.lists(st.floats(-30, 30), min_size=3, max_size=3),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(MOVES)
def test_every_executed_point_is_within_the_tolerance_of_the_line_and_the_verdict_is_the_grids(move):
    name, offsets, delta_xyz, delta_rpy = move
    start, target, settings = _move(name, offsets[: len(PROFILES[name].joints)], delta_xyz, delta_rpy)
    try:
        PLANNERS[name]._check_joint_limits(start, settings.soft_limit_joint, "start")
    except PlanError:
        return
    plan, refusal = _verdict(PLANNERS[name], start, target, settings)
    grid_plan, grid_refusal = _verdict(GRID_PLANNERS[name], start, target, settings)
    assert refusal == grid_refusal
    if plan is None:
        return
    position, orientation = _deviation(PLANNERS[name].kinematics, plan, start, target, settings)
    assert position <= planner_module.LINE_TOLERANCE_MM
    assert orientation <= planner_module.LINE_TOLERANCE_DEGREES
    assert plan.path.end == pytest.approx(grid_plan.path.end, abs=1e-3)


def test_a_100_mm_line_takes_long_steps_on_the_grid():
    start, target, settings = _move("panda", [0.0] * 7, (0.0, 100.0, 0.0), (0.0, 0.0, 0.0))
    plan = PLANNERS["panda"].linear(start, target, settings)
    grid = GRID_PLANNERS["panda"].linear(start, target, settings)
    n = len(grid.path.samples) - 1
    assert n == 50 and len(plan.path.samples) < n / 2
    assert all(abs(s * n - round(s * n)) < 1e-9 for s in plan.path.positions)  # on the grid's points


def _facts(kin, q_deg, tool):
    q = kin._q(tuple(q_deg))
    pin.computeJointJacobians(kin.model, kin.data, q)
    pin.updateFramePlacement(kin.model, kin.data, kin.flange)
    J = pin.getFrameJacobian(kin.model, kin.data, kin.flange, pin.LOCAL)
    linear = J[:3]
    return SampleFacts([], list(np.linalg.norm(linear, axis=0)), linear + np.cross(J[3:], tool.reshape(3, 1), axis=0), J[3:])


def _long_step(turns):
    """One step of the Panda's joints from the ready pose by `turns` degrees, for the control
    point 0.1034 m beyond the flange: (kinematics, tool point, start, end, the turns in radians)."""
    profile = PROFILES["panda"]
    kin = ArmKinematics(profile)
    a = np.array(profile.start)
    b = a + np.array(turns)
    return kin, np.array([0.0, 0.0, 0.1034]), a, b, np.radians(b - a)


@pytest.mark.parametrize("turns", [(3.0, -2.0, 1.5, 2.5, -3.0, 2.0, 1.0), (1.5, 0.0, 0.0, 0.0, 0.0, 0.0, -1.5),
                                   (0.0, 4.0, 0.0, -6.0, 0.0, 2.0, 0.0)])
def test_the_position_bounds_hold_on_a_long_step_and_are_not_far_above_it(turns):
    """Both bounds against the true deviation of one step of the Panda's joints from its chord,
    measured finely, for the control point 0.1034 m beyond the flange."""
    kin, tool, a, b, dq = _long_step(turns)

    def point(q):
        f = kin.flange_placement(tuple(q))
        return f.translation + f.rotation @ tool

    pa, pb = point(a), point(b)
    worst = max(float(np.linalg.norm(point(a + u * (b - a)) - (pa + u * (pb - pa)))) for u in np.linspace(0, 1, 81))
    bounds = ChordBounds(kin.axis_distance_bounds, float(np.linalg.norm(tool)), kin._columns_held)
    fa, fb = _facts(kin, a, tool), _facts(kin, b, tool)
    turns_abs = [abs(v) for v in dq]
    distances = bounds.step_distances(turns_abs, fa.distances, fb.distances)
    by_distances = moment(turns_abs, distances, 2) / 8.0
    by_curvature = (curvatures(dq, fa)[0] + curvatures(dq, fb)[0] + moment(turns_abs, distances, 3)) / 16.0
    assert worst <= by_curvature <= 3 * worst
    assert worst <= by_distances <= 50 * worst
    assert bounds.deviation(dq, 0.0, fa, fb)[0] == pytest.approx(min(by_distances, by_curvature))


def test_the_acceleration_at_a_sample_is_the_second_difference_of_the_path():
    profile = PROFILES["panda"]
    kin = ArmKinematics(profile)
    tool = np.array([0.0, 0.0, 0.1034])
    a = np.array(profile.start)
    d = np.array([3.0, -2.0, 1.5, 2.5, -3.0, 2.0, 1.0])

    def point(u):
        f = kin.flange_placement(tuple(a + u * d))
        return f.translation + f.rotation @ tool

    h = 1e-3
    second_difference = (point(h) - 2 * point(0.0) + point(-h)) / h**2
    assert curvatures(np.radians(d), _facts(kin, a, tool))[0] == pytest.approx(float(np.linalg.norm(second_difference)), rel=1e-4)


def test_the_manipulability_floor_holds_along_a_step():
    profile = PROFILES["panda"]
    kin = ArmKinematics(profile)
    a = np.array(profile.start)
    b = a + np.array([1.0, -0.5, 0.0, 0.8, -1.0, 0.7, 0.5])
    bounds = ChordBounds(kin.axis_distance_bounds, 0.0, kin._columns_held)
    drift = bounds.jacobian_drift(np.radians(b - a))
    floor = min(manipulability_floor(np.linalg.svd(_held_jacobian(kin, q), compute_uv=False), drift) for q in (a, b))
    along = min(kin.manipulability(tuple(a + u * (b - a))) for u in np.linspace(0, 1, 21))
    assert 0.0 < floor <= along


def _held_jacobian(kin, q_deg):
    q = kin._q(tuple(q_deg))
    return pin.computeFrameJacobian(kin.model, kin.data, q, kin.flange, pin.LOCAL)[:, kin._columns_held]


@pytest.mark.parametrize("turns", [(3.0, -2.0, 1.5, 2.5, -3.0, 2.0, 1.0), (1.5, 0.0, 0.0, 0.0, 0.0, 0.0, -1.5),
                                   (0.0, 4.0, 0.0, -6.0, 0.0, 2.0, 0.0)])
def test_the_orientation_bound_holds_on_a_long_step(turns):
    """The hand's turn from the slerp between the step's ends, measured finely, against the bound."""
    kin, tool, a, b, dq = _long_step(turns)
    ra, rb = (kin.flange_placement(tuple(q)).rotation for q in (a, b))
    turn = pin.log3(ra.T @ rb)
    worst = max(float(np.linalg.norm(pin.log3((ra @ pin.exp3(u * turn)).T @ kin.flange_placement(tuple(a + u * (b - a))).rotation)))
                for u in np.linspace(0, 1, 81))
    bounds = ChordBounds(kin.axis_distance_bounds, float(np.linalg.norm(tool)), kin._columns_held)
    bound = bounds.deviation(dq, float(np.linalg.norm(turn)), _facts(kin, a, tool), _facts(kin, b, tool))[1]
    assert worst <= bound <= 2.0 * math.asin(min(1.0, (float(np.abs(dq).sum()) ** 2 + float(np.linalg.norm(turn)) ** 2) / 16.0))
