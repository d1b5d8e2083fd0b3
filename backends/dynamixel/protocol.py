"""DYNAMIXEL Protocol 2.0 packets as bytes and back: pure Python, no I/O.

An instruction packet (host to servo) and a status packet (servo to host) are

    FF FF FD 00 | ID | LEN_L LEN_H | INST | [ERR] | PARAMS... | CRC_L CRC_H

where LEN counts INST, ERR (status packets only), the parameters and the two CRC
bytes, all after byte stuffing: wherever FF FF FD occurs from INST to the last
parameter, an extra FD follows it on the wire, so that the header cannot appear
inside a packet. The CRC-16 (polynomial 0x8005) covers everything from the
first FF to the last parameter, stuffed. Multi-byte values are little-endian.

`Packet.encode()` and the builders make packets; `PacketReader` takes a byte
stream in any chunks and returns the packets in it, skipping garbage and
packets whose CRC does not match. For the two packets of every control cycle
there is a lean path, built once and used at each cycle: `SyncWriteFrames`
packs a SYNC_WRITE's values into a prebuilt frame, and `SyncReadReplies`
checks the answers to a SYNC_READ as one block of known size, without a
Packet each, and says when they are anything but the expected (the full
reader then takes them). Source: the ROBOTIS e-Manual, Protocol 2.0.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

# Instructions.
PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
REBOOT = 0x08
CLEAR = 0x10
STATUS = 0x55
SYNC_READ = 0x82
SYNC_WRITE = 0x83
BULK_READ = 0x92
BULK_WRITE = 0x93

INSTRUCTION_NAMES = {
    PING: "PING",
    READ: "READ",
    WRITE: "WRITE",
    REG_WRITE: "REG_WRITE",
    ACTION: "ACTION",
    FACTORY_RESET: "FACTORY_RESET",
    REBOOT: "REBOOT",
    CLEAR: "CLEAR",
    STATUS: "STATUS",
    SYNC_READ: "SYNC_READ",
    SYNC_WRITE: "SYNC_WRITE",
    BULK_READ: "BULK_READ",
    BULK_WRITE: "BULK_WRITE",
}

BROADCAST_ID = 0xFE
MAX_ID = 0xFC  # 0xFD and 0xFF are never IDs: they would look like the header

# The error byte of a status packet: bit 7 is the alert bit, bits 6..0 an error number.
ALERT_BIT = 0x80
ERROR_RESULT_FAIL = 1
ERROR_INSTRUCTION = 2
ERROR_CRC = 3
ERROR_DATA_RANGE = 4
ERROR_DATA_LENGTH = 5
ERROR_DATA_LIMIT = 6
ERROR_ACCESS = 7

ERROR_NAMES = {
    ERROR_RESULT_FAIL: "result fail",
    ERROR_INSTRUCTION: "instruction error",
    ERROR_CRC: "CRC error",
    ERROR_DATA_RANGE: "data range error",
    ERROR_DATA_LENGTH: "data length error",
    ERROR_DATA_LIMIT: "data limit error",
    ERROR_ACCESS: "access error",
}

HEADER = b"\xff\xff\xfd\x00"
_PATTERN = b"\xff\xff\xfd"

# The largest LEN a reader accepts (the SDK's buffers hold 1024 bytes); a larger
# one cannot be a real packet, so its header is taken for garbage.
MAX_LENGTH = 1024


class ProtocolError(ValueError):
    """A packet that cannot be built or decoded."""


def describe_error(error_byte: int) -> str:
    """The status error byte in words: 'ok', 'data range error', 'access error, alert'..."""
    number = error_byte & 0x7F
    if number == 0:
        words = "ok"
    else:
        words = ERROR_NAMES.get(number, f"unknown error {number}")
    if error_byte & ALERT_BIT:
        alert = "alert (hardware error: read Hardware Error Status)"
        words = alert if number == 0 else f"{words}, {alert}"
    return words


# --- CRC-16 -----------------------------------------------------------------


def _crc_of_byte(byte: int) -> int:
    crc = byte << 8
    for _ in range(8):
        crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
    return crc & 0xFFFF


_CRC_TABLE = tuple(_crc_of_byte(i) for i in range(256))


def crc16(data: bytes, crc: int = 0) -> int:
    """CRC-16 of the e-Manual: polynomial 0x8005, initial 0, no reflection (CRC-16/UMTS).
    crc: the CRC of the bytes before data, to go on from (a prefix computed once)."""
    for byte in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


# --- Byte stuffing -----------------------------------------------------------


def stuff(body: bytes) -> bytes:
    """The instruction-to-parameters region as sent: FD inserted after every FF FF FD."""
    out = bytearray()
    for byte in body:
        out.append(byte)
        # The two FFs before are always bytes of body: stuffing only ever adds FD.
        if byte == 0xFD and out[-3:] == _PATTERN:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """The region as meant: the FD after every FF FF FD on the wire removed.

    An FF FF FD followed by anything other than FD cannot come from `stuff`; it is
    kept as it is rather than refused.
    """
    out = bytearray()
    i = 0
    n = len(body)
    while i < n:
        out.append(body[i])
        if body[i] == 0xFD and i >= 2 and body[i - 2] == 0xFF and body[i - 1] == 0xFF and i + 1 < n and body[i + 1] == 0xFD:
            i += 1  # skip the stuffed FD
        i += 1
    return bytes(out)


# --- Little-endian values ------------------------------------------------------


def u8(value: int) -> bytes:
    return int(value).to_bytes(1, "little", signed=False)


def u16(value: int) -> bytes:
    return int(value).to_bytes(2, "little", signed=False)


def u32(value: int) -> bytes:
    return int(value).to_bytes(4, "little", signed=False)


def s16(value: int) -> bytes:
    return int(value).to_bytes(2, "little", signed=True)


def s32(value: int) -> bytes:
    return int(value).to_bytes(4, "little", signed=True)


def pack(value: int, size: int, signed: bool = False) -> bytes:
    """value as size little-endian bytes (OverflowError when it does not fit)."""
    return int(value).to_bytes(size, "little", signed=signed)


def unpack(data: bytes, signed: bool = False) -> int:
    """The little-endian integer of all of data."""
    return int.from_bytes(data, "little", signed=signed)


def unpack_u8(data: bytes, offset: int = 0) -> int:
    return data[offset]


def unpack_u16(data: bytes, offset: int = 0) -> int:
    return int.from_bytes(data[offset : offset + 2], "little")


def unpack_u32(data: bytes, offset: int = 0) -> int:
    return int.from_bytes(data[offset : offset + 4], "little")


def unpack_s16(data: bytes, offset: int = 0) -> int:
    return int.from_bytes(data[offset : offset + 2], "little", signed=True)


def unpack_s32(data: bytes, offset: int = 0) -> int:
    return int.from_bytes(data[offset : offset + 4], "little", signed=True)


# --- Packets -------------------------------------------------------------------


@dataclass(frozen=True)
class Packet:
    """One packet, unstuffed. error is the status error byte (status packets only)."""

    id: int
    instruction: int
    params: bytes = b""
    error: int = 0

    def __post_init__(self):
        if not 0 <= self.id <= BROADCAST_ID or self.id == 0xFD:
            raise ProtocolError(f"invalid packet ID {self.id}")
        if not 0 <= self.instruction <= 0xFF:
            raise ProtocolError(f"invalid instruction {self.instruction}")
        if not 0 <= self.error <= 0xFF:
            raise ProtocolError(f"invalid error byte {self.error}")
        if self.error and self.instruction != STATUS:
            raise ProtocolError("only a status packet has an error byte")
        object.__setattr__(self, "params", bytes(self.params))

    @property
    def is_status(self) -> bool:
        return self.instruction == STATUS

    def body(self) -> bytes:
        """INST, ERR (status packets) and the parameters, before stuffing."""
        head = bytes((self.instruction, self.error)) if self.is_status else bytes((self.instruction,))
        return head + self.params

    def encode(self) -> bytes:
        """The packet as sent on the wire: header, ID, LEN, stuffed body, CRC."""
        body = stuff(self.body())
        length = len(body) + 2
        if length > 0xFFFF:
            raise ProtocolError(f"packet too long ({length} bytes)")
        frame = HEADER + bytes((self.id,)) + u16(length) + body
        return frame + u16(crc16(frame))

    def __repr__(self) -> str:
        name = INSTRUCTION_NAMES.get(self.instruction, f"0x{self.instruction:02X}")
        error = f", error=0x{self.error:02X}" if self.is_status else ""
        return f"Packet(id={self.id}, {name}{error}, params={self.params.hex(' ')!r})"


def decode(frame: bytes) -> Packet:
    """The packet of exactly one frame from the wire; ProtocolError when it is not one."""
    reader = PacketReader()
    reader.feed(frame)
    packets = reader.packets()
    if len(packets) != 1 or reader.pending or reader.discarded or reader.crc_errors:
        raise ProtocolError(f"not one valid packet: {bytes(frame).hex(' ')}")
    return packets[0]


def wire_time(nbytes: int, baudrate: int) -> float:
    """Seconds nbytes take on the wire at baudrate (8N1: 10 bits a byte)."""
    return nbytes * 10.0 / baudrate


# --- Builders ------------------------------------------------------------------


def _check_id(servo_id: int, broadcast: bool = False) -> int:
    if 0 <= servo_id <= MAX_ID or (broadcast and servo_id == BROADCAST_ID):
        return servo_id
    raise ProtocolError(f"invalid servo ID {servo_id}")


def ping(servo_id: int) -> Packet:
    return Packet(_check_id(servo_id, broadcast=True), PING)


def read(servo_id: int, address: int, length: int) -> Packet:
    return Packet(_check_id(servo_id), READ, u16(address) + u16(length))


def write(servo_id: int, address: int, data: bytes) -> Packet:
    return Packet(_check_id(servo_id, broadcast=True), WRITE, u16(address) + bytes(data))


def reg_write(servo_id: int, address: int, data: bytes) -> Packet:
    return Packet(_check_id(servo_id, broadcast=True), REG_WRITE, u16(address) + bytes(data))


def action(servo_id: int = BROADCAST_ID) -> Packet:
    return Packet(_check_id(servo_id, broadcast=True), ACTION)


def reboot(servo_id: int) -> Packet:
    return Packet(_check_id(servo_id, broadcast=True), REBOOT)


def factory_reset(servo_id: int, option: int = 0x02) -> Packet:
    """option 0xFF resets all, 0x01 all but the ID, 0x02 all but the ID and baud rate."""
    return Packet(_check_id(servo_id, broadcast=True), FACTORY_RESET, bytes((option,)))


def sync_read(address: int, length: int, ids) -> Packet:
    """One status packet comes back from each ID, in the order given."""
    ids = [_check_id(i) for i in ids]
    return Packet(BROADCAST_ID, SYNC_READ, u16(address) + u16(length) + bytes(ids))


def sync_write(address: int, length: int, data_by_id: dict) -> Packet:
    """The same length bytes at address of every servo, in the order of the dict."""
    params = bytearray(u16(address) + u16(length))
    for servo_id, data in data_by_id.items():
        if len(data) != length:
            raise ProtocolError(f"sync write: {len(data)} bytes for ID {servo_id}, expected {length}")
        params += bytes((_check_id(servo_id),)) + bytes(data)
    return Packet(BROADCAST_ID, SYNC_WRITE, bytes(params))


def bulk_read(requests) -> Packet:
    """requests: (id, address, length) each; one status packet comes back from each, in order."""
    params = bytearray()
    for servo_id, address, length in requests:
        params += bytes((_check_id(servo_id),)) + u16(address) + u16(length)
    return Packet(BROADCAST_ID, BULK_READ, bytes(params))


def bulk_write(writes) -> Packet:
    """writes: (id, address, data) each."""
    params = bytearray()
    for servo_id, address, data in writes:
        params += bytes((_check_id(servo_id),)) + u16(address) + u16(len(data)) + bytes(data)
    return Packet(BROADCAST_ID, BULK_WRITE, bytes(params))


def status(servo_id: int, error: int = 0, params: bytes = b"") -> Packet:
    return Packet(_check_id(servo_id), STATUS, bytes(params), error)


# --- Parsing parameters of instruction packets (what a servo does with them) ----


def parse_sync_read(packet: Packet) -> tuple[int, int, list[int]]:
    """(address, length, ids) of a SYNC_READ."""
    p = packet.params
    if len(p) < 4:
        raise ProtocolError("sync read: too short")
    return unpack_u16(p, 0), unpack_u16(p, 2), list(p[4:])


def parse_sync_write(packet: Packet) -> tuple[int, int, dict[int, bytes]]:
    """(address, length, {id: data}) of a SYNC_WRITE."""
    p = packet.params
    if len(p) < 4:
        raise ProtocolError("sync write: too short")
    address, length = unpack_u16(p, 0), unpack_u16(p, 2)
    rest = p[4:]
    if len(rest) % (length + 1):
        raise ProtocolError("sync write: the data does not divide into (ID + length) blocks")
    blocks = [rest[i : i + length + 1] for i in range(0, len(rest), length + 1)]
    return address, length, {block[0]: bytes(block[1:]) for block in blocks}


def parse_bulk_read(packet: Packet) -> list[tuple[int, int, int]]:
    """[(id, address, length)] of a BULK_READ."""
    p = packet.params
    if len(p) % 5:
        raise ProtocolError("bulk read: the parameters do not divide into 5-byte blocks")
    return [(p[i], unpack_u16(p, i + 1), unpack_u16(p, i + 3)) for i in range(0, len(p), 5)]


def parse_bulk_write(packet: Packet) -> list[tuple[int, int, bytes]]:
    """[(id, address, data)] of a BULK_WRITE."""
    p = packet.params
    out = []
    i = 0
    while i < len(p):
        if i + 5 > len(p):
            raise ProtocolError("bulk write: truncated block")
        servo_id, address, length = p[i], unpack_u16(p, i + 1), unpack_u16(p, i + 3)
        data = p[i + 5 : i + 5 + length]
        if len(data) != length:
            raise ProtocolError("bulk write: truncated data")
        out.append((servo_id, address, bytes(data)))
        i += 5 + length
    return out


# --- The stream reader -----------------------------------------------------------


class PacketReader:
    """Packets out of a byte stream fed in any chunks.

    Bytes before a header are garbage (counted in `discarded`). A header whose ID
    or LEN cannot be real is garbage too. A frame whose CRC does not match is
    counted in `crc_errors` and skipped by one byte, so that a packet starting
    inside it (after a truncated one) is still found.
    """

    def __init__(self, max_length: int = MAX_LENGTH):
        self.max_length = max_length
        self.crc_errors = 0
        self.discarded = 0
        self._buffer = bytearray()
        self._ready: list[Packet] = []

    @property
    def pending(self) -> int:
        """Bytes held that are not yet a whole packet."""
        return len(self._buffer)

    def feed(self, data: bytes) -> None:
        self._buffer += data
        self._parse()

    def packets(self) -> list[Packet]:
        """The packets completed since the last call, in order."""
        ready, self._ready = self._ready, []
        return ready

    def clear(self) -> None:
        """Forget the bytes held (after a timeout, say); counters are kept."""
        self.discarded += len(self._buffer)
        self._buffer.clear()

    def _drop(self, n: int) -> None:
        del self._buffer[:n]
        self.discarded += n

    def _parse(self) -> None:
        buf = self._buffer
        while True:
            start = buf.find(HEADER)
            if start < 0:
                self._drop(len(buf) - _partial_header(buf))
                return
            if start:
                self._drop(start)
            outcome = self._frame_at(0)
            if outcome is None:  # incomplete
                if self._later_packet_proves_garbage():
                    continue
                return
            packet, size = outcome
            if packet is None:
                self._drop(1)
                continue
            del buf[:size]
            self._ready.append(packet)

    def _frame_at(self, start: int):
        """(packet, size) of a frame at start; (None, 0) when it is not one; None when incomplete."""
        buf = self._buffer
        if len(buf) - start < 7:
            return None
        servo_id = buf[start + 4]
        length = buf[start + 5] | buf[start + 6] << 8
        if servo_id in (0xFD, 0xFF) or not 3 <= length <= self.max_length:
            return None, 0
        size = 7 + length
        if len(buf) - start < size:
            return None
        frame = bytes(buf[start : start + size])
        if crc16(frame[:-2]) != unpack_u16(frame, size - 2):
            self.crc_errors += 1
            return None, 0
        body = unstuff(frame[7:-2])
        if body[0] == STATUS:
            if len(body) < 2:
                return None, 0
            return Packet(servo_id, STATUS, body[2:], body[1]), size
        return Packet(servo_id, body[0], body[1:]), size

    def _later_packet_proves_garbage(self) -> bool:
        # The frame at 0 waits for more bytes. If a whole valid packet already sits
        # after a later header, the frame at 0 was a fragment (a reply that lost
        # bytes): drop it now instead of waiting for bytes that will not come.
        buf = self._buffer
        later = buf.find(HEADER, 1)
        while later > 0:
            errors = self.crc_errors
            outcome = self._frame_at(later)
            self.crc_errors = errors
            if outcome is None:
                return False
            if outcome[0] is not None:
                self._drop(later)
                return True
            later = buf.find(HEADER, later + 1)
        return False


def _partial_header(buf: bytearray) -> int:
    """How many bytes at the end of buf could begin a header."""
    for n in (3, 2, 1):
        if len(buf) >= n and buf[-n:] == HEADER[:n]:
            return n
    return 0


# --- The packets of every control cycle, fast -------------------------------------------

# struct codes of a register value, by (size, signed): also the simulated servos' registers.
STRUCT_CODES = {(1, False): "B", (2, False): "H", (4, False): "I", (1, True): "b", (2, True): "h", (4, True): "i"}


class SyncWriteFrames:
    """SYNC_WRITEs of one register to the same servos, again and again (the goals of every cycle):
    the header, the address and the IDs are laid out once, and `frame(values)` packs the values
    into them. The bytes are those of `sync_write(...).encode()`, stuffing included."""

    def __init__(self, address: int, size: int, ids, signed: bool = False):
        self.address, self.size, self.signed = address, size, signed
        self.ids = [_check_id(i) for i in ids]
        self._struct = struct.Struct("<" + ("B" + STRUCT_CODES[size, signed]) * len(self.ids))
        self._args = [0] * (2 * len(self.ids))
        self._args[0::2] = self.ids
        self._start = bytes((SYNC_WRITE,)) + u16(address) + u16(size)  # the body up to the first ID
        self._head = HEADER + bytes((BROADCAST_ID,)) + u16(len(self._start) + self._struct.size + 2)
        self._crc = crc16(self._head + self._start)

    def frame(self, values) -> bytes:
        """The packet on the wire that writes values[k] to the k-th ID."""
        args = self._args
        args[1::2] = values
        try:
            blocks = self._struct.pack(*args)
        except struct.error:  # a value that does not fit: the builder says which, as it always did
            return self._general(values)
        if _PATTERN in blocks:  # the data needs stuffing (no goal of a joint's range does)
            return self._general(values)
        return self._head + self._start + blocks + u16(crc16(blocks, self._crc))

    def _general(self, values) -> bytes:
        data = {i: pack(v, self.size, self.signed) for i, v in zip(self.ids, values)}
        return sync_write(self.address, self.size, data).encode()


class SyncReadReplies:
    """The answers to one SYNC_READ asked again and again (the feedback of every cycle), read
    as one block: each servo's status packet has a known size, so all of them together have
    one, and `parse` checks the block against the headers it must have, without a Packet each.

    Anything unusual (a reply missing, short, late or corrupted, stray bytes, stuffed data, a
    servo refusing the read) makes `parse` return None: the caller then hands the bytes to a
    PacketReader, which sorts them out as it always has."""

    def __init__(self, address: int, length: int, ids):
        self.ids = [_check_id(i) for i in ids]
        self.length = length
        self.request = sync_read(address, length, self.ids)
        self.request_bytes = self.request.encode()
        self.packet_size = 11 + length  # header 4, ID, LEN 2, INST, ERR, the data, CRC 2
        self.size = self.packet_size * len(self.ids)
        # Each packet as three fields: up to INST (its header), ERR and the data, the CRC.
        self._layout = struct.Struct("<" + f"8s{1 + length}sH" * len(self.ids))
        self._heads = tuple(HEADER + bytes((i,)) + u16(length + 4) + bytes((STATUS,)) for i in self.ids)
        self._crcs = tuple(crc16(head) for head in self._heads)  # each packet's CRC that far

    def parse(self, data: bytes) -> list[tuple[int, bytes]] | None:
        """(error byte, data) of each servo in order, when data is exactly their status packets,
        unstuffed, with good CRCs; None otherwise."""
        if len(data) != self.size or data.count(_PATTERN) != len(self.ids):
            return None  # the count: a header and nothing else like one in each packet, so no stuffing
        fields = self._layout.unpack(data)
        bodies = fields[1::3]
        if fields[0::3] != self._heads or tuple(map(crc16, bodies, self._crcs)) != fields[2::3]:
            return None
        return [(body[0], body[1:]) for body in bodies]
