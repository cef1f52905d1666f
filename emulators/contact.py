"""Contact points on a sensor pad → the physical quantity each taxel sees.

The pybullet contact points between a pad link and the objects it touches are grouped per touching body. Each group
becomes a pressure field on the pad's face (pad frame: +x the face normal into the grasp, u = +z along the finger,
v = +y across it):

* the *region* is the smallest rectangle around every manifold point of the body, loaded or not (a line for a
  cylinder lying on the pad, a rectangle for a face-on block, a point for a sphere): pybullet reports the region's
  ends or corners, and points it adds inside do not change it; the ends and corners it drops again while the
  surface is still within the elastomer's reach are remembered (:class:`ContactMemory`);
* the pressure over it is that of a rigid face pressed into an elastomer layer (Winkler: pressure = E/t ×
  indentation), the group's total normal force setting how deep it sinks, the points' gaps how it tilts (an end
  lifting off unloads smoothly). The rigid solver's split of the load among its points is indeterminate (it may put
  all of it on one end of a line) and is not used;
* that rectangle is blurred by a Gaussian whose variance adds the Hertz patch of the touching surface (the object
  tells us its patch half-width ``a`` for the force; variance a²/5 matches the second moment of a Hertz profile) and
  the spread of a point load through the pad's elastomer layer (σ ≈ thickness/2, Boussinesq through a thin layer);
* the field integrates to the group's total normal force; each taxel's force is the integral over its footprint
  (sampled on a sub-grid of the footprint shape), its pressure that force over its area. Force landing between
  taxels or off the pad is not sensed, as on a real pad.

Also here: a heat-flow model for thermal channels (:class:`ThermalSkin`) and slip vibration over textured surfaces
(:class:`SlipVibration`). Device emulators add their own signal chains (noise, saturation, drift, quantisation,
sample rate) on top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p
from scipy.special import erf

if TYPE_CHECKING:
    from .world import World

PAD_POISSON = 0.45
_SUBGRID = 4  # samples per taxel side
_EYE2 = np.eye(2)


@dataclass(frozen=True)
class Material:
    """Surface material of an object (``assets/objects/materials.toml``)."""

    name: str
    friction: float
    texture_period_m: float
    roughness: float
    conductivity_w_mk: float
    density_kg_m3: float
    heat_capacity_j_kgk: float
    youngs_modulus_pa: float
    poisson: float

    @property
    def effusivity(self) -> float:
        """Thermal effusivity sqrt(k·ρ·c) in W·s^½/(m²·K): how fast a surface draws heat from a touching finger."""
        return math.sqrt(self.conductivity_w_mk * self.density_kg_m3 * self.heat_capacity_j_kgk)


@dataclass
class PadGeometry:
    """Taxel layout of one pad, from the ``[pads.NAME]`` table of a gripper's sensor-geometry TOML.

    Taxel ``i = row * cols + col``; rows run along +u (palm → tip), columns along +v. ``centers_m`` are (u, v) in the
    pad frame, centred on the pad face."""

    name: str
    link: str
    rows: int
    cols: int
    pitch_m: tuple[float, float]
    taxel_m: tuple[float, float]
    shape: str
    elastomer_thickness_m: float
    elastomer_modulus_pa: float
    centers_m: np.ndarray = field(init=False)
    taxel_area_m2: np.ndarray = field(init=False)
    samples_m: np.ndarray = field(init=False)  # (n_samples, 2)
    sample_taxel: np.ndarray = field(init=False)  # (n_samples,) taxel index of each sample
    sample_area_m2: np.ndarray = field(init=False)

    @classmethod
    def from_table(cls, name: str, t: dict[str, Any]) -> "PadGeometry":
        try:
            return cls(name=name, link=t["link"], rows=int(t["rows"]), cols=int(t["cols"]),
                       pitch_m=(float(t["pitch_m"][0]), float(t["pitch_m"][1])),
                       taxel_m=(float(t["taxel_m"][0]), float(t["taxel_m"][1])), shape=t.get("shape", "rect"),
                       elastomer_thickness_m=float(t.get("elastomer_thickness_m", 0.002)),
                       elastomer_modulus_pa=float(t.get("elastomer_modulus_pa", 1e6)))
        except KeyError as e:
            raise ValueError(f"pad {name!r}: sensor-geometry table lacks {e.args[0]!r} "
                             "(needs link, rows, cols, pitch_m, taxel_m)") from None

    def __post_init__(self) -> None:
        if self.shape not in ("rect", "hex", "circle"):
            raise ValueError(f"pad {self.name!r}: shape {self.shape!r} is not rect, hex or circle")
        r, c = np.meshgrid(np.arange(self.rows), np.arange(self.cols), indexing="ij")
        u = (r.ravel() - (self.rows - 1) / 2) * self.pitch_m[0]
        v = (c.ravel() - (self.cols - 1) / 2) * self.pitch_m[1]
        self.centers_m = np.stack([u, v], axis=1)
        n = 3 * _SUBGRID if self.shape != "rect" else _SUBGRID
        g = (np.arange(n) + 0.5) / n - 0.5  # unit cell sample positions in (-0.5, 0.5)
        gu, gv = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
        if self.shape == "rect":
            keep = np.ones_like(gu, dtype=bool)
            area = self.taxel_m[0] * self.taxel_m[1]
        elif self.shape == "circle":
            keep = gu ** 2 + gv ** 2 <= 0.25
            area = math.pi * self.taxel_m[0] * self.taxel_m[1] / 4
        else:  # hexagon, vertices along u: |v| ≤ √3/2·R and the two slanted edges
            R = 0.5
            keep = (np.abs(gv) <= math.sqrt(3) / 2 * R) & (np.abs(gv) * 0.5 + np.abs(gu) * math.sqrt(3) / 2
                                                           <= math.sqrt(3) / 2 * R)
            area = 3 * math.sqrt(3) / 8 * self.taxel_m[0] * self.taxel_m[1]  # (3√3/2)·(d/2)²
        local = np.stack([gu[keep] * self.taxel_m[0], gv[keep] * self.taxel_m[1]], axis=1)
        n_t, n_s = len(self.centers_m), len(local)
        self.samples_m = (self.centers_m[:, None, :] + local[None, :, :]).reshape(-1, 2)
        self.sample_taxel = np.repeat(np.arange(n_t), n_s)
        self.sample_area_m2 = np.full(n_t * n_s, area / n_s)
        self.taxel_area_m2 = np.full(n_t, area)

    @property
    def n_taxels(self) -> int:
        return self.rows * self.cols


@dataclass
class Contact:
    """One pybullet contact point on a pad, in SI units.

    ``normal`` points from the object into the pad (world frame); ``friction_n`` is the tangential force vector the
    object exerts on the pad (world); ``slip_velocity_m_s`` the object surface's velocity relative to the pad surface
    at the contact, tangential part (world)."""

    position_m: np.ndarray
    pad_uv_m: np.ndarray
    normal: np.ndarray
    normal_force_n: float
    friction_n: np.ndarray
    slip_velocity_m_s: np.ndarray
    body: int
    link: int
    material: Material | None
    obj: Any  # the scene object (``objects.ObjectInstance``) or None for scenery
    gap_m: float = 0.0  # pybullet's contact distance: negative inside the pad, positive a point just off it
    surface_m: np.ndarray | None = None  # the touching point on the object's surface (world)

    @property
    def slip_speed_m_s(self) -> float:
        return float(np.linalg.norm(self.slip_velocity_m_s))


def _kinematics(client: int, body: int, link: int) -> tuple[Any, Any, Any]:
    """(centre of mass, linear velocity, angular velocity) of a base (link -1) or link, world frame, as pybullet's
    float tuples."""
    if link < 0:
        lin, ang = p.getBaseVelocity(body, physicsClientId=client)
        com = p.getBasePositionAndOrientation(body, physicsClientId=client)[0]
    else:
        s = p.getLinkState(body, link, computeLinkVelocity=1, physicsClientId=client)
        com, lin, ang = s[0], s[6], s[7]
    return com, lin, ang


def _cross(w: np.ndarray, r: np.ndarray) -> np.ndarray:
    """w × r for a 3-vector w and rows r (np.cross costs ~20 µs on arrays this small)."""
    out = np.empty_like(r)
    out[:, 0] = w[1] * r[:, 2] - w[2] * r[:, 1]
    out[:, 1] = w[2] * r[:, 0] - w[0] * r[:, 2]
    out[:, 2] = w[0] * r[:, 1] - w[1] * r[:, 0]
    return out


def pad_normal_force_n(world: "World", body: int, link: int) -> float:
    """Total normal force on a pad link after the last step (no geometry: the cheap path for recording)."""
    return float(sum(cp[9] for cp in p.getContactPoints(bodyA=body, linkIndexA=link, physicsClientId=world.client)))


def _vel_at(kin: tuple[Any, Any, Any], pt: tuple[float, float, float]) -> tuple[float, float, float]:
    """Velocity of the point ``pt`` of a body with (centre of mass, linear, angular) velocity ``kin``."""
    (cx, cy, cz), (vx, vy, vz), (wx, wy, wz) = kin
    rx, ry, rz = pt[0] - cx, pt[1] - cy, pt[2] - cz
    return vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx


def _pad_coords(r: Any, o: Any, pt: Any) -> tuple[float, float, float]:
    """(x, u, v) of the world point ``pt`` in a pad frame with origin ``o`` and row-major rotation ``r`` (its axes
    are the columns): x along the face normal, u along the finger (pad z), v across it (pad y)."""
    dx, dy, dz = pt[0] - o[0], pt[1] - o[1], pt[2] - o[2]
    return (r[0] * dx + r[3] * dy + r[6] * dz, r[2] * dx + r[5] * dy + r[8] * dz, r[1] * dx + r[4] * dy + r[7] * dz)


def pad_contacts(world: "World", body: int, link: int) -> list[Contact]:
    """All contact points of the pad link ``(body, link)`` after the last physics step.

    Plain-float arithmetic per point: with the few points a pad has, numpy's per-call overhead would dominate."""
    cl = world.client
    pts = p.getContactPoints(bodyA=body, linkIndexA=link, physicsClientId=cl)
    loaded = {(cp[2], cp[4]) for cp in pts if cp[9] > 0.0}
    # A rigid solver's split of a body's load among its manifold points is indeterminate: it may put all of it on
    # one end of a line contact and none on the other, and a tilt of a few mrad lifts an end off. An elastomer pad
    # carries the load wherever the body presses into it (pressure_field). So every manifold point of a loaded body
    # stays, with its gap (the solver's force, maybe 0, is kept but not used for the shape); unloaded bodies go.
    pts = [cp for cp in pts if (cp[2], cp[4]) in loaded]
    if not pts:
        return []
    s = p.getLinkState(body, link, computeLinkVelocity=1, physicsClientId=cl)
    r = p.getMatrixFromQuaternion(s[5])  # row-major 3x3; pad axes are its columns
    pad_kin = (s[0], s[6], s[7])
    kins: dict[tuple[int, int], tuple[Any, Any, Any]] = {}
    out: list[Contact] = []
    for cp in pts:
        other, olink = int(cp[2]), int(cp[4])
        pa, pb, n = cp[5], cp[6], cp[7]  # n: on B (the object), pointing B → A: into the pad
        _, u, v = _pad_coords(r, s[4], pa)
        l1, d1, l2, d2 = cp[10], cp[11], cp[12], cp[13]
        fric = (-(l1 * d1[0] + l2 * d2[0]), -(l1 * d1[1] + l2 * d2[1]), -(l1 * d1[2] + l2 * d2[2]))
        key = (other, olink)
        if key not in kins:
            kins[key] = _kinematics(cl, other, olink)
        vo, vp = _vel_at(kins[key], pb), _vel_at(pad_kin, pa)
        rel = (vo[0] - vp[0], vo[1] - vp[1], vo[2] - vp[2])
        dn = rel[0] * n[0] + rel[1] * n[1] + rel[2] * n[2]
        slip = (rel[0] - dn * n[0], rel[1] - dn * n[1], rel[2] - dn * n[2])
        info = world.body_info(other)
        out.append(Contact(np.array(pa), np.array((u, v)), np.array(n), float(cp[9]), np.array(fric),
                           np.array(slip), other, olink, getattr(info, "material", None), info, float(cp[8]),
                           np.array(pb)))
    return out


def _com_pose(client: int, body: int, link: int) -> tuple[Any, Any]:
    if link < 0:
        return p.getBasePositionAndOrientation(body, physicsClientId=client)
    s = p.getLinkState(body, link, physicsClientId=client)
    return s[0], s[1]


@dataclass
class ContactMemory:
    """The surface points a body has touched a pad at, kept while they still lie within the pad's reach.

    pybullet's persistent manifold is a sparse, history-dependent sample of a contact: on a cylinder lying across a
    pad it holds the line's two ends, then drops one when the line tilts by a few mrad (a 0.2 mm gap over 12 mm),
    and the region :func:`pressure_field` spreads the load over collapses from a line to a point (the taxels under
    the line lose half their reading in one step; the same happens to a face-on block's corners). The elastomer,
    millimetres deep under the load, still touches there. So each manifold point is remembered as a point of the
    object's surface (in the touching link's frame) and moves with it; it stays part of the contact, unloaded (force
    0, its gap measured from the object's current pose), while it is on the pad's face and closer to it than the
    elastomer is thick. The Winkler tilt in :func:`pressure_field` then decides how much load it carries (an end
    lifting off still unloads smoothly). A body that no longer loads the pad is forgotten."""

    reach_m: float  # a surface point further from the face than this cannot touch the elastomer
    face_half_m: tuple[float, float]  # half extents of the pad face along u and v
    merge_m: float = 5e-4  # a manifold point this close to a remembered one replaces it
    max_points: int = 8  # per body: the oldest go first
    _points: dict[tuple[int, int], list[tuple[float, float, float]]] = field(default_factory=dict, repr=False)

    def update(self, world: "World", body: int, link: int, live: list[Contact]) -> list[Contact]:
        """``live`` (this step's :func:`pad_contacts` of the pad link) plus the remembered points still in reach."""
        cl = world.client
        bodies = {(c.body, c.link) for c in live}
        for key in [k for k in self._points if k not in bodies]:
            del self._points[key]
        if not live:
            return live
        s = p.getLinkState(body, link, physicsClientId=cl)
        r = p.getMatrixFromQuaternion(s[5])
        normal = np.array((r[0], r[3], r[6]))  # the pad's x axis, world
        face_x = sum(_pad_coords(r, s[4], c.position_m)[0] for c in live) / len(live)  # live points lie on the face
        zero = np.zeros(3)
        out = list(live)
        for key in bodies:
            cs = [c for c in live if (c.body, c.link) == key]
            pos, orn = _com_pose(cl, key[0], key[1])
            inv_pos, inv_orn = p.invertTransform(pos, orn)
            kept: list[tuple[float, float, float]] = []
            taken = [(float(c.pad_uv_m[0]), float(c.pad_uv_m[1])) for c in cs]
            for local in reversed(self._points.get(key, [])):  # newest first: it wins a merge
                w = p.multiplyTransforms(pos, orn, local, (0, 0, 0, 1))[0]
                x, u, v = _pad_coords(r, s[4], w)
                gap = x - face_x
                # on the face (within merge_m: pybullet puts a line's end on the face's edge, give or take)
                if gap > self.reach_m or abs(u) > self.face_half_m[0] + self.merge_m or \
                        abs(v) > self.face_half_m[1] + self.merge_m:
                    continue
                if any(math.hypot(u - uv[0], v - uv[1]) < self.merge_m for uv in taken):
                    continue  # pybullet reports this point itself, or another remembered one is here
                taken.append((u, v))
                kept.append(local)
                out.append(Contact(np.array(w) - gap * normal, np.array((u, v)),
                                   cs[0].normal, 0.0, zero, zero, key[0], key[1], cs[0].material, cs[0].obj,
                                   float(gap), np.array(w)))
            new = [tuple(p.multiplyTransforms(inv_pos, inv_orn, tuple(c.surface_m), (0, 0, 0, 1))[0])
                   for c in cs if c.surface_m is not None]
            self._points[key] = (kept[::-1] + new)[-self.max_points:]  # type: ignore[misc]
        return out


_SQRT2, _SQRT_2PI = math.sqrt(2), math.sqrt(2 * math.pi)


def _bounding_rect(pts: list[list[float]]) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """(centre, side direction e, half-widths along e and along e turned +90°) of the smallest-area rectangle
    around the points.

    Its sides lie along some pair of points' direction (a hull edge), so a few points need few candidates. Points
    pybullet adds inside the region (a third point on a line, a fifth on a face) do not change it. Plain floats: a
    pad has a handful of points, where numpy's per-call overhead was most of the cost."""
    n = len(pts)
    best = math.inf
    rect = None
    for i in range(n):
        xi, yi = pts[i]
        for j in range(i + 1, n):
            dx, dy = pts[j][0] - xi, pts[j][1] - yi
            length = math.hypot(dx, dy)
            if not length > 1e-9:
                continue
            ex, ey = dx / length, dy / length  # a candidate side direction
            a = [x * ex + y * ey for x, y in pts]  # coordinates along it ...
            b = [y * ex - x * ey for x, y in pts]  # ... and across it
            a_hi, a_lo, b_hi, b_lo = max(a), min(a), max(b), min(b)
            wa, wb = a_hi - a_lo, b_hi - b_lo
            score = wa * wb + 1e-12 * (wa + wb)  # ties (a line: zero area): the tightest
            if score < best:
                best, rect = score, (ex, ey, (a_hi + a_lo) / 2, (b_hi + b_lo) / 2, wa / 2, wb / 2)
    if rect is None:  # the points coincide
        return (sum(x for x, _ in pts) / n, sum(y for _, y in pts) / n), (1.0, 0.0), (0.0, 0.0)
    ex, ey, ma, mb, ha, hb = rect
    return (ex * ma - ey * mb, ey * ma + ex * mb), (ex, ey), (ha, hb)


def _gap_slopes(x: list[tuple[float, float]], gaps: list[float], ext: list[int]) -> list[float]:
    """Least-squares slopes of the gaps over the region's extended axes ``ext`` (a plane through the points), in
    plain floats (np.linalg.lstsq costs ~45 µs on the few points a pad has)."""
    slope = [0.0, 0.0]
    n = len(gaps)
    mg = sum(gaps) / n
    m = [sum(p[k] for p in x) / n for k in range(2)]
    sxx = [[sum((p[i] - m[i]) * (p[j] - m[j]) for p in x) for j in range(2)] for i in range(2)]
    sxg = [sum((p[i] - m[i]) * (g - mg) for p, g in zip(x, gaps)) for i in range(2)]
    if len(ext) == 1:
        k = ext[0]
        slope[k] = sxg[k] / sxx[k][k] if sxx[k][k] > 0 else 0.0
    elif len(ext) == 2:
        det = sxx[0][0] * sxx[1][1] - sxx[0][1] * sxx[1][0]
        if abs(det) > 1e-30:
            slope[0] = (sxg[0] * sxx[1][1] - sxg[1] * sxx[0][1]) / det
            slope[1] = (sxg[1] * sxx[0][0] - sxg[0] * sxx[1][0]) / det
    return slope


def _winkler_1d(h: float, slope: float, load_m2: float) -> tuple[float, float, float, float]:
    """Pressure profile ∝ (D − slope·x)₊ on [−h, h] (a rigid face tilted by ``slope`` pressed into an elastomer
    layer, each point's pressure ∝ its indentation; ``load_m2`` = ∫ indentation dx, m²). Returns (α, β, lo, hi):
    the profile is α + β·x on [lo, hi], normalised to integrate to 1."""
    s_ = abs(slope)
    if s_ * h * 2 * h < load_m2:  # indented everywhere: a trapezoid over the whole span
        d = load_m2 / (2 * h)
        lo, hi = -h, h
    else:  # the high end lifts off: a triangle from the deep end
        d = math.sqrt(2 * s_ * load_m2) - s_ * h
        lo, hi = -h, min(h, d / s_)
    area = d * (hi - lo) - s_ * (hi * hi - lo * lo) / 2
    alpha, beta = d / area, -s_ / area
    if slope < 0:  # mirrored: deep at +h
        alpha, beta, lo, hi = alpha, -beta, -hi, -lo
    return alpha, beta, lo, hi


def _winkler_blurred(x: np.ndarray, lohi: np.ndarray, alpha: Any, beta: Any, s: float) -> np.ndarray:
    """The profile α + β·x on [lo, hi] = ``lohi`` blurred by a Gaussian of σ = ``s``, at ``x``: (n,) with scalar
    α, β and (2,) ``lohi``, or (n, 2) with (2,) α, β and (2, 2) ``lohi`` (both axes in one pass: half the numpy
    calls, the same arithmetic per element)."""
    z = (x - lohi[:, None]) / s  # (2, ...): both ends in one array
    e = erf(z / _SQRT2)
    i0 = 0.5 * (e[0] - e[1])
    g = np.exp(z * z * -0.5)
    i1 = x * i0 + s * (g[0] - g[1]) / _SQRT_2PI
    out: np.ndarray = alpha * i0 + beta * i1
    return out


def pressure_field(geom: PadGeometry, contacts: list[Contact]) -> np.ndarray:
    """Pressure (Pa) at every sample point of ``geom`` (see the module docstring for the model)."""
    field_pa = np.zeros(len(geom.samples_m))
    groups: dict[tuple[int, int], list[Contact]] = {}
    for c in contacts:
        groups.setdefault((c.body, c.link), []).append(c)
    t_el, e_el = geom.elastomer_thickness_m, geom.elastomer_modulus_pa
    h2 = (t_el / 2) ** 2
    for (_, link), cs in groups.items():
        total = float(sum(c.normal_force_n for c in cs))
        if total <= 0.0:
            continue
        a_m = 0.0
        obj = cs[0].obj
        if obj is not None and hasattr(obj, "patch_half_width_m"):
            a_m = float(obj.patch_half_width_m(link, total, e_el, PAD_POISSON))
        var_blur = h2 + a_m * a_m / 5
        s = math.sqrt(var_blur)
        pts: list[list[float]] = [c.pad_uv_m.tolist() for c in cs]
        if len(cs) > 1:
            (cu, cv), (ex, ey), half = _bounding_rect(pts)
            # sample offsets in the region's axes (e, e turned +90°)
            d = (geom.samples_m - (cu, cv)) @ np.array(((ex, -ey), (ey, ex)))
        else:
            (cu, cv), (ex, ey), half = pts[0], (1.0, 0.0), (0.0, 0.0)
            d = geom.samples_m - (cu, cv)
        # the body's surface gap over the region, a plane through the manifold points' gaps (least squares)
        ext = [k for k in range(2) if half[k] >= 1e-6]
        slope = [0.0, 0.0]
        if ext:
            x = [((u - cu) * ex + (v - cv) * ey, (v - cv) * ex - (u - cu) * ey) for u, v in pts]
            slope = _gap_slopes(x, [c.gap_m for c in cs], ext)
        # the region's size with the patch the elastomer spreads it to
        width = [2 * half[k] + 2 * max(a_m, t_el / 2) for k in range(2)]
        # Winkler layer along an extended axis: pressure = E/t × indentation; the total load sets how deep the face
        # sinks in (load_m2 = F·t/(E·width across)), the gaps' slope tilts it. A face sunk millimetres deep barely
        # notices the solver's 0.1 mm tilts, and lifts off an end smoothly instead of the manifold dropping it.
        # Along an axis without extent: the Gaussian blur alone.
        prof = [_winkler_1d(half[k], slope[k], total * t_el / (e_el * width[1 - k])) for k in ext]
        if len(ext) == 2:  # a face: both axes in one pass
            pa = np.array(prof).T  # rows α, β, lo, hi; columns the axes
            f = _winkler_blurred(d, pa[2:], pa[0], pa[1], s)
            dens = f[:, 0] * f[:, 1]
        else:
            gauss = [k for k in range(2) if k not in ext]
            xg = d[:, gauss[0]] if len(gauss) == 1 else d
            g = np.exp(xg * xg / (-2 * var_blur)) / math.sqrt(2 * math.pi * var_blur)
            if ext:  # a line: the profile along it, the blur across
                k = ext[0]
                al, be, lo, hi = prof[0]
                fk = _winkler_blurred(d[:, k], np.array((lo, hi)), al, be, s)
                dens = fk * g
            else:  # a point
                dens = g[:, 0] * g[:, 1]
        field_pa += total * np.maximum(dens, 0.0)  # = np.clip(dens, 0, None), a quarter of its call cost
    return field_pa


def taxel_forces_n(geom: PadGeometry, contacts: list[Contact]) -> np.ndarray:
    """Normal force (N) on each taxel, shape ``(rows*cols,)``."""
    if not contacts:
        return np.zeros(geom.n_taxels)
    pf = pressure_field(geom, contacts)
    return np.bincount(geom.sample_taxel, weights=pf * geom.sample_area_m2, minlength=geom.n_taxels)


def taxel_pressures_pa(geom: PadGeometry, contacts: list[Contact]) -> np.ndarray:
    """Mean pressure (Pa) over each taxel's footprint."""
    return taxel_forces_n(geom, contacts) / geom.taxel_area_m2


def contact_area_m2(geom: PadGeometry, contacts: list[Contact], threshold_pa: float = 200.0) -> float:
    """Area of the pad face (sampled region) pressed above ``threshold_pa``."""
    if not contacts:
        return 0.0
    pf = pressure_field(geom, contacts)
    return float(geom.sample_area_m2[pf > threshold_pa].sum())


class ThermalSkin:
    """Heat flow between a heated fingertip skin and a touched surface (for BioTac-like thermal channels).

    The skin is one thermal node (capacity ``skin_heat_capacity_j_k``) fed by a heated core through
    ``core_conductance_w_k`` and cooled by convection. On contact it loses heat into the object as two semi-infinite
    bodies do: the interface settles at the effusivity-weighted mean of both temperatures, and the flux into the object
    is e_obj·(T_interface − T_obj)/sqrt(π·t) over the contact area, t the time since the touch began. So a metal
    (high effusivity) cools the skin faster than wood or foam at the same temperature — what thermal sensors use
    to tell materials apart."""

    SKIN_EFFUSIVITY = 1500.0  # silicone elastomer over a water-like fluid core, W s^½ / (m² K)

    def __init__(self, *, ambient_c: float = 22.0, core_c: float = 31.0, core_conductance_w_k: float = 0.04,
                 skin_heat_capacity_j_k: float = 0.6, convection_w_k: float = 0.005) -> None:
        self.ambient_c = ambient_c
        self.core_c = core_c
        self.g_core = core_conductance_w_k
        self.c_skin = skin_heat_capacity_j_k
        self.g_conv = convection_w_k
        # start at the no-contact steady state
        self.skin_c = (self.g_core * core_c + self.g_conv * ambient_c) / (self.g_core + self.g_conv)
        self._touch_s = 0.0
        self.heat_flow_w = 0.0

    def step(self, dt_s: float, contact_area_m2: float, material: Material | None,
             object_c: float | None = None) -> float:
        """Advance ``dt_s``; returns the skin temperature (°C). ``heat_flow_w`` holds the flow into the object.
        ``object_c``: the touched surface's temperature (``ObjectInstance.temperature_c``), default ambient."""
        t_obj = self.ambient_c if object_c is None else object_c
        q = 0.0
        if contact_area_m2 > 0 and material is not None:
            self._touch_s += dt_s
            e_o, e_s = material.effusivity, self.SKIN_EFFUSIVITY
            t_i = (e_s * self.skin_c + e_o * t_obj) / (e_s + e_o)
            q = e_o * (t_i - t_obj) / math.sqrt(math.pi * max(self._touch_s, dt_s)) * contact_area_m2
        else:
            self._touch_s = 0.0
        dT = (self.g_core * (self.core_c - self.skin_c) - self.g_conv * (self.skin_c - self.ambient_c) - q)
        self.skin_c += dt_s * dT / self.c_skin
        self.heat_flow_w = q
        return self.skin_c


class SlipVibration:
    """Vibration (N, a force fluctuation normal to the pad) from sliding over a textured surface.

    A texture of spatial period λ swept at slip speed v excites f = v/λ (the phase integrates v/λ, so speed changes
    stay continuous); the amplitude scales with the normal force and the surface's roughness and saturates with slip
    speed (stick-slip at low speed sheds little energy). A broadband part (seeded noise, same scaling) stands for
    the texture's irregular features. Frequencies above the caller's Nyquist rate alias, as in a sampled sensor."""

    def __init__(self, rng: np.random.Generator, *, v_ref_m_s: float = 0.01, broadband: float = 0.3) -> None:
        self.rng = rng
        self.v_ref = v_ref_m_s
        self.broadband = broadband
        self.phase = 0.0

    def step(self, dt_s: float, contacts: list[Contact]) -> float:
        if not contacts:
            return 0.0
        fn = sum(c.normal_force_n for c in contacts)
        v = max(c.slip_speed_m_s for c in contacts)
        mat = next((c.material for c in contacts if c.material is not None), None)
        if mat is None or v <= 0.0:
            return 0.0
        self.phase = (self.phase + 2 * math.pi * v / mat.texture_period_m * dt_s) % (2 * math.pi)
        gain = mat.roughness * fn * (1.0 - math.exp(-v / self.v_ref))
        return gain * (math.sin(self.phase) + self.broadband * float(self.rng.standard_normal()))
