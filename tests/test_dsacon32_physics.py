"""A 1 cm edge pressed onto seed 003's fingertip matrix in the physics scene (three_finger_hand, pybullet), read
through the DSACON32m emulator, the wire and the driver; contact features from perception.

Truth: the edge's orientation is the geometry we pressed; the area and force are those of the scene's noise-free
per-taxel pressure (what an ideal matrix would read), so the test measures what the sensor chain, the protocol and
the driver do to them. (The perception algorithm against exact geometry is tested in test_tactile_image.)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p
import pytest

from touchstack.drivers import open_device
from touchstack.drivers.dsacon32.driver import Dsacon32
from touchstack.emulators.rig import Rig
from touchstack.perception.tactile_image import angle_difference_rad, contact_features

PITCH_M = 2.3e-3


class EdgePresser:
    """A rigid bar ``length_m`` × ``width_m`` pushed face-on onto a pad with ``force_n``, its long axis at ``angle_rad``
    from the pad's columns axis (v, across the finger) toward its rows axis (u, along it). Runs in the physics
    thread (a world pre-step hook): a prismatic constraint keeps the bar parallel to the pad, an external force
    presses it."""

    def __init__(self, rig: Rig, pad: str, *, angle_rad: float, width_m: float = 2e-3, length_m: float = 10e-3,
                 height_m: float = 0.02, force_n: float = 4.0) -> None:
        self.rig, self.pad = rig, pad
        self.angle, self.w, self.l, self.h, self.f = angle_rad, width_m, length_m, height_m, force_n
        self.body: int | None = None

    def __call__(self, t_s: float) -> None:
        cl = self.rig.world.client
        pos, orn = self.rig.scene.gripper.pads[self.pad].pose()
        rot = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        normal, v_axis, u_axis = rot[:, 0], rot[:, 1], rot[:, 2]
        if self.body is None:
            d = math.cos(self.angle) * v_axis + math.sin(self.angle) * u_axis
            frame = np.stack([d, np.cross(normal, d), normal], axis=1)  # bar x = long axis, z = pad normal
            quat = _quaternion(frame)
            centre = pos + normal * (self.h / 2 + 5e-4)
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[self.l / 2, self.w / 2, self.h / 2],
                                           physicsClientId=cl)
            self.body = p.createMultiBody(0.02, shape, -1, centre.tolist(), quat, physicsClientId=cl)
            cid = p.createConstraint(self.body, -1, -1, -1, p.JOINT_PRISMATIC, [0, 0, 1], [0, 0, 0], centre.tolist(),
                                     childFrameOrientation=quat, physicsClientId=cl)
            p.changeConstraint(cid, maxForce=500.0, physicsClientId=cl)
        at = p.getBasePositionAndOrientation(self.body, physicsClientId=cl)[0]
        p.applyExternalForce(self.body, -1, (-normal * self.f).tolist(), at, p.WORLD_FRAME, physicsClientId=cl)


def _quaternion(m: np.ndarray) -> list[float]:
    w = math.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2, m[2, 1] - m[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2, m[0, 2] - m[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2, m[1, 0] - m[0, 1])
    return [x, y, z, w]


def press_and_read(tmp_path: Path, angle_deg: float) -> tuple[Any, Any, np.ndarray, float]:
    spec = {"name": "press", "physics_hz": 1000, "scene": {"gripper": "three_finger_hand"},
            "devices": {"dsa": {"emulator": "dsacon32", "layout": "three-finger", "boot_s": 0.2, "ready_s": 0.3}}}
    with Rig(spec, seed=2, speed=5.0, device_dir=tmp_path / "dev") as rig:
        presser = EdgePresser(rig, "finger1", angle_rad=math.radians(angle_deg))
        ideal_at: dict[int, tuple[np.ndarray, float]] = {}
        pad = rig.scene.gripper.pads["finger1"]

        def record(t_s: float) -> None:  # the scene's own pressures at every ms, to match the frames' timestamps
            if t_s >= 1.4:
                ideal_at[round(t_s * 1000)] = (np.asarray(pad.taxel_pressures_pa()).reshape(8, 5),
                                               pad.normal_force_n())

        with rig._lock:  # add the hooks between two physics steps
            rig.world.on_pre_step(presser)
            rig.world.on_post_step(record)
        pj = rig.ports_json()["dsa"]
        dev = open_device({"type": "dsacon32", "port": pj["port"], "calibration": pj["calibration"]}, name="dsa")
        assert isinstance(dev, Dsacon32)
        with dev:
            frame = dev.read_frame(timeout_s=5.0)
            while frame.device_time_s < 1.5:  # let the bar settle
                frame = dev.read_frame(timeout_s=5.0)
            # the device clock started with the rig (power-on at t = 0): its ms are sim ms
            ideal, total_n = ideal_at[frame.timestamp_ms]
    return contact_features(frame.values[0], (PITCH_M, PITCH_M)), contact_features(ideal, (PITCH_M, PITCH_M)), \
        frame.values[0], total_n


# 45° is left out: pybullet reports a single contact point for the bar at that angle (a manifold quirk of the
# scene's box-box contact), so the scene itself has no line there
@pytest.mark.parametrize("angle_deg", [0.0, 20.0, -30.0, 60.0])
def test_one_cm_edge_on_the_fingertip_matrix(tmp_path: Path, angle_deg: float) -> None:
    got, ideal, image, total_n = press_and_read(tmp_path, angle_deg)
    cell = PITCH_M * PITCH_M
    assert got.in_contact and total_n == pytest.approx(4.0, rel=0.1)
    # orientation: the line's ends across its 1 cm move less than one texel
    assert angle_difference_rad(got.edge_angle_rad, math.radians(angle_deg)) <= math.atan(PITCH_M / 10e-3), \
        (angle_deg, math.degrees(got.edge_angle_rad))
    # area within one texel of what the pad physically received; force within 10 %
    assert abs(got.area_m2 - ideal.area_m2) <= cell, (got.area_mm2, ideal.area_mm2)
    assert got.force_n == pytest.approx(ideal.force_n, rel=0.1)
    assert got.centroid_m == pytest.approx(ideal.centroid_m, abs=PITCH_M / 2)
