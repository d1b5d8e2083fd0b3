"""The collision pre-flight: motions that would bring the arm into itself, the floor or a fixed box
are refused when they are queued (VALUE_ERR naming the links and where along the path), on every
backend, and nothing moves; free paths are accepted; the margin comes from the profile."""

from __future__ import annotations

import glob
import io
import os
import re

import pytest

from mciscript.backends import open_backend
from mciscript.backends.scene import Box
from mciscript.cli import main
from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.mcitypes import FREE, OK, VALUE_ERR, CarPosWithElbow, HgMatrix
from mciscript.planner.planner import Planner, PlanError
from mciscript.profile import load_profile

from tests.test_profile import variant

PANDA = load_profile("panda")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = sorted(glob.glob(os.path.join(ROOT, "programs", "examples", "*.mci")))
INTO_THE_FLOOR = (0.0, 100.0, 0.0, -30.0, 0.0, 120.0, 45.0)  # links 6 to 8 up to 210 mm below the floor
FOLDED = (0.0, 90.0, 0.0, -170.0, 0.0, 30.0, 45.0)  # the hand down on link 1


def pose(x, y, z, roll=180, pitch=0, yaw=0):
    return CarPosWithElbow(HgMatrix.from_xyz_rpy(x, y, z, roll, pitch, yaw), FREE, 0)


@pytest.fixture(params=["kinematic", "sim"])
def arm(request):
    """A controller on each backend, and its clock; the backend is closed afterwards."""
    made = []

    def make(profile=PANDA, fixed_boxes=()):
        backend = open_backend(request.param, profile, scene=None)
        made.append(backend)
        controller = Controller(profile, backend, Planner(profile, fixed_boxes))
        controller.servoON()
        return controller, SimulatedClock(controller)

    yield make
    for backend in made:
        backend.close()


def assert_nothing_moved(controller, clock, joints):
    clock.wait(0.5)
    measured = controller.getFeedbackPosJoint()[1]
    assert max(abs(a - b) for a, b in zip(measured, joints)) < 0.1
    assert controller.getActiveAlarm()[1] == ()


def test_a_ptp_move_into_the_floor_is_refused_and_nothing_moves(arm):
    controller, clock = arm()
    before = controller.getFeedbackPosJoint()[1]
    result = controller.movePTPJointAbs(INTO_THE_FLOOR)
    assert result.id == VALUE_ERR
    assert re.fullmatch(r"[\d.]+ % along the move: panda_\w+ would come [\d.]+ mm from the floor, "
                        r"inside the collision margin of 10 mm", result.comment), result.comment
    assert_nothing_moved(controller, clock, before)


def test_a_ptp_move_that_folds_the_arm_onto_itself_is_refused_naming_both_links(arm):
    controller, clock = arm()
    before = controller.getFeedbackPosJoint()[1]
    result = controller.movePTPJointAbs(FOLDED)
    assert result.id == VALUE_ERR
    match = re.fullmatch(r"([\d.]+) % along the move: (panda_\w+) would come [\d.]+ mm from (panda_\w+), .*", result.comment)
    assert match, result.comment
    assert 0 < float(match[1]) < 100
    assert "panda_link1" in (match[2], match[3])
    assert_nothing_moved(controller, clock, before)


def refused_at(controller, target) -> float:
    """The mm along the path at which a linear move is refused for coming too close to the floor."""
    result = controller.moveLinearCartesianAbs(target)
    assert result.id == VALUE_ERR, result
    match = re.fullmatch(r"([\d.]+) mm along the path: panda_\w+ would come [\d.]+ mm from the floor, .*", result.comment)
    assert match, result.comment
    return float(match[1])


def test_a_linear_move_into_the_floor_is_refused_with_the_distance_along_it(arm):
    controller, clock = arm()
    assert controller.moveLinearCartesianAbs(pose(450, 0, 150)).id == OK
    assert clock.sync().id == OK
    before = controller.getFeedbackPosJoint()[1]
    distance = refused_at(controller, pose(450, 0, -50))
    # The fingertips reach a few mm below the control point: they are 10 mm above the floor
    # (the margin) with the control point a little above 10 mm.
    assert 120 < distance < 140
    assert_nothing_moved(controller, clock, before)
    # The distance is where the path really comes too close: stopping 2 mm before it is accepted.
    assert controller.moveLinearCartesianAbs(pose(450, 0, 150 - distance + 2)).id == OK
    assert clock.sync().id == OK
    assert controller.getActiveAlarm()[1] == ()


def test_the_margin_comes_from_the_profile(tmp_path, arm):
    narrow = load_profile(str(variant(tmp_path, "[defaults]", "[planner]\ncollision_margin = 3\n\n[defaults]")))
    assert narrow.planner.collision_margin == 3
    distances = []
    for profile in (PANDA, narrow):
        controller, clock = arm(profile)
        assert controller.moveLinearCartesianAbs(pose(450, 0, 150)).id == OK
        clock.sync()
        distances.append(refused_at(controller, pose(450, 0, -50)))
    # Straight down, a margin 7 mm narrower lets the hand go 7 mm further (to the 1 mm the check resolves).
    assert distances[1] - distances[0] == pytest.approx(7.0, abs=1.0)


def test_a_fixed_box_is_an_obstacle_and_a_box_to_pick_is_not(arm):
    wall = Box("the wall", (40.0, 400.0, 400.0), (450.0, 0.0, 200.0), fixed=True)
    controller, _ = arm(fixed_boxes=(wall,))
    result = controller.movePTPCartesianAbs(pose(550, 0, 300))
    assert result.id == VALUE_ERR
    assert re.fullmatch(r"[\d.]+ % along the move: panda_\w+ would come [\d.]+ mm from the wall, .*", result.comment)
    free, clock = arm()  # the same move without the wall
    assert free.movePTPCartesianAbs(pose(550, 0, 300)).id == OK
    assert clock.sync().id == OK


def test_the_gripper_may_go_down_onto_a_box_it_is_to_grasp(arm):
    cube = Box("cube", (40.0, 40.0, 40.0), (500.0, 0.0, 20.0))  # not fixed: an object to pick
    controller, clock = arm(fixed_boxes=())
    assert controller.openGripper().id == OK
    assert controller.movePTPCartesianAbs(pose(500, 0, 150)).id == OK
    assert controller.moveLinearCartesianAbs(pose(cube.position[0], 0, 20)).id == OK
    assert clock.sync().id == OK


def test_a_pair_already_inside_the_margin_may_move_apart_but_not_closer(tmp_path):
    """An arm that stands closer to the floor than the margin (stopped there on another profile, or
    by an alarm) may leave, not go closer."""
    controller = Controller(PANDA)
    settings = controller.settings
    planner = Planner(PANDA)
    narrow = Planner(load_profile(str(variant(tmp_path, "[defaults]", "[planner]\ncollision_margin = 3\n\n[defaults]"))))
    low = narrow.linear(PANDA.start, pose(450, 0, 14), settings).target  # fingertips a few mm above the floor
    assert planner.collisions.distances(low).min() < 0.010
    with pytest.raises(PlanError, match="mm from the floor"):
        planner.ptp_joint(PANDA.start, low, settings)  # from outside the margin, into it: refused
    assert planner.linear(low, pose(450, 0, 100), settings).limits is not None  # away from the floor
    assert planner.linear(low, pose(500, 0, 14), settings).limits is not None  # along it, no closer
    with pytest.raises(PlanError, match="mm from the floor"):
        planner.linear(low, pose(450, 0, 11), settings)  # closer


def run_cli(path: str, backend: str) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(["run", "--backend", backend, path], out, err)
    return code, out.getvalue() + err.getvalue()


PREFLIGHT = re.compile(r"would (come [\d.]+ mm from|collide with)")


@pytest.mark.parametrize("backend", ["kinematic", "sim"])
@pytest.mark.parametrize("path", EXAMPLES, ids=os.path.basename)
def test_the_examples_paths_are_accepted(path, backend):
    """Every motion of the examples passes the pre-flight, but for the one refused on purpose
    (it says so in its # expect: lines)."""
    meant = 0
    if backend == "sim":  # the scene beside an example is the simulator's; its fixed boxes are obstacles there
        with open(path, encoding="utf-8") as f:
            meant = len(PREFLIGHT.findall("".join(line for line in f if line.startswith("# expect:"))))
    code, output = run_cli(path, backend)
    assert len(PREFLIGHT.findall(output)) == meant, output


def test_on_the_serial_backend_a_move_into_the_floor_is_refused_before_any_servo_moves(tmp_path):
    from mciscript.backends.dynamixel import servo_bus

    servo_bus.register_bus("collision_arm", servo_bus.crane_x7_bus(clock=servo_bus.WallClock()))
    try:
        path = tmp_path / "p.mci"
        path.write_text("servoON\ngetFeedbackPosJoint -> before\n"
                        "try movePTPJointAbs [0, -90, 0, -90, 0, 0, 0]\nprint rc\nwait 0.3\n"
                        "getFeedbackPosJoint -> after\nmoved = false\nfor i in range(len(before)) {\n"
                        "    moved = moved or abs(after[i] - before[i]) > 0.5\n}\nprint moved\n")
        out, err = io.StringIO(), io.StringIO()
        code = main(["run", "--backend", "serial", "--robot", "crane_x7", "--port", "dxlsim://collision_arm", str(path)], out, err)
    finally:
        servo_bus.unregister_bus("collision_arm")
    assert code == 0, err.getvalue()
    refusal, moved = out.getvalue().splitlines()
    assert re.fullmatch(r'VALUE_ERR "[\d.]+ % along the move: crane_x7_\w+ would come [\d.]+ mm from the floor, .*"', refusal), refusal
    assert moved == "false"
