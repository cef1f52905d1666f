"""An emulated Intel RealSense D435: pybullet's CPU renderer at the D435's color and depth intrinsics.

Depth gets the D400 stereo error model: RMS error growing with the square of distance,
``sigma_z = z² · subpixel / (f_px · baseline)`` (Intel's depth-quality whitepaper formula; 50 mm baseline,
0.08 px subpixel), quantised to the depth unit, zero (no data) beyond the range, and the occlusion shadow a
left-referenced stereo pair has: background pixels just left of a nearer surface, over the width in pixels that the
baseline disparity difference spans, are holes. Frames are captured at ``fps`` in simulation time and delivered
``latency_s`` later over the camera link (``touchstack.drivers.realsense.link``).
"""

from __future__ import annotations

import math
import zlib
from collections import deque
from typing import Any

import numpy as np
import pybullet as p

from touchstack.drivers.frames import CameraIntrinsics
from touchstack.drivers.realsense import link

from .device import DeviceEmulator, EmulatorContext, StreamChannel
from .registry import register_emulator

# D435 at 640×480 (protocols/realsense.md): typical per-unit intrinsics
COLOR_640 = CameraIntrinsics(640, 480, 612.0, 611.0, 314.0, 238.0)
DEPTH_640 = CameraIntrinsics(640, 480, 384.0, 384.0, 320.0, 238.0)
BASELINE_M = 0.050
SUBPIXEL_PX = 0.08
MIN_RANGE_M, MAX_RANGE_M = 0.105, 10.0


def _scaled(k: CameraIntrinsics, width: int, height: int) -> CameraIntrinsics:
    sx, sy = width / k.width, height / k.height
    return CameraIntrinsics(width, height, k.fx * sx, k.fy * sy, k.ppx * sx, k.ppy * sy)


def projection_matrix(k: CameraIntrinsics, near_m: float, far_m: float) -> list[float]:
    """OpenGL projection (column-major, as pybullet takes it) that reproduces the pinhole intrinsics exactly."""
    w, h = k.width, k.height
    m = np.zeros((4, 4))
    m[0, 0] = 2 * k.fx / w
    m[1, 1] = 2 * k.fy / h
    m[0, 2] = 1 - 2 * k.ppx / w
    m[1, 2] = 2 * k.ppy / h - 1
    m[2, 2] = -(far_m + near_m) / (far_m - near_m)
    m[2, 3] = -2 * far_m * near_m / (far_m - near_m)
    m[3, 2] = -1
    return [float(x) for x in m.T.ravel()]


def depth_noise_sigma_m(z_m: np.ndarray, fx_px: float) -> np.ndarray:
    return z_m**2 * SUBPIXEL_PX / (fx_px * BASELINE_M)


def occlusion_holes(z_m: np.ndarray, fx_px: float, max_shift_px: int = 48) -> np.ndarray:
    """Mask of pixels the right imager cannot see: a nearer surface within the disparity difference to the right."""
    holes = np.zeros(z_m.shape, bool)
    valid = z_m > 0
    if not valid.any():
        return holes
    inv = np.where(valid, 1.0 / np.where(valid, z_m, 1.0), 0.0)
    # no shadow can be wider than the disparity range of the whole image
    widest = fx_px * BASELINE_M * (inv[valid].max() - inv[valid].min())
    for k in range(1, min(max_shift_px, int(np.ceil(widest))) + 1):
        nearer = np.zeros_like(inv)
        nearer[:, :-k] = inv[:, k:]
        # shadow width (px) = f·B·(1/z_near − 1/z_here)
        holes |= valid & (fx_px * BASELINE_M * (nearer - inv) > k)
    return holes


@register_emulator("realsense")
class RealSenseEmulator(DeviceEmulator):
    driver_type = "realsense-d435"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        o = ctx.options
        w, h = int(o.get("width", 640)), int(o.get("height", 480))
        self.fps = int(o.get("fps", 30))
        self.latency_s = float(o.get("latency_s", 0.030))
        self.noise = bool(o.get("noise", True))
        self.depth_units_m = 0.001
        self.color_k = _scaled(COLOR_640, w, h)
        self.depth_k = _scaled(DEPTH_640, w, h)
        self.eye = [float(v) for v in o.get("position_m", [0.0, 0.0, 0.5])]
        self.target = [float(v) for v in o.get("target_m", [0.0, 0.0, 0.0])]
        self.up = [float(v) for v in o.get("up", [0.0, 1.0, 0.0])]
        self.near_m, self.far_m = 0.05, float(o.get("far_m", 4.0))
        self.serial = str(o.get("serial", f"EMU435{zlib.crc32(ctx.name.encode()) % 1000000:06d}"))
        self.streaming = False
        self.frame_number = 0
        self.next_capture_s = 0.0
        self.outbox: deque[tuple[float, bytes]] = deque()
        self.reader = link.PacketReader()

    def channel(self) -> StreamChannel:
        # a local link, not USB: the 5 Gbit/s of USB 3 is never the bottleneck at 640×480×30
        return StreamChannel(kind="tcp", baud=5_000_000_000, url_scheme="realsense+tcp")

    def info(self) -> link.StreamInfo:
        return link.StreamInfo(self.color_k.width, self.color_k.height, self.fps, self.depth_units_m,
                               self.color_k, self.depth_k, self.serial)

    def on_bytes(self, data: bytes, t_s: float) -> None:
        for kind, _ in self.reader.feed(data):
            if kind == link.START:
                self.ctx.link.write(link.encode_hello(self.info()))
                self.streaming = True
                self.next_capture_s = t_s
            elif kind == link.STOP:
                self.streaming = False

    def unplugged(self) -> None:
        self.streaming = False
        self.outbox.clear()

    def step(self, t_s: float) -> None:
        while self.outbox and self.outbox[0][0] <= t_s:
            self.ctx.link.write(self.outbox.popleft()[1])
        if self.streaming and t_s + 1e-12 >= self.next_capture_s:
            frame = self.capture(t_s)
            self.outbox.append((t_s + self.latency_s, link.encode_frame(frame)))
            self.next_capture_s += 1.0 / self.fps

    def render(self, k: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) and z-depth along the optical axis (m) at intrinsics ``k``."""
        view = p.computeViewMatrix(self.eye, self.target, self.up, physicsClientId=self.world.client)
        proj = projection_matrix(k, self.near_m, self.far_m)
        _, _, rgba, zbuf, _ = p.getCameraImage(k.width, k.height, view, proj, renderer=p.ER_TINY_RENDERER,
                                               physicsClientId=self.world.client)
        rgb = np.reshape(np.asarray(rgba, np.uint8), (k.height, k.width, 4))[..., :3]
        zb = np.reshape(np.asarray(zbuf, np.float64), (k.height, k.width))
        n, f = self.near_m, self.far_m
        z = f * n / (f - (f - n) * zb)
        z[zb >= 1.0] = 0.0  # nothing hit: no depth
        return rgb.copy(), z

    def capture(self, t_s: float) -> link.CameraFrame:
        rgb, _ = self.render(self.color_k)
        _, z = self.render(self.depth_k)
        rng = self.ctx.rng
        if self.noise:
            valid = z > 0
            z = z + rng.standard_normal(z.shape) * depth_noise_sigma_m(z, self.depth_k.fx) * valid
            z[occlusion_holes(z, self.depth_k.fx)] = 0.0
            rgb = np.clip(rgb.astype(np.int16) + rng.integers(-2, 3, rgb.shape), 0, 255).astype(np.uint8)
        z[(z < MIN_RANGE_M) | (z > MAX_RANGE_M)] = 0.0
        depth = np.round(z / self.depth_units_m).astype(np.uint16)
        n = self.frame_number
        self.frame_number += 1
        return link.CameraFrame(n, t_s * 1000.0, rgb, depth)


def fov_deg(k: CameraIntrinsics) -> tuple[float, float]:
    return (math.degrees(2 * math.atan(k.width / (2 * k.fx))), math.degrees(2 * math.atan(k.height / (2 * k.fy))))


def describe(options: dict[str, Any]) -> str:
    k = _scaled(COLOR_640, int(options.get("width", 640)), int(options.get("height", 480)))
    h, v = fov_deg(k)
    return f"D435 emulator {k.width}x{k.height} @ {options.get('fps', 30)} fps, color FOV {h:.0f}°×{v:.0f}°"
