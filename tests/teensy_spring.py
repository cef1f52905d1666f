"""Test fixture: the Teensy firmware on a one-dimensional spring "object" instead of the pybullet scene, so the
firmware state machine and the driver's link handling are tested fast and in isolation. The rig tests with the
real scene are in test_teensy_rig.py. Loaded as a rig plugin (``plugins = ["teensy_spring"]``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from touchstack.emulators.registry import register_emulator
from touchstack.emulators.teensy import GripperPlant, TeensyGripperEmulator


class SpringPlant:
    def __init__(self, width_m: float = 0.06, stiffness_n_m: float = 2000.0, opening_m: float = 0.08,
                 dt_s: float = 0.001) -> None:
        self.x = opening_m
        self.w = width_m
        self.k = stiffness_n_m
        self.dt = dt_s
        self.f = 0.0

    def finger_opening_m(self) -> float:
        return self.x

    def drive(self, velocity_m_s: float, max_force_n: float) -> None:
        x = min(0.11, max(0.0, self.x + velocity_m_s * self.dt))
        if x < self.w:
            x = max(x, self.w - max_force_n / self.k) if velocity_m_s <= 0 else x
            if velocity_m_s == 0.0 and max_force_n < self.k * (self.w - self.x):
                x = self.w - max_force_n / self.k  # object pushes fingers back to where the cap holds it
        self.x = x
        self.f = self.k * max(0.0, self.w - self.x) if max_force_n > 0 else 0.0

    def applied_force_n(self) -> float:
        return self.f

    def taxel_forces_n(self) -> np.ndarray:
        grip = self.k * max(0.0, self.w - self.x)
        per = np.array([0, 0.1, 0.25, 0.3, 0.25, 0.1, 0])
        return np.concatenate([per, per]) * grip



@register_emulator("teensy-spring")
class SpringTeensy(TeensyGripperEmulator):
    """The real firmware and channel binding; only the mechanics are the spring plant (options width_m,
    stiffness_n_m)."""

    def _plant(self) -> GripperPlant:
        o = self.ctx.options
        return SpringPlant(float(o.get("width_m", 0.05)), float(o.get("stiffness_n_m", 3000.0)),
                           dt_s=self.world.dt_s)


def spring_rig(link: str = "serial", **options: Any) -> dict[str, Any]:
    return {"name": "teensy-spring", "plugins": ["teensy_spring"],
            "devices": {"gripper": {"emulator": "teensy-spring", "link": link, **options}}}
