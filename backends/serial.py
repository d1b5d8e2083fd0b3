"""The serial backend: a real DYNAMIXEL X-series arm (Protocol 2.0) on a pyserial port.

Each control cycle the controller's setpoint goes out as one SYNC_WRITE of Goal
Position to every servo (the gripper included), and one SYNC_READ of Present
Current, Velocity and Position brings the feedback back. Both go out in one
write, from frames laid out once, and the answers come in as one read of their
known size, checked as a block (`Bus.sync_read`); anything unusual in them
goes to the general reader, with its retries. Time is the wall clock's. The
port is any pyserial URL or device: `/dev/ttyUSB0`, `socket://host:port`,
`rfc2217://...`, or `dxlsim://crane_x7` (a simulated bus, for trying programs
and for the tests); a device's cycle goes to its file descriptor straight.

Safety, as docs/serial.md says: every servo of the profile is pinged and its
model checked before anything else; at servo on the present positions are
written as goals before torque on; the servos' Bus Watchdog stops them when the
host stops sending; a servo that does not answer (after retries), a hardware
error (the alert bit) or a lost port stops the arm with an alarm that names the
cause; at the end the arm holds (or, as the profile says, torque goes off).
"""

from __future__ import annotations

import os
import select
import time

from mciscript.backends.base import Backend, BackendError
from mciscript.backends.dynamixel import control_table as ct
from mciscript.backends.dynamixel import protocol as dxl
from mciscript.mcitypes import Alarm, AlarmType

ALARM_NO_ANSWER = 300
ALARM_HARDWARE = 301
ALARM_LINK = 302

# Present Current (126, 2 bytes), Present Velocity (128, 4) and Present Position (132, 4): one read.
FEEDBACK_ADDRESS = 126
FEEDBACK_LENGTH = 10
POSITION_OFFSET = 6  # Present Position's place in that block
GOAL = ct.field("Goal Position")
# How far past its range a joint may read at start-up (pushed by hand while limp, say) before the
# profile's zero or direction is taken to be wrong.
START_RANGE_MARGIN = 10.0  # degrees


class ServoTimeout(Exception):
    def __init__(self, ids: list[int]):
        super().__init__(f"no answer from servo {', '.join(map(str, ids))}")
        self.ids = ids


class ServoReplyError(Exception):
    """A servo answered, but refused the instruction (an error number) or sent too little data."""

    def __init__(self, servo_id: int, problem: str):
        super().__init__(f"servo {servo_id} {problem}")
        self.servo_id = servo_id
        self.problem = problem


class Bus:
    """Request and reply on a half-duplex DYNAMIXEL bus, with timeouts, retries and counts."""

    def __init__(self, port, timeout: float, retries: int):
        self.port = port
        self.timeout = timeout
        self.retries = retries
        self.reader = dxl.PacketReader()
        self.timeouts = 0
        self.retried = 0
        # A device on a POSIX system: the cycle's write and read go to its file descriptor straight
        # (pyserial's read and write cost more than the rest of a cycle's I/O); any other port
        # (a URL: socket://, dxlsim://...) through pyserial.
        self._fd = _posix_fd(port)
        if self._fd is not None:
            self._poll = select.poll()
            self._poll.register(self._fd, select.POLLIN)
            self._read_timeout = port.timeout

    @property
    def crc_errors(self) -> int:
        return self.reader.crc_errors

    def send(self, packet: dxl.Packet) -> None:
        self.send_frame(packet.encode())

    def send_frame(self, data: bytes) -> None:
        try:
            if self._fd is not None:
                try:
                    sent = os.write(self._fd, data)  # the descriptor does not block: it takes what fits
                except BlockingIOError:
                    sent = 0
                except OSError as e:
                    raise OSError(f"write failed: {e}") from None  # in pyserial's words
                if sent == len(data):
                    return
                data = data[sent:]
            self.port.write(data)  # waits for room, up to the port's write timeout
        except Exception as e:  # pyserial raises SerialException, OSError, or its own per URL handler
            raise BackendError(f"the serial line was lost: {e}") from None

    def _read_answers(self, size: int) -> bytes:
        """Up to size bytes: all of them, or what came before the port's read timeout."""
        try:
            if self._fd is None:
                return self.port.read(size)
            data = b""
            deadline = time.monotonic() + self._read_timeout
            while len(data) < size:
                left = deadline - time.monotonic()
                if left <= 0 or not self._poll.poll(left * 1000.0):
                    break
                try:
                    chunk = os.read(self._fd, size - len(data))
                except BlockingIOError:
                    continue
                except OSError as e:
                    raise OSError(f"read failed: {e}") from None
                if not chunk:  # readable, and nothing to read: as pyserial says it
                    raise OSError("device reports readiness to read but returned no data (device disconnected?)")
                data += chunk
            return data
        except Exception as e:
            raise BackendError(f"the serial line was lost: {e}") from None

    def _receive(self, ids: list[int], timeout: float, data: bytes = b"") -> dict[int, dxl.Packet]:
        """The status packets of these ids that arrive before the timeout (data: bytes of them
        read already)."""
        got: dict[int, dxl.Packet] = {}
        deadline = time.monotonic() + timeout
        while len(got) < len(ids):
            if not data:
                try:
                    data = self.port.read(max(1, self.port.in_waiting))
                except Exception as e:
                    raise BackendError(f"the serial line was lost: {e}") from None
            if data:
                self.reader.feed(data)
                data = b""
                for packet in self.reader.packets():
                    if packet.is_status and packet.id in ids:
                        got[packet.id] = packet
            elif time.monotonic() > deadline:
                break
        return got

    def request(self, packet: dxl.Packet, ids: list[int], sent: tuple[float, bytes] | None = None) -> dict[int, dxl.Packet]:
        """Send and collect one status packet per id; retried; ServoTimeout names the silent ones.
        sent: (when, bytes read since) when the packet went out already, for its first attempt."""
        answers: dict[int, dxl.Packet] = {}
        for attempt in range(self.retries + 1):
            if attempt:
                self.retried += 1
            if attempt or sent is None:
                self.reader.clear()
                self.send(packet)
                timeout, data = self.timeout, b""
            else:
                timeout, data = self.timeout - (time.monotonic() - sent[0]), sent[1]
            answers.update(self._receive([i for i in ids if i not in answers], timeout, data))
            if len(answers) == len(ids):
                return answers
        self.timeouts += 1
        raise ServoTimeout([i for i in ids if i not in answers])

    def sync_read(self, replies: dxl.SyncReadReplies, before: bytes = b"") -> list[tuple[int, bytes]]:
        """The SYNC_READ of replies: (error byte, data) of each servo, in order; `before`, packets
        that have no answer (the goals), go out in the same write, just ahead of it."""
        return self.sync_read_answers(replies, self.send_sync_read(replies, before))

    def send_sync_read(self, replies: dxl.SyncReadReplies, before: bytes = b"") -> float:
        """Send the SYNC_READ of replies (after `before`, in the same write) and return when it
        went out: its answers are to be taken with sync_read_answers before anything else is sent."""
        self.reader.clear()
        sent_at = time.monotonic()
        self.send_frame(before + replies.request_bytes)
        return sent_at

    def sync_read_answers(self, replies: dxl.SyncReadReplies, sent_at: float) -> list[tuple[int, bytes]]:
        """The answers to the SYNC_READ sent at sent_at: (error byte, data) of each servo, in order.
        The lean path of every cycle: one read of the answers' exact size (it returns when they
        are all in, or at the port's timeout) and one check of them. When the answers are anything
        but the expected, `request` takes over with the bytes read: the full parser, the timeout,
        the retries (of the SYNC_READ alone) and ServoTimeout, as for any request."""
        data = self._read_answers(replies.size)
        answers = replies.parse(data)
        if answers is not None:
            return answers
        packets = self.request(replies.request, replies.ids, sent=(sent_at, data))
        return [(packets[i].error, packets[i].params) for i in replies.ids]

    def write(self, servo_id: int, name: str, value: int) -> dxl.Packet:
        field = ct.field(name)
        reply = self.request(dxl.write(servo_id, field.address, ct.encode(name, value)), [servo_id])[servo_id]
        _check_accepted(servo_id, reply.error, f"{name} = {value}")
        return reply

    def read(self, servo_id: int, name: str) -> int:
        field = ct.field(name)
        reply = self.request(dxl.read(servo_id, field.address, field.size), [servo_id])[servo_id]
        _check_accepted(servo_id, reply.error, f"a read of {name}")
        _check_length(servo_id, reply.params, field.size)
        return ct.decode(name, reply.params)

    def sync_write(self, name: str, values: dict[int, int]) -> None:
        field = ct.field(name)
        self.send(dxl.sync_write(field.address, field.size, {i: ct.encode(name, v) for i, v in values.items()}))


class SerialBackend(Backend):
    name = "serial"
    # The feedback of a cycle is the answer to the SYNC_READ that went out with the cycle
    # before's goals, taken at the start of this one: the answers have a whole cycle to come,
    # so a slow bus (or a busy host) does not lengthen the cycle.
    feedback_lag = 2

    def __init__(self, profile, port: str | None):
        super().__init__(profile)
        settings = profile.serial
        if settings is None:
            raise BackendError(f"the {profile.name} profile has no [serial] table: it does not say how to drive real servos")
        if not port:
            raise BackendError("--backend serial needs --port (a device such as /dev/ttyUSB0, or a URL such as dxlsim://crane_x7)")
        self.settings = settings
        self.arm_ids = list(settings.ids)
        self.ids = self.arm_ids + ([settings.gripper_id] if settings.gripper_id is not None else [])
        self._alarms: list[Alarm] = []
        self._torque = False
        self._feedback_asked_at: float | None = None  # a SYNC_READ whose answers are still to be taken
        # The two packets of every cycle, laid out once (the goals of all servos, the feedback of all).
        self._feedback = dxl.SyncReadReplies(FEEDBACK_ADDRESS, FEEDBACK_LENGTH, self.ids)
        self._goal_frames = dxl.SyncWriteFrames(GOAL.address, GOAL.size, self.ids, signed=True)
        self.bus = Bus(_open_port(port, settings.baudrate), settings.timeout, settings.retries)
        try:
            self._start_up()
        except BaseException:
            self._close_port()
            raise

    # ---- start-up -------------------------------------------------------------------------

    def _start_up(self) -> None:
        """Check and configure the servos and read where the arm is; BackendError when it cannot."""
        self._check_servos()
        try:
            self._configure()
            self._joints, self._gripper = self._decode_feedback(self.bus.sync_read(self._feedback))
        except ServoTimeout as e:
            names = ", ".join(self._name(i) for i in e.ids)
            raise BackendError(f"{names} does not answer at start-up (after {self.settings.retries} retries): "
                               "check the wiring and the power") from None
        except ServoReplyError as e:
            raise BackendError(f"{self._name(e.servo_id)} {e.problem} at start-up: check the profile's [serial] table") from None
        self._check_joints_in_range(self._joints)
        self._goal_joints, self._goal_gripper = self._joints, self._gripper

    def _check_joints_in_range(self, joints: tuple[float, ...]) -> None:
        """A joint reading far outside its range means a wrong zero or direction in the profile:
        said before anything moves, rather than found at the first motion."""
        for n, (q, joint) in enumerate(zip(joints, self.profile.joints), start=1):
            if not joint.lower - START_RANGE_MARGIN <= q <= joint.upper + START_RANGE_MARGIN:
                raise BackendError(f"J{n} reads {q:.1f} degrees, outside its range {joint.lower:g}..{joint.upper:g}: "
                                   "check zero and direction in the profile's [serial] table")

    def _name(self, servo_id: int) -> str:
        if servo_id in self.arm_ids:
            return f"servo {servo_id} (J{self.arm_ids.index(servo_id) + 1})"
        return f"servo {servo_id} (the gripper)"

    def _check_servos(self) -> None:
        """Every servo of the profile answers a PING with the expected model, before anything else."""
        expected = dict(zip(self.arm_ids, self.settings.models))
        if self.settings.gripper_id is not None:
            expected[self.settings.gripper_id] = self.settings.gripper_model
        for servo_id, model in expected.items():
            try:
                reply = self.bus.request(dxl.ping(servo_id), [servo_id])[servo_id]
            except ServoTimeout:
                raise BackendError(f"{self._name(servo_id)} does not answer at {self.settings.baudrate} baud: "
                                   "check the wiring, the power and the id (mci scan lists the servos)") from None
            number = dxl.unpack_u16(reply.params, 0)
            if ct.model_name(number) != model:
                raise BackendError(f"{self._name(servo_id)} is a {ct.model_name(number)} (model {number}); "
                                   f"the {self.profile.name} profile expects a {model}")

    def _configure(self) -> None:
        """Settings written once, torque off: the gripper's operating mode and the Bus Watchdog."""
        bus = self.bus
        for servo_id in self.ids:
            if bus.read(servo_id, "Torque Enable"):
                self._torque = True
        if not self._torque:
            if self.settings.gripper_id is not None:
                mode = 5 if self.settings.gripper_mode == "current_position" else 3
                gripper = self.settings.gripper_id
                bus.write(gripper, "Operating Mode", mode)
                if mode == 5:
                    bus.write(gripper, "Goal Current", ct.ma_to_current(self.settings.gripper_current, self.settings.gripper_model))
        for servo_id in self.ids:
            # A watchdog that tripped when the last run ended (the arm held, the host went quiet) keeps the
            # goals read-only until it is written 0; then its time for this run.
            bus.write(servo_id, "Bus Watchdog", 0)
            bus.write(servo_id, "Bus Watchdog", ct.bus_watchdog_value(self.settings.watchdog))

    # ---- conversions ------------------------------------------------------------------------------

    def _to_counts(self, joints) -> dict[int, int]:
        s = self.settings
        return {i: ct.degrees_to_counts(q, z, d) for i, q, z, d in zip(self.arm_ids, joints, s.zero, s.direction)}

    def _gripper_counts(self, ratio: float) -> int:
        s = self.settings
        return round(s.gripper_closed + (s.gripper_open - s.gripper_closed) * ratio / 100.0)

    def _read_feedback(self) -> tuple[tuple[float, ...], float]:
        """The arm's position now (no SYNC_READ outstanding); the last one known when a servo
        does not answer (an alarm)."""
        return self._feedback_of(self.bus.send_sync_read(self._feedback))

    def _take_feedback(self) -> None:
        """Take the answers to the SYNC_READ sent last cycle, if one is outstanding: nothing else
        may go on the bus before them."""
        if self._feedback_asked_at is not None:
            asked_at, self._feedback_asked_at = self._feedback_asked_at, None
            self._joints, self._gripper = self._feedback_of(asked_at)

    def _feedback_of(self, asked_at: float) -> tuple[tuple[float, ...], float]:
        """The joints and gripper of the answers to the SYNC_READ sent at asked_at; the last
        ones known when a servo does not answer (an alarm)."""
        try:
            replies = self.bus.sync_read_answers(self._feedback, asked_at)
        except ServoTimeout as e:
            names = ", ".join(self._name(i) for i in e.ids)
            self._raise(ALARM_NO_ANSWER, f"{names} does not answer (after {self.settings.retries} retries)")
            return self._joints, self._gripper
        try:
            return self._decode_feedback(replies)
        except ServoReplyError as e:
            self._raise(ALARM_LINK, f"{self._name(e.servo_id)} {e.problem}")
            return self._joints, self._gripper

    def _decode_feedback(self, replies: list[tuple[int, bytes]]) -> tuple[tuple[float, ...], float]:
        """Joints and gripper of the feedback's (error byte, data) of each servo, in the order of ids."""
        alerts = []
        for servo_id, (error, data) in zip(self.ids, replies):
            if error & ~dxl.ALERT_BIT or len(data) < FEEDBACK_LENGTH:
                _check_accepted(servo_id, error, "the read of its position")
                _check_length(servo_id, data, FEEDBACK_LENGTH)
            if error:  # the alert bit alone
                alerts.append(servo_id)
        s = self.settings
        counts = [int.from_bytes(data[POSITION_OFFSET : POSITION_OFFSET + 4], "little", signed=True) for _, data in replies]
        joints = tuple(ct.counts_to_degrees(c, z, d) for c, z, d in zip(counts, s.zero, s.direction))
        gripper = 0.0
        if s.gripper_id is not None:
            span = s.gripper_open - s.gripper_closed
            gripper = 100.0 * (counts[-1] - s.gripper_closed) / span if span else 0.0
        for servo_id in alerts:
            self._hardware_alarm(servo_id)
        return joints, gripper

    def _hardware_alarm(self, servo_id: int) -> None:
        try:
            status = self.bus.read(servo_id, "Hardware Error Status")
        except (ServoTimeout, ServoReplyError):
            status = 0
        causes = ", ".join(ct.hardware_errors(status)) or "an alert without a hardware error bit"
        self._raise(ALARM_HARDWARE, f"{self._name(servo_id)} reports a hardware error: {causes}")

    def _raise(self, code: int, description: str) -> None:
        if not any(a.description == description for a in self._alarms):
            self._alarms.append(Alarm(code, AlarmType.FAULT, description))

    # ---- the Backend interface -------------------------------------------------------------------

    def set_servo(self, on: bool):
        self._take_feedback()
        if on:
            joints, gripper = self._read_feedback()
            goals = self._to_counts(joints)
            if self.settings.gripper_id is not None:
                goals[self.settings.gripper_id] = self._gripper_counts(gripper)
            # The speed profile: none in the servos (0), since the controller streams the trajectory;
            # written at every servo on, as a changed operating mode resets it.
            self.bus.sync_write("Profile Acceleration", {i: 0 for i in self.ids})
            self.bus.sync_write("Profile Velocity", {i: 0 for i in self.ids})
            self.bus.sync_write("Goal Position", goals)  # hold where the arm is, then torque on
            self.bus.sync_write("Torque Enable", {i: 1 for i in self.ids})
            self._torque = True
            self._joints, self._gripper = joints, gripper
            self._goal_joints, self._goal_gripper = joints, gripper
            return joints
        self.bus.sync_write("Torque Enable", {i: 0 for i in self.ids})
        self._torque = False
        return None

    def command(self, joints: tuple[float, ...], gripper: float) -> None:
        self._goal_joints, self._goal_gripper = joints, gripper

    def step(self, dt: float) -> None:
        """The cycle: take the feedback asked for last cycle, then send the SYNC_WRITE of the
        goals (with torque on) and the SYNC_READ of the next feedback, both in one write to the
        port (on the wire they follow each other as they would anyway)."""
        self._take_feedback()
        frame = b""
        if self._torque:
            s = self.settings
            goals = [ct.degrees_to_counts(q, z, d) for q, z, d in zip(self._goal_joints, s.zero, s.direction)]
            if s.gripper_id is not None:
                goals.append(self._gripper_counts(self._goal_gripper))
            frame = self._goal_frames.frame(goals)
        self._feedback_asked_at = self.bus.send_sync_read(self._feedback, frame)

    def feedback(self) -> tuple[tuple[float, ...], float]:
        return self._joints, self._gripper

    def poll_alarms(self) -> list[Alarm]:
        alarms, self._alarms = self._alarms, []
        return alarms

    def close(self) -> None:
        try:
            self._take_feedback()
            if self.settings.on_exit == "torque_off":
                self.bus.sync_write("Torque Enable", {i: 0 for i in self.ids})
        except BackendError:
            pass
        finally:
            self._close_port()

    def _close_port(self) -> None:
        try:
            self.bus.port.close()
        except Exception:  # a lost port may fail to close too; there is nothing left to do with it
            pass


def _check_accepted(servo_id: int, error: int, what: str) -> None:
    """ServoReplyError when a status packet's error byte carries an error number (the alert bit
    alone is not one)."""
    if error & ~dxl.ALERT_BIT:
        raise ServoReplyError(servo_id, f"refuses {what} ({dxl.describe_error(error & ~dxl.ALERT_BIT)})")


def _check_length(servo_id: int, data: bytes, length: int) -> None:
    if len(data) < length:
        raise ServoReplyError(servo_id, f"sent {len(data)} bytes of data where {length} were asked for")


def _posix_fd(port) -> int | None:
    """The file descriptor of a device that pyserial opened on a POSIX system, else None."""
    try:
        from serial.serialposix import Serial as PosixSerial
    except ImportError:  # not a POSIX system
        return None
    return port.fileno() if isinstance(port, PosixSerial) else None


def _open_port(url: str, baudrate: int):
    import serial  # the dxlsim:// handler was registered by importing mciscript.backends.dynamixel

    try:
        return serial.serial_for_url(url, baudrate=baudrate, timeout=0.002, write_timeout=1.0)
    except (serial.SerialException, OSError, ValueError) as e:
        raise BackendError(f"the serial port {url} would not open: {e}") from None


# A PING and its answer on the wire: 10 and 14 bytes of 10 bits (start, 8 data, stop).
PING_WIRE_BITS = (10 + 14) * 10


def scan(url: str, baudrates, timeout: float = 0.005, write=print) -> list[tuple[int, int, str, int, int]]:
    """Ping ids 0..252 at each baud rate: (baudrate, id, model name, model number, firmware) of each servo found."""
    found = []
    for baudrate in baudrates:
        port = _open_port(url, baudrate)
        bus = Bus(port, timeout + PING_WIRE_BITS / baudrate, 0)  # (at 9600 baud a ping and its answer take 25 ms)
        try:
            for servo_id in range(0, 253):
                try:
                    reply = bus.request(dxl.ping(servo_id), [servo_id])[servo_id]
                except ServoTimeout:
                    continue
                number, firmware = dxl.unpack_u16(reply.params, 0), reply.params[2]
                found.append((baudrate, servo_id, ct.model_name(number), number, firmware))
                write(f"{baudrate:>8} baud  id {servo_id:3}  {ct.model_name(number)} (model {number})  firmware {firmware}")
        finally:
            port.close()
    return found
