"""A feedback pose passed back to a Cartesian move reaches the same joints (docs/controller.md,
elbow and structFlag), on the profiles whose structFlag bits tell every IK solution apart."""

from __future__ import annotations

import pytest

from mciscript.mcitypes import CarPosWithElbow, HgMatrix
from mciscript.planner.kinematics import ArmKinematics
from mciscript.profile import load_profile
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


def test_the_xarm6_comes_back_on_its_labels():
    """The xArm6's wrist is not spherical: some poses have two solutions on the same shoulder,
    elbow and wrist bits. Its labels (det J's sign, J4's quadrant) tell them apart, and each
    feedback pose brings the arm back to its own joints, from the start."""

    profile = load_profile("xarm6")
    kin = ArmKinematics(profile)
    tool, base = profile.defaults.control_point_offset, HgMatrix.identity()
    one = (122.72093479640495, -90.58632927731895, -13.471884115069116, 257.85395214041444, -96.21691208430624, 29.85563643753187)
    pose = kin.pose(one, base, tool)
    # the other solution of the pose, near (-49.5, -63.6, -13.8, -256.1, -91.4, -149.9)
    other = kin.solve(CarPosWithElbow(pose.carPos, pose.elbow, 0), (-49.5, -63.6, -13.8, -256.1, -91.4, -149.9), base, tool).joints
    assert max(abs(a - b) for a, b in zip(other, (-49.5, -63.6, -13.8, -256.1, -91.4, -149.9))) < 0.1
    other_pose = kin.pose(other, base, tool)
    assert pose.structFlag & 7 == other_pose.structFlag & 7  # the same branch bits
    assert pose.structFlag != other_pose.structFlag  # other labels
    for q, taught in ((one, pose), (other, other_pose)):
        back = kin.solve(taught, profile.start, base, tool).joints
        assert max(abs(a - b) for a, b in zip(back, q)) < 0.01, (q, back)


def test_the_xarm6_round_trip_rate():
    """Not every xArm6 pose comes back (docs/profiles.md: 99.6 % of 3,600; the rest the search does
    not reach, or two solutions on the same labels), but 199 of 200 do here; with the bits 0..5
    alone 180 did."""
    tried, same, misses = round_trip("xarm6", 200)
    assert tried == 200
    assert same >= tried - 1, "\n".join(misses)


def test_a_half_turn_bit_looks_at_the_joint_modulo_a_turn_with_a_margin_at_its_edges():
    """Bit 7 of the xArm6: J4 within -180..0 modulo a turn; bit 8: within 90..270. A joint within
    0.01 degree of an edge has the bit clear on both sides (the IK's last digits do not pick)."""

    kin = ArmKinematics(load_profile("xarm6"))
    negative, beyond_90 = (next(b for b in kin.struct_bits if b.bit == n) for n in (7, 8))
    set_negative = (-0.02, -90.0, -179.98, 180.02, 270.0, 359.98, -360.02)
    clear_negative = (0.0, -1e-9, 1e-9, -179.995, -180.0, 180.0, -180.02, 90.0, -270.0, 360.0, -359.98)
    assert all(kin._joint_bit(negative, a) for a in set_negative)
    assert not any(kin._joint_bit(negative, a) for a in clear_negative)
    set_beyond = (120.0, -120.0, 180.0, -180.0, 90.02, -90.02, 240.0, -240.0)
    clear_beyond = (60.0, -60.0, 0.0, 90.0, 90.005, -90.0, 270.0, -270.0, 300.0)
    assert all(kin._joint_bit(beyond_90, a) for a in set_beyond)
    assert not any(kin._joint_bit(beyond_90, a) for a in clear_beyond)


def test_a_flag_whose_labels_no_solution_has_gets_the_branch_and_the_miss_is_remembered(monkeypatch):
    """Flag 4 written by hand on the xArm6: the wrist flipped, and labels 6..8 clear, which no
    solution of the start's pose with the wrist flipped has. The move gets the flipped wrist
    (labels are preferred), and asking again does not search for the labels again."""

    profile = load_profile("xarm6")
    kin = ArmKinematics(profile)
    tool, base = profile.defaults.control_point_offset, HgMatrix.identity()
    pose = kin.pose(profile.start, base, tool)
    asked = CarPosWithElbow(pose.carPos, pose.elbow, 4)
    first = kin.solve(asked, profile.start, base, tool).joints
    assert kin.struct_flag(first) & 7 == 4 and kin.struct_flag(first) != 4
    searches = []
    original = kin._search_exact
    monkeypatch.setattr(kin, "_search_exact", lambda *a: searches.append(a) or original(*a))
    again = kin.solve(asked, profile.start, base, tool).joints
    assert again == first and searches == []
    kin.solve(asked, tuple(v + 1.0 for v in profile.start), base, tool)  # another start: searched
    assert len(searches) == 1


def test_the_panda_comes_back_on_its_quadrant_labels():
    """Two Panda solutions of one pose with J3 held that bits 0..5 do not tell apart (both 4):
    J1 at 99.6 and 37.5 degrees, J7 at 62.1 and 123.3. Bits 6 (J1 beyond 90) and 8 (J7
    beyond 90) do, and each feedback pose brings the arm back to its own joints."""

    profile = load_profile("panda")
    kin = ArmKinematics(profile)
    tool, base = profile.defaults.control_point_offset, HgMatrix.identity()
    one = (99.64060816500967, -36.50596969169936, -60.81643303814113, -40.980481548103484, 92.14239848802941,
           211.45183365375104, 62.07900057469334)
    pose = kin.pose(one, base, tool)
    near = (37.5, -6.4, -60.8, -69.4, 94.7, 179.1, 123.3)
    other = kin.solve(CarPosWithElbow(pose.carPos, pose.elbow, 0), near, base, tool).joints
    assert max(abs(a - b) for a, b in zip(other, near)) < 0.1
    flags = kin.struct_flag(one), kin.struct_flag(other)
    assert flags[0] & 63 == flags[1] & 63 == 4
    assert flags[0] ^ flags[1] == (1 << 6) | (1 << 8)
    for q in (one, other):
        back = kin.solve(kin.pose(q, base, tool), profile.start, base, tool).joints
        assert max(abs(a - b) for a, b in zip(back, q)) < 1e-6, (q, back)
