"""Robot profiles: the shipped ones load with the right values, and every
problem with a user's profile is a ProfileError that names the file and key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mciscript.mcitypes import CartesianSpeed, LimitValue
from mciscript.profile import ProfileError, RobotProfile, load_profile, shipped_profile_names

REPO = Path(__file__).resolve().parent.parent
PANDA_TOML = REPO / "backends" / "robots" / "panda.toml"


def variant(tmp_path: Path, old: str, new: str, name: str = "arm.toml") -> Path:
    """A copy of panda.toml with one piece of text replaced (it must be there)."""
    text = PANDA_TOML.read_text(encoding="utf-8")
    assert old in text, f"panda.toml has no {old!r}"
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def profile_error(path_or_name) -> str:
    with pytest.raises(ProfileError) as info:
        load_profile(str(path_or_name))
    return str(info.value)


# --- the shipped profiles ----------------------------------------------------------------


def test_shipped_names():
    assert shipped_profile_names() == ["crane_x7", "panda", "xarm6"]


@pytest.mark.parametrize("name", ["crane_x7", "panda", "xarm6"])
def test_shipped_profiles_load(name):
    profile = load_profile(name)
    assert isinstance(profile, RobotProfile)
    assert profile.name == name
    assert profile.urdf.package == ("mciscript.backends" if name == "crane_x7" else "pybullet_data")
    assert profile.queue_capacity == 32
    assert profile.control_cycle == (0.005 if name == "crane_x7" else 0.001)
    for angle, joint in zip(profile.start, profile.joints, strict=True):
        assert joint.lower <= angle <= joint.upper


def test_panda_profile():
    p = load_profile("panda")
    assert (p.manufacturer, p.model) == ("Franka Emika", "Panda")
    assert p.urdf.path == "franka_panda/panda.urdf"
    assert (p.flange_frame, p.tcp_frame) == ("panda_link8", "panda_grasptarget")
    assert [j.urdf_name for j in p.joints] == [f"panda_joint{i}" for i in range(1, 8)]
    assert p.hardware_limits == tuple(
        LimitValue(lo, hi)
        for lo, hi in [(-166, 166), (-101, 101), (-166, 166), (-176, -4), (-166, 166), (-1, 215), (-166, 166)]
    )
    assert p.max_velocities == (124.6,) * 4 + (149.5,) * 3
    assert p.redundant_joint == 2
    assert p.start == (0, -45, 0, -135, 0, 90, 45)
    assert p.gripper.joints == ("panda_finger_joint1", "panda_finger_joint2")
    assert (p.gripper.travel, p.gripper.driven_together) == (80.0, True)
    d = p.defaults
    assert (d.speed_ratio_joint, d.speed_ratio_cartesian) == (50, 50)
    assert d.max_speed_cartesian == CartesianSpeed(250.0, 90.0)
    assert (d.accel_time_joint, d.accel_time_cartesian) == (0.3, 0.3)
    assert (d.min_accel_time_joint, d.min_accel_time_cartesian) == (0.1, 0.1)
    assert d.soft_limit_cartesian == (LimitValue(-855, 855), LimitValue(-855, 855), LimitValue(-360, 1190))
    assert d.control_point_offset.translation == (0.0, 0.0, 105.0)


def test_xarm6_profile():
    p = load_profile("xarm6")
    assert (p.manufacturer, p.model, p.axis_count) == ("UFACTORY", "xArm6", 6)
    assert p.urdf.path == "xarm/xarm6_robot.urdf"
    assert p.gripper is None and p.redundant_joint is None
    assert p.max_velocities == (179.9,) * 6
    assert p.joints[2].limit == LimitValue(-225, 10.999)
    assert p.start == (0, -30, -60, 0, 90, 0)


def test_xarm6_labels():
    """The xArm6's bits 6..8 are labels (docs/profiles.md): det J's sign, and J4's quadrant by two
    half-turn bits whose edges are at 0, 180 and at +-90 degrees."""
    bits = {b.bit: b for b in load_profile("xarm6").struct_flag_bits}
    assert bits[6].branch == "jacobian" and bits[6].label
    assert (bits[7].joint, bits[7].half_turn, bits[7].below) == (3, True, 0.0)
    assert (bits[8].joint, bits[8].half_turn, bits[8].below) == (3, True, -90.0)
    assert not any(bits[b].label for b in range(6))


def test_names_are_not_case_sensitive():
    assert load_profile("Panda").name == "panda"


def test_a_toml_path_loads_a_users_file(tmp_path):
    path = variant(tmp_path, 'model = "Panda"', 'model = "Panda (mine)"')
    p = load_profile(str(path))
    assert p.model == "Panda (mine)"
    assert p.source == str(path)


def test_loading_profiles_does_not_import_heavy_modules():
    # The controller loads the robot model (Pinocchio, numpy) only when a motion needs it;
    # Ruckig (a 3 ms import) comes with the controller.
    code = (
        "import sys, mciscript.controller, mciscript.profile as p; p.load_profile('panda');"
        "print(sorted(m for m in ('numpy', 'pinocchio', 'pybullet') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# --- errors ------------------------------------------------------------------------------


def test_unknown_name_lists_the_shipped_robots():
    message = profile_error("ur5")
    assert "unknown robot 'ur5'" in message
    assert "crane_x7, panda, xarm6" in message


def test_missing_file(tmp_path):
    message = profile_error(tmp_path / "nothere.toml")
    assert message == f"robot profile {tmp_path / 'nothere.toml'} does not exist"


def test_toml_syntax_error_names_the_file_and_line(tmp_path):
    path = variant(tmp_path, 'model = "Panda"', 'model = "Panda')
    message = profile_error(path)
    assert message.startswith(f"{path}: TOML syntax error")
    assert "line" in message


def test_not_utf8(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b'name = "\xff"\n')
    assert "not a UTF-8 text file" in profile_error(path)


@pytest.mark.parametrize(
    "old, key",
    [
        ('name = "panda"\n', "'name'"),
        ('manufacturer = "Franka Emika"\n', "'manufacturer'"),
        ('model = "Panda"\n', "'model'"),
        ("start = [0, -45, 0, -135, 0, 90, 45]\n", "'start'"),
        ("redundant_joint = 2\n", "'redundant_joint'"),
        ('path = "franka_panda/panda.urdf"\n', "'urdf.path'"),
        ('package = "pybullet_data"\n', "'urdf.package'"),
        ('flange = "panda_link8"\n', "'frames.flange'"),
        ("travel = 80", "'gripper.travel'"),
        ("soft_limit_cartesian =", "'defaults.soft_limit_cartesian'"),
        ('urdf = "panda_joint3"\n', "'urdf' in [[joints]] entry 3 (J3)"),
        ("lower = -176\n", "'lower' in [[joints]] entry 4 (J4)"),
    ],
)
def test_missing_key_is_named(tmp_path, old, key):
    text = PANDA_TOML.read_text(encoding="utf-8")
    line = next(line for line in text.splitlines(keepends=True) if line.startswith(old.rstrip("\n")))
    path = variant(tmp_path, line, "")
    message = profile_error(path)
    assert message.startswith(f"{path}: key {key}")
    assert "is missing" in message


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ('name = "panda"', "name = 3", "key 'name' must be a non-empty string, got 3"),
        (
            "redundant_joint = 2",
            "redundant_joint = 7",
            "key 'redundant_joint' must be a whole number 0..6, got 7",
        ),
        ("queue_capacity = 32", "queue_capacity = 0", "key 'queue_capacity' must be a whole number"),
        ("control_cycle = 0.001", "control_cycle = -1", "key 'control_cycle' must be above 0, got -1"),
        ("control_cycle = 0.001", "control_cycle = 5", "key 'control_cycle' is in seconds"),
        (
            "start = [0, -45, 0, -135, 0, 90, 45]",
            "start = [0, -45, 0]",
            "key 'start' must have 7 values, got 3",
        ),
        (
            "start = [0, -45, 0, -135, 0, 90, 45]",
            "start = [0, -45, 0, 0, 0, 90, 45]",
            "key 'start' puts J4 at 0, outside its limits -176..-4",
        ),
        (
            "start = [0, -45, 0, -135, 0, 90, 45]",
            'start = "ready"',
            "key 'start' must be a list of finite numbers",
        ),
        (
            "lower = -176",
            "lower = 10",
            "key 'lower' in [[joints]] entry 4 (J4) must be below upper (10 >= -4)",
        ),
        (
            "max_velocity = 149.5",
            "max_velocity = 0",
            "key 'max_velocity' in [[joints]] entry 5 (J5) must be above 0",
        ),
        (
            "lower = -176",
            'lower = "low"',
            "key 'lower' in [[joints]] entry 4 (J4) must be a finite number, got \"low\"",
        ),
        ('urdf = "panda_joint2"', 'urdf = "panda_joint1"', "URDF joint 'panda_joint1' is listed twice"),
        ("travel = 80", "travel = -80", "key 'gripper.travel' must be above 0, got -80"),
        (
            "driven_together = true",
            "driven_together = 1",
            "key 'gripper.driven_together' must be true or false",
        ),
        (
            'joints = ["panda_finger_joint1", "panda_finger_joint2"]',
            'joints = ["panda_joint7"]',
            "key 'gripper.joints' lists 'panda_joint7', which is an arm joint",
        ),
        (
            "speed_ratio_joint = 50",
            "speed_ratio_joint = 150",
            "key 'defaults.speed_ratio_joint' must be a whole number 1..100, got 150",
        ),
        (
            "speed_ratio_cartesian = 50",
            "speed_ratio_cartesian = 5.5",
            "must be a whole number 1..100, got 5.5",
        ),
        (
            "accel_time_joint = 0.3",
            "accel_time_joint = 0.05",
            "'defaults.accel_time_joint' is 0.05, below the minimum",
        ),
        (
            "min_accel_time_cartesian = 0.1",
            "min_accel_time_cartesian = 0",
            "'defaults.min_accel_time_cartesian' must be above 0",
        ),
        (
            "translation = 250",
            "translation = -1",
            "key 'defaults.max_speed_cartesian.translation' must be above 0",
        ),
        (
            "x = [-855, 855]",
            "x = [855, -855]",
            "key 'defaults.soft_limit_cartesian.x' must be [lower, upper] with lower below upper",
        ),
        ("z = [-360, 1190]", "z = [0]", "key 'defaults.soft_limit_cartesian.z' must have 2 values, got 1"),
        (
            "xyz = [0, 0, 105]",
            "xyz = [0, 0, nan]",
            "key 'defaults.control_point_offset.xyz' must be a list of finite numbers",
        ),
        ("[urdf]", "urdf = 3\n[other]", "key 'urdf' must be a table, got 3"),
        ("[defaults]", "[planner]\ncollision_margin = -1\n\n[defaults]", "key 'planner.collision_margin' must be 0..100 mm, got -1"),
        ("[defaults]", "[planner]\ncollision_margin = 500\n\n[defaults]", "key 'planner.collision_margin' must be 0..100 mm, got 500"),
        ("[defaults]", "[planner]\ncollision_margin = '5'\n\n[defaults]", "key 'planner.collision_margin' must be a finite number"),
        ("turn = 5", "whole_turn = 8", "key 'whole_turn' in [[struct_flag]] entry 6 must be a whole number 1..7, got 8"),
        ("turn = 5", "half_turn = 5\nbelow = 200", "key 'below' in [[struct_flag]] entry 6 must be -180..180 degrees, got 200"),
        ('branch = "jacobian"', 'branch = "jacobian"\nlabel = 1', "key 'label' in [[struct_flag]] entry 4 must be true or false, got 1"),
        ('branch = "elbow"', 'branch = "elbow"\nlabel = true', "key 'label' in [[struct_flag]] entry 2 is for a \"jacobian\" bit"),
    ],
)
def test_invalid_value_is_named(tmp_path, old, new, expected):
    path = variant(tmp_path, old, new)
    message = profile_error(path)
    assert message.startswith(f"{path}: ")
    assert expected in message


def test_unknown_key_is_refused_with_a_suggestion(tmp_path):
    path = variant(tmp_path, "speed_ratio_joint = 50", "speed_ratio_jiont = 50")
    message = profile_error(path)
    assert "unknown key 'defaults.speed_ratio_jiont' in [defaults]" in message
    assert "did you mean 'speed_ratio_joint'?" in message


def test_unknown_top_level_key(tmp_path):
    path = variant(tmp_path, 'model = "Panda"', 'model = "Panda"\ncolour = "white"')
    assert "unknown key 'colour' in the top level" in profile_error(path)


def test_seven_joints_need_a_redundant_joint(tmp_path):
    path = variant(tmp_path, "redundant_joint = 2\n", "")
    assert "an arm with 7 joints needs it (the elbow)" in profile_error(path)


def test_optional_keys_take_built_in_defaults(tmp_path):
    path = variant(tmp_path, "queue_capacity = 32\ncontrol_cycle = 0.001\n", "")
    text = path.read_text(encoding="utf-8")
    for line in ("speed_ratio_joint = 50\n", "accel_time_joint = 0.3\n", "driven_together = true\n"):
        text = text.replace(line, "")
    text = text.replace('tcp = "panda_grasptarget"\n', "")
    path.write_text(text, encoding="utf-8")
    p = load_profile(str(path))
    assert (p.queue_capacity, p.control_cycle) == (32, 0.001)
    assert (p.defaults.speed_ratio_joint, p.defaults.accel_time_joint) == (50, 0.3)
    assert p.gripper.driven_together is True
    assert p.tcp_frame == p.flange_frame == "panda_link8"


def test_a_profile_without_gripper(tmp_path):
    text = PANDA_TOML.read_text(encoding="utf-8")
    start = text.index("[gripper]")
    end = text.index("[defaults]")
    path = tmp_path / "nogripper.toml"
    path.write_text(text[:start] + text[end:], encoding="utf-8")
    assert load_profile(str(path)).gripper is None


# --- values that would pass a type check but break a run -------------------------------------

HUGE = "1" + "0" * 400  # a TOML integer no float can hold


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("lower = -166", f"lower = -{HUGE}", "'lower' in [[joints]] entry 1 (J1)"),
        ("max_velocity = 124.6", f"max_velocity = {HUGE}", "'max_velocity' in [[joints]] entry 1 (J1)"),
        ("start = [0,", f"start = [{HUGE},", "'start'"),
        ("control_cycle = 0.001", f"control_cycle = {HUGE}", "'control_cycle'"),
        ("x = [-855, 855]", f"x = [-855, {HUGE}]", "'defaults.soft_limit_cartesian.x'"),
    ],
)
def test_a_huge_integer_is_refused_with_the_key_named(tmp_path, old, new, key):
    message = profile_error(variant(tmp_path, old, new))
    assert f"key {key} must be a finite number" in message or f"key {key} must be a list of finite numbers" in message
    assert "an integer of 401 digits" in message


def test_an_integer_too_long_to_read_is_a_profile_error(tmp_path):
    message = profile_error(variant(tmp_path, "queue_capacity = 32", "queue_capacity = 1" + "0" * 5000))
    assert "cannot be read" in message and "digits" in message


def test_arrays_nested_too_deeply_are_a_profile_error(tmp_path):
    message = profile_error(variant(tmp_path, 'model = "Panda"', 'model = "Panda"\ndeep = ' + "[" * 5000 + "]" * 5000))
    assert "nested too deeply" in message


@pytest.mark.parametrize(
    "package, expected",
    [
        ("os.path", "names 'os.path', but 'os' is a module, not a package"),
        ("json.decoder", "names 'json.decoder', but 'json.decoder' is a module, not a package"),
        ("..x", 'must be the name of an installed Python package, such as "pybullet_data", got "..x"'),
        ("this", "names 'this', but 'this' is a module, not a package"),
        ("no_such_package_here", "names 'no_such_package_here', which is not an installed package"),
    ],
)
def test_the_urdf_package_must_be_an_installed_package(tmp_path, package, expected):
    message = profile_error(variant(tmp_path, 'package = "pybullet_data"', f'package = "{package}"'))
    assert f"key 'urdf.package' {expected}" in message


def test_the_urdf_package_is_found_without_importing_the_module_named(tmp_path):
    # `this` prints the Zen of Python when imported; `antigravity` would open a web browser.
    path = variant(tmp_path, 'package = "pybullet_data"', 'package = "this"')
    program = tmp_path / "p.mci"
    program.write_text('servoON\nmovePTPJointRel [0, 0, 0, -10, 0, 0, 0]\nsync\nprint "done"\n')
    command = [sys.executable, "-m", "mciscript", "run", "--backend", "kinematic", "--robot", str(path), str(program)]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True)
    assert "Beautiful is better than ugly" not in result.stdout + result.stderr
    assert result.returncode == 2, result.stderr
    assert "key 'urdf.package' names 'this'" in result.stderr


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ("control_cycle = 0.001", "control_cycle = 1e-9", "key 'control_cycle' is in seconds and must be 0.0001..1, got 1e-09"),
        (
            "[defaults]",
            "[planner]\ngripper_speed = 1e-300\n\n[defaults]",
            "key 'planner.gripper_speed' is 1e-300 % per second: opening the gripper fully would take more than 600 s",
        ),
        ("[defaults]", "[planner]\nlinear_step = 1e-320\n\n[defaults]",
         "key 'planner.linear_step' is in mm and must be at least 0.001, got 1e-320"),
        ("[defaults]", "[planner]\nlinear_step = 0.0009\n\n[defaults]",
         "key 'planner.linear_step' is in mm and must be at least 0.001, got 0.0009"),
    ],
)
def test_values_that_would_never_end_a_run_are_refused(tmp_path, old, new, expected):
    assert expected in profile_error(variant(tmp_path, old, new))


def test_tiny_numbers_in_messages_are_not_printed_as_0(tmp_path):
    message = profile_error(variant(tmp_path, "lower = -166", "lower = 1e-300"))
    assert "key 'start' puts J1 at 0, outside its limits 1e-300..166" in message


# --- [serial] ------------------------------------------------------------------------------

CRANE_TOML = REPO / "backends" / "robots" / "crane_x7.toml"


def crane_variant(tmp_path: Path, old: str, new: str) -> Path:
    """A copy of crane_x7.toml (which has a [serial] table) with one piece of text replaced."""
    text = CRANE_TOML.read_text(encoding="utf-8")
    assert old in text, f"crane_x7.toml has no {old!r}"
    path = tmp_path / "crane.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ("watchdog = 1.0", "watchdog = 1e9", "key 'serial.watchdog' must be 0.02..2.54 s (the Bus Watchdog's range), got 1000000000"),
        ("watchdog = 1.0", "watchdog = 1e-9", "key 'serial.watchdog' must be 0.02..2.54 s (the Bus Watchdog's range), got 1e-09"),
        ("current = 200", "current = 1e12", "key 'serial.gripper.current' must be 2.69..3209.17 mA"),
        ("current = 200", "current = 1", "key 'serial.gripper.current' must be 2.69..3209.17 mA"),
        ("id = 9", "id = 2", "key 'serial.gripper.id' is 2, the id of J1: the gripper needs a servo of its own"),
        ("ids = [2, 3, 4,", "ids = [2.7, 3, 4,", "key 'serial.ids' must be a list of whole numbers, got [2.7, 3, 4,"),
        ("ids = [2, 3, 4,", "ids = [253, 3, 4,", "key 'serial.ids' gives J1 253; each must be 0..252"),
        ("direction = [1, 1,", "direction = [1.9, 1,", "key 'serial.direction' must be 7 values, each 1 or -1, got [1.9, 1,"),
        ("direction = [1, 1,", "direction = [0, 1,", "key 'serial.direction' must be 7 values, each 1 or -1"),
        ("zero = [2048,", "zero = [1e15,", "key 'serial.zero' must be a list of whole numbers"),
        ("zero = [2048,", "zero = [1000000000000000,", "key 'serial.zero' gives J1 1000000000000000; each must be -4096..8191"),
        ("timeout = 0.02", "timeout = 1e300", "key 'serial.timeout' is in seconds and must be at most 1, got 1e+300"),
        ('model = "XM430-W350"\nmode', 'model = "XM999"\nmode', "key 'serial.gripper.model' names 'XM999', which is not a servo model"),
        (
            'model = "XM430-W350"\nmode',
            'model = "XL430-W250"\nmode',
            "key 'serial.gripper.mode' is 'current_position', but the XL430-W250 has no current sensing",
        ),
        ("open = 3072", "open = 1991", "key 'serial.gripper.open' is 1991, the same as closed: the gripper could not move"),
    ],
)
def test_serial_values_the_servos_cannot_hold_are_refused(tmp_path, old, new, expected):
    message = profile_error(crane_variant(tmp_path, old, new))
    assert message.startswith(f"{tmp_path / 'crane.toml'}: ")
    assert expected in message


def test_the_serial_defaults_fit_the_servos():
    serial = load_profile("crane_x7").serial
    assert (serial.watchdog, serial.timeout, serial.gripper_current) == (1.0, 0.02, 200.0)
    assert serial.ids == (2, 3, 4, 5, 6, 7, 8) and serial.gripper_id == 9


@pytest.mark.parametrize("old, new, expected", [
    ('tcp = "panda_grasptarget"', 'tcp = "nolink"', "the URDF has no frame 'nolink' (the tool centre point)"),
    ('flange = "panda_link8"', 'flange = "nolink"', "the URDF has no frame 'nolink' (the flange)"),
    ('urdf = "panda_joint3"', 'urdf = "nojoint"', "the URDF has no joint 'nojoint'"),
])
def test_names_the_urdf_lacks_stop_mci_run_before_the_program_starts(tmp_path, old, new, expected):
    import io

    from mciscript.cli import main

    program = tmp_path / "p.mci"
    program.write_text('print "started"\n')
    out, err = io.StringIO(), io.StringIO()
    code = main(["run", "--backend", "kinematic", "--robot", str(variant(tmp_path, old, new)), str(program)], out, err)
    assert (code, out.getvalue()) == (4, "") and expected in err.getvalue()
