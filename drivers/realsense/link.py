"""The emulated camera's local link: how rendered frames travel from the rig to the driver. Pure encode/decode.

The USB/UVC link of a real D435 cannot be emulated, so the emulation boundary is librealsense's frame API: the
driver feeds these frames into an ``rs.software_device`` and from there on real and emulated frames share one path.

Packet (little-endian): ``b"TSRS" | kind u8 | version u8 | reserved u16 | payload length u32 | payload | crc32 u32``
(zlib CRC-32 of the payload). Kinds: 1 START (host → camera, empty), 2 STOP (host → camera, empty),
3 HELLO (camera → host: stream description), 4 FRAME (camera → host: one color + depth pair).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ChecksumError, ProtocolError
from ..frames import CameraIntrinsics

MAGIC = b"TSRS"
VERSION = 1
START, STOP, HELLO, FRAME = 1, 2, 3, 4
_HEADER = struct.Struct("<4sBBHI")
_CRC = struct.Struct("<I")
_INTR = struct.Struct("<4d")
_HELLO = struct.Struct("<HHHd16s")
_FRAME = struct.Struct("<Id")
MAX_PAYLOAD = 64 * 1024 * 1024


@dataclass(frozen=True)
class StreamInfo:
    width: int
    height: int
    fps: int
    depth_units_m: float
    color: CameraIntrinsics
    depth: CameraIntrinsics
    serial: str


@dataclass(frozen=True)
class CameraFrame:
    frame_number: int
    timestamp_ms: float
    color: NDArray[np.uint8]  # (H, W, 3) RGB
    depth: NDArray[np.uint16]  # (H, W) in depth units


def encode(kind: int, payload: bytes = b"") -> bytes:
    return _HEADER.pack(MAGIC, kind, VERSION, 0, len(payload)) + payload + _CRC.pack(zlib.crc32(payload))


def _intr(k: CameraIntrinsics) -> bytes:
    return _INTR.pack(k.fx, k.fy, k.ppx, k.ppy)


def encode_hello(info: StreamInfo) -> bytes:
    body = _HELLO.pack(info.width, info.height, info.fps, info.depth_units_m, info.serial.encode()[:16])
    return encode(HELLO, body + _intr(info.color) + _intr(info.depth))


def decode_hello(payload: bytes) -> StreamInfo:
    if len(payload) != _HELLO.size + 2 * _INTR.size:
        raise ProtocolError(f"HELLO payload of {len(payload)} bytes, expected {_HELLO.size + 2 * _INTR.size}")
    w, h, fps, units, serial = _HELLO.unpack_from(payload)
    c = _INTR.unpack_from(payload, _HELLO.size)
    d = _INTR.unpack_from(payload, _HELLO.size + _INTR.size)
    return StreamInfo(w, h, fps, units, CameraIntrinsics(w, h, *c), CameraIntrinsics(w, h, *d),
                      serial.rstrip(b"\0").decode(errors="replace"))


def encode_frame(frame: CameraFrame) -> bytes:
    color = np.ascontiguousarray(frame.color, dtype=np.uint8)
    depth = np.ascontiguousarray(frame.depth, dtype="<u2")
    return encode(FRAME, _FRAME.pack(frame.frame_number, frame.timestamp_ms) + color.tobytes() + depth.tobytes())


def decode_frame(payload: bytes, info: StreamInfo) -> CameraFrame:
    n_color = info.width * info.height * 3
    n_depth = info.width * info.height * 2
    if len(payload) != _FRAME.size + n_color + n_depth:
        raise ProtocolError(f"FRAME payload of {len(payload)} bytes does not match {info.width}x{info.height}")
    number, ts = _FRAME.unpack_from(payload)
    color = np.frombuffer(payload, np.uint8, n_color, _FRAME.size).reshape(info.height, info.width, 3)
    depth = np.frombuffer(payload, "<u2", info.width * info.height, _FRAME.size + n_color)
    return CameraFrame(number, ts, color, depth.reshape(info.height, info.width).astype(np.uint16))


class PacketReader:
    """Reassembles packets from a byte stream; skips garbage up to the next magic and counts what it rejected."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.rejected = 0

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        self._buf += data
        out: list[tuple[int, bytes]] = []
        while True:
            i = self._buf.find(MAGIC)
            if i < 0:
                # keep a possible partial magic at the end
                del self._buf[: max(0, len(self._buf) - 3)]
                return out
            if i:
                del self._buf[:i]
            if len(self._buf) < _HEADER.size:
                return out
            _, kind, version, _, n = _HEADER.unpack_from(self._buf)
            if version != VERSION or n > MAX_PAYLOAD or kind not in (START, STOP, HELLO, FRAME):
                self.rejected += 1
                del self._buf[:1]
                continue
            end = _HEADER.size + n + _CRC.size
            if len(self._buf) < end:
                return out
            payload = bytes(self._buf[_HEADER.size: _HEADER.size + n])
            (crc,) = _CRC.unpack_from(self._buf, _HEADER.size + n)
            if crc != zlib.crc32(payload):
                self.rejected += 1
                del self._buf[:1]
                continue
            del self._buf[:end]
            out.append((kind, payload))


def check_crc(payload: bytes, crc: int) -> None:
    if zlib.crc32(payload) != crc:
        raise ChecksumError("camera link CRC mismatch")
