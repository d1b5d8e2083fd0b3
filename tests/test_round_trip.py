"""A feedback pose passed back to a Cartesian move reaches the same joints (docs/controller.md,
elbow and structFlag), on the profiles whose structFlag bits tell every IK solution apart."""

from __future__ import annotations

import pytest

from tests.round_trip import round_trip


@pytest.mark.parametrize("robot", ["panda", "crane_x7"])
def test_a_taught_pose_brings_the_arm_back_to_the_same_joints(robot):
    tried, same, misses = round_trip(robot, 60)
    assert tried == 60
    assert same == tried, "\n".join(misses)
