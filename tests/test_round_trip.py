"""A feedback pose passed back to a Cartesian move reaches the same joints (docs/controller.md,
elbow and structFlag), on the profiles whose structFlag bits tell every IK solution apart."""

from __future__ import annotations

import pytest

from mciscript.mcitypes import HgMatrix
from tests.round_trip import round_trip


@pytest.mark.parametrize("robot", ["panda", "crane_x7"])
def test_a_taught_pose_brings_the_arm_back_to_the_same_joints(robot):
    tried, same, misses = round_trip(robot, 60)
    assert tried == 60
    assert same == tried, "\n".join(misses)


def test_the_xarm6_turn_bits_tell_a_whole_turn_apart():
    """J1, J4 and J6 of the xArm6 turn +-360 degrees: a pose has a solution a whole turn away in
    each, and the turn bits of the feedback's flag bring the arm back to the one it was on."""
    from itertools import product

    from mciscript.planner.kinematics import ArmKinematics
    from mciscript.profile import load_profile

    profile = load_profile("xarm6")
    kin = ArmKinematics(profile)
    tool, base = profile.defaults.control_point_offset, HgMatrix.identity()
    flags = set()
    for j1, j4, j6 in product((100.0, 100.0 - 360.0), (50.0, 50.0 - 360.0), (-30.0, -30.0 + 360.0)):
        q = (j1, -40.0, -70.0, j4, 80.0, j6)
        pose = kin.pose(q, base, tool)
        flags.add(pose.structFlag)
        result = kin.solve(pose, profile.start, base, tool)
        assert result.joints is not None
        assert max(abs(a - b) for a, b in zip(result.joints, q)) < 1e-4, (q, result.joints)
    assert len(flags) == 8  # every turn has a flag of its own
