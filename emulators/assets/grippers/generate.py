"""Rebuild the gripper URDFs in this folder from the ``[build]`` table of each ``<name>.toml``.

Run ``python -m touchstack.emulators.assets.grippers.generate``; the URDFs are committed so the rig never runs this.
Frame conventions (shared with :mod:`touchstack.emulators.grippers`):

* gripper frame: origin at the palm centre, +z is the approach direction (fingers point along +z), x is the closing
  axis of parallel jaws (left finger at -x);
* every pad link's frame sits at the centre of its contact face: +x is the face normal pointing into the grasp,
  +z runs along the finger towards the tip, +y completes the right-handed frame. Taxel rows run along +z, columns
  along +y.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

HERE = Path(__file__).parent


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (m * (sy * sy + sz * sz) / 12, m * (sx * sx + sz * sz) / 12, m * (sx * sx + sy * sy) / 12)


def _f(v: float) -> str:
    return f"{v:.6g}"


def _xyz(v: tuple[float, float, float] | list[float]) -> str:
    return " ".join(_f(x) for x in v)


class _Urdf:
    def __init__(self, name: str, friction: float) -> None:
        self.parts = [f'<?xml version="1.0"?>\n<robot name="{name}">']
        self.friction = friction

    def link(self, name: str, mass: float, box: tuple[float, float, float] | None = None,
             at: tuple[float, float, float] = (0, 0, 0), cylinder: tuple[float, float] | None = None,
             rgba: str = "0.6 0.6 0.65 1") -> None:
        if box is not None:
            ixx, iyy, izz = _box_inertia(mass, *box)
            geom = f'<box size="{_xyz(box)}"/>'
        elif cylinder is not None:
            r, h = cylinder
            ixx = iyy = mass * (3 * r * r + h * h) / 12
            izz = mass * r * r / 2
            geom = f'<cylinder radius="{_f(r)}" length="{_f(h)}"/>'
        else:  # a massless-looking connector link: keep a small positive inertia for Featherstone
            ixx = iyy = izz = 1e-7
            geom = ""
        ixx, iyy, izz = (max(x, 1e-8) for x in (ixx, iyy, izz))
        body = [f'  <link name="{name}">',
                f'    <contact><lateral_friction value="{_f(self.friction)}"/>'
                f'<spinning_friction value="0.001"/></contact>',
                f'    <inertial><origin xyz="{_xyz(at)}"/><mass value="{_f(mass)}"/>'
                f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/></inertial>']
        if geom:
            body += [f'    <visual><origin xyz="{_xyz(at)}"/><geometry>{geom}</geometry>'
                     f'<material name="m_{name}"><color rgba="{rgba}"/></material></visual>',
                     f'    <collision><origin xyz="{_xyz(at)}"/><geometry>{geom}</geometry></collision>']
        body.append("  </link>")
        self.parts.append("\n".join(body))

    def joint(self, name: str, kind: str, parent: str, child: str, xyz: tuple[float, float, float],
              rpy: tuple[float, float, float] = (0, 0, 0), axis: tuple[float, float, float] = (1, 0, 0),
              lower: float = 0.0, upper: float = 0.0, effort: float = 0.0, velocity: float = 0.0,
              damping: float = 0.0) -> None:
        s = [f'  <joint name="{name}" type="{kind}">', f'    <parent link="{parent}"/><child link="{child}"/>',
             f'    <origin xyz="{_xyz(xyz)}" rpy="{_xyz(rpy)}"/>']
        if kind != "fixed":
            s += [f'    <axis xyz="{_xyz(axis)}"/>',
                  f'    <limit lower="{_f(lower)}" upper="{_f(upper)}" effort="{_f(effort)}" velocity="{_f(velocity)}"/>',
                  f'    <dynamics damping="{_f(damping)}" friction="0"/>']
        s.append("  </joint>")
        self.parts.append("\n".join(s))

    def text(self) -> str:
        return "\n".join(self.parts + ["</robot>", ""])


def _parallel_fingers(u: _Urdf, cfg: dict[str, Any], b: dict[str, Any]) -> None:
    palm_h = b["palm_m"][2]
    fin, pad = b["finger"], b["pad"]
    half = b["opening_m"] / 2
    for side, sx, yaw in (("l", -1.0, 0.0), ("r", 1.0, math.pi)):
        # the right finger's frame is the left's turned by pi about z: its local y is the gripper's -y, so an offset
        # across the finger (y_m) flips sign there to put both jaws' parts at the same gripper y (mirror in x only)
        fy = -sx * fin.get("y_m", 0.0) + 0.0  # (+ 0.0 writes 0, not -0, for fingers on the centre line)
        u.joint(f"jaw_{side}", "prismatic", "palm", f"finger_{side}", (sx * (half + pad["thickness_m"]), 0, 0),
                (0, 0, yaw), (1, 0, 0), 0.0, half, 2 * cfg["max_force_n"], 0.5, b.get("joint_damping", 0.0))
        box = (fin["thickness_m"], fin["width_m"], fin["length_m"])
        u.link(f"finger_{side}", fin["mass_kg"], box, (-fin["thickness_m"] / 2, fy, palm_h / 2 + fin["length_m"] / 2))
        pz = palm_h / 2 + fin["length_m"] - pad["from_tip_m"] - pad["length_m"] / 2
        u.joint(f"pad_{side}_mount", "fixed", f"finger_{side}", f"pad_{side}", (pad["thickness_m"], fy, pz))
        u.link(f"pad_{side}", pad["mass_kg"], (pad["thickness_m"], pad["width_m"], pad["length_m"]),
               (-pad["thickness_m"] / 2, 0, 0), rgba="0.9 0.5 0.1 1")
        if b["kind"] == "soft":
            sf, bp = b["soft_finger"], b["bubble_pad"]
            x0 = pad["thickness_m"] - sf["setback_m"] - bp["thickness_m"]
            u.joint(f"soft_{side}", "revolute", f"finger_{side}", f"softfinger_{side}", (x0, -sx * sf["y_m"], palm_h / 2),
                    (0, 0, 0), (0, 1, 0), 0.0, 1.2, 3.0, 6.0, sf.get("joint_damping", b.get("joint_damping", 0.0)))
            u.link(f"softfinger_{side}", sf["mass_kg"], (sf["thickness_m"], sf["width_m"], sf["length_m"]),
                   (-sf["thickness_m"] / 2, 0, sf["length_m"] / 2), rgba="0.3 0.7 0.9 1")
            bz = sf["length_m"] - bp["from_tip_m"] - bp["length_m"] / 2
            u.joint(f"bubbles_{side}_mount", "fixed", f"softfinger_{side}", f"bubbles_{side}",
                    (bp["thickness_m"], 0, bz))
            u.link(f"bubbles_{side}", bp["mass_kg"], (bp["thickness_m"], bp["width_m"], bp["length_m"]),
                   (-bp["thickness_m"] / 2, 0, 0), rgba="0.9 0.9 0.2 1")


def _hand3(u: _Urdf, cfg: dict[str, Any], b: dict[str, Any]) -> None:
    h, off = b["palm_height_m"], b["finger_offset_m"]
    pr, di, pad = b["proximal"], b["distal"], b["pad"]
    tau = cfg["max_force_n"] * (pr["length_m"] + di["length_m"])
    mounts = {1: ((off, off, h / 2), math.pi), 2: ((-off, off, h / 2), math.pi), 3: ((0.0, -off, h / 2), 0.0)}
    for k, (xyz, yaw) in mounts.items():
        if k == 3:
            u.joint(f"spread_{k}", "fixed", "palm", f"base_{k}", xyz, (0, 0, yaw))
        else:
            u.joint(f"spread_{k}", "revolute", "palm", f"base_{k}", xyz, (0, 0, yaw), (0, 0, 1), -math.pi / 2,
                    math.pi / 2, 2.0, 2.0, b.get("joint_damping", 0.0))
        u.link(f"base_{k}", 0.01)
        # positive angle bends the finger towards its local +y (into the grasp): rotation about -x
        u.joint(f"prox_{k}", "revolute", f"base_{k}", f"proximal_{k}", (0, 0, 0), (0, 0, 0), (-1, 0, 0), 0.0, 2.44,
                tau, 2.0, b.get("joint_damping", 0.0))
        u.link(f"proximal_{k}", pr["mass_kg"], (pr["width_m"], pr["thickness_m"], pr["length_m"]),
               (0, 0, pr["length_m"] / 2))
        u.joint(f"dist_{k}", "revolute", f"proximal_{k}", f"distal_{k}", (0, 0, pr["length_m"]), (0, 0, 0), (-1, 0, 0),
                0.0, 0.84, tau / 2, 2.0, b.get("joint_damping", 0.0))
        u.link(f"distal_{k}", di["mass_kg"], (di["width_m"], di["thickness_m"], di["length_m"]),
               (0, 0, di["length_m"] / 2))
        pz = di["length_m"] - pad["from_tip_m"] - pad["length_m"] / 2
        u.joint(f"pad_{k}_mount", "fixed", f"distal_{k}", f"pad_{k}", (0, di["thickness_m"] / 2 + pad["thickness_m"], pz),
                (0, 0, math.pi / 2))
        u.link(f"pad_{k}", pad["mass_kg"], (pad["thickness_m"], pad["width_m"], pad["length_m"]),
               (-pad["thickness_m"] / 2, 0, 0), rgba="0.9 0.5 0.1 1")


def build_urdf(name: str, cfg: dict[str, Any]) -> str:
    b = cfg["build"]
    u = _Urdf(name, b.get("friction", 1.0))
    if b["kind"] in ("parallel", "soft"):
        u.link("palm", b["palm_mass_kg"], tuple(b["palm_m"]))  # type: ignore[arg-type]
        _parallel_fingers(u, cfg, b)
    elif b["kind"] == "hand3":
        u.link("palm", b["palm_mass_kg"], cylinder=(b["palm_radius_m"], b["palm_height_m"]))
        _hand3(u, cfg, b)
    else:
        raise ValueError(f"{name}: unknown build kind {b['kind']!r} (parallel, soft, hand3)")
    return u.text()


def main() -> None:
    for toml_path in sorted(HERE.glob("*.toml")):
        cfg = tomllib.loads(toml_path.read_text())
        if "build" not in cfg:
            continue
        (HERE / cfg["urdf"]).write_text(build_urdf(toml_path.stem, cfg))
        print(f"wrote {cfg['urdf']}")


if __name__ == "__main__":
    main()
