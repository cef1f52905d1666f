"""LTC2499 (24-bit ΔΣ ADC, 16 inputs, I2C) and Honeywell HSC analog transfer function: pure encode/decode, shared
by the driver and the emulator.

The chip takes 1-2 bytes (channel select, then speed/rejection/temperature) and returns 4 bytes: SIG, MSB, the
24-bit result and 6 sub-LSBs. It NACKs its address while converting; a conversion starts after a STOP (or after the
4th byte is read), so the result read in a transaction belongs to the channel selected in the transaction before.
"""

from __future__ import annotations

import enum
import tomllib
from dataclasses import dataclass
from importlib import resources

from ..errors import ConfigError, ProtocolError

#: 7-bit address by the CA2 CA1 CA0 pin strapping (L low, H high, F float), from the datasheet
ADDRESSES: dict[str, int] = {
    "LLL": 0x14, "LLH": 0x16, "LLF": 0x15, "LHL": 0x26, "LHH": 0x34, "LHF": 0x27, "LFL": 0x17, "LFH": 0x25,
    "LFF": 0x24, "HLL": 0x56, "HLH": 0x64, "HLF": 0x57, "HHL": 0x74, "HHH": 0x76, "HHF": 0x75, "HFL": 0x65,
    "HFH": 0x67, "HFF": 0x66, "FLL": 0x35, "FLH": 0x37, "FLF": 0x36, "FHL": 0x47, "FHH": 0x55, "FHF": 0x54,
    "FFL": 0x44, "FFH": 0x46, "FFF": 0x45,
}
GLOBAL_ADDRESS = 0x77
DEFAULT_ADDRESS = 0x45  # ARD-LTC2499 jumpers open

OVER_RANGE = 0xC0000000
UNDER_RANGE = 0x3FFFFFFF


class Rejection(enum.Enum):
    HZ_50_60 = "50/60"
    HZ_50 = "50"
    HZ_60 = "60"


#: conversion time (min, typ, max) in s by (speed, rejection); 2x speed exists for 50/60 Hz rejection only here
CONVERSION_S: dict[tuple[int, Rejection], tuple[float, float, float]] = {
    (1, Rejection.HZ_50_60): (0.1441, 0.1469, 0.1499),
    (1, Rejection.HZ_50): (0.1572, 0.1603, 0.1635),
    (1, Rejection.HZ_60): (0.1310, 0.1336, 0.1363),
    (2, Rejection.HZ_50_60): (0.0722, 0.0736, 0.0751),
}


def select_single(channel: int) -> int:
    """Byte 1 selecting single-ended input ``channel`` (0..15) against COM: ``1 0 EN=1 SGL=1 ODD A2 A1 A0``."""
    if not 0 <= channel <= 15:
        raise ConfigError("LTC2499 single-ended channel must be 0..15", value=channel)
    return 0xB0 | ((channel & 1) << 3) | (channel >> 1)


def select_differential(positive: int, negative: int) -> int:
    """Byte 1 for a differential pair of adjacent inputs (0+/1-, 1+/0-, 2+/3-, ...)."""
    if positive // 2 != negative // 2 or positive == negative or not 0 <= positive <= 15:
        raise ConfigError("LTC2499 differential inputs must be an adjacent pair (2k, 2k+1)",
                          value=(positive, negative))
    return 0xA0 | ((positive & 1) << 3) | (positive >> 1)


def config_byte(speed: int = 1, rejection: Rejection = Rejection.HZ_50_60, temperature: bool = False) -> int:
    """Byte 2: ``EN2 IM FA FB SPD 0 0 0``."""
    if speed not in (1, 2):
        raise ConfigError("LTC2499 speed must be 1 (1x) or 2 (2x)", value=speed)
    if speed == 2 and rejection is not Rejection.HZ_50_60:
        raise ConfigError("2x speed is specified with simultaneous 50/60 Hz rejection only", value=rejection.value)
    fa_fb = {Rejection.HZ_50_60: 0x00, Rejection.HZ_50: 0x10, Rejection.HZ_60: 0x20}[rejection]
    return 0x80 | (0x40 if temperature else 0) | fa_fb | (0x08 if speed == 2 else 0)


@dataclass(frozen=True)
class Selection:
    """What a write selected."""

    channel: int | None  # single-ended input, or the positive input of a differential pair
    differential: bool
    speed: int | None
    rejection: Rejection | None
    temperature: bool | None


def parse_write(data: bytes) -> Selection:
    """Decode a 1- or 2-byte write (the emulator's side). Bytes without their enable bit change nothing."""
    if not 1 <= len(data) <= 2 or data[0] & 0xC0 != 0x80:
        raise ProtocolError(f"LTC2499 write must be 1-2 bytes starting 10xxxxxx, got {data.hex(' ')}")
    b1 = data[0]
    channel: int | None = None
    diff = False
    if b1 & 0x20:  # EN
        diff = not b1 & 0x10
        channel = ((b1 & 0x07) << 1) | ((b1 >> 3) & 1)
    speed = rejection = temp = None
    if len(data) == 2 and data[1] & 0x80:  # EN2
        b2 = data[1]
        temp = bool(b2 & 0x40)
        fa, fb = bool(b2 & 0x20), bool(b2 & 0x10)
        rejection = Rejection.HZ_50_60 if not (fa or fb) else Rejection.HZ_60 if fa and not fb else Rejection.HZ_50
        speed = 2 if b2 & 0x08 else 1
    return Selection(channel, diff, speed, rejection, temp)


def decode_word(data: bytes, vref_v: float) -> tuple[float, int, str]:
    """4 bytes → (volts, signed 24-bit-plus code, range flag ``""``/``"over"``/``"under"``)."""
    if len(data) != 4:
        raise ProtocolError(f"LTC2499 result is 4 bytes, got {len(data)}")
    w = int.from_bytes(data, "big")
    code = ((w >> 6) & 0x3FFFFFF) - (1 << 25)
    fs = vref_v / 2
    if w >= OVER_RANGE:
        return fs, code, "over"
    if w <= UNDER_RANGE:
        return -fs, code, "under"
    return code / (1 << 24) * fs, code, ""


def encode_word(volts: float, vref_v: float) -> bytes:
    """Volts at the input → the 4 bytes the chip returns (over/under-range codes outside ±VREF/2)."""
    fs = vref_v / 2
    if volts >= fs:
        w = OVER_RANGE
    elif volts < -fs:
        w = UNDER_RANGE
    else:
        w = (1 << 31) + int(round(volts / fs * (1 << 30)))
        w = max(UNDER_RANGE + 1, min(OVER_RANGE - 1, w))
    return w.to_bytes(4, "big")


def temperature_k(code24: int, vref_v: float) -> float:
    """Internal sensor: T(K) = DATAOUT24 · VREF / 1570 (datasheet)."""
    return code24 * vref_v / 1570.0


def temperature_code(t_k: float, vref_v: float) -> int:
    return int(round(t_k * 1570.0 / vref_v))


# --- Honeywell HSC ------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class HscSensor:
    part: str
    p_min_pa: float
    p_max_pa: float
    supply_v: float = 5.0
    out_min_fraction: float = 0.10
    out_span_fraction: float = 0.80
    noise_fraction_fs: float = 0.0

    def volts(self, pressure_pa: float) -> float:
        """Transfer function A: Vout = 0.8·Vs/(Pmax − Pmin)·(P − Pmin) + 0.10·Vs, clipped to the output rails."""
        v = (self.out_span_fraction * self.supply_v / (self.p_max_pa - self.p_min_pa) * (pressure_pa - self.p_min_pa)
             + self.out_min_fraction * self.supply_v)
        return min(max(v, 0.0), self.supply_v)

    def pressure_pa(self, volts: float) -> float:
        """Inverse of :meth:`volts` (outside 10-90 % the sensor is beyond its range; values are extrapolated)."""
        return ((volts - self.out_min_fraction * self.supply_v) * (self.p_max_pa - self.p_min_pa)
                / (self.out_span_fraction * self.supply_v) + self.p_min_pa)


def _sensors() -> dict[str, object]:
    return tomllib.loads(resources.files(__package__).joinpath("sensors.toml").read_text(encoding="utf-8"))


def load_sensor(part: str) -> HscSensor:
    data = _sensors()
    if part not in data or part == "board":
        raise ConfigError("unknown pressure sensor part", value=part,
                          allowed=", ".join(k for k in data if k != "board"))
    t = data[part]
    assert isinstance(t, dict)
    return HscSensor(part, float(t["p_min_pa"]), float(t["p_max_pa"]), float(t["supply_v"]),
                     float(t["out_min_fraction"]), float(t["out_span_fraction"]), float(t.get("noise_fraction_fs", 0)))


def board_defaults() -> dict[str, float]:
    t = _sensors()["board"]
    assert isinstance(t, dict)
    return {k: float(v) for k, v in t.items()}
