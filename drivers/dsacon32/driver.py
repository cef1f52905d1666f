"""Driver for the Weiss DSACON32m tactile controller (SCHUNK SDH, seed 003's Barrett hand) on RS232 at 115200 8N1.

Threads: one reader thread owns the port's input. It decodes packets, puts push frames (id 0x00) into a bounded
newest-wins buffer and replies into a reply queue, so a command waiting for its reply never sees push frames (the SDH
client skips up to five; here any number). Commands are serialised by a lock and written from the caller's thread.

Frames lost on the way are counted in ``health.drops``: frames overwritten in the buffer, and frames missing in the
device's timestamp sequence (corrupted or truncated frames the decoder skipped), estimated from the gap against the
median frame period. ``seq`` is the device-stream index so the same gaps show as jumps.
"""

from __future__ import annotations

import csv
import logging
import math
import queue
import statistics
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base import DeviceInfo, State
from ..errors import (ConfigError, DeviceReportedError, DeviceTimeout, DisconnectedError, LifecycleError,
                      ProtocolError)
from ..frames import FloatArray, IntArray, PadGeometry, TactileFrame, TactileGeometry
from ..interfaces import TactileArray
from ..registry import register_device
from ..transport import open_serial
from . import codec as c

log = logging.getLogger(__name__)

POWER_UP_BURST = b"\x1b[5n"  # "ESC[5n", three times ~7 s after power-up


@dataclass(frozen=True)
class Dsacon32Options:
    baudrate: int = 115200
    framerate_hz: int = 30  # push-mode frame rate requested from the controller
    rle: bool = True  # run-length encoded frames (much shorter for sparse contact)
    calibration: str = ""  # CSV "counts,pressure_pa" (monotonic); empty = values in raw counts
    buffer_frames: int = 8  # frames kept when the host falls behind; the oldest is dropped (and counted)
    reply_timeout_s: float = 1.0
    boot_timeout_s: float = 12.0  # a controller just powered up answers after ~8 s
    sensitivity: float | None = None  # applied to every matrix at configure (volatile), None = leave as is
    threshold: int | None = None  # applied to every matrix at configure (volatile), None = leave as is
    matrix_names: tuple[str, ...] = ()  # pad names (and links) in matrix order, e.g. finger1_distal; default matrixN

    def validate(self) -> None:
        if self.baudrate <= 0:
            raise ValueError(f"baudrate must be positive, got {self.baudrate}")
        if not 0 <= self.framerate_hz <= 0xFFFF:
            raise ValueError(f"framerate_hz must be 0..65535, got {self.framerate_hz}")
        if self.buffer_frames < 1:
            raise ValueError(f"buffer_frames must be ≥ 1, got {self.buffer_frames}")
        if self.sensitivity is not None and not 0.0 <= self.sensitivity <= 1.0:
            raise ValueError(f"sensitivity must be in [0, 1], got {self.sensitivity}")
        if self.threshold is not None and not 0 <= self.threshold <= c.TEXEL_MAX:
            raise ValueError(f"threshold must be 0..{c.TEXEL_MAX}, got {self.threshold}")


@dataclass(frozen=True)
class DsaconFrame(TactileFrame):
    """A tactile frame with the controller's own ms timestamp (as sent, before unwrapping) and, when a calibration
    is loaded, the resulting normal force per matrix (Σ pressure · cell area)."""

    timestamp_ms: int
    force_n: tuple[float, ...]


class Calibration:
    """Counts → pressure (Pa) by piecewise-linear interpolation of a measured curve."""

    def __init__(self, counts: list[float], pressure_pa: list[float], source: str = "") -> None:
        if len(counts) < 2 or any(b <= a for a, b in zip(counts, counts[1:])):
            raise ConfigError("calibration needs ≥ 2 rows with strictly increasing counts", source=source)
        self.counts = np.array(counts, dtype=np.float64)
        self.pressure_pa = np.array(pressure_pa, dtype=np.float64)
        self.source = source

    @classmethod
    def load(cls, path: str) -> Calibration:
        try:
            with open(path, newline="") as f:
                rows = [r for r in csv.DictReader(f)]
        except OSError as e:
            raise ConfigError(f"cannot read calibration: {e.strerror}", source=path, key="calibration") from None
        try:
            return cls([float(r["counts"]) for r in rows], [float(r["pressure_pa"]) for r in rows], source=path)
        except (KeyError, ValueError) as e:
            raise ConfigError(f"calibration CSV needs numeric columns counts,pressure_pa ({e})", source=path,
                              key="calibration") from None

    def __call__(self, counts: IntArray) -> FloatArray:
        out: FloatArray = np.interp(counts.astype(np.float64), self.counts, self.pressure_pa)
        return out


class TimestampUnwrapper:
    """The controller's u32 ms counter → monotonic seconds, across wraps (every 49.7 days)."""

    def __init__(self) -> None:
        self._last: int | None = None
        self._wraps = 0

    def __call__(self, ts_ms: int) -> float:
        if self._last is not None and ts_ms < self._last and self._last - ts_ms > 1 << 31:
            self._wraps += 1
        self._last = ts_ms
        return (self._wraps * (1 << 32) + ts_ms) / 1000.0


@register_device
class Dsacon32(TactileArray[Dsacon32Options]):
    """Weiss DSACON32m tactile sensor controller (SCHUNK SDH matrices, Weiss DSA pads) over RS232."""

    type_name = "dsacon32"
    Options = Dsacon32Options
    port_help = "a serial device (/dev/ttyUSB0) or pyserial URL; the rig's pty symlink when emulated"

    def __init__(self, port: str, options: Dsacon32Options | None = None, *, name: str = "") -> None:
        super().__init__(port, options, name=name)
        self._ser: Any = None
        self._reader: threading.Thread | None = None
        self._closing = threading.Event()
        self._fatal: BaseException | None = None
        # every id passes the framer: an unknown one is counted here, unless it answers what we just sent
        self._decoder = c.PacketDecoder(known_ids=frozenset(range(256)))
        self._pending_pid: int | None = None
        self._replies: queue.Queue[c.Packet] = queue.Queue()
        self._cmd_lock = threading.Lock()
        self._frames: deque[DsaconFrame] = deque()
        self._frame_cv = threading.Condition()
        self._burst_tail = b""
        self.saw_power_up = False
        self.controller: c.ControllerInfo | None = None
        self.sensor: c.SensorInfo | None = None
        self.matrices: list[c.MatrixInfo] = []
        self.traits: c.FirmwareTraits | None = None
        self._geometry: TactileGeometry | None = None
        self._nb_cells = 0
        self._calibration: Calibration | None = None
        self._streaming = False
        self._single_wanted = False
        self._single: queue.Queue[DsaconFrame] = queue.Queue()
        self._unwrap = TimestampUnwrapper()
        self._last_ts_ms: int | None = None
        self._last_frame_bytes = 0
        self._gaps_ms: deque[int] = deque(maxlen=32)
        self._stream_index = -1
        self.rejected: dict[str, int] = {}

    # -- lifecycle -----------------------------------------------------------------------------------------------
    def _do_open(self) -> None:
        o = self.options
        if o.calibration:
            self._calibration = Calibration.load(o.calibration)
        self._ser = open_serial(self.port, o.baudrate, timeout_s=0.02)
        self._closing.clear()
        self._fatal = None
        self._decoder.clear()
        self._burst_tail = b""
        self._reader = threading.Thread(target=self._read_loop, name=f"{self.name}-reader", daemon=True)
        self._reader.start()

    def _do_configure(self) -> None:
        self._wait_until_ready()
        info = c.ControllerInfo.decode(self._request(c.query_controller_configuration(), check_size=False))
        self.controller = info
        self.traits = c.firmware_traits(info.sw_version)
        self.sensor = c.SensorInfo.decode(self._request(c.query_sensor_configuration(), check_size=False))
        self.matrices = [c.MatrixInfo.decode(self._request(c.query_matrix_configuration(m), check_size=False))
                         for m in range(self.sensor.nb_matrices)]
        names = self.options.matrix_names
        if names and len(names) != len(self.matrices):
            raise ConfigError(f"{len(names)} matrix_names for a controller with {len(self.matrices)} matrices",
                              key="matrix_names", value=list(names))
        pads = []
        for m, mi in enumerate(self.matrices):
            # texel height is the pitch along y (rows), width along x (columns); the sheet gives mm
            # f32 on the wire: 2.3 arrives as 2.2999999523; a µm is far below any texel
            pitch_m = (round(mi.texel_height_mm, 3) * 1e-3, round(mi.texel_width_mm, 3) * 1e-3)
            name = names[m] if names else f"matrix{m}"
            pads.append(PadGeometry(name=name, rows=mi.cells_y, cols=mi.cells_x, pitch_m=pitch_m, link=name,
                                    origin_m=(0.0, 0.0)))
        self._geometry = TactileGeometry(tuple(pads), "Pa" if self._calibration else "counts")
        self._nb_cells = sum(mi.cells for mi in self.matrices)
        # from now on a corrupted size field is rejected at once instead of stalling the stream
        self._decoder.size_limits = c.response_size_limits(self._nb_cells)
        o = self.options
        if o.sensitivity is not None:
            self.set_sensitivity(o.sensitivity, matrix=None)
        if o.threshold is not None:
            self.set_threshold(o.threshold, matrix=None)

    def _do_start(self) -> None:
        flags = c.ACQ_ON | (c.ACQ_RLE if self.options.rle else 0)
        self._last_ts_ms = None
        self._gaps_ms.clear()
        with self._frame_cv:
            self._frames.clear()  # nothing from an earlier run
        self._streaming = True
        try:
            self._request(c.configure_data_acquisition(flags, self.options.framerate_hz))
        except BaseException:
            self._streaming = False
            raise

    def _do_stop(self) -> None:
        if self._fatal is not None:  # the port is gone: nothing to tell the controller
            self._streaming = False
            return
        self._stop_acquisition()

    def _do_close(self) -> None:
        self._closing.set()
        if self._reader is not None:
            self._reader.join(timeout=2.0)
        if self._ser is not None:
            try:
                self._ser.close()
            except OSError:
                pass
        self._ser = None

    def info(self) -> DeviceInfo:
        ci = self.controller
        if ci is None:
            return DeviceInfo(type=self.type_name, port=self.port)
        return DeviceInfo(type=self.type_name, port=self.port, model="DSACON32m", serial=f"{ci.serial:08X}",
                          firmware=f"R{ci.sw_version}",
                          extra={"matrices": len(self.matrices), "cells": self._nb_cells,
                                 "sensor_serial": self.sensor.serial if self.sensor else 0,
                                 "saw_power_up": self.saw_power_up})

    # -- tactile array interface ---------------------------------------------------------------------------------
    @property
    def geometry(self) -> TactileGeometry:
        if self._geometry is None:
            raise LifecycleError(f"{self.name}: geometry is known after configure()")
        return self._geometry

    def read_frame(self, timeout_s: float = 1.0) -> DsaconFrame:
        """The oldest buffered push frame (the buffer keeps the newest ``buffer_frames``)."""
        self.require_running("read frames")
        deadline = time.monotonic() + timeout_s
        with self._frame_cv:
            while not self._frames:
                self._raise_if_dead()
                left = deadline - time.monotonic()
                if left <= 0:
                    self.health.count("timeouts")
                    raise DeviceTimeout(f"{self.name}: no tactile frame within {timeout_s:.2f} s on {self.port} "
                                        f"(requested {self.options.framerate_hz} fps)")
                self._frame_cv.wait(min(left, 0.1))
            return self._frames.popleft()

    def read_latest(self, timeout_s: float = 1.0) -> DsaconFrame:
        """The newest frame; older buffered ones are discarded and counted as drops."""
        f = self.read_frame(timeout_s)
        with self._frame_cv:
            if self._frames:
                self.health.count("drops", len(self._frames))
                f = self._frames.pop()
                self._frames.clear()
        return f

    def single_frame(self, timeout_s: float = 2.0) -> DsaconFrame:
        """One frame on request, outside push mode (configured, not started)."""
        if self.state is not State.CONFIGURED:
            raise LifecycleError(f"{self.name}: single frames are taken when configured and not streaming "
                                 f"(state {self.state.value}); stop() first")
        assert self.traits is not None
        while not self._single.empty():
            self._single.get_nowait()
        self._single_wanted = True
        try:
            flags = c.ACQ_ON | (c.ACQ_RLE if self.options.rle else 0)
            self._request(c.configure_data_acquisition(flags, 0))
            try:
                frame = self._single.get(timeout=timeout_s)
            except queue.Empty:
                self.health.count("timeouts")
                raise DeviceTimeout(f"{self.name}: no frame within {timeout_s:.2f} s after a single-frame "
                                    "request") from None
        finally:
            self._single_wanted = False
            if not self.traits.single_frame:
                # firmware ≤ R288 (except R269) keeps pushing after a single-frame request: stop it, as SDHLibrary does
                self._stop_acquisition()
        return frame

    # -- configuration commands ----------------------------------------------------------------------------------
    def get_sensitivity(self, matrix: int) -> c.SensitivityInfo:
        self._check_matrix(matrix)
        return c.SensitivityInfo.decode(self._request(c.get_sensitivity_adjustment_info(matrix),
                                                      check_size=False))

    def set_sensitivity(self, sensitivity: float, matrix: int | None = None, *, persistent: bool = False,
                        reset_to_factory: bool = False) -> None:
        """Sensitivity in [0, 1] of one matrix or (``matrix=None``) all. Persistent writes get no reply from the
        firmware: the value is read back instead."""
        if not 0.0 <= sensitivity <= 1.0:
            raise ValueError(f"sensitivity must be in [0, 1], got {sensitivity}")
        flags = self._adj_flags(matrix, persistent, reset_to_factory)
        req = c.adjust_matrix_sensitivity(flags, matrix or 0, sensitivity)
        if persistent:
            self._send_unanswered(req)
            for m in ([matrix] if matrix is not None else range(len(self.matrices))):
                got = self.get_sensitivity(m)
                want = got.factory if reset_to_factory else sensitivity
                if abs(got.current - want) > 1e-6:
                    raise ProtocolError(f"{self.name}: persistent sensitivity write to matrix {m} did not take "
                                        f"(reads {got.current:.4f}, wrote {want:.4f})")
        else:
            self._request(req)

    def get_threshold(self, matrix: int) -> int:
        self._check_matrix(matrix)
        err, thr = c.decode_threshold_reply(self._request(c.get_matrix_threshold(matrix), check_size=False))
        return thr

    def set_threshold(self, threshold: int, matrix: int | None = None, *, persistent: bool = False,
                      reset_to_factory: bool = False) -> None:
        """Texel threshold 0..4095 (firmware ≥ R268). Persistent writes are read back, the firmware does not reply."""
        if not 0 <= threshold <= c.TEXEL_MAX:
            raise ValueError(f"threshold must be 0..{c.TEXEL_MAX}, got {threshold}")
        flags = self._adj_flags(matrix, persistent, reset_to_factory)
        req = c.set_matrix_threshold(flags, matrix or 0, threshold)
        if persistent:
            self._send_unanswered(req)
            if not reset_to_factory:
                for m in ([matrix] if matrix is not None else range(len(self.matrices))):
                    got = self.get_threshold(m)
                    if got != threshold:
                        raise ProtocolError(f"{self.name}: persistent threshold write to matrix {m} did not take "
                                            f"(reads {got}, wrote {threshold})")
        else:
            self._request(req)

    def read_mask(self, matrix: int, dynamic: bool = False) -> np.ndarray[Any, np.dtype[np.bool_]]:
        self._check_matrix(matrix)
        mi = self.matrices[matrix]
        payload = self._request(c.read_matrix_mask(1 if dynamic else 0, matrix), check_size=False)
        return c.decode_mask_reply(payload, mi.cells_x, mi.cells_y)[1]

    def descriptor(self, matrix: int | None = None) -> str:
        """The sensor's descriptor string, or a matrix's with ``matrix``."""
        payload = self._request(c.read_descriptor_string(0 if matrix is None else 1, matrix or 0),
                                check_size=False)
        return c.decode_descriptor_reply(payload)[1]

    def controller_state(self) -> None:
        """Raises DeviceReportedError when the controller reports a fault."""
        self._request(c.query_controller_state())

    # -- internals: commands -------------------------------------------------------------------------------------
    def _adj_flags(self, matrix: int | None, persistent: bool, reset: bool) -> int:
        if matrix is not None:
            self._check_matrix(matrix)
        return ((c.ADJ_PERSISTENT if persistent else 0) | (c.ADJ_ALL_MATRICES if matrix is None else 0)
                | (c.ADJ_RESET_FACTORY if reset else 0))

    def _check_matrix(self, matrix: int) -> None:
        if not 0 <= matrix < len(self.matrices):
            raise ValueError(f"{self.name}: matrix {matrix} out of range; the controller has "
                             f"{len(self.matrices)} matrices")

    def _write(self, data: bytes) -> None:
        self._raise_if_dead()
        try:
            self._ser.write(data)
            self._ser.flush()
        except (OSError, Exception) as e:  # pyserial raises SerialException (an OSError subclass on most versions)
            raise DisconnectedError(f"{self.name}: write to {self.port} failed: {e}") from e

    def _send_unanswered(self, req: c.Request) -> None:
        with self._cmd_lock:
            self._write(req.frame())

    def _request(self, req: c.Request, *, check_size: bool = True, timeout_s: float | None = None) -> bytes:
        """Send ``req`` and return the payload of the reply with the same id; raise on a device error code."""
        timeout = self.options.reply_timeout_s if timeout_s is None else timeout_s
        name = c.PacketId(req.pid).name if req.pid in c.KNOWN_IDS else f"packet 0x{req.pid:02X}"
        with self._cmd_lock:
            while True:  # replies nobody waited for (e.g. to a persistent write on some future firmware)
                try:
                    self._replies.get_nowait()
                except queue.Empty:
                    break
            self._pending_pid = req.pid
            try:
                pkt = self._await_reply(req, name, timeout)
            finally:
                self._pending_pid = None
        code = c.decode_error(pkt.payload)
        if code != c.ErrorCode.SUCCESS:
            self.health.count("device_errors")
            hint = ""
            if (req.pid in (c.PacketId.SET_MATRIX_THRESHOLD, c.PacketId.GET_MATRIX_THRESHOLD) and self.traits
                    and not self.traits.threshold_commands and self.controller):
                hint = f" (threshold commands need firmware ≥ R268; this controller runs R{self.controller.sw_version})"
            raise DeviceReportedError(self.name, code, f"{c.error_name(code)} in reply to {name}{hint}")
        if check_size and len(pkt.payload) != 2:
            raise ProtocolError(f"{self.name}: reply to {name} has {len(pkt.payload)} bytes, expected 2")
        return pkt.payload

    def _await_reply(self, req: c.Request, name: str, timeout: float) -> c.Packet:
        self._write(req.frame())
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                self.health.count("timeouts")
                raise DeviceTimeout(f"{self.name}: no reply to {name} within {timeout:.2f} s on {self.port}; "
                                    "is the controller powered and on this port at "
                                    f"{self.options.baudrate} baud?")
            self._raise_if_dead()
            try:
                pkt = self._replies.get(timeout=min(left, 0.1))
            except queue.Empty:
                continue
            if pkt.pid == req.pid:
                return pkt
            log.debug("%s: discarding a stray 0x%02X reply while waiting for %s", self.name, pkt.pid, name)

    def _stop_acquisition(self) -> None:
        flags = c.ACQ_RLE if self.options.rle else 0
        try:
            self._request(c.configure_data_acquisition(flags, 0))
        finally:
            self._streaming = False

    def _wait_until_ready(self) -> None:
        """Wait out a controller that is still booting: its first sign is the ESC[5n burst, and it answers ~1 s
        later. Probe with a stop command (harmless, and it also quietens a controller left streaming)."""
        deadline = time.monotonic() + self.options.boot_timeout_s
        while True:
            try:
                self._request(c.configure_data_acquisition(c.ACQ_RLE if self.options.rle else 0, 0),
                              timeout_s=min(0.25, self.options.reply_timeout_s))
                self._streaming = False
                return
            except DeviceTimeout:
                self.health.count("retries")
                if time.monotonic() >= deadline:
                    raise DeviceTimeout(f"{self.name}: the controller on {self.port} did not answer within "
                                        f"{self.options.boot_timeout_s:.1f} s (power-up burst seen: "
                                        f"{self.saw_power_up}); check power, cable and baud rate") from None

    # -- internals: the reader thread ----------------------------------------------------------------------------
    def _raise_if_dead(self) -> None:
        if self._fatal is not None:
            raise DisconnectedError(f"{self.name}: lost {self.port}: {self._fatal}")

    def _read_loop(self) -> None:
        while not self._closing.is_set():
            try:
                data = self._ser.read(max(1, min(4096, self._ser.in_waiting or 1)))
            except Exception as e:  # the port went away
                if not self._closing.is_set():
                    self._fatal = e
                    with self._frame_cv:
                        self._frame_cv.notify_all()
                return
            if data:
                self._on_bytes(data)

    def _strip_burst(self, data: bytes) -> bytes:
        """Remove ESC[5n sequences, also when one is split across reads."""
        data = self._burst_tail + data
        self._burst_tail = b""
        if POWER_UP_BURST in data:
            self.saw_power_up = True
            data = data.replace(POWER_UP_BURST, b"")
        for k in range(len(POWER_UP_BURST) - 1, 0, -1):
            if data.endswith(POWER_UP_BURST[:k]):
                self._burst_tail, data = data[-k:], data[:-k]
                break
        return data

    def _on_bytes(self, data: bytes) -> None:
        for item in self._decoder.feed(self._strip_burst(data)):
            if isinstance(item, c.Rejected):
                self.rejected[item.kind] = self.rejected.get(item.kind, 0) + 1
                self.health.count("protocol_errors")
                continue
            if item.pid == c.PacketId.FULL_FRAME:
                self._on_frame(item.payload)
            elif item.pid in c.KNOWN_IDS or item.pid == self._pending_pid:
                self._replies.put(item)
            else:
                self.rejected["unknown_id"] = self.rejected.get("unknown_id", 0) + 1
                self.health.count("protocol_errors")

    def _on_frame(self, payload: bytes) -> None:
        if not self._nb_cells or not (self._streaming or self._single_wanted):
            return  # a frame before configuration, or after a stop: not wanted
        try:
            ff = c.decode_full_frame(payload, self._nb_cells)
        except ProtocolError:
            self.rejected["frame_format"] = self.rejected.get("frame_format", 0) + 1
            self.health.count("protocol_errors")
            return
        lost = self._lost_before(ff.timestamp_ms, len(payload) + c.HEADER_SIZE + 2)
        if lost:
            self.health.count("drops", lost)
        self._stream_index += 1 + lost
        frame = self._build(ff)
        if self._single_wanted:
            self._single.put(frame)
            return
        with self._frame_cv:
            if len(self._frames) >= self.options.buffer_frames:
                self._frames.popleft()
                self.health.count("drops")
            self._frames.append(frame)
            self.health.count("frames")
            self._frame_cv.notify()

    def _lost_before(self, ts_ms: int, frame_bytes: int) -> int:
        """Frames missing before this one, from the gap to the previous timestamp. The expected gap is the longest of
        the requested period, the wire time of the previous frame (the controller cannot start a frame before the
        last one is out) and the median of recent gaps (a controller slower than asked)."""
        last, self._last_ts_ms = self._last_ts_ms, ts_ms
        prev_bytes, self._last_frame_bytes = self._last_frame_bytes, frame_bytes
        if last is None:
            return 0
        gap = (ts_ms - last) & 0xFFFFFFFF
        fps = self.options.framerate_hz
        expected = max(1000.0 / fps if fps else 0.0, prev_bytes * 10_000.0 / self.options.baudrate,
                       statistics.median(self._gaps_ms) if len(self._gaps_ms) >= 4 else 0.0)
        if expected > 0 and gap > 1.5 * expected:
            lost = max(0, round(gap / expected) - 1)
            if lost:
                return lost  # keep the gap out of the period estimate
        self._gaps_ms.append(gap)
        return 0

    def _build(self, ff: c.FullFrame) -> DsaconFrame:
        geo = self.geometry
        shapes = [(p.rows, p.cols) for p in geo.pads]
        raw = tuple(m.astype(np.int64) for m in c.split_matrices(ff.texels, shapes))
        cal = self._calibration
        if cal is not None:
            values = tuple(cal(r) for r in raw)
            force = tuple(float(v.sum() * p.pitch_m[0] * p.pitch_m[1]) for v, p in zip(values, geo.pads))
        else:
            values = tuple(r.astype(np.float64) for r in raw)
            force = tuple(math.nan for _ in raw)
        return DsaconFrame(device_time_s=self._unwrap(ff.timestamp_ms), seq=self._stream_index, values=values,
                           raw=raw, geometry=geo, timestamp_ms=ff.timestamp_ms, force_n=force)

