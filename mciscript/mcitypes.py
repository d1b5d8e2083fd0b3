"""The MCI data types (IDL §2 of the reference), as immutable Python values.

These are what the controller takes and returns, and they are also the
record values of the language: a `pose(...)` in a program *is* a
CarPosWithElbow. Units are the NEDO ones: mm, degrees, seconds, percent.
Rotation arithmetic is written out in pure Python so that `mci check` never
imports numpy.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass


def is_finite_number(value) -> bool:
    """An int or float (not a bool) that is a finite real number; an int too large for a
    float (a TOML integer of 400 digits) is not."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


# Return codes (RETURN_ID.id), JARA IDL constants.
OK = 0
NG = -1
STATUS_ERR = -2
VALUE_ERR = -3
NOT_SV_ON_ERR = -4
FULL_MOTION_QUEUE_ERR = -5
NOT_IMPLEMENTED = -6

RETURN_CODE_NAMES = {
    OK: "OK",
    NG: "NG",
    STATUS_ERR: "STATUS_ERR",
    VALUE_ERR: "VALUE_ERR",
    NOT_SV_ON_ERR: "NOT_SV_ON_ERR",
    FULL_MOTION_QUEUE_ERR: "FULL_MOTION_QUEUE_ERR",
    NOT_IMPLEMENTED: "NOT_IMPLEMENTED",
}
RETURN_CODES = {name: code for code, name in RETURN_CODE_NAMES.items()}

# getState bits (CONTROLLER.md §5).
STATE_SERVO_ON = 0x01
STATE_MOVING = 0x02
STATE_ALARM = 0x04
STATE_QUEUE_FULL = 0x08
STATE_PAUSED = 0x10


@dataclass(frozen=True, slots=True)
class ReturnId:
    """RETURN_ID: the result of every command."""

    id: int
    comment: str = ""

    @property
    def name(self) -> str:
        return RETURN_CODE_NAMES.get(self.id, str(self.id))

    @property
    def ok(self) -> bool:
        return self.id == OK


def result(code: int, comment: str = "") -> ReturnId:
    return ReturnId(code, comment)


RID_OK = ReturnId(OK)


class FreeElbow:
    """The `free` elbow: keep the redundant joint where it is (CONTROLLER.md §4)."""

    _instance: FreeElbow | None = None

    def __new__(cls) -> FreeElbow:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "free"

    def __reduce__(self):
        return (FreeElbow, ())


FREE = FreeElbow()

Rotation = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> Rotation:
    """R = Rz(yaw) · Ry(pitch) · Rx(roll), angles in degrees (LANGUAGE.md §4)."""
    r, p, y = math.radians(roll), math.radians(pitch), math.radians(yaw)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def rpy_from_rotation(rot: Rotation) -> tuple[float, float, float]:
    """Roll in (-180, 180], pitch in [-90, 90], yaw in (-180, 180], degrees."""
    r20 = max(-1.0, min(1.0, -rot[2][0]))
    pitch = math.asin(r20)
    if abs(abs(r20) - 1.0) < 1e-12:
        # Gimbal lock: only roll - yaw (or roll + yaw) is defined; put it all in roll.
        yaw = 0.0
        if r20 > 0:
            roll = math.atan2(rot[0][1], rot[1][1])
        else:
            roll = math.atan2(-rot[0][1], rot[1][1])
    else:
        roll = math.atan2(rot[2][1], rot[2][2])
        yaw = math.atan2(rot[1][0], rot[0][0])
    return _canonical_angle(math.degrees(roll)), math.degrees(pitch), _canonical_angle(math.degrees(yaw))


def _canonical_angle(deg: float) -> float:
    """Map an angle to (-180, 180], and -0 to 0 (within 1e-9 of -180 counts as 180)."""
    if deg <= -180.0 + 1e-9:
        deg += 360.0
    elif deg > 180.0:
        deg -= 360.0
    return deg + 0.0


@dataclass(frozen=True, slots=True)
class HgMatrix:
    """A 3×4 homogeneous transform: rotation in columns 0..2, translation (mm) in column 3."""

    rows: tuple[tuple[float, float, float, float], tuple[float, float, float, float], tuple[float, float, float, float]]

    @staticmethod
    def identity() -> HgMatrix:
        return HgMatrix(((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)))

    @staticmethod
    def from_xyz_rpy(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> HgMatrix:
        return HgMatrix.from_parts(rotation_from_rpy(roll, pitch, yaw), (x, y, z))

    @staticmethod
    def from_parts(rot: Rotation, xyz: tuple[float, float, float]) -> HgMatrix:
        return HgMatrix(tuple((*rot[i], xyz[i]) for i in range(3)))  # type: ignore[arg-type]

    @property
    def rotation(self) -> Rotation:
        return tuple(row[:3] for row in self.rows)  # type: ignore[return-value]

    @property
    def translation(self) -> tuple[float, float, float]:
        return (self.rows[0][3], self.rows[1][3], self.rows[2][3])

    @property
    def x(self) -> float:
        return self.rows[0][3]

    @property
    def y(self) -> float:
        return self.rows[1][3]

    @property
    def z(self) -> float:
        return self.rows[2][3]

    def rpy(self) -> tuple[float, float, float]:
        return rpy_from_rotation(self.rotation)

    def compose(self, other: HgMatrix) -> HgMatrix:
        """self · other."""
        a, b = self.rows, other.rows
        rows = []
        for i in range(3):
            ai = a[i]
            row = [ai[0] * b[0][j] + ai[1] * b[1][j] + ai[2] * b[2][j] for j in range(4)]
            row[3] += ai[3]
            rows.append(tuple(row))
        return HgMatrix(tuple(rows))  # type: ignore[arg-type]

    def inverse(self) -> HgMatrix:
        """The inverse transform, assuming the rotation part is orthonormal."""
        r = self.rotation
        rt = tuple(tuple(r[j][i] for j in range(3)) for i in range(3))
        t = self.translation
        new_t = tuple(-(rt[i][0] * t[0] + rt[i][1] * t[1] + rt[i][2] * t[2]) for i in range(3))
        return HgMatrix.from_parts(rt, new_t)  # type: ignore[arg-type]

    def rotation_defect(self) -> float:
        """How far the rotation part is from a proper rotation (max abs error of RᵀR - I and det - 1)."""
        r = self.rotation
        worst = 0.0
        for i in range(3):
            for j in range(3):
                dot = r[0][i] * r[0][j] + r[1][i] * r[1][j] + r[2][i] * r[2][j]
                worst = max(worst, abs(dot - (1.0 if i == j else 0.0)))
        det = (
            r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
        )
        return max(worst, abs(det - 1.0))

    def is_rigid(self, tolerance: float = 1e-9) -> bool:
        """Finite, with a proper rotation part: what frame(...) can write."""
        return self.is_finite() and self.rotation_defect() <= tolerance

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for row in self.rows for v in row)


@dataclass(frozen=True, slots=True)
class CarPosWithElbow:
    """A Cartesian pose with the redundant joint's angle (`elbow`, degrees or FREE) and an IK branch."""

    carPos: HgMatrix
    elbow: float | FreeElbow = FREE
    structFlag: int = 0


@dataclass(frozen=True, slots=True)
class LimitValue:
    """The lower and upper limit of one axis (the IDL lists upper first; the language writes limit(lower, upper))."""

    lower: float
    upper: float


@dataclass(frozen=True, slots=True)
class CartesianSpeed:
    """Translation speed in mm/s and rotation speed in degrees/s."""

    translation: float
    rotation: float


class AlarmType(enum.Enum):
    FAULT = 0
    WARNING = 1
    UNKNOWN = 2


@dataclass(frozen=True, slots=True)
class Alarm:
    code: int
    type: AlarmType
    description: str


@dataclass(frozen=True, slots=True)
class ManipInfo:
    manufactur: str  # sic, as the IDL spells it
    type: str
    axisNum: int
    cmdCycle: int
    isGripper: bool
