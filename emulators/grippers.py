"""Grippers as data: a URDF plus a sensor-geometry TOML each (``assets/grippers/<name>.toml``), one model for all.

A gripper has *joints* (pybullet joints with motor control), *actuators* (what a device drives: one or more joints
moved together with fixed ratios — the 1-DoF jaw of a parallel gripper, a Barrett finger's coupled proximal/distal
pair, a soft-finger servo) and *pads* (sensor surfaces with a taxel layout). Device emulators use it like this::

    g = scene.gripper
    g.jaw.set_velocity(-0.02, max_force_n=20.0)   # close the opening at 20 mm/s with at most 20 N of grip
    g.jaw.position, g.jaw.velocity, g.jaw.effort  # opening (m), its rate (m/s), grip force the motor applied (N)
    pad = g.pads["left"]
    pad.taxel_forces_n()                          # (rows*cols,) N, from the contacts of the last physics step
    pad.contacts()                                # list of contact.Contact: position, force, friction, slip, material

Commands persist: a motor command holds until the next one (pybullet semantics). Frames follow
``assets/grippers/generate.py``: +z approach, x the closing axis; pad frames +x into the grasp.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p

from . import contact
from .contact import Contact, PadGeometry
from .grip_balance import GripBalance

if TYPE_CHECKING:
    from .world import World

GRIPPER_DIR = Path(str(resources.files("touchstack.emulators.assets") / "grippers"))


def gripper_names() -> list[str]:
    """Names of the built-in grippers (the stems of ``assets/grippers/*.toml``)."""
    return sorted(f.stem for f in GRIPPER_DIR.glob("*.toml"))


def gripper_spec(name: str) -> dict[str, Any]:
    f = GRIPPER_DIR / f"{name}.toml"
    if not f.exists():
        raise KeyError(f"unknown gripper {name!r}; built in: {', '.join(gripper_names())}")
    return tomllib.loads(f.read_text())


class Joint:
    """One pybullet joint of a gripper or arm. Positions in m (prismatic) or rad (revolute), forces in N or N·m."""

    def __init__(self, world: "World", body: int, index: int) -> None:
        info = p.getJointInfo(body, index, physicsClientId=world.client)
        self.world, self.body, self.index = world, body, index
        self.name: str = info[1].decode()
        self.kind = {p.JOINT_PRISMATIC: "prismatic", p.JOINT_REVOLUTE: "revolute"}.get(info[2], "fixed")
        self.lower, self.upper = float(info[8]), float(info[9])
        self.max_force = float(info[10])  # the motor's hardware limit (URDF effort)
        self._torque_mode = False
        self._commanded_torque = 0.0  # applies in the next step
        self._applied_torque = 0.0  # applied in the last step, where a command came after it (a post-step hook)
        self._commanded_at_step = -1
        self._ft_enabled = False  # the reaction sensor costs solver time: enabled on first use

    def _state(self) -> tuple[Any, ...]:
        return p.getJointState(self.body, self.index, physicsClientId=self.world.client)

    @property
    def position(self) -> float:
        return float(self._state()[0])

    @property
    def velocity(self) -> float:
        return float(self._state()[1])

    @property
    def torque_mode(self) -> bool:
        """Driven by a commanded force/torque (:meth:`set_torque`), not by a velocity or position motor."""
        return self._torque_mode

    @property
    def effort(self) -> float:
        """Force/torque the motor applied in the last step (N or N·m, along the joint axis)."""
        if not self._torque_mode:
            return float(self._state()[3])
        return self._applied_torque if self._commanded_at_step == self.world.steps else self._commanded_torque

    def reaction(self) -> np.ndarray:
        """Joint reaction wrench (Fx, Fy, Fz, Mx, My, Mz) in the child link's joint frame, last step. The sensor is
        switched on at the first call (zeros until the next step); call once at start-up to have it from then on."""
        if not self._ft_enabled:
            p.enableJointForceTorqueSensor(self.body, self.index, True, physicsClientId=self.world.client)
            self._ft_enabled = True
        return np.asarray(self._state()[2], dtype=float)

    def _limit(self, max_force: float) -> float:
        if max_force < 0:
            raise ValueError(f"joint {self.name}: max_force must be ≥ 0, got {max_force}")
        return min(max_force, self.max_force) if self.max_force > 0 else max_force

    def set_velocity(self, velocity: float, max_force: float) -> None:
        """Drive at ``velocity`` with at most ``max_force`` (capped at the motor's hardware limit)."""
        self._torque_mode = False
        p.setJointMotorControl2(self.body, self.index, p.VELOCITY_CONTROL, targetVelocity=velocity,
                                force=self._limit(max_force), physicsClientId=self.world.client)

    def set_position(self, position: float, max_force: float, max_velocity: float | None = None,
                     gain: float = 0.2) -> None:
        """Servo to ``position`` with at most ``max_force`` (and at most ``max_velocity`` if given)."""
        self._torque_mode = False
        kw: dict[str, Any] = {"maxVelocity": max_velocity} if max_velocity else {}
        p.setJointMotorControl2(self.body, self.index, p.POSITION_CONTROL, targetPosition=position,
                                force=self._limit(max_force), positionGain=gain, velocityGain=1.0,
                                physicsClientId=self.world.client, **kw)

    def set_torque(self, torque: float) -> None:
        """Apply a force/torque directly (the velocity motor is released first, as pybullet requires)."""
        if not self._torque_mode:  # the last step ran on the velocity motor: what it applied
            self._applied_torque, self._commanded_at_step = float(self._state()[3]), self.world.steps
            p.setJointMotorControl2(self.body, self.index, p.VELOCITY_CONTROL, force=0.0,
                                    physicsClientId=self.world.client)
            self._torque_mode = True
        lim = self.max_force if self.max_force > 0 else abs(torque)
        if self._commanded_at_step != self.world.steps:  # the first command since the last step, which ran on the
            self._applied_torque, self._commanded_at_step = self._commanded_torque, self.world.steps  # previous one
        self._commanded_torque = max(-lim, min(lim, float(torque)))  # np.clip costs ~5 µs a call, every step
        p.setJointMotorControl2(self.body, self.index, p.TORQUE_CONTROL, force=self._commanded_torque,
                                physicsClientId=self.world.client)


class Actuator:
    """Joints driven together: ``q_j = offset_j + ratio_j · s`` for the actuator coordinate ``s``.

    For a parallel jaw (``kind = "opening"``) ``s`` is the opening between the pad faces (m) and the force is the
    grip force each finger presses with (N). For ``kind = "joint"`` ``s`` is the first joint's coordinate.
    Generalised force splits over the joints by virtual work (``f_j = ratio_j · f / Σ ratio²``)."""

    def __init__(self, name: str, table: dict[str, Any], joints: list[Joint], opening0_m: float | None) -> None:
        self.name = name
        self.kind = table.get("kind", "joint")
        self.joints = joints
        self.max_velocity = float(table.get("max_velocity_m_s", 1.0))
        if self.kind == "opening":
            if opening0_m is None:
                raise ValueError(f"actuator {name}: kind 'opening' needs [build].opening_m")
            n = len(joints)
            self.ratios = np.full(n, -1.0 / n)
            self.offsets = np.full(n, opening0_m / n)
        else:
            self.ratios = np.asarray(table.get("ratios", [1.0] * len(joints)), dtype=float)
            self.offsets = np.zeros(len(joints))
        if len(self.ratios) != len(joints):
            raise ValueError(f"actuator {name}: {len(joints)} joints but {len(self.ratios)} ratios")
        self._r2 = float((self.ratios ** 2).sum())
        self._split = np.abs(self.ratios) / self._r2
        self._indices = [j.index for j in joints]

    def _states(self) -> list[Any]:
        j0 = self.joints[0]
        return p.getJointStates(j0.body, self._indices, physicsClientId=j0.world.client)

    @property
    def position(self) -> float:
        return float(sum((s[0] - o) * r for s, o, r in zip(self._states(), self.offsets, self.ratios)) / self._r2)

    @property
    def velocity(self) -> float:
        return float(sum(s[1] * r for s, r in zip(self._states(), self.ratios)) / self._r2)

    @property
    def effort(self) -> float:
        """Generalised force applied in the last step; for a jaw the grip force (N, > 0 squeezing)."""
        f = np.array([j.effort for j in self.joints])
        return float(-(f * np.sign(self.ratios)).mean()) if self.kind == "opening" else float(f @ self.ratios)

    @property
    def torque_driven(self) -> bool:
        """All its joints in torque mode (:meth:`set_force`): :attr:`effort` is then the commanded force itself."""
        return all(j.torque_mode for j in self.joints)

    def set_velocity(self, velocity: float, max_force: float) -> None:
        for j, r, s in zip(self.joints, self.ratios, self._split):
            j.set_velocity(r * velocity, max_force * s)

    def set_position(self, position: float, max_force: float, max_velocity: float | None = None) -> None:
        mv = self.max_velocity if max_velocity is None else max_velocity
        for j, r, o, s in zip(self.joints, self.ratios, self.offsets, self._split):
            j.set_position(o + r * position, max_force * s, abs(r) * mv)

    def set_force(self, force: float) -> None:
        """Open-loop force (torque mode); for a jaw, positive squeezes with ``force`` N per finger."""
        for j, r, s in zip(self.joints, self.ratios, self._split):
            j.set_torque((force if self.kind == "opening" else force * np.sign(r)) * s)

    def drive(self, velocity: float, max_force_n: float) -> None:
        """Alias of :meth:`set_velocity` in the words of a force-limited gripper motor."""
        self.set_velocity(velocity, max_force_n)

    def stop(self, hold_force: float) -> None:
        """Hold still with up to ``hold_force``."""
        self.set_velocity(0.0, hold_force)


@dataclass
class PadModel:
    """One sensor pad: its taxel geometry and access to the contacts on its link."""

    name: str
    geometry: PadGeometry
    gripper: "GripperModel"
    link_index: int
    _cache_step: int = field(default=-1, repr=False)
    _cache: list[Contact] = field(default_factory=list, repr=False)
    _forces: np.ndarray | None = field(default=None, repr=False)  # taxel forces of _cache
    memory: contact.ContactMemory | None = field(default=None, repr=False)  # see ContactMemory; box faces only

    def contacts(self) -> list[Contact]:
        """Contact points on this pad after the last physics step (cached per step). On a body the jaw's pads alone
        hold, their normal forces are rescaled to the pad's load from Newton's laws (``grip_balance``); the shape of
        the contact (its points and gaps) stays the solver's."""
        w = self.gripper.world
        if self._cache_step != w.steps:
            self._cache = contact.pad_contacts(w, self.gripper.body, self.link_index)
            if self.memory is not None:
                self._cache = self.memory.update(w, self.gripper.body, self.link_index, self._cache)
            held = self.gripper.balance.loads_n() if self.gripper.balance is not None else None
            if held is not None and self._cache:
                _rescale(self._cache, held[1][self.name])
            self._cache_step = w.steps
            self._forces = None
        return self._cache

    def taxel_forces_n(self) -> np.ndarray:
        """Per-taxel normal force (N) after the last physics step; computed once per step however many readers ask
        (a device emulator and a test reading the same step)."""
        cs = self.contacts()
        if self._forces is None:
            self._forces = contact.taxel_forces_n(self.geometry, cs)
        return self._forces.copy()

    def taxel_pressures_pa(self) -> np.ndarray:
        return contact.taxel_pressures_pa(self.geometry, self.contacts())

    def normal_force_n(self) -> float:
        """Total normal force on the pad (all of it, sensed or not); cheap (no contact geometry). Newton's load on
        a body the pads alone hold, as :meth:`contacts`."""
        if self._cache_step == self.gripper.world.steps:
            return float(sum(c.normal_force_n for c in self._cache))
        held = self.gripper.balance.loads_n() if self.gripper.balance is not None else None
        return held[1][self.name] if held is not None else self.solver_normal_force_n()

    def solver_normal_force_n(self) -> float:
        """Total normal force on the pad as pybullet's contact impulses give it."""
        return contact.pad_normal_force_n(self.gripper.world, self.gripper.body, self.link_index)

    def contact_area_m2(self, threshold_pa: float = 200.0) -> float:
        return contact.contact_area_m2(self.geometry, self.contacts(), threshold_pa)

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and quaternion (x, y, z, w) of the pad frame."""
        s = p.getLinkState(self.gripper.body, self.link_index, physicsClientId=self.gripper.world.client)
        return np.asarray(s[4]), np.asarray(s[5])


def _rescale(contacts: list[Contact], load_n: float) -> None:
    """Scale the contacts' normal forces to sum to ``load_n``, in the solver's proportions (evenly if it put none)."""
    total = sum(c.normal_force_n for c in contacts)
    for c in contacts:
        c.normal_force_n = c.normal_force_n * load_n / total if total > 0.0 else load_n / len(contacts)


class GripperModel:
    """A gripper loaded from its TOML + URDF. See the module docstring for use."""

    def __init__(self, world: "World", name: str, position: tuple[float, float, float] = (0, 0, 0.5),
                 orientation: tuple[float, float, float, float] | None = None, fixed: bool = True) -> None:
        self.world, self.name = world, name
        self.spec = gripper_spec(name)
        self.description: str = self.spec.get("description", name)
        self.max_force_n = float(self.spec.get("max_force_n", 100.0))  # the software limit drivers enforce
        if orientation is None:  # fingers pointing down, closing along world x
            orientation = tuple(p.getQuaternionFromEuler((np.pi, 0, 0)))  # type: ignore[assignment]
        cl = world.client
        self.body = p.loadURDF(str(GRIPPER_DIR / self.spec["urdf"]), position, orientation, useFixedBase=fixed,
                               flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cl)
        links = {p.getJointInfo(self.body, i, physicsClientId=cl)[12].decode(): i
                 for i in range(p.getNumJoints(self.body, physicsClientId=cl))}
        self.link_index = links
        self.joints: dict[str, Joint] = {}
        for i in range(p.getNumJoints(self.body, physicsClientId=cl)):
            j = Joint(world, self.body, i)
            if j.kind != "fixed":
                self.joints[j.name] = j
                j.set_velocity(0.0, j.max_force or 1.0)  # hold still until commanded
        opening0 = self.spec.get("build", {}).get("opening_m")
        self.actuators: dict[str, Actuator] = {}
        for aname, t in self.spec.get("actuators", {}).items():
            try:
                js = [self.joints[jn] for jn in t["joints"]]
            except KeyError as e:
                raise ValueError(f"gripper {name}: actuator {aname} names joint {e.args[0]!r}, not in "
                                 f"{self.spec['urdf']} ({', '.join(self.joints)})") from None
            self.actuators[aname] = Actuator(aname, t, js, opening0)
            if t.get("linkage", False):
                self._couple(aname, js)
        self.pads: dict[str, PadModel] = {}
        for pname, t in self.spec.get("pads", {}).items():
            geom = PadGeometry.from_table(pname, t)
            if geom.link not in links:
                raise ValueError(f"gripper {name}: pad {pname} is on link {geom.link!r}, not in {self.spec['urdf']}")
            pad = PadModel(pname, geom, self, links[geom.link])
            shape = p.getCollisionShapeData(self.body, pad.link_index, physicsClientId=self.world.client)
            if shape and shape[0][2] == p.GEOM_BOX:  # a box face: dims (normal, v, u)
                dims = shape[0][3]
                pad.memory = contact.ContactMemory(geom.elastomer_thickness_m, (dims[2] / 2, dims[1] / 2))
            self.pads[pname] = pad
        # a parallel jaw whose two fingers a linkage ties: the pads' loads on a body they alone hold follow from
        # Newton's laws (grip_balance), not from the solver's impulses
        jaw = self.actuators.get("jaw")
        self.balance: GripBalance | None = None
        if jaw is not None and jaw.kind == "opening" and self.spec["actuators"]["jaw"].get("linkage", False) \
                and len(self.pads) == 2:
            self.balance = GripBalance(self, tuple(self.pads), jaw)  # type: ignore[arg-type]
        self._attach: int | None = None

    def _couple(self, aname: str, joints: list[Joint]) -> None:
        """A linkage (one motor through gears or a rack): the joints move alike, whatever the contacts do. Without
        it two force-capped joint motors let an item and both jaws slide along the closing axis as one, pushed by
        any imbalance, until a jaw runs past its stop and the item is ejected."""
        if len(joints) != 2:
            raise ValueError(f"gripper {self.name}: actuator {aname} linkage needs 2 joints, has {len(joints)}")
        a, b = joints
        r = self.actuators[aname].ratios
        cl = self.world.client
        c = p.createConstraint(self.body, a.index, self.body, b.index, p.JOINT_GEAR, (1, 0, 0), (0, 0, 0), (0, 0, 0),
                               physicsClientId=cl)
        # gear: qd_a + ratio·qd_b = 0, so ratio = -r_a/r_b keeps the actuator's ratios; the linkage is far stronger
        # than the motors (10x the joints' hardware limit)
        # A gear constraint ties the joints' rates only: solver error would let them drift apart until one sits on
        # its stop, the item off-centre. A rack or linkage holds their positions, so correct the drift at position
        # level too (relative target 0: the joints start level).
        p.changeConstraint(c, gearRatio=-float(r[0] / r[1]), maxForce=10.0 * max(a.max_force, b.max_force, 1.0),
                           erp=0.05, relativePositionTarget=0.0, physicsClientId=cl)

    @property
    def jaw(self) -> Actuator:
        """The parallel jaw (grippers with an ``[actuators.jaw]``)."""
        if "jaw" not in self.actuators:
            raise AttributeError(f"gripper {self.name} has no jaw actuator (actuators: {', '.join(self.actuators)})")
        return self.actuators["jaw"]

    @property
    def opening_m(self) -> float:
        return self.jaw.position

    @property
    def opening_rate_m_s(self) -> float:
        return self.jaw.velocity

    def grip_force_n(self) -> float:
        """Mean normal force over the pads (what a squeezed object feels from each side), from contacts."""
        return float(np.mean([pad.normal_force_n() for pad in self.pads.values()])) if self.pads else 0.0

    def set_pose(self, position: tuple[float, float, float], orientation: tuple[float, float, float, float]) -> None:
        """Teleport the gripper base (a fixed-base gripper between trials)."""
        p.resetBasePositionAndOrientation(self.body, position, orientation, physicsClientId=self.world.client)

    def attach_to(self, body: int, link: int, offset_m: tuple[float, float, float] = (0, 0, 0),
                  orientation: tuple[float, float, float, float] = (0, 0, 0, 1)) -> None:
        """Rigidly mount the (floating-base) gripper on ``(body, link)``, e.g. an arm's flange."""
        cl = self.world.client
        if self._attach is not None:
            p.removeConstraint(self._attach, physicsClientId=cl)
        # constraint frames are relative to each link's centre of mass, not its URDF frame
        di = p.getDynamicsInfo(body, link, physicsClientId=cl)
        inv_pos, inv_orn = p.invertTransform(di[3], di[4])
        ppos, porn = p.multiplyTransforms(inv_pos, inv_orn, offset_m, orientation)
        dc = p.getDynamicsInfo(self.body, -1, physicsClientId=cl)
        cpos, corn = p.invertTransform(dc[3], dc[4])
        self._attach = p.createConstraint(body, link, self.body, -1, p.JOINT_FIXED, (0, 0, 0), ppos, cpos,
                                          porn, corn, physicsClientId=cl)
        p.changeConstraint(self._attach, maxForce=5000.0, physicsClientId=cl)

    def open_fully(self) -> None:
        """Reset the jaw to fully open instantly (between trials); other joints to 0."""
        for j in self.joints.values():
            p.resetJointState(self.body, j.index, 0.0, 0.0, physicsClientId=self.world.client)
            j.set_velocity(0.0, j.max_force or 1.0)
