"""Dynamixel Protocol 1.0 and 2.0 packets: pure encode/decode, shared by the driver and the emulator.

Protocol 1.0: ``FF FF ID LEN INST|ERR P.. CHK`` with ``CHK = ~(ID+LEN+INST+ΣP) & 0xFF``.
Protocol 2.0: ``FF FF FD 00 ID LEN_L LEN_H INST [ERR] P.. CRC_L CRC_H``; status packets carry INST 0x55 then ERR. The
CRC (CRC-16/BUYPASS) covers the stuffed packet; stuffing inserts an ``FD`` after every ``FF FF FD`` from INST on.

Packets are the same shape in both directions, so one :class:`StreamDecoder` serves the host (reading status packets)
and the emulated servo (reading instruction packets). It never raises on bad input: it reports garbage bytes and bad
checks as :class:`BadPacket` items and resynchronises on the next header.
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from ..errors import ProtocolError

BROADCAST_ID = 0xFE
MAX_ID = {1: 0xFD, 2: 0xFC}  # highest unicast id per protocol
HEADER1 = b"\xff\xff"
HEADER2 = b"\xff\xff\xfd\x00"
MAX_LEN_2 = 1024  # longest LEN the SDK accepts; a larger one is taken as a false header


class Inst(enum.IntEnum):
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
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


#: instructions that exist only under Protocol 2.0 (MX-28 1.0 firmware also lacks SYNC_READ)
PROTOCOL2_ONLY = frozenset({Inst.REBOOT, Inst.CLEAR, Inst.STATUS, Inst.SYNC_READ, Inst.FAST_SYNC_READ,
                            Inst.BULK_WRITE, Inst.FAST_BULK_READ})

# FACTORY_RESET options (2.0)
RESET_ALL = 0xFF
RESET_EXCEPT_ID = 0x01
RESET_EXCEPT_ID_BAUD = 0x02
# CLEAR's fixed parameters (2.0): option 0x01 = clear multi-turn, then the key 'DXL"'
CLEAR_MULTI_TURN = bytes((0x01, 0x44, 0x58, 0x4C, 0x22))


# --- status errors ----------------------------------------------------------------------------------------------

class Error1(enum.IntFlag):
    """Protocol 1.0 status error bitfield."""

    INPUT_VOLTAGE = 0x01
    ANGLE_LIMIT = 0x02
    OVERHEATING = 0x04
    RANGE = 0x08
    CHECKSUM = 0x10
    OVERLOAD = 0x20
    INSTRUCTION = 0x40


class Error2(enum.IntEnum):
    """Protocol 2.0 status error numbers (bits 6..0 of ERR)."""

    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7


ALERT_BIT = 0x80  # 2.0: the device has a hardware error; read Hardware Error Status

_ERROR2_TEXT = {
    Error2.RESULT_FAIL: "result fail (the instruction could not be processed)",
    Error2.INSTRUCTION: "instruction error (undefined instruction, or ACTION without REG_WRITE)",
    Error2.CRC: "CRC error (the packet's CRC did not match)",
    Error2.DATA_RANGE: "data range error (value outside the item's range)",
    Error2.DATA_LENGTH: "data length error (shorter than the item)",
    Error2.DATA_LIMIT: "data limit error (value outside the item's limit)",
    Error2.ACCESS: "access error (read-only item, EEPROM with torque on, or undefined address)",
}
_ERROR1_TEXT = {
    Error1.INPUT_VOLTAGE: "input voltage out of range",
    Error1.ANGLE_LIMIT: "goal position outside the angle limits",
    Error1.OVERHEATING: "overheating",
    Error1.RANGE: "instruction parameter out of range",
    Error1.CHECKSUM: "checksum error",
    Error1.OVERLOAD: "overload (load exceeds the torque limit)",
    Error1.INSTRUCTION: "undefined instruction (or ACTION without REG_WRITE)",
}


def describe_error(protocol: int, error: int) -> str:
    """Human-readable text of a status ERR byte ('' when it reports nothing)."""
    if protocol == 1:
        return ", ".join(t for bit, t in _ERROR1_TEXT.items() if error & bit)
    parts = []
    num = error & 0x7F
    if num:
        try:
            parts.append(_ERROR2_TEXT[Error2(num)])
        except ValueError:
            parts.append(f"unknown error number {num}")
    if error & ALERT_BIT:
        parts.append("alert (hardware error: read 'hardware_error_status')")
    return ", ".join(parts)


def is_command_error(protocol: int, error: int) -> bool:
    """True when ERR says the instruction was rejected (as opposed to a hardware alert that came with a valid answer)."""
    if protocol == 1:
        return bool(error & (Error1.ANGLE_LIMIT | Error1.RANGE | Error1.CHECKSUM | Error1.INSTRUCTION))
    return bool(error & 0x7F)


# --- checks -----------------------------------------------------------------------------------------------------

def checksum1(body: bytes) -> int:
    """Protocol 1.0 checksum over ID, LEN, INST/ERR and the params."""
    return (~sum(body)) & 0xFF


def _make_crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _make_crc_table()


def crc16(data: bytes, crc: int = 0) -> int:
    """CRC-16/BUYPASS (poly 0x8005, init 0, not reflected), as Protocol 2.0 uses it."""
    for b in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(prefix: bytes, body: bytes) -> bytes:
    """Insert an ``FD`` after each ``FF FF FD`` that ends inside ``body`` (INST onwards). ``prefix`` is what precedes
    ``body`` in the packet, so a pattern straddling LEN and INST is found as the SDK finds it."""
    out = bytearray()
    hist = bytearray(prefix[-2:])
    for b in body:
        out.append(b)
        if b == 0xFD and len(hist) >= 2 and hist[-1] == 0xFF and hist[-2] == 0xFF:
            out.append(0xFD)
        hist.append(b)
        del hist[:-2]
    return bytes(out)


def unstuff(prefix: bytes, body: bytes) -> bytes:
    """Undo :func:`stuff`: drop the ``FD`` that follows each ``FF FF FD``."""
    out = bytearray()
    hist = bytearray(prefix[-3:])
    skip = False
    for b in body:
        if skip:
            skip = False
            if b == 0xFD:
                hist.append(b)
                del hist[:-3]
                continue
        out.append(b)
        hist.append(b)
        del hist[:-3]
        if b == 0xFD and len(hist) >= 3 and hist[-2] == 0xFF and hist[-3] == 0xFF:
            skip = True
    return bytes(out)


# --- packets ----------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Packet:
    """One decoded packet. ``instruction`` is the INST byte (``Inst.STATUS`` for a 2.0 status packet; under 1.0,
    where a status looks like an instruction, the decoder's ``status`` flag decides). ``error`` is set for status
    packets. ``params`` are unstuffed."""

    protocol: int
    id: int
    instruction: int
    params: bytes
    error: int | None = None

    @property
    def is_status(self) -> bool:
        return self.error is not None


@dataclass(frozen=True)
class BadPacket:
    """Bytes that did not form a valid packet. ``reason`` is "garbage" (bytes before a header) or "checksum"; a
    packet that failed its check still names the ``id`` it claimed, so a servo can answer with a checksum error."""

    reason: str
    raw: bytes
    id: int | None = None


def encode_instruction(protocol: int, servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    _check_id(protocol, servo_id)
    if protocol == 1:
        if instruction in PROTOCOL2_ONLY:
            raise ProtocolError(f"instruction 0x{instruction:02X} does not exist in Protocol 1.0")
        return _frame1(servo_id, instruction, params)
    if protocol == 2:
        return _frame2(servo_id, bytes((instruction,)) + params)
    raise ProtocolError(f"unknown Dynamixel protocol {protocol!r}; use 1 or 2")


def encode_status(protocol: int, servo_id: int, error: int, params: bytes = b"") -> bytes:
    if not 0 <= error <= 0xFF:
        raise ProtocolError(f"status error byte {error} outside 0..255")
    if protocol == 1:
        return _frame1(servo_id, error, params)
    return _frame2(servo_id, bytes((Inst.STATUS, error)) + params)


def _check_id(protocol: int, servo_id: int) -> None:
    hi = MAX_ID.get(protocol, 0xFC)
    if not (0 <= servo_id <= hi or servo_id == BROADCAST_ID):
        raise ProtocolError(f"servo id {servo_id} outside 0..{hi} (or broadcast 0xFE) for Protocol {protocol}.0")


def _frame1(servo_id: int, code: int, params: bytes) -> bytes:
    if len(params) > 253:
        raise ProtocolError(f"Protocol 1.0 packet too long ({len(params)} params, at most 253)")
    body = bytes((servo_id, len(params) + 2, code)) + params
    return HEADER1 + body + bytes((checksum1(body),))


def _frame2(servo_id: int, body: bytes) -> bytes:
    # as the SDK does: look for FF FF FD against the unstuffed LEN, then LEN counts the stuffed body plus the CRC
    prefix = HEADER2 + bytes((servo_id,))
    stuffed = stuff(prefix + struct.pack("<H", len(body) + 2), body)
    pkt = prefix + struct.pack("<H", len(stuffed) + 2) + stuffed
    return pkt + struct.pack("<H", crc16(pkt))


class StreamDecoder:
    """Incremental decoder. ``feed`` bytes as they arrive and get every complete item found so far.

    ``status`` says what 1.0 packets are (status from a servo, or instructions from a host): under 1.0 the byte after
    LEN is ERR in one direction and INST in the other. Counters: ``packets``, ``garbage_bytes``, ``bad_checks``.
    """

    def __init__(self, protocol: int, *, status: bool) -> None:
        if protocol not in (1, 2):
            raise ProtocolError(f"unknown Dynamixel protocol {protocol!r}; use 1 or 2")
        self.protocol = protocol
        self.status = status
        self._buf = bytearray()
        self.packets = 0
        self.garbage_bytes = 0
        self.bad_checks = 0

    def reset(self) -> None:
        self._buf.clear()

    @property
    def pending(self) -> int:
        return len(self._buf)

    def feed(self, data: bytes) -> list[Packet | BadPacket]:
        self._buf += data
        out: list[Packet | BadPacket] = []
        step = self._step1 if self.protocol == 1 else self._step2
        while True:
            item = step()
            if item is None:
                break
            if isinstance(item, BadPacket):
                if item.reason == "garbage":
                    self.garbage_bytes += len(item.raw)
                else:
                    self.bad_checks += 1
            else:
                self.packets += 1
            out.append(item)
        return out

    def _skip_to_header(self, header: bytes) -> BadPacket | None:
        i = self._buf.find(header)
        if i < 0:  # keep a tail that could be the start of a header
            keep = len(header) - 1
            while keep and not header.startswith(bytes(self._buf[len(self._buf) - keep:])):
                keep -= 1
            i = len(self._buf) - keep
        if i > 0:
            raw = bytes(self._buf[:i])
            del self._buf[:i]
            return BadPacket("garbage", raw)
        return None

    def _drop_one(self) -> BadPacket:
        raw = bytes(self._buf[:1])
        del self._buf[:1]
        return BadPacket("garbage", raw)

    def _step1(self) -> Packet | BadPacket | None:
        junk = self._skip_to_header(HEADER1)
        if junk is not None:
            return junk
        buf = self._buf
        if len(buf) < 4:
            return None
        sid, length = buf[2], buf[3]
        if sid == 0xFF or length < 2:  # FF FF FF ...: the header starts one byte later; LEN < 2 is impossible
            return self._drop_one()
        total = length + 4
        if len(buf) < total:
            return None
        pkt = bytes(buf[:total])
        if checksum1(pkt[2:-1]) != pkt[-1]:
            del buf[:2]  # skip this header only: the next one may sit inside the corrupted bytes
            return BadPacket("checksum", pkt, sid)
        del buf[:total]
        code, params = pkt[4], pkt[5:-1]
        if self.status:
            return Packet(1, sid, 0, params, error=code)
        return Packet(1, sid, code, params)

    def _step2(self) -> Packet | BadPacket | None:
        junk = self._skip_to_header(HEADER2[:3])
        if junk is not None:
            return junk
        buf = self._buf
        if len(buf) < 7:
            return None
        sid = buf[4]
        length = buf[5] | (buf[6] << 8)
        if buf[3] != 0x00 or sid == 0xFF or sid > BROADCAST_ID or length < 3 or length > MAX_LEN_2:
            return self._drop_one()
        total = length + 7
        if len(buf) < total:
            return None
        pkt = bytes(buf[:total])
        if crc16(pkt[:-2]) != (pkt[-2] | (pkt[-1] << 8)):
            del buf[:3]
            return BadPacket("checksum", pkt, sid)
        del buf[:total]
        body = unstuff(pkt[:7], pkt[7:-2])
        inst = body[0]
        if inst == Inst.STATUS:
            if len(body) < 2:
                return BadPacket("checksum", pkt, sid)  # a status without ERR cannot be valid
            return Packet(2, sid, inst, body[2:], error=body[1])
        return Packet(2, sid, inst, body[1:])


# --- instruction parameters ---------------------------------------------------------------------------------------

def _addr_len(protocol: int, address: int, length: int) -> bytes:
    if protocol == 1:
        if not (0 <= address <= 0xFF and 0 <= length <= 0xFF):
            raise ProtocolError(f"Protocol 1.0 address/length must fit one byte (got {address}, {length})")
        return bytes((address, length))
    if not (0 <= address <= 0xFFFF and 0 <= length <= 0xFFFF):
        raise ProtocolError(f"Protocol 2.0 address/length must fit two bytes (got {address}, {length})")
    return struct.pack("<HH", address, length)


def _addr(protocol: int, address: int) -> bytes:
    if protocol == 1:
        if not 0 <= address <= 0xFF:
            raise ProtocolError(f"Protocol 1.0 address must fit one byte (got {address})")
        return bytes((address,))
    if not 0 <= address <= 0xFFFF:
        raise ProtocolError(f"Protocol 2.0 address must fit two bytes (got {address})")
    return struct.pack("<H", address)


def read_params(protocol: int, address: int, length: int) -> bytes:
    return _addr_len(protocol, address, length)


def write_params(protocol: int, address: int, data: bytes) -> bytes:
    return _addr(protocol, address) + data


def sync_read_params(address: int, length: int, ids: Sequence[int]) -> bytes:
    """SYNC_READ / FAST_SYNC_READ (2.0): ``addr(2) len(2) id...``."""
    return _addr_len(2, address, length) + bytes(ids)


def sync_write_params(protocol: int, address: int, length: int, data: Mapping[int, bytes]) -> bytes:
    """SYNC_WRITE: ``addr len (id data...)...`` (1.0 one-byte, 2.0 two-byte address and length)."""
    out = bytearray(_addr_len(protocol, address, length))
    for sid, d in data.items():
        if len(d) != length:
            raise ProtocolError(f"sync write: servo {sid} data is {len(d)} bytes, expected {length}")
        out.append(sid)
        out += d
    return bytes(out)


def bulk_read_params(protocol: int, entries: Iterable[tuple[int, int, int]]) -> bytes:
    """BULK_READ of ``(id, address, length)`` entries. 1.0: ``00 (len id addr)...``; 2.0: ``(id addr(2) len(2))...``."""
    out = bytearray()
    if protocol == 1:
        out.append(0x00)
        for sid, address, length in entries:
            out += bytes((length, sid, address))
    else:
        for sid, address, length in entries:
            out.append(sid)
            out += _addr_len(2, address, length)
    return bytes(out)


def bulk_write_params(entries: Iterable[tuple[int, int, bytes]]) -> bytes:
    """BULK_WRITE (2.0) of ``(id, address, data)``: ``(id addr(2) len(2) data...)...``."""
    out = bytearray()
    for sid, address, data in entries:
        out.append(sid)
        out += _addr_len(2, address, len(data))
        out += data
    return bytes(out)


# --- parsing parameters (the servo side) ---------------------------------------------------------------------------

def parse_read(protocol: int, params: bytes) -> tuple[int, int]:
    if protocol == 1:
        if len(params) != 2:
            raise ProtocolError(f"READ needs 2 parameter bytes, got {len(params)}")
        return params[0], params[1]
    if len(params) != 4:
        raise ProtocolError(f"READ needs 4 parameter bytes, got {len(params)}")
    a, n = struct.unpack("<HH", params)
    return int(a), int(n)


def parse_write(protocol: int, params: bytes) -> tuple[int, bytes]:
    n = 1 if protocol == 1 else 2
    if len(params) < n + 1:
        raise ProtocolError(f"WRITE needs an address and at least one data byte, got {len(params)} bytes")
    address = params[0] if protocol == 1 else params[0] | (params[1] << 8)
    return address, bytes(params[n:])


def parse_sync_read(params: bytes) -> tuple[int, int, list[int]]:
    if len(params) < 5:
        raise ProtocolError(f"SYNC_READ needs address, length and at least one id, got {len(params)} bytes")
    a, n = struct.unpack("<HH", params[:4])
    return int(a), int(n), list(params[4:])


def parse_sync_write(protocol: int, params: bytes) -> tuple[int, int, dict[int, bytes]]:
    k = 1 if protocol == 1 else 2
    if len(params) < 2 * k:
        raise ProtocolError(f"SYNC_WRITE too short ({len(params)} bytes)")
    if protocol == 1:
        address, length = params[0], params[1]
    else:
        address, length = (int(v) for v in struct.unpack("<HH", params[:4]))
    rest = params[2 * k:]
    if length == 0 or len(rest) % (length + 1):
        raise ProtocolError(f"SYNC_WRITE body of {len(rest)} bytes is not a multiple of 1 + {length}")
    out = {rest[i]: bytes(rest[i + 1:i + 1 + length]) for i in range(0, len(rest), length + 1)}
    return address, length, out


def parse_bulk_read(protocol: int, params: bytes) -> list[tuple[int, int, int]]:
    """→ ``[(id, address, length)]`` in request order."""
    if protocol == 1:
        if not params or params[0] != 0x00 or (len(params) - 1) % 3:
            raise ProtocolError("Protocol 1.0 BULK_READ is 00 then (len id addr) triples")
        return [(params[i + 1], params[i + 2], params[i]) for i in range(1, len(params), 3)]
    if not params or len(params) % 5:
        raise ProtocolError("Protocol 2.0 BULK_READ is (id addr(2) len(2)) groups")
    out = []
    for i in range(0, len(params), 5):
        a, n = struct.unpack("<HH", params[i + 1:i + 5])
        out.append((params[i], int(a), int(n)))
    return out


def parse_bulk_write(params: bytes) -> list[tuple[int, int, bytes]]:
    out = []
    i = 0
    while i < len(params):
        if len(params) - i < 5:
            raise ProtocolError("BULK_WRITE group truncated")
        sid = params[i]
        a, n = (int(v) for v in struct.unpack("<HH", params[i + 1:i + 5]))
        data = bytes(params[i + 5:i + 5 + n])
        if len(data) != n:
            raise ProtocolError(f"BULK_WRITE: servo {sid} data truncated ({len(data)} of {n} bytes)")
        out.append((sid, a, data))
        i += 5 + n
    return out


# --- fast sync/bulk read status (2.0, one packet for all servos) ---------------------------------------------------

def encode_fast_status(entries: Sequence[tuple[int, int, bytes]]) -> bytes:
    """The single status packet answering FAST_SYNC_READ / FAST_BULK_READ: id 0xFE, then per servo
    ``ERR ID DATA CRC(2)`` where each CRC is the running CRC of the packet so far (the first ERR sits in the ERR slot;
    the last group's CRC is the packet's). Not stuffed: the SDK does not unstuff fast replies."""
    payload_len = sum(len(d) + 4 for _, _, d in entries)
    head = HEADER2 + bytes((BROADCAST_ID,)) + struct.pack("<H", payload_len + 1) + bytes((Inst.STATUS,))
    pkt = bytearray(head)
    for n, (sid, err, data) in enumerate(entries):
        pkt += bytes((err, sid)) + data
        if n < len(entries) - 1:
            pkt += struct.pack("<H", crc16(bytes(pkt)))
    # the last group's CRC is the packet CRC
    return bytes(pkt) + struct.pack("<H", crc16(bytes(pkt)))


def parse_fast_status(pkt: Packet, lengths: Sequence[int]) -> dict[int, tuple[int, bytes]]:
    """Split a decoded fast-read status into ``{id: (error, data)}``; ``lengths`` are the per-servo data lengths."""
    blob = bytes((pkt.error or 0,)) + pkt.params
    out: dict[int, tuple[int, bytes]] = {}
    i = 0
    for n, length in enumerate(lengths):
        last = n == len(lengths) - 1
        group = 2 + length + (0 if last else 2)
        if len(blob) - i < group:
            raise ProtocolError(f"fast read status truncated at servo #{n + 1}")
        out[blob[i + 1]] = (blob[i], bytes(blob[i + 2:i + 2 + length]))
        i += group
    return out


# --- values -----------------------------------------------------------------------------------------------------

def int_to_bytes(value: int, size: int) -> bytes:
    """Little-endian bytes of a register value; negative values are two's complement (signed items)."""
    if size not in (1, 2, 4):
        raise ProtocolError(f"register size {size} not 1, 2 or 4")
    return (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little")


def bytes_to_int(data: bytes, signed: bool = False) -> int:
    return int.from_bytes(data, "little", signed=signed)
