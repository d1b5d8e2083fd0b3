"""The simulator backend: tracking, feedback from physics, contacts as alarms, grasping, and the
files a run writes (record, plot, snapshot, movie)."""

from __future__ import annotations

import csv
import math
import os
import io
import re
import subprocess
import sys

import pytest

from mciscript.backends import BackendError
from mciscript.backends.sim import Box, SimBackend, read_scene
from mciscript.cli import main
from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.mcitypes import FREE, OK, STATE_ALARM, STATUS_ERR, CarPosWithElbow, HgMatrix
from mciscript.profile import load_profile

PANDA = load_profile("panda")


def pose(x, y, z, roll=180, pitch=0, yaw=0):
    return CarPosWithElbow(HgMatrix.from_xyz_rpy(x, y, z, roll, pitch, yaw), FREE, 0)


@pytest.fixture
def sim():
    backends = []

    def make(*boxes):
        backend = SimBackend(PANDA, scene=boxes)
        backends.append(backend)
        controller = Controller(PANDA, backend)
        controller.servoON()
        return controller, SimulatedClock(controller), backend

    yield make
    for backend in backends:
        backend.close()


def test_the_arm_tracks_within_a_tenth_of_a_degree_at_rest(sim):
    controller, clock, _ = sim()
    assert controller.movePTPJointAbs((40.0, -20.0, 10.0, -110.0, 20.0, 120.0, 10.0)).id == OK
    assert clock.sync().id == OK
    clock.wait(0.2)
    joints = controller.getFeedbackPosJoint()[1]
    assert max(abs(a - b) for a, b in zip(joints, (40.0, -20.0, 10.0, -110.0, 20.0, 120.0, 10.0))) < 0.1


def test_feedback_comes_from_the_physics_not_from_the_setpoint(sim):
    controller, clock, _ = sim()
    controller.movePTPJointRel((30.0, 0, 0, 0, 0, 0, 0))
    clock.wait(0.3)
    measured, commanded = controller.getFeedbackPosJoint()[1], controller.setpoint
    assert measured != commanded
    assert max(abs(a - b) for a, b in zip(measured, commanded)) < 1.0


def drive(backend, target, seconds: float) -> list[str]:
    """Setpoints straight from the start configuration to target over `seconds`, sent to the backend
    cycle by cycle with no planner in between (as a wrong plan would): the alarms it raised."""
    start, cycle = PANDA.start, PANDA.control_cycle
    alarms = []
    for n in range(1, round(seconds / cycle) + 1):
        s = min(1.0, n * cycle / seconds)
        backend.command(tuple(a + (b - a) * s for a, b in zip(start, target)), 100.0)
        backend.step(cycle)
        alarms += [alarm.description for alarm in backend.poll_alarms()]
    return alarms


def test_the_hand_touching_the_floor_raises_an_alarm_naming_the_contact():
    backend = SimBackend(PANDA)
    alarms = drive(backend, (0.0, 100.0, 0.0, -30.0, 0.0, 120.0, 45.0), 2.0)
    backend.close()
    assert alarms and all(a.startswith("collision: panda_") and a.endswith(" touches the floor") for a in alarms), alarms


def test_the_arm_folding_onto_itself_raises_an_alarm_naming_both_links():
    """The physics does not collide the arm with itself; the periodic self-check sees it."""
    backend = SimBackend(PANDA)
    alarms = drive(backend, (0.0, 90.0, 0.0, -170.0, 0.0, 30.0, 45.0), 2.0)
    backend.close()
    assert any(re.fullmatch(r"collision: panda_link1 touches panda_\w+", a) for a in alarms), alarms


def test_an_alarm_stops_the_arm_and_blocks_motion_until_cleared(sim):
    """A box to pick is not an obstacle for the planner: the hand (not a finger) coming down on it
    is a collision at run time."""
    block = Box("the block", (100.0, 100.0, 100.0), (500.0, 90.0, 50.0), mass=5.0)
    controller, clock, _ = sim(block)
    assert controller.closeGripper().id == OK
    assert controller.movePTPCartesianAbs(pose(500, 0, 250)).id == OK
    assert controller.moveLinearCartesianAbs(pose(500, 0, 20)).id == OK
    assert clock.sync().id == STATUS_ERR
    assert controller.getState()[1] & STATE_ALARM
    alarms = controller.getActiveAlarm()[1]
    assert alarms[0].description == "collision: panda_hand touches the block"
    z = controller.getFeedbackPosCartesian()[1].carPos.z
    assert 50 < z < 80  # stopped on the block's top (z = 100), the hand's underside above the control point
    assert controller.movePTPJointRel((0, 0, 0, 5, 0, 0, 0)).id == STATUS_ERR
    assert controller.clearAlarms().id == OK
    assert controller.moveLinearCartesianRel(pose(0, 0, 100, 0, 0, 0)).id == OK
    assert clock.sync().id == OK


def test_the_gripper_closes_on_a_box_and_the_box_moves_with_it(sim):
    box = Box("cube", (40.0, 40.0, 40.0), (500.0, 0.0, 20.0))
    controller, clock, backend = sim(box)
    for motion in (
        lambda: controller.openGripper(),
        lambda: controller.movePTPCartesianAbs(pose(500, 0, 150)),
        lambda: controller.moveLinearCartesianAbs(pose(500, 0, 20)),
        lambda: controller.closeGripper(),
        lambda: controller.moveLinearCartesianRel(pose(0, 0, 150, 0, 0, 0)),
        lambda: controller.movePTPCartesianAbs(pose(300, 300, 170)),
        lambda: controller.moveLinearCartesianRel(pose(0, 0, -140, 0, 0, 0)),
        lambda: controller.openGripper(),
        lambda: controller.moveLinearCartesianRel(pose(0, 0, 100, 0, 0, 0)),
    ):
        assert motion().id == OK
    assert clock.sync().id == OK
    assert controller.getActiveAlarm()[1] == ()
    x, y, z = backend.box_positions()["cube"]
    assert abs(x - 300) < 10 and abs(y - 300) < 10 and abs(z - 20) < 2


def test_a_box_in_the_way_of_the_arm_raises_an_alarm_naming_it(sim):
    """A fixed box the planner was not told of (this controller's planner knows no scene)."""
    wall = Box("the wall", (40.0, 400.0, 400.0), (450.0, 0.0, 200.0), fixed=True)
    controller, clock, _ = sim(wall)
    controller.movePTPCartesianAbs(pose(550, 0, 300))
    clock.sync()
    descriptions = [a.description for a in controller.getActiveAlarm()[1]]
    assert any("touches the wall" in d for d in descriptions), descriptions


def run_mci(tmp_path, program: str, *options: str):
    path = tmp_path / "p.mci"
    path.write_text(program)
    out, err = io.StringIO(), io.StringIO()
    return main(["run", *options, str(path)], out, err), out.getvalue(), err.getvalue()


PROGRAM = """
servoON
movePTPJointRel [20, 0, 0, 0, 0, 0, 0]
moveLinearCartesianRel pose(0, 0, -100, 0, 0, 0)
sync
"""


def test_record_plot_snapshot_and_movie(tmp_path):
    files = {name: str(tmp_path / name) for name in ("run.csv", "plot.png", "snap.png", "run.gif")}
    code, _, err = run_mci(tmp_path, PROGRAM, "--record", files["run.csv"], "--plot", files["plot.png"],
                           "--snapshot", files["snap.png"], "--movie", files["run.gif"])
    assert code == 0, err
    with open(files["run.csv"]) as f:
        rows = list(csv.reader(f))
    assert rows[0][:2] == ["time_s", "cmd_j1_deg"] and rows[0][-1] == "state"
    assert len(rows) > 100
    assert abs(float(rows[-1][8]) - 20.0) < 0.1  # measured J1 at the end
    for name in ("plot.png", "snap.png"):
        with open(files[name], "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    with Image.open(files["run.gif"]) as movie:
        assert movie.format == "GIF" and movie.size == (320, 240)
        seconds = float(rows[-1][0])
        assert abs(movie.n_frames - seconds / 0.1) <= 2  # a frame every 0.1 s of simulated time
        assert movie.info["duration"] == 100  # played in real time


def test_a_long_movie_keeps_a_bounded_number_of_frames():
    from types import SimpleNamespace

    from mciscript.recording import MAX_MOVIE_FRAMES, Movie

    controller = SimpleNamespace(now=0.0, cycle_hooks=[])
    backend = SimpleNamespace(state=lambda: None)
    movie = Movie(controller, backend, width=8, height=6)
    for step in range(1, 600_001):  # ten simulated minutes of 1 ms cycles
        controller.now = step * 0.001
        movie.on_cycle(controller)
    assert MAX_MOVIE_FRAMES // 2 <= len(movie.frames) < MAX_MOVIE_FRAMES
    assert abs(len(movie.frames) * movie.period - 600.0) < 2 * movie.period  # it still spans the whole run


@pytest.mark.parametrize("scene", ["pick_place", "palletise"])
def test_pictures_frame_the_arm_and_the_objects_so_that_they_fill_the_picture(scene):
    import numpy as np

    from mciscript.backends.sim import _framing

    folder = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "programs", "examples")
    backend = SimBackend(PANDA, scene=read_scene(os.path.join(folder, f"{scene}.scene.toml")))
    p, width, height = backend.p, 320, 240
    view, projection = _framing(p, backend.bounds(), width / height)
    _, _, _, _, segmentation = p.getCameraImage(width, height, view, projection, renderer=p.ER_TINY_RENDERER,
                                                physicsClientId=backend.client)
    backend.close()
    seen = np.reshape(np.asarray(segmentation), (height, width))
    ids = seen & ((1 << 24) - 1)  # the low bits are the body
    things = (seen >= 0) & (ids != backend.floor)
    rows, columns = np.nonzero(things)
    # Every object is in the picture, and together they span most of its width or height without leaving it.
    assert {int(i) for i in np.unique(ids[things])} == {backend.robot, *backend._boxes}
    spans = ((rows.max() - rows.min() + 1) / height, (columns.max() - columns.min() + 1) / width)
    assert max(spans) > 0.8, spans
    assert rows.min() > 0 and columns.min() > 0 and rows.max() < height - 1 and columns.max() < width - 1


def test_the_record_is_complete_when_the_program_aborts(tmp_path):
    record = str(tmp_path / "run.csv")
    code, _, err = run_mci(tmp_path, "servoON\nmovePTPJointRel [30, 0, 0, 0, 0, 0, 0]\nwait 0.3\nsetSpeedJoint 150\n",
                           "--record", record)
    assert code == 1 and "VALUE_ERR" in err
    with open(record) as f:
        rows = list(csv.reader(f))
    times = [float(r[0]) for r in rows[1:]]
    assert times[-1] > 0.3  # the rows of the deceleration after the abort are there too
    assert abs(float(rows[-1][8]) - float(rows[-1][1])) < 0.1  # at rest at the end


def test_a_scene_file_beside_the_program_is_loaded(tmp_path):
    (tmp_path / "p.scene.toml").write_text("[[boxes]]\nname = 'pillar'\nsize = [60, 60, 600]\nposition = [300, -400, 300]\n"
                                          "fixed = true\n[[boxes]]\nname = 'block'\nsize = [100, 100, 100]\n"
                                          "position = [500, 90, 50]\nmass = 5\n")
    code, out, err = run_mci(tmp_path, "servoON\ntry movePTPCartesianAbs pose(300, -400, 300, 180, 0, 0)\nprint rc.name\n"
                                       "closeGripper\nmovePTPCartesianAbs pose(500, 0, 250, 180, 0, 0)\n"
                                       "moveLinearCartesianAbs pose(500, 0, 20, 180, 0, 0)\ntry sync\n"
                                       "getActiveAlarm -> a\nprint a[0].description\n")
    # The fixed pillar is an obstacle for the planner; the block, an object, is in the simulation.
    assert (code, out) == (0, "VALUE_ERR\ncollision: panda_hand touches block\n"), err


def test_import_prints_nothing(tmp_path):
    path = tmp_path / "p.mci"
    path.write_text("servoON\n")
    result = subprocess.run([sys.executable, "-m", "mciscript", "run", str(path)], capture_output=True, text=True)
    assert (result.returncode, result.stdout, result.stderr) == (0, "", "")


def test_a_backend_that_fails_while_time_passes_exits_4(tmp_path, monkeypatch):
    def fail(self, dt):
        raise BackendError("the simulator window was closed")

    monkeypatch.setattr(SimBackend, "step", fail)
    code, _, err = run_mci(tmp_path, "servoON\nprint 1\nwait 1\nprint 2\n")
    assert code == 4
    assert "p.mci:3: error: the simulator window was closed" in err


def test_recorded_times_increase_through_a_wait_during_motion(tmp_path):
    record = str(tmp_path / "run.csv")
    code, _, err = run_mci(tmp_path, "servoON\nmovePTPJointRel [40, 0, 0, 0, 0, 0, 0]\nwait 1\nsync\n",
                           "--backend", "kinematic", "--record", record, "--plot", str(tmp_path / "p.png"))
    assert code == 0, err
    with open(record) as f:
        times = [float(r[0]) for r in list(csv.reader(f))[1:]]
    assert all(b - a == pytest.approx(0.01) for a, b in zip(times, times[1:]))


def test_the_pick_and_place_example_really_moves_its_box():
    from mciscript.checker import analyse
    from mciscript.interpreter import Interpreter
    from mciscript.loader import read_source

    folder = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "programs", "examples")
    backend = SimBackend(PANDA, scene=read_scene(os.path.join(folder, "pick_place.scene.toml")))
    controller = Controller(PANDA, backend)
    clock = SimulatedClock(controller)
    program, resolution, errors = analyse(read_source(os.path.join(folder, "pick_place.mci")), folder)
    assert not errors
    before = dict(backend.box_positions())
    Interpreter(controller, clock, io.StringIO()).run(program, resolution)
    clock.drain()
    after = backend.box_positions()
    backend.close()
    moved = [name for name in before if math.dist(before[name], after[name]) > 100]
    assert len(moved) == 1
    x, y, _ = after[moved[0]]
    assert abs(x - 350) < 5 and abs(y - 250) < 5


@pytest.mark.parametrize("robot", ["panda", "xarm6", "crane_x7"])
def test_no_alarm_at_the_start_configuration_of_each_profile(robot):
    profile = load_profile(robot)
    backend = SimBackend(profile)
    controller = Controller(profile, backend)
    SimulatedClock(controller).wait(0.5)
    assert controller.getActiveAlarm()[1] == ()
    backend.close()
