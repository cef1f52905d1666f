"""Framing of the I2C/SPI transaction link (``i2c+tcp://`` and ``spi+tcp://`` ports): pure encode/decode, shared by
the host client (:mod:`touchstack.drivers.txlink`) and the rig that serves emulated I2C/SPI devices.

A real I2C or SPI bus is a sequence of transactions the host master starts; the device only ever answers. The link
carries exactly that over a local TCP stream, big-endian::

    request  (host → device), 12-byte header then the bytes to write:
        magic  u8   0x51 ('Q')
        op     u8   1 = I2C write-then-read (repeated start between the parts; either part may be empty)
                    2 = SPI full-duplex shift (read_len must equal write_len: one MISO byte per MOSI byte)
        addr   u16  I2C: the 7-bit address; SPI: the chip-select mask (e.g. a Cheetah's 0x01/0x02/0x04)
        seq    u32  chosen by the host, echoed in the reply
        wlen   u16  number of bytes written
        rlen   u16  number of bytes to read back
        data   wlen bytes

    reply    (device → host), 8-byte header then the bytes read:
        magic  u8   0x52 ('R')
        status u8   0 = OK, 1 = NACK (no device acknowledged: absent, or busy such as an ADC mid-conversion),
                    2 = ERROR (the payload is a UTF-8 message), 3 = BAD_REQUEST (malformed or unsupported op)
        seq    u32  the request's seq
        len    u16  payload length (OK: exactly rlen bytes)
        data   len bytes

A stalled or unplugged device sends no reply; the host's deadline turns that into a timeout, as on a real bus.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

REQ_MAGIC = 0x51
REP_MAGIC = 0x52
OP_I2C = 1
OP_SPI = 2
OK = 0
NACK = 1
ERROR = 2
BAD_REQUEST = 3
STATUS_NAMES = {OK: "OK", NACK: "NACK", ERROR: "ERROR", BAD_REQUEST: "BAD_REQUEST"}
MAX_LEN = 0xFFFF

_REQ = struct.Struct(">BBHIHH")
_REP = struct.Struct(">BBIH")
REQ_HEADER_LEN = _REQ.size
REP_HEADER_LEN = _REP.size


class FrameError(ValueError):
    """Bytes on the link do not form a valid frame (wrong magic, bad lengths)."""


@dataclass(frozen=True)
class Request:
    op: int
    addr: int
    seq: int
    write: bytes
    read_len: int

    def encode(self) -> bytes:
        if self.op not in (OP_I2C, OP_SPI):
            raise FrameError(f"unknown op {self.op}; use OP_I2C (1) or OP_SPI (2)")
        if len(self.write) > MAX_LEN or not 0 <= self.read_len <= MAX_LEN:
            raise FrameError(f"transaction too long (write {len(self.write)}, read {self.read_len}; max {MAX_LEN})")
        if self.op == OP_SPI and self.read_len != len(self.write):
            raise FrameError("an SPI shift reads exactly as many bytes as it writes")
        return _REQ.pack(REQ_MAGIC, self.op, self.addr & 0xFFFF, self.seq & 0xFFFFFFFF, len(self.write),
                         self.read_len) + bytes(self.write)

    def bit_count(self) -> int:
        """Bits on the wire: I2C 9 per byte (8 + ACK) incl. address bytes, plus START/repeated START/STOP;
        SPI 8 per byte."""
        if self.op == OP_SPI:
            return 8 * len(self.write)
        bits = 2  # START and STOP
        if self.write or not self.read_len:
            bits += 9 * (1 + len(self.write))
        if self.read_len:
            bits += 9 * (1 + self.read_len) + (1 if self.write else 0)
        return bits


@dataclass(frozen=True)
class Reply:
    status: int
    seq: int
    data: bytes = b""

    def encode(self) -> bytes:
        if len(self.data) > MAX_LEN:
            raise FrameError(f"reply too long ({len(self.data)} bytes; max {MAX_LEN})")
        return _REP.pack(REP_MAGIC, self.status, self.seq & 0xFFFFFFFF, len(self.data)) + bytes(self.data)


def decode_request(buf: bytes | bytearray) -> tuple[Request | None, int]:
    """Parse one request from the front of ``buf``: ``(request, bytes consumed)``, or ``(None, 0)`` if incomplete."""
    if len(buf) < REQ_HEADER_LEN:
        return None, 0
    magic, op, addr, seq, wlen, rlen = _REQ.unpack_from(buf)
    if magic != REQ_MAGIC:
        raise FrameError(f"bad request magic 0x{magic:02X} (expected 0x{REQ_MAGIC:02X}); is this a txlink client?")
    end = REQ_HEADER_LEN + wlen
    if len(buf) < end:
        return None, 0
    return Request(op, addr, seq, bytes(buf[REQ_HEADER_LEN:end]), rlen), end


def decode_reply(buf: bytes | bytearray) -> tuple[Reply | None, int]:
    """Parse one reply from the front of ``buf``: ``(reply, bytes consumed)``, or ``(None, 0)`` if incomplete."""
    if len(buf) < REP_HEADER_LEN:
        return None, 0
    magic, status, seq, n = _REP.unpack_from(buf)
    if magic != REP_MAGIC:
        raise FrameError(f"bad reply magic 0x{magic:02X} (expected 0x{REP_MAGIC:02X}); is this a txlink server?")
    end = REP_HEADER_LEN + n
    if len(buf) < end:
        return None, 0
    return Reply(status, seq, bytes(buf[REP_HEADER_LEN:end])), end
