"""The DYNAMIXEL X-series control table, models, units and conversions, as data.

Addresses, sizes, access and defaults are those of the ROBOTIS e-Manual pages of
the XM430-W350, XM540-W270, XL430-W250, XM430-W210 and XH430-V350 (Protocol 2.0
firmware). All of them share one map; the XM540 adds External Port registers
(not listed here), and the XL430 has no current sensing: it lacks Current Limit
(38) and Goal Current (102), and its address 126 is Present Load (0.1 %), not
Present Current.

`CONTROL_TABLE` maps a register's e-Manual name to `Field(address, size, access,
area)`; `encode(name, value)` and `decode(name, data)` turn values into the
register's bytes and back, signed where the register is.
"""

from __future__ import annotations

from dataclasses import dataclass, field as dataclass_field
from typing import NamedTuple

from mciscript.backends.dynamixel.protocol import pack, unpack


class Field(NamedTuple):
    address: int
    size: int
    access: str  # "R" or "RW"
    area: str  # "EEPROM" or "RAM"


def _f(address, size, access="RW", area=None):
    return Field(address, size, access, area or ("EEPROM" if address < 64 else "RAM"))


CONTROL_TABLE: dict[str, Field] = {
    # EEPROM: writable only while Torque Enable is 0.
    "Model Number": _f(0, 2, "R"),
    "Model Information": _f(2, 4, "R"),
    "Firmware Version": _f(6, 1, "R"),
    "ID": _f(7, 1),
    "Baud Rate": _f(8, 1),
    "Return Delay Time": _f(9, 1),
    "Drive Mode": _f(10, 1),
    "Operating Mode": _f(11, 1),
    "Secondary ID": _f(12, 1),
    "Protocol Type": _f(13, 1),
    "Homing Offset": _f(20, 4),
    "Moving Threshold": _f(24, 4),
    "Temperature Limit": _f(31, 1),
    "Max Voltage Limit": _f(32, 2),
    "Min Voltage Limit": _f(34, 2),
    "PWM Limit": _f(36, 2),
    "Current Limit": _f(38, 2),
    "Velocity Limit": _f(44, 4),
    "Max Position Limit": _f(48, 4),
    "Min Position Limit": _f(52, 4),
    "Shutdown": _f(63, 1),
    # RAM.
    "Torque Enable": _f(64, 1),
    "LED": _f(65, 1),
    "Status Return Level": _f(68, 1),
    "Registered Instruction": _f(69, 1, "R"),
    "Hardware Error Status": _f(70, 1, "R"),
    "Velocity I Gain": _f(76, 2),
    "Velocity P Gain": _f(78, 2),
    "Position D Gain": _f(80, 2),
    "Position I Gain": _f(82, 2),
    "Position P Gain": _f(84, 2),
    "Feedforward 2nd Gain": _f(88, 2),
    "Feedforward 1st Gain": _f(90, 2),
    "Bus Watchdog": _f(98, 1),
    "Goal PWM": _f(100, 2),
    "Goal Current": _f(102, 2),
    "Goal Velocity": _f(104, 4),
    "Profile Acceleration": _f(108, 4),
    "Profile Velocity": _f(112, 4),
    "Goal Position": _f(116, 4),
    "Realtime Tick": _f(120, 2, "R"),
    "Moving": _f(122, 1, "R"),
    "Moving Status": _f(123, 1, "R"),
    "Present PWM": _f(124, 2, "R"),
    "Present Current": _f(126, 2, "R"),
    "Present Velocity": _f(128, 4, "R"),
    "Present Position": _f(132, 4, "R"),
    "Velocity Trajectory": _f(136, 4, "R"),
    "Position Trajectory": _f(140, 4, "R"),
    "Present Input Voltage": _f(144, 2, "R"),
    "Present Temperature": _f(146, 1, "R"),
}

# Registers holding two's-complement values (Bus Watchdog reads -1 once tripped).
SIGNED = frozenset(
    {
        "Homing Offset",
        "Bus Watchdog",
        "Goal PWM",
        "Goal Current",
        "Goal Velocity",
        "Goal Position",
        "Present PWM",
        "Present Current",
        "Present Velocity",
        "Present Position",
        "Velocity Trajectory",
        "Position Trajectory",
    }
)

TABLE_SIZE = 662  # up to Indirect Data 56 (661); addresses past 146 are not modelled here

# Contiguous blocks a host reads or writes in one packet.
FEEDBACK_BLOCK = ("Present Current", "Present Velocity", "Present Position")  # 126..135, 10 bytes
PROFILE_AND_GOAL_BLOCK = ("Profile Acceleration", "Profile Velocity", "Goal Position")  # 108..119


def field(name: str) -> Field:
    """The register called name (its e-Manual name, e.g. 'Goal Position')."""
    try:
        return CONTROL_TABLE[name]
    except KeyError:
        raise KeyError(f"no X-series register named {name!r}") from None


def encode(name: str, value: int) -> bytes:
    """value as the bytes of register name."""
    f = field(name)
    return pack(value, f.size, signed=name in SIGNED)


def decode(name: str, data: bytes) -> int:
    """The value of register name from its bytes."""
    return unpack(bytes(data[: field(name).size]), signed=name in SIGNED)


def span(names) -> tuple[int, int]:
    """(address, length) of the contiguous registers named, e.g. FEEDBACK_BLOCK -> (126, 10)."""
    fields = sorted((field(n) for n in names), key=lambda f: f.address)
    for a, b in zip(fields, fields[1:]):
        if a.address + a.size != b.address:
            raise ValueError(f"registers {list(names)} are not contiguous")
    return fields[0].address, fields[-1].address + fields[-1].size - fields[0].address


def split(names, data: bytes) -> dict[str, int]:
    """The values of the contiguous registers named, from the bytes of one read of span(names)."""
    start, _ = span(names)
    out = {}
    for name in names:
        f = field(name)
        out[name] = decode(name, data[f.address - start : f.address - start + f.size])
    return out


# --- Enumerations ------------------------------------------------------------------

BAUD_RATES = {
    0: 9_600,
    1: 57_600,
    2: 115_200,
    3: 1_000_000,
    4: 2_000_000,
    5: 3_000_000,
    6: 4_000_000,
    7: 4_500_000,
}


def baud_code(baudrate: int) -> int:
    """The Baud Rate (8) value for baudrate in bit/s."""
    for code, rate in BAUD_RATES.items():
        if rate == baudrate:
            return code
    raise ValueError(f"{baudrate} bit/s is not an X-series baud rate ({', '.join(map(str, BAUD_RATES.values()))})")


OPERATING_MODES = {
    0: "current",
    1: "velocity",
    3: "position",
    4: "extended position",
    5: "current-based position",
    16: "PWM",
}
MODE_CURRENT, MODE_VELOCITY, MODE_POSITION, MODE_EXTENDED_POSITION, MODE_CURRENT_POSITION, MODE_PWM = 0, 1, 3, 4, 5, 16

DRIVE_MODE_REVERSE = 0x01
DRIVE_MODE_TIME_BASED = 0x04  # Profile Velocity / Acceleration are then milliseconds
DRIVE_MODE_TORQUE_ON_BY_GOAL = 0x08

# Hardware Error Status (70) and Shutdown (63): bit -> name.
HARDWARE_ERROR_BITS = {
    0: "input voltage",
    2: "overheating",
    3: "motor encoder",
    4: "electrical shock",
    5: "overload",
}
INPUT_VOLTAGE_ERROR = 1 << 0
OVERHEATING_ERROR = 1 << 2
MOTOR_ENCODER_ERROR = 1 << 3
ELECTRICAL_SHOCK_ERROR = 1 << 4
OVERLOAD_ERROR = 1 << 5
DEFAULT_SHUTDOWN = OVERHEATING_ERROR | ELECTRICAL_SHOCK_ERROR | OVERLOAD_ERROR  # 52


def hardware_errors(status: int) -> list[str]:
    """The names of the bits set in a Hardware Error Status value, lowest bit first."""
    return [name for bit, name in HARDWARE_ERROR_BITS.items() if status & (1 << bit)]


MOVING_STATUS_IN_POSITION = 0x01
MOVING_STATUS_PROFILE_ONGOING = 0x02

STATUS_RETURN_PING_ONLY, STATUS_RETURN_READ, STATUS_RETURN_ALL = 0, 1, 2

# --- Models ------------------------------------------------------------------------

_COMMON_DEFAULTS = {
    "ID": 1,
    "Baud Rate": 1,
    "Return Delay Time": 250,
    "Drive Mode": 0,
    "Operating Mode": MODE_POSITION,
    "Secondary ID": 255,
    "Protocol Type": 2,
    "Homing Offset": 0,
    "Moving Threshold": 10,
    "Temperature Limit": 80,
    "Max Voltage Limit": 160,
    "Min Voltage Limit": 95,
    "PWM Limit": 885,
    "Current Limit": 1193,
    "Velocity Limit": 200,
    "Max Position Limit": 4095,
    "Min Position Limit": 0,
    "Shutdown": DEFAULT_SHUTDOWN,
    "Torque Enable": 0,
    "LED": 0,
    "Status Return Level": STATUS_RETURN_ALL,
    "Velocity I Gain": 1920,
    "Velocity P Gain": 100,
    "Position D Gain": 0,
    "Position I Gain": 0,
    "Position P Gain": 800,
    "Bus Watchdog": 0,
    "Profile Acceleration": 0,
    "Profile Velocity": 0,
}


@dataclass(frozen=True)
class Model:
    """One servo model: its number, units and the defaults that differ from the common ones."""

    name: str
    number: int
    current_unit_ma: float | None  # mA per unit of Present/Goal Current; None: no current sensing
    no_load_rpm: float  # the speed it reaches with Profile Velocity 0 (at 12 V; 24 V for the XH430-V350)
    operating_modes: frozenset = frozenset(OPERATING_MODES)
    overrides: dict = dataclass_field(default_factory=dict)
    missing: frozenset = frozenset()  # registers this model lacks

    def defaults(self) -> dict[str, int]:
        """The register values after a factory reset."""
        values = dict(_COMMON_DEFAULTS, **self.overrides)
        values["Model Number"] = self.number
        for name in self.missing:
            values.pop(name, None)
        return values

    def has(self, name: str) -> bool:
        return name in CONTROL_TABLE and name not in self.missing


MODELS: dict[str, Model] = {
    m.name: m
    for m in (
        # Older e-Manual pages give Velocity Limit 350 for the XM430-W350; the current one 200.
        Model("XM430-W350", 1020, 2.69, 46.0),
        Model("XM430-W210", 1030, 2.69, 77.0, overrides={"Velocity Limit": 330}),
        Model(
            "XH430-V350",
            1040,
            1.34,
            30.0,
            overrides={"Max Voltage Limit": 300, "Min Voltage Limit": 110, "Current Limit": 689, "Velocity Limit": 285},
        ),
        Model(
            "XL430-W250",
            1060,
            None,
            61.0,
            operating_modes=frozenset({MODE_VELOCITY, MODE_POSITION, MODE_EXTENDED_POSITION, MODE_PWM}),
            overrides={
                "Temperature Limit": 72,
                "Max Voltage Limit": 140,
                "Min Voltage Limit": 60,
                "Velocity Limit": 415,
                "Velocity I Gain": 1000,
                "Position D Gain": 4000,
                "Position P Gain": 640,
            },
            missing=frozenset({"Current Limit", "Goal Current"}),
        ),
        Model("XM540-W270", 1120, 2.69, 30.0, overrides={"Current Limit": 2047, "Velocity Limit": 128}),
    )
}
MODEL_BY_NUMBER: dict[int, Model] = {m.number: m for m in MODELS.values()}


def model_name(number: int) -> str:
    """The model called by its Model Number, or 'unknown model N'."""
    model = MODEL_BY_NUMBER.get(number)
    return model.name if model else f"unknown model {number}"


# --- Units and conversions ----------------------------------------------------------

COUNTS_PER_REVOLUTION = 4096
DEGREES_PER_COUNT = 360.0 / COUNTS_PER_REVOLUTION  # 0.088 deg
CENTER_COUNT = 2048  # 180 deg on the horn; 0 deg of a joint in RT's and ROBOTIS' conventions
RPM_PER_VELOCITY_UNIT = 0.229  # Goal/Present Velocity, Velocity Limit, Profile Velocity (velocity-based)
RPM2_PER_ACCELERATION_UNIT = 214.577  # Profile Acceleration (velocity-based), rev/min^2
BUS_WATCHDOG_UNIT_S = 0.020
BUS_WATCHDOG_MAX_UNITS = 127
# The timeouts the Bus Watchdog can hold, in seconds.
BUS_WATCHDOG_RANGE_S = (BUS_WATCHDOG_UNIT_S, BUS_WATCHDOG_MAX_UNITS * BUS_WATCHDOG_UNIT_S)
RETURN_DELAY_UNIT_S = 2e-6
VOLTAGE_UNIT_V = 0.1
PWM_UNIT_PERCENT = 0.113


def counts_to_degrees(counts: float, offset: float = CENTER_COUNT, direction: int = 1) -> float:
    """Joint degrees of a servo position: direction * (counts - offset) * 0.088 deg."""
    return direction * (counts - offset) * DEGREES_PER_COUNT


def degrees_to_counts(degrees: float, offset: float = CENTER_COUNT, direction: int = 1) -> int:
    """The servo position (counts, rounded) of joint degrees; the inverse of counts_to_degrees."""
    return round(offset + direction * degrees / DEGREES_PER_COUNT)


def velocity_to_deg_s(units: float) -> float:
    """Degrees per second of a velocity register value (0.229 rpm a unit)."""
    return units * RPM_PER_VELOCITY_UNIT * 6.0


def deg_s_to_velocity(deg_s: float) -> int:
    """The velocity register value (rounded) of degrees per second."""
    return round(deg_s / (RPM_PER_VELOCITY_UNIT * 6.0))


def current_to_ma(units: float, model: str | Model = "XM430-W350") -> float:
    """Milliamperes of a current register value for model (2.69 mA a unit on the XM430)."""
    m = MODELS[model] if isinstance(model, str) else model
    if m.current_unit_ma is None:
        raise ValueError(f"the {m.name} has no current sensing")
    return units * m.current_unit_ma


def ma_to_current(ma: float, model: str | Model = "XM430-W350") -> int:
    m = MODELS[model] if isinstance(model, str) else model
    if m.current_unit_ma is None:
        raise ValueError(f"the {m.name} has no current sensing")
    return round(ma / m.current_unit_ma)


def bus_watchdog_value(seconds: float) -> int:
    """The Bus Watchdog (98) value for a timeout of seconds (20 ms units, 1..127)."""
    value = round(seconds / BUS_WATCHDOG_UNIT_S)
    if not 1 <= value <= BUS_WATCHDOG_MAX_UNITS:
        low, high = BUS_WATCHDOG_RANGE_S
        raise ValueError(f"a bus watchdog of {seconds} s is outside {low:g}..{high:g} s")
    return value
