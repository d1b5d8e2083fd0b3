"""The tracking check against a backend whose feedback trails the setpoints (a real arm's)."""

from __future__ import annotations

import dataclasses

import pytest

from mciscript.backends.base import Backend
from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.controller.kernel import ALARM_TRACKING
from mciscript.profile import load_profile


class TrailingBackend(Backend):
    """Reports, each cycle, the setpoint of `behind` cycles ago: a servo that answered at the
    very start of the span it may be in."""

    name = "trailing"

    def __init__(self, profile, lag: int, behind: int):
        super().__init__(profile)
        self.feedback_lag = lag
        self.sent = [tuple(float(q) for q in profile.start)] * (behind + 1)
        self.behind = behind

    def command(self, joints, gripper):
        self.sent.append(tuple(joints))

    def step(self, dt):
        pass

    def feedback(self):
        return self.sent[-1 - self.behind], 0.0


def tracking_alarms(lag: int, behind: int) -> list[str]:
    """The tracking alarms of a joint move on a TrailingBackend, with a bound so tight (0.05
    degrees) that one cycle's travel is past it."""
    profile = load_profile("panda")
    profile = dataclasses.replace(profile, planner=dataclasses.replace(profile.planner, tracking_error_limit=0.05))
    controller = Controller(profile, TrailingBackend(profile, lag, behind))
    clock = SimulatedClock(controller)
    controller.servoON()
    target = list(profile.start)
    target[0] += 30.0
    assert controller.movePTPJointAbs(tuple(target)).id == 0
    clock.drain()
    _, alarms = controller.getActiveAlarm()
    return [a.description for a in alarms if a.code == ALARM_TRACKING]


def test_feedback_answering_the_setpoint_before_last_is_on_track_when_it_lags_two_cycles():
    assert tracking_alarms(lag=2, behind=2) == []


@pytest.mark.parametrize("lag, behind", [(2, 3), (1, 2), (0, 1)])
def test_feedback_further_behind_than_the_lag_allows_is_an_alarm(lag, behind):
    [alarm] = tracking_alarms(lag, behind)
    assert alarm.startswith("tracking error: J1 is ")
