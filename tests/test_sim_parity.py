"""Parity: every motion golden program gives the same feedback on the simulator as on the
kinematic backend (the reference), within the tracking tolerance the profile declares."""

from __future__ import annotations

import functools
import io
import os

import pytest

from mciscript.backends import open_backend
from mciscript.checker import analyse
from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.golden import find_programs, read_expectation
from mciscript.interpreter import Interpreter
from mciscript.loader import read_source
from mciscript.planner.kinematics import ArmKinematics
from mciscript.profile import load_profile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MOTION_PROGRAMS = find_programs([os.path.join(ROOT, "programs", "motion")])


def feedback_of(path: str, backend_name: str):
    """Every value the program's getFeedbackPosJoint and getFeedbackPosCartesian calls returned."""
    options = read_expectation(path).options
    robot = options[options.index("--robot") + 1] if "--robot" in options else "panda"
    profile = load_profile(robot)
    backend = open_backend(backend_name, profile, scene=None)
    controller = Controller(profile, backend)
    seen = []
    for name in ("getFeedbackPosJoint", "getFeedbackPosCartesian"):
        method = getattr(controller, name)

        def recording(method=method, name=name):
            result = method()
            seen.append((name, controller.now, result[1]))
            return result

        setattr(controller, name, recording)
    program, resolution, errors = analyse(read_source(path), os.path.dirname(path))
    assert not errors
    clock = SimulatedClock(controller)
    try:
        Interpreter(controller, clock, io.StringIO()).run(program, resolution)
        clock.drain()
    except Exception as e:  # an expected abort (error programs) ends both runs the same way
        seen.append(("abort", controller.now, type(e).__name__))
    finally:
        backend.close()
    return profile, seen


@functools.cache
def label_bits(robot: str) -> int:
    """The structFlag bits of a profile that name a solution but no branch."""
    return ArmKinematics(load_profile(robot)).label_mask


@pytest.mark.parametrize("path", MOTION_PROGRAMS, ids=lambda p: os.path.basename(p))
def test_sim_agrees_with_kinematic(path):
    profile, reference = feedback_of(path, "kinematic")
    _, simulated = feedback_of(path, "sim")
    tolerance = profile.planner.tracking_tolerance
    assert [(n, round(t, 6)) for n, t, _ in simulated] == [(n, round(t, 6)) for n, t, _ in reference]  # same calls, same times
    for (name, t, expected), (_, _, got) in zip(reference, simulated):
        if name == "getFeedbackPosJoint":
            worst = max(abs(a - b) for a, b in zip(expected, got))
            assert worst <= tolerance, f"{name} at {t:.3f} s differs by {worst:.4f} degrees"
        elif name == "getFeedbackPosCartesian":
            worst = max(abs(a - b) for a, b in zip(expected.carPos.translation, got.carPos.translation))
            assert worst <= tolerance * profile.planner.tracking_mm_per_degree, f"{name} at {t:.3f} s differs by {worst:.4f} mm"
            # A label bit (a joint's sign, say: it names no branch) may differ where the joint
            # sits on its edge, as the Panda's J1 and J5 do at the ready pose; branch bits may not.
            labels = label_bits(profile.name)
            assert got.structFlag & ~labels == expected.structFlag & ~labels
