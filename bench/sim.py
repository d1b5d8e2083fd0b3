"""Benchmark: the pick-and-place example on the simulator, against a bare PyBullet loop.

Side by side in this run:
- mciscript: programs/examples/pick_place.mci on the sim backend; its wall time
  beyond start-up (the program's statements and the drain at the end, after the
  simulator, the planner and the controller are made), and the start-up apart.
- bare PyBullet: the same Panda URDF on the same floor, at PyBullet's default
  240 Hz, without self-collision, for the same simulated time, replaying the
  joint setpoints recorded from the mciscript run (one motor command and one
  physics step per step, nothing else): what PyBullet alone costs.
The figure that counts is the ratio of the two (target: at most 3), in wall time; the CPU
time of each is printed too, as the machine is shared and wall time counts others' work.
Usage: python bench/sim.py [REPEATS]
"""

from __future__ import annotations

import io
import math
import os
import statistics
import sys
import time

from mciscript.backends.kinematic import KinematicBackend
from mciscript.backends.sim import SimBackend, _import_pybullet, read_scene
from mciscript.checker import analyse
from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.interpreter import Interpreter
from mciscript.loader import read_source
from mciscript.planner.kinematics import urdf_path
from mciscript.planner.planner import Planner
from mciscript.profile import load_profile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROGRAM = os.path.join(ROOT, "programs", "examples", "pick_place.mci")
SCENE = os.path.join(ROOT, "programs", "examples", "pick_place.scene.toml")
BARE_RATE = 240.0  # Hz: PyBullet's default time step


def run_program(profile, record: bool = False, kinematic: bool = False):
    """(simulated s, start-up wall s, (wall s, CPU s) beyond start-up, setpoints) of the example,
    on the simulator (or on the kinematic backend: what the controller, planner and interpreter cost)."""
    program, resolution, errors = analyse(read_source(PROGRAM), os.path.dirname(PROGRAM))
    assert not errors, errors[0].format()
    boxes = read_scene(SCENE)
    t0 = time.perf_counter()
    planner = Planner(profile, tuple(b for b in boxes if b.fixed))
    backend = KinematicBackend(profile) if kinematic else SimBackend(profile, scene=boxes)
    controller = Controller(profile, backend, planner)
    clock = SimulatedClock(controller)
    setpoints: list = []
    if record:
        controller.cycle_hooks.append(lambda c: setpoints.append((c.now, c.setpoint)))
    t1, c1 = time.perf_counter(), time.process_time()
    Interpreter(controller, clock, io.StringIO()).run(program, resolution)
    clock.drain()
    t2, c2 = time.perf_counter(), time.process_time()
    assert controller.getActiveAlarm()[1] == (), controller.getActiveAlarm()
    backend.close()
    return clock.now(), t1 - t0, (t2 - t1, c2 - c1), setpoints


def bare_pybullet(profile, setpoints, simulated: float) -> float:
    """(wall s, CPU s) of the bare loop (the set-up not counted): 240 Hz, no self-collision."""
    p = _import_pybullet()
    import pybullet_data

    client = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    p.setTimeStep(1.0 / BARE_RATE, physicsClientId=client)
    p.loadURDF("plane.urdf", physicsClientId=client)
    robot = p.loadURDF(urdf_path(profile), useFixedBase=True, physicsClientId=client)
    names = {p.getJointInfo(robot, i, physicsClientId=client)[1].decode(): i
             for i in range(p.getNumJoints(robot, physicsClientId=client))}
    arm = [names[j.urdf_name] for j in profile.joints]
    for index, angle in zip(arm, profile.start):
        p.resetJointState(robot, index, math.radians(angle), physicsClientId=client)
    steps = round(simulated * BARE_RATE)
    cycle = profile.control_cycle
    targets = [[math.radians(a) for a in setpoints[min(len(setpoints) - 1, round(k / BARE_RATE / cycle))][1]]
               for k in range(1, steps + 1)]
    t0, c0 = time.perf_counter(), time.process_time()
    for target in targets:
        p.setJointMotorControlArray(robot, arm, p.POSITION_CONTROL, targetPositions=target, physicsClientId=client)
        p.stepSimulation(physicsClientId=client)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    p.disconnect(physicsClientId=client)
    return wall, cpu


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    profile = load_profile("panda")
    simulated, _, _, setpoints = run_program(profile, record=True)  # also warms imports and disk caches
    startups, runs, bares, kinematics = [], [], [], []
    for _ in range(repeats):  # interleaved, so that all see the same load of the machine
        _, startup, run, _ = run_program(profile)
        startups.append(startup)
        runs.append(run)
        bares.append(bare_pybullet(profile, setpoints, simulated))
        kinematics.append(run_program(profile, kinematic=True)[2])
    startup = statistics.median(startups)
    (run, run_cpu), (bare, bare_cpu), (kinematic, _) = (tuple(map(statistics.median, zip(*times)))
                                                        for times in (runs, bares, kinematics))
    print(f"{os.path.relpath(PROGRAM, ROOT)}: {simulated:.2f} s simulated, median of {repeats}")
    print(f"  mciscript on the sim backend, beyond start-up  {run:7.3f} s wall = {simulated / run:6.1f} simulated s per wall s,"
          f" {run_cpu:.3f} s CPU  (start-up {startup:.3f} s)")
    print(f"  bare PyBullet loop, {BARE_RATE:.0f} Hz, no self-collision   {bare:7.3f} s wall = {simulated / bare:6.1f} simulated s per wall s,"
          f" {bare_cpu:.3f} s CPU")
    print(f"ratio mciscript / bare PyBullet: {run / bare:.2f}x wall, {run_cpu / bare_cpu:.2f}x CPU (target <= 3x); "
          f"of it the kinematic backend's run (controller, planner, interpreter): {kinematic / bare:.2f}x")

if __name__ == "__main__":
    main()
