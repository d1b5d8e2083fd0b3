"""The DYNAMIXEL Protocol 2.0 codec: golden bytes, CRC, byte stuffing, the stream reader,
the control table's conversions, and a cross-check against dynamixel-sdk when it is installed.

The golden vectors are the worked examples of the ROBOTIS e-Manual's Protocol 2.0
page (each test names its example) and of the project's reference note
(shared/reference/dynamixel-serial.md §2.7), typed in by hand.
"""

from __future__ import annotations

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mciscript.backends.dynamixel import control_table as ct
from mciscript.backends.dynamixel import protocol as p


def hexbytes(text: str) -> bytes:
    return bytes.fromhex(text)


# --- Golden packets (e-Manual, Protocol 2.0, "Instruction Details") -------------

GOLDEN = [
    # Ping example 1: ID 1.
    (lambda: p.ping(1), "FF FF FD 00 01 03 00 01 19 4E"),
    # Ping example 2: broadcast.
    (lambda: p.ping(p.BROADCAST_ID), "FF FF FD 00 FE 03 00 01 31 42"),
    # Read: ID 1, Present Position (132), 4 bytes.
    (lambda: p.read(1, 132, 4), "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"),
    # Write: ID 1, Goal Position (116) = 512.
    (lambda: p.write(1, 116, p.u32(512)), "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"),
    # Reg Write: ID 1, Goal Velocity (104) = 200.
    (lambda: p.reg_write(1, 104, p.u32(200)), "FF FF FD 00 01 09 00 04 68 00 C8 00 00 00 AE 8E"),
    # Action: ID 1.
    (lambda: p.action(1), "FF FF FD 00 01 03 00 05 02 CE"),
    # Factory Reset: ID 1, option 0x01 (all but the ID).
    (lambda: p.factory_reset(1, 0x01), "FF FF FD 00 01 04 00 06 01 A1 E6"),
    # Reboot: ID 1.
    (lambda: p.reboot(1), "FF FF FD 00 01 03 00 08 2F 4E"),
    # Clear: ID 1, reset the multi-turn count.
    (lambda: p.Packet(1, p.CLEAR, hexbytes("01 44 58 4C 22")), "FF FF FD 00 01 08 00 10 01 44 58 4C 22 B1 DC"),
    # Sync Read: Present Position of IDs 1 and 2.
    (lambda: p.sync_read(132, 4, [1, 2]), "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"),
    # Sync Write: Goal Position of ID 1 = 150, ID 2 = 170.
    (
        lambda: p.sync_write(116, 4, {1: p.u32(150), 2: p.u32(170)}),
        "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87",
    ),
    # Reference §2.7: Sync Write Goal Position of ID 1 = 2048, ID 2 = 1024.
    (
        lambda: p.sync_write(116, 4, {1: p.u32(2048), 2: p.u32(1024)}),
        "FF FF FD 00 FE 11 00 83 74 00 04 00 01 00 08 00 00 02 00 04 00 00 98 4C",
    ),
    # Bulk Read: ID 1 Present Input Voltage (144, 2 bytes), ID 2 Present Temperature (146, 1).
    (
        lambda: p.bulk_read([(1, 144, 2), (2, 146, 1)]),
        "FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05",
    ),
    # Bulk Write: ID 1 Max Voltage Limit (32) = 160, ID 2 Temperature Limit (31) = 80.
    (
        lambda: p.bulk_write([(1, 32, p.u16(160)), (2, 31, p.u8(80))]),
        "FF FF FD 00 FE 10 00 93 01 20 00 02 00 A0 00 02 1F 00 01 00 50 B7 68",
    ),
    # Status packets: the Ping replies of IDs 1 and 2 (XM430-W210, model 1030, firmware 38).
    (lambda: p.status(1, 0, hexbytes("06 04 26")), "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"),
    (lambda: p.status(2, 0, hexbytes("06 04 26")), "FF FF FD 00 02 07 00 55 00 06 04 26 6F 6D"),
    # The Read reply: Present Position 166.
    (lambda: p.status(1, 0, p.u32(166)), "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"),
    # The Sync Read reply of ID 2: Present Position 2079.
    (lambda: p.status(2, 0, p.u32(2079)), "FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE"),
    # The Bulk Read replies: 11.9 V, 36 deg C.
    (lambda: p.status(1, 0, p.u16(119)), "FF FF FD 00 01 06 00 55 00 77 00 C3 69"),
    (lambda: p.status(2, 0, p.u8(36)), "FF FF FD 00 02 05 00 55 00 24 8B A9"),
    # The Write reply (no parameters).
    (lambda: p.status(1), "FF FF FD 00 01 04 00 55 00 A1 0C"),
]


@pytest.mark.parametrize("build,wire", GOLDEN, ids=[w[:40] for _, w in GOLDEN])
def test_golden_packets_encode_to_the_manual_bytes(build, wire):
    assert build().encode() == hexbytes(wire)


@pytest.mark.parametrize("build,wire", GOLDEN, ids=[w[:40] for _, w in GOLDEN])
def test_golden_bytes_decode_to_the_packet(build, wire):
    assert p.decode(hexbytes(wire)) == build()


def test_the_crc_is_crc16_umts():
    assert p.crc16(b"123456789") == 0xFEE8
    assert p.crc16(b"") == 0


@pytest.mark.parametrize("build,wire", GOLDEN, ids=[w[:40] for _, w in GOLDEN])
def test_the_crc_of_each_golden_packet_is_its_last_two_bytes(build, wire):
    frame = hexbytes(wire)
    assert p.crc16(frame[:-2]) == frame[-2] | frame[-1] << 8


def bitwise(data):
    """The CRC by its definition, a bit at a time."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_the_crc_table_matches_the_bitwise_definition():
    for data in (b"\x00", b"\xff", bytes(range(256)), b"\xff\xff\xfd\x00\x01\x03\x00\x01"):
        assert p.crc16(data) == bitwise(data)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=60), st.binary(max_size=12))
def test_the_crc_goes_on_from_the_crc_of_a_start(data, start):
    # The lean path goes on from the CRC of a header computed once: the same CRC as over the whole.
    assert p.crc16(data, p.crc16(start)) == p.crc16(start + data)
    assert p.crc16(start + data) == bitwise(start + data)


def test_status_packets_with_an_error_byte():
    access_alert = p.status(3, p.ERROR_ACCESS | p.ALERT_BIT).encode()
    packet = p.decode(access_alert)
    assert packet.error == 0x87 and packet.params == b""
    assert access_alert[7:9] == b"\x55\x87"


def test_describe_error():
    assert p.describe_error(0) == "ok"
    assert p.describe_error(p.ERROR_DATA_RANGE) == "data range error"
    assert p.describe_error(p.ERROR_ACCESS | p.ALERT_BIT).startswith("access error, alert")
    assert p.describe_error(p.ALERT_BIT).startswith("alert")
    assert p.describe_error(0x09) == "unknown error 9"
    for number, name in [(1, "result fail"), (2, "instruction error"), (3, "CRC error"), (5, "data length error"),
                         (6, "data limit error")]:
        assert p.describe_error(number) == name


def test_builders_refuse_what_cannot_be_sent():
    with pytest.raises(p.ProtocolError):
        p.read(p.BROADCAST_ID, 132, 4)  # a broadcast READ gets no reply
    with pytest.raises(p.ProtocolError):
        p.ping(0xFD)
    with pytest.raises(p.ProtocolError):
        p.sync_write(116, 4, {1: b"\x00\x00"})
    with pytest.raises(p.ProtocolError):
        p.sync_read(132, 4, [253])
    with pytest.raises(p.ProtocolError):
        p.Packet(1, p.WRITE, b"", error=1)


def test_little_endian_helpers():
    assert p.u16(0x1234) == b"\x34\x12"
    assert p.u32(2048) == b"\x00\x08\x00\x00"
    assert p.s32(-1) == b"\xff\xff\xff\xff"
    assert p.s16(-2) == b"\xfe\xff"
    assert p.unpack_s32(p.s32(-131073)) == -131073
    assert p.unpack_u32(b"\x00" + p.u32(7), 1) == 7
    assert p.unpack_s16(b"\xff\xff") == -1 and p.unpack_u16(b"\xff\xff") == 0xFFFF
    with pytest.raises(OverflowError):
        p.u8(256)


def test_instruction_parameters_parse_back():
    assert p.parse_sync_read(p.sync_read(126, 10, [2, 3, 9])) == (126, 10, [2, 3, 9])
    blocks = {2: p.u32(1), 9: p.u32(2)}
    assert p.parse_sync_write(p.sync_write(116, 4, blocks)) == (116, 4, blocks)
    assert p.parse_bulk_read(p.bulk_read([(1, 144, 2), (2, 146, 1)])) == [(1, 144, 2), (2, 146, 1)]
    writes = [(1, 32, p.u16(160)), (2, 31, p.u8(80))]
    assert p.parse_bulk_write(p.bulk_write(writes)) == writes
    with pytest.raises(p.ProtocolError):
        p.parse_sync_write(p.Packet(p.BROADCAST_ID, p.SYNC_WRITE, p.u16(116) + p.u16(4) + b"\x01\x00"))


# --- Byte stuffing --------------------------------------------------------------

STUFFING = [
    ("FF FF FD", "FF FF FD FD"),
    ("FF FF FD FD", "FF FF FD FD FD"),  # an FD already there still gets its own
    ("FF FF FF FD", "FF FF FF FD FD"),
    ("FF FF FD FF FF FD", "FF FF FD FD FF FF FD FD"),
    ("FF FF FD 00 FF FF FD", "FF FF FD FD 00 FF FF FD FD"),
    ("FF FD FF FD", "FF FD FF FD"),  # no FF FF FD
    ("FF FF FC FD", "FF FF FC FD"),
    ("FD FF FF", "FD FF FF"),  # FF FF at the end: nothing to stuff
    ("", ""),
]


@pytest.mark.parametrize("body,wire", STUFFING)
def test_stuffing_both_ways(body, wire):
    assert p.stuff(hexbytes(body)) == hexbytes(wire)
    assert p.unstuff(hexbytes(wire)) == hexbytes(body)


def test_the_reference_stuffing_vector():
    # Reference §2.2/§2.7: Goal Position -131073 is FF FF FD FF; LEN grows from 9 to 10.
    wire = p.write(1, 116, p.s32(-131073)).encode()
    assert wire == hexbytes("FF FF FD 00 01 0A 00 03 74 00 FF FF FD FD FF 23 E5")
    assert p.decode(wire) == p.write(1, 116, p.s32(-131073))


def test_stuffing_straddling_the_address_and_the_data():
    # Address 0xFFFF (FF FF) followed by a data byte FD.
    packet = p.write(1, 0xFFFF, b"\xfd\x00")
    wire = packet.encode()
    assert wire[5:7] == p.u16(3 + 4 + 1)
    assert wire[7:13] == hexbytes("03 FF FF FD FD 00")
    assert p.decode(wire) == packet


def test_stuffing_straddling_two_registers_of_one_servo():
    # One 12-byte SYNC_WRITE block 108..119: Profile Acceleration 0xFFFF0000 ends FF FF,
    # Profile Velocity 253 starts FD.
    block = p.u32(0xFFFF0000) + p.u32(253) + p.u32(2048)
    packet = p.sync_write(108, 12, {2: block, 3: p.u32(0) * 3})
    wire = packet.encode()
    unstuffed_length = 2 * (1 + 12) + 7
    assert p.unpack_u16(wire, 5) == unstuffed_length + 1
    assert hexbytes("FF FF FD FD 00 00 00") in wire
    assert p.decode(wire) == packet


def test_stuffing_in_a_status_packet():
    # rustypot's case (reference §2.2): Present Current -1 (FF FF), then a velocity byte FD.
    packet = p.status(7, 0, p.s16(-1) + p.u32(0xFD) + p.u32(2048))
    wire = packet.encode()
    assert hexbytes("55 00 FF FF FD FD 00 00 00") in wire
    assert p.decode(wire) == packet


def test_stuffing_at_the_end_of_the_parameters():
    packet = p.write(1, 116, b"\x00\xff\xff\xfd")
    wire = packet.encode()
    assert wire[-4:-2] == b"\xfd\xfd"  # the stuffed FD right before the CRC
    assert p.decode(wire) == packet


def test_the_crc_is_not_stuffed():
    # Parameters ending FF FF with a CRC whose low byte is FD: nothing is inserted.
    for last in range(256):
        packet = p.write(1, 116, bytes((last, 0x00, 0xFF, 0xFF)))
        wire = packet.encode()
        if wire[-2] == 0xFD:
            break
    else:
        pytest.fail("no such packet found")
    assert p.unpack_u16(wire, 5) == 9
    assert p.decode(wire) == packet


def _bodies():
    return st.lists(st.sampled_from([0xFF, 0xFD, 0x00, 0x55, 0xFE]), max_size=40).map(bytes)


@settings(max_examples=300, deadline=None)
@given(_bodies())
def test_unstuff_inverts_stuff(body):
    stuffed = p.stuff(body)
    assert p.unstuff(stuffed) == body
    assert p.HEADER not in stuffed
    assert len(stuffed) == len(body) + body.count(b"\xff\xff\xfd")


# --- The reader -------------------------------------------------------------------

PING_REPLY = p.status(1, 0, hexbytes("06 04 26"))
READ_REPLY = p.status(2, 0, p.u32(2079))


def test_the_reader_takes_bytes_one_at_a_time():
    reader = p.PacketReader()
    wire = PING_REPLY.encode() + READ_REPLY.encode()
    seen = []
    for i in range(len(wire)):
        reader.feed(wire[i : i + 1])
        seen += reader.packets()
    assert seen == [PING_REPLY, READ_REPLY]
    assert reader.pending == 0 and reader.discarded == 0


def test_the_reader_holds_an_incomplete_packet():
    reader = p.PacketReader()
    wire = READ_REPLY.encode()
    reader.feed(wire[:2])
    assert reader.packets() == [] and reader.pending == 2
    reader.feed(wire[2:9])
    assert reader.packets() == [] and reader.pending == 9
    reader.feed(wire[9:])
    assert reader.packets() == [READ_REPLY] and reader.pending == 0


def test_the_reader_resynchronises_after_garbage():
    reader = p.PacketReader()
    reader.feed(b"\x00\x12\xff\xfd\xff\xff" + PING_REPLY.encode() + b"\xfd\x00\x01" + READ_REPLY.encode())
    assert reader.packets() == [PING_REPLY, READ_REPLY]
    assert reader.discarded == 9


def test_a_crc_mismatch_is_counted_and_skipped():
    reader = p.PacketReader()
    bad = bytearray(PING_REPLY.encode())
    bad[-1] ^= 0x01
    reader.feed(bytes(bad) + READ_REPLY.encode())
    assert reader.packets() == [READ_REPLY]
    assert reader.crc_errors == 1


def test_a_corrupted_byte_inside_a_packet_is_a_crc_error():
    reader = p.PacketReader()
    bad = bytearray(READ_REPLY.encode())
    bad[9] ^= 0x40  # a data byte
    reader.feed(bytes(bad))
    assert reader.packets() == [] and reader.crc_errors == 1


def test_a_truncated_packet_does_not_hide_the_next_one():
    # A reply that lost two bytes on the line, followed by a whole reply: the reader
    # does not wait for bytes of the first that will never come.
    reader = p.PacketReader()
    first = PING_REPLY.encode()
    reader.feed(first[:8] + first[10:] + READ_REPLY.encode())
    assert reader.packets() == [READ_REPLY]


def test_a_length_too_large_for_the_protocol_is_garbage():
    reader = p.PacketReader()
    reader.feed(hexbytes("FF FF FD 00 01 FF FF 55 00") + PING_REPLY.encode())
    assert reader.packets() == [PING_REPLY]
    assert reader.crc_errors == 0


@pytest.mark.parametrize("bad_id", [0xFD, 0xFF])
def test_a_header_with_an_impossible_id_is_garbage(bad_id):
    reader = p.PacketReader()
    reader.feed(bytes((0xFF, 0xFF, 0xFD, 0x00, bad_id, 0x03, 0x00)) + PING_REPLY.encode())
    assert reader.packets() == [PING_REPLY]


def test_stuffed_data_never_looks_like_a_header():
    # The data FF FF FD 00 goes out as FF FF FD FD 00; after a CRC error the reader
    # rescans those bytes and must not start a packet inside them.
    packet = p.status(1, 0, hexbytes("FF FF FD 00 01 03 00 01"))
    bad = bytearray(packet.encode())
    bad[-1] ^= 0xFF
    reader = p.PacketReader()
    reader.feed(bytes(bad) + PING_REPLY.encode())
    assert reader.packets() == [PING_REPLY]
    assert reader.crc_errors == 1


def test_decode_refuses_anything_but_one_packet():
    with pytest.raises(p.ProtocolError):
        p.decode(PING_REPLY.encode()[:-1])
    with pytest.raises(p.ProtocolError):
        p.decode(PING_REPLY.encode() * 2)


def test_clear_forgets_a_partial_packet():
    reader = p.PacketReader()
    reader.feed(PING_REPLY.encode()[:6])
    reader.clear()
    reader.feed(READ_REPLY.encode())
    assert reader.packets() == [READ_REPLY] and reader.pending == 0


_IDS = st.integers(0, p.MAX_ID)
_PARAMS = st.lists(st.sampled_from([0xFF, 0xFD, 0x00, 0x55, 0x01, 0x80]), max_size=30).map(bytes) | st.binary(max_size=30)
_INSTRUCTION_PACKETS = st.builds(
    p.Packet, st.one_of(_IDS, st.just(p.BROADCAST_ID)), st.sampled_from(sorted(p.INSTRUCTION_NAMES.keys() - {p.STATUS})), _PARAMS
)
_STATUS_PACKETS = st.builds(p.status, _IDS, st.integers(0, 255), _PARAMS)
_PACKETS = st.one_of(_INSTRUCTION_PACKETS, _STATUS_PACKETS)
_GARBAGE = st.binary(max_size=8).map(lambda b: bytes(x for x in b if x != 0xFF))  # no false headers


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(_GARBAGE, _PACKETS), min_size=1, max_size=5), st.integers(1, 17))
def test_encoded_packets_come_back_through_the_reader(items, chunk):
    wire = b"".join(garbage + packet.encode() for garbage, packet in items)
    reader = p.PacketReader()
    seen = []
    for i in range(0, len(wire), chunk):
        reader.feed(wire[i : i + chunk])
        seen += reader.packets()
    assert seen == [packet for _, packet in items]
    assert reader.crc_errors == 0 and reader.pending == 0


@settings(max_examples=200, deadline=None)
@given(_PACKETS)
def test_decode_inverts_encode(packet):
    assert p.decode(packet.encode()) == packet


def test_wire_time():
    # Reference §2.7: the 24-byte SYNC_WRITE takes 240 us at 1 Mbps.
    assert p.wire_time(24, 1_000_000) == pytest.approx(240e-6)


# --- The control table -------------------------------------------------------------


def test_the_registers_the_backend_needs():
    expect = {
        "Model Number": (0, 2, "R", "EEPROM"),
        "ID": (7, 1, "RW", "EEPROM"),
        "Baud Rate": (8, 1, "RW", "EEPROM"),
        "Return Delay Time": (9, 1, "RW", "EEPROM"),
        "Drive Mode": (10, 1, "RW", "EEPROM"),
        "Operating Mode": (11, 1, "RW", "EEPROM"),
        "Homing Offset": (20, 4, "RW", "EEPROM"),
        "Max Position Limit": (48, 4, "RW", "EEPROM"),
        "Min Position Limit": (52, 4, "RW", "EEPROM"),
        "Shutdown": (63, 1, "RW", "EEPROM"),
        "Torque Enable": (64, 1, "RW", "RAM"),
        "Status Return Level": (68, 1, "RW", "RAM"),
        "Hardware Error Status": (70, 1, "R", "RAM"),
        "Position P Gain": (84, 2, "RW", "RAM"),
        "Bus Watchdog": (98, 1, "RW", "RAM"),
        "Goal Current": (102, 2, "RW", "RAM"),
        "Profile Acceleration": (108, 4, "RW", "RAM"),
        "Profile Velocity": (112, 4, "RW", "RAM"),
        "Goal Position": (116, 4, "RW", "RAM"),
        "Moving": (122, 1, "R", "RAM"),
        "Present Current": (126, 2, "R", "RAM"),
        "Present Velocity": (128, 4, "R", "RAM"),
        "Present Position": (132, 4, "R", "RAM"),
        "Present Input Voltage": (144, 2, "R", "RAM"),
        "Present Temperature": (146, 1, "R", "RAM"),
    }
    for name, value in expect.items():
        assert tuple(ct.CONTROL_TABLE[name]) == value, name


def test_registers_do_not_overlap():
    fields = sorted(ct.CONTROL_TABLE.values())
    for a, b in zip(fields, fields[1:]):
        assert a.address + a.size <= b.address


def test_the_contiguous_blocks():
    assert ct.span(ct.FEEDBACK_BLOCK) == (126, 10)
    assert ct.span(ct.PROFILE_AND_GOAL_BLOCK) == (108, 12)
    data = p.s16(-3) + p.s32(-20) + p.s32(3000)
    assert ct.split(ct.FEEDBACK_BLOCK, data) == {"Present Current": -3, "Present Velocity": -20, "Present Position": 3000}
    with pytest.raises(ValueError):
        ct.span(("Torque Enable", "Goal Position"))


def test_signed_registers():
    assert ct.decode("Present Position", p.s32(-5)) == -5
    assert ct.decode("Bus Watchdog", b"\xff") == -1
    assert ct.decode("Model Number", p.u16(1020)) == 1020
    assert ct.encode("Goal Current", -200) == p.s16(-200)


def test_model_numbers():
    numbers = {name: model.number for name, model in ct.MODELS.items()}
    assert numbers == {"XM430-W350": 1020, "XM430-W210": 1030, "XH430-V350": 1040, "XL430-W250": 1060, "XM540-W270": 1120}
    assert ct.model_name(1120) == "XM540-W270" and ct.model_name(7) == "unknown model 7"
    assert not ct.MODELS["XL430-W250"].has("Goal Current")


def test_hardware_error_bits_and_baud_codes():
    assert ct.hardware_errors(0b110101) == ["input voltage", "overheating", "electrical shock", "overload"]
    assert ct.hardware_errors(ct.MOTOR_ENCODER_ERROR) == ["motor encoder"]
    assert ct.DEFAULT_SHUTDOWN == 52
    assert ct.baud_code(3_000_000) == 5 and ct.BAUD_RATES[3] == 1_000_000 and ct.BAUD_RATES[7] == 4_500_000
    with pytest.raises(ValueError):
        ct.baud_code(38400)


def test_unit_conversions():
    assert ct.counts_to_degrees(2048) == 0.0
    assert ct.counts_to_degrees(3072) == pytest.approx(90.0)  # RT: 3072 -> pi/2
    assert ct.counts_to_degrees(1024, direction=-1) == pytest.approx(90.0)
    assert ct.degrees_to_counts(-90.0) == 1024
    assert ct.degrees_to_counts(ct.counts_to_degrees(1234, 2000, -1), 2000, -1) == 1234
    assert ct.DEGREES_PER_COUNT == pytest.approx(0.088, abs=1e-3)
    assert ct.velocity_to_deg_s(100) == pytest.approx(137.4)
    assert ct.deg_s_to_velocity(137.4) == 100
    assert ct.current_to_ma(200) == pytest.approx(538.0)
    assert ct.ma_to_current(538.0, "XM540-W270") == 200
    with pytest.raises(ValueError):
        ct.current_to_ma(1, "XL430-W250")
    assert ct.bus_watchdog_value(0.1) == 5
    with pytest.raises(ValueError):
        ct.bus_watchdog_value(3.0)


# --- Cross-check against dynamixel-sdk (a test-only dependency) ---------------------
#
# The SDK's Python TX stuffing does not work (reference §4), so only packets whose
# body holds no FF FF FD are compared; stuffing is covered by the vectors above.


class _CapturePort:
    """Enough of the SDK's PortHandler: records what is written, serves queued replies."""

    def __init__(self, replies: bytes = b""):
        self.is_using = False
        self.written = b""
        self.replies = bytearray(replies)
        self.baudrate = 1_000_000

    def clearPort(self):
        pass

    def writePort(self, packet):
        self.written += bytes(packet)
        return len(packet)

    def readPort(self, length):
        data = bytes(self.replies[:length])
        del self.replies[:length]
        return data

    def setPacketTimeout(self, packet_length):
        pass

    def setPacketTimeoutMillis(self, msec):
        pass

    def isPacketTimeout(self):
        return not self.replies

    def getBaudRate(self):
        return self.baudrate


def _sdk():
    sdk = pytest.importorskip("dynamixel_sdk")
    return sdk.Protocol2PacketHandler()


def _unstuffable(packet: p.Packet) -> bool:
    return b"\xff\xff\xfd" in packet.body()


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=64))
def test_sdk_crc_agrees(data):
    handler = _sdk()
    assert handler.updateCRC(0, list(data), len(data)) == p.crc16(data)


_ADDRESSES = st.integers(0, 661)
_DATA = st.binary(min_size=1, max_size=8)


@settings(max_examples=60, deadline=None)
@given(_IDS, _ADDRESSES, _DATA, st.integers(1, 64))
def test_sdk_sends_the_same_single_servo_packets(servo_id, address, data, length):
    handler = _sdk()
    cases = [
        (lambda port: handler.ping(port, servo_id), p.ping(servo_id)),
        (lambda port: handler.readTx(port, servo_id, address, length), p.read(servo_id, address, length)),
        (lambda port: handler.writeTxOnly(port, servo_id, address, len(data), list(data)), p.write(servo_id, address, data)),
        (
            lambda port: handler.regWriteTxOnly(port, servo_id, address, len(data), list(data)),
            p.reg_write(servo_id, address, data),
        ),
        (lambda port: handler.action(port, servo_id), p.action(servo_id)),
        (lambda port: handler.reboot(port, servo_id), p.reboot(servo_id)),
        (lambda port: handler.factoryReset(port, servo_id, 0x02), p.factory_reset(servo_id, 0x02)),
    ]
    _assert_sdk_sends_our_bytes(cases)


def _assert_sdk_sends_our_bytes(cases):
    """Each (send, packet): what the SDK writes to the port is our encoding of packet (unstuffable ones skipped)."""
    for send, packet in cases:
        if _unstuffable(packet):
            continue
        port = _CapturePort()
        send(port)
        assert port.written == packet.encode(), packet


@settings(max_examples=60, deadline=None)
@given(st.lists(_IDS, min_size=1, max_size=8, unique=True), _ADDRESSES, st.integers(1, 4), st.data())
def test_sdk_sends_the_same_group_packets(ids, address, length, data):
    handler = _sdk()
    blocks = {i: data.draw(st.binary(min_size=length, max_size=length)) for i in ids}
    lengths = {i: data.draw(st.integers(1, 8)) for i in ids}
    flat_sync_write = [b for i in ids for b in bytes((i,)) + blocks[i]]
    bulk_read_params = [b for i in ids for b in bytes((i,)) + p.u16(address) + p.u16(lengths[i])]
    bulk_write_params = [b for i in ids for b in bytes((i,)) + p.u16(address) + p.u16(length) + blocks[i]]
    cases = [
        (lambda port: handler.syncReadTx(port, address, length, list(ids), len(ids), False), p.sync_read(address, length, ids)),
        (
            lambda port: handler.syncWriteTxOnly(port, address, length, flat_sync_write, len(flat_sync_write)),
            p.sync_write(address, length, blocks),
        ),
        (
            lambda port: handler.bulkReadTx(port, bulk_read_params, len(bulk_read_params), False),
            p.bulk_read([(i, address, lengths[i]) for i in ids]),
        ),
        (
            lambda port: handler.bulkWriteTxOnly(port, bulk_write_params, len(bulk_write_params)),
            p.bulk_write([(i, address, blocks[i]) for i in ids]),
        ),
    ]
    _assert_sdk_sends_our_bytes(cases)


@settings(max_examples=60, deadline=None)
@given(_IDS, st.integers(0, 255), st.binary(min_size=1, max_size=12))
def test_sdk_reads_our_status_packets(servo_id, error, data):
    handler = _sdk()
    packet = p.status(servo_id, error, data)
    assume(not _unstuffable(packet))  # the SDK's de-stuffing is not reliable either
    port = _CapturePort(b"\x00\x17" + packet.encode())  # with a little garbage before
    got, result, got_error = handler.readRx(port, servo_id, len(data))
    assert result == 0  # COMM_SUCCESS
    assert bytes(got) == data and got_error == error


def test_sdk_pings_through_our_status_packet():
    handler = _sdk()
    port = _CapturePort(p.status(1, 0, hexbytes("06 04 26")).encode())
    model, result, error = handler.ping(port, 1)
    assert (model, result, error) == (1030, 0, 0)
    assert port.written == hexbytes("FF FF FD 00 01 03 00 01 19 4E")
