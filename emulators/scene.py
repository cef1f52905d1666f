"""The rig's physical scene: floor, gripper (fixed, or carried by a Franka Panda), and objects — built from the rig
file's ``[scene]`` table::

    [scene]
    gripper = "teensy"                 # a name from assets/grippers/ ("" for none)
    approach = "side"                  # "side" (horizontal, along +y; default) or "top" (fingers pointing down)
    arm = ""                           # "panda" to carry the gripper on a Franka Panda
    objects = [{ name = "ball", state = "soft", instance = 0 }]

The first object stands between the gripper's fingers (its squeeze axis along the closing axis); further objects
wait in a row beside it and can be swapped in with :meth:`Scene.swap_object`. Apps re-place, rotate and swap
objects between trials with :meth:`Scene.place_object`, :meth:`Scene.rotate_object`, :meth:`Scene.swap_object`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p

from .grippers import GripperModel, gripper_names
from .objects import ObjectInstance, build_object

if TYPE_CHECKING:
    from .world import World

DOWN = tuple(p.getQuaternionFromEuler((math.pi, 0.0, 0.0)))  # gripper +z (approach) pointing at the floor
# side grasp (seed 000's PR2 approached bottles horizontally): approach along world +y, closing along world x,
# pad rows (u) along +y, pad columns (v) along -z
SIDE = tuple(p.getQuaternionFromEuler((-math.pi / 2, 0.0, 0.0)))
STAGING_Y_M = 0.35  # spacing of waiting objects along +y
HAND_OFFSET_M = 0.075  # our palm sits beyond the Panda hand body (~6 cm long along its z) and its parked fingers
FLOOR_FRICTION = 0.8


class ArmModel:
    """A Franka Panda (pybullet_data ``franka_panda/panda.urdf``) that carries the gripper on its hand.

    Its own fingers are parked open and do not collide; our gripper is fixed to ``panda_hand``. Joint-space and
    Cartesian position control with velocity and torque limits; ``roll_wrist`` turns joint 7 (the seed 000
    rolling motion)."""

    ARM_JOINTS = tuple(range(7))
    HAND_LINK = 8
    MAX_TORQUE_NM = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # Panda datasheet limits
    MAX_VELOCITY_RAD_S = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
    MAX_ACCELERATION_RAD_S2 = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)  # libfranka's joint limits

    def __init__(self, world: "World", base_position: tuple[float, float, float] = (-0.55, 0.0, 0.0)) -> None:
        self.world = world
        cl = world.client
        self.body = p.loadURDF("franka_panda/panda.urdf", base_position, useFixedBase=True, physicsClientId=cl)
        for j in (9, 10):  # the Panda's own fingers: open, out of the way
            p.resetJointState(self.body, j, 0.04, physicsClientId=cl)
            p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, 0.04, force=20, physicsClientId=cl)
        for link in (9, 10, 11):
            p.setCollisionFilterGroupMask(self.body, link, 0, 0, physicsClientId=cl)

    def joint_positions(self) -> np.ndarray:
        return np.array([s[0] for s in p.getJointStates(self.body, self.ARM_JOINTS,
                                                          physicsClientId=self.world.client)])

    def set_joint_positions(self, q: list[float] | np.ndarray, speed_scale: float = 0.3) -> None:
        for j, qj in zip(self.ARM_JOINTS, q):
            p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, float(qj), force=self.MAX_TORQUE_NM[j],
                                    maxVelocity=self.MAX_VELOCITY_RAD_S[j] * speed_scale, positionGain=0.3,
                                    velocityGain=1.0, physicsClientId=self.world.client)

    def reset_joint_positions(self, q: list[float] | np.ndarray) -> None:
        for j, qj in zip(self.ARM_JOINTS, q):
            p.resetJointState(self.body, j, float(qj), 0.0, physicsClientId=self.world.client)
        self.set_joint_positions(q)

    def ik(self, position: tuple[float, float, float], orientation: tuple[float, float, float, float]) -> np.ndarray:
        q = p.calculateInverseKinematics(self.body, self.HAND_LINK, position, orientation, maxNumIterations=200,
                                         residualThreshold=1e-5, physicsClientId=self.world.client)
        return np.asarray(q[:7])

    def move_hand(self, position: tuple[float, float, float], orientation: tuple[float, float, float, float],
                  speed_scale: float = 0.3) -> None:
        self.set_joint_positions(self.ik(position, orientation), speed_scale)

    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]:
        s = p.getLinkState(self.body, self.HAND_LINK, physicsClientId=self.world.client)
        return np.asarray(s[4]), np.asarray(s[5])

    def roll_wrist(self, angle_rad: float, speed_rad_s: float = 1.5) -> None:
        """Servo joint 7 (the wrist roll) to ``angle_rad`` at up to ``speed_rad_s``."""
        p.setJointMotorControl2(self.body, 6, p.POSITION_CONTROL, angle_rad, force=self.MAX_TORQUE_NM[6],
                                maxVelocity=speed_rad_s, positionGain=0.3, velocityGain=1.0,
                                physicsClientId=self.world.client)

    @property
    def wrist_angle_rad(self) -> float:
        return float(p.getJointState(self.body, 6, physicsClientId=self.world.client)[0])


@dataclass
class Scene:
    world: "World"
    spec: dict[str, Any]
    floor: int
    gripper: GripperModel | None = None
    arm: ArmModel | None = None
    objects: list[ObjectInstance] = field(default_factory=list)
    grasp_point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # centre between the pads at build time
    object_origin_m: tuple[float, float] = (0.0, 0.0)  # where the active object stands (base centre, floor)

    @property
    def object(self) -> ObjectInstance | None:
        """The object between the fingers (the first in ``objects``)."""
        return self.objects[0] if self.objects else None

    def place_object(self, obj: ObjectInstance | None = None, offset_m: tuple[float, float] = (0.0, 0.0),
                     yaw_rad: float = 0.0) -> None:
        """Stand ``obj`` (default: the active one) undeformed and at rest between the fingers, shifted by
        ``offset_m`` (x, y) — e.g. to re-place it between trials or to model placement error."""
        obj = obj or self.object
        if obj is None:
            raise ValueError("scene has no object to place; add one with swap_object(name, state)")
        gx, gy = self.object_origin_m
        obj.place((gx + offset_m[0], gy + offset_m[1], 0.0), yaw_rad)

    def rotate_object(self, angle_rad: float) -> None:
        """Turn the active object about its vertical axis (seed 000 rotated containers between trials)."""
        if self.object is None:
            raise ValueError("scene has no object to rotate")
        self.object.rotate(angle_rad)

    def swap_object(self, name: str, state: str | None = None, instance: int = 0) -> ObjectInstance:
        """Replace the active object by a new instance of ``name`` in ``state``, placed between the fingers."""
        if self.objects:
            self.objects.pop(0).remove()
        obj = build_object(self.world, name, state, instance)
        self.objects.insert(0, obj)
        self.place_object(obj)
        return obj

    def remove_object(self) -> None:
        if self.objects:
            self.objects.pop(0).remove()

    def describe(self) -> dict[str, Any]:
        return {"gripper": self.gripper.name if self.gripper else "", "arm": "panda" if self.arm else "",
                "objects": [{"name": o.name, "state": o.state, "instance": o.params["instance"]}
                            for o in self.objects]}


def _grip_offset_y_m(obj: ObjectInstance | None) -> float:
    """Books stand on a shelf: the hand waits in front of their spines (-y), not inside them."""
    if obj is not None and obj.params.get("kind") == "bookshelf":
        return -(float(obj.params["book_depth_m"]) / 2 + 0.05)
    return 0.0


def _grip_height_m(obj: ObjectInstance | None) -> float:
    if obj is None:
        return 0.06
    P = obj.params
    if "wall_center_m" in P:
        return float(P["wall_center_m"])
    if P.get("kind") == "bookshelf":
        return float(P["shelf_height_m"]) + float(P["book_height_m"]) * 0.8
    h = float(P.get("height_m", 2 * float(P.get("radius_m", 0.03))))
    return h / 2


def _palm_clearance_y_m(world: "World", g: GripperModel, obj: ObjectInstance, clearance_m: float = 0.005) -> float:
    """How far (+y, away from the approaching palm) the object must stand so the palm clears it by
    ``clearance_m``: an object deeper than the fingers reach is gripped near its front, not pierced by the palm."""
    y = 0.0
    for _ in range(30):
        obj.place((0.0, y, 0.0))
        d = min((cp[8] for b in obj.bodies for cp in p.getClosestPoints(g.body, b, 0.05, linkIndexA=-1,
                                                                          physicsClientId=world.client)),
                default=1.0)
        if d >= clearance_m - 1e-6:
            return y
        y += clearance_m - d
    return y


def _pad_centre_offset(g: GripperModel) -> np.ndarray:
    """Mean position of the faces that close on the object (the gripper's ``grasp_links``, default its sensor
    pads) relative to the gripper base, in world axes (gripper at its current pose)."""
    cl = g.world.client
    base = np.asarray(p.getBasePositionAndOrientation(g.body, physicsClientId=cl)[0])
    if "grasp_links" in g.spec:
        pads = [np.asarray(p.getLinkState(g.body, g.link_index[n], physicsClientId=cl)[4])
                for n in g.spec["grasp_links"]]
    else:
        pads = [pad.pose()[0] for pad in g.pads.values()]
    return (np.mean(pads, axis=0) if pads else base) - base


def build_scene(world: "World", spec: dict[str, Any]) -> Scene:
    """Build the scene a rig file's ``[scene]`` table describes (see the module docstring). Unknown keys are an
    error, so a typo does not silently give an empty scene."""
    known = {"gripper", "arm", "objects", "gripper_height_m", "approach"}
    extra = set(spec) - known
    if extra:
        raise ValueError(f"[scene] has unknown keys {sorted(extra)}; known: {sorted(known)}")
    cl = world.client
    floor = p.loadURDF("plane.urdf", physicsClientId=cl)
    p.changeDynamics(floor, -1, lateralFriction=FLOOR_FRICTION, physicsClientId=cl)
    scene = Scene(world=world, spec=dict(spec), floor=floor)
    for i, o in enumerate(spec.get("objects", []) or []):
        if isinstance(o, str):
            o = {"name": o}
        obj = build_object(world, o["name"], o.get("state"), int(o.get("instance", 0)),
                           position=(0.0, STAGING_Y_M * i, 0.0))
        scene.objects.append(obj)
    gname = spec.get("gripper", "") or ""
    if gname:
        if gname not in gripper_names():
            raise ValueError(f"[scene] gripper {gname!r} is not built in; grippers: {', '.join(gripper_names())}")
        orient = DOWN if spec.get("approach", "side") == "top" else SIDE
        g = GripperModel(world, gname, (0.0, 0.0, 1.0), orient, fixed=not spec.get("arm"))
        z = float(spec.get("gripper_height_m", _grip_height_m(scene.object)))
        off = _pad_centre_offset(g)
        y0 = _grip_offset_y_m(scene.object)
        base = (-off[0], y0 - off[1], z - off[2])
        g.set_pose(base, orient)
        scene.gripper = g
        scene.grasp_point_m = (0.0, y0, z)
        if scene.object is not None and not spec.get("arm"):
            scene.object_origin_m = (0.0, _palm_clearance_y_m(world, g, scene.object))
            scene.place_object()
        arm_name = spec.get("arm", "") or ""
        if arm_name:
            if arm_name != "panda":
                raise ValueError(f"[scene] arm {arm_name!r} unknown; the only arm is 'panda'")
            arm = ArmModel(world)
            # the gripper mounts HAND_OFFSET_M along the hand's z; ask IK for the hand pose that puts the gripper base
            # where a fixed gripper would be, then attach it there
            hand_pos, _ = p.multiplyTransforms(base, orient, (0.0, 0.0, -HAND_OFFSET_M), (0, 0, 0, 1))
            for _ in range(4):  # IK refinement from the previous solution
                arm.reset_joint_positions(arm.ik(tuple(hand_pos), orient))  # type: ignore[arg-type]
            hp, ho = arm.hand_pose()
            gp, go = p.multiplyTransforms(tuple(hp), tuple(ho), (0.0, 0.0, HAND_OFFSET_M), (0, 0, 0, 1))
            g.set_pose(tuple(gp), tuple(go))  # type: ignore[arg-type]
            g.attach_to(arm.body, ArmModel.HAND_LINK, (0.0, 0.0, HAND_OFFSET_M))
            for la in range(-1, p.getNumJoints(arm.body, physicsClientId=cl)):  # the mount is not a collision
                for lg in range(-1, p.getNumJoints(g.body, physicsClientId=cl)):
                    p.setCollisionFilterPair(arm.body, g.body, la, lg, 0, physicsClientId=cl)
                # the arm is bolted to the floor: its mesh–plane contacts only cost solver time
                p.setCollisionFilterPair(arm.body, floor, la, -1, 0, physicsClientId=cl)
            off = _pad_centre_offset(g)
            scene.grasp_point_m = tuple(np.asarray(gp) + off)  # type: ignore[assignment]
            scene.object_origin_m = (scene.grasp_point_m[0], scene.grasp_point_m[1] - y0)
            for o in scene.objects[:1]:  # stand the first object where the pads actually are
                o.place((*scene.object_origin_m, 0.0))
            scene.arm = arm
    return scene
