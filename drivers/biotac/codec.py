"""SynTouch BioTac SPI codec: pure encode/decode, shared by the driver and the emulator (protocols/biotac.md).

Wire facts: a sample command byte is ``1SSSSSSP`` (6-bit channel, odd parity over the byte), sent as a 16-bit word
whose second byte is ignored. A data word carries D11..D5 in bits 7..1 of byte 0 and D4..D0 in bits 7..3 of byte 1;
each byte has odd parity in bit 0. Error words start 0xA5, which has even parity, so they can never pass as data.

Nothing here does I/O except reading the package's own data files (``biotac.toml``, ``electrodes.csv``).
"""

from __future__ import annotations

import csv
import enum
import functools
import tomllib
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError

U8Array = NDArray[np.uint8]
I64Array = NDArray[np.int64]
F64Array = NDArray[np.float64]


@functools.cache
def model_data() -> dict[str, Any]:
    """The parsed ``biotac.toml`` (link timing, property ids, unit conversion, sampling sequences)."""
    text = resources.files(__package__ or "").joinpath("biotac.toml").read_text()
    return tomllib.loads(text)


_LINK = model_data()["link"]
BIT_RATE_HZ: int = int(_LINK["bit_rate_hz"])
SLOT_RATE_HZ: float = float(_LINK["slot_rate_hz"])
AFTER_SAMPLE_DELAY_S: float = float(_LINK["after_sample_delay_s"])
INTERWORD_DELAY_S: float = float(_LINK["interword_delay_s"])
MAX_SENSORS: int = int(_LINK["max_sensors"])

CS_NONE = 0x00
CS_ALL = 0x07
READ_COMMAND = 0x61  # read a property: 0x61, property id (to one sensor, no parity on the answer bytes)
RESEND_COMMAND = 0x20  # SynTouch's driver; the manual says 0x50 (UNCONFIRMED, see protocols/biotac.md)
FULL_SCALE = 4095


def chip_select(sensor: int) -> int:
    """Chip-select mask of sensor 0, 1 or 2 (BT1 = 0x01, BT2 = 0x02, BT3 = 0x04)."""
    if not 0 <= sensor < MAX_SENSORS:
        raise ValueError(f"BioTac sensor index {sensor} out of range 0..{MAX_SENSORS - 1}")
    return 1 << sensor


# --- channels and command bytes -------------------------------------------------------------------------------

class Channel(enum.IntEnum):
    PAC = 0
    PDC = 1
    TAC = 2
    TDC = 3
    HAL = 15
    STREAM = 16  # streaming mode (SPI v1.1)
    E1 = 17
    E2 = 18
    E3 = 19
    E4 = 20
    E5 = 21
    E6 = 22
    E7 = 23
    E8 = 24
    E9 = 25
    E10 = 26
    E11 = 27
    E12 = 28
    E13 = 29
    E14 = 30
    E15 = 31
    E16 = 32
    E17 = 33
    E18 = 34
    E19 = 35
    E20 = 36  # E20..E24: BioTac SP only
    E21 = 37
    E22 = 38
    E23 = 39
    E24 = 40


ELECTRODES_BIOTAC = 19
ELECTRODES_SP = 24


def electrode_channel(index: int) -> Channel:
    """Channel of electrode ``index`` (0-based: 0 → E1)."""
    return Channel(Channel.E1 + index)


def electrode_index(channel: int) -> int | None:
    """0-based electrode index of a channel, or None when it is not an electrode."""
    return channel - Channel.E1 if Channel.E1 <= channel <= Channel.E24 else None


def _odd_parity_table() -> U8Array:
    table: U8Array = np.array([bin(i).count("1") % 2 for i in range(256)], dtype=np.uint8)
    return table


#: 1 where the byte has odd parity (a valid BioTac byte), 0 where it does not
ODD_PARITY: U8Array = _odd_parity_table()


def with_odd_parity(value7: int) -> int:
    """Byte ``value7 << 1 | P`` with P chosen so the whole byte has an odd number of ones."""
    if not 0 <= value7 < 128:
        raise ValueError(f"7-bit value expected, got {value7}")
    b = value7 << 1
    return b if ODD_PARITY[b] else b | 1


def parity_ok(byte: int) -> bool:
    return bool(ODD_PARITY[byte & 0xFF])


def command_byte(channel: int) -> int:
    """Sample command for a channel: ``1SSSSSSP``."""
    if not 0 <= channel < 64:
        raise ValueError(f"BioTac channel must be 0..63, got {channel}")
    return with_odd_parity(0x40 | channel)


def command_channel(cmd: int) -> int | None:
    """Channel a sample command addresses (``(cmd & 0x7E) >> 1``), None when bit 7 is clear (not a sample command)."""
    return (cmd & 0x7E) >> 1 if cmd & 0x80 else None


def channel_by_name(name: str) -> Channel:
    try:
        return Channel[name.upper()]
    except KeyError:
        raise ConfigError("unknown BioTac channel", value=name,
                          allowed="PAC, PDC, TAC, TDC, HAL, E1..E24") from None


# --- data words ---------------------------------------------------------------------------------------------------

def encode_word(value: int) -> bytes:
    """The two bytes a BioTac sends for a 12-bit sample."""
    if not 0 <= value <= FULL_SCALE:
        raise ValueError(f"BioTac sample must be 0..4095, got {value}")
    return bytes((with_odd_parity(value >> 5), with_odd_parity((value & 0x1F) << 2)))


def _encode_table() -> U8Array:
    table: U8Array = np.array([list(encode_word(v)) for v in range(FULL_SCALE + 1)], dtype=np.uint8)
    return table


#: (4096, 2) table of encoded words, for encoding whole frames at once
WORD_TABLE: U8Array = _encode_table()


def encode_words(values: NDArray[Any]) -> bytes:
    v = np.asarray(values, dtype=np.int64)
    if v.size and (v.min() < 0 or v.max() > FULL_SCALE):
        raise ValueError("BioTac samples must be 0..4095")
    return WORD_TABLE[v].tobytes()


class WordStatus(enum.IntEnum):
    """Why a word is not data. OK words decode to their value; every other status marks the sample missing."""

    OK = 0
    PARITY = 1  # a byte failed the odd-parity check (corrupted on the wire)
    ERROR_WORD = 2  # the sensor answered with an 0xA5xx error word
    SILENT = 3  # 0x0000 or 0xFFFF: nobody drove MISO (sensor absent or stopped answering)


ERROR_WORDS: dict[int, str] = {
    0xA545: "parity error (the sensor saw a command with bad parity)",
    0xA53F: "unknown command",
    0xA52E: "insufficient delay between words",
    0xA52D: "insufficient sampling delay (read too soon after the sample command)",
    0xA558: "channel not recognised",
    0xA55F: "nothing to resend",
    0xA552: "parameter is read-only",
    0xA557: "error writing data",
}

ERR_PARITY = 0xA545
ERR_UNKNOWN_COMMAND = 0xA53F
ERR_INSUFFICIENT_DELAY = 0xA52E
ERR_INSUFFICIENT_SAMPLING_DELAY = 0xA52D
ERR_CHANNEL_NOT_RECOGNISED = 0xA558
ERR_NOTHING_TO_RESEND = 0xA55F


_ERROR_CODES = np.array(sorted(ERROR_WORDS), dtype=np.int64)


def error_word_name(word: int) -> str:
    return ERROR_WORDS.get(word, f"unrecognised error word 0x{word:04X}")


def error_word_bytes(word: int) -> bytes:
    return bytes((word >> 8, word & 0xFF))


@dataclass(frozen=True)
class DecodedWords:
    """``values`` are the 12-bit samples with -1 where ``status`` is not OK; ``words`` the raw 16-bit words."""

    values: I64Array
    status: NDArray[np.uint8]
    words: I64Array

    def errors(self) -> list[tuple[int, WordStatus, str]]:
        """(index, status, description) of every word that is not data."""
        out = []
        for i in np.flatnonzero(self.status != WordStatus.OK):
            st = WordStatus(int(self.status[i]))
            w = int(self.words[i])
            text = error_word_name(w) if st is WordStatus.ERROR_WORD else (
                "no answer (MISO idle)" if st is WordStatus.SILENT else f"parity error in 0x{w:04X}")
            out.append((int(i), st, text))
        return out


def decode_words(raw: bytes | U8Array) -> DecodedWords:
    """Decode consecutive 2-byte words (vectorised; the driver decodes whole batches)."""
    b = np.frombuffer(bytes(raw), dtype=np.uint8) if isinstance(raw, (bytes, bytearray)) else np.asarray(raw, np.uint8)
    if b.size % 2:
        raise ValueError(f"BioTac words are 2 bytes; got {b.size} bytes")
    b0 = b[0::2].astype(np.int64)
    b1 = b[1::2].astype(np.int64)
    words = (b0 << 8) | b1
    values = (b0 >> 1) * 32 + (b1 >> 3)
    good = (ODD_PARITY[b0] & ODD_PARITY[b1]).astype(bool)
    status = np.full(b0.shape, WordStatus.OK, dtype=np.uint8)
    status[~good] = WordStatus.PARITY
    # 0xA5 plus a known code is an error word; 0xA5 with anything else is a corrupted word (bad parity either way)
    status[(b0 == 0xA5) & np.isin(words, _ERROR_CODES)] = WordStatus.ERROR_WORD
    status[(words == 0x0000) | (words == 0xFFFF)] = WordStatus.SILENT
    values = np.where(status == WordStatus.OK, values, -1)
    return DecodedWords(values=values, status=status, words=words)


def decode_word(b0: int, b1: int) -> int:
    """One word → its value; raises ValueError naming the problem when it is not data."""
    d = decode_words(bytes((b0, b1)))
    if d.status[0] != WordStatus.OK:
        raise ValueError(d.errors()[0][2])
    return int(d.values[0])


# --- properties -----------------------------------------------------------------------------------------------

class Property(enum.IntEnum):
    FLEX_VERSION = int(model_data()["properties"]["flex_version"])
    FIRMWARE_VERSION = int(model_data()["properties"]["firmware_version"])
    SERIAL_NUMBER = int(model_data()["properties"]["serial_number"])
    CPU_SPEED = int(model_data()["properties"]["cpu_speed"])
    SAMPLING_FREQUENCY = int(model_data()["properties"]["sampling_frequency"])
    SAMPLING_PATTERN = int(model_data()["properties"]["sampling_pattern"])


PROPERTY_MAX_BYTES = 100
#: properties answered as a binary word (2 bytes, big-endian) rather than as text up to '\0' / 0xFF
BINARY_PROPERTIES = (Property.CPU_SPEED, Property.SAMPLING_FREQUENCY)


def property_command(prop: int) -> bytes:
    return bytes((READ_COMMAND, prop))


def decode_property_text(data: bytes) -> str:
    """Text property: ASCII up to the first '\\0' or 0xFF."""
    end = len(data)
    for i, b in enumerate(data):
        if b in (0x00, 0xFF):
            end = i
            break
    return data[:end].decode("ascii", errors="replace")


def decode_property_u16(data: bytes) -> int:
    if len(data) < 2:
        raise ValueError(f"2-byte property expected, got {len(data)} bytes")
    return data[0] * 256 + data[1]


def serial_present(serial: str) -> bool:
    """A sensor whose serial number does not start "BT" counts as absent (SynTouch's rule)."""
    return serial.startswith("BT")


def format_firmware(raw: str) -> str:
    """'MMNN' → 'M.NN' for firmware 02xx (as SynTouch prints it), else the text as sent."""
    if len(raw) == 4 and raw[:2] == "02":
        return f"{raw[1]}.{raw[2:]}"
    return raw


def format_flex(raw: str) -> str:
    return f"{raw[0]}.{raw[1]}" if len(raw) == 2 else raw


# --- sampling sequences ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SamplingSequence:
    """One frame's sampling commands, one per slot, at ``slot_rate_hz``."""

    name: str
    channels: tuple[int, ...]
    slot_rate_hz: float = SLOT_RATE_HZ
    description: str = ""
    sp_only: bool = False

    @property
    def commands(self) -> bytes:
        return bytes(command_byte(c) for c in self.channels)

    @property
    def frame_rate_hz(self) -> float:
        return self.slot_rate_hz / len(self.channels)

    def slots(self, channel: int) -> tuple[int, ...]:
        return tuple(i for i, c in enumerate(self.channels) if c == channel)

    def slot_times_s(self) -> F64Array:
        """Offset of each slot's sample command from the frame start."""
        return np.arange(len(self.channels), dtype=np.float64) / self.slot_rate_hz


def sequences() -> dict[str, SamplingSequence]:
    out = {}
    for name, entry in model_data()["sequences"].items():
        chans = tuple(int(channel_by_name(s)) for s in entry["slots"])
        out[name] = SamplingSequence(name, chans, float(entry.get("slot_rate_hz", SLOT_RATE_HZ)),
                                     str(entry.get("description", "")), bool(entry.get("sp_only", False)))
    return out


def sequence(name: str) -> SamplingSequence:
    seqs = sequences()
    if name not in seqs:
        raise ConfigError("unknown BioTac sampling sequence", key="sequence", value=name, allowed=", ".join(seqs))
    return seqs[name]


DEFAULT_SEQUENCE = "default"


# --- unit conversion ---------------------------------------------------------------------------------------------

_CONV = model_data()["conversion"]
PDC_PA_PER_COUNT: float = float(_CONV["pdc_pa_per_count"])
PAC_PA_PER_COUNT: float = float(_CONV["pac_pa_per_count"])
PAC_MID: int = int(_CONV["pac_mid_count"])
TDC_C_PER_COUNT: float = float(_CONV["tdc_c_per_count"])
TAC_C_S_PER_COUNT: float = float(_CONV["tac_c_s_per_count"])
TAC_MID: int = int(_CONV["tac_mid_count"])
ELECTRODE_LOAD_OHM: float = float(_CONV["electrode_load_ohm"])


def _masked(raw: NDArray[Any] | int) -> F64Array:
    r = np.asarray(raw, dtype=np.float64)
    return np.where(r < 0, np.nan, r)


def pdc_pa(raw: NDArray[Any] | int) -> F64Array:
    return _masked(raw) * PDC_PA_PER_COUNT


def pac_pa(raw: NDArray[Any] | int) -> F64Array:
    return (_masked(raw) - PAC_MID) * PAC_PA_PER_COUNT


def tdc_c(raw: NDArray[Any] | int) -> F64Array:
    return _masked(raw) * TDC_C_PER_COUNT


def tac_c_s(raw: NDArray[Any] | int) -> F64Array:
    return (_masked(raw) - TAC_MID) * TAC_C_S_PER_COUNT


def electrode_ohm(raw: NDArray[Any] | int) -> F64Array:
    """Z = (4095 / E - 1) * 10 kΩ; E = 0 (electrode open) → inf."""
    r = _masked(raw)
    with np.errstate(divide="ignore"):
        return (FULL_SCALE / r - 1.0) * ELECTRODE_LOAD_OHM


def to_counts(x: NDArray[Any] | float) -> I64Array:
    """Round and clip to the 12-bit ADC range (the emulator's quantiser)."""
    return np.clip(np.rint(np.asarray(x, dtype=np.float64)), 0, FULL_SCALE).astype(np.int64)


def pdc_counts(pa: NDArray[Any] | float) -> I64Array:
    return to_counts(np.asarray(pa) / PDC_PA_PER_COUNT)


def pac_counts(pa: NDArray[Any] | float) -> I64Array:
    return to_counts(np.asarray(pa) / PAC_PA_PER_COUNT + PAC_MID)


def tdc_counts(c: NDArray[Any] | float) -> I64Array:
    return to_counts(np.asarray(c) / TDC_C_PER_COUNT)


def tac_counts(c_s: NDArray[Any] | float) -> I64Array:
    return to_counts(np.asarray(c_s) / TAC_C_S_PER_COUNT + TAC_MID)


def electrode_counts(ohm: NDArray[Any] | float) -> I64Array:
    return to_counts(FULL_SCALE / (np.asarray(ohm) / ELECTRODE_LOAD_OHM + 1.0))


# --- geometry ---------------------------------------------------------------------------------------------------

@functools.cache
def electrode_positions_m() -> F64Array:
    """(19, 3) electrode positions on the core in the sensor frame (m); see electrodes.csv."""
    text = resources.files(__package__ or "").joinpath("electrodes.csv").read_text()
    rows = [r for r in csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))]
    return np.array([[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in rows], dtype=np.float64)
