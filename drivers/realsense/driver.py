"""RGB-D camera driver on pyrealsense2, for three sources that all end in real ``rs.frameset``s on one code path:

* ``realsense:SERIAL`` — a connected camera through ``rs.pipeline`` (empty serial: the first one found);
* ``file:PATH``        — a ``.bag``/``.db3`` recording played back through the pipeline, not in real time;
* ``realsense+tcp://host:port`` — the rig's emulated D435: frames from the link (``link.py``) are fed into an
  ``rs.software_device`` and paired into framesets by frame number.

From the frameset on, everything is shared: depth aligned to color with ``rs.align``, intrinsics and depth scale read
from the stream profiles, device timestamps from the frames, and the same recovery rule (retry, then a hardware
reset for a real device, then a clear error).
"""

from __future__ import annotations

import collections
import socket
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base import DeviceInfo
from ..errors import ConfigError, DeviceTimeout, DisconnectedError, MissingDependencyError, ProtocolError
from ..frames import CameraIntrinsics, RgbdFrame
from ..interfaces import RgbdCamera
from ..ports import parse_port
from ..registry import register_device
from . import link


def _rs() -> Any:
    try:
        import pyrealsense2
    except ImportError as e:
        raise MissingDependencyError("pyrealsense2", "the RealSense driver (and Debian's libusb-1.0-0)") from e
    return pyrealsense2


@dataclass(frozen=True)
class RealSenseOptions:
    width: int = 640
    height: int = 480
    fps: int = 30
    align_to_color: bool = True
    #: how long one wait for a frameset may take before a retry
    frame_timeout_s: float = 5.0
    #: retries after a timeout before giving up (a real camera gets a hardware reset before the last one)
    retries: int = 2
    #: record everything this driver receives to a .db3 file (rs.recorder), playable with port file:PATH
    record_to: str = ""

    def validate(self) -> None:
        if self.width <= 0 or self.height <= 0 or self.fps <= 0:
            raise ValueError("width, height and fps must be positive")
        if self.record_to and not self.record_to.endswith(".db3"):
            raise ValueError(f"record_to must end in .db3 (librealsense 2.59 requires it), got {self.record_to!r}")


def _intrinsics(rs_intr: Any) -> CameraIntrinsics:
    return CameraIntrinsics(int(rs_intr.width), int(rs_intr.height), float(rs_intr.fx), float(rs_intr.fy),
                            float(rs_intr.ppx), float(rs_intr.ppy), str(rs_intr.model).split(".")[-1],
                            tuple(float(c) for c in rs_intr.coeffs))


def _to_rs_intrinsics(rs: Any, k: CameraIntrinsics) -> Any:
    i = rs.intrinsics()
    i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = k.width, k.height, k.fx, k.fy, k.ppx, k.ppy
    i.model = rs.distortion.brown_conrady
    i.coeffs = list(k.coeffs)
    return i


class _Pipeline:
    """A real camera or a recorded file through rs.pipeline."""

    def __init__(self, rs: Any, kind: str, target: str, opts: RealSenseOptions) -> None:
        self.rs = rs
        self.pipe = rs.pipeline()
        cfg = rs.config()
        self.is_file = kind == "file"
        if self.is_file:
            cfg.enable_device_from_file(target, repeat_playback=False)
        else:
            if target:
                cfg.enable_device(target)
            cfg.enable_stream(rs.stream.depth, opts.width, opts.height, rs.format.z16, opts.fps)
            cfg.enable_stream(rs.stream.color, opts.width, opts.height, rs.format.rgb8, opts.fps)
            if opts.record_to:
                cfg.enable_record_to_file(opts.record_to)
        try:
            self.profile = self.pipe.start(cfg)
        except RuntimeError as e:
            what = f"recording {target}" if self.is_file else f"RealSense {target or '(first found)'}"
            raise DisconnectedError(f"cannot start {what}: {e}") from e
        dev = self.profile.get_device()
        if self.is_file:
            dev.as_playback().set_real_time(False)
        self.device = dev

    def wait(self, timeout_ms: int) -> Any:
        return self.pipe.wait_for_frames(timeout_ms)

    def reset(self) -> None:
        if not self.is_file:
            self.device.hardware_reset()

    def close(self) -> None:
        try:
            self.pipe.stop()
        except RuntimeError:
            pass


class _SoftwareCamera:
    """The emulated camera: link packets → rs.software_device sensors → a processing block that pairs depth and
    color by frame number into an ``rs.frameset``.

    librealsense's own syncer matches by timestamp *and* by wall-clock arrival against the declared fps, so when the
    rig renders slower than real time it gives up on pairs; the emulator sends both images of a capture together, so
    pairing them by frame number is exact at any simulation speed."""

    def __init__(self, rs: Any, host: str, port: int, opts: RealSenseOptions) -> None:
        self.rs = rs
        try:
            self.sock = socket.create_connection((host, port), timeout=opts.frame_timeout_s)
        except OSError as e:
            raise DisconnectedError(f"cannot reach the emulated camera at {host}:{port}: {e}. Is the rig "
                                    "running?") from e
        self.reader = link.PacketReader()
        self.sock.sendall(link.encode(link.START))
        self.info = self._await_hello(opts.frame_timeout_s)
        self.sock.settimeout(0.2)
        self._build(opts)
        self._keep: collections.deque[Any] = collections.deque(maxlen=8)  # frames' pixel buffers stay alive
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._receive, name="realsense-link", daemon=True)
        self.thread.start()

    def _await_hello(self, timeout_s: float) -> link.StreamInfo:
        self.sock.settimeout(timeout_s)
        pending: list[tuple[int, bytes]] = []
        while True:
            try:
                data = self.sock.recv(1 << 16)
            except socket.timeout:
                raise DeviceTimeout(f"emulated camera sent no HELLO within {timeout_s} s") from None
            if not data:
                raise DisconnectedError("emulated camera closed the link before HELLO")
            pending = self.reader.feed(data)
            for kind, payload in pending:
                if kind == link.HELLO:
                    return link.decode_hello(payload)

    def _build(self, opts: RealSenseOptions) -> None:
        rs, info = self.rs, self.info
        self.dev = rs.software_device()
        self.dev.register_info(rs.camera_info.name, "Intel RealSense D435 (touchstack emulator)")
        self.dev.register_info(rs.camera_info.serial_number, info.serial)
        self.depth_sensor = self.dev.add_sensor("Stereo Module")
        self.color_sensor = self.dev.add_sensor("RGB Camera")
        dvs = rs.video_stream()
        dvs.type, dvs.uid, dvs.index = rs.stream.depth, 0, 0
        dvs.width, dvs.height, dvs.fps, dvs.bpp, dvs.fmt = info.width, info.height, info.fps, 2, rs.format.z16
        dvs.intrinsics = _to_rs_intrinsics(rs, info.depth)
        cvs = rs.video_stream()
        cvs.type, cvs.uid, cvs.index = rs.stream.color, 1, 0
        cvs.width, cvs.height, cvs.fps, cvs.bpp, cvs.fmt = info.width, info.height, info.fps, 3, rs.format.rgb8
        cvs.intrinsics = _to_rs_intrinsics(rs, info.color)
        self.depth_profile = self.depth_sensor.add_video_stream(dvs)
        self.color_profile = self.color_sensor.add_video_stream(cvs)
        self.depth_sensor.add_read_only_option(rs.option.depth_units, info.depth_units_m)
        self.dev.create_matcher(rs.matchers.dlr_c)
        ex = rs.extrinsics()
        ex.rotation = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        ex.translation = [0.0, 0.0, 0.0]  # the emulator renders both streams from one viewpoint
        self.depth_profile.register_extrinsics_to(self.color_profile, ex)
        self.recorder = rs.recorder(opts.record_to, self.dev) if opts.record_to else None
        self.depth_queue = rs.frame_queue(4, keep_frames=True)
        self.color_queue = rs.frame_queue(4, keep_frames=True)
        self.depth_sensor.open(self.depth_profile)
        self.color_sensor.open(self.color_profile)
        self.depth_sensor.start(self.depth_queue)
        self.color_sensor.start(self.color_queue)
        self._held_depth: Any = None
        self.pairer = rs.processing_block(self._pair)
        self.framesets = rs.frame_queue(2, keep_frames=True)  # newest wins when the host falls behind
        self.pairer.start(self.framesets)

    def _pair(self, frame: Any, source: Any) -> None:
        if frame.profile.stream_type() == self.rs.stream.depth:
            self._held_depth = frame
            return
        depth, self._held_depth = self._held_depth, None
        if depth is not None and depth.get_frame_number() == frame.get_frame_number():
            source.frame_ready(source.allocate_composite_frame([depth, frame]))

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(1 << 20)
            except socket.timeout:
                continue
            except OSError as e:
                self.error = e
                return
            if not data:
                self.error = DisconnectedError("emulated camera closed the link")
                return
            for kind, payload in self.reader.feed(data):
                if kind != link.FRAME:
                    continue
                try:
                    self._inject(link.decode_frame(payload, self.info))
                except ProtocolError:
                    self.reader.rejected += 1

    def _inject(self, f: link.CameraFrame) -> None:
        rs, info = self.rs, self.info
        depth = np.ascontiguousarray(f.depth)
        color = np.ascontiguousarray(f.color)
        self._keep.append((depth, color))
        for sensor, profile, pixels, bpp in ((self.depth_sensor, self.depth_profile, depth, 2),
                                             (self.color_sensor, self.color_profile, color, 3)):
            vf = rs.software_video_frame()
            vf.pixels, vf.stride, vf.bpp = pixels, info.width * bpp, bpp
            vf.timestamp, vf.domain, vf.frame_number = f.timestamp_ms, rs.timestamp_domain.hardware_clock, \
                f.frame_number
            vf.profile = profile.as_video_stream_profile()
            if bpp == 2:
                vf.depth_units = info.depth_units_m
            sensor.on_video_frame(vf)
        self.pairer.invoke(self.depth_queue.wait_for_frame(1000))
        self.pairer.invoke(self.color_queue.wait_for_frame(1000))

    def wait(self, timeout_ms: int) -> Any:
        if self.error is not None:
            raise DisconnectedError(f"emulated camera link lost: {self.error}")
        return self.framesets.wait_for_frame(timeout_ms).as_frameset()

    def reset(self) -> None:
        """A software device has no hardware to reset; ask the emulator to start streaming again."""
        self.sock.sendall(link.encode(link.START))

    def close(self) -> None:
        self._stop.set()
        try:
            self.sock.sendall(link.encode(link.STOP))
        except OSError:
            pass
        self.thread.join(timeout=2.0)
        for s in (self.depth_sensor, self.color_sensor):
            try:
                s.stop()
                s.close()
            except RuntimeError:
                pass
        self.recorder = None
        self.sock.close()


@register_device
class RealSenseCamera(RgbdCamera[RealSenseOptions]):
    """Intel RealSense D435 (real, recorded, or emulated) through pyrealsense2."""

    type_name = "realsense-d435"
    Options = RealSenseOptions
    port_help = "realsense:SERIAL | file:PATH.db3|.bag | realsense+tcp://host:port (the rig's emulated camera)"

    def __init__(self, port: str, options: RealSenseOptions | None = None, *, name: str = "") -> None:
        super().__init__(port, options, name=name)
        self._spec = parse_port(port)
        if self._spec.scheme not in ("realsense", "file", "realsense+tcp"):
            raise ConfigError("not a RealSense source", key=f"{self.name}.port", value=port, allowed=self.port_help)
        self._source: _Pipeline | _SoftwareCamera | None = None
        self._align: Any = None
        self._intr: CameraIntrinsics | None = None
        self._depth_intr: CameraIntrinsics | None = None
        self._scale = 0.001
        self._serial = ""
        self._last_number = -1

    def _do_open(self) -> None:
        rs = _rs()
        if self._spec.scheme == "realsense+tcp":
            host, port = self._spec.host_port
            self._source = _SoftwareCamera(rs, host, port, self.options)
            self._serial = self._source.info.serial
        else:
            self._source = _Pipeline(rs, self._spec.scheme, self._spec.target, self.options)
            dev = self._source.device
            if dev.supports(rs.camera_info.serial_number):
                self._serial = str(dev.get_info(rs.camera_info.serial_number))
        self._align = rs.align(rs.stream.color) if self.options.align_to_color else None

    def _do_configure(self) -> None:
        # the first matched frameset tells intrinsics and depth scale, whatever the source
        fs = self._next_frameset()
        self._describe(fs)

    def _describe(self, fs: Any) -> None:
        color = fs.get_color_frame()
        depth = fs.get_depth_frame()
        self._intr = _intrinsics(color.profile.as_video_stream_profile().intrinsics)
        self._depth_intr = _intrinsics(depth.profile.as_video_stream_profile().intrinsics)
        self._scale = float(depth.get_units())

    @property
    def intrinsics(self) -> CameraIntrinsics:
        if self._intr is None:
            raise DeviceTimeout(f"{self.name}: intrinsics unknown until configure() has seen a frame")
        return self._intr if self.options.align_to_color else self._depth_intr or self._intr

    @property
    def depth_scale_m(self) -> float:
        return self._scale

    def info(self) -> DeviceInfo:
        return DeviceInfo(type=self.type_name, port=self.port, model="D435", serial=self._serial,
                          extra={"depth_intrinsics": self._depth_intr, "color_intrinsics": self._intr})

    def _next_frameset(self) -> Any:
        assert self._source is not None
        timeout_ms = int(self.options.frame_timeout_s * 1000)
        attempts = self.options.retries + 1
        failures = unpaired = 0
        while True:
            try:
                fs = self._source.wait(timeout_ms)
            except RuntimeError as e:
                if "arrive" not in str(e):
                    raise DisconnectedError(f"{self.name}: {e}") from e
                self.health.count("timeouts")
                failures += 1
                if failures >= attempts:
                    raise DeviceTimeout(
                        f"{self.name}: no frames from {self.port} for {attempts} × {self.options.frame_timeout_s} s "
                        "(retried, reset). Check the cable/USB 3 port, or that the recording has frames left."
                    ) from None
                self.health.count("retries")
                if failures + 1 == attempts:  # before the last attempt: reset the hardware
                    self._source.reset()
                    self.health.count("reconnects")
                continue
            if fs.get_depth_frame() and fs.get_color_frame():
                return fs
            # a pipeline emits single frames until it has matched a pair: not a drop, just not a pair yet
            unpaired += 1
            if unpaired > 4 * max(1, self.options.fps):
                raise DeviceTimeout(f"{self.name}: frames arrive but never as a color+depth pair")

    def read_frameset(self) -> Any:
        """The next color+depth ``rs.frameset`` (depth aligned to color unless ``align_to_color`` is off), for
        code that wants librealsense's own API (``get_distance``, ``get_timestamp``, filters)."""
        self.require_running("read a frameset")
        fs = self._next_frameset()
        return self._align.process(fs) if self._align is not None else fs

    def read_frame(self, timeout_s: float = 1.0) -> RgbdFrame:
        fs = self.read_frameset()
        color = fs.get_color_frame()
        depth = fs.get_depth_frame()
        number = int(color.get_frame_number())
        if self._last_number >= 0 and number > self._last_number + 1:
            self.health.count("drops", number - self._last_number - 1)
        self._last_number = number
        self.health.count("frames")
        assert self._intr is not None
        return RgbdFrame(
            device_time_s=float(fs.get_timestamp()) / 1000.0, seq=number,
            color=np.array(color.get_data(), dtype=np.uint8, copy=True),
            depth_raw=np.array(depth.get_data(), dtype=np.uint16, copy=True),
            depth_scale_m=float(depth.get_units()), intrinsics=self.intrinsics)

    def distance_m(self, frame: RgbdFrame, u: int, v: int) -> float:
        return float(frame.depth_raw[v, u]) * frame.depth_scale_m

    def _do_close(self) -> None:
        if self._source is not None:
            self._source.close()
            self._source = None
