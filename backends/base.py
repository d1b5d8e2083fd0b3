"""The one interface every backend implements (as pyserial's ports share one base class).

A backend is what moves the arm. Each control cycle the controller gives it a
setpoint (the joints in degrees and the gripper opening in %), lets one cycle
of time pass, and reads back what the backend measures. Alarms the backend
detects (a collision, a tracking error, a servo fault) are collected by the
controller with `poll_alarms`.
"""

from __future__ import annotations

from mciscript.errors import BackendError  # noqa: F401 -- backends raise it; defined with the other errors
from mciscript.mcitypes import Alarm


class Backend:
    name = "backend"
    # True when the backend integrates physics in each cycle (the simulator): on the wall clock a
    # late cycle is then made up by running every missed one, not by one longer step.
    physics_steps = False
    # False when the backend tracks the setpoint exactly and keeps no state of its own (the
    # kinematic one): on simulated time the cycles in which no motion starts or ends may then be
    # run at once, the trajectory evaluated where they end.
    needs_every_cycle = True
    # How many cycles the feedback trails the setpoints, for the tracking check: 0, it is where
    # this cycle's setpoint put it (the simulated backends); 1, it was read right after this
    # cycle's setpoint went out, so the arm is anywhere between it and the one before; 2, it was
    # read right after the last cycle's went out (a real arm: backends/serial.py).
    feedback_lag = 0

    def __init__(self, profile):
        self.profile = profile

    def command(self, joints: tuple[float, ...], gripper: float) -> None:
        """The setpoint for the coming cycle: joints (degrees, J1..Jn), gripper opening (%)."""
        raise NotImplementedError

    def step(self, dt: float) -> None:
        """Let one control cycle of dt seconds pass."""
        raise NotImplementedError

    def feedback(self) -> tuple[tuple[float, ...], float]:
        """The measured joints (degrees) and gripper opening (%)."""
        raise NotImplementedError

    def set_servo(self, on: bool) -> tuple[float, ...] | None:
        """Servo on or off (torque, on a real arm). At servo on, a backend whose arm may have moved
        while off returns the joints to hold (its present position); the simulated backends hold
        the joints either way and return None."""
        return None

    def poll_alarms(self) -> list[Alarm]:
        """Alarms raised since the last call."""
        return []

    def close(self) -> None:
        """Release what the backend holds (a window, a serial port)."""
