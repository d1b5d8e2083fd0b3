"""The pyserial URL handler `dxlsim://ARM`: a simulated servo bus in-process, no tty needed.

    import mciscript.backends.dynamixel          # registers this handler with pyserial
    port = serial.serial_for_url("dxlsim://crane_x7", baudrate=3_000_000, timeout=0.1)
    port.bus                                     # the ServoBus, for faults and assertions

ARM is an arm of `servo_bus.ARMS` (a new bus with its servos) or a name given to
`servo_bus.register_bus` (that bus). Each `write` is answered at once: the
replies are waiting to be read when it returns. Options, as a query string:

- `clock=wall` (default): the bus runs on the wall clock, as the serial backend
  does; a short read sleeps its timeout.
- `clock=sim`: the bus runs on a SimClock that advances by the wire
  time of every packet at the port's baud rate plus each servo's Return Delay
  Time, and by the timeout of a read that runs short (nothing else can answer,
  so the read returns at once); `port.bus.advance(seconds)` lets more time pass.
- `drop=P`, `corrupt=P`: every servo drops, or corrupts the CRC of, each reply
  with probability P (0..1); `seed=N` (a whole number) seeds them.

Servos answer only at the baud rate they are set to, as on a real line.
"""

from __future__ import annotations

import math
import time
import urllib.parse

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from mciscript.backends.dynamixel import servo_bus

# pyserial checks a baud rate against this list only for its own ports; any value works here.
BAUDRATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000)


class Serial(SerialBase):
    """A serial port whose other end is a simulated DYNAMIXEL bus."""

    BAUDRATES = BAUDRATES

    def __init__(self, *args, **kwargs):
        self.bus: servo_bus.ServoBus | None = None
        self._rx = bytearray()
        self._wall = False
        super().__init__(*args, **kwargs)

    def open(self):
        if self.is_open:
            raise SerialException("Port is already open.")
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        self.bus, self._wall = _bus_for_url(self._port)
        self._rx = bytearray()
        self.is_open = True
        self._reconfigure_port()

    def close(self):
        if self.is_open and self.bus is not None:
            self.bus.port_closed()
        self.is_open = False
        super().close()

    def _reconfigure_port(self):
        if self.bus is not None:
            self.bus.baudrate = self._baudrate

    @property
    def in_waiting(self):
        self._check_open()
        return len(self._rx)

    @property
    def out_waiting(self):
        self._check_open()
        return 0

    def read(self, size=1):
        self._check_open()
        if len(self._rx) < size and self._timeout:
            self._wait(self._timeout)
        data = bytes(self._rx[:size])
        del self._rx[:size]
        return data

    def _wait(self, seconds: float) -> None:
        # Nothing more can arrive until the next write: let the timeout pass.
        if self._wall:
            time.sleep(seconds)
        else:
            self.bus.advance(seconds)

    def write(self, data):
        self._check_open()
        data = bytes(data)
        self._rx += self.bus.receive(data)
        return len(data)

    def flush(self):
        pass  # nothing is ever waiting to go out

    def reset_input_buffer(self):
        self._check_open()
        self._rx.clear()

    def reset_output_buffer(self):
        self._check_open()

    def cancel_read(self):
        pass

    def cancel_write(self):
        pass

    def _check_open(self):
        if not self.is_open:
            raise PortNotOpenError()

    def _update_break_state(self):
        pass

    def _update_rts_state(self):
        pass

    def _update_dtr_state(self):
        pass

    @property
    def cts(self):
        return True

    @property
    def dsr(self):
        return True

    @property
    def ri(self):
        return False

    @property
    def cd(self):
        return True


def _bus_for_url(url: str):
    parts = urllib.parse.urlsplit(url)
    if parts.scheme.lower() != "dxlsim":
        raise SerialException(f"expected a URL dxlsim://ARM[?options], not {url!r}")
    name = (parts.netloc or parts.path.lstrip("/")).lower()
    try:
        options = {k: v[-1] for k, v in urllib.parse.parse_qs(parts.query, keep_blank_values=True, strict_parsing=bool(parts.query)).items()}
    except ValueError as e:
        raise SerialException(f"{url}: {e}") from None
    unknown = set(options) - {"clock", "drop", "corrupt", "seed"}
    if unknown:
        raise SerialException(f"{url}: unknown option {sorted(unknown)[0]!r} (the options are clock, drop, corrupt, seed)")
    clock = options.get("clock", "wall")
    if clock not in ("sim", "wall"):
        raise SerialException(f"{url}: clock must be sim or wall")
    drop, corrupt = _probability(url, options, "drop"), _probability(url, options, "corrupt")
    try:
        seed = int(options.get("seed", 0))
    except ValueError:
        raise SerialException(f"{url}: seed must be a whole number, got {options['seed'][:20]!r}") from None
    bus = servo_bus.registered_bus(name)
    wall = clock == "wall"
    if bus is None:
        if name not in servo_bus.ARMS:
            raise SerialException(
                f"{url}: no simulated arm {name!r} (the arms are {', '.join(servo_bus.ARMS)})"
            )
        bus = servo_bus.arm_bus(name, servo_bus.WallClock() if wall else servo_bus.SimClock())
        bus.wire_timing = not wall
    else:
        wall = not isinstance(bus.clock, servo_bus.SimClock)
    for servo in bus.servos.values():
        if "drop" in options:
            servo.drop_probability = drop
        if "corrupt" in options:
            servo.corrupt_probability = corrupt
        if "seed" in options:
            servo.seed(seed * 1000 + servo.id)
    return bus, wall


def _probability(url: str, options: dict[str, str], name: str) -> float:
    """The option called name as a probability 0..1 (0 when it is not given)."""
    text = options.get(name, "0")
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= 1.0:  # nan fails this too
        raise SerialException(f"{url}: {name} must be a probability 0..1, got {text[:20]!r}")
    return value
