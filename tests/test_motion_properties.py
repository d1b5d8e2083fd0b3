"""Property tests of motion (hypothesis): kinematics round trips, and random sequences of
queued moves, pauses, resumes and stops on the kinematic backend."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.mcitypes import FREE, OK, CarPosWithElbow, HgMatrix
from mciscript.planner.kinematics import ArmKinematics
from mciscript.profile import load_profile

PROFILES = {name: load_profile(name) for name in ("panda", "xarm6")}
KINEMATICS = {name: ArmKinematics(p) for name, p in PROFILES.items()}
IDENTITY = HgMatrix.identity()


def configurations(profile, margin: float = 5.0):
    return st.tuples(*(st.floats(j.lower + margin, j.upper - margin) for j in profile.joints))


def away_from_branch_edges(kin, q, step: float = 1.0) -> bool:
    """Turning any one joint by step degrees either way keeps the structFlag."""
    flag = kin.struct_flag(q)
    for j in range(len(q)):
        for d in (-step, step):
            moved = list(q)
            moved[j] += d
            if kin.struct_flag(moved) != flag:
                return False
    return True


@pytest.mark.parametrize("name", ["panda", "xarm6"])
def test_fk_ik_fk_round_trip(name):
    """IK from the start configuration: every solution it gives is exact, and it almost always
    finds one (bench/ik.py measures the rate on 1,000 targets; here at most 2 % may fail)."""
    profile, kin = PROFILES[name], KINEMATICS[name]
    tool = profile.defaults.control_point_offset
    tried, failed = [], []

    @settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
    @given(configurations(profile))
    def round_trip(q):
        assume(kin.manipulability(q) > 0.005)  # away from singularities, where IK is ill-posed
        # and away from the edges of structFlag's branches, where both sides are the same pose
        assume(all(abs(q[b.joint] - b.below) > 2.0 for b in profile.struct_flag_bits if not (b.wrist_frame or b.branch)))
        assume(away_from_branch_edges(kin, q))
        target = kin.pose(q, IDENTITY, tool)
        result = kin.solve(target, profile.start, IDENTITY, tool)
        tried.append(q)
        if result.joints is None:
            failed.append(q)
            assert result.position_error > 0.0 or result.reason
            return
        reached = kin.pose(result.joints, IDENTITY, tool)
        for a, b in zip(reached.carPos.translation, target.carPos.translation):
            assert abs(a - b) < 0.01  # mm
        r1, r2 = reached.carPos.rotation, target.carPos.rotation
        trace = sum(r1[k][i] * r2[k][i] for i in range(3) for k in range(3))
        assert math.degrees(math.acos(max(-1.0, min(1.0, (trace - 1) / 2)))) < 0.01
        if target.structFlag:
            assert reached.structFlag == target.structFlag
        else:  # the start's branch, nearest the start: a turn bit comes out as the nearest turn has it
            assert reached.structFlag & ~kin.label_mask == 0
        if kin.redundant is not None:
            assert abs(result.joints[kin.redundant] - q[kin.redundant]) < 1e-6

    round_trip()
    assert len(tried) > 50
    assert len(failed) <= 0.02 * len(tried), failed


def test_feedback_pose_fed_back_reaches_the_same_joints():
    profile, kin = PROFILES["panda"], KINEMATICS["panda"]
    tool = profile.defaults.control_point_offset

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
    @given(configurations(profile, margin=10.0))
    def same_joints(q):
        assume(kin.manipulability(q) > 0.03)
        result = kin.solve(kin.pose(q, IDENTITY, tool), q, IDENTITY, tool)
        assert result.joints is not None
        assert max(abs(a - b) for a, b in zip(result.joints, q)) < 1e-3

    same_joints()


# ---- random sequences of motion commands ------------------------------------------------

STEPS = st.lists(
    st.one_of(
        st.tuples(st.just("ptp"), st.lists(st.floats(-40, 40), min_size=7, max_size=7)),
        st.tuples(st.just("rel"), st.lists(st.floats(-15, 15), min_size=7, max_size=7)),
        st.tuples(st.just("linear"), st.lists(st.floats(-60, 60), min_size=3, max_size=3)),
        st.tuples(st.just("wait"), st.floats(0.0, 0.8)),
        st.tuples(st.just("pause"), st.none()),
        st.tuples(st.just("resume"), st.none()),
        st.tuples(st.just("stop"), st.none()),
        st.tuples(st.just("speed"), st.integers(1, 100)),
        st.tuples(st.just("gripper"), st.integers(0, 100)),
    ),
    min_size=1,
    max_size=12,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(STEPS)
def test_random_command_sequences_respect_limits_and_end_at_the_last_target(steps):
    profile = PROFILES["panda"]
    controller = Controller(profile)
    setpoints = record_setpoints(controller)
    clock = SimulatedClock(controller)
    assert controller.servoON().id == OK
    ready = profile.start
    last_target = tuple(ready)
    arrives = True  # no stop since the last accepted move
    for kind, value in steps:
        if kind == "ptp":
            target = tuple(a + b for a, b in zip(ready, value))
            if controller.movePTPJointAbs(target).id == OK:
                last_target, arrives = target, True
        elif kind == "rel":
            # relative to the last queued target; after a stop, to where the arm brakes
            base = last_target if arrives else controller.kernel.queued_end()
            rid = controller.movePTPJointRel(tuple(value))
            if rid.id == OK:
                last_target, arrives = tuple(a + b for a, b in zip(base, value)), True
        elif kind == "linear":
            delta = CarPosWithElbow(HgMatrix.from_xyz_rpy(*value, 0, 0, 0), FREE, 0)
            if controller.moveLinearCartesianRel(delta).id == OK:
                last_target, arrives = controller.kernel.queued_end(), True
        elif kind == "wait":
            clock.wait(value)
        elif kind == "pause":
            assert controller.pause().id == OK
        elif kind == "resume":
            controller.resume()
        elif kind == "stop":
            assert controller.stop().id == OK
            arrives = False
        elif kind == "speed":
            assert controller.setSpeedJoint(value).id == OK
        elif kind == "gripper":
            assert controller.moveGripper(value).id == OK
    controller.resume()
    assert clock.sync().id == OK
    assert not controller.is_moving() and controller.is_idle()
    joints = controller.getFeedbackPosJoint()[1]
    if arrives:
        assert max(abs(a - b) for a, b in zip(joints, last_target)) < 1e-6
    check_setpoints(profile, setpoints)
    # after anything, a new move is accepted and reached
    assert controller.movePTPJointAbs(tuple(ready)).id == OK
    assert clock.sync().id == OK
    assert max(abs(a - b) for a, b in zip(controller.getFeedbackPosJoint()[1], ready)) < 1e-6


@pytest.mark.parametrize("then", ["movePTPJointRel", "movePTPJointAbs", "moveLinearCartesianRel"])
def test_a_move_queued_while_the_arm_brakes_for_a_stop_starts_where_it_stops(then):
    profile = PROFILES["panda"]
    controller = Controller(profile)
    setpoints = record_setpoints(controller)
    clock = SimulatedClock(controller)
    controller.servoON()
    assert controller.movePTPJointAbs((60.0, *profile.start[1:])).id == OK
    clock.wait(0.4)
    assert controller.stop().id == OK
    assert controller.is_moving()  # still braking
    delta = CarPosWithElbow(HgMatrix.from_xyz_rpy(0, 0, -20, 0, 0, 0), FREE, 0)
    arg = {"movePTPJointRel": (0.0, 0, 0, 5, 0, 0, 0), "movePTPJointAbs": tuple(profile.start), "moveLinearCartesianRel": delta}[then]
    assert getattr(controller, then)(arg).id == OK
    assert clock.sync().id == OK
    check_setpoints(profile, setpoints)


def record_setpoints(controller) -> list:
    """(time, joints, gripper) of every control cycle's setpoint, from now on."""
    log: list = []
    controller.cycle_hooks.append(lambda c: log.append((c.now, c.setpoint, c.gripper_setpoint)))
    return log


def check_setpoints(profile, log):
    dt = profile.control_cycle
    limits = [(j.lower, j.upper) for j in profile.joints]
    speeds = [j.max_velocity for j in profile.joints]
    previous = None
    for _, joints, _ in log:
        for q, (lo, hi) in zip(joints, limits):
            assert lo - 1e-6 <= q <= hi + 1e-6
        if previous is not None:
            for a, b, v in zip(previous, joints, speeds):
                assert abs(b - a) / dt <= v * 1.001 + 1e-6
        previous = joints


@given(
    t=st.floats(0.0, 5.0),
    length=st.floats(-0.01, 3.0),
    dt=st.sampled_from([0.001, 0.002, 0.004, 0.005, 1 / 240]),
    most=st.integers(1, 5000),
)
def test_quiet_cycles_skipped_at_once_end_where_running_them_one_by_one_does(t, length, dt, most):
    """The kernel's skip over quiet cycles adds up the motion's time as the cycles would, to the bit."""
    from mciscript.controller.kernel import _cycles_before

    end, count, time = t + length, 0, t
    while count < most and time + dt < end:
        time += dt
        count += 1
    assert _cycles_before(t, end, dt, most) == (count, time)
