"""RealSense D435: the camera link codec, and the driver on the rig's emulated camera through pyrealsense2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p
import pytest

from touchstack.drivers import DeviceTimeout, open_device
from touchstack.drivers.frames import CameraIntrinsics
from touchstack.drivers.realsense import link
from touchstack.drivers.realsense.driver import RealSenseCamera
from touchstack.emulators.realsense import depth_noise_sigma_m
from touchstack.emulators.rig import Rig


def test_link_round_trip_and_resync() -> None:
    info = link.StreamInfo(4, 3, 30, 0.001, CameraIntrinsics(4, 3, 1.0, 2.0, 3.0, 4.0),
                           CameraIntrinsics(4, 3, 5.0, 6.0, 7.0, 8.0), "EMU1")
    rng = np.random.default_rng(0)
    frame = link.CameraFrame(7, 233.5, rng.integers(0, 255, (3, 4, 3), dtype=np.uint8),
                             rng.integers(0, 65535, (3, 4), dtype=np.uint16))
    pkt = link.encode_frame(frame)
    bad = bytearray(pkt)
    bad[20] ^= 0x10  # corrupt a payload byte: CRC must reject the packet
    r = link.PacketReader()
    out = r.feed(b"garbage" + link.encode_hello(info) + bytes(bad) + pkt[:10])
    out += r.feed(pkt[10:])
    assert [k for k, _ in out] == [link.HELLO, link.FRAME]
    assert r.rejected >= 1
    assert link.decode_hello(out[0][1]) == info
    got = link.decode_frame(out[1][1], info)
    assert got.frame_number == 7 and got.timestamp_ms == 233.5
    assert np.array_equal(got.color, frame.color) and np.array_equal(got.depth, frame.depth)


@pytest.fixture
def camera_rig(tmp_path: Path):  # type: ignore[no-untyped-def]
    with Rig("camera-test", seed=4, speed=None, device_dir=tmp_path / "dev") as rig:
        yield rig


def _camera(rig: Rig, **options: Any) -> RealSenseCamera:
    entry = dict(rig.ports_json()["camera"], **options)
    cam = open_device(entry, name="camera")
    assert isinstance(cam, RealSenseCamera)
    return cam


def _to_world(rig: Rig, xyz_cam: np.ndarray) -> np.ndarray:
    o = rig.spec.devices["camera"].options if hasattr(rig.spec, "devices") else {}
    eye = np.array(o.get("position_m", [0.06, 0.04, 0.5]))
    fwd = np.array(o.get("target_m", [0.06, 0.04, 0.0])) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.array(o.get("up", [0.0, 1.0, 0.0])))
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    return np.asarray(eye + xyz_cam[..., :1] * right + xyz_cam[..., 1:2] * down + xyz_cam[..., 2:3] * fwd)


def test_emulated_frames_are_real_framesets(camera_rig: Rig) -> None:
    with _camera(camera_rig) as cam:
        fs = cam.read_frameset()
        depth = fs.get_depth_frame()
        assert depth.get_units() == pytest.approx(0.001)
        k = cam.intrinsics
        assert (k.width, k.height, k.fx, k.fy) == (640, 480, 612.0, 611.0)  # aligned to color: color intrinsics
        assert cam.depth_scale_m == pytest.approx(0.001)
        # a floor pixel far from the cube: 0.5 m within the D400 noise model (3 sigma plus one depth unit)
        sigma = float(depth_noise_sigma_m(np.array(0.5), 384.0))
        floor = [depth.get_distance(u, v) for u, v in ((40, 40), (600, 60), (60, 440), (620, 420))]
        assert all(abs(d - 0.5) < 3 * sigma + 0.001 for d in floor), floor
        times = [cam.read_frame().device_time_s for _ in range(4)]
        # device time: the camera captures at 30 fps on the 1 kHz simulation clock, so within one physics step
        assert np.allclose(np.diff(times), 1 / 30, atol=1.01e-3)
        assert cam.health.snapshot()["drops"] == 0


def test_depth_noise_follows_the_d400_model(camera_rig: Rig) -> None:
    with _camera(camera_rig, align_to_color=False) as cam:
        f = cam.read_frame()
    patch = f.depth_m()[20:120, 20:120]  # floor only
    expected = float(depth_noise_sigma_m(np.array(0.5), 384.0))
    assert patch.std() == pytest.approx(expected, rel=0.3)
    assert abs(patch.mean() - 0.5) < 0.001


def test_deprojected_cube_lands_on_the_true_cube(camera_rig: Rig) -> None:
    world = camera_rig.world
    cube = camera_rig.scene.objects[0]
    (cx, cy, cz), _ = p.getBasePositionAndOrientation(cube.body, physicsClientId=world.client)
    top_z = 0.05  # the 5 cm block resting on the floor
    with _camera(camera_rig) as cam:
        f = cam.read_frame()
    z = f.depth_m()
    vs, us = np.nonzero((z > 0) & (z < 0.5 - 0.025))  # the top face, 0.45 m away
    assert len(us) > 500
    pts = np.array([cam.deproject(u, v, z[v, u]) for u, v in zip(us, vs)])
    centre = _to_world(camera_rig, pts).mean(axis=0)
    assert np.linalg.norm(centre - np.array([cx, cy, top_z])) < 0.01, (centre, (cx, cy, cz))


def test_recording_plays_back_with_the_same_pixels(camera_rig: Rig, tmp_path: Path) -> None:
    out = tmp_path / "cam.db3"
    live = []
    with _camera(camera_rig, align_to_color=False, record_to=str(out)) as cam:
        for _ in range(5):
            f = cam.read_frame()
            live.append((f.seq, f.color.copy(), f.depth_raw.copy()))
    colors: dict[int, np.ndarray] = {}
    depths: dict[int, np.ndarray] = {}
    with open_device({"type": "realsense-d435", "port": f"file:{out}", "align_to_color": False,
                      "frame_timeout_s": 1.0, "retries": 0}) as pb:
        assert isinstance(pb, RealSenseCamera)
        try:
            while True:  # the playback pipeline pairs by timestamp; compare each image by its own frame number
                fs = pb.read_frameset()
                c, d = fs.get_color_frame(), fs.get_depth_frame()
                colors[c.get_frame_number()] = np.array(c.get_data())
                depths[d.get_frame_number()] = np.array(d.get_data())
        except DeviceTimeout:
            pass  # end of the recording
    assert sum(s in colors and s in depths for s, _, _ in live) >= 4
    for seq, color, depth in live:
        if seq in colors:
            assert np.array_equal(colors[seq], color)
        if seq in depths:
            assert np.array_equal(depths[seq], depth)


def test_record_camera_command(camera_rig: Rig, tmp_path: Path) -> None:
    ports = camera_rig.write_ports_json(tmp_path / "ports.json")
    out = tmp_path / "cli.db3"
    r = subprocess.run([sys.executable, "-m", "touchstack.apps.cli", "record-camera", str(ports), "--out", str(out),
                        "--frames", "3"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 0 and "wrote 3 frames" in r.stdout
