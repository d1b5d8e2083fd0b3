"""The simulated DYNAMIXEL bus: the CRANE-X7's servos through a pseudo-terminal and through
the pyserial URL dxlsim://, and the simulated servo's rules and motion on their own."""

from __future__ import annotations

import time
import types

import pytest
import serial

import mciscript.backends.dynamixel  # noqa: F401 - registers dxlsim://
from mciscript.backends.dynamixel import control_table as ct
from mciscript.backends.dynamixel import protocol as p
from mciscript.backends.dynamixel.servo_bus import (
    ARMS,
    PtyServoBus,
    ServoBus,
    SimClock,
    SimulatedServo,
    crane_x7_bus,
    register_bus,
    unregister_bus,
)

IDS = [2, 3, 4, 5, 6, 7, 8, 9]
# A read's timeout where a thread serves the bus: a reply that is due ends the read at once, so
# this only stops a test that would wait for ever (on the URL's simulated clock it costs no wall time).
TIMEOUT = 120.0
# How long a test listens on the pty for a reply that must not come. A slow machine can only let
# a late reply slip by unseen; it cannot fail a bus that is right.
SILENCE = 0.3


def transact(port, packet: p.Packet, replies: int):
    """Send packet; (the packets that came back, the reader), reading until `replies` or a timeout."""
    reader = p.PacketReader()
    port.reset_input_buffer()
    port.write(packet.encode())
    got = []
    while len(got) < replies:
        data = port.read(max(1, port.in_waiting))
        if not data:
            break
        reader.feed(data)
        got += reader.packets()
    return got, reader


def no_reply(port, packet: p.Packet):
    """Send a packet that must get no reply; the reader, after listening for SILENCE seconds
    (on the URL's clock, simulated time) for the reply that must not come."""
    timeout, port.timeout = port.timeout, SILENCE
    try:
        got, reader = transact(port, packet, 1)
    finally:
        port.timeout = timeout
    assert got == [], f"{packet} got a reply: {got}"
    return reader


def wait_until(condition, what: str, timeout: float = TIMEOUT) -> None:
    """Wait for the pty's thread to get somewhere (a generous safety net, not a measure)."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"{what} did not happen in {timeout:g} s"
        time.sleep(0.01)


def one(port, packet: p.Packet) -> p.Packet:
    got, _ = transact(port, packet, 1)
    assert len(got) == 1, f"no reply to {packet}"
    return got[0]


@pytest.fixture(params=["pty", "url"])
def arm(request):
    """(port, bus): a serial port onto a simulated CRANE-X7 on a SimClock."""
    bus = crane_x7_bus()
    if request.param == "pty":
        served = PtyServoBus(bus)
        port = serial.Serial(served.open(), 3_000_000, timeout=TIMEOUT)
        yield port, bus
        port.close()
        served.close()
        assert served.error is None
    else:
        register_bus("test-arm", bus)
        port = serial.serial_for_url("dxlsim://test-arm", baudrate=3_000_000, timeout=TIMEOUT)
        yield port, bus
        port.close()
        unregister_bus("test-arm")


def send(port, packet: p.Packet) -> None:
    """Send a packet that gets no reply, and wait until the bus has handled it.

    A PING to one servo follows it: its reply proves the bus (in the pty's thread)
    has read everything before it.
    """
    transact(port, packet, 0)
    assert one(port, p.ping(IDS[-1])).id == IDS[-1]


def torque_on(port, ids=IDS):
    send(port, p.sync_write(64, 1, {i: b"\x01" for i in ids}))


def present_positions(port, ids=IDS) -> dict[int, int]:
    got, _ = transact(port, p.sync_read(132, 4, ids), len(ids))
    return {packet.id: p.unpack_s32(packet.params) for packet in got}


# --- Through the pty and the URL -------------------------------------------------


def test_every_servo_answers_a_ping_with_its_model(arm):
    port, _ = arm
    for servo_id in IDS:
        reply = one(port, p.ping(servo_id))
        assert reply.id == servo_id and reply.error == 0
        assert p.unpack_u16(reply.params) == (1120 if servo_id == 3 else 1020)


def test_a_broadcast_ping_is_answered_by_each_servo_in_id_order(arm):
    port, _ = arm
    got, _ = transact(port, p.ping(p.BROADCAST_ID), len(IDS))
    assert [packet.id for packet in got] == IDS


def test_model_numbers_read_from_the_control_table(arm):
    port, _ = arm
    models = {i: ct.model_name(p.unpack_u16(one(port, p.read(i, 0, 2)).params)) for i in IDS}
    assert models[3] == "XM540-W270" and {models[i] for i in IDS if i != 3} == {"XM430-W350"}


def test_goal_positions_by_sync_write_move_the_servos_as_time_passes(arm):
    port, bus = arm
    torque_on(port)
    goals = {2: 3000, 3: 1500, 4: 2048, 9: 2500}
    send(port, p.sync_write(116, 4, {i: p.u32(g) for i, g in goals.items()}))
    bus.advance(0.1)
    halfway = present_positions(port)
    assert 2048 < halfway[2] < 3000 and 1500 < halfway[3] < 2048 and 2048 < halfway[9] < 2500
    bus.advance(2.0)
    final = present_positions(port)
    assert {i: final[i] for i in goals} == goals
    assert final[5] == 2048


def test_sync_read_of_the_feedback_block_answers_in_the_order_asked(arm):
    port, bus = arm
    torque_on(port)
    send(port, p.sync_write(116, 4, {2: p.u32(3000)}))
    bus.advance(0.05)
    got, _ = transact(port, p.sync_read(*ct.span(ct.FEEDBACK_BLOCK), [9, 2, 5]), 3)
    assert [packet.id for packet in got] == [9, 2, 5]
    moving = ct.split(ct.FEEDBACK_BLOCK, got[1].params)
    assert moving["Present Velocity"] > 0 and moving["Present Current"] > 0
    assert 2048 < moving["Present Position"] < 3000
    assert ct.split(ct.FEEDBACK_BLOCK, got[0].params)["Present Velocity"] == 0


def test_eeprom_writes_are_refused_while_torque_is_on(arm):
    port, _ = arm
    torque_on(port, [4])
    assert one(port, p.write(4, 11, b"\x05")).error == p.ERROR_ACCESS
    assert one(port, p.write(4, 64, b"\x00")).error == 0
    assert one(port, p.write(4, 11, b"\x05")).error == 0
    assert p.unpack_u8(one(port, p.read(4, 11, 1)).params) == 5


def test_read_only_and_out_of_range_writes_are_refused(arm):
    port, _ = arm
    assert one(port, p.write(2, 132, p.u32(0))).error == p.ERROR_ACCESS  # Present Position
    assert one(port, p.write(2, 0, p.u16(1))).error == p.ERROR_ACCESS  # Model Number
    assert one(port, p.write(2, 11, b"\x02")).error == p.ERROR_DATA_RANGE  # no Operating Mode 2
    assert one(port, p.write(2, 116, p.u16(9))).error == p.ERROR_DATA_LENGTH  # half of Goal Position
    assert one(port, p.write(2, 116, p.u32(4000))).error == p.ERROR_DATA_LIMIT  # over Max Position Limit 3834
    assert one(port, p.write(2, 116, p.u32(3834))).error == 0


def test_a_hardware_error_shows_the_alert_bit_in_every_reply(arm):
    port, bus = arm
    torque_on(port)
    bus[4].inject_hardware_error(ct.OVERLOAD_ERROR)
    assert one(port, p.ping(4)).error == p.ALERT_BIT
    assert one(port, p.read(4, 70, 1)) == p.status(4, p.ALERT_BIT, bytes((ct.OVERLOAD_ERROR,)))
    assert ct.hardware_errors(ct.OVERLOAD_ERROR) == ["overload"]
    assert one(port, p.read(4, 64, 1)).params == b"\x00"  # shut down: torque off
    assert one(port, p.write(4, 64, b"\x01")).error == p.ALERT_BIT
    assert one(port, p.read(4, 64, 1)).params == b"\x00"  # only a REBOOT lets torque on again
    got, _ = transact(port, p.sync_read(70, 1, IDS), len(IDS))
    assert [packet.error for packet in got] == [p.ALERT_BIT if packet.id == 4 else 0 for packet in got]
    assert one(port, p.reboot(4)).error == p.ALERT_BIT  # the reply comes before the reboot
    assert one(port, p.ping(4)).error == 0
    assert one(port, p.write(4, 64, b"\x01")).error == 0


def test_a_dropped_reply_times_out_and_the_next_one_comes(arm):
    port, bus = arm
    bus[6].drop_replies = 1
    assert no_reply(port, p.ping(6)).pending == 0
    assert one(port, p.ping(6)).id == 6
    bus[6].drop_replies = 1
    got, _ = transact(port, p.sync_read(132, 4, IDS), len(IDS) - 1)
    assert [packet.id for packet in got] == [2, 3, 4, 5, 7, 8, 9]
    assert bus[6].replies_dropped == 2


def test_a_corrupted_reply_is_detected_by_its_crc(arm):
    port, bus = arm
    bus[3].corrupt_replies = 1
    got, reader = transact(port, p.sync_read(132, 4, IDS), len(IDS) - 1)
    assert [packet.id for packet in got] == [2, 4, 5, 6, 7, 8, 9]
    assert reader.crc_errors == 1


def test_the_bus_logs_every_byte_and_packet_it_received(arm):
    port, bus = arm
    packets = [p.ping(2), p.sync_write(116, 4, {2: p.u32(2100), 3: p.u32(2000)}), p.sync_read(132, 4, [2, 3])]
    for packet in packets:
        transact(port, packet, 1 if packet.instruction == p.PING else 2 if packet.instruction == p.SYNC_READ else 0)
    assert bytes(bus.received) == b"".join(packet.encode() for packet in packets)
    assert bus.instructions == packets
    reader = p.PacketReader()
    reader.feed(bytes(bus.sent))
    assert [(packet.id, packet.instruction) for packet in reader.packets()] == [(2, p.STATUS), (2, p.STATUS), (3, p.STATUS)]
    bus.clear_log()
    assert not bus.received and not bus.instructions


# --- The pty ---------------------------------------------------------------------


def test_the_pty_bus_answers_only_at_the_servos_baud_rate():
    bus = crane_x7_bus()
    with PtyServoBus(bus) as served:
        with serial.Serial(served.path, 1_000_000, timeout=TIMEOUT) as port:
            port.write(p.ping(2).encode())
            wait_until(lambda: bytes(bus.received) == p.ping(2).encode(), "the bus reading the PING")
            assert bus.baudrate == 1_000_000
            no_reply(port, p.ping(2))
            port.baudrate = 3_000_000
            assert one(port, p.ping(2)).id == 2


def test_a_client_can_close_and_reopen_the_pty():
    bus = crane_x7_bus()
    with PtyServoBus(bus) as served:
        for _ in range(2):
            with serial.Serial(served.path, 3_000_000, timeout=TIMEOUT) as port:
                assert one(port, p.ping(9)).id == 9
    assert served.error is None  # its thread has ended: whatever it met is there


def test_dynamixel_sdk_talks_to_the_pty_bus(monkeypatch):
    sdk = pytest.importorskip("dynamixel_sdk")
    from dynamixel_sdk import port_handler

    # The SDK gives a reply about 34 ms of wall time (twice its LATENCY_TIMER, for a USB adapter);
    # the bus's thread on a busy machine can take longer. Every transaction here gets its reply,
    # so a generous wait costs nothing.
    monkeypatch.setattr(port_handler, "LATENCY_TIMER", TIMEOUT * 1000 / 2)
    bus = crane_x7_bus()
    with PtyServoBus(bus) as served:
        port = sdk.PortHandler(served.path)
        assert port.openPort() and port.setBaudRate(3_000_000)
        try:
            handler = sdk.PacketHandler(2.0)
            assert handler.ping(port, 3)[:2] == (1120, sdk.COMM_SUCCESS)
            assert handler.write1ByteTxRx(port, 2, 64, 1) == (sdk.COMM_SUCCESS, 0)
            group = sdk.GroupSyncWrite(port, handler, 116, 4)
            group.addParam(2, list(p.u32(2500)))
            assert group.txPacket() == sdk.COMM_SUCCESS
            assert handler.ping(port, 2)[1] == sdk.COMM_SUCCESS  # the bus has handled the write
            bus.advance(1.0)
            reader = sdk.GroupSyncRead(port, handler, 132, 4)
            for i in (2, 3):
                reader.addParam(i)
            assert reader.txRxPacket() == sdk.COMM_SUCCESS
            assert reader.getData(2, 132, 4) == 2500 and reader.getData(3, 132, 4) == 2048
        finally:
            port.closePort()


# --- The URL handler -----------------------------------------------------------------


def open_url(url="dxlsim://crane_x7?clock=sim", baudrate=3_000_000, timeout=TIMEOUT):
    return serial.serial_for_url(url, baudrate=baudrate, timeout=timeout)


def test_the_url_makes_a_crane_x7():
    with open_url() as port:
        assert sorted(port.bus.servos) == IDS == [s.id for s in ARMS["crane_x7"].servos]
        assert transact(port, p.ping(1), 1)[0] == []  # ID 1 is the base: no servo
        assert port.bus[3].model.name == "XM540-W270"
        assert one(port, p.read(5, 48, 8)).params == p.u32(2048) + p.u32(228)  # RT's position limits of joint 4
        assert p.unpack_u8(one(port, p.read(9, 9, 1)).params) == 0  # Return Delay Time 0


def test_the_url_clock_advances_by_the_wire_time():
    with open_url() as port:
        bus = port.bus
        start = bus.clock.now()
        got, _ = transact(port, p.sync_read(126, 10, IDS), len(IDS))
        # Reference §2.8: a 22-byte instruction and 8 replies of 21 bytes, 190 bytes, ~0.63 ms at 3 Mbps.
        assert len(got) == 8 and len(bus.received) == 22 and len(bus.sent) == 8 * 21
        assert bus.clock.now() - start == pytest.approx(190 * 10 / 3e6)
        assert bus.wire_seconds == pytest.approx(190 * 10 / 3e6) and bus.delay_seconds == 0


def test_the_return_delay_time_adds_to_the_clock():
    with open_url() as port:
        bus = port.bus
        for servo in bus.servos.values():
            servo["Return Delay Time"] = 250  # the factory default, 500 us
        start = bus.clock.now()
        transact(port, p.sync_read(126, 10, IDS), len(IDS))
        assert bus.delay_seconds == pytest.approx(8 * 500e-6)
        assert bus.clock.now() - start == pytest.approx(190 * 10 / 3e6 + 8 * 500e-6)


def test_a_short_read_lets_its_timeout_pass_on_the_simulated_clock(monkeypatch):
    from mciscript.backends.dynamixel import protocol_dxlsim

    def no_sleeping(seconds):
        raise AssertionError(f"slept {seconds} s of wall time")

    monkeypatch.setattr(protocol_dxlsim, "time", types.SimpleNamespace(sleep=no_sleeping))
    with open_url(timeout=0.25) as port:
        port.bus[2].drop_replies = 1
        before = port.bus.clock.now()
        assert transact(port, p.ping(2), 1)[0] == []
        assert port.bus.clock.now() - before == pytest.approx(0.25, abs=1e-3)


def test_the_url_servos_answer_only_at_their_baud_rate():
    with open_url(baudrate=1_000_000) as port:
        assert transact(port, p.ping(p.BROADCAST_ID), 1)[0] == []
        port.baudrate = 3_000_000
        assert one(port, p.ping(2)).id == 2


def test_url_options():
    with open_url("dxlsim://crane_x7?clock=sim&drop=1") as port:
        assert transact(port, p.ping(2), 1)[0] == []
    with open_url("dxlsim://crane_x7?clock=sim&corrupt=1&seed=3") as port:
        got, reader = transact(port, p.ping(2), 1)
        assert got == [] and reader.crc_errors == 1
    with open_url("dxlsim://crane_x7?clock=wall", timeout=0.01) as port:
        assert not isinstance(port.bus.clock, SimClock)
        assert one(port, p.ping(2)).id == 2
    for url in ("dxlsim://nothing", "dxlsim://crane_x7?speed=2", "dxlsim://crane_x7?clock=fast"):
        with pytest.raises(serial.SerialException):
            open_url(url)


@pytest.mark.parametrize("option", ["drop=nan", "drop=-1", "drop=inf", "corrupt=1.5", "drop=", "seed=x"])
def test_url_options_out_of_range_are_refused_with_the_option_named(option):
    with pytest.raises(serial.SerialException) as info:
        open_url(f"dxlsim://crane_x7?{option}")
    name = option.split("=")[0]
    assert f"{name} must be" in str(info.value)


# --- The simulated servo on its own -----------------------------------------------------


def bus_of(*servos, **options) -> ServoBus:
    return ServoBus(servos, SimClock(), **options)


def ask(bus: ServoBus, packet: p.Packet) -> list[p.Packet]:
    reader = p.PacketReader()
    reader.feed(bus.receive(packet.encode()))
    return reader.packets()


def test_the_profile_velocity_sets_the_speed():
    servo = SimulatedServo(1, position=1000, **{"Torque Enable": 1})
    bus = bus_of(servo)
    ask(bus, p.write(1, 112, p.u32(10)))  # 2.29 rpm = 156.3 counts/s
    ask(bus, p.write(1, 116, p.u32(3000)))
    bus.advance(1.0)
    assert servo["Present Position"] == pytest.approx(1000 + 156.3, abs=2)
    assert servo["Present Velocity"] == 10 and servo["Moving"] == 1
    bus.advance(20.0)
    assert servo["Present Position"] == 3000 and servo["Present Velocity"] == 0 and servo["Moving"] == 0
    assert servo["Moving Status"] & ct.MOVING_STATUS_IN_POSITION


def test_profile_velocity_zero_moves_at_the_motors_top_speed():
    servo = SimulatedServo(1, position=0, **{"Torque Enable": 1})
    bus = bus_of(servo)
    ask(bus, p.write(1, 116, p.u32(4000)))
    bus.advance(0.5)
    top = 46.0 / 60 * 4096  # XM430-W350 without load at 12 V
    assert servo["Present Position"] == pytest.approx(0.5 * top, rel=0.01)


def test_a_time_based_profile_takes_the_time_written():
    servo = SimulatedServo(1, position=1000, **{"Drive Mode": ct.DRIVE_MODE_TIME_BASED, "Torque Enable": 1})
    bus = bus_of(servo)
    ask(bus, p.write(1, 108, p.u32(200) + p.u32(1000) + p.u32(2000)))  # ramps 200 ms, total 1 s
    bus.advance(0.5)
    assert servo["Present Position"] == pytest.approx(1500, abs=10)
    bus.advance(0.45)
    assert servo["Moving"] == 1
    bus.advance(0.1)
    assert servo["Present Position"] == 2000 and servo["Moving"] == 0


def test_a_profile_acceleration_ramps_the_speed():
    servo = SimulatedServo(1, position=0, **{"Torque Enable": 1})
    bus = bus_of(servo)
    ask(bus, p.write(1, 108, p.u32(10) + p.u32(100)))  # 2145.77 rev/min^2; 22.9 rpm
    ask(bus, p.write(1, 116, p.u32(4000)))
    bus.advance(0.2)
    expect = 0.5 * (10 * 214.577 / 3600 * 4096) * 0.2**2
    assert servo["Present Position"] == pytest.approx(expect, rel=0.05)


def test_the_bus_watchdog_stops_a_servo_the_host_stopped_talking_to():
    servo = SimulatedServo(1, position=0, **{"Torque Enable": 1})
    bus = bus_of(servo)
    assert ask(bus, p.write(1, 98, b"\x05"))[0].error == 0  # 100 ms
    ask(bus, p.write(1, 116, p.u32(4000)))
    bus.advance(0.08)
    ask(bus, p.ping(1))  # any instruction feeds it
    bus.advance(0.08)
    assert servo["Bus Watchdog"] == 5 and servo["Moving"] == 1
    bus.advance(0.1)
    stopped = servo["Present Position"]
    assert servo["Bus Watchdog"] == -1 and servo["Moving"] == 0
    assert stopped == pytest.approx(0.18 * 46.0 / 60 * 4096, rel=0.02)
    assert ask(bus, p.read(1, 98, 1))[0].params == b"\xff"
    bus.advance(1.0)
    assert servo["Present Position"] == stopped
    assert ask(bus, p.write(1, 116, p.u32(100)))[0].error == p.ERROR_DATA_RANGE  # goals read-only
    assert ask(bus, p.write(1, 98, b"\x00"))[0].error == 0  # clears it
    assert ask(bus, p.write(1, 116, p.u32(100)))[0].error == 0
    bus.advance(2.0)
    assert servo["Present Position"] == 100


def test_the_bus_watchdog_sleeps_while_torque_is_off():
    servo = SimulatedServo(1, **{"Bus Watchdog": 1})
    bus = bus_of(servo)
    bus.advance(1.0)
    assert servo["Bus Watchdog"] == 1


def test_torque_on_moves_toward_a_stale_goal():
    # Why a host writes goal := present before torque on.
    servo = SimulatedServo(1, position=2048)
    servo["Goal Position"] = 1000
    bus = bus_of(servo)
    ask(bus, p.write(1, 64, b"\x01"))
    bus.advance(2.0)
    assert servo["Present Position"] == 1000


def test_torque_off_leaves_the_servo_where_it_is():
    servo = SimulatedServo(1, position=0, **{"Torque Enable": 1})
    bus = bus_of(servo)
    ask(bus, p.write(1, 116, p.u32(4000)))
    bus.advance(0.1)
    ask(bus, p.write(1, 64, b"\x00"))
    here = servo["Present Position"]
    bus.advance(1.0)
    assert servo["Present Position"] == here and servo["Present Velocity"] == 0 and servo["Present Current"] == 0


def test_changing_the_operating_mode_resets_the_profile():
    servo = SimulatedServo(1, **{"Profile Velocity": 50, "Profile Acceleration": 5})
    bus = bus_of(servo)
    assert ask(bus, p.write(1, 11, b"\x05"))[0].error == 0
    assert servo["Profile Velocity"] == 0 and servo["Profile Acceleration"] == 0


def test_current_based_position_caps_the_current_at_goal_current():
    servo = SimulatedServo(9, position=2048, **{"Operating Mode": ct.MODE_CURRENT_POSITION, "Torque Enable": 1})
    bus = bus_of(servo)
    ask(bus, p.write(9, 102, p.s16(3)))
    ask(bus, p.write(9, 116, p.s32(3000)))
    bus.advance(0.05)
    assert 0 < servo["Present Current"] <= 3
    assert ask(bus, p.write(9, 102, p.s16(2000)))[0].error == p.ERROR_DATA_LIMIT  # over Current Limit 1193


def test_velocity_mode():
    servo = SimulatedServo(1, position=0, **{"Operating Mode": ct.MODE_VELOCITY, "Torque Enable": 1})
    bus = bus_of(servo)
    ask(bus, p.write(1, 104, p.s32(-50)))
    bus.advance(1.0)
    assert servo["Present Velocity"] == -50
    assert servo["Present Position"] == pytest.approx(-50 * 0.229 / 60 * 4096, rel=0.01)


def test_status_return_level():
    servo = SimulatedServo(1, **{"Status Return Level": 1})
    bus = bus_of(servo)
    assert ask(bus, p.write(1, 65, b"\x01")) == [] and servo["LED"] == 1
    assert len(ask(bus, p.read(1, 65, 1))) == 1
    servo["Status Return Level"] = 0
    assert ask(bus, p.read(1, 65, 1)) == []
    assert len(ask(bus, p.ping(1))) == 1  # a PING is always answered


def test_broadcast_reads_and_writes_get_no_reply():
    bus = bus_of(SimulatedServo(1), SimulatedServo(2))
    assert ask(bus, p.write(p.BROADCAST_ID, 65, b"\x01")) == []
    assert bus[1]["LED"] == bus[2]["LED"] == 1
    assert ask(bus, p.Packet(p.BROADCAST_ID, p.READ, p.u16(65) + p.u16(1))) == []


def test_bulk_read_and_bulk_write():
    bus = bus_of(SimulatedServo(1), SimulatedServo(2, "XM540-W270"))
    assert ask(bus, p.bulk_write([(1, 65, b"\x01"), (2, 84, p.u16(1000))])) == []
    got = ask(bus, p.bulk_read([(2, 84, 2), (1, 65, 1), (7, 0, 2)]))
    assert got == [p.status(2, 0, p.u16(1000)), p.status(1, 0, b"\x01")]
    assert ask(bus, p.bulk_read([(1, 144, 2)]))[0].params == p.u16(120)  # 12.0 V


def test_reg_write_and_action():
    servo = SimulatedServo(1)
    bus = bus_of(servo)
    ask(bus, p.reg_write(1, 65, b"\x01"))
    assert servo["LED"] == 0 and servo["Registered Instruction"] == 1
    assert ask(bus, p.action(p.BROADCAST_ID)) == []
    assert servo["LED"] == 1 and servo["Registered Instruction"] == 0
    assert ask(bus, p.action(1))[0].error == p.ERROR_INSTRUCTION


def test_writing_the_id_moves_the_servo():
    bus = bus_of(SimulatedServo(1))
    assert ask(bus, p.write(1, 7, b"\x0b"))[0].id == 1  # it answers from its old ID
    assert ask(bus, p.ping(1)) == [] and ask(bus, p.ping(11))[0].id == 11


def test_unknown_instructions_and_models_without_current():
    bus = bus_of(SimulatedServo(1, "XL430-W250"))
    assert ask(bus, p.Packet(1, 0x7F))[0].error == p.ERROR_INSTRUCTION
    assert ask(bus, p.write(1, 102, p.s16(5)))[0].error == p.ERROR_ACCESS  # the XL430 has no Goal Current
    assert ask(bus, p.write(1, 11, b"\x00"))[0].error == p.ERROR_DATA_RANGE  # nor current control
    assert ask(bus, p.read(1, 0, 2))[0].params == p.u16(1060)


def test_an_overheating_servo_shuts_down():
    servo = SimulatedServo(1, **{"Torque Enable": 1})
    bus = bus_of(servo)
    servo.temperature = 85.0
    bus.advance(0.01)
    assert servo["Hardware Error Status"] == ct.OVERHEATING_ERROR and not servo.torque
    assert ask(bus, p.ping(1))[0].error == p.ALERT_BIT


def test_an_input_voltage_error_alerts_without_shutting_down():
    servo = SimulatedServo(1, **{"Torque Enable": 1})
    bus = bus_of(servo)
    servo.input_voltage = 8.0
    bus.advance(0.01)
    assert servo["Hardware Error Status"] == ct.INPUT_VOLTAGE_ERROR and servo.torque  # not in the Shutdown mask


def test_a_silent_servo_hears_nothing():
    servo = SimulatedServo(1)
    servo.silent = True
    bus = bus_of(servo)
    assert ask(bus, p.write(1, 65, b"\x01")) == [] and servo["LED"] == 0


def test_random_drops_are_seeded():
    def drops(seed):
        servo = SimulatedServo(1, seed=seed)
        servo.drop_probability = 0.5
        bus = bus_of(servo)
        return [len(ask(bus, p.ping(1))) for _ in range(40)]

    assert drops(1) == drops(1) and 5 < drops(1).count(0) < 35


def test_factory_reset_keeps_what_its_option_says():
    servo = SimulatedServo(5, **{"Baud Rate": 5, "Return Delay Time": 0})
    bus = bus_of(servo)
    assert ask(bus, p.factory_reset(5, 0x02))[0].error == 0
    assert servo.id == 5 and servo["Baud Rate"] == 5 and servo["Return Delay Time"] == 250
    ask(bus, p.factory_reset(5, 0xFF))
    assert 1 in bus.servos and servo["Baud Rate"] == 1
