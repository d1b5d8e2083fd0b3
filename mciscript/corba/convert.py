"""Conversion between the language's MCI values and the CORBA values of one revision.

The language's values (mciscript.mcitypes) are in the NEDO units: mm, degree,
mm/s, degree/s. The NEDO revision's IDL uses the same units, so only the
types change; the JARA revision's IDL uses SI units (m, rad, m/s, rad/s), so
the values are scaled on the way. Which scale applies comes from the unit of
the parameter in the command table ("mm", "degree", "mm, degree", ...).

An elbow left `free` travels as NaN: the IDL's `elbow` is a double and has no
other way to say "keep the redundant joint where it is" (docs/corba.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType

from mciscript.mcitypes import (
    FREE,
    Alarm,
    AlarmType,
    CarPosWithElbow,
    CartesianSpeed,
    HgMatrix,
    LimitValue,
    ManipInfo,
    ReturnId,
)


@dataclass(frozen=True)
class Revision:
    """One revision of the MCI IDL: its name, the stub module of its types, its units."""

    name: str  # "NEDO" or "JARA"
    types: ModuleType  # the stubs' RTC module (NEDO) or JARA_ARM module
    si: bool  # SI units on the wire

    # ---- units ------------------------------------------------------------------------------

    def length_out(self, mm: float) -> float:
        return mm / 1000.0 if self.si else mm

    def length_in(self, value: float) -> float:
        return value * 1000.0 if self.si else value

    def angle_out(self, degrees: float) -> float:
        return math.radians(degrees) if self.si else degrees

    def angle_in(self, value: float) -> float:
        return math.degrees(value) if self.si else value

    def scalar_out(self, value: float, unit: str) -> float:
        if unit.startswith("degree"):
            return self.angle_out(value)
        if unit.startswith("mm"):
            return self.length_out(value)
        return value

    def scalar_in(self, value: float, unit: str) -> float:
        if unit.startswith("degree"):
            return self.angle_in(value)
        if unit.startswith("mm"):
            return self.length_in(value)
        return value

    # ---- language value -> wire ---------------------------------------------------------------

    def to_wire(self, value, mci_type: str, unit: str):
        """A language value (already of mci_type) as this revision's CORBA value."""
        t = self.types
        if mci_type in ("JointPos", "DoubleSeq"):
            return [self.scalar_out(float(v), unit) for v in value]
        if mci_type == "LimitSeq":
            return [self._limit_out(v, unit) for v in value]
        if mci_type == "LimitValue":
            return self._limit_out(value, unit)
        if mci_type == "HgMatrix":
            return self._matrix_out(value)
        if mci_type == "CarPosWithElbow":
            elbow = math.nan if value.elbow is FREE else self.angle_out(float(value.elbow))
            return t.CarPosWithElbow(self._matrix_out(value.carPos), elbow, int(value.structFlag))
        if mci_type == "CartesianSpeed":
            return t.CartesianSpeed(self.length_out(value.translation), self.angle_out(value.rotation))
        if mci_type == "ULONG":
            return int(value)
        if mci_type == "double":
            return float(value)
        if mci_type == "AlarmSeq":
            return [t.Alarm(a.code, getattr(t, a.type.name), a.description) for a in value]
        if mci_type == "ManipInfo":
            return t.ManipInfo(value.manufactur, value.type, value.axisNum, value.cmdCycle, value.isGripper)
        raise ValueError(f"no CORBA form for {mci_type}")

    def _limit_out(self, v: LimitValue, unit: str):
        return self.types.LimitValue(self.scalar_out(v.upper, unit), self.scalar_out(v.lower, unit))

    def _matrix_out(self, m: HgMatrix) -> list[list[float]]:
        return [[*map(float, row[:3]), self.length_out(float(row[3]))] for row in m.rows]

    # ---- wire -> language value ---------------------------------------------------------------

    def from_wire(self, value, mci_type: str, unit: str):
        """This revision's CORBA value as a language value, in the language's units."""
        if mci_type in ("JointPos", "DoubleSeq"):
            return tuple(self.scalar_in(float(v), unit) for v in value)
        if mci_type == "LimitSeq":
            return tuple(self._limit_in(v, unit) for v in value)
        if mci_type == "LimitValue":
            return self._limit_in(value, unit)
        if mci_type == "HgMatrix":
            return self._matrix_in(value)
        if mci_type == "CarPosWithElbow":
            elbow = FREE if math.isnan(value.elbow) else self.angle_in(float(value.elbow))
            return CarPosWithElbow(self._matrix_in(value.carPos), elbow, int(value.structFlag))
        if mci_type == "CartesianSpeed":
            return CartesianSpeed(self.length_in(float(value.translation)), self.angle_in(float(value.rotation)))
        if mci_type == "ULONG":
            return int(value)
        if mci_type == "double":
            return float(value)
        if mci_type == "AlarmSeq":
            return tuple(Alarm(int(a.code), AlarmType[str(a.type)], str(a.description)) for a in value)
        if mci_type == "ManipInfo":
            return ManipInfo(str(value.manufactur), str(value.type), int(value.axisNum), int(value.cmdCycle),
                             bool(value.isGripper))
        raise ValueError(f"no language form for {mci_type}")

    def _limit_in(self, v, unit: str) -> LimitValue:
        return LimitValue(lower=self.scalar_in(float(v.lower), unit), upper=self.scalar_in(float(v.upper), unit))

    def _matrix_in(self, rows) -> HgMatrix:
        return HgMatrix(tuple((float(r[0]), float(r[1]), float(r[2]), self.length_in(float(r[3]))) for r in rows))

    # ---- results ----------------------------------------------------------------------------

    def result_out(self, rid: ReturnId):
        return self.types.RETURN_ID(int(rid.id), rid.comment)

    @staticmethod
    def result_in(value) -> ReturnId:
        return ReturnId(int(value.id), str(value.comment))


def nedo() -> Revision:
    from mciscript.corba.stubs.nedo import RTC
    import mciscript.corba.stubs.nedo.ManipulatorCommonInterface_Common_idl  # noqa: F401  (the types' modules)
    import mciscript.corba.stubs.nedo.ManipulatorCommonInterface_MiddleLevel_idl  # noqa: F401

    return Revision("NEDO", RTC, si=False)


def jara() -> Revision:
    from mciscript.corba.stubs.jara import JARA_ARM
    import mciscript.corba.stubs.jara.ManipulatorCommonInterface_Common_idl  # noqa: F401
    import mciscript.corba.stubs.jara.ManipulatorCommonInterface_Middle_idl  # noqa: F401

    return Revision("JARA", JARA_ARM, si=True)
