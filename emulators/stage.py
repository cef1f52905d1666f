"""The rig's stage hands: what a lab technician and a robot program do to the scene between and during trials —
put an object (a fresh instance, a given state) between the fingers and turn it, lift it with the arm, run a wrist
trajectory. Apps reach it through the rig's control socket (``{"op": "scene", "action": ..., ...}``); every action is
applied at a step boundary, and trajectories are followed in simulation time, so trials are deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p

if TYPE_CHECKING:
    from .scene import Scene
    from .world import World


@dataclass
class _Trajectory:
    """Wrist-roll set points (t_s relative to its start, angle_rad), interpolated by a cubic spline, as a robot's
    trajectory controller interpolates waypoints: velocity and acceleration stay continuous. Straight lines between
    the points would step the velocity at every point (a 10 ms grid: an acceleration impulse at 100 Hz, which a
    gripped object feels as a 100 Hz shake)."""

    start_s: float
    t_s: np.ndarray
    angle_rad: np.ndarray
    _spline: Any = None

    def __post_init__(self) -> None:
        from scipy.interpolate import CubicSpline

        self._spline = CubicSpline(self.t_s, self.angle_rad) if len(self.t_s) > 2 else None

    def at(self, t: float) -> float | None:
        rel = t - self.start_s
        if rel > self.t_s[-1]:
            return None
        if self._spline is None:
            return float(np.interp(rel, self.t_s, self.angle_rad))
        return float(self._spline(min(max(rel, float(self.t_s[0])), float(self.t_s[-1]))))


@dataclass
class Stage:
    world: "World"
    scene: "Scene"
    _trajectory: _Trajectory | None = None
    _lift: tuple[float, float, np.ndarray, np.ndarray, float] | None = None  # start, duration, pos, orient, dz
    _translate: tuple[float, float, np.ndarray, np.ndarray, np.ndarray] | None = None  # start, dur, pos, orient, d
    _home_q: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        if self.scene.arm is not None:
            self._home_q = self.scene.arm.joint_positions()
        self.world.on_pre_step(self._pre_step)

    ACTIONS = ("place", "remove", "rotate", "lift", "wrist_trajectory", "home", "describe", "translate")

    def apply(self, action: str, params: dict[str, Any]) -> dict[str, Any]:
        if action not in self.ACTIONS:
            raise ValueError(f"unknown scene action {action!r}; actions: {', '.join(self.ACTIONS)}")
        t = self.world.time_s
        if action == "place":
            self._go_home()
            obj = self.scene.swap_object(str(params["object"]), params.get("state") or None,
                                         int(params.get("instance", 0)))
            self._aim_gripper(obj)
            off = params.get("offset_m", (0.0, 0.0))
            self.scene.place_object(obj, (float(off[0]), float(off[1])), float(params.get("yaw_rad", 0.0)))
        elif action == "remove":
            self.scene.remove_object()
        elif action == "rotate":
            self.scene.rotate_object(float(params["angle_rad"]))
        elif action == "home":
            self._go_home()
        elif action == "lift":
            arm = self._arm()
            pos, orient = arm.hand_pose()
            self._lift = (t, float(params.get("duration_s", 1.0)), pos, orient, float(params["height_m"]))
        elif action == "translate":
            # move the hand by offset_m (world x, y, z) in a straight line over duration_s: seed 001's centring shift
            # along the closing axis and its slides down the object at a set speed
            arm = self._arm()
            pos, orient = arm.hand_pose()
            d = np.asarray(params["offset_m"], dtype=float)
            if d.shape != (3,):
                raise ValueError("translate: offset_m must be [dx, dy, dz] in metres")
            self._translate = (t, float(params.get("duration_s", 1.0)), pos, orient, d)
        elif action == "wrist_trajectory":
            self._arm()
            pts = np.asarray(params["points"], dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or np.any(np.diff(pts[:, 0]) <= 0):
                raise ValueError("points must be [[t_s, angle_rad], ...] with increasing t_s (at least two)")
            self._trajectory = _Trajectory(t, pts[:, 0], pts[:, 1])
        return {"t_s": t, **self.describe()}

    def describe(self) -> dict[str, Any]:
        d = self.scene.describe()
        obj = self.scene.object
        if obj is not None:
            d["object_mass_kg"] = float(obj.mass_kg)
        if self.scene.arm is not None:
            d["wrist_angle_rad"] = self.scene.arm.wrist_angle_rad
            d["trajectory_running"] = self._trajectory is not None
            d["hand_position_m"] = [float(v) for v in self.scene.arm.hand_pose()[0]]
        return d

    def _aim_gripper(self, obj: Any) -> None:
        """A fixed gripper is raised or lowered to the new object's grip height, as the seed's operator held each
        container between the fingertips. (On an arm the home pose stays: the containers are of one height.)"""
        from .scene import _grip_height_m

        g = self.scene.gripper
        if g is None or self.scene.arm is not None:
            return
        gx, gy, gz = self.scene.grasp_point_m
        z = _grip_height_m(obj)
        pos, orn = p.getBasePositionAndOrientation(g.body, physicsClientId=self.world.client)
        g.set_pose((pos[0], pos[1], pos[2] + z - gz), orn)
        self.scene.grasp_point_m = (gx, gy, z)

    def _arm(self) -> Any:
        if self.scene.arm is None:
            raise ValueError("this rig's scene has no arm (scene.arm = \"panda\")")
        return self.scene.arm

    def _go_home(self) -> None:
        self._trajectory = None
        self._lift = None
        self._translate = None
        if self.scene.arm is not None and self._home_q is not None:
            self.scene.arm.reset_joint_positions(self._home_q)

    def _pre_step(self, t: float) -> None:
        arm = self.scene.arm
        if arm is None:
            return
        if self._lift is not None:
            start, dur, pos0, orient0, dz = self._lift
            a = min(1.0, (t - start) / dur) if dur > 0 else 1.0
            if a >= 1.0 or self.world.steps % 10 == 0:  # a new IK set point every 10 steps is smooth enough
                arm.move_hand(tuple(pos0 + np.array([0.0, 0.0, dz * a])), tuple(orient0), speed_scale=0.5)
            if a >= 1.0:
                self._lift = None
        if self._translate is not None:
            start, dur, pos0, orient0, d = self._translate
            a = min(1.0, (t - start) / dur) if dur > 0 else 1.0
            if a >= 1.0 or self.world.steps % 10 == 0:
                arm.move_hand(tuple(pos0 + d * a), tuple(orient0), speed_scale=0.5)
            if a >= 1.0:
                self._translate = None
        if self._trajectory is not None:
            angle = self._trajectory.at(t)
            if angle is None:
                self._trajectory = None
            else:
                arm.roll_wrist(angle, speed_rad_s=arm.MAX_VELOCITY_RAD_S[6])
