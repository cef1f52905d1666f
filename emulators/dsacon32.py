"""Emulated Weiss DSACON32m tactile controller with its resistive matrices, speaking the binary protocol of
shared/protocols/dsacon32.md over a pty at 115200 baud.

Modelled: the power-up (``ESC[5n`` three times ~7 s after power-on, commands accepted after ~8 s); controller,
sensor and matrix info from a layout (data: ``dsacon32_layouts.toml``: SDH 6×14/6×13, seed 003's three 8×5); every
packet id; push mode at the requested frame rate, but a frame only starts when the UART has finished the previous
bytes, so the rate never exceeds what 115200 baud carries for the frame's size; RLE; single frames; the firmware
quirks by version (data: ``drivers/dsacon32/firmware.toml``: no reply to persistent writes, threshold commands from
R268, no single-frame mode up to R288 except R269); volatile vs persistent sensitivity and threshold (persistent
survive a power cycle).

Each cell: the pressure the contact puts on it (cell mean, Pa) → elastomer crosstalk to the neighbours →
hysteresis (unloading above loading) → sensitivity gain → the S-shaped resistive response → noise → 12-bit
saturation → the threshold. Pressures come from the physics scene's pad contacts (``scene``), or from a scripted
press (``contact`` option: a bar pressed and released periodically, for bench use without a hand).

The firmware core (:class:`Dsacon32Firmware`) does not know the rig: it gets bytes and the sim time, and a
callable for the pressure images.
"""

from __future__ import annotations

import math
import struct
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from touchstack.drivers.dsacon32 import codec as c

from .device import Channel, DeviceEmulator, EmulatorContext, StreamChannel
from .registry import register_emulator

LAYOUTS_FILE = Path(__file__).with_name("dsacon32_layouts.toml")
CALIBRATION_FILE = Path(__file__).with_name("dsacon32_calibration.csv")
BURST = b"\x1b[5n"
PressureSource = Callable[[float], list[np.ndarray]]


@dataclass(frozen=True)
class MatrixSpec:
    name: str
    cells_x: int
    cells_y: int
    texel_mm: float
    pad: str
    center_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    theta_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        return self.cells_y, self.cells_x

    @property
    def pitch_m(self) -> float:
        return self.texel_mm * 1e-3


@dataclass(frozen=True)
class Layout:
    name: str
    description: str
    sensor_descriptor: str
    matrices: tuple[MatrixSpec, ...]
    sensor: dict[str, float]


def load_layout(name: str) -> Layout:
    data = tomllib.loads(LAYOUTS_FILE.read_text())
    sensor = dict(data.pop("sensor"))
    if name not in data:
        raise ValueError(f"unknown DSACON32 layout {name!r}; known: {', '.join(data)} (in {LAYOUTS_FILE})")
    d = data[name]
    mats = tuple(MatrixSpec(m["name"], int(m["cells_x"]), int(m["cells_y"]), float(m.get("texel_mm", d["texel_mm"])),
                            str(m.get("pad", "")), tuple(m.get("center_mm", (0.0, 0.0, 0.0))),
                            tuple(m.get("theta_rad", (0.0, 0.0, 0.0))))
                 for m in d["matrices"])
    return Layout(name, d["description"], d["sensor_descriptor"], mats, sensor)


# --- the sensing chain ----------------------------------------------------------------------------------------------

class ResistiveResponse:
    """Pressure → counts (loading curve) and its inverse, at a given sensitivity gain."""

    def __init__(self, p: dict[str, float]) -> None:
        self.p_half_pa = float(p["p_half_pa"])
        self.n = float(p["exponent"])
        self.headroom = float(p["headroom"])

    def counts(self, pressure_pa: np.ndarray, gain: float = 1.0) -> np.ndarray:
        x = np.maximum(pressure_pa, 0.0) * gain / self.p_half_pa
        xn = x ** self.n
        return c.TEXEL_MAX * self.headroom * xn / (1.0 + xn)

    def pressure_pa(self, counts: np.ndarray, gain: float = 1.0) -> np.ndarray:
        y = np.clip(np.asarray(counts, np.float64) / (c.TEXEL_MAX * self.headroom), 0.0, 1.0 - 1e-12)
        return self.p_half_pa / gain * (y / (1.0 - y)) ** (1.0 / self.n)


class MatrixChannel:
    """One matrix's cells with their hysteresis state."""

    def __init__(self, spec: MatrixSpec, params: dict[str, float], rng: np.random.Generator) -> None:
        self.spec = spec
        self.response = ResistiveResponse(params)
        self.hysteresis = float(params["hysteresis"])
        self.crosstalk = float(params["crosstalk"])
        self.noise_counts = float(params["noise_counts"])
        self.rng = rng
        self._peak = np.zeros(spec.shape)

    def reset(self) -> None:
        self._peak[:] = 0.0

    def sample(self, pressure_pa: np.ndarray, gain: float, threshold: int) -> np.ndarray:
        p = np.maximum(np.asarray(pressure_pa, np.float64), 0.0)
        if p.shape != self.spec.shape:
            raise ValueError(f"{self.spec.name}: pressure image {p.shape} does not match the matrix "
                             f"{self.spec.shape} (cells_y, cells_x)")
        if self.crosstalk:
            k = self.crosstalk
            spread = p * (1.0 - 4 * k)
            padded = np.pad(p, 1)
            spread += k * (padded[:-2, 1:-1] + padded[2:, 1:-1] + padded[1:-1, :-2] + padded[1:-1, 2:])
            # what leaks off the pad edge is lost, as on the real elastomer
            p = spread
        # hysteresis: the loading curve while the load grows, above it while it falls back from its peak
        loading = p >= self._peak
        self._peak = np.where(loading, p, self._peak)
        safe_peak = np.where(self._peak > 0, self._peak, 1.0)
        seen = np.where(loading, p, p + self.hysteresis * (self._peak - p) * p / safe_peak)
        self._peak = np.where(p <= 1.0, 0.0, self._peak)  # fully unloaded: the elastomer has recovered
        counts = self.response.counts(seen, gain)
        if self.noise_counts:
            counts = counts + self.rng.normal(0.0, self.noise_counts, counts.shape)
        out = np.clip(np.rint(counts), 0, c.TEXEL_MAX).astype(np.uint16)
        out[out < threshold] = 0
        return out


def write_nominal_calibration(path: Path = CALIBRATION_FILE, points: int = 96) -> Path:
    """The loading curve at factory sensitivity as a counts → pressure table (the driver's ``calibration``)."""
    layout_params = tomllib.loads(LAYOUTS_FILE.read_text())["sensor"]
    resp = ResistiveResponse(layout_params)
    counts = np.unique(np.round(np.linspace(0, 1, points) ** 2 * c.TEXEL_MAX)).astype(int)
    p = resp.pressure_pa(counts)
    lines = ["counts,pressure_pa"] + [f"{int(k)},{v:.3f}" for k, v in zip(counts, p)]
    path.write_text("\n".join(lines) + "\n")
    return path


# --- a scripted press (bench use, no hand) --------------------------------------------------------------------------

@dataclass
class ScriptedPress:
    """A straight bar ``width_mm`` wide and ``length_mm`` long pressed onto matrix ``matrix`` (``-1``: every matrix)
    at ``angle_deg`` from the pad's x axis, centred ``offset_mm`` from the pad centre; pressure follows
    ``peak_pa · ½(1 − cos 2πt/period_s)`` (a press and release every period). ``pattern = "dense"`` instead loads
    every cell with a smooth random field (the worst case for RLE)."""

    matrix: int = 0
    width_mm: float = 10.0
    length_mm: float = 60.0
    angle_deg: float = 0.0
    offset_mm: tuple[float, float] = (0.0, 0.0)
    peak_pa: float = 80_000.0
    period_s: float = 2.0
    pattern: str = "bar"
    supersample: int = 8
    _cache: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    def coverage(self, spec: MatrixSpec) -> np.ndarray:
        """Fraction of each cell under the bar (cell-mean), by supersampling."""
        rows, cols = spec.shape
        pitch = spec.texel_mm
        s = self.supersample
        u = (np.arange(s) + 0.5) / s - 0.5
        yy = (np.arange(rows)[:, None] + u[None, :]).ravel() * pitch
        xx = (np.arange(cols)[:, None] + u[None, :]).ravel() * pitch
        X, Y = np.meshgrid(xx, yy)
        cx = (cols - 1) * pitch / 2 + self.offset_mm[0]
        cy = (rows - 1) * pitch / 2 + self.offset_mm[1]
        a = math.radians(self.angle_deg)
        along = (X - cx) * math.cos(a) + (Y - cy) * math.sin(a)
        across = -(X - cx) * math.sin(a) + (Y - cy) * math.cos(a)
        inside = (np.abs(along) <= self.length_mm / 2) & (np.abs(across) <= self.width_mm / 2)
        return inside.reshape(rows, s, cols, s).mean(axis=(1, 3))

    def images(self, t_s: float, specs: tuple[MatrixSpec, ...], rng: np.random.Generator) -> list[np.ndarray]:
        level = 0.5 * (1.0 - math.cos(2 * math.pi * t_s / self.period_s)) if self.period_s > 0 else 1.0
        out = []
        for i, spec in enumerate(specs):
            if self.matrix not in (-1, i):
                out.append(np.zeros(spec.shape))
                continue
            if self.pattern == "dense":
                base = 0.3 + 0.7 * rng.random(spec.shape)  # varies per cell and per frame: no runs for RLE
                out.append(base * self.peak_pa * max(level, 0.2))
                continue
            if i not in self._cache:
                self._cache[i] = self.coverage(spec)
            out.append(self._cache[i] * self.peak_pa * level)
        return out


# --- the firmware ---------------------------------------------------------------------------------------------------

@dataclass
class Settings:
    sensitivity: list[float]
    threshold: list[int]


class Dsacon32Firmware:
    """The controller: protocol, clock, acquisition, settings. ``write`` sends bytes; ``pressures(t)`` gives one
    (cells_y, cells_x) Pa image per matrix."""

    def __init__(self, layout: Layout, pressures: PressureSource, write: Callable[[bytes], None],
                 rng: np.random.Generator, *, firmware: int = 288, serial: int = 0x0D5A0032,
                 baud: int = 115200, boot_s: float = 7.0, ready_s: float = 8.0, clock_start_ms: int = 0,
                 fullscale_encoding: str = "u32") -> None:
        self.layout = layout
        self.pressures = pressures
        self._write = write
        self.rng = rng
        self.traits = c.firmware_traits(firmware)
        self.serial = serial
        self.byte_s = 10.0 / baud
        self.boot_s, self.ready_s = boot_s, max(ready_s, boot_s)
        self.clock_start_ms = clock_start_ms
        self.fullscale_encoding = fullscale_encoding
        sp = layout.sensor
        self.factory = Settings([float(sp["factory_sensitivity"])] * len(layout.matrices),
                                [int(sp["factory_threshold"])] * len(layout.matrices))
        self.flash = Settings(list(self.factory.sensitivity), list(self.factory.threshold))
        self.active = Settings(list(self.flash.sensitivity), list(self.flash.threshold))
        self.channels = [MatrixChannel(m, sp, rng) for m in layout.matrices]
        self.nb_cells = sum(m.cells_x * m.cells_y for m in layout.matrices)
        self.decoder = c.PacketDecoder(max_payload=64)
        self.drift_pa: Callable[[float], float] = lambda t: 0.0
        # counters the tests and benchmarks read
        self.frames_sent: list[int] = []  # device timestamps of every frame put on the wire
        self.frame_bytes: list[int] = []
        self.rejected_requests = 0
        self.history: dict[int, np.ndarray] | None = None  # set to {} to keep every frame's texels by timestamp
        self.power_on(0.0)

    # -- power and clock -----------------------------------------------------------------------------------------
    def power_on(self, t_s: float) -> None:
        self.t_on = t_s
        self.active = Settings(list(self.flash.sensitivity), list(self.flash.threshold))
        self.acquiring = False
        self.single = False
        self.rle = False
        self.period_s = 0.0
        self.next_due_s = 0.0
        self.line_free_s = t_s
        self.bursts_left = [t_s + self.boot_s + k * 0.41 for k in range(3)]  # 3× within ~0.82 s
        self.decoder.clear()
        self.last_texels = np.zeros(self.nb_cells, np.uint16)
        for ch in self.channels:
            ch.reset()

    def ready(self, t_s: float) -> bool:
        return t_s >= self.t_on + self.ready_s

    def timestamp_ms(self, t_s: float) -> int:
        return (self.clock_start_ms + int(math.floor((t_s - self.t_on) * 1000.0 + 1e-9))) & 0xFFFFFFFF

    def send(self, data: bytes, t_s: float) -> None:
        self.line_free_s = max(self.line_free_s, t_s) + len(data) * self.byte_s
        self._write(data)

    # -- sampling ------------------------------------------------------------------------------------------------
    def sample(self, t_s: float) -> np.ndarray:
        images = self.pressures(t_s)
        drift = self.drift_pa(t_s)
        parts = []
        for m, (ch, img) in enumerate(zip(self.channels, images)):
            gain = self.active.sensitivity[m] / self.factory.sensitivity[m]
            parts.append(ch.sample(np.asarray(img) + drift, gain, self.active.threshold[m]).ravel())
        self.last_texels = np.concatenate(parts) if parts else np.zeros(0, np.uint16)
        return self.last_texels

    def step(self, t_s: float) -> None:
        while self.bursts_left and t_s >= self.bursts_left[0]:
            self.bursts_left.pop(0)
            self.send(BURST, t_s)
        if not self.acquiring or t_s < self.next_due_s or t_s < self.line_free_s - 1e-12:
            return
        ts = self.timestamp_ms(t_s)
        payload = c.encode_full_frame(ts, self.sample(t_s), rle=self.rle)
        frame = c.encode_packet(c.PacketId.FULL_FRAME, payload)
        self.send(frame, t_s)
        self.frames_sent.append(ts)
        if self.history is not None:
            self.history[ts] = self.last_texels.copy()
        self.frame_bytes.append(len(frame))
        if self.single:
            self.acquiring = self.single = False
            return
        self.next_due_s += self.period_s
        if self.next_due_s < t_s:  # the wire (or fps 0 on old firmware) held us back: no catch-up burst
            self.next_due_s = t_s

    # -- host commands -------------------------------------------------------------------------------------------
    def on_bytes(self, data: bytes, t_s: float) -> None:
        if not self.ready(t_s):
            return  # still booting: the UART is not listened to
        for item in self.decoder.feed(data):
            if isinstance(item, c.Rejected):
                if item.kind != "garbage":
                    self.rejected_requests += 1
                if item.kind == "unknown_id":
                    self.reply(item.pid, c.encode_error(c.ErrorCode.CMD_UNKNOWN), t_s)
                continue
            self.handle(item, t_s)

    def reply(self, pid: int, payload: bytes, t_s: float) -> None:
        self.send(c.encode_packet(pid, payload), t_s)

    def error(self, pid: int, code: c.ErrorCode, t_s: float) -> None:
        self.reply(pid, c.encode_error(code), t_s)

    def handle(self, pkt: c.Packet, t_s: float) -> None:
        pid = pkt.pid
        if pid == c.PacketId.FULL_FRAME:
            return self.error(pid, c.ErrorCode.CMD_UNKNOWN, t_s)
        try:
            args = c.decode_request(pkt)
        except c.ProtocolError:
            need = struct.calcsize(c.REQUEST_FORMATS[pid])
            code = c.ErrorCode.CMD_NOT_ENOUGH_PARAMS if len(pkt.payload) < need else c.ErrorCode.CMD_FORMAT_ERROR
            return self.error(pid, code, t_s)
        handler = getattr(self, "_on_" + c.PacketId(pid).name.lower())
        handler(t_s, *args)

    def _matrix_ok(self, pid: int, m: int, t_s: float) -> bool:
        if 0 <= m < len(self.channels):
            return True
        self.error(pid, c.ErrorCode.INDEX_OUT_OF_BOUNDS, t_s)
        return False

    def _on_query_controller_configuration(self, t_s: float) -> None:
        status = c.ControllerInfo.STATUS_OPERABLE | (c.ControllerInfo.STATUS_ACQUIRING if self.acquiring else 0)
        info = c.ControllerInfo(0, self.serial, 1, self.traits.version, status,
                                c.ControllerInfo.FEATURE_RS232 | c.ControllerInfo.FEATURE_USB
                                | c.ControllerInfo.FEATURE_CAN, 1, 0, 1_000_000, 0x02)
        self.reply(c.PacketId.QUERY_CONTROLLER_CONFIGURATION, info.encode(), t_s)

    def _on_query_sensor_configuration(self, t_s: float) -> None:
        info = c.SensorInfo(0, len(self.channels), 0, 1, self.serial ^ 0x5A5A, 0)
        self.reply(c.PacketId.QUERY_SENSOR_CONFIGURATION, info.encode(), t_s)

    def _on_query_matrix_configuration(self, t_s: float, m: int) -> None:
        pid = c.PacketId.QUERY_MATRIX_CONFIGURATION
        if not self._matrix_ok(pid, m, t_s):
            return
        s = self.layout.matrices[m]
        fs = struct.pack("<I", c.TEXEL_MAX) if self.fullscale_encoding == "u32" else struct.pack("<f", c.TEXEL_MAX)
        info = c.MatrixInfo(0, s.texel_mm, s.texel_mm, s.cells_x, s.cells_y, struct.pack("<HI", m, self.serial),
                            bytes(2), 1, s.center_mm, s.theta_rad, fs, 0)
        self.reply(pid, info.encode(), t_s)

    def _on_configure_data_acquisition(self, t_s: float, flags: int, fps: int) -> None:
        pid = c.PacketId.CONFIGURE_DATA_ACQUISITION
        self.rle = bool(flags & c.ACQ_RLE)
        self.reply(pid, c.encode_error(c.ErrorCode.SUCCESS), t_s)
        if not flags & c.ACQ_ON:
            self.acquiring = self.single = False
            return
        self.acquiring = True
        self.single = fps == 0 and (self.traits.single_frame or bool(flags & c.ACQ_SINGLE_SHOT))
        # old firmware asked for one frame pushes as fast as it can (the client stops it)
        self.period_s = 1.0 / fps if fps > 0 else 0.0
        self.next_due_s = t_s

    def _on_read_matrix_mask(self, t_s: float, kind: int, m: int) -> None:
        pid = c.PacketId.READ_MATRIX_MASK
        if not self._matrix_ok(pid, m, t_s):
            return
        spec = self.layout.matrices[m]
        if kind == 0:
            mask = np.ones(spec.shape, bool)
        elif kind == 1:
            start = sum(s.cells_x * s.cells_y for s in self.layout.matrices[:m])
            mask = self.last_texels[start:start + spec.cells_x * spec.cells_y].reshape(spec.shape) > 0
        else:
            return self.error(pid, c.ErrorCode.INVALID_PARAMETER, t_s)
        self.reply(pid, c.encode_mask_reply(0, mask), t_s)

    def _on_read_descriptor_string(self, t_s: float, kind: int, m: int) -> None:
        pid = c.PacketId.READ_DESCRIPTOR_STRING
        if kind == 0:
            text = self.layout.sensor_descriptor
        elif kind == 1 and self._matrix_ok(pid, m, t_s):
            text = self.layout.matrices[m].name
        elif kind == 1:
            return
        else:
            return self.error(pid, c.ErrorCode.INVALID_PARAMETER, t_s)
        self.reply(pid, c.encode_error(0) + text.encode("ascii") + b"\x00", t_s)

    def _on_loop(self, t_s: float) -> None:
        self.error(c.PacketId.LOOP, c.ErrorCode.SUCCESS, t_s)  # reply UNCONFIRMED: an error code

    def _on_query_controller_state(self, t_s: float) -> None:
        self.error(c.PacketId.QUERY_CONTROLLER_STATE, c.ErrorCode.SUCCESS, t_s)

    def _on_set_properties_sample_rate(self, t_s: float, rate: int) -> None:
        self.error(c.PacketId.SET_PROPERTIES_SAMPLE_RATE, c.ErrorCode.SUCCESS, t_s)  # reply UNCONFIRMED

    def _on_set_properties_control_vector_for_matrix(self, t_s: float, m: int, bits: int) -> None:
        pid = c.PacketId.SET_PROPERTIES_CONTROL_VECTOR_FOR_MATRIX
        if self._matrix_ok(pid, m, t_s):
            self.error(pid, c.ErrorCode.SUCCESS, t_s)  # reply UNCONFIRMED

    def _targets(self, pid: int, flags: int, m: int, t_s: float) -> list[int] | None:
        if flags & c.ADJ_ALL_MATRICES:
            return list(range(len(self.channels)))
        return [m] if self._matrix_ok(pid, m, t_s) else None

    def _on_adjust_matrix_sensitivity(self, t_s: float, flags: int, m: int, value: float) -> None:
        pid = c.PacketId.ADJUST_MATRIX_SENSITIVITY
        targets = self._targets(pid, flags, m, t_s)
        if targets is None:
            return
        if not flags & c.ADJ_RESET_FACTORY and not 0.0 <= value <= 1.0:
            return self.error(pid, c.ErrorCode.RANGE_ERROR, t_s)
        for k in targets:
            v = self.factory.sensitivity[k] if flags & c.ADJ_RESET_FACTORY else float(value)
            self.active.sensitivity[k] = v
            if flags & c.ADJ_PERSISTENT:
                self.flash.sensitivity[k] = v
        if not flags & c.ADJ_PERSISTENT or self.traits.persistent_write_reply:
            self.error(pid, c.ErrorCode.SUCCESS, t_s)

    def _on_get_sensitivity_adjustment_info(self, t_s: float, m: int) -> None:
        pid = c.PacketId.GET_SENSITIVITY_ADJUSTMENT_INFO
        if self._matrix_ok(pid, m, t_s):
            info = c.SensitivityInfo(0, c.SENS_USER_ADJUSTABLE, self.active.sensitivity[m], self.factory.sensitivity[m])
            self.reply(pid, info.encode(), t_s)

    def _on_set_matrix_threshold(self, t_s: float, flags: int, m: int, value: int) -> None:
        pid = c.PacketId.SET_MATRIX_THRESHOLD
        if not self.traits.threshold_commands:
            return self.error(pid, c.ErrorCode.CMD_UNKNOWN, t_s)
        targets = self._targets(pid, flags, m, t_s)
        if targets is None:
            return
        if value > c.TEXEL_MAX:
            return self.error(pid, c.ErrorCode.RANGE_ERROR, t_s)
        for k in targets:
            v = self.factory.threshold[k] if flags & c.ADJ_RESET_FACTORY else int(value)
            self.active.threshold[k] = v
            if flags & c.ADJ_PERSISTENT:
                self.flash.threshold[k] = v
        if not flags & c.ADJ_PERSISTENT or self.traits.persistent_write_reply:
            self.error(pid, c.ErrorCode.SUCCESS, t_s)

    def _on_get_matrix_threshold(self, t_s: float, m: int) -> None:
        pid = c.PacketId.GET_MATRIX_THRESHOLD
        if not self.traits.threshold_commands:
            return self.error(pid, c.ErrorCode.CMD_UNKNOWN, t_s)
        if self._matrix_ok(pid, m, t_s):
            self.reply(pid, c.encode_threshold_reply(0, self.active.threshold[m]), t_s)


# --- the rig binding ------------------------------------------------------------------------------------------------

def _scene_pressures(world: Any, layout: Layout, gripper_pads: dict[str, str]) -> PressureSource:
    """Per-taxel contact pressure (mean over each cell, Pa) of each matrix's pad in the physics scene."""
    scene = getattr(world, "scene", None)
    gripper = getattr(scene, "gripper", None)
    if gripper is None:
        raise ValueError("the dsacon32 emulator reads the pads of the scene's gripper, and this rig's [scene] has "
                         "no gripper; add one (e.g. gripper = \"three_finger_hand\") or a scripted `contact` option")
    pads = []
    for m in layout.matrices:
        name = gripper_pads.get(m.name, m.pad)
        pad = gripper.pads.get(name)
        if pad is None:
            raise ValueError(f"dsacon32 matrix {m.name} reads pad {name!r}, which gripper {gripper.name} lacks "
                             f"(pads: {', '.join(gripper.pads)}); set the `pads` option")
        if (pad.geometry.rows, pad.geometry.cols) != m.shape:
            raise ValueError(f"pad {name} is {pad.geometry.rows}x{pad.geometry.cols} taxels, matrix {m.name} "
                             f"{m.cells_y}x{m.cells_x}")
        pads.append(pad)

    def images(t_s: float) -> list[np.ndarray]:
        return [np.asarray(pad.taxel_pressures_pa(), np.float64).reshape(pad.geometry.rows, pad.geometry.cols)
                for pad in pads]
    return images


@register_emulator("dsacon32")
class Dsacon32Emulator(DeviceEmulator):
    """Rig device. Options: ``layout`` ("three-finger" | "sdh"), ``firmware`` (sw version, e.g. 268, 269, 288,
    400), ``serial``, ``baud``, ``boot_s``/``ready_s`` (power-up timing), ``clock_start_ms`` (device clock at power-on,
    e.g. near 2**32 to test the wrap), ``fullscale_encoding`` ("u32" | "f32"), ``contact`` (a table of
    :class:`ScriptedPress` fields instead of the scene), ``sensor`` (overrides of the layout file's [sensor]),
    ``pads`` ({matrix name: scene pad name} when the gripper names its pads differently)."""

    driver_type = "dsacon32"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        o = dict(ctx.options)
        known = {"layout", "firmware", "serial", "baud", "boot_s", "ready_s", "clock_start_ms", "fullscale_encoding",
                 "contact", "sensor", "pads"}
        unknown = sorted(set(o) - known)
        if unknown:
            raise ValueError(f"dsacon32 {ctx.name}: unknown option(s) {', '.join(unknown)}; known: "
                             f"{', '.join(sorted(known))}")
        layout = load_layout(str(o.get("layout", "three-finger")))
        if "sensor" in o:
            bad = sorted(set(o["sensor"]) - set(layout.sensor))
            if bad:
                raise ValueError(f"dsacon32 {ctx.name}: unknown sensor parameter(s) {', '.join(bad)}")
            layout = Layout(layout.name, layout.description, layout.sensor_descriptor, layout.matrices,
                            {**layout.sensor, **{k: float(v) for k, v in o["sensor"].items()}})
        self.layout = layout
        self.baud = int(o.get("baud", 115200))
        self.gripper_pads = {str(k): str(v) for k, v in dict(o.get("pads", {})).items()}
        self.press: ScriptedPress | None = None
        if "contact" in o:
            spec = dict(o["contact"])
            if "offset_mm" in spec:
                spec["offset_mm"] = tuple(spec["offset_mm"])
            self.press = ScriptedPress(**spec)
        self._fw_kwargs = dict(firmware=int(o.get("firmware", 288)), serial=int(o.get("serial", 0x0D5A0032)),
                               baud=self.baud, boot_s=float(o.get("boot_s", 7.0)), ready_s=float(o.get("ready_s", 8.0)),
                               clock_start_ms=int(o.get("clock_start_ms", 0)),
                               fullscale_encoding=str(o.get("fullscale_encoding", "u32")))
        self.fw: Dsacon32Firmware | None = None

    def channel(self) -> Channel:
        return StreamChannel(kind="pty", baud=self.baud)

    def port_options(self) -> dict[str, Any]:
        return {"baudrate": self.baud, "calibration": str(CALIBRATION_FILE),
                "matrix_names": [m.name for m in self.layout.matrices]}

    def _pressures(self) -> PressureSource:
        if self.press is not None:
            press, specs, rng = self.press, self.layout.matrices, self.ctx.rng
            return lambda t: press.images(t, specs, rng)
        return _scene_pressures(self.world, self.layout, self.gripper_pads)

    def start(self) -> None:
        t = self.world.time_s
        if self.fw is None:
            self.fw = Dsacon32Firmware(self.layout, self._pressures(), self.ctx.link.write, self.ctx.rng,
                                       **self._fw_kwargs)  # type: ignore[arg-type]
            faults = self.ctx.faults
            self.fw.drift_pa = lambda t_s: faults.drift.at(t_s)  # the rig may replace faults.drift at any step
        self.fw.power_on(t)

    def step(self, t_s: float) -> None:
        if self.fw is not None:
            self.fw.step(t_s)

    def on_bytes(self, data: bytes, t_s: float) -> None:
        if self.fw is not None:
            self.fw.on_bytes(data, t_s)

    def unplugged(self) -> None:
        if self.fw is not None:  # power lost: volatile settings go, flash stays; start() powers up again
            self.fw.acquiring = False
