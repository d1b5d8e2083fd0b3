"""Jerk-limited timing laws on a path parameter, computed by Ruckig (point to point only).

Every motion is a path q(s), s from 0 to 1, and a timing law s(t). PTP moves
are straight lines in joint space and linear moves straight lines in
Cartesian space, so one 1-DoF Ruckig profile on s moves all joints (or the
control point) together: they start and stop at the same time. Pause and
stop are a braking law from the current (s, ṡ, s̈) to rest; resume is a new
law from there to s = 1 on the same path. Ruckig's waypoint feature is never
used: the free version sends waypoint trajectories to a remote service.
"""

from __future__ import annotations

import atexit
import math
from dataclasses import dataclass

from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

_RUCKIG = Ruckig(1)  # offline use: no control cycle, no waypoints


@atexit.register
def _release_ruckig() -> None:
    """Free the instance before Python's finalisation: nanobind reports an instance still alive
    when its module goes ("nanobind: leaked 1 instances!" on stderr), and a module's globals may
    outlive that check while a daemon thread (the control loop's messages, an ORB's) is about."""
    global _RUCKIG
    _RUCKIG = None


@dataclass(frozen=True)
class PathLimits:
    """Peak speed, acceleration and jerk of the path parameter s (1/s, 1/s², 1/s³)."""

    velocity: float
    acceleration: float
    jerk: float

    @staticmethod
    def from_speed(velocity: float, accel_time: float) -> PathLimits:
        """Limits whose acceleration from rest to full speed takes accel_time: a jerk-limited
        ramp with no constant-acceleration phase (a = 2v/T, j = 4v/T²)."""
        return PathLimits(velocity, 2.0 * velocity / accel_time, 4.0 * velocity / accel_time**2)


class TimingLaw:
    """s(t) from a start state to rest; t counts from the law's own start."""

    __slots__ = ("trajectory", "duration", "end")

    def __init__(self, trajectory: Trajectory, end: float):
        self.trajectory = trajectory
        self.duration = float(trajectory.duration)
        self.end = end

    def at(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at time t; at rest at the end once t passes the duration."""
        if t >= self.duration:
            return self.end, 0.0, 0.0
        position, velocity, acceleration = self.trajectory.at_time(t)
        return position[0], velocity[0], acceleration[0]

    @staticmethod
    def to_position(state: tuple[float, float, float], target: float, limits: PathLimits) -> TimingLaw:
        """From (s, ṡ, s̈) to rest at s = target."""
        inp = _input(state, limits)
        inp.target_position = [target]
        inp.target_velocity = [0.0]
        inp.target_acceleration = [0.0]
        return TimingLaw(_calculate(inp), target)

    @staticmethod
    def brake(state: tuple[float, float, float], limits: PathLimits) -> TimingLaw:
        """From (s, ṡ, s̈) to rest as soon as the limits allow, staying on the path."""
        inp = _input(state, limits)
        inp.control_interface = ControlInterface.Velocity
        inp.target_velocity = [0.0]
        inp.target_acceleration = [0.0]
        trajectory = _calculate(inp)
        end, _, _ = TimingLaw(trajectory, math.nan).at_end()
        return TimingLaw(trajectory, end)

    def at_end(self) -> tuple[float, float, float]:
        position, velocity, acceleration = self.trajectory.at_time(self.duration)
        return position[0], velocity[0], acceleration[0]


def _input(state: tuple[float, float, float], limits: PathLimits) -> InputParameter:
    inp = InputParameter(1)
    inp.current_position = [state[0]]
    inp.current_velocity = [state[1]]
    inp.current_acceleration = [state[2]]
    inp.max_velocity = [limits.velocity]
    inp.max_acceleration = [limits.acceleration]
    inp.max_jerk = [limits.jerk]
    return inp


def _calculate(inp: InputParameter) -> Trajectory:
    trajectory = Trajectory(1)
    result = _RUCKIG.calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise ArithmeticError(f"Ruckig could not plan the timing ({result})")
    return trajectory
