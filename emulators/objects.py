"""Objects as data (``assets/objects/*.toml``) with physically grounded compliance and seeded per-instance variation.

pybullet bodies are rigid, so a squeezable object is *deformable by construction*: a core body plus two wall links
on prismatic joints along the object's x axis (the squeeze axis; scenes align it with the gripper's closing axis).
Each wall presses, through a small internal plunger, on a stop whose pybullet contact is made compliant
(``contactStiffness``/``contactDamping``): Bullet solves that spring–damper implicitly, so even the nearly
incompressible closed/full bottle (tens of kN/m on a 10 g wall) stays stable at 1 kHz. Every step
:meth:`ObjectInstance.pre_step` sets that stiffness and damping from the object's state:

* wall: ``k_w·q·(1 + s·(q/q_max)²)`` (a thin shell stiffens as it flattens), damping ``c_w``;
* closed container: the enclosed gas is an isothermal ideal-gas spring on the volume the walls sweep,
  ``P = P0·V0/(V0 − A·q)`` (V0 the whole inside when empty, the headspace when full: the liquid is nearly
  incompressible, so a full closed bottle stays widest; a soda can adds its CO2 overpressure);
* open full container: the displaced liquid rises in the neck (hydrostatic head ``ρ·g·ΔV/A_neck``) and must flow
  out of the squeezed region, a viscous path lumped as ``flow_resistance_pa_s_m3`` (damping ``R·A²``): the wall
  yields slowly, so open/full takes longest to come to rest. R is a calibrated lumped value, not derived from
  the liquid's viscosity alone (Poiseuille flow through a 2 cm neck would be far smaller);
* compliant solids (balls, tomatoes): Hertz contact ``F = 4/3·E·sqrt(R)·q^1.5`` per side plus viscous damping;
* liquid sloshing: the first sloshing mode as its equivalent pendulum (Abramson, NASA SP-106): mass
  ``m1 = m·2R·tanh(ξh/R)/(ξ(ξ²−1)h)``, length ``g/ω²`` with ``ω² = gξ/R·tanh(ξh/R)``, ξ = 1.841, damped by the
  Stokes boundary layer (log decrement ``4.98·ν^½·R^-¾·g^-¼``). Rolling a filled container swings it and the
  grip sees a transient at each reversal; a rigid dummy of the same weight has no internal mode.

Per instance, the parameters listed in an object's ``[vary]`` table are scaled by ``1 + σ·z`` (z standard normal,
clipped to ±2.5σ) from a generator seeded by (world seed, object name, instance) — independent of the state, so
one physical bottle keeps its walls when it is emptied or opened. A wall's stiffness also varies around the
circumference (first and second harmonics, ``angular``), which :meth:`ObjectInstance.rotate` exposes.
"""

from __future__ import annotations

import math
import tomllib
import zlib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p

from .contact import Material

if TYPE_CHECKING:
    from .world import World

OBJECT_DIR = Path(str(resources.files("touchstack.emulators.assets") / "objects"))
P_ATM_PA = 101_325.0
G_M_S2 = 9.81
XI1 = 1.841  # first root of J1' (cylindrical tank, first antisymmetric sloshing mode)
_K_MAX = 2.0e6  # cap of the secant stiffness (N/m) so a preloaded wall stays finite at q → 0
_INTERNAL_GROUP = 4  # collision group of plungers and stops: they only meet each other
WALL, PLUNGER, STOP, RIGID_SIDE, SLOSH_A, SLOSH_B = range(6)


def _load_tables() -> tuple[dict[str, dict[str, Any]], dict[str, Material]]:
    mats_raw = tomllib.loads((OBJECT_DIR / "materials.toml").read_text())
    mats = {k: Material(name=k, **v) for k, v in mats_raw.items()}
    cat: dict[str, dict[str, Any]] = {}
    for f in sorted(OBJECT_DIR.glob("*.toml")):
        if f.name == "materials.toml":
            continue
        for name, t in tomllib.loads(f.read_text()).items():
            if name in cat:
                raise ValueError(f"object {name!r} defined twice ({f.name})")
            if t.get("material") not in mats:
                raise ValueError(f"object {name!r} in {f.name}: material {t.get('material')!r} not in materials.toml")
            cat[name] = t
    return cat, mats


_CATALOG, MATERIALS = _load_tables()


def object_names() -> list[str]:
    return sorted(_CATALOG)


def object_class(name: str) -> dict[str, Any]:
    if name not in _CATALOG:
        raise KeyError(f"unknown object {name!r}; known: {', '.join(object_names())} (touchstack emulate objects)")
    return _CATALOG[name]


def object_states(name: str) -> list[str]:
    return list(object_class(name).get("states", {"default": {}}))


def _stable_key(name: str) -> int:
    return zlib.crc32(name.encode())


def instance_params(name: str, state: str, seed: int, instance: int = 0) -> dict[str, Any]:
    """The parameters of one physical instance in one state: class values, the state's overrides, then the
    per-instance variation (see the module docstring)."""
    cls = object_class(name)
    states = cls.get("states", {"default": {}})
    if state not in states:
        raise KeyError(f"object {name!r} has no state {state!r}; states: {', '.join(states)}")
    prm = {k: v for k, v in cls.items() if not isinstance(v, dict)}
    prm.update(states[state])
    vary = cls.get("vary", {})
    rng = np.random.default_rng([seed, _stable_key(name), instance])
    for key in sorted(vary):
        if key == "angular":
            continue
        z = float(np.clip(rng.standard_normal(), -2.5, 2.5))
        if key in prm and isinstance(prm[key], (int, float)):
            prm[key] = float(prm[key]) * (1.0 + float(vary[key]) * z)
    prm["angular_harmonics"] = [float(vary.get("angular", 0.0)) * float(rng.standard_normal()) for _ in range(4)]
    prm["name"], prm["state"], prm["instance"] = name, state, instance
    return prm


def describe_objects() -> list[dict[str, Any]]:
    """One row per object class for ``touchstack emulate objects``."""
    rows = []
    for n in object_names():
        c = _CATALOG[n]
        rows.append({"name": n, "kind": c["kind"], "states": object_states(n), "material": c["material"],
                     "description": c.get("description", ""), "labels": c.get("labels", []),
                     "parameters": {k: v for k, v in c.items() if not isinstance(v, (dict, list)) and
                                    k not in ("kind", "material", "description")},
                     "states_detail": c.get("states", {}), "vary": c.get("vary", {})})
    return rows


def slosh_mode(radius_m: float, fill_height_m: float, liquid_mass_kg: float,
               kinematic_viscosity_m2_s: float) -> tuple[float, float, float]:
    """First sloshing mode of an upright cylinder: (pendulum mass kg, pendulum length m, damping ratio)."""
    if fill_height_m <= 0 or liquid_mass_kg <= 0:
        return 0.0, 0.0, 0.0
    th = math.tanh(XI1 * fill_height_m / radius_m)
    omega2 = G_M_S2 * XI1 / radius_m * th
    m1 = liquid_mass_kg * 2 * radius_m * th / (XI1 * (XI1 ** 2 - 1) * fill_height_m)
    delta = 4.98 * math.sqrt(kinematic_viscosity_m2_s) * radius_m ** -0.75 * G_M_S2 ** -0.25
    return min(m1, liquid_mass_kg), G_M_S2 / omega2, delta / (2 * math.pi)


@dataclass
class ObjectInstance:
    """One object in the world. ``bodies`` are its pybullet bodies (``body`` the one a gripper grasps)."""

    world: "World"
    params: dict[str, Any]
    material: Material
    body: int = -1
    bodies: list[int] = field(default_factory=list)
    compliant: bool = False
    surface_angle_rad: float = 0.0
    _hook: Any = None
    _k_wall_angle: float = field(default=math.nan, init=False, repr=False)  # the surface angle _k_walls is for
    _k_walls: tuple[float, float] = field(default=(0.0, 0.0), init=False, repr=False)

    @property
    def name(self) -> str:
        return str(self.params["name"])

    @property
    def state(self) -> str:
        return str(self.params["state"])

    @property
    def labels(self) -> list[str]:
        return list(self.params.get("labels", []))

    @property
    def temperature_c(self) -> float:
        """Surface temperature (°C) for thermal contact; room temperature unless the data file says otherwise."""
        return float(self.params.get("temperature_c", 22.0))

    @property
    def mass_kg(self) -> float:
        cl = self.world.client
        return float(sum(p.getDynamicsInfo(b, i, physicsClientId=cl)[0]
                         for b in self.bodies for i in range(-1, p.getNumJoints(b, physicsClientId=cl))))

    @property
    def size_m(self) -> float:
        """Undeformed width along the squeeze axis."""
        return float(self.params.get("width_m", 2 * self.params.get("radius_m", 0.0)))

    # --- the compliance law -------------------------------------------------------------------------------------
    def compression_m(self) -> float:
        """Total compression along the squeeze axis (m); 0 for rigid objects."""
        if not self.compliant:
            return 0.0
        return float(p.getJointState(self.body, WALL, physicsClientId=self.world.client)[0])

    def wall_indent_m(self) -> tuple[float, float]:
        """Indentation of the -x and +x sides (m): the total compression split as the two sides' stiffness does."""
        q = self.compression_m()
        k0, k1 = self._k_wall(0), self._k_wall(1)
        if k0 + k1 <= 0:  # Hertz solids: symmetric
            return q / 2, q / 2
        return q * k1 / (k0 + k1), q * k0 / (k0 + k1)

    def _k_wall(self, side: int) -> float:
        # a per-step invariant of the force law (pre_step): it changes only with the surface angle, so both sides
        # are computed once per angle (the wall parameters are fixed when the instance is built)
        if self._k_wall_angle != self.surface_angle_rad:
            a1, b1, a2, b2 = self.params["angular_harmonics"]
            k_w = float(self.params.get("wall_stiffness_n_m", 0.0))
            ks = []
            for sd in (0, 1):
                th = self.surface_angle_rad + (math.pi if sd else 0.0)
                ks.append(k_w * max(0.2, 1 + a1 * math.cos(th) + b1 * math.sin(th) + a2 * math.cos(2 * th)
                                    + b2 * math.sin(2 * th)))
            self._k_walls = (ks[0], ks[1])
            self._k_wall_angle = self.surface_angle_rad
        return self._k_walls[side]


    def pressure_gauge_pa(self, q: float) -> float:
        """Internal gauge pressure (Pa) at total compression ``q`` (closed containers, liquid in an open neck)."""
        P = self.params
        if "volume_m3" not in P or "piston_area_m2" not in P:
            return 0.0
        dv = float(P["piston_area_m2"]) * max(q, 0.0)
        if P.get("closed", False):
            v0 = self._gas_volume_m3()
            dv = min(dv, 0.95 * v0)
            p_abs0 = P_ATM_PA + float(P.get("gauge_pressure_pa", 0.0))
            return p_abs0 * v0 / (v0 - dv) - P_ATM_PA
        if float(P.get("fill_fraction", 0.0)) > 0.5 and "neck_radius_m" in P:  # liquid rises in the neck
            a_neck = math.pi * float(P["neck_radius_m"]) ** 2
            return float(P["liquid_density_kg_m3"]) * G_M_S2 * dv / a_neck
        return 0.0

    def _gas_volume_m3(self) -> float:
        P = self.params
        return float(P["volume_m3"]) * max(1.0 - float(P.get("fill_fraction", 0.0)), 1e-3)

    def squeeze_force_n(self, q: float) -> float:
        """Static force (N) that holds the object at total compression ``q`` (both sides in series)."""
        P = self.params
        q = max(q, 0.0)
        if P.get("law", "linear") == "hertz":  # each side a Hertz contact against a flat finger, half of q each
            E = float(P["youngs_modulus_pa"]) / (1 - float(P.get("poisson", 0.45)) ** 2)
            f = 4.0 / 3.0 * E * math.sqrt(float(P["radius_m"])) * (q / 2) ** 1.5
        else:
            k0, k1 = self._k_wall(0), self._k_wall(1)
            q0 = q * k1 / (k0 + k1)  # the softer side takes more
            qm = float(P["max_indent_m"])
            f = k0 * q0 * (1 + float(P.get("wall_stiffening", 0.0)) * (q0 / qm) ** 2)
        return f + float(P.get("piston_area_m2", 0.0)) * self.pressure_gauge_pa(q)

    def damping_n_s_m(self) -> float:
        """Viscous resistance to compression: both sides' wall damping in series, plus liquid leaving an open full
        container (R·A², the same pressure acting on both sides)."""
        P = self.params
        c = float(P.get("wall_damping_n_s_m", 1.0)) / 2
        if P["kind"] == "container" and not P.get("closed", False) and float(P.get("fill_fraction", 0.0)) > 0.5:
            c += float(P["flow_resistance_pa_s_m3"]) * float(P["piston_area_m2"]) ** 2
        return c

    def pre_step(self, _t_s: float) -> None:
        """Set the stop's contact stiffness to the secant of the force law at the current compression (Bullet then
        solves the spring implicitly); skip the call when it changed by < 0.1 % (most steps before contact)."""
        cl = self.world.client
        q = max(float(p.getJointState(self.body, WALL, physicsClientId=cl)[0]), self._q_eps)
        k = max(min(self.squeeze_force_n(q) / q, _K_MAX), 1.0)
        if abs(k - self._k_set) > 1e-3 * k:
            p.changeDynamics(self.body, STOP, contactStiffness=k, contactDamping=self._damping, physicsClientId=cl)
            self._k_set = k

    _slosh_c: float = 0.0
    _damping: float = 1.0
    _k_set: float = -1.0
    _q_eps: float = 2e-4
    _constraints: list[int] = field(default_factory=list)

    def patch_half_width_m(self, link: int, force_n: float, pad_modulus_pa: float, pad_poisson: float) -> float:
        """Half-width of the contact patch this object makes on a pad (for taxel spreading)."""
        P = self.params
        r = float(P.get("radius_m", 0.0))
        if r <= 0 or P.get("shape") == "box":
            return 0.0
        e_star = 1.0 / ((1 - self.material.poisson ** 2) / self.material.youngs_modulus_pa
                        + (1 - pad_poisson ** 2) / pad_modulus_pa)
        if P.get("law") == "hertz":
            e_star = 1.0 / ((1 - float(P.get("poisson", 0.45)) ** 2) / float(P["youngs_modulus_pa"])
                            + (1 - pad_poisson ** 2) / pad_modulus_pa)
            a = (3 * force_n * r / (4 * e_star)) ** (1 / 3)
        else:  # cylinder against the pad: Hertz line contact over the wall band
            a = math.sqrt(4 * force_n * r / (math.pi * float(P.get("wall_height_m", 0.05)) * e_star))
        if self.compliant and link in (WALL, RIGID_SIDE):
            q = self.wall_indent_m()[1 if link == WALL else 0]
            a = max(a, math.sqrt(2 * r * max(q, 0.0)) if P.get("law") != "hertz" else math.sqrt(r * max(q, 0.0)))
        return a

    # --- placement -----------------------------------------------------------------------------------------------
    def place(self, position: tuple[float, float, float], yaw_rad: float = 0.0) -> None:
        """Put the object (at rest, undeformed) with its base centre at ``position``; yaw turns rigid objects about z
        (unless the object's data fix it). Compliant objects keep their squeeze axis along world x (the compliance
        is built along it)."""
        cl = self.world.client
        # an object whose grip depends on its orientation is handed over one way round (``place_yaw_rad``)
        yaw = 0.0 if self.compliant else float(self.params.get("place_yaw_rad", yaw_rad))
        for b, off in zip(self.bodies, self._offsets):
            c, s = math.cos(yaw), math.sin(yaw)
            pos = (position[0] + c * off[0] - s * off[1], position[1] + s * off[0] + c * off[1], position[2] + off[2])
            p.resetBasePositionAndOrientation(b, pos, p.getQuaternionFromEuler((0, 0, yaw)), physicsClientId=cl)
            p.resetBaseVelocity(b, (0, 0, 0), (0, 0, 0), physicsClientId=cl)
            for j in range(p.getNumJoints(b, physicsClientId=cl)):
                p.resetJointState(b, j, 0.0, 0.0, physicsClientId=cl)

    _offsets: list[tuple[float, float, float]] = field(default_factory=list)

    def rotate(self, angle_rad: float) -> None:
        """Turn the object about its vertical axis between trials: rigid objects turn; a compliant object presents
        another part of its circumference to the fingers (its wall stiffness varies around it)."""
        self.surface_angle_rad = angle_rad % (2 * math.pi)
        if not self.compliant:
            pos, _ = p.getBasePositionAndOrientation(self.body, physicsClientId=self.world.client)
            p.resetBasePositionAndOrientation(self.body, pos, p.getQuaternionFromEuler((0, 0, angle_rad)),
                                              physicsClientId=self.world.client)

    def remove(self) -> None:
        if self._hook is not None:
            self.world.remove_hook(self._hook)
            self._hook = None
        for c in self._constraints:
            p.removeConstraint(c, physicsClientId=self.world.client)
        self._constraints = []
        for b in self.bodies:
            self.world.unregister_body(b)
            p.removeBody(b, physicsClientId=self.world.client)
        self.bodies = []

    def describe(self) -> dict[str, Any]:
        return {k: v for k, v in self.params.items() if not isinstance(v, dict)} | {"mass_kg": self.mass_kg}


# --- builders -----------------------------------------------------------------------------------------------------

def _shape(cl: int, kind: str, dims: dict[str, float], offset: tuple[float, float, float] = (0, 0, 0),
           collision: bool = True) -> int:
    fn = p.createCollisionShape if collision else p.createVisualShape
    kw: dict[str, Any] = {"physicsClientId": cl}
    off = {"collisionFramePosition": offset} if collision else {"visualFramePosition": offset}
    if kind == "sphere":
        return int(fn(p.GEOM_SPHERE, radius=dims["radius"], **off, **kw))
    if kind == "cylinder":
        if collision:
            return int(fn(p.GEOM_CYLINDER, radius=dims["radius"], height=dims["height"], **off, **kw))
        return int(fn(p.GEOM_CYLINDER, radius=dims["radius"], length=dims["height"], **off, **kw))
    return int(fn(p.GEOM_BOX, halfExtents=[dims["hx"], dims["hy"], dims["hz"]], **off, **kw))


def _outer_dims(P: dict[str, Any]) -> tuple[str, dict[str, float], float]:
    """(shape, dims, height) of the object's outer envelope."""
    shape = P.get("shape", "box")
    if shape == "sphere":
        r = float(P["radius_m"])
        return shape, {"radius": r}, 2 * r
    if shape == "cylinder":
        return shape, {"radius": float(P["radius_m"]), "height": float(P["height_m"])}, float(P["height_m"])
    if shape == "compound":  # rigid parts (``parts``) in a frame whose z starts at the object's base
        return shape, {}, float(P["height_m"])
    return "box", {"hx": float(P["width_m"]) / 2, "hy": float(P["depth_m"]) / 2, "hz": float(P["height_m"]) / 2}, \
        float(P["height_m"])


def _build_rigid(world: "World", obj: ObjectInstance) -> None:
    P, cl = obj.params, world.client
    shape, dims, height = _outer_dims(P)
    offset = (0.0, 0.0, 0.0)
    if shape == "compound":
        b, offset = _compound_body(cl, P, height)
    else:
        col = _shape(cl, shape, dims)
        vis = _shape(cl, shape, dims, collision=False)
        b = p.createMultiBody(float(P["mass_kg"]), col, vis, (0, 0, 1), physicsClientId=cl)
    p.changeDynamics(b, -1, lateralFriction=obj.material.friction, physicsClientId=cl)
    obj.body, obj.bodies, obj._offsets = b, [b], [offset]


_AXIS_TURN = {"x": (0.0, math.pi / 2, 0.0), "y": (-math.pi / 2, 0.0, 0.0), "z": (0.0, 0.0, 0.0)}  # cylinder z → axis


def _compound_body(cl: int, P: dict[str, Any], height: float) -> tuple[int, tuple[float, float, float]]:
    """One rigid body from ``parts`` (boxes ``size_m``, cylinders ``radius_m``/``length_m`` along ``axis``, at
    ``centre_m`` with z from the base, each carrying ``mass_fraction`` of ``mass_kg``). Its centre of mass and
    inertia are those of the parts as solids (parallel axes), not Bullet's bounding-box estimate for a compound:
    where the mass sits below a narrow grip is what makes such an object turn in the fingers. The body's frame is
    its centre of mass (pybullet places a base by it); returns the body and that centre's offset from the middle of
    the object's height, for placing it."""
    parts = P["parts"]
    mass = float(P["mass_kg"])
    types, radii, halves, lengths, pos, orn = [], [], [], [], [], []
    com = np.zeros(3)
    for q in parts:
        c = np.asarray(q["centre_m"], dtype=float) - (0.0, 0.0, height / 2)  # body frame: centred on the height
        com += float(q["mass_fraction"]) * c
        pos.append(c.tolist())
        if q["shape"] == "box":
            types.append(p.GEOM_BOX)
            halves.append([float(v) / 2 for v in q["size_m"]])
            radii.append(0.0)
            lengths.append(0.0)
            orn.append([0.0, 0.0, 0.0, 1.0])
        elif q["shape"] == "cylinder":
            types.append(p.GEOM_CYLINDER)
            halves.append([0.0, 0.0, 0.0])
            radii.append(float(q["radius_m"]))
            lengths.append(float(q["length_m"]))
            orn.append(list(p.getQuaternionFromEuler(_AXIS_TURN[q.get("axis", "z")])))
        else:
            raise ValueError(f"object {P['name']!r}: part shape {q['shape']!r} is not box or cylinder")
    com /= sum(float(q["mass_fraction"]) for q in parts)
    inertia = np.zeros(3)
    pos = [(np.asarray(c) - com).tolist() for c in pos]
    for q, c in zip(parts, pos):
        m = mass * float(q["mass_fraction"])
        if q["shape"] == "box":
            sx, sy, sz = (float(v) for v in q["size_m"])
            own = m / 12 * np.array([sy * sy + sz * sz, sx * sx + sz * sz, sx * sx + sy * sy])
        else:
            r, ln = float(q["radius_m"]), float(q["length_m"])
            across, along = m * (3 * r * r + ln * ln) / 12, m * r * r / 2
            k = "xyz".index(q.get("axis", "z"))
            own = np.full(3, across)
            own[k] = along
        d = np.asarray(c)
        inertia += own + m * (d @ d - d * d)  # parallel axes (the parts' products of inertia are left out)
    kw: dict[str, Any] = {"shapeTypes": types, "radii": radii, "halfExtents": halves, "lengths": lengths,
                          "physicsClientId": cl}
    col = p.createCollisionShapeArray(collisionFramePositions=pos, collisionFrameOrientations=orn, **kw)
    vis = p.createVisualShapeArray(visualFramePositions=pos, visualFrameOrientations=orn, **kw)
    b = p.createMultiBody(mass, col, vis, (0, 0, 1), physicsClientId=cl)
    p.changeDynamics(b, -1, localInertiaDiagonal=inertia.tolist(), physicsClientId=cl)
    return int(b), (float(com[0]), float(com[1]), float(com[2]))


def _build_two_sided(world: "World", obj: ObjectInstance) -> None:
    """Core + rigid side (-x) + compliant wall (+x) (+ slosh pendulum for liquids). See the module docstring."""
    P, cl = obj.params, world.client
    shape, dims, height = _outer_dims(P)
    half_w = float(P["radius_m"]) if shape != "box" else float(P["width_m"]) / 2
    q_max = 2 * float(P["max_indent_m"])  # both sides' travel
    m_wall = float(P.get("wall_mass_kg", 0.01))
    # core: the object's body minus the squeezable band (stands on the floor; fingers never reach it)
    c_half = max(half_w - q_max / 2 - 0.002, 0.003)
    # a box core, narrow along the squeeze axis but full height so it stands the object on the floor (and box–plane
    # contact is far cheaper than cylinder–plane); a sphere thus rests on a small flat instead of rolling away
    core = _shape(cl, "box", {"hx": c_half, "hy": dims.get("hy", half_w * 0.7), "hz": height / 2})
    vis = _shape(cl, shape, dims, collision=False)
    band = float(P.get("wall_height_m", height * 0.6))
    z_band = float(P.get("wall_center_m", height / 2)) - height / 2
    links: dict[str, list[Any]] = {k: [] for k in ("mass", "col", "pos", "parent", "type", "axis", "inertial")}

    def add(mass: float, col: int, pos: tuple[float, float, float], parent: int, jtype: int,
            axis: tuple[float, float, float], inertial: tuple[float, float, float] = (0, 0, 0)) -> None:
        for k, v in zip(links, (mass, col, pos, parent, jtype, axis, inertial)):
            links[k].append(v)

    def side_shape(sx: float) -> int:
        """The outer surface a finger touches on side ``sx``, in a frame at that surface."""
        wshape = P.get("wall_shape", shape)
        if shape == "box":
            return _shape(cl, "box", {"hx": 0.002, "hy": dims["hy"] * 0.9, "hz": band / 2}, (-sx * 0.002, 0, 0))
        if shape == "sphere":
            return _shape(cl, "sphere", {"radius": half_w / 2}, (-sx * half_w / 2, 0, 0))
        if wshape == "box":
            return _shape(cl, "box", {"hx": 0.002, "hy": half_w * 0.7, "hz": band / 2}, (-sx * 0.002, 0, 0))
        return _shape(cl, "cylinder", {"radius": half_w / 2, "height": band}, (-sx * half_w / 2, 0, 0))

    # sphere on sphere: always one contact point, depth = compression (a box grows a second manifold point and
    # doubles the spring); the stop outlasts the full travel, so the plunger never passes through it
    r_stop, d_pl, t_pl = q_max + 0.005, 0.004, 0.003
    add(m_wall, side_shape(1.0), (half_w, 0, z_band), 0, p.JOINT_PRISMATIC, (-1.0, 0, 0))  # WALL
    add(0.001, _shape(cl, "sphere", {"radius": t_pl / 2}), (-(d_pl + t_pl / 2), 0, 0), WALL + 1, p.JOINT_FIXED,
        (0, 0, 1))  # PLUNGER
    add(0.001, _shape(cl, "sphere", {"radius": r_stop}), (half_w - d_pl - t_pl - r_stop, 0, z_band), 0,
        p.JOINT_FIXED, (0, 0, 1))  # STOP
    add(m_wall, side_shape(-1.0), (-half_w, 0, z_band), 0, p.JOINT_FIXED, (0, 0, 1))  # RIGID_SIDE
    liquid_kg = float(P.get("liquid_density_kg_m3", 0.0)) * float(P.get("volume_m3", 0.0)) * float(
        P.get("fill_fraction", 0.0))
    m1, L, zeta = 0.0, 0.0, 0.0
    if liquid_kg > 0 and shape == "cylinder":
        fill_h = float(P.get("fill_fraction", 0.0)) * height * 0.9
        nu = float(P.get("liquid_viscosity_pa_s", 1e-3)) / float(P["liquid_density_kg_m3"])
        m1, L, zeta = slosh_mode(half_w * 0.95, fill_h, liquid_kg, nu)
        hinge_z = -height / 2 + 0.05 * height + fill_h
        add(1e-4, -1, (0, 0, hinge_z), 0, p.JOINT_REVOLUTE, (1, 0, 0))  # SLOSH_A
        add(m1, -1, (0, 0, 0), SLOSH_A + 1, p.JOINT_REVOLUTE, (0, 1, 0), (0, 0, -L))  # SLOSH_B, bob L below
    total = float(P.get("empty_mass_kg", P.get("mass_kg", 0.1))) + liquid_kg
    base_mass = max(total - sum(links["mass"]), 0.01)
    n = len(links["mass"])
    b = p.createMultiBody(base_mass, core, vis, (0, 0, 1), linkMasses=links["mass"],
                          linkCollisionShapeIndices=links["col"], linkVisualShapeIndices=[-1] * n,
                          linkPositions=links["pos"], linkOrientations=[(0, 0, 0, 1)] * n,
                          linkInertialFramePositions=links["inertial"],
                          linkInertialFrameOrientations=[(0, 0, 0, 1)] * n, linkParentIndices=links["parent"],
                          linkJointTypes=links["type"], linkJointAxis=links["axis"],
                          flags=p.URDF_USE_SELF_COLLISION, physicsClientId=cl)
    for j in range(n):  # free joints: the wall moves only under contact forces, the pendulum under gravity
        p.setJointMotorControl2(b, j, p.VELOCITY_CONTROL, force=0.0, physicsClientId=cl)
    # limits in their own call: pybullet drops joint limits passed together with damping arguments
    p.changeDynamics(b, WALL, jointLowerLimit=0.0, jointUpperLimit=q_max, physicsClientId=cl)
    for j in (-1, WALL, RIGID_SIDE):
        p.changeDynamics(b, j, lateralFriction=obj.material.friction, physicsClientId=cl)
    # pybullet's default filter mode ORs the group/mask tests, so a private group would still collide with every
    # default body (group 1, mask all); AND mode leaves default bodies unchanged and keeps plunger/stop internal
    p.setPhysicsEngineParameter(collisionFilterMode=0, physicsClientId=cl)
    for j in (PLUNGER, STOP):
        p.setCollisionFilterGroupMask(b, j, _INTERNAL_GROUP, _INTERNAL_GROUP, physicsClientId=cl)
        p.changeDynamics(b, j, lateralFriction=0.0, restitution=0.0, physicsClientId=cl)
    for i in range(-1, n):
        for j in range(i + 1, n):
            if (i, j) != (PLUNGER, STOP):
                p.setCollisionFilterPair(b, b, i, j, 0, physicsClientId=cl)
    if m1 > 0:
        for j, inertia in ((SLOSH_A, 1e-7), (SLOSH_B, 1e-6)):
            p.changeDynamics(b, j, localInertiaDiagonal=(inertia, inertia, inertia), physicsClientId=cl)
        omega = math.sqrt(G_M_S2 / L)
        obj._slosh_c = 2 * zeta * omega * m1 * L * L  # N·m·s: ζ of the Stokes layer on the pendulum's swing
        for j in (SLOSH_A, SLOSH_B):  # pybullet joint damping (tiny ζ, so its explicit update is stable)
            p.changeDynamics(b, j, jointDamping=obj._slosh_c, physicsClientId=cl)
    obj.params.update({"slosh_mass_kg": m1, "slosh_length_m": L, "slosh_damping_ratio": zeta,
                       "liquid_mass_kg": liquid_kg})
    obj.body, obj.bodies, obj._offsets, obj.compliant = b, [b], [(0.0, 0.0, 0.0)], True
    obj._damping = obj.damping_n_s_m()
    obj._q_eps = float(P.get("stiffness_eps_m", 2e-4))
    obj._hook = obj.pre_step
    world.on_pre_step(obj.pre_step)


def _build_bookshelf(world: "World", obj: ObjectInstance) -> None:
    """A shelf board with ``count`` books standing side by side on it, spines out along -y; ``body`` is the book at
    ``target`` (0 = leftmost). The shelf is static scenery."""
    P, cl = obj.params, world.client
    n, t, d, h = int(P["count"]), float(P["book_thickness_m"]), float(P["book_depth_m"]), float(P["book_height_m"])
    shelf_z = float(P["shelf_height_m"])
    board = _shape(cl, "box", {"hx": n * t / 2 + 0.05, "hy": d / 2 + 0.02, "hz": 0.01})
    shelf = p.createMultiBody(0.0, board, -1, (0, 0, 1), physicsClientId=cl)
    back = _shape(cl, "box", {"hx": n * t / 2 + 0.05, "hy": 0.01, "hz": h / 2 + 0.02})
    back_b = p.createMultiBody(0.0, back, -1, (0, 0, 1), physicsClientId=cl)
    bodies, offsets = [shelf, back_b], [(0.0, 0.0, shelf_z - 0.01), (0.0, d / 2 + 0.03, shelf_z + h / 2)]
    mat_shelf = MATERIALS.get(str(P.get("shelf_material", "wood")), obj.material)
    for sb in (shelf, back_b):
        p.changeDynamics(sb, -1, lateralFriction=mat_shelf.friction, physicsClientId=cl)
    col = _shape(cl, "box", {"hx": t / 2 * 0.995, "hy": d / 2, "hz": h / 2})
    vis = _shape(cl, "box", {"hx": t / 2 * 0.995, "hy": d / 2, "hz": h / 2}, collision=False)
    for i in range(n):
        b = p.createMultiBody(float(P["book_mass_kg"]), col, vis, (0, 0, 1), physicsClientId=cl)
        p.changeDynamics(b, -1, lateralFriction=obj.material.friction, physicsClientId=cl)
        bodies.append(b)
        offsets.append(((i - (n - 1) / 2) * t, 0.0, shelf_z + h / 2 + 1e-4))
    obj.bodies, obj._offsets = bodies, offsets
    obj.body = bodies[2 + int(P.get("target", 0))]


_BUILDERS = {"rigid": _build_rigid, "container": _build_two_sided, "compliant": _build_two_sided,
             "bookshelf": _build_bookshelf}


def build_object(world: "World", name: str, state: str | None = None, instance: int = 0,
                 position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> ObjectInstance:
    """Create one instance of object class ``name`` in ``state`` (default: its first state), standing with its
    base centre at ``position``. Register it with the world so contact models find its material."""
    state = state or object_states(name)[0]
    prm = instance_params(name, state, world.seed, instance)
    mat = MATERIALS[prm["material"]]
    obj = ObjectInstance(world=world, params=prm, material=mat)
    _BUILDERS[prm["kind"]](world, obj)
    for b in obj.bodies:
        world.register_body(b, obj)
    _, _, height = _outer_dims(prm) if prm["kind"] != "bookshelf" else ("box", {}, 0.0)
    obj._offsets = [(o[0], o[1], o[2] + (height / 2 + 1e-4 if prm["kind"] != "bookshelf" else 0.0))
                    for o in obj._offsets]
    obj.place(position, yaw_rad)
    return obj
