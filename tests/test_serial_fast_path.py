"""The lean path of every control cycle (protocol.SyncWriteFrames, protocol.SyncReadReplies,
serial.Bus.sync_read): the same bytes out and the same answers back as the general packets and
reader, and the general reader taking over whenever the answers are anything but the expected
(stuffed data, a bad CRC, a missing, short or late answer, stray bytes, a refusal)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mciscript.backends.dynamixel import protocol as p
from mciscript.backends.dynamixel import servo_bus
from mciscript.backends.serial import Bus, ServoTimeout
from mciscript.errors import BackendError

IDS = [2, 3, 4, 5, 6, 7, 8, 9]  # the CRANE-X7's
ADDRESS, LENGTH = 126, 10  # Present Current, Velocity and Position


def feedback(servo_id: int, position: int = 2048, velocity: int = 0, current: int = 0) -> bytes:
    return p.s16(current) + p.s32(velocity) + p.s32(position)


def answers(ids=IDS, **by_id) -> list[p.Packet]:
    """The status packets of a SYNC_READ of the feedback; by_id: id -> a packet in its place."""
    return [by_id.get(f"s{i}", p.status(i, 0, feedback(i, 2000 + i))) for i in ids]


def wire(packets) -> bytes:
    return b"".join(packet.encode() for packet in packets)


def expected(packets) -> list[tuple[int, bytes]]:
    return [(packet.error, packet.params) for packet in packets]


# --- SyncWriteFrames -------------------------------------------------------------------------

_GOALS = st.lists(st.integers(-(2**31), 2**31 - 1) | st.sampled_from([-131073, -3, -1, 0, 2048, 0xFDFFFF]),
                  min_size=len(IDS), max_size=len(IDS))


@settings(max_examples=300, deadline=None)
@given(_GOALS)
def test_a_goal_frame_is_the_sync_write_the_builder_makes(goals):
    frames = p.SyncWriteFrames(116, 4, IDS, signed=True)
    assert frames.frame(goals) == p.sync_write(116, 4, {i: p.s32(v) for i, v in zip(IDS, goals)}).encode()


def test_a_goal_that_needs_stuffing_is_stuffed():
    frames = p.SyncWriteFrames(116, 4, IDS, signed=True)
    goals = [2048] * len(IDS)
    goals[3] = -131073  # FF FF FD FF on the wire: FF FF FD FD FF
    frame = frames.frame(goals)
    assert p.decode(frame) == p.sync_write(116, 4, {i: p.s32(v) for i, v in zip(IDS, goals)})
    assert b"\xff\xff\xfd\xfd\xff" in frame


def test_a_goal_that_does_not_fit_is_refused_as_by_the_builder():
    frames = p.SyncWriteFrames(116, 4, IDS, signed=True)
    with pytest.raises(OverflowError):
        frames.frame([2**31] + [0] * (len(IDS) - 1))


def test_frames_can_be_used_again_and_again():
    frames = p.SyncWriteFrames(116, 4, [1, 2])
    first = frames.frame([150, 170])
    frames.frame([1, 2])
    assert frames.frame([150, 170]) == first == bytes.fromhex(
        "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87")  # the e-Manual's


# --- SyncReadReplies.parse -------------------------------------------------------------------

REPLIES = p.SyncReadReplies(ADDRESS, LENGTH, IDS)


def test_the_request_is_the_sync_read_of_the_builder():
    assert REPLIES.request_bytes == p.sync_read(ADDRESS, LENGTH, IDS).encode()
    assert REPLIES.size == len(wire(answers()))


def test_clean_answers_parse_as_the_reader_reads_them():
    packets = answers(s5=p.status(5, p.ALERT_BIT, feedback(5, 1)))  # the alert bit: an answer all the same
    assert REPLIES.parse(wire(packets)) == expected(packets)


def test_what_the_reader_must_sort_out_is_not_parsed():
    good = wire(answers())
    bad_crc = bytearray(good)
    bad_crc[30] ^= 0x01
    cases = {
        "a missing answer": wire(answers()[:-1]),
        "a short read": good[:-1],
        "a bad CRC": bytes(bad_crc),
        "a stray byte ahead": b"\x00" + good[:-1],
        "answers in another order": wire(reversed(answers())),
        "a refusal": wire(answers(s4=p.status(4, p.ERROR_ACCESS))) + b"\x00" * 10,
        "too little data": wire(answers(s6=p.status(6, 0, feedback(6)[:9]))) + b"\x00",
        "another servo's answer": wire(answers(s7=p.status(17, 0, feedback(17)))),
    }
    for name, data in cases.items():
        assert REPLIES.parse(data) is None, name


def test_stuffed_data_is_left_to_the_reader():
    # Present Velocity FF FF FD 00 goes out as FF FF FD FD 00: one byte longer.
    stuffed = p.status(3, 0, p.s16(0) + bytes.fromhex("FF FF FD 00") + p.s32(2048))
    data = wire(answers(s3=stuffed))
    assert len(data) == REPLIES.size + 1
    assert REPLIES.parse(data[: REPLIES.size]) is None


def test_a_short_answer_that_stuffing_makes_the_right_size_is_left_to_the_reader():
    # Nine bytes of data with FF FF FD in them go out as ten: the frame has the size and the LEN
    # of a whole answer, but the servo sent one byte too few.
    short = p.status(5, 0, bytes.fromhex("00 00 FF FF FD 00 00 08 00"))
    packets = answers(s5=short)
    data = wire(packets)
    assert len(data) == REPLIES.size
    assert REPLIES.parse(data) is None
    bus = Bus(Port(data), timeout=0.01, retries=2)
    assert bus.sync_read(REPLIES) == expected(packets)  # nine bytes, for the caller to refuse


@settings(max_examples=200, deadline=None)
@given(st.lists(st.binary(min_size=LENGTH, max_size=LENGTH), min_size=len(IDS), max_size=len(IDS)),
       st.lists(st.integers(0, 255), min_size=len(IDS), max_size=len(IDS)))
def test_whatever_parses_is_what_the_reader_reads(datas, errors):
    packets = [p.status(i, e, d) for i, e, d in zip(IDS, errors, datas)]
    data = wire(packets)
    parsed = REPLIES.parse(data[: REPLIES.size])
    if len(data) == REPLIES.size:  # nothing stuffed
        assert parsed == expected(packets)
    else:
        assert parsed is None


# --- Bus.sync_read on a port that answers as told --------------------------------------------


class Port:
    """A port whose answer to each write is the next of `answers` (bytes), given `chunk` bytes
    a read at most. Counts the reads and writes."""

    def __init__(self, *answers: bytes, chunk: int = 10_000):
        self.answers = list(answers)
        self.chunk = chunk
        self.rx = bytearray()
        self.written: list[bytes] = []
        self.reads = 0

    def write(self, data):
        self.written.append(bytes(data))
        if self.answers:
            self.rx += self.answers.pop(0)
        return len(data)

    @property
    def in_waiting(self):
        return len(self.rx)

    def read(self, size=1):
        self.reads += 1
        data = bytes(self.rx[: min(size, self.chunk)])
        del self.rx[: len(data)]
        return data


def test_clean_answers_take_one_write_and_one_read():
    packets = answers()
    port = Port(wire(packets))
    bus = Bus(port, timeout=0.01, retries=2)
    goals = p.SyncWriteFrames(116, 4, IDS).frame([2048] * len(IDS))
    assert bus.sync_read(REPLIES, goals) == expected(packets)
    assert port.written == [goals + REPLIES.request_bytes] and port.reads == 1


def test_stuffed_answers_come_back_through_the_reader():
    stuffed = p.status(3, 0, p.s16(0) + bytes.fromhex("FF FF FD 00") + p.s32(2048))
    packets = answers(s3=stuffed)
    bus = Bus(Port(wire(packets)), timeout=0.01, retries=2)
    assert bus.sync_read(REPLIES) == expected(packets)
    assert bus.retried == 0 and bus.crc_errors == 0


def test_answers_in_pieces_and_after_stray_bytes_come_back():
    packets = answers()
    for data, chunk in ((wire(packets), 7), (b"\xff\x00\x12" + wire(packets), 10_000)):
        bus = Bus(Port(data, chunk=chunk), timeout=0.01, retries=2)
        assert bus.sync_read(REPLIES) == expected(packets)
        assert bus.retried == 0


def test_a_bad_crc_is_counted_and_the_read_asked_again():
    packets = answers()
    bad = bytearray(wire(packets))
    bad[-1] ^= 0xFF  # the last servo's CRC
    port = Port(bytes(bad), wire(packets))
    bus = Bus(port, timeout=0.01, retries=2)
    goals = p.SyncWriteFrames(116, 4, IDS).frame([2048] * len(IDS))
    assert bus.sync_read(REPLIES, goals) == expected(packets)
    assert bus.crc_errors == 1 and bus.retried == 1
    assert port.written[1] == REPLIES.request_bytes  # the retry asks again; the goals went out once


def test_a_refusal_comes_back_as_the_servo_sent_it():
    packets = answers(s4=p.status(4, p.ERROR_ACCESS))
    bus = Bus(Port(wire(packets)), timeout=0.01, retries=2)
    assert bus.sync_read(REPLIES) == expected(packets)
    assert bus.retried == 0


def test_a_servo_that_stays_silent_is_named_after_the_retries():
    port = Port(*[wire(answers()[:5] + answers()[6:])] * 3)  # servo 7 never answers
    bus = Bus(port, timeout=0.005, retries=2)
    with pytest.raises(ServoTimeout) as caught:
        bus.sync_read(REPLIES)
    assert caught.value.ids == [7]
    assert bus.retried == 2 and bus.timeouts == 1 and len(port.written) == 3


def test_a_silent_servo_that_answers_a_retry_is_not_a_timeout():
    packets = answers()
    port = Port(wire(packets[:5] + packets[6:]), wire(packets))
    bus = Bus(port, timeout=0.005, retries=2)
    assert bus.sync_read(REPLIES) == expected(packets)
    assert bus.retried == 1 and bus.timeouts == 0


# --- On a device: the file descriptor's path -------------------------------------------------


@pytest.fixture
def pty_port():
    """A port opened as the serial backend opens a device, on a pty served by the simulated
    CRANE-X7 (at rest, torque off: its answers do not change); yields (servos, served, port)."""
    import mciscript.backends.serial as backend_serial

    servos = servo_bus.crane_x7_bus()
    with servo_bus.PtyServoBus(servos, poll=0.001) as served:
        port = backend_serial._open_port(served.path, 3_000_000)
        try:
            yield servos, served, port
        finally:
            port.close()


def test_on_a_device_the_cycle_reads_and_writes_its_descriptor(pty_port, monkeypatch):
    servos, _, port = pty_port
    bus = Bus(port, timeout=1.0, retries=0)
    want = [(packet.error, packet.params) for packet in map(bus.request(REPLIES.request, IDS).get, IDS)]
    bus._read_timeout = 1.0  # however slow this machine is, the whole answer comes within it
    monkeypatch.setattr(port, "read", lambda *args: pytest.fail("pyserial's read"))
    monkeypatch.setattr(port, "write", lambda *args: pytest.fail("pyserial's write"))
    goals = p.SyncWriteFrames(116, 4, IDS, signed=True).frame([2100] * len(IDS))
    assert bus.sync_read(REPLIES, goals) == want
    assert servos[2]["Goal Position"] == 2100  # the goals went out ahead of the read


def test_on_a_device_a_silent_servo_is_named_after_the_retries(pty_port):
    servos, _, port = pty_port
    servos[5].silent = True
    bus = Bus(port, timeout=0.05, retries=1)
    with pytest.raises(ServoTimeout) as caught:
        bus.sync_read(REPLIES)
    assert caught.value.ids == [5] and bus.retried == 1


def test_a_device_that_goes_away_is_a_lost_line(pty_port):
    _, served, port = pty_port
    bus = Bus(port, timeout=0.05, retries=0)
    served.close()  # the other end of the line is gone
    with pytest.raises(BackendError, match="the serial line was lost"):
        for _ in range(3):  # the first write may still find room in the line's buffer
            bus.sync_read(REPLIES)


# --- The serial backend's cycle ---------------------------------------------------------------


@pytest.fixture
def backend(monkeypatch):
    """The serial backend on a simulated CRANE-X7 in this process (on simulated time), servo on;
    yields (backend, servos)."""
    from mciscript.backends.serial import SerialBackend
    from mciscript.profile import load_profile

    servos = servo_bus.crane_x7_bus(clock=servo_bus.SimClock())  # time passes when the test says
    servo_bus.register_bus("fast_path_arm", servos)
    backend = SerialBackend(load_profile("crane_x7"), "dxlsim://fast_path_arm")
    try:
        backend.set_servo(True)
        yield backend, servos
    finally:
        backend.close()
        servo_bus.unregister_bus("fast_path_arm")


def answer_of(servos, servo_id: int, replace):
    """The bus answers the SYNC_READs with replace(status packet) for servo_id."""
    original = servos.receive

    def receive(data):
        packets = [replace(q) if q.id == servo_id else q for q in dxl_packets(original(data))]
        return b"".join(q.encode() for q in packets)

    servos.receive = receive


def dxl_packets(data: bytes):
    reader = p.PacketReader()
    reader.feed(data)
    return reader.packets()


def test_each_cycle_sends_the_goals_and_reads_the_arm(backend):
    backend, servos = backend
    joints, _ = backend.feedback()
    target = (joints[0] + 1.0,) + tuple(joints[1:])
    backend.command(target, 50.0)
    backend.step(0.005)
    assert servos[2]["Goal Position"] == 2048 + round(1.0 / (360 / 4096))
    assert servos[9]["Goal Position"] == round(1991 + (3072 - 1991) * 0.5)
    servos.advance(0.5)
    backend.step(0.005)  # takes the answers asked for with the goals, before the arm moved
    assert backend.feedback()[0][0] == pytest.approx(joints[0], abs=0.1)
    backend.step(0.005)
    assert backend.feedback()[0][0] == pytest.approx(target[0], abs=0.1)
    assert backend.poll_alarms() == []


def test_the_feedback_of_a_cycle_is_asked_for_with_the_goals_before(backend):
    """A cycle takes the answers to the SYNC_READ that went out with the last cycle's goals,
    then sends its own goals and SYNC_READ: the answers have a whole cycle to come."""
    backend, servos = backend
    heard = []
    original = servos.receive
    servos.receive = lambda data: heard.append(data) or original(data)
    joints, _ = backend.feedback()
    backend.command((joints[0] + 1.0,) + tuple(joints[1:]), 50.0)
    backend.step(0.005)
    [frame] = heard
    kinds = [q.instruction for q in dxl_packets(frame)]
    assert kinds == [p.SYNC_WRITE, p.SYNC_READ]
    assert backend.bus.port.in_waiting > 0  # the answers wait for the next cycle
    backend.step(0.005)
    assert len(heard) == 2


@pytest.mark.parametrize("then", ["servo off", "servo on"])
def test_nothing_goes_on_the_bus_before_the_last_cycles_answers_are_taken(backend, then):
    backend, servos = backend
    backend.step(0.005)
    sent_before = len(servos.received)
    backend.set_servo(then == "servo on")
    assert len(servos.received) > sent_before  # it did write something
    assert backend.bus.port.in_waiting == 0 and backend.bus.crc_errors == 0
    backend.step(0.005)
    backend.step(0.005)
    assert backend.poll_alarms() == []


def test_a_reply_without_its_data_in_a_cycle_is_an_alarm_naming_the_servo(backend):
    backend, servos = backend
    answer_of(servos, 7, lambda q: p.status(7, q.error, q.params[:4]))
    before = backend.feedback()
    backend.step(0.005)
    backend.step(0.005)  # the answers of the cycle before
    assert [a.description for a in backend.poll_alarms()] == ["servo 7 (J6) sent 4 bytes of data where 10 were asked for"]
    assert backend.feedback() == before  # the last position known


def test_a_stuffed_reply_in_a_cycle_reads_as_any_other(backend):
    backend, servos = backend
    # Present Velocity FF FF FD 00 (goes out stuffed); the position is left as it was.
    answer_of(servos, 4, lambda q: p.status(4, q.error, q.params[:2] + bytes.fromhex("FF FF FD 00") + q.params[6:]))
    want = backend.feedback()
    backend.step(0.005)
    backend.step(0.005)  # the answers of the cycle before
    assert backend.feedback()[0] == pytest.approx(want[0], abs=0.1)
    assert backend.poll_alarms() == [] and backend.bus.crc_errors == 0


def test_the_alert_bit_in_a_cycle_reads_the_hardware_error(backend):
    backend, servos = backend
    servos[6].inject_hardware_error(1 << 2)  # overheating, on J5's servo
    backend.step(0.005)
    backend.step(0.005)  # the answers of the cycle before
    [alarm] = backend.poll_alarms()
    assert "servo 6 (J5) reports a hardware error" in alarm.description and "overheat" in alarm.description.lower()
