"""Weiss DSACON32m wire protocol: pure encode/decode, shared by the driver and the emulator.

Facts (byte layout, CRC, ids, structs, error codes, RLE) are those of shared/protocols/dsacon32.md, taken from
SCHUNK's SDHLibrary. Frame: ``AA AA AA | id | size u16 LE | payload | CRC16 LE`` — the CRC only when size > 0, and it
covers id, size and payload but not the preamble.
"""

from __future__ import annotations

import enum
import struct
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ..errors import ProtocolError

PREAMBLE = b"\xaa\xaa\xaa"
HEADER_SIZE = 6  # preamble, id, size
TEXEL_MAX = 4095  # texels are 12 bit
RLE_MAX_REPEAT = 15
#: SDHLibrary-CPP gives up looking for a preamble after this many bytes (six SDH matrices, raw, plus slack)
PREAMBLE_SEARCH_LIMIT = 2 * 3 * (6 * (14 + 13)) + 16


class PacketId(enum.IntEnum):
    FULL_FRAME = 0x00
    QUERY_CONTROLLER_CONFIGURATION = 0x01
    QUERY_SENSOR_CONFIGURATION = 0x02
    CONFIGURE_DATA_ACQUISITION = 0x03
    READ_MATRIX_MASK = 0x04
    READ_DESCRIPTOR_STRING = 0x05
    LOOP = 0x06
    QUERY_CONTROLLER_STATE = 0x0A
    QUERY_MATRIX_CONFIGURATION = 0x0B
    SET_PROPERTIES_SAMPLE_RATE = 0x0C
    SET_PROPERTIES_CONTROL_VECTOR_FOR_MATRIX = 0x0D
    ADJUST_MATRIX_SENSITIVITY = 0x0F
    GET_SENSITIVITY_ADJUSTMENT_INFO = 0x12
    SET_MATRIX_THRESHOLD = 0x13
    GET_MATRIX_THRESHOLD = 0x14


KNOWN_IDS = frozenset(int(p) for p in PacketId)


class ErrorCode(enum.IntEnum):
    SUCCESS = 0
    NOT_AVAILABLE = 1
    NO_SENSOR = 2
    NOT_INITIALIZED = 3
    ALREADY_RUNNING = 4
    FEATURE_NOT_SUPPORTED = 5
    INCONSISTENT_DATA = 6
    TIMEOUT = 7
    READ_ERROR = 8
    WRITE_ERROR = 9
    INSUFFICIENT_RESOURCES = 10
    CHECKSUM_ERROR = 11
    CMD_NOT_ENOUGH_PARAMS = 12
    CMD_UNKNOWN = 13
    CMD_FORMAT_ERROR = 14
    ACCESS_DENIED = 15
    ALREADY_OPEN = 16
    CMD_FAILED = 17
    CMD_ABORTED = 18
    INVALID_HANDLE = 19
    DEVICE_NOT_FOUND = 20
    DEVICE_NOT_OPENED = 21
    IO_ERROR = 22
    INVALID_PARAMETER = 23
    INDEX_OUT_OF_BOUNDS = 24
    CMD_PENDING = 25
    OVERRUN = 26
    RANGE_ERROR = 27


def error_name(code: int) -> str:
    try:
        return "E_" + ErrorCode(code).name
    except ValueError:
        return f"unknown error code {code}"


# flags of CONFIGURE_DATA_ACQUISITION
ACQ_ON = 0x80
ACQ_SINGLE_SHOT = 0x40  # SDHLibrary-Python only
ACQ_RLE = 0x01
# flags of ADJUST_MATRIX_SENSITIVITY / SET_MATRIX_THRESHOLD
ADJ_PERSISTENT = 0x80
ADJ_ALL_MATRICES = 0x02
ADJ_RESET_FACTORY = 0x01
# GET_SENSITIVITY_ADJUSTMENT_INFO adjustment flags
SENS_USER_ADJUSTABLE = 0x02
# full frame flags
FRAME_RLE = 0x01


# --- CRC16 ---------------------------------------------------------------------------------------------------------

def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return tuple(table)


CRC_TABLE = _crc_table()  # the MSB-first CRC-CCITT table, used with a reflected update (not a catalogue CRC)


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    t = CRC_TABLE
    for b in data:
        crc = ((crc & 0xFF00) >> 8) ^ t[(crc & 0x00FF) ^ b]
    return crc


# --- packets -------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Packet:
    pid: int
    payload: bytes


def encode_packet(pid: int, payload: bytes = b"") -> bytes:
    if not 0 <= pid <= 0xFF:
        raise ValueError(f"packet id {pid} out of range 0..255")
    if len(payload) > 0xFFFF:
        raise ValueError(f"payload of {len(payload)} bytes exceeds the u16 size field")
    head = bytes((pid,)) + struct.pack("<H", len(payload))
    if not payload:
        return PREAMBLE + head
    return PREAMBLE + head + payload + struct.pack("<H", crc16(head + payload))


@dataclass(frozen=True)
class Rejected:
    """Bytes the decoder threw away, and why. ``kind`` is one of ``crc``, ``size``, ``unknown_id``, ``garbage``."""

    kind: str
    pid: int
    nbytes: int
    detail: str


class PacketDecoder:
    """Incremental framer: feed bytes, get whole packets (CRC checked) and rejections back, in stream order.

    Resynchronisation: after a bad CRC or an implausible size the decoder drops one byte and searches for the next
    preamble, so a corrupted or truncated packet costs only itself. ``max_payload`` bounds the size field so a
    corrupted size cannot make the decoder wait for 64 KiB; ``size_limits`` narrows it per id, and an id it does
    not list (a corrupted id byte, most likely) gets the largest size it allows: otherwise one flipped id and size byte
    would hold every following frame back until ``max_payload`` bytes had arrived.
    """

    def __init__(self, *, max_payload: int = 5 + 2 * 4096, size_limits: dict[int, tuple[int, int]] | None = None,
                 known_ids: frozenset[int] = KNOWN_IDS) -> None:
        self.max_payload = max_payload
        self.size_limits = dict(size_limits or {})
        self._unlisted_max = max((hi for _, hi in self.size_limits.values()), default=max_payload)
        self.known_ids = known_ids
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        return len(self._buf)

    def clear(self) -> None:
        self._buf.clear()

    def feed(self, data: bytes) -> list[Packet | Rejected]:
        self._buf += data
        out: list[Packet | Rejected] = []
        buf = self._buf
        while True:
            start = buf.find(PREAMBLE)
            if start < 0:
                # keep a possible partial preamble at the end
                keep = 2 if buf.endswith(b"\xaa\xaa") else 1 if buf.endswith(b"\xaa") else 0
                junk = len(buf) - keep
                if junk > 0:
                    out.append(Rejected("garbage", -1, junk, "bytes before any preamble"))
                    del buf[:junk]
                break
            if start > 0:
                out.append(Rejected("garbage", -1, start, "bytes before the preamble"))
                del buf[:start]
            if len(buf) < HEADER_SIZE:
                break
            pid = buf[3]
            size = buf[4] | (buf[5] << 8)
            lo, hi = self.size_limits.get(pid, (0, self._unlisted_max))
            if not lo <= size <= hi:
                out.append(Rejected("size", pid, 1, f"size {size} outside {lo}..{hi} for id 0x{pid:02X}"))
                del buf[:1]
                continue
            total = HEADER_SIZE + size + (2 if size else 0)
            if len(buf) < total:
                break
            if size:
                body = bytes(buf[3:HEADER_SIZE + size])
                got = buf[total - 2] | (buf[total - 1] << 8)
                want = crc16(body)
                if got != want:
                    out.append(Rejected("crc", pid, 1, f"CRC 0x{got:04X} != 0x{want:04X} (id 0x{pid:02X}, "
                                                       f"size {size})"))
                    del buf[:1]
                    continue
            payload = bytes(buf[HEADER_SIZE:HEADER_SIZE + size])
            del buf[:total]
            if pid not in self.known_ids:
                out.append(Rejected("unknown_id", pid, total, f"unknown packet id 0x{pid:02X}"))
                continue
            out.append(Packet(pid, payload))
        return out


# --- structs -------------------------------------------------------------------------------------------------------

def _check_len(what: str, payload: bytes, n: int) -> None:
    if len(payload) != n:
        raise ProtocolError(f"DSACON32 {what}: {len(payload)} bytes, expected {n}")


def decode_error(payload: bytes) -> int:
    """The u16 error code every response starts with."""
    if len(payload) < 2:
        raise ProtocolError(f"DSACON32 response of {len(payload)} bytes has no error code")
    return int(struct.unpack_from("<H", payload)[0])


def encode_error(code: int) -> bytes:
    return struct.pack("<H", code)


@dataclass(frozen=True)
class ControllerInfo:
    """18 bytes as the firmware sends them (clients reject other sizes); the CAN id arrives as one byte."""

    error: int = 0
    serial: int = 0
    hw_version: int = 0
    sw_version: int = 0
    status_flags: int = 0
    feature_flags: int = 0
    senscon_type: int = 1
    active_interface: int = 0
    can_baudrate: int = 0
    can_id: int = 0

    FORMAT: ClassVar[str] = "<HIBHBBBBIB"
    SIZE: ClassVar[int] = 18
    STATUS_OPERABLE: ClassVar[int] = 0x80
    STATUS_ACQUIRING: ClassVar[int] = 0x40
    FEATURE_USB: ClassVar[int] = 0x40
    FEATURE_CAN: ClassVar[int] = 0x20
    FEATURE_RS232: ClassVar[int] = 0x10

    def encode(self) -> bytes:
        return struct.pack(self.FORMAT, self.error, self.serial, self.hw_version, self.sw_version,
                           self.status_flags, self.feature_flags, self.senscon_type, self.active_interface,
                           self.can_baudrate, self.can_id)

    @classmethod
    def decode(cls, payload: bytes) -> ControllerInfo:
        _check_len("controller info", payload, cls.SIZE)
        return cls(*struct.unpack(cls.FORMAT, payload))


@dataclass(frozen=True)
class SensorInfo:
    error: int = 0
    nb_matrices: int = 0
    generated_by: int = 0
    hw_revision: int = 0
    serial: int = 0
    feature_flags: int = 0

    FORMAT: ClassVar[str] = "<HHHBIB"
    SIZE: ClassVar[int] = 12

    def encode(self) -> bytes:
        return struct.pack(self.FORMAT, self.error, self.nb_matrices, self.generated_by, self.hw_revision,
                           self.serial, self.feature_flags)

    @classmethod
    def decode(cls, payload: bytes) -> SensorInfo:
        _check_len("sensor info", payload, cls.SIZE)
        return cls(*struct.unpack(cls.FORMAT, payload))


@dataclass(frozen=True)
class MatrixInfo:
    """52 bytes. ``fullscale`` is kept as its 4 raw bytes: SDHLibrary-CPP reads a float, the Python client and
    RobWork a u32, and no source settles which; :attr:`fullscale_value` picks the plausible reading."""

    error: int = 0
    texel_width_mm: float = 0.0
    texel_height_mm: float = 0.0
    cells_x: int = 0
    cells_y: int = 0
    uid: bytes = bytes(6)
    reserved: bytes = bytes(2)
    hw_revision: int = 0
    center_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    theta_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fullscale_raw: bytes = struct.pack("<I", TEXEL_MAX)
    feature_flags: int = 0

    FORMAT: ClassVar[str] = "<HffHH6s2sB3f3f4sB"
    SIZE: ClassVar[int] = 52

    @property
    def cells(self) -> int:
        return self.cells_x * self.cells_y

    @property
    def fullscale_value(self) -> float:
        """The u32 reading when it is a plausible texel range (≤ 16 bit), else the f32 reading."""
        as_int = int(struct.unpack("<I", self.fullscale_raw)[0])
        if as_int <= 0xFFFF:
            return float(as_int)
        return float(struct.unpack("<f", self.fullscale_raw)[0])

    def encode(self) -> bytes:
        return struct.pack(self.FORMAT, self.error, self.texel_width_mm, self.texel_height_mm, self.cells_x,
                           self.cells_y, self.uid, self.reserved, self.hw_revision, *self.center_mm,
                           *self.theta_rad, self.fullscale_raw, self.feature_flags)

    @classmethod
    def decode(cls, payload: bytes) -> MatrixInfo:
        _check_len("matrix info", payload, cls.SIZE)
        v = struct.unpack(cls.FORMAT, payload)
        return cls(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], (v[8], v[9], v[10]), (v[11], v[12], v[13]),
                   v[14], v[15])


@dataclass(frozen=True)
class SensitivityInfo:
    error: int = 0
    adj_flags: int = 0
    current: float = 0.0
    factory: float = 0.0

    FORMAT: ClassVar[str] = "<HBff"
    SIZE: ClassVar[int] = 11

    @property
    def user_adjustable(self) -> bool:
        return bool(self.adj_flags & SENS_USER_ADJUSTABLE)

    def encode(self) -> bytes:
        return struct.pack(self.FORMAT, self.error, self.adj_flags, self.current, self.factory)

    @classmethod
    def decode(cls, payload: bytes) -> SensitivityInfo:
        _check_len("sensitivity info", payload, cls.SIZE)
        return cls(*struct.unpack(cls.FORMAT, payload))


def encode_threshold_reply(error: int, threshold: int) -> bytes:
    return struct.pack("<HH", error, threshold)


def decode_threshold_reply(payload: bytes) -> tuple[int, int]:
    _check_len("threshold reply", payload, 4)
    e, t = struct.unpack("<HH", payload)
    return int(e), int(t)


def mask_bytes(nb_cells: int) -> int:
    return (nb_cells + 7) // 8


def encode_mask_reply(error: int, mask: NDArray[np.bool_]) -> bytes:
    """Error code, then one bit per cell, LSB first, x fastest (``mask`` is (cells_y, cells_x))."""
    bits = np.packbits(np.asarray(mask, dtype=bool).ravel(), bitorder="little")
    return encode_error(error) + bits.tobytes()


def decode_mask_reply(payload: bytes, cells_x: int, cells_y: int) -> tuple[int, NDArray[np.bool_]]:
    n = cells_x * cells_y
    _check_len("matrix mask", payload, 2 + mask_bytes(n))
    bits = np.unpackbits(np.frombuffer(payload, np.uint8, offset=2), bitorder="little")[:n]
    return decode_error(payload), bits.astype(bool).reshape(cells_y, cells_x)


def decode_descriptor_reply(payload: bytes) -> tuple[int, str]:
    err = decode_error(payload)
    return err, payload[2:].split(b"\x00", 1)[0].decode("ascii", errors="replace")


# --- requests (host → device) --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Request:
    pid: int
    payload: bytes = b""

    def frame(self) -> bytes:
        return encode_packet(self.pid, self.payload)


def query_controller_configuration() -> Request:
    return Request(PacketId.QUERY_CONTROLLER_CONFIGURATION)


def query_sensor_configuration() -> Request:
    return Request(PacketId.QUERY_SENSOR_CONFIGURATION)


def query_matrix_configuration(matrix: int) -> Request:
    return Request(PacketId.QUERY_MATRIX_CONFIGURATION, struct.pack("<B", matrix))


def configure_data_acquisition(flags: int, framerate: int) -> Request:
    return Request(PacketId.CONFIGURE_DATA_ACQUISITION, struct.pack("<BH", flags, framerate))


def read_matrix_mask(mask_type: int, matrix: int) -> Request:
    return Request(PacketId.READ_MATRIX_MASK, struct.pack("<BB", mask_type, matrix))


def read_descriptor_string(kind: int, matrix: int) -> Request:
    return Request(PacketId.READ_DESCRIPTOR_STRING, struct.pack("<BB", kind, matrix))


def loop() -> Request:
    return Request(PacketId.LOOP)


def query_controller_state() -> Request:
    return Request(PacketId.QUERY_CONTROLLER_STATE)


def set_properties_sample_rate(rate: int) -> Request:
    return Request(PacketId.SET_PROPERTIES_SAMPLE_RATE, struct.pack("<H", rate))


def set_properties_control_vector(matrix: int, bits: int) -> Request:
    return Request(PacketId.SET_PROPERTIES_CONTROL_VECTOR_FOR_MATRIX, struct.pack("<BB", matrix, bits))


def adjust_matrix_sensitivity(flags: int, matrix: int, sensitivity: float) -> Request:
    if not 0.0 <= sensitivity <= 1.0:
        raise ValueError(f"sensitivity {sensitivity} outside [0, 1]")
    return Request(PacketId.ADJUST_MATRIX_SENSITIVITY, struct.pack("<BBf", flags, matrix, sensitivity))


def get_sensitivity_adjustment_info(matrix: int) -> Request:
    return Request(PacketId.GET_SENSITIVITY_ADJUSTMENT_INFO, struct.pack("<B", matrix))


def set_matrix_threshold(flags: int, matrix: int, threshold: int) -> Request:
    if not 0 <= threshold <= TEXEL_MAX:
        raise ValueError(f"threshold {threshold} outside 0..{TEXEL_MAX}")
    return Request(PacketId.SET_MATRIX_THRESHOLD, struct.pack("<BBH", flags, matrix, threshold))


def get_matrix_threshold(matrix: int) -> Request:
    return Request(PacketId.GET_MATRIX_THRESHOLD, struct.pack("<B", matrix))


#: request payload formats, for the device side (emulator) to unpack what a host sent
REQUEST_FORMATS: dict[int, str] = {
    PacketId.QUERY_CONTROLLER_CONFIGURATION: "<",
    PacketId.QUERY_SENSOR_CONFIGURATION: "<",
    PacketId.CONFIGURE_DATA_ACQUISITION: "<BH",
    PacketId.READ_MATRIX_MASK: "<BB",
    PacketId.READ_DESCRIPTOR_STRING: "<BB",
    PacketId.LOOP: "<",
    PacketId.QUERY_CONTROLLER_STATE: "<",
    PacketId.QUERY_MATRIX_CONFIGURATION: "<B",
    PacketId.SET_PROPERTIES_SAMPLE_RATE: "<H",
    PacketId.SET_PROPERTIES_CONTROL_VECTOR_FOR_MATRIX: "<BB",
    PacketId.ADJUST_MATRIX_SENSITIVITY: "<BBf",
    PacketId.GET_SENSITIVITY_ADJUSTMENT_INFO: "<B",
    PacketId.SET_MATRIX_THRESHOLD: "<BBH",
    PacketId.GET_MATRIX_THRESHOLD: "<B",
}


def decode_request(packet: Packet) -> tuple[float | int, ...]:
    """The fields of a host request; raises ProtocolError when the payload does not fit the id's format."""
    fmt = REQUEST_FORMATS.get(packet.pid)
    if fmt is None:
        raise ProtocolError(f"DSACON32: 0x{packet.pid:02X} is not a host request")
    if len(packet.payload) != struct.calcsize(fmt):
        raise ProtocolError(f"DSACON32 request 0x{packet.pid:02X}: {len(packet.payload)} payload bytes, "
                            f"expected {struct.calcsize(fmt)}")
    return tuple(struct.unpack(fmt, packet.payload))


# --- full frames ---------------------------------------------------------------------------------------------------

class FrameFormatError(ProtocolError):
    """A full frame whose texel data does not add up (size, RLE run overflow/underflow, value > 12 bit)."""


@dataclass(frozen=True)
class FullFrame:
    timestamp_ms: int
    flags: int
    texels: NDArray[np.uint16] = field(repr=False)  # every matrix concatenated, row-major, x fastest

    @property
    def rle(self) -> bool:
        return bool(self.flags & FRAME_RLE)


def rle_encode(texels: NDArray[np.integer]) -> bytes:
    """Runs of equal values as u16 units ``repeat << 12 | value``, repeat 1..15."""
    v = np.asarray(texels, dtype=np.int64).ravel()
    if v.size == 0:
        return b""
    if v.min() < 0 or v.max() > TEXEL_MAX:
        raise ValueError(f"texel values must be 0..{TEXEL_MAX}")
    change = np.flatnonzero(np.diff(v)) + 1
    starts = np.concatenate(([0], change))
    lengths = np.diff(np.concatenate((starts, [v.size])))
    values = v[starts]
    # split runs longer than 15 into full units plus a remainder
    full, rest = np.divmod(lengths, RLE_MAX_REPEAT)
    counts = full + (rest > 0)
    unit_vals = np.repeat(values, counts)
    reps = np.full(int(counts.sum()), RLE_MAX_REPEAT, dtype=np.int64)
    last = np.cumsum(counts) - 1
    reps[last[rest > 0]] = rest[rest > 0]
    units = (reps << 12) | unit_vals
    return units.astype("<u2").tobytes()


def rle_decode(data: bytes, nb_cells: int) -> NDArray[np.uint16]:
    if len(data) % 2:
        raise FrameFormatError(f"RLE data of odd length {len(data)}")
    units = np.frombuffer(data, dtype="<u2").astype(np.int64)
    reps = units >> 12
    if (reps == 0).any():
        # the firmware emits repeats 1..15; a zero repeat is corruption that slipped past the CRC
        raise FrameFormatError("RLE unit with repeat 0")
    total = int(reps.sum())
    if total != nb_cells:
        raise FrameFormatError(f"RLE data expands to {total} cells, the matrices have {nb_cells}"
                               + (" (overflow)" if total > nb_cells else " (underflow)"))
    return np.repeat(units & TEXEL_MAX, reps).astype(np.uint16)


def encode_full_frame(timestamp_ms: int, texels: NDArray[np.integer], *, rle: bool) -> bytes:
    """Payload of a FULL_FRAME packet."""
    v = np.asarray(texels).ravel()
    head = struct.pack("<IB", timestamp_ms & 0xFFFFFFFF, FRAME_RLE if rle else 0)
    if rle:
        return head + rle_encode(v)
    if v.size and (v.min() < 0 or v.max() > TEXEL_MAX):
        raise ValueError(f"texel values must be 0..{TEXEL_MAX}")
    return head + v.astype("<u2").tobytes()


def decode_full_frame(payload: bytes, nb_cells: int) -> FullFrame:
    if len(payload) < 5:
        raise FrameFormatError(f"full frame of {len(payload)} bytes is shorter than its 5-byte header")
    ts, flags = struct.unpack_from("<IB", payload)
    data = payload[5:]
    if flags & FRAME_RLE:
        texels = rle_decode(data, nb_cells)
    else:
        if len(data) != 2 * nb_cells:
            raise FrameFormatError(f"raw frame carries {len(data)} texel bytes, {nb_cells} cells need "
                                   f"{2 * nb_cells}")
        texels = np.frombuffer(data, dtype="<u2").astype(np.uint16)
        if texels.size and int(texels.max()) > TEXEL_MAX:
            raise FrameFormatError(f"texel value {int(texels.max())} exceeds 12 bit")
    return FullFrame(int(ts), int(flags), texels)


def full_frame_max_payload(nb_cells: int) -> int:
    """Worst case of either encoding: raw is 2 bytes per cell, RLE never more (a unit covers ≥ 1 cell)."""
    return 5 + 2 * nb_cells


def split_matrices(texels: NDArray[np.uint16], shapes: list[tuple[int, int]]) -> list[NDArray[np.uint16]]:
    """Concatenated texels → one (cells_y, cells_x) array per matrix, in index order."""
    out = []
    pos = 0
    for cy, cx in shapes:
        out.append(texels[pos:pos + cx * cy].reshape(cy, cx))
        pos += cx * cy
    return out


def response_size_limits(nb_cells: int) -> dict[int, tuple[int, int]]:
    """Plausible payload sizes per id for a controller with ``nb_cells`` texels: lets the decoder reject a corrupted
    size field at once instead of waiting for bytes that will never come."""
    lim = {int(p): (2, 2) for p in PacketId}
    lim[PacketId.FULL_FRAME] = (5, full_frame_max_payload(nb_cells))
    lim[PacketId.QUERY_CONTROLLER_CONFIGURATION] = (2, ControllerInfo.SIZE)
    lim[PacketId.QUERY_SENSOR_CONFIGURATION] = (2, SensorInfo.SIZE)
    lim[PacketId.QUERY_MATRIX_CONFIGURATION] = (2, MatrixInfo.SIZE)
    lim[PacketId.READ_MATRIX_MASK] = (2, 2 + mask_bytes(max(nb_cells, 4096)))
    lim[PacketId.READ_DESCRIPTOR_STRING] = (2, 2 + 256)
    lim[PacketId.LOOP] = (0, 256)  # response UNCONFIRMED
    lim[PacketId.SET_PROPERTIES_SAMPLE_RATE] = (2, 16)  # response UNCONFIRMED
    lim[PacketId.SET_PROPERTIES_CONTROL_VECTOR_FOR_MATRIX] = (2, 16)  # response UNCONFIRMED
    lim[PacketId.GET_SENSITIVITY_ADJUSTMENT_INFO] = (2, SensitivityInfo.SIZE)
    lim[PacketId.GET_MATRIX_THRESHOLD] = (2, 4)
    return lim


# --- firmware behaviour (data: firmware.toml) ----------------------------------------------------------------------

@dataclass(frozen=True)
class FirmwareTraits:
    version: int
    single_frame: bool
    threshold_commands: bool
    persistent_write_reply: bool


_FW_FILE = Path(__file__).with_name("firmware.toml")


def firmware_traits(sw_version: int) -> FirmwareTraits:
    rules = tomllib.loads(_FW_FILE.read_text())["rule"]
    got: dict[str, bool] = {}
    for r in rules:
        if int(r["min"]) <= sw_version <= int(r["max"]):
            for k, v in r.items():
                if k not in ("min", "max"):
                    got.setdefault(k, bool(v))
    return FirmwareTraits(sw_version, got["single_frame"], got["threshold_commands"], got["persistent_write_reply"])
