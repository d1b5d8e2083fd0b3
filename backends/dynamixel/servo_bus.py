"""A simulated DYNAMIXEL X-series bus, for the project's tests and for users without an arm.

- `SimulatedServo`: one servo. Its control table is a byte array with its model's
  defaults, and it obeys the access rules of a real one: EEPROM refused while
  torque is on, read-only registers refused, values out of range refused. With
  torque on it moves toward Goal Position at its profile (velocity- or
  time-based), reports Present Position/Velocity/Current, Moving and Moving
  Status, stops when its Bus Watchdog expires, and shuts down on an injected
  hardware error. Replies can be dropped or corrupted on purpose.
- `ServoBus`: servos by ID on one line. `receive(bytes)` takes what the host
  sent and returns what the servos answer, as real ones would (one status packet
  per servo for SYNC_READ and BULK_READ, in the order asked, none for broadcast
  writes). It logs what it received, and runs on a `SimClock` (advanced by
  `advance(seconds)`, and with `wire_timing` by the wire time of every packet)
  or on the `WallClock`.
- `PtyServoBus`: a bus served on a pseudo-terminal in a thread; any serial
  client (pyserial, the dynamixel-sdk) opens the path `open()` returns.
- `protocol_dxlsim`: the same in-process as a pyserial URL, `dxlsim://crane_x7`.

The arms: `ARMS` holds the servo map of the CRANE-X7 (RT Corporation's
crane_x7_ros configuration: IDs 2-8 for joints 1-7, the XM540-W270 on ID 3, the
gripper on ID 9, 3 Mbps, Return Delay Time 0, the position limits RT sets). It
is written here until robot profiles describe their servos.

Not modelled: gravity and load (torque off leaves a joint where it is), indirect
addresses, Drive Mode's reverse bit (it changes the horn's direction, not the
registers), REG_WRITE of several packets, the Protocol 1.0.
"""

from __future__ import annotations

import errno
import functools
import math
import os
import random
import select
import struct
import threading
import time
from dataclasses import dataclass

from mciscript.backends.dynamixel import control_table as ct
from mciscript.backends.dynamixel import protocol as p

# --- Clocks ---------------------------------------------------------------------


class SimClock:
    """Simulated seconds: they pass only when advanced."""

    def __init__(self, start: float = 0.0):
        self._now = start

    def now(self) -> float:
        return self._now

    def advance(self, seconds: float) -> None:
        if seconds < 0:
            raise ValueError("time does not run backwards")
        self._now += seconds


class WallClock:
    """Seconds of the monotonic wall clock since this clock was made."""

    def __init__(self):
        self._start = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._start


# --- One servo ------------------------------------------------------------------

_GOALS = ("Goal PWM", "Goal Current", "Goal Velocity", "Goal Position")
_POSITION_RANGE = 1_048_575  # Goal Position in extended and current-based position modes
_DT = 0.001  # the motion is integrated in steps of at most a millisecond

# Fixed ranges (the "Range" column of the e-Manual); a value outside is a data range error.
_RANGES = {
    "ID": (0, p.MAX_ID),
    "Baud Rate": (0, 7),
    "Return Delay Time": (0, 254),
    "Secondary ID": (0, 255),
    "Protocol Type": (1, 2),
    "Homing Offset": (-1_044_479, 1_044_479),
    "Moving Threshold": (0, 1023),
    "Temperature Limit": (0, 100),
    "PWM Limit": (0, 885),
    "Velocity Limit": (0, 1023),
    "Max Position Limit": (0, 4095),
    "Min Position Limit": (0, 4095),
    "Torque Enable": (0, 1),
    "LED": (0, 1),
    "Status Return Level": (0, 2),
    "Velocity I Gain": (0, 16383),
    "Velocity P Gain": (0, 16383),
    "Position D Gain": (0, 16383),
    "Position I Gain": (0, 16383),
    "Position P Gain": (0, 16383),
    "Feedforward 2nd Gain": (0, 16383),
    "Feedforward 1st Gain": (0, 16383),
    "Bus Watchdog": (0, 127),
    "Profile Acceleration": (0, 32767),
    "Profile Velocity": (0, 32767),
}

_FIELDS_BY_ADDRESS = sorted(ct.CONTROL_TABLE.items(), key=lambda item: item[1].address)


@functools.cache
def _register(name: str) -> tuple[int, int, bool]:
    """(address, size, signed) of register name: a servo reads and sets registers many times
    a cycle, and the simulated bus must answer about as fast as servos do."""
    f = ct.field(name)
    return f.address, f.size, name in ct.SIGNED


@functools.cache
def _reader(name: str):
    """(unpack_from, address) that reads register name out of a control table."""
    address, size, signed = _register(name)
    return struct.Struct("<" + p.STRUCT_CODES[size, signed]).unpack_from, address


def _block_layout(names: tuple[str, ...]) -> tuple[int, struct.Struct]:
    """(first address, struct) that packs the registers `names`, which follow each other in the
    control table with no gap, into a table at once."""
    start = at = ct.field(names[0]).address
    layout = "<"
    for name in names:
        address, size, signed = _register(name)
        if address != at:
            raise ValueError(f"{name} does not follow the register before it")
        layout += p.STRUCT_CODES[size, signed]
        at = address + size
    return start, struct.Struct(layout)


@functools.cache
def _covered_registers(missing: frozenset, address: int, end: int) -> tuple[str, ...] | None:
    """The registers (but those missing, a model's) that a write from address to end
    touches; None when one is cut."""
    names = []
    for name, f in _FIELDS_BY_ADDRESS:
        if f.address + f.size <= address or f.address >= end:
            continue
        if f.address < address or f.address + f.size > end:
            return None
        if name not in missing:
            names.append(name)
    return tuple(names)


# The Present registers a servo's state sets (its _refresh), in order of address: one write.
_PRESENT_NAMES = ("Realtime Tick", "Moving", "Moving Status", "Present PWM", "Present Current", "Present Velocity",
                  "Present Position", "Velocity Trajectory", "Position Trajectory", "Present Input Voltage",
                  "Present Temperature")
_PRESENT_START, _PRESENT = _block_layout(_PRESENT_NAMES)


def _counts_per_s(velocity_units: float) -> float:
    return velocity_units * ct.RPM_PER_VELOCITY_UNIT / 60.0 * ct.COUNTS_PER_REVOLUTION


_COUNTS_PER_S_PER_UNIT = _counts_per_s(1.0)


def _counts_per_s2(acceleration_units: float) -> float:
    return acceleration_units * ct.RPM2_PER_ACCELERATION_UNIT / 3600.0 * ct.COUNTS_PER_REVOLUTION


class SimulatedServo:
    """One X-series servo. `servo[name]` reads and sets a register directly (no rules)."""

    def __init__(self, servo_id: int, model: str = "XM430-W350", *, position: float = ct.CENTER_COUNT,
                 firmware: int = 46, seed: int | None = None, **registers):
        self.model = ct.MODELS[model]
        self.firmware = firmware
        self.table = bytearray(ct.TABLE_SIZE)
        self.position = float(position)  # counts, in the frame of Present Position
        self.velocity = 0.0  # counts/s
        self.acceleration = 0.0  # counts/s^2 over the last step
        self.temperature = 32.0  # deg C; over Temperature Limit sets the overheating bit
        self.input_voltage = 24.0 if self.model.name.startswith("XH") else 12.0  # V
        # Faults on demand: the next N replies dropped or corrupted, or each with a probability.
        self.drop_replies = 0
        self.corrupt_replies = 0
        self.drop_probability = 0.0
        self.corrupt_probability = 0.0
        self.silent = False  # hears nothing and never answers, as a servo without power
        self.replies_dropped = 0
        self.replies_corrupted = 0
        self._random = random.Random(seed if seed is not None else servo_id)
        self._time = None  # the time the state was last brought up to
        self._last_instruction = 0.0
        self._target = float(position)
        self._vmax = 0.0
        self._amax = math.inf
        self._registered = None  # (address, data) of a REG_WRITE
        self._load_defaults(keep=())
        self["ID"] = servo_id
        self["Goal Position"] = round(position)
        for name, value in registers.items():
            self[name.replace("_", " ")] = value
        self._target = float(self["Goal Position"])
        self._plan()
        self._refresh()

    # Registers, without the servo's rules.

    def __getitem__(self, name: str) -> int:
        unpack, address = _reader(name)
        return unpack(self.table, address)[0]

    def __setitem__(self, name: str, value: int) -> None:
        address, size, signed = _register(name)
        self.table[address : address + size] = int(value).to_bytes(size, "little", signed=signed)

    def seed(self, n: int) -> None:
        """Seed the random drops and corruptions of this servo's replies."""
        self._random.seed(n)

    @property
    def id(self) -> int:
        return self.table[ct.CONTROL_TABLE["ID"].address]

    @property
    def torque(self) -> bool:
        return bool(self["Torque Enable"])

    @property
    def watchdog_tripped(self) -> bool:
        return self["Bus Watchdog"] == -1

    def __repr__(self) -> str:
        return f"SimulatedServo(id={self.id}, {self.model.name}, position={self.position:.1f})"

    def _load_defaults(self, keep) -> None:
        kept = {name: self[name] for name in keep}
        self.table[:] = bytes(ct.TABLE_SIZE)
        for name, value in self.model.defaults().items():
            self[name] = value
        self["Firmware Version"] = self.firmware
        for name, value in kept.items():
            self[name] = value

    # The host's instructions.

    def error_byte(self, error: int = 0) -> int:
        """error with the alert bit when a hardware error is present."""
        return error | (p.ALERT_BIT if self["Hardware Error Status"] else 0)

    def heard(self, now: float) -> None:
        """An instruction packet for this servo arrived (feeds the Bus Watchdog)."""
        self._last_instruction = now

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """(error number, data) of a READ."""
        if length <= 0:
            return p.ERROR_DATA_LENGTH, b""
        if address + length > ct.TABLE_SIZE:
            return p.ERROR_ACCESS, b""
        return 0, bytes(self.table[address : address + length])

    def write(self, address: int, data: bytes) -> int:
        """Apply a WRITE as a real servo would; the error number (0: done)."""
        error, values = self._check_write(address, bytes(data))
        if error:
            return error
        for name, value in values.items():
            self._apply(name, value)
        return 0

    def reg_write(self, address: int, data: bytes) -> int:
        error, _ = self._check_write(address, bytes(data))
        if not error:
            self._registered = (address, bytes(data))
            self["Registered Instruction"] = 1
        return error

    def action(self) -> int:
        if self._registered is None:
            return p.ERROR_INSTRUCTION
        address, data = self._registered
        self._registered = None
        self["Registered Instruction"] = 0
        return self.write(address, data)

    def _covered(self, address: int, end: int):
        """The registers a write from address to end touches; None when one is cut."""
        return _covered_registers(self.model.missing, address, end)

    def _check_write(self, address: int, data: bytes) -> tuple[int, dict]:
        end = address + len(data)
        if not data:
            return p.ERROR_DATA_LENGTH, {}
        if end > ct.TABLE_SIZE:
            return p.ERROR_ACCESS, {}
        names = self._covered(address, end)
        if names is None:
            return p.ERROR_DATA_LENGTH, {}
        if not names:
            return p.ERROR_ACCESS, {}
        values = {}
        for name in names:
            f = ct.CONTROL_TABLE[name]
            if f.access != "RW" or (f.area == "EEPROM" and self.torque):
                return p.ERROR_ACCESS, {}
            values[name] = ct.decode(name, data[f.address - address : f.address - address + f.size])
        for name, value in values.items():
            error = self._check_value(name, value, values)
            if error:
                return error, {}
        return 0, values

    def _check_value(self, name: str, value: int, values: dict) -> int:
        if name in _GOALS and self.watchdog_tripped:
            return p.ERROR_DATA_RANGE
        if name == "Bus Watchdog" and self.watchdog_tripped and value != 0:
            return p.ERROR_DATA_RANGE  # the e-Manual's way out of a trip is writing 0; we assume nothing else clears it
        low_high = _RANGES.get(name)
        if low_high and not low_high[0] <= value <= low_high[1]:
            return p.ERROR_DATA_RANGE
        mode = values.get("Operating Mode", self["Operating Mode"])
        if name == "Operating Mode" and value not in self.model.operating_modes:
            return p.ERROR_DATA_RANGE
        if name == "Drive Mode" and value & ~(ct.DRIVE_MODE_REVERSE | ct.DRIVE_MODE_TIME_BASED | ct.DRIVE_MODE_TORQUE_ON_BY_GOAL):
            return p.ERROR_DATA_RANGE
        if name == "Current Limit" and not 0 <= value <= self.model.defaults()["Current Limit"]:
            return p.ERROR_DATA_RANGE
        if name == "Goal Position":
            if mode == ct.MODE_POSITION:
                if not self["Min Position Limit"] <= value <= self["Max Position Limit"]:
                    return p.ERROR_DATA_LIMIT
            elif abs(value) > _POSITION_RANGE:
                return p.ERROR_DATA_RANGE
        limits = {"Goal Current": "Current Limit", "Goal Velocity": "Velocity Limit", "Goal PWM": "PWM Limit"}
        if name in limits and abs(value) > self[limits[name]]:
            return p.ERROR_DATA_LIMIT
        return 0

    def _apply(self, name: str, value: int) -> None:
        if name == "Torque Enable":
            self._set_torque(bool(value))
            return
        if name == "Homing Offset":
            shift = value - self["Homing Offset"]
            self.position += shift
            self._target += shift
        self[name] = value
        if name == "Operating Mode":
            # Changing the mode resets the profile to 0 (no profile: full speed).
            self["Profile Velocity"] = 0
            self["Profile Acceleration"] = 0
        elif name == "Goal Position":
            self._target = float(value)
            self._plan()
        elif name in ("Profile Velocity", "Profile Acceleration") and not self._time_based():
            self._plan()
        if name in _GOALS and self["Drive Mode"] & ct.DRIVE_MODE_TORQUE_ON_BY_GOAL:
            self._set_torque(True)

    def _set_torque(self, on: bool) -> None:
        if on and self["Hardware Error Status"] & self["Shutdown"]:
            return  # after a shutdown only a REBOOT lets torque back on
        if on and not self.torque:
            # The servo then moves toward Goal Position, wherever it is: a host must
            # write goal := present before torque on, as on a real arm.
            self._target = float(self["Goal Position"])
            self._plan()
        if not on:
            self.velocity = 0.0
        self["Torque Enable"] = int(on)

    def _time_based(self) -> bool:
        return bool(self["Drive Mode"] & ct.DRIVE_MODE_TIME_BASED)

    def _plan(self) -> None:
        """The speed and acceleration limits of the move to the current target."""
        top = _counts_per_s(self.model.no_load_rpm / ct.RPM_PER_VELOCITY_UNIT)
        pv, pa = self["Profile Velocity"], self["Profile Acceleration"]
        if self._time_based():
            if pv == 0:
                self._vmax, self._amax = top, math.inf
                return
            total = pv / 1000.0
            ramp = min(pa, pv / 2) / 1000.0
            distance = abs(self._target - self.position)
            self._vmax = min(top, distance / (total - ramp)) if distance else top
            self._amax = self._vmax / ramp if ramp else math.inf
            return
        # Profile Velocity 0 means no profile: as fast as the motor goes.
        self._vmax = min(top, _counts_per_s(min(pv, self["Velocity Limit"]))) if pv else top
        self._amax = _counts_per_s2(pa) if pa else math.inf

    def clear_multi_turn(self) -> int:
        """The CLEAR instruction: Present Position back within one turn; the error number."""
        if self["Moving"]:
            return p.ERROR_RESULT_FAIL
        self.position = float(round(self.position) % ct.COUNTS_PER_REVOLUTION)
        self._target = self.position
        self._refresh()
        return 0

    def inject_hardware_error(self, bits: int) -> None:
        """Set Hardware Error Status bits; those in the Shutdown mask turn torque off."""
        self["Hardware Error Status"] = self["Hardware Error Status"] | bits
        if bits & self["Shutdown"]:
            self.velocity = 0.0
            self["Torque Enable"] = 0

    def reboot(self) -> None:
        """As after power-on: RAM to defaults, EEPROM kept, errors cleared, torque off."""
        eeprom = [name for name, f in ct.CONTROL_TABLE.items() if f.area == "EEPROM" and self.model.has(name)]
        self._load_defaults(keep=eeprom)
        self.velocity = 0.0
        self._registered = None
        self["Goal Position"] = round(self.position)
        self._target = float(self["Goal Position"])
        self._refresh()

    def factory_reset(self, option: int) -> None:
        keep = {0x01: ("ID",), 0x02: ("ID", "Baud Rate")}.get(option, ())
        self._load_defaults(keep=keep)
        self.velocity = 0.0
        self["Goal Position"] = round(self.position)
        self._target = float(self["Goal Position"])
        self._refresh()

    # Time.

    def update(self, now: float) -> None:
        """Bring the motion and the Present registers up to time now."""
        if self._time is None:
            self._time = now
            self._last_instruction = now
        if now > self._time:
            self._check_limits()
            deadline = self._watchdog_deadline()
            if deadline is not None and deadline <= now:
                self._move(max(deadline - self._time, 0.0))
                self._trip_watchdog()
            self._move(now - self._time if deadline is None or deadline > now else 0.0)
            self._time = now
        self._refresh()

    def _check_limits(self) -> None:
        if self.temperature > self["Temperature Limit"]:
            self.inject_hardware_error(ct.OVERHEATING_ERROR)
        volts = self.input_voltage / ct.VOLTAGE_UNIT_V
        if not self["Min Voltage Limit"] <= volts <= self["Max Voltage Limit"]:
            self.inject_hardware_error(ct.INPUT_VOLTAGE_ERROR)

    def _watchdog_deadline(self):
        value = self["Bus Watchdog"]
        if self.torque and value > 0:
            return self._last_instruction + value * ct.BUS_WATCHDOG_UNIT_S
        return None

    def _trip_watchdog(self) -> None:
        # It stops at once (Profile Velocity and Acceleration applied as 0) and its
        # goal registers turn read-only until Bus Watchdog is written 0.
        self["Bus Watchdog"] = -1
        self.velocity = 0.0
        self._target = self.position

    def _move(self, seconds: float) -> None:
        self.acceleration = 0.0
        if not self.torque or seconds <= 0:
            return
        mode = self["Operating Mode"]
        while seconds > 1e-12:
            dt = min(_DT, seconds)
            if mode == ct.MODE_VELOCITY:
                self._step_velocity(dt)
            elif mode in (ct.MODE_POSITION, ct.MODE_EXTENDED_POSITION, ct.MODE_CURRENT_POSITION):
                if self.position == self._target and self.velocity == 0.0:
                    return
                self._step_position(dt)
            else:  # current and PWM control: no load model, so no motion
                self.velocity = 0.0
                return
            seconds -= dt

    def _step_velocity(self, dt: float) -> None:
        wanted = 0.0 if self.watchdog_tripped else _counts_per_s(self["Goal Velocity"])
        self._accelerate_to(wanted, dt)
        self.position += self.velocity * dt

    def _step_position(self, dt: float) -> None:
        error = self._target - self.position
        # The fastest speed from which the servo can still stop at the target.
        reach = math.sqrt(2.0 * self._amax * abs(error)) if math.isfinite(self._amax) else math.inf
        wanted = math.copysign(min(self._vmax, reach, abs(error) / dt), error)
        self._accelerate_to(wanted, dt)
        self.position += self.velocity * dt
        if abs(self._target - self.position) < 1e-6 or (error > 0) != (self._target - self.position > 0):
            self.position = self._target  # arrived (or would overshoot): stop there
            if not math.isfinite(self._amax) or abs(self.velocity) <= self._amax * dt:
                self.velocity = 0.0

    def _accelerate_to(self, wanted: float, dt: float) -> None:
        change = wanted - self.velocity
        if math.isfinite(self._amax) and abs(change) > self._amax * dt:
            change = math.copysign(self._amax * dt, change)
        self.velocity += change
        self.acceleration = change / dt

    def _refresh(self) -> None:
        """The Present registers from the state."""
        units = self.velocity / _COUNTS_PER_S_PER_UNIT
        torque = self.torque
        target = self._target
        top = _counts_per_s(self.model.no_load_rpm / ct.RPM_PER_VELOCITY_UNIT)
        moving = torque and (abs(units) > self["Moving Threshold"] or self.position != target)
        in_position = torque and abs(target - self.position) < 1.0
        status = (ct.MOVING_STATUS_IN_POSITION if in_position else 0) | (ct.MOVING_STATUS_PROFILE_ONGOING if moving else 0)
        _PRESENT.pack_into(
            self.table, _PRESENT_START,
            int((self._time or 0.0) * 1000) % 32768,  # Realtime Tick
            int(moving),
            status,
            round(max(-1.0, min(1.0, self.velocity / top)) * self["PWM Limit"]),  # Present PWM
            self._current(torque),
            round(units),  # Present Velocity
            round(self.position),
            round(units),  # Velocity Trajectory
            round(target),  # Position Trajectory
            round(self.input_voltage / ct.VOLTAGE_UNIT_V),
            round(self.temperature),
        )

    def _current(self, torque: bool) -> int:
        """A plausible current (units): some holding current, plus what accelerating takes."""
        if not torque:
            return 0
        direction = math.copysign(1.0, self.velocity) if self.velocity else 0.0
        units = 5.0 * direction + 0.002 * self.acceleration
        cap = self["Current Limit"] if self.model.has("Current Limit") else 1000
        if self["Operating Mode"] == ct.MODE_CURRENT_POSITION and self.model.has("Goal Current"):
            cap = min(cap, abs(self["Goal Current"]))
        return round(max(-cap, min(cap, units)))

    # Replies on the wire.

    def reply(self, packet: p.Packet) -> bytes | None:
        """The bytes of a status packet as they reach the host, or None when it is lost."""
        if self.drop_replies > 0 or (self.drop_probability and self._random.random() < self.drop_probability):
            self.drop_replies = max(0, self.drop_replies - 1)
            self.replies_dropped += 1
            return None
        data = packet.encode()
        if self.corrupt_replies > 0 or (self.corrupt_probability and self._random.random() < self.corrupt_probability):
            self.corrupt_replies = max(0, self.corrupt_replies - 1)
            self.replies_corrupted += 1
            data = data[:-1] + bytes((data[-1] ^ 0x5A,))
        return data


# --- The bus --------------------------------------------------------------------


@dataclass(frozen=True)
class ArmServo:
    id: int
    model: str
    min_position: int
    max_position: int


@dataclass(frozen=True)
class Arm:
    name: str
    baudrate: int
    servos: tuple
    return_delay: int = 0  # Return Delay Time register (2 us units)


ARMS = {
    "crane_x7": Arm(
        "crane_x7",
        3_000_000,
        (
            ArmServo(2, "XM430-W350", 262, 3834),
            ArmServo(3, "XM540-W270", 1024, 3072),
            ArmServo(4, "XM430-W350", 262, 3834),
            ArmServo(5, "XM430-W350", 228, 2048),
            ArmServo(6, "XM430-W350", 262, 3834),
            ArmServo(7, "XM430-W350", 1024, 3072),
            ArmServo(8, "XM430-W350", 148, 3948),
            ArmServo(9, "XM430-W350", 1991, 3072),  # the gripper
        ),
    ),
}


class ServoBus:
    """Simulated servos on one half-duplex line: bytes from the host in, replies out."""

    def __init__(self, servos=(), clock=None, *, baudrate: int | None = None, wire_timing: bool = False):
        self.clock = clock if clock is not None else SimClock()
        self.baudrate = baudrate  # the host's; servos set to another one hear nothing. None: any
        self.wire_timing = wire_timing  # a SimClock advances by the time bytes take on the wire
        self.lock = threading.RLock()
        self.servos: dict[int, SimulatedServo] = {}
        self.reader = p.PacketReader()
        self.received = bytearray()  # every byte the host sent
        self.sent = bytearray()  # every byte the servos answered
        self.instructions: list[p.Packet] = []  # every packet the host sent, parsed
        self.wire_seconds = 0.0  # time of all bytes on the wire at the baud rate
        self.delay_seconds = 0.0  # time of the servos' return delays
        self.ports_closed = 0  # ports on this bus (dxlsim://) that were closed
        for servo in servos:
            self.add(servo)

    def port_closed(self) -> None:
        """A port on this bus (dxlsim://) was closed."""
        self.ports_closed += 1

    def add(self, servo: SimulatedServo) -> SimulatedServo:
        with self.lock:
            self.servos[servo.id] = servo
            servo.update(self.clock.now())
            return servo

    def remove(self, servo_id: int) -> SimulatedServo:
        with self.lock:
            return self.servos.pop(servo_id)

    def __getitem__(self, servo_id: int) -> SimulatedServo:
        return self.servos[servo_id]

    def clear_log(self) -> None:
        with self.lock:
            self.received.clear()
            self.sent.clear()
            self.instructions.clear()

    def update(self) -> None:
        """Bring every servo up to the clock's time."""
        with self.lock:
            now = self.clock.now()
            for servo in self.servos.values():
                servo.update(now)

    def advance(self, seconds: float) -> None:
        """Let simulated time pass (a SimClock only)."""
        with self.lock:
            if not isinstance(self.clock, SimClock):
                raise TypeError("only a bus on a SimClock can be advanced; the wall clock runs by itself")
            self.clock.advance(seconds)
            self.update()

    def receive(self, data: bytes) -> bytes:
        """Bytes from the host; the bytes the servos answer."""
        with self.lock:
            self.received += data
            self._pass(p.wire_time(len(data), self.baudrate) if self.baudrate else 0.0)
            self.reader.feed(bytes(data))
            out = bytearray()
            for packet in self.reader.packets():
                if packet.is_status:
                    continue  # a status packet on the line (an echo) is for the host
                self.instructions.append(packet)
                out += self.handle(packet)
            self.sent += out
            return bytes(out)

    def handle(self, packet: p.Packet) -> bytes:
        """The servos' answer to one instruction packet."""
        self.update()
        replies = bytearray()
        handler = _HANDLERS.get(packet.instruction, ServoBus._unknown)
        for servo, status in handler(self, packet):
            replies += self._answer(servo, status)
        return bytes(replies)

    # What the servos do, instruction by instruction. Each yields (servo, status packet).

    def _listening(self) -> dict[int, SimulatedServo]:
        rate = self.baudrate
        return {
            i: s
            for i, s in sorted(self.servos.items())
            if not s.silent and (rate is None or ct.BAUD_RATES.get(s["Baud Rate"]) == rate)
        }

    def _targets(self, packet: p.Packet) -> list[SimulatedServo]:
        servos = self._listening()
        if packet.id == p.BROADCAST_ID:
            targets = list(servos.values())
        else:
            targets = [servos[packet.id]] if packet.id in servos else []
        now = self.clock.now()
        for servo in targets:
            servo.heard(now)
        return targets

    def _heard(self, ids) -> list[SimulatedServo]:
        servos = self._listening()
        now = self.clock.now()
        targets = [servos[i] for i in ids if i in servos]
        for servo in targets:
            servo.heard(now)
        return targets

    @staticmethod
    def _status(servo: SimulatedServo, error: int = 0, params: bytes = b"", servo_id: int | None = None) -> p.Packet:
        return p.status(servo.id if servo_id is None else servo_id, servo.error_byte(error), params)

    def _ping(self, packet):
        for servo in self._targets(packet):
            params = p.u16(servo["Model Number"]) + p.u8(servo["Firmware Version"])
            yield servo, self._status(servo, 0, params)

    def _read(self, packet):
        if packet.id == p.BROADCAST_ID:
            return
        for servo in self._targets(packet):
            if len(packet.params) != 4:
                yield self._reply_if(servo, ct.STATUS_RETURN_READ, p.ERROR_DATA_LENGTH)
                continue
            error, data = servo.read(p.unpack_u16(packet.params, 0), p.unpack_u16(packet.params, 2))
            yield self._reply_if(servo, ct.STATUS_RETURN_READ, error, data)

    def _write(self, packet, register: bool = False):
        for servo in self._targets(packet):
            if len(packet.params) < 3:
                error = p.ERROR_DATA_LENGTH
            elif register:
                error = servo.reg_write(p.unpack_u16(packet.params, 0), packet.params[2:])
            else:
                error = servo.write(p.unpack_u16(packet.params, 0), packet.params[2:])
            self._rekey(servo)
            if packet.id != p.BROADCAST_ID:
                # A servo given a new ID still answers from the ID it was asked by.
                yield self._reply_if(servo, ct.STATUS_RETURN_ALL, error, servo_id=packet.id)

    def _reg_write(self, packet):
        return self._write(packet, register=True)

    def _action(self, packet):
        for servo in self._targets(packet):
            error = servo.action()
            self._rekey(servo)
            if packet.id != p.BROADCAST_ID:
                yield self._reply_if(servo, ct.STATUS_RETURN_ALL, error)

    def _reboot(self, packet):
        for servo in self._targets(packet):
            if packet.id != p.BROADCAST_ID:
                yield self._reply_if(servo, ct.STATUS_RETURN_ALL)
            servo.reboot()  # after its reply, as a real one

    def _factory_reset(self, packet):
        option = packet.params[0] if packet.params else 0xFF
        if packet.id == p.BROADCAST_ID and option == 0xFF:
            return  # refused by firmware 42 and later
        for servo in self._targets(packet):
            if packet.id != p.BROADCAST_ID:
                yield self._reply_if(servo, ct.STATUS_RETURN_ALL)
            servo.factory_reset(option)
            self._rekey(servo)

    def _clear(self, packet):
        for servo in self._targets(packet):
            error = servo.clear_multi_turn() if packet.params[:1] == b"\x01" else 0
            if packet.id != p.BROADCAST_ID:
                yield self._reply_if(servo, ct.STATUS_RETURN_ALL, error)

    def _sync_read(self, packet):
        try:
            address, length, ids = p.parse_sync_read(packet)
        except p.ProtocolError:
            return
        for servo in self._heard(ids):
            error, data = servo.read(address, length)
            yield self._reply_if(servo, ct.STATUS_RETURN_READ, error, data)

    def _sync_write(self, packet):
        try:
            address, _, blocks = p.parse_sync_write(packet)
        except p.ProtocolError:
            return
        for servo in self._heard(blocks):
            servo.write(address, blocks[servo.id])
            self._rekey(servo)
        yield from ()  # no replies

    def _bulk_read(self, packet):
        try:
            requests = p.parse_bulk_read(packet)
        except p.ProtocolError:
            return
        where = {servo_id: (address, length) for servo_id, address, length in requests}
        for servo in self._heard(servo_id for servo_id, _, _ in requests):
            error, data = servo.read(*where[servo.id])
            yield self._reply_if(servo, ct.STATUS_RETURN_READ, error, data)

    def _bulk_write(self, packet):
        try:
            writes = p.parse_bulk_write(packet)
        except p.ProtocolError:
            return
        what = {servo_id: (address, data) for servo_id, address, data in writes}
        for servo in self._heard(what):
            servo.write(*what[servo.id])
            self._rekey(servo)
        yield from ()  # no replies

    def _unknown(self, packet):
        if packet.id == p.BROADCAST_ID:
            return
        for servo in self._targets(packet):
            yield self._reply_if(servo, ct.STATUS_RETURN_ALL, p.ERROR_INSTRUCTION)

    def _reply_if(self, servo, level: int, error: int = 0, params: bytes = b"", servo_id: int | None = None):
        """(servo, status) when its Status Return Level answers this kind of instruction."""
        if servo["Status Return Level"] < level:
            return servo, None
        return servo, self._status(servo, error, params, servo_id)

    def _rekey(self, servo: SimulatedServo) -> None:
        # A WRITE of ID (or a factory reset) moves the servo to its new ID.
        for old, s in list(self.servos.items()):
            if s is servo and old != servo.id:
                del self.servos[old]
                self.servos[servo.id] = servo

    def _answer(self, servo: SimulatedServo, status: p.Packet | None) -> bytes:
        if status is None:
            return b""
        self._pass(servo["Return Delay Time"] * ct.RETURN_DELAY_UNIT_S, delay=True)
        servo.update(self.clock.now())
        data = servo.reply(status)
        if data is None:
            return b""
        self._pass(p.wire_time(len(data), self.baudrate) if self.baudrate else 0.0)
        return data

    def _pass(self, seconds: float, delay: bool = False) -> None:
        """Account for seconds of line time, and let them pass on a SimClock with wire timing."""
        if delay:
            self.delay_seconds += seconds
        else:
            self.wire_seconds += seconds
        if self.wire_timing and seconds and isinstance(self.clock, SimClock):
            self.clock.advance(seconds)


_HANDLERS = {
    p.PING: ServoBus._ping,
    p.READ: ServoBus._read,
    p.WRITE: ServoBus._write,
    p.REG_WRITE: ServoBus._reg_write,
    p.ACTION: ServoBus._action,
    p.REBOOT: ServoBus._reboot,
    p.FACTORY_RESET: ServoBus._factory_reset,
    p.CLEAR: ServoBus._clear,
    p.SYNC_READ: ServoBus._sync_read,
    p.SYNC_WRITE: ServoBus._sync_write,
    p.BULK_READ: ServoBus._bulk_read,
    p.BULK_WRITE: ServoBus._bulk_write,
}


def arm_bus(name: str = "crane_x7", clock=None, **options) -> ServoBus:
    """A bus with the servos of the arm called name (see ARMS), at rest at their centres."""
    try:
        arm = ARMS[name]
    except KeyError:
        raise KeyError(f"no simulated arm named {name!r} (the arms are {', '.join(ARMS)})") from None
    options.setdefault("baudrate", arm.baudrate)
    bus = ServoBus(clock=clock, **options)
    for s in arm.servos:
        bus.add(
            SimulatedServo(
                s.id,
                s.model,
                position=ct.CENTER_COUNT,
                **{
                    "Baud Rate": ct.baud_code(arm.baudrate),
                    "Return Delay Time": arm.return_delay,
                    "Min Position Limit": s.min_position,
                    "Max Position Limit": s.max_position,
                },
            )
        )
    return bus


def crane_x7_bus(clock=None, **options) -> ServoBus:
    """The CRANE-X7's servos: IDs 2-8 (XM540-W270 on 3), the gripper on 9, at 3 Mbps."""
    return arm_bus("crane_x7", clock, **options)


# Buses a `dxlsim://NAME` URL opens instead of making a new arm (see protocol_dxlsim).
_REGISTERED: dict[str, _BusLink] = {}


def register_bus(name: str, bus: ServoBus) -> None:
    """Let `dxlsim://name` open this bus (a test's, with faults set up) rather than a new one,
    in this process and in the processes it forks afterwards (the control loop's)."""
    unregister_bus(name)
    _REGISTERED[name.lower()] = _BusLink(bus)


def unregister_bus(name: str) -> None:
    link = _REGISTERED.pop(name.lower(), None)
    if link is not None:
        link.close()


def _close_served_ends_after_fork() -> None:
    """In a forked process only the far ends of the links are of use; an inherited serving end
    would keep a link open there after the process that serves it is gone."""
    for link in _REGISTERED.values():
        link.close_serving_end()


os.register_at_fork(after_in_child=_close_served_ends_after_fork)


def registered_bus(name: str):
    """The bus registered as name: the ServoBus itself in the process that registered it; in a
    process forked from it, a stand-in whose `receive` is answered by that ServoBus. None when
    nothing is registered."""
    link = _REGISTERED.get(name.lower())
    if link is None:
        return None
    return link.bus if os.getpid() == link.owner else link.remote()


class _BusLink:
    """A registered bus and a socket pair to it, made before any fork: a process forked later
    (the control loop's) sends each write over it and blocks for the answer, so the bus it
    drives is the one the test set up and looks at, and a write is still answered at once as
    far as the port's reader can tell. One forked process at a time may use it."""

    def __init__(self, bus: ServoBus):
        import socket

        self.bus = bus
        self.owner = os.getpid()
        self._ours, self._theirs = socket.socketpair()
        self._thread = threading.Thread(target=self._serve, name="dxlsim link", daemon=True)
        self._thread.start()

    def remote(self) -> _RemoteBus:
        return _RemoteBus(self._theirs, self.bus)

    def close(self) -> None:
        for end in (self._theirs, self._ours):
            try:
                end.close()
            except OSError:
                pass

    def close_serving_end(self) -> None:
        if os.getpid() != self.owner:
            try:
                self._ours.close()
            except OSError:
                pass

    def _serve(self) -> None:
        while True:
            try:
                frame = _read_frame(self._ours)
            except OSError:
                return
            if frame is None:
                return
            try:
                answer = b"+" + self._answer(frame[:1], frame[1:])
            except Exception as e:  # noqa: BLE001 - the far end sees it as the port failing
                answer = b"!" + str(e).encode()
            try:
                _write_frame(self._ours, answer)
            except OSError:
                return

    def _answer(self, kind: bytes, payload: bytes) -> bytes:
        if kind == b"B":
            self.bus.baudrate = int(payload) if payload else None
        elif kind == b"C":
            self.bus.port_closed()
        else:
            return self.bus.receive(payload)
        return b""


class _RemoteBus:
    """A registered bus as a forked process sees it: writes go to the bus in the process that
    registered it. `servos` and `clock` are that process's at the fork (for the URL's options)."""

    def __init__(self, end, bus: ServoBus):
        self._end = end
        self.servos = bus.servos
        self.clock = bus.clock
        self._baudrate = bus.baudrate

    def receive(self, data: bytes) -> bytes:
        return self._exchange(b"R" + bytes(data))

    @property
    def baudrate(self):
        return self._baudrate

    @baudrate.setter
    def baudrate(self, value) -> None:
        self._baudrate = value
        self._exchange(b"B" + (str(value).encode() if value else b""))

    def port_closed(self) -> None:
        self._exchange(b"C")

    def _exchange(self, frame: bytes) -> bytes:
        _write_frame(self._end, frame)
        answer = _read_frame(self._end)
        if answer is None:
            raise OSError(errno.EPIPE, "the simulated bus's process has gone")
        if answer[:1] == b"!":
            raise OSError(errno.EIO, answer[1:].decode(errors="replace"))
        return answer[1:]


def _write_frame(sock, data: bytes) -> None:
    sock.sendall(len(data).to_bytes(4, "little") + data)


def _read_frame(sock) -> bytes | None:
    header = _read_exactly(sock, 4)
    if header is None:
        return None
    return _read_exactly(sock, int.from_bytes(header, "little")) or b""


def _read_exactly(sock, n: int) -> bytes | None:
    data = bytearray()
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            return None
        data += chunk
    return bytes(data)


# --- On a pseudo-terminal ---------------------------------------------------------


def _termios_speeds() -> dict[int, int]:
    import termios

    speeds = {}
    for rate in (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000):
        constant = getattr(termios, f"B{rate}", None)
        if constant is not None:
            speeds[constant] = rate
    return speeds


class PtyServoBus:
    """A ServoBus served on a pseudo-terminal by a thread: `open()` gives the path to open."""

    def __init__(self, bus: ServoBus, *, follow_baud: bool = True, poll: float = 0.02):
        self.bus = bus
        self.follow_baud = follow_baud  # the bus takes the baud rate the client set on the tty
        self.poll = poll
        self.path: str | None = None
        self.error: BaseException | None = None  # what stopped the thread, if anything did
        self._master = self._slave = None
        self._thread = None
        self._stop = threading.Event()
        self._speeds = _termios_speeds()

    def open(self) -> str:
        """Start serving; the slave device path (e.g. /dev/pts/5)."""
        import pty  # Unix only, as are these pseudo-terminals
        import tty

        if self._thread is not None:
            raise RuntimeError("already open")
        self._master, self._slave = pty.openpty()
        # Raw on both sides: no echo, no line editing, no CR/LF translation of the bytes.
        tty.setraw(self._master)
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name=f"dxlsim {self.path}", daemon=True)
        self._thread.start()
        return self.path

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()

    def _baudrate(self) -> int | None:
        import termios

        try:
            speed = termios.tcgetattr(self._slave)[5]
        except termios.error:
            return None
        return self._speeds.get(speed)

    def _serve(self) -> None:
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select([self._master], [], [], self.poll)
                if not ready:
                    continue
                try:
                    data = os.read(self._master, 4096)
                except OSError as e:
                    if e.errno == errno.EIO:  # no client has the slave open
                        time.sleep(self.poll)
                        continue
                    raise
                if self.follow_baud:
                    self.bus.baudrate = self._baudrate()
                self._send(self.bus.receive(data))
        except BaseException as e:  # noqa: BLE001 - kept for the tests to see
            self.error = e

    def _send(self, data: bytes) -> None:
        while data:
            try:
                n = os.write(self._master, data)
            except OSError as e:
                if e.errno == errno.EIO:
                    return
                raise
            data = data[n:]


def main(argv=None) -> int:
    """`python -m mciscript.backends.dynamixel.servo_bus [ARM]`: serve an arm on a pty until ^C."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    name = args[0] if args else "crane_x7"
    bus = arm_bus(name, WallClock())
    with PtyServoBus(bus) as served:
        print(f"simulated {name} ({len(bus.servos)} servos, {ARMS[name].baudrate} bit/s) on {served.path}", flush=True)
        try:
            while True:
                time.sleep(0.2)
                bus.update()
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
