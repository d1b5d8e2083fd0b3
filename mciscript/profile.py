"""Robot profiles: the TOML files that describe an arm to the controller.

A profile names the URDF model, the arm's joints with their hardware limits,
the gripper, the redundant joint, the start configuration and the defaults of
every setting (docs/profiles.md is the schema). `load_profile("panda")` reads
a profile shipped in `backends/robots/`; `load_profile("my_arm.toml")` reads
the user's file. Every problem with a profile raises ProfileError with a
message for the user that names the file and the key; nothing else escapes.

Only the standard library is used here (and, for a `[serial]` table, the
DYNAMIXEL control table, which is pure Python): `mci check` loads profiles too
and must start fast.
"""

from __future__ import annotations

import difflib
import importlib.resources
import importlib.util
import math
import os
import tomllib
from dataclasses import dataclass
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, NoReturn

from mciscript.mcitypes import CartesianSpeed, HgMatrix, LimitValue, is_finite_number
from mciscript.numtext import decimals_apart, format_number, number_for_message

ROBOTS_FOLDER = "robots"
_REQUIRED: Any = object()  # the default of a key that must be present


class ProfileError(Exception):
    """A robot profile could not be found or read; the message is for the user."""


@dataclass(frozen=True)
class UrdfRef:
    """Where the robot model is: a file inside an installed Python package."""

    package: str  # e.g. "pybullet_data"
    path: str  # relative to the package's data folder, e.g. "franka_panda/panda.urdf"


@dataclass(frozen=True)
class JointSpec:
    """One arm joint: its URDF name and hardware limits (degrees, degree/s)."""

    urdf_name: str
    lower: float
    upper: float
    max_velocity: float

    @property
    def limit(self) -> LimitValue:
        return LimitValue(self.lower, self.upper)


@dataclass(frozen=True)
class GripperSpec:
    """The gripper: its URDF joints and the full opening between the fingers (mm)."""

    joints: tuple[str, ...]
    travel: float
    driven_together: bool  # every joint gets the same position: travel / len(joints) at 100 %


@dataclass(frozen=True)
class StructFlagBit:
    """One bit of structFlag (CONTROLLER.md §4): set when joint J(joint+1) is below `below`
    degrees, or, with wrist_frame, when that frame's origin is behind J1's axis (shoulder),
    or, with branch, when the closed-form IK's branch ("shoulder", "elbow", "wrist"), or the
    sign of the Jacobian's determinant with the redundant joint held ("jacobian"), is the
    other one than in the start configuration. Turn bits look at one joint: its sign
    (turn), whether it is more than half a turn from its start value (whole_turn), or in
    which half turn it lies, modulo a whole turn (half_turn); they are labels, as is a
    "jacobian" bit with label (docs/profiles.md)."""

    bit: int
    name: str
    joint: int = 0  # 0-based
    below: float = 0.0
    wrist_frame: str = ""
    branch: str = ""
    turn: bool = False  # a turn bit (also with whole_turn, half_turn): it names no branch, so IK only prefers it
    whole_turn: bool = False  # a turn bit set when the joint is more than half a turn from its start value
    half_turn: bool = False  # a turn bit set when the joint, modulo a whole turn, is in the half turn under `below`
    label: bool = False  # named a label in the profile: IK prefers it, does not require it


@dataclass(frozen=True)
class PlannerSettings:
    """How the planner checks paths for this arm."""

    min_manipulability: float  # below this (sqrt det J Jᵀ, m and rad) a configuration counts as singular
    linear_step: float  # mm between the grid points a linear path is checked on (its IK samples sit on them)
    gripper_speed: float  # % of the opening per second
    tracking_error_limit: float = 5.0  # degrees between setpoint and measured joint: past it, an alarm
    collision_margin: float = 10.0  # mm: the closest the pre-flight lets the arm come to itself, the floor, a fixed box
    # How closely a physical backend follows the kinematic reference (the parity tests): degrees per
    # joint, and mm of the control point per degree of that.
    tracking_tolerance: float = 0.1
    tracking_mm_per_degree: float = 10.0


@dataclass(frozen=True)
class SerialSettings:
    """How the serial backend drives the arm's DYNAMIXEL servos ([serial] in a profile)."""

    baudrate: int
    ids: tuple[int, ...]  # servo id of J1..Jn
    models: tuple[str, ...]  # the model each of them must be (e.g. "XM430-W350")
    zero: tuple[int, ...]  # servo counts at 0 degree of each joint
    direction: tuple[int, ...]  # +1, or -1 where the servo turns against the joint
    gripper_id: int | None
    gripper_model: str
    gripper_closed: int  # counts at 0 % (closed)
    gripper_open: int  # counts at 100 % (open)
    gripper_mode: str  # "position", or "current_position" (Operating Mode 5: the grip force is limited)
    gripper_current: float  # mA, the limit in current-based position mode
    timeout: float  # s to wait for a reply before a retry
    retries: int
    watchdog: float  # s: the servos' Bus Watchdog; they stop when the host is silent this long
    on_exit: str  # "hold" (torque stays on: a gravity-loaded arm must not fall) or "torque_off"


@dataclass(frozen=True)
class ProfileDefaults:
    """The value of every setting before a program changes it."""

    speed_ratio_joint: int
    speed_ratio_cartesian: int
    max_speed_cartesian: CartesianSpeed
    accel_time_joint: float
    accel_time_cartesian: float
    min_accel_time_joint: float
    min_accel_time_cartesian: float
    soft_limit_cartesian: tuple[LimitValue, LimitValue, LimitValue]
    control_point_offset: HgMatrix


@dataclass(frozen=True)
class RobotProfile:
    """Everything the controller, the planner and the backends know about one arm."""

    name: str
    manufacturer: str
    model: str
    urdf: UrdfRef
    flange_frame: str
    tcp_frame: str
    joints: tuple[JointSpec, ...]
    redundant_joint: int | None  # 0-based index into joints (the Panda's J3 is 2)
    gripper: GripperSpec | None
    start: tuple[float, ...]  # degrees, J1..Jn
    defaults: ProfileDefaults
    queue_capacity: int
    control_cycle: float  # seconds
    source: str  # where the profile was read from, for messages
    struct_flag_bits: tuple[StructFlagBit, ...] = ()
    planner: PlannerSettings = PlannerSettings(1e-3, 2.0, 100.0)
    scene_boxes: tuple[dict, ...] = ()  # [[scene.boxes]] for the simulator (checked there)
    serial: SerialSettings | None = None
    ik_solver: str = ""  # "" (numerical IK) or a closed-form solver of mciscript/planner/analytic_ik.py

    @property
    def axis_count(self) -> int:
        """The number of arm joints (the gripper not counted)."""
        return len(self.joints)

    @property
    def hardware_limits(self) -> tuple[LimitValue, ...]:
        return tuple(j.limit for j in self.joints)

    @property
    def max_velocities(self) -> tuple[float, ...]:
        return tuple(j.max_velocity for j in self.joints)


# Defaults for the keys of [defaults] that a profile may leave out.
BUILTIN_DEFAULTS: dict[str, Any] = {
    "speed_ratio_joint": 50,
    "speed_ratio_cartesian": 50,
    "max_speed_cartesian": {"translation": 250.0, "rotation": 90.0},
    "accel_time_joint": 0.3,
    "accel_time_cartesian": 0.3,
    "min_accel_time_joint": 0.1,
    "min_accel_time_cartesian": 0.1,
    "control_point_offset": {"xyz": [0.0, 0.0, 0.0], "rpy": [0.0, 0.0, 0.0]},
}
DEFAULT_QUEUE_CAPACITY = 32
DEFAULT_CONTROL_CYCLE = 0.001
MIN_CONTROL_CYCLE = 1e-4  # s: each cycle costs host time, so a shorter one makes a run last for ages
MAX_CONTROL_CYCLE = 1.0  # s
# The longest a gripper motion from closed to fully open may take: the planner's MAX_MOTION_TIME
# (mciscript/planner/planner.py), the bound of every other motion.
MAX_GRIPPER_STROKE_TIME = 600.0  # s
MIN_GRIPPER_SPEED = 100.0 / MAX_GRIPPER_STROKE_TIME  # % of the opening per second
MIN_LINEAR_STEP = 0.001  # mm: below it, the sample count of a path overflows
# [serial]: what the servos' registers can hold, and how long a request may wait.
MAX_SERVO_ID = 252
MAX_SERIAL_TIMEOUT = 1.0  # s per request; longer, a servo that is off makes start-up seem hung
ZERO_RANGE = (-4096, 8191)  # counts: within one turn of the servo's position range 0..4095


# --- finding and reading the file -------------------------------------------------


def load_profile(name_or_path: str) -> RobotProfile:
    """Load a shipped profile by name (`panda`) or a user's profile by path (`arm.toml`)."""
    if is_profile_path(name_or_path):
        return _load_user_file(Path(name_or_path))
    return _load_shipped(name_or_path)


def is_profile_path(name_or_path: str) -> bool:
    """Whether --robot names a file (`arm.toml`, `./arm.cfg`, /dev/fd/63 from <(...)) rather than a shipped robot."""
    return name_or_path.lower().endswith(".toml") or "/" in name_or_path


def urdf_file(profile: RobotProfile) -> str | None:
    """Where the profile's URDF lies inside its installed package (None: the package is not installed)."""
    try:
        root = importlib.resources.files(profile.urdf.package)
    except ModuleNotFoundError:
        return None
    return os.fspath(root / profile.urdf.path)


def profile_file(name_or_path: str) -> str | None:
    """The file --robot reads: the path given, or a shipped profile's file (None for an unknown
    name, or a shipped file not on disk)."""
    if is_profile_path(name_or_path):
        return name_or_path
    found = _shipped_files().get(name_or_path.lower())
    return str(found) if isinstance(found, Path) else None


def shipped_profile_names() -> list[str]:
    """The names of the profiles in backends/robots/, sorted."""
    return sorted(_shipped_files())


def _load_shipped(name: str) -> RobotProfile:
    files = _shipped_files()
    entry = files.get(name.lower())
    if entry is None:
        known = ", ".join(sorted(files)) or "none"
        raise ProfileError(
            f"unknown robot '{name}': the shipped robots are {known} (or give the path of a .toml profile)"
        )
    label = f"backends/{ROBOTS_FOLDER}/{entry.name}"
    return parse_profile(_read_toml(entry.read_bytes(), label), label)


def _load_user_file(path: Path) -> RobotProfile:
    if path.is_dir():
        raise ProfileError(f"robot profile {path} is a folder, not a .toml file")
    if not path.exists():
        raise ProfileError(f"robot profile {path} does not exist")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ProfileError(f"robot profile {path} cannot be read: {exc.strerror or exc}") from None
    return parse_profile(_read_toml(data, str(path)), str(path))


def _shipped_files() -> dict[str, Traversable]:
    """name -> file of every shipped profile."""
    folder = _robots_folder()
    if folder is None:
        return {}
    return {e.name[: -len(".toml")]: e for e in folder.iterdir() if e.name.endswith(".toml") and e.is_file()}


def _robots_folder() -> Traversable | None:
    """backends/robots/: from the installed package, else from the source tree next to mciscript/."""
    try:
        folder = importlib.resources.files("mciscript.backends") / ROBOTS_FOLDER
        if folder.is_dir():
            return folder
    except ModuleNotFoundError:
        pass
    source_tree = Path(__file__).resolve().parent.parent / "backends" / ROBOTS_FOLDER
    return source_tree if source_tree.is_dir() else None


def _read_toml(data: bytes, label: str) -> dict[str, Any]:
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ProfileError(f"{label}: not a UTF-8 text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{label}: TOML syntax error: {exc}") from None
    except ValueError as exc:  # Python reads no decimal integer of more than 4300 digits
        problem = "it has an integer of more than 4300 digits" if "digits" in str(exc) else str(exc)
        raise ProfileError(f"{label}: cannot be read: {problem}") from None
    except RecursionError:
        raise ProfileError(f"{label}: cannot be read: its arrays or tables are nested too deeply") from None


# --- checking the contents ----------------------------------------------------------


class _Table:
    """One TOML table being read: typed getters that fail with the file and key
    named, and a final check that no unknown (misspelt) key is left."""

    def __init__(self, data: Any, label: str, where: str, prefix: str = "") -> None:
        self.label = label
        self.where = where  # "[defaults]", "[[joints]] entry 3 (J3)", "the top level"
        self.prefix = prefix  # dotted path of the table, "defaults."
        if not isinstance(data, dict):
            self.fail_self(f"must be a table, got {_toml_repr(data)}")
        self.data = data
        self.used: set[str] = set()

    def fail_self(self, problem: str) -> NoReturn:
        raise ProfileError(f"{self.label}: {self.where} {problem}")

    def fail(self, key: str, problem: str) -> NoReturn:
        where = "" if not self.where.startswith("[[") else f" in {self.where}"
        raise ProfileError(f"{self.label}: key '{self.prefix}{key}'{where} {problem}")

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default: Any = _REQUIRED) -> Any:
        self.used.add(key)
        if key in self.data:
            return self.data[key]
        if default is _REQUIRED:
            self.fail(key, "is missing")
        return default

    def text(self, key: str) -> str:
        value = self.get(key)
        if not isinstance(value, str) or not value.strip():
            self.fail(key, f"must be a non-empty string, got {_toml_repr(value)}")
        return value

    def number(self, key: str, default: Any = _REQUIRED) -> float:
        value = self.get(key, default)
        if not is_finite_number(value):
            self.fail(key, f"must be a finite number, got {_toml_repr(value)}")
        return float(value)

    def number_in(self, key: str, low: float, high: float, unit: str, default: Any = _REQUIRED) -> float:
        value = self.number(key, default)
        if not low <= value <= high:
            self.fail(key, f"must be {number_for_message(low)}..{number_for_message(high)} {unit}, got {number_for_message(value)}")
        return value

    def positive(self, key: str, default: Any = _REQUIRED) -> float:
        value = self.number(key, default)
        if value <= 0:
            self.fail(key, f"must be above 0, got {_toml_repr(value)}")
        return value

    def whole(self, key: str, low: int, high: int, default: Any = _REQUIRED) -> int:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            self.fail(key, f"must be a whole number {low}..{high}, got {_toml_repr(value)}")
        return value

    def numbers(self, key: str, length: int | None = None, default: Any = _REQUIRED) -> tuple[float, ...]:
        value = self.get(key, default)
        if not isinstance(value, list) or not all(is_finite_number(v) for v in value):
            self.fail(key, f"must be a list of finite numbers, got {_toml_repr(value)}")
        if length is not None and len(value) != length:
            self.fail(key, f"must have {length} values, got {len(value)}")
        return tuple(float(v) for v in value)

    def wholes(self, key: str, length: int, low: int, high: int, default: Any = _REQUIRED) -> tuple[int, ...]:
        value = self.get(key, default)
        ok = isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        if not ok:
            self.fail(key, f"must be a list of whole numbers, got {_toml_repr(value)}")
        if len(value) != length:
            self.fail(key, f"must have {length} values, got {len(value)}")
        for n, v in enumerate(value, start=1):
            if not low <= v <= high:
                self.fail(key, f"gives J{n} {_toml_repr(v)}; each must be {low}..{high}")
        return tuple(value)

    def texts(self, key: str) -> tuple[str, ...]:
        value = self.get(key)
        if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
            self.fail(key, f"must be a non-empty list of strings, got {_toml_repr(value)}")
        return tuple(value)

    def boolean(self, key: str, default: Any = _REQUIRED) -> bool:
        value = self.get(key, default)
        if not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {_toml_repr(value)}")
        return value

    def table(self, key: str, default: Any = _REQUIRED) -> _Table:
        value = self.get(key, default)
        name = f"{self.prefix}{key}"
        if not isinstance(value, dict):
            self.fail(key, f"must be a table, got {_toml_repr(value)}")
        return _Table(value, self.label, f"[{name}]", f"{name}.")

    def finish(self) -> None:
        """Refuse keys nobody asked for: in a robot profile a misspelt key must not pass silently."""
        for key in self.data:
            if key not in self.used:
                close = difflib.get_close_matches(key, sorted(self.used), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise ProfileError(f"{self.label}: unknown key '{self.prefix}{key}' in {self.where}{hint}")


def parse_profile(data: dict[str, Any], label: str) -> RobotProfile:
    """Check the contents of a profile (already parsed TOML) and build the RobotProfile."""
    top = _Table(data, label, "the top level")
    joints = _read_joints(top)
    ik_solver = _read_ik(top)
    profile = RobotProfile(
        name=top.text("name"),
        manufacturer=top.text("manufacturer"),
        model=top.text("model"),
        urdf=_read_urdf(top.table("urdf")),
        **_read_frames(top.table("frames")),
        joints=joints,
        redundant_joint=_read_redundant_joint(top, len(joints)),
        gripper=_read_gripper(top.table("gripper"), joints) if top.has("gripper") else None,
        start=_read_start(top, joints),
        defaults=_read_defaults(top.table("defaults")),
        queue_capacity=top.whole("queue_capacity", 1, 100_000, DEFAULT_QUEUE_CAPACITY),
        control_cycle=_read_control_cycle(top),
        source=label,
        struct_flag_bits=_read_struct_flag(top, joints, ik_solver),
        ik_solver=ik_solver,
        planner=_read_planner(top.table("planner", {})),
        scene_boxes=_read_scene(top.table("scene", {})),
        serial=_read_serial(top.table("serial"), len(joints)) if top.has("serial") else None,
    )
    top.finish()
    return profile


IK_SOLVERS = ("srs", "panda")  # the closed-form solvers (mciscript/planner/analytic_ik.py)
IK_BRANCHES = ("shoulder", "elbow", "wrist")  # of a closed-form solver
JACOBIAN_BRANCH = "jacobian"  # the sign of det J with the redundant joint held: any arm


def _read_ik(top: _Table) -> str:
    if not top.has("ik"):
        return ""
    t = top.table("ik")
    solver = t.text("solver")
    if solver not in IK_SOLVERS:
        t.fail("solver", f"must be one of {', '.join(repr(s) for s in IK_SOLVERS)}, got {_toml_repr(solver)}")
    t.finish()
    return solver


def _read_struct_flag(top: _Table, joints: tuple[JointSpec, ...], ik_solver: str) -> tuple[StructFlagBit, ...]:
    entries = top.get("struct_flag", [])
    if not isinstance(entries, list):
        top.fail("struct_flag", "must be a list of [[struct_flag]] tables")
    bits = []
    for n, entry in enumerate(entries, start=1):
        t = _Table(entry, top.label, f"[[struct_flag]] entry {n}")
        bit = t.whole("bit", 0, 31)
        name = t.text("name")
        if t.has("wrist_frame"):
            bits.append(StructFlagBit(bit, name, wrist_frame=t.text("wrist_frame")))
        elif t.has("turn"):
            joint = t.whole("turn", 1, len(joints)) - 1
            bits.append(StructFlagBit(bit, name, joint=joint, below=0.0, turn=True))
        elif t.has("whole_turn"):
            joint = t.whole("whole_turn", 1, len(joints)) - 1
            bits.append(StructFlagBit(bit, name, joint=joint, turn=True, whole_turn=True))
        elif t.has("half_turn"):
            joint = t.whole("half_turn", 1, len(joints)) - 1
            below = t.number_in("below", -180.0, 180.0, "degrees", 0.0)
            bits.append(StructFlagBit(bit, name, joint=joint, below=below, turn=True, half_turn=True))
        elif t.has("branch"):
            branch = t.text("branch")
            if branch not in (*IK_BRANCHES, JACOBIAN_BRANCH):
                t.fail("branch", f"must be one of {', '.join(repr(b) for b in (*IK_BRANCHES, JACOBIAN_BRANCH))}, got {_toml_repr(branch)}")
            if branch != JACOBIAN_BRANCH and not ik_solver:
                t.fail("branch", "needs a closed-form IK solver ([ik] solver), whose branches it names")
            if t.has("label") and branch != JACOBIAN_BRANCH:
                t.fail("label", f"is for a \"{JACOBIAN_BRANCH}\" bit: a closed form's branch {_toml_repr(branch)} is a label or not by the solver")
            bits.append(StructFlagBit(bit, name, branch=branch, label=t.boolean("label", False)))
        else:
            joint = t.whole("joint", 1, len(joints)) - 1
            bits.append(StructFlagBit(bit, name, joint=joint, below=t.number("below")))
        t.finish()
    if len({b.bit for b in bits}) != len(bits):
        top.fail("struct_flag", "gives the same bit twice")
    return tuple(bits)


def _read_serial(t: _Table, axes: int) -> SerialSettings:
    from mciscript.backends.dynamixel import control_table as ct  # only a [serial] table needs it

    ids = t.wholes("ids", axes, 0, MAX_SERVO_ID)
    if len(set(ids)) != len(ids):
        t.fail("ids", "gives the same id twice")
    models = t.texts("models")
    if len(models) != axes:
        t.fail("models", f"must name {axes} models (one per joint), got {len(models)}")
    for model in models:
        _known_model(t, "models", model, ct)
    settings = SerialSettings(
        baudrate=t.whole("baudrate", 9600, 10_500_000),
        ids=ids,
        models=models,
        zero=t.wholes("zero", axes, *ZERO_RANGE, [ct.CENTER_COUNT] * axes),
        direction=_read_directions(t, axes),
        **_read_serial_gripper(t.table("gripper", {}), ids, ct),
        timeout=_read_serial_timeout(t),
        retries=t.whole("retries", 0, 10, 2),
        watchdog=t.number_in("watchdog", *ct.BUS_WATCHDOG_RANGE_S, "s (the Bus Watchdog's range)", 1.0),
        on_exit=t.text("on_exit") if t.has("on_exit") else "hold",
    )
    if settings.on_exit not in ("hold", "torque_off"):
        t.fail("on_exit", f"must be 'hold' or 'torque_off', got '{settings.on_exit}'")
    t.finish()
    return settings


def _read_directions(t: _Table, axes: int) -> tuple[int, ...]:
    direction = t.get("direction", [1] * axes)
    ok = isinstance(direction, list) and len(direction) == axes and all(
        isinstance(d, int) and not isinstance(d, bool) and d in (1, -1) for d in direction
    )
    if not ok:
        t.fail("direction", f"must be {axes} values, each 1 or -1, got {_toml_repr(direction)}")
    return tuple(direction)


def _read_serial_timeout(t: _Table) -> float:
    timeout = t.positive("timeout", 0.02)
    if timeout > MAX_SERIAL_TIMEOUT:
        t.fail("timeout", f"is in seconds and must be at most {number_for_message(MAX_SERIAL_TIMEOUT)}, got {number_for_message(timeout)}")
    return timeout


def _read_serial_gripper(g: _Table, arm_ids: tuple[int, ...], ct) -> dict[str, Any]:
    """The gripper_* fields of SerialSettings, from [serial.gripper]."""
    servo_id = g.whole("id", 0, MAX_SERVO_ID) if g.has("id") else None
    if servo_id in arm_ids:
        g.fail("id", f"is {servo_id}, the id of J{arm_ids.index(servo_id) + 1}: the gripper needs a servo of its own")
    model = _known_model(g, "model", g.text("model") if g.has("model") else "XM430-W350", ct)
    closed = g.whole("closed", 0, 4095, 2048)
    opened = g.whole("open", 0, 4095, 2048)
    if servo_id is not None and closed == opened:
        g.fail("open", f"is {opened}, the same as closed: the gripper could not move")
    mode = g.text("mode") if g.has("mode") else "position"
    if mode not in ("position", "current_position"):
        g.fail("mode", f"must be 'position' or 'current_position', got '{mode}'")
    if mode == "current_position" and ct.MODELS[model].current_unit_ma is None:
        g.fail("mode", f"is 'current_position', but the {model} has no current sensing")
    current = _read_gripper_current(g, ct.MODELS[model])
    g.finish()
    return {
        "gripper_id": servo_id,
        "gripper_model": model,
        "gripper_closed": closed,
        "gripper_open": opened,
        "gripper_mode": mode,
        "gripper_current": current,
    }


def _read_gripper_current(g: _Table, model) -> float:
    """mA: at least one unit of Goal Current, at most the model's largest Current Limit."""
    current = g.positive("current", 200.0)
    unit = model.current_unit_ma
    if unit is None:
        return current
    most = model.defaults()["Current Limit"] * unit
    if not unit <= current <= most:
        g.fail("current", f"must be {number_for_message(unit)}..{number_for_message(most)} mA (what the {model.name}'s Goal Current can hold), "
               f"got {number_for_message(current)}")
    return current


def _known_model(t: _Table, key: str, model: str, ct) -> str:
    if model not in ct.MODELS:
        t.fail(key, f"names '{model}', which is not a servo model mciscript knows ({', '.join(ct.MODELS)})")
    return model


def _read_scene(t: _Table) -> tuple[dict, ...]:
    boxes = t.get("boxes", [])
    if not isinstance(boxes, list) or not all(isinstance(b, dict) for b in boxes):
        t.fail("boxes", "must be a list of [[scene.boxes]] tables")
    t.finish()
    return tuple(boxes)


MAX_COLLISION_MARGIN = 100.0  # mm: a wider margin would keep the hand from every object on the floor


def _read_planner(t: _Table) -> PlannerSettings:
    settings = PlannerSettings(
        min_manipulability=t.positive("min_manipulability", 1e-3),
        linear_step=_read_linear_step(t),
        gripper_speed=_read_gripper_speed(t),
        tracking_error_limit=t.positive("tracking_error_limit", 5.0),
        collision_margin=t.number_in("collision_margin", 0.0, MAX_COLLISION_MARGIN, "mm", 10.0),
        tracking_tolerance=t.positive("tracking_tolerance", 0.1),
        tracking_mm_per_degree=t.positive("tracking_mm_per_degree", 10.0),
    )
    t.finish()
    return settings


def _read_linear_step(t: _Table) -> float:
    step = t.positive("linear_step", 2.0)
    if step < MIN_LINEAR_STEP:
        d = decimals_apart(step, MIN_LINEAR_STEP)  # (0.0009, not 0.001; a tiny one in significant digits)
        shown = format_number(step, d) if step >= 10.0 ** -d else number_for_message(step)
        t.fail("linear_step", f"is in mm and must be at least {format_number(MIN_LINEAR_STEP, d)}, got {shown}")
    return step


def _read_gripper_speed(t: _Table) -> float:
    speed = t.positive("gripper_speed", 100.0)
    if speed < MIN_GRIPPER_SPEED:
        t.fail("gripper_speed", f"is {number_for_message(speed)} % per second: opening the gripper fully would take more than "
               f"{number_for_message(MAX_GRIPPER_STROKE_TIME)} s (it must be at least {number_for_message(MIN_GRIPPER_SPEED)})")
    return speed


def _read_urdf(t: _Table) -> UrdfRef:
    urdf = UrdfRef(package=t.text("package"), path=t.text("path"))
    _check_package(t, urdf.package)
    t.finish()
    return urdf


def _check_package(t: _Table, name: str) -> None:
    """The package is installed and is a package (a folder), found without running any module:
    find_spec imports only the parents of what it looks for, and each parent was found to be
    a package first (a module such as `this` or `antigravity` does something when imported)."""
    parts = name.split(".")
    if not all(part.isidentifier() for part in parts):
        t.fail("package", f"must be the name of an installed Python package, such as \"pybullet_data\", got {_toml_repr(name)}")
    for depth in range(1, len(parts) + 1):
        prefix = ".".join(parts[:depth])
        try:
            spec = importlib.util.find_spec(prefix)
        except (ImportError, ValueError):  # ValueError: a module in sys.modules without __spec__
            spec = None
        except Exception as exc:  # the parent package's __init__ failed
            t.fail("package", f"names '{name}', which cannot be looked up: {type(exc).__name__}: {exc}")
        if spec is None:
            t.fail("package", f"names '{name}', which is not an installed package")
        if spec.submodule_search_locations is None:
            t.fail("package", f"names '{name}', but '{prefix}' is a module, not a package (a folder holding the URDF)")


def _read_frames(t: _Table) -> dict[str, str]:
    flange = t.text("flange")
    tcp = t.text("tcp") if t.has("tcp") else flange
    t.finish()
    return {"flange_frame": flange, "tcp_frame": tcp}


def _read_joints(top: _Table) -> tuple[JointSpec, ...]:
    entries = top.get("joints")
    if not isinstance(entries, list) or not entries:
        top.fail("joints", "must be a non-empty list of [[joints]] tables")
    joints = tuple(_read_joint(entry, top.label, n) for n, entry in enumerate(entries, start=1))
    seen: set[str] = set()
    for n, joint in enumerate(joints, start=1):
        if joint.urdf_name in seen:
            raise ProfileError(f"{top.label}: joint J{n}: URDF joint '{joint.urdf_name}' is listed twice")
        seen.add(joint.urdf_name)
    return joints


def _read_joint(entry: Any, label: str, n: int) -> JointSpec:
    t = _Table(entry, label, f"[[joints]] entry {n} (J{n})")
    joint = JointSpec(
        urdf_name=t.text("urdf"),
        lower=t.number("lower"),
        upper=t.number("upper"),
        max_velocity=t.positive("max_velocity"),
    )
    if joint.lower >= joint.upper:
        t.fail("lower", f"must be below upper ({number_for_message(joint.lower)} >= {number_for_message(joint.upper)})")
    t.finish()
    return joint


def _read_redundant_joint(top: _Table, axis_count: int) -> int | None:
    if not top.has("redundant_joint"):
        if axis_count > 6:
            top.fail("redundant_joint", f"is missing: an arm with {axis_count} joints needs it (the elbow)")
        return None
    return top.whole("redundant_joint", 0, axis_count - 1)


def _read_gripper(t: _Table, joints: tuple[JointSpec, ...]) -> GripperSpec:
    gripper = GripperSpec(
        joints=t.texts("joints"),
        travel=t.positive("travel"),
        driven_together=t.boolean("driven_together", True),
    )
    arm_joints = {j.urdf_name for j in joints}
    for name in gripper.joints:
        if name in arm_joints:
            t.fail("joints", f"lists '{name}', which is an arm joint")
    t.finish()
    return gripper


def _read_start(top: _Table, joints: tuple[JointSpec, ...]) -> tuple[float, ...]:
    start = top.numbers("start", len(joints))
    for n, (angle, joint) in enumerate(zip(start, joints), start=1):
        if not joint.lower <= angle <= joint.upper:
            top.fail(
                "start",
                f"puts J{n} at {number_for_message(angle)}, outside its limits {number_for_message(joint.lower)}..{number_for_message(joint.upper)}",
            )
    return start


def _read_control_cycle(top: _Table) -> float:
    cycle = top.positive("control_cycle", DEFAULT_CONTROL_CYCLE)
    if not MIN_CONTROL_CYCLE <= cycle <= MAX_CONTROL_CYCLE:
        top.fail(
            "control_cycle",
            f"is in seconds and must be {number_for_message(MIN_CONTROL_CYCLE)}..{number_for_message(MAX_CONTROL_CYCLE)}, got {number_for_message(cycle)}",
        )
    return cycle


def _read_defaults(t: _Table) -> ProfileDefaults:
    b = BUILTIN_DEFAULTS
    min_joint = t.positive("min_accel_time_joint", b["min_accel_time_joint"])
    min_cart = t.positive("min_accel_time_cartesian", b["min_accel_time_cartesian"])
    defaults = ProfileDefaults(
        speed_ratio_joint=t.whole("speed_ratio_joint", 1, 100, b["speed_ratio_joint"]),
        speed_ratio_cartesian=t.whole("speed_ratio_cartesian", 1, 100, b["speed_ratio_cartesian"]),
        max_speed_cartesian=_read_cartesian_speed(t.table("max_speed_cartesian", b["max_speed_cartesian"])),
        accel_time_joint=_at_least(t, "accel_time_joint", b["accel_time_joint"], min_joint),
        accel_time_cartesian=_at_least(t, "accel_time_cartesian", b["accel_time_cartesian"], min_cart),
        min_accel_time_joint=min_joint,
        min_accel_time_cartesian=min_cart,
        soft_limit_cartesian=_read_box(t.table("soft_limit_cartesian")),
        control_point_offset=_read_transform(t.table("control_point_offset", b["control_point_offset"])),
    )
    t.finish()
    return defaults


def _at_least(t: _Table, key: str, default: float, minimum: float) -> float:
    value = t.positive(key, default)
    if value < minimum:
        t.fail(key, f"is {number_for_message(value)}, below the minimum acceleration time {number_for_message(minimum)}")
    return value


def _read_cartesian_speed(t: _Table) -> CartesianSpeed:
    speed = CartesianSpeed(translation=t.positive("translation"), rotation=t.positive("rotation"))
    t.finish()
    return speed


def _read_box(t: _Table) -> tuple[LimitValue, LimitValue, LimitValue]:
    limits = []
    for axis in "xyz":
        lower, upper = t.numbers(axis, 2)
        if lower >= upper:
            t.fail(axis, f"must be [lower, upper] with lower below upper, got [{number_for_message(lower)}, {number_for_message(upper)}]")
        limits.append(LimitValue(lower, upper))
    t.finish()
    return tuple(limits)  # type: ignore[return-value]


def _read_transform(t: _Table) -> HgMatrix:
    """A transform written as xyz (mm) and rpy (degrees, R = Rz(yaw)·Ry(pitch)·Rx(roll))."""
    x, y, z = t.numbers("xyz", 3, [0.0, 0.0, 0.0])
    roll, pitch, yaw = t.numbers("rpy", 3, [0.0, 0.0, 0.0])
    t.finish()
    return HgMatrix.from_xyz_rpy(x, y, z, roll, pitch, yaw)


MAX_REPR_LENGTH = 60  # characters of a value shown in a message


def _toml_repr(value: Any) -> str:
    """A value as it would be written in TOML, for messages, cut short when it is long."""
    text = _toml_text(value, depth=0)
    return text if len(text) <= MAX_REPR_LENGTH else text[: MAX_REPR_LENGTH - 3] + "..."


def _toml_text(value: Any, depth: int) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value[:MAX_REPR_LENGTH]}"'
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        if depth >= 2:  # deeper lists only make the message long
            return "[...]"
        shown = [_toml_text(v, depth + 1) for v in value[:8]] + (["..."] if len(value) > 8 else [])
        return "[" + ", ".join(shown) + "]"
    if isinstance(value, int) and value.bit_length() > 64:  # str() refuses over 4300 digits
        return f"an integer of {math.floor(value.bit_length() * math.log10(2)) + 1} digits or so"
    return str(value)
