"""Frames: what a driver delivers. Dataclasses with numpy payloads, SI units, raw counts alongside, device time.

``device_time_s`` is the device's own clock (unwrapped, seconds since the device's epoch), never the host's wall clock;
everything downstream of a driver is timed by it. ``seq`` is the driver's count of frames it has delivered, so gaps
between consecutive frames show up as jumps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Frame:
    device_time_s: float
    seq: int


# --- tactile arrays ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PadGeometry:
    """One rectangular sensing pad: ``rows`` × ``cols`` cells at ``pitch_m`` (row pitch, column pitch).

    Cell (r, c) has its centre at ``origin_m + (c * pitch_col, r * pitch_row)`` in the pad's own frame; the pad frame is
    attached to ``link`` (a URDF link name, or the finger's name on real hardware).
    """

    name: str
    rows: int
    cols: int
    pitch_m: tuple[float, float]
    link: str = ""
    origin_m: tuple[float, float] = (0.0, 0.0)

    @property
    def cells(self) -> int:
        return self.rows * self.cols

    def cell_centres_m(self) -> FloatArray:
        """(rows, cols, 2) array of cell centres (x along columns, y along rows) in the pad frame."""
        r, c = np.meshgrid(np.arange(self.rows), np.arange(self.cols), indexing="ij")
        x = self.origin_m[0] + c * self.pitch_m[1]
        y = self.origin_m[1] + r * self.pitch_m[0]
        return np.stack([x, y], axis=-1).astype(np.float64)


@dataclass(frozen=True)
class TactileGeometry:
    pads: tuple[PadGeometry, ...]
    units: str  # physical unit of TactileFrame.values: "N" (force per taxel) or "Pa" (pressure per cell)

    @property
    def cells(self) -> int:
        return sum(p.cells for p in self.pads)


@dataclass(frozen=True)
class TactileFrame(Frame):
    """Taxel values per pad, each (rows, cols), in ``geometry.units``; ``raw`` holds the device's counts."""

    values: tuple[FloatArray, ...]
    raw: tuple[IntArray, ...]
    geometry: TactileGeometry

    def flat(self) -> FloatArray:
        return np.concatenate([v.ravel() for v in self.values])


# --- grippers and servos ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class GripperLimits:
    min_position_m: float
    max_position_m: float
    max_velocity_m_s: float
    max_effort_n: float


@dataclass(frozen=True)
class GripperState(Frame):
    """Opening between the fingers (m), its rate (m/s, positive opening), and the grip effort (N, positive squeezing)."""

    position_m: float
    velocity_m_s: float
    effort_n: float
    motor_current_a: float = float("nan")
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ServoState(Frame):
    """Present state of servos on a bus, one entry per id, in SI units."""

    ids: tuple[int, ...]
    position_rad: FloatArray
    velocity_rad_s: FloatArray
    load_fraction: FloatArray  # signed fraction of the maximum torque
    effort_nm: FloatArray  # load converted to an estimated torque
    raw: dict[str, IntArray] = field(default_factory=dict)


# --- fingertips ------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FingertipFrame(Frame):
    """One BioTac-style sample frame of one sensor.

    Physical units next to raw counts. ``pac_pa`` holds every AC-pressure sample of the frame with its own time in
    ``pac_time_s`` (device time). Missing samples (parity error, sensor silent) are NaN in the physical arrays and -1
    in the raw ones; they are never decoded as data. ``channel_time_s`` holds the sample times of the other channels.
    """

    sensor: int
    pdc_pa: float
    pac_pa: FloatArray
    pac_time_s: FloatArray
    tdc_c: float
    tac_c_s: float
    electrodes_ohm: FloatArray
    raw_pdc: int
    raw_pac: IntArray
    raw_tdc: int
    raw_tac: int
    raw_electrodes: IntArray
    missing: int = 0
    #: device time of the other channels' samples ("pdc", "tdc", "tac": one each; "electrodes": one per electrode)
    channel_time_s: dict[str, FloatArray] = field(default_factory=dict)


# --- cameras ----------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CameraIntrinsics:
    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    model: str = "brown_conrady"
    coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def matrix(self) -> FloatArray:
        return np.array([[self.fx, 0.0, self.ppx], [0.0, self.fy, self.ppy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class RgbdFrame(Frame):
    """Color (H, W, 3, uint8 RGB) and depth (H, W, uint16 counts, aligned to color); metres = counts * depth_scale_m."""

    color: NDArray[np.uint8]
    depth_raw: NDArray[np.uint16]
    depth_scale_m: float
    intrinsics: CameraIntrinsics

    def depth_m(self) -> FloatArray:
        return self.depth_raw.astype(np.float64) * self.depth_scale_m


# --- pressure channels -----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PressureFrame(Frame):
    """Pressure per channel (Pa, gauge or differential as the sensor measures), volts and raw ADC codes beside it."""

    pressure_pa: FloatArray
    volts: FloatArray
    raw: IntArray
    channel_time_s: FloatArray
