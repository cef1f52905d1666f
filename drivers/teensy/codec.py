"""Pure encode/decode of the touchstack Teensy gripper protocol (TSG/1), shared by the driver and the emulator.

docs/teensy-protocol.md is the specification; the byte vectors there are pinned by tests/test_teensy_codec.py.
Nothing here does I/O, keeps time or imports a driver: lines in, dataclasses out, and back.

Serial binding: one ASCII line per message, ``BODY[*CCCC]\\r\\n``, CCCC the CRC-16/CCITT-FALSE of BODY in upper-case hex.
CAN binding: 11-bit ids ``base | function << 4 | node``, 8-byte little-endian payloads.
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

PROTOCOL_VERSION = "1.0"
FINGERS = 2
TAXELS_PER_FINGER = 7
TAXELS = FINGERS * TAXELS_PER_FINGER
MAX_LINE_BYTES = 200  # the firmware's line buffer; longer host lines are rejected with LINE_TOO_LONG


# --- checksum -----------------------------------------------------------------------------------------------------

def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor); check("123456789") = 0x29B1."""
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def seal(body: str) -> bytes:
    """A complete device/driver line: body, ``*``, its CRC in 4 hex digits, CR LF."""
    raw = body.encode("ascii")
    return raw + b"*%04X\r\n" % crc16(raw)


@dataclass(frozen=True)
class Line:
    body: str
    has_crc: bool


class ErrorCode(enum.IntEnum):
    UNKNOWN_COMMAND = 1
    BAD_ARGUMENT = 2
    OUT_OF_RANGE = 3
    CHECKSUM = 4
    CHECKSUM_REQUIRED = 5
    BUSY = 6
    FORCE_LIMIT = 7
    LINE_TOO_LONG = 8
    FAULT = 9


class CodecError(ValueError):
    """Bytes or text that are not a valid TSG/1 message; ``code`` is the error the device answers with."""

    def __init__(self, code: ErrorCode, text: str) -> None:
        super().__init__(f"{code.name}: {text}")
        self.code = code
        self.text = text


def unseal(raw: bytes) -> Line:
    """Strip CR/LF and check the optional ``*CCCC`` suffix. Raises CodecError(CHECKSUM) on a mismatch or on bytes
    that are not printable ASCII (a corrupted line). A line without ``*`` is accepted with ``has_crc=False``."""
    raw = raw.rstrip(b"\r\n")
    if any(b < 0x20 or b > 0x7E for b in raw):
        raise CodecError(ErrorCode.CHECKSUM, "line has non-printable bytes (corrupted?)")
    star = raw.rfind(b"*")
    if star < 0:
        return Line(raw.decode("ascii").strip(), False)
    body, tail = raw[:star], raw[star + 1:]
    if len(tail) != 4 or any(c not in b"0123456789ABCDEFabcdef" for c in tail):
        raise CodecError(ErrorCode.CHECKSUM, f"checksum must be 4 hex digits after '*', got {tail.decode()!r}")
    want = crc16(body)
    if int(tail, 16) != want:
        raise CodecError(ErrorCode.CHECKSUM, f"checksum {tail.decode().upper()} does not match the line "
                                             f"(expected {want:04X})")
    return Line(body.decode("ascii").strip(), True)


# --- commands (host → device) -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Command:
    """A parsed command: ``[@ID] NAME arg ... key=value ...``. ``req_id`` is echoed in the reply (-1: none)."""

    name: str
    args: tuple[str, ...] = ()
    kwargs: tuple[tuple[str, str], ...] = ()
    req_id: int = -1

    def body(self) -> str:
        parts = ([f"@{self.req_id}"] if self.req_id >= 0 else []) + [self.name, *self.args]
        parts += [f"{k}={v}" for k, v in self.kwargs]
        return " ".join(parts)

    def kw(self) -> dict[str, str]:
        return dict(self.kwargs)


def parse_command(body: str) -> Command:
    tokens = body.split()
    if not tokens:
        raise CodecError(ErrorCode.BAD_ARGUMENT, "empty command")
    req_id = -1
    if tokens[0].startswith("@"):
        try:
            req_id = int(tokens[0][1:])
        except ValueError:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"request id {tokens[0]!r} is not @<integer>") from None
        if not 0 <= req_id <= 65535:
            raise CodecError(ErrorCode.BAD_ARGUMENT, "request id must be 0..65535")
        tokens = tokens[1:]
        if not tokens:
            raise CodecError(ErrorCode.BAD_ARGUMENT, "request id without a command")
    args: list[str] = []
    kwargs: list[tuple[str, str]] = []
    for t in tokens[1:]:
        k, eq, v = t.partition("=")
        if eq:
            kwargs.append((k.lower(), v))
        else:
            args.append(t)
    return Command(tokens[0].upper(), tuple(args), tuple(kwargs), req_id)


def command_line(cmd: Command, *, with_crc: bool = True) -> bytes:
    body = cmd.body()
    return seal(body) if with_crc else body.encode("ascii") + b"\r\n"


# --- replies and asynchronous lines (device → host) -------------------------------------------------------------

@dataclass(frozen=True)
class Reply:
    """``[@ID] OK NAME field ...`` — ``fields`` keeps key=value pairs split, bare values under their position."""

    name: str
    values: tuple[str, ...] = ()
    req_id: int = -1

    def fields(self) -> dict[str, str]:
        out: dict[str, str] = {}
        for i, v in enumerate(self.values):
            k, eq, val = v.partition("=")
            out[k if eq else str(i)] = val if eq else v
        return out


@dataclass(frozen=True)
class ErrorReply:
    """``[@ID] ERR CODE NAME text`` — NAME is the command it answers (``?`` when it could not be read)."""

    code: int
    command: str
    text: str
    req_id: int = -1

    @property
    def code_name(self) -> str:
        try:
            return ErrorCode(self.code).name
        except ValueError:
            return f"E{self.code}"


@dataclass(frozen=True)
class Info:
    """``I text`` — informational line before a reply (HELP, CAL)."""

    text: str


@dataclass(frozen=True)
class Event:
    """``EV KIND word ... key=value ...`` — unsolicited state change (test phases and end, faults)."""

    kind: str
    words: tuple[str, ...] = ()
    values: tuple[tuple[str, str], ...] = ()

    def get(self, key: str, default: str = "") -> str:
        return dict(self.values).get(key, default)


STATUS_MOVING = 0x01
STATUS_CONTACT = 0x02
STATUS_FORCE_LIMITED = 0x04  # the motor is at its force/current limit
STATUS_TEST = 0x08  # a tactile test is running
STATUS_FAULT = 0x10
STATUS_CURRENT_LIMITED = 0x20


@dataclass(frozen=True)
class Sample:
    """One stream frame, in the wire's integer units. Taxels: finger A 0..6 then finger B 0..6, mN."""

    seq: int  # 0..65535, wraps
    t_us: int  # device clock, µs, wraps at 2**32
    position_um: int  # opening between the fingers
    velocity_um_s: int  # positive opening
    current_ma: int
    grip_mn: int  # grip force estimated from motor current
    status: int
    taxels_mn: tuple[int, ...]

    def body(self) -> str:
        return (f"F {self.seq} {self.t_us} {self.position_um} {self.velocity_um_s} {self.current_ma} "
                f"{self.grip_mn} {self.status:02X} " + " ".join(str(v) for v in self.taxels_mn))


DeviceLine = Reply | ErrorReply | Info | Event | Sample


def _split_id(tokens: list[str]) -> tuple[int, list[str]]:
    if tokens and tokens[0].startswith("@"):
        try:
            return int(tokens[0][1:]), tokens[1:]
        except ValueError:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"bad request id {tokens[0]!r}") from None
    return -1, tokens


def _int(tok: str, what: str) -> int:
    try:
        return int(tok)
    except ValueError:
        raise CodecError(ErrorCode.BAD_ARGUMENT, f"{what} {tok!r} is not an integer") from None


def parse_device_line(raw: bytes) -> DeviceLine:
    """Decode one line from the device. Raises CodecError on a bad checksum or malformed content; the driver counts
    those and skips the line. Device lines must carry a checksum."""
    line = unseal(raw)
    if not line.has_crc:
        raise CodecError(ErrorCode.CHECKSUM_REQUIRED, f"device line without checksum: {line.body[:40]!r}")
    return parse_device_body(line.body)


def parse_device_body(body: str) -> DeviceLine:
    tokens = body.split()
    if not tokens:
        raise CodecError(ErrorCode.BAD_ARGUMENT, "empty line")
    if tokens[0] == "F":
        if len(tokens) != 8 + TAXELS:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"frame has {len(tokens) - 1} fields, expected {7 + TAXELS}")
        try:
            status = int(tokens[7], 16)
        except ValueError:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"status {tokens[7]!r} is not hex") from None
        v = [_int(t, "frame field") for t in tokens[1:7]]
        return Sample(v[0], v[1], v[2], v[3], v[4], v[5], status,
                      tuple(_int(t, "taxel") for t in tokens[8:]))
    if tokens[0] == "I":
        return Info(body[1:].strip())
    if tokens[0] == "EV":
        if len(tokens) < 2:
            raise CodecError(ErrorCode.BAD_ARGUMENT, "event without kind")
        words = tuple(t for t in tokens[2:] if "=" not in t)
        vals = tuple((k, v) for k, _, v in (t.partition("=") for t in tokens[2:] if "=" in t))
        return Event(tokens[1], words, vals)
    req_id, rest = _split_id(tokens)
    if rest and rest[0] == "OK" and len(rest) >= 2:
        return Reply(rest[1], tuple(rest[2:]), req_id)
    if rest and rest[0] == "ERR" and len(rest) >= 3:
        return ErrorReply(_int(rest[1], "error code"), rest[2], " ".join(rest[3:]), req_id)
    raise CodecError(ErrorCode.BAD_ARGUMENT, f"unrecognised device line {body[:40]!r}")


def ok_line(name: str, values: Sequence[str] = (), req_id: int = -1) -> bytes:
    parts = ([f"@{req_id}"] if req_id >= 0 else []) + ["OK", name, *values]
    return seal(" ".join(parts))


def err_line(code: ErrorCode, command: str, text: str, req_id: int = -1) -> bytes:
    parts = ([f"@{req_id}"] if req_id >= 0 else []) + ["ERR", str(int(code)), command or "?", _printable(text)]
    return seal(" ".join(parts))


def info_line(text: str) -> bytes:
    return seal("I " + _printable(text))


def event_line(kind: str, words: Sequence[str] = (), values: Mapping[str, object] | None = None) -> bytes:
    parts = ["EV", kind, *words, *(f"{k}={v}" for k, v in (values or {}).items())]
    return seal(" ".join(parts))


def sample_line(s: Sample) -> bytes:
    return seal(s.body())


def _printable(text: str) -> str:
    return "".join(c if 0x20 <= ord(c) <= 0x7E and c != "*" else "?" for c in text)


# --- command table (both bindings) ------------------------------------------------------------------------------

@dataclass(frozen=True)
class CommandSpec:
    name: str
    opcode: int  # CAN opcode
    usage: str
    help: str


COMMANDS: tuple[CommandSpec, ...] = (
    CommandSpec("HELP", 0x00, "HELP", "list the commands"),
    CommandSpec("VER", 0x01, "VER", "protocol version and identity (alias ID)"),
    CommandSpec("OPEN", 0x02, "OPEN [speed_mm_s]", "open fully"),
    CommandSpec("CLOSE", 0x03, "CLOSE [force_n]", "close and squeeze with force_n (default: the force limit)"),
    CommandSpec("POS", 0x04, "POS opening_mm [speed_mm_s]", "move to an opening"),
    CommandSpec("VEL", 0x05, "VEL speed_mm_s", "move at a rate (negative closes) until a limit or STOP"),
    CommandSpec("FORCE", 0x06, "FORCE force_n", "close and hold this grip force"),
    CommandSpec("STOP", 0x07, "STOP", "stop motion (and any test) and hold position"),
    CommandSpec("FLIM", 0x08, "FLIM [force_n]", "query/set the grip force limit"),
    CommandSpec("ILIM", 0x09, "ILIM [current_ma]", "query/set the motor current limit"),
    CommandSpec("VLIM", 0x0A, "VLIM [speed_mm_s]", "query/set the speed limit"),
    CommandSpec("STREAM", 0x0B, "STREAM [rate_hz]", "query/set the frame rate (0 stops)"),
    CommandSpec("GET", 0x0C, "GET", "send one frame now"),
    CommandSpec("TARE", 0x0D, "TARE", "zero every taxel at its present reading"),
    CommandSpec("CAL", 0x0E, "CAL [taxel gain_mn_per_count | REF taxel force_n | RESET]",
                "list/set taxel calibration gains"),
    CommandSpec("HOME", 0x0F, "HOME", "close gently to the stop and zero the encoder"),
    CommandSpec("TEST", 0x10, "TEST [contact=N] [force=N] [fmax=N] [dmax=MM] [speed=MM_S] [hold=S] [rate=HZ] "
                              "[release=0|1] | TEST LAST", "tactile test (values are remembered); LAST: last end report"),
    CommandSpec("CRC", 0x11, "CRC [REQUIRE|OPTIONAL]", "query/set whether host lines must carry a checksum"),
    CommandSpec("STATUS", 0x12, "STATUS", "state, limits, tare, faults"),
)
COMMAND_NAMES = {c.name: c for c in COMMANDS} | {"ID": COMMANDS[1]}
OPCODES = {c.opcode: c for c in COMMANDS}

#: tactile-test parameters: key -> (CAN param id, wire scale to integer, unit, min, max, default)
TEST_PARAMS: dict[str, tuple[int, float, str, float, float, float]] = {
    "contact": (0x20, 1000.0, "N", 0.01, 5.0, 0.15),  # per-taxel force that counts as contact
    "force": (0x21, 1000.0, "N", 0.05, 40.0, 4.0),  # grip force that counts as "contact force acquired"
    "fmax": (0x22, 1000.0, "N", 0.1, 40.0, 10.0),  # never exceed (also capped by FLIM)
    "dmax": (0x23, 1000.0, "mm", 0.1, 40.0, 6.0),  # never close further than this past first contact
    "speed": (0x24, 1000.0, "mm/s", 0.5, 100.0, 15.0),  # approach speed
    "hold": (0x25, 1000.0, "s", 0.0, 10.0, 0.6),  # dwell at the end state, streaming
    "rate": (0x26, 1000.0, "Hz", 1.0, 1000.0, 100.0),  # stream rate during the test
    "release": (0x27, 1.0, "", 0.0, 1.0, 1.0),  # reopen afterwards
}

#: CAN SET/GET parameter ids for the limits and settings (same scale convention)
SETTINGS: dict[str, tuple[int, float, str]] = {
    "FLIM": (0x01, 1000.0, "N"),
    "ILIM": (0x02, 1.0, "mA"),
    "VLIM": (0x03, 1000.0, "mm/s"),
    "STREAM": (0x04, 1000.0, "Hz"),
    "CRC": (0x05, 1.0, ""),
}
PARAM_IDS: dict[int, str] = {v[0]: k for k, v in SETTINGS.items()} | {v[0]: k for k, v in TEST_PARAMS.items()}

TEST_RESULTS = ("ACQUIRED", "DEFORM_LIMIT", "FORCE_LIMIT", "NO_CONTACT", "ABORTED", "FAULT")
TEST_PHASES = ("APPROACH", "SQUEEZE", "HOLD", "RELEASE", "DONE")


# --- CAN binding ------------------------------------------------------------------------------------------------

CAN_BASE = 0x100
FN_COMMAND = 0x0  # host → device
FN_REPLY = 0x1  # device → host
FN_EVENT = 0x2  # device → host
FN_FRAME = 0x3  # 0x3..0x9: the seven parts of one stream frame
FRAME_PARTS = 7
OP_SET = 0x20
OP_GET = 0x21
OP_CAL_SET = 0x22
OP_CAL_REF = 0x23


def can_id(function: int, node: int, base: int = CAN_BASE) -> int:
    if not 0 <= node <= 15:
        raise ValueError(f"CAN node id must be 0..15, got {node}")
    return base | (function << 4) | node


def split_can_id(arbitration_id: int, base: int = CAN_BASE) -> tuple[int, int] | None:
    """(function, node) of an id in this binding's range, else None."""
    if arbitration_id & ~0xFF != base:
        return None
    return (arbitration_id >> 4) & 0xF, arbitration_id & 0xF


@dataclass(frozen=True)
class CanCommand:
    """``op u8 | req u8 | a0 i32 | a1 i16`` (little-endian)."""

    op: int
    req: int = 0
    a0: int = 0
    a1: int = 0

    def pack(self) -> bytes:
        return struct.pack("<BBih", self.op, self.req & 0xFF, _clamp(self.a0, -2**31, 2**31 - 1),
                           _clamp(self.a1, -2**15, 2**15 - 1))

    @staticmethod
    def unpack(data: bytes) -> CanCommand:
        if len(data) != 8:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"CAN command needs 8 bytes, got {len(data)}")
        op, req, a0, a1 = struct.unpack("<BBih", data)
        return CanCommand(op, req, a0, a1)


@dataclass(frozen=True)
class CanReply:
    """``op u8 | req u8 | code u8 (0 = OK) | aux u8 | value i32``."""

    op: int
    req: int
    code: int = 0
    aux: int = 0
    value: int = 0

    def pack(self) -> bytes:
        return struct.pack("<BBBBi", self.op, self.req & 0xFF, self.code, self.aux & 0xFF,
                           _clamp(self.value, -2**31, 2**31 - 1))

    @staticmethod
    def unpack(data: bytes) -> CanReply:
        if len(data) != 8:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"CAN reply needs 8 bytes, got {len(data)}")
        return CanReply(*struct.unpack("<BBBBi", data))


EV_PHASE = 0x01
EV_TEST_DONE = 0x02
EV_FAULT = 0x03


@dataclass(frozen=True)
class CanEvent:
    """``kind u8 | code u8 | force_mn i16 | deform_um i16 | contact_mm_x10 u16``: test phase (code = phase index),
    test end (code = result index), fault."""

    kind: int
    code: int
    force_mn: int = 0
    deform_um: int = 0
    contact_opening_100um: int = 0

    def pack(self) -> bytes:
        return struct.pack("<BBhhH", self.kind, self.code, _clamp(self.force_mn, -2**15, 2**15 - 1),
                           _clamp(self.deform_um, -2**15, 2**15 - 1), _clamp(self.contact_opening_100um, 0, 65535))

    @staticmethod
    def unpack(data: bytes) -> CanEvent:
        if len(data) != 8:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"CAN event needs 8 bytes, got {len(data)}")
        return CanEvent(*struct.unpack("<BBhhH", data))


def _clamp(v: int, lo: int, hi: int) -> int:
    return lo if v < lo else hi if v > hi else v


def sample_to_can(s: Sample) -> list[tuple[int, bytes]]:
    """The seven (function, payload) parts of one frame. Every part starts with the low byte of ``seq`` so the
    receiver can assemble parts and notice a missing one. Taxels: 3 per part, i16 mN, the last part carries 2."""
    q = s.seq & 0xFF
    parts = [
        (FN_FRAME, struct.pack("<BIBh", q, s.t_us & 0xFFFFFFFF, s.status & 0xFF, _clamp(s.current_ma, -32768, 32767))),
        (FN_FRAME + 1, struct.pack("<B", q) + _clamp(s.position_um, 0, 2**24 - 1).to_bytes(3, "little")
         + struct.pack("<hh", _clamp(s.velocity_um_s // 10, -32768, 32767), _clamp(s.grip_mn, -32768, 32767))),
    ]
    tx = [_clamp(v, -32768, 32767) for v in s.taxels_mn]
    for k in range(5):
        chunk = tx[3 * k:3 * k + 3]
        parts.append((FN_FRAME + 2 + k, struct.pack("<B", q) + struct.pack(f"<{len(chunk)}h", *chunk)
                      + bytes(7 - 2 * len(chunk))))
    return parts


@dataclass
class CanFrameAssembler:
    """Collects the seven parts of each frame. ``feed`` returns a Sample when the last part of a complete set
    arrives; incomplete sets are counted in ``incomplete`` (each is one lost frame)."""

    _seq8: int = -1
    _parts: dict[int, bytes] = field(default_factory=dict)
    _seq_hi: int = 0
    incomplete: int = 0

    def feed(self, function: int, data: bytes) -> Sample | None:
        k = function - FN_FRAME
        if not 0 <= k < FRAME_PARTS or len(data) != 8:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"bad frame part fn={function} len={len(data)}")
        q = data[0]
        if q != self._seq8:
            if self._parts:
                self.incomplete += 1
            self._parts = {}
            self._seq8 = q
        self._parts[k] = data
        if k != FRAME_PARTS - 1:
            return None
        parts, self._parts = self._parts, {}
        if len(parts) != FRAME_PARTS:
            self.incomplete += 1
            return None
        _, t_us, status, cur = struct.unpack("<BIBh", parts[0])
        p1 = parts[1]
        pos = int.from_bytes(p1[1:4], "little")
        vel10, grip = struct.unpack("<hh", p1[4:8])
        taxels: list[int] = []
        for j in range(5):
            n = 3 if j < 4 else 2
            taxels += struct.unpack(f"<{n}h", parts[2 + j][1:1 + 2 * n])
        return Sample(q, t_us, pos, vel10 * 10, cur, grip, status, tuple(taxels))


def unwrap(prev_raw: int, prev_unwrapped: int, raw: int, modulus: int) -> int:
    """Unwrap a wrapping counter given the previous raw and unwrapped values (forward steps < modulus/2)."""
    step = (raw - prev_raw) % modulus
    if step >= modulus // 2:
        step -= modulus
    return prev_unwrapped + step


def help_lines() -> Iterable[str]:
    for c in COMMANDS:
        yield f"{c.usage} -- {c.help}"


# --- the CAN binding of the line commands -----------------------------------------------------------------------

def _milli(text: str, what: str) -> int:
    try:
        v = float(text)
    except ValueError:
        raise CodecError(ErrorCode.BAD_ARGUMENT, f"{what} {text!r} is not a number") from None
    return int(round(v * 1000.0))


def command_to_can(cmd: Command, req: int) -> list[CanCommand]:
    """The CAN frames standing for a line command. ``TEST k=v ...`` becomes one SET per parameter, then TEST."""
    n = "VER" if cmd.name == "ID" else cmd.name
    a = cmd.args
    if n == "TEST" and cmd.args[:1] == ("LAST",):
        return [CanCommand(COMMAND_NAMES["TEST"].opcode, req, 0, 2)]
    if n == "TEST":
        out = [CanCommand(OP_SET, req, int(round(float(v) * TEST_PARAMS[k][1])), TEST_PARAMS[k][0])
               for k, v in cmd.kwargs if k in TEST_PARAMS]
        unknown = [k for k, _ in cmd.kwargs if k not in TEST_PARAMS]
        if unknown:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"unknown test parameter {unknown[0]!r}")
        return out + [CanCommand(COMMAND_NAMES["TEST"].opcode, req)]
    if n == "CAL":
        if not a:
            return [CanCommand(COMMAND_NAMES["CAL"].opcode, req)]
        if a[0].upper() == "REF" and len(a) == 3:
            return [CanCommand(OP_CAL_REF, req, _milli(a[2], "force_n"), int(a[1]))]
        if a[0].upper() == "RESET":
            return [CanCommand(COMMAND_NAMES["CAL"].opcode, req, 0, 1)]
        if len(a) == 2:
            return [CanCommand(OP_CAL_SET, req, _milli(a[1], "gain"), int(a[0]))]
        raise CodecError(ErrorCode.BAD_ARGUMENT, "CAL takes: nothing | taxel gain | REF taxel force_n | RESET")
    spec = COMMAND_NAMES.get(n)
    if spec is None:
        raise CodecError(ErrorCode.UNKNOWN_COMMAND, f"no CAN binding for {cmd.name!r}")
    op = spec.opcode
    if n == "OPEN":
        return [CanCommand(op, req, 0, _milli(a[0], "speed") // 100 if a else 0)]
    if n == "CLOSE":
        return [CanCommand(op, req, _milli(a[0], "force") if a else 0)]
    if n == "POS":
        return [CanCommand(op, req, _milli(a[0], "opening"), _milli(a[1], "speed") // 100 if len(a) > 1 else 0)]
    if n in ("VEL", "FORCE"):
        return [CanCommand(op, req, _milli(a[0], "value") if a else 0)]
    if n in SETTINGS:
        if not a:
            return [CanCommand(op, req)]
        if n == "CRC":
            return [CanCommand(op, req, int(a[0].upper() == "REQUIRE"), 1)]
        return [CanCommand(op, req, int(round(float(a[0]) * SETTINGS[n][1])), 1)]
    return [CanCommand(op, req)]


def can_to_command(cc: CanCommand) -> Command:
    """The line command a CAN command frame stands for (the device runs one set of handlers for both bindings).
    A SET of a test parameter is ``TEST SET k=v``; a GET is ``TEST ? k=``."""
    def milli(v: int) -> str:
        return f"{v / 1000.0:g}"
    if cc.op in (OP_SET, OP_GET):
        name = PARAM_IDS.get(cc.a1)
        if name is None:
            raise CodecError(ErrorCode.BAD_ARGUMENT, f"unknown parameter id {cc.a1}")
        if name in TEST_PARAMS:
            if cc.op == OP_GET:
                return Command("TEST", ("?",), ((name, ""),))
            return Command("TEST", ("SET",), ((name, f"{cc.a0 / TEST_PARAMS[name][1]:g}"),))
        if cc.op == OP_GET:
            return Command(name)
        if name == "CRC":
            return Command(name, ("REQUIRE" if cc.a0 else "OPTIONAL",))
        return Command(name, (f"{cc.a0 / SETTINGS[name][1]:g}",))
    if cc.op == OP_CAL_SET:
        return Command("CAL", (str(cc.a1), milli(cc.a0)))
    if cc.op == OP_CAL_REF:
        return Command("CAL", ("REF", str(cc.a1), milli(cc.a0)))
    spec = OPCODES.get(cc.op)
    if spec is None:
        raise CodecError(ErrorCode.UNKNOWN_COMMAND, f"unknown opcode 0x{cc.op:02X}")
    n = spec.name
    if n == "OPEN":
        return Command(n, (milli(cc.a1 * 100),) if cc.a1 else ())
    if n == "CLOSE":
        return Command(n, (milli(cc.a0),) if cc.a0 else ())
    if n == "POS":
        return Command(n, (milli(cc.a0),) + ((milli(cc.a1 * 100),) if cc.a1 else ()))
    if n in ("VEL", "FORCE"):
        return Command(n, (milli(cc.a0),))
    if n == "CAL" and cc.a1 == 1:
        return Command(n, ("RESET",))
    if n == "TEST" and cc.a1 == 2:
        return Command(n, ("LAST",))
    if n in SETTINGS:  # a1 = 1: set to a0 (scaled integer), a1 = 0: query
        if not cc.a1:
            return Command(n)
        if n == "CRC":
            return Command(n, ("REQUIRE" if cc.a0 else "OPTIONAL",))
        return Command(n, (f"{cc.a0 / SETTINGS[n][1]:g}",))
    return Command(n)


def can_event_to_event(ev: CanEvent) -> Event:
    """The line form of a CAN event, so a driver handles one kind of event whatever the link."""
    if ev.kind == EV_PHASE:
        phase = TEST_PHASES[ev.code] if ev.code < len(TEST_PHASES) else f"P{ev.code}"
        return Event("TEST", (phase,))
    if ev.kind == EV_TEST_DONE:
        result = TEST_RESULTS[ev.code] if ev.code < len(TEST_RESULTS) else f"R{ev.code}"
        contact = f"{ev.contact_opening_100um / 10.0:.1f}" if ev.contact_opening_100um else "nan"
        return Event("TEST", ("DONE",), (("result", result), ("force_n", f"{ev.force_mn / 1000.0:.3f}"),
                                         ("deform_mm", f"{ev.deform_um / 1000.0:.3f}"), ("contact_mm", contact)))
    return Event("FAULT", (f"E{ev.code}",))
