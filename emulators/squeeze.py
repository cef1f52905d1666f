"""``touchstack emulate squeeze`` and ``touchstack emulate objects``: how an emulated object feels, in-process.

``squeeze`` closes the parallel gripper on one object under a simple force-limited close (the jaw motor drives the
opening shut at ``close_speed_m_s`` with at most ``force_n`` per finger, as seed 000's velocity controller does with
a force cap) and records the opening and the grip force every physics step. From those it extracts seed 000's
points in time: first contact (both pads above ``contact_threshold_n``, eq. 1) and steady state (the opening rate
stays below ``rest_speed_m_s`` for ``rest_hold_s``, eq. 2 debounced so a bounce at impact is not taken for rest).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pybullet as pb

from .objects import describe_objects, object_states
from .scene import build_scene
from .world import CONE_FRICTION, SOLVER_ITERATIONS, World


@dataclass
class SqueezeResult:
    object: str
    state: str
    instance: int
    seed: int
    gripper: str
    force_target_n: float
    t_s: list[float]
    distance_m: list[float]
    force_n: list[float]
    first_contact_s: float
    steady_s: float
    first_distance_m: float
    steady_distance_m: float
    steady_force_n: float
    physics_hz: float
    real_time_factor: float

    @property
    def compression_time_s(self) -> float:
        """Δt of seed 000 (from first contact to rest); NaN if either point was not reached."""
        return self.steady_s - self.first_contact_s

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["compression_time_s"] = self.compression_time_s
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def squeeze(object_name: str, state: str | None = None, force_n: float = 20.0, *, seed: int = 0, instance: int = 0,
            gripper: str = "pr2", duration_s: float = 10.0, close_speed_m_s: float = 0.02,
            physics_hz: float = 1000.0, contact_threshold_n: float = 0.5, rest_speed_m_s: float = 0.001,
            rest_hold_s: float = 0.1, sensors: int = 0, sensor_every: int = 1,
            solver_iterations: int = SOLVER_ITERATIONS, cone_friction: bool = CONE_FRICTION,
            solver_residual_threshold: float | None = None) -> SqueezeResult:
    """Run one squeeze trial on a fresh world. ``sensors`` attaches that many taxel readers (a pad's per-taxel
    force computed every ``sensor_every`` steps, as a device emulator sampling at that rate would) — for the
    benchmark."""
    state = state or object_states(object_name)[0]
    world = World(physics_hz=physics_hz, seed=seed, solver_iterations=solver_iterations, cone_friction=cone_friction,
                  solver_residual_threshold=solver_residual_threshold)
    try:
        scene = build_scene(world, {"gripper": gripper, "objects": [{"name": object_name, "state": state,
                                                                      "instance": instance}]})
        g = scene.gripper
        assert g is not None
        if "jaw" not in g.actuators or not g.pads:
            raise ValueError(f"gripper {gripper!r} has no sensed parallel jaw; squeeze with pr2, teensy or "
                             "biotac_gripper")
        max_f = g.max_force_n
        if not 0 < force_n <= max_f:
            raise ValueError(f"--force {force_n} N is outside (0, {max_f}] N, the {gripper} gripper's limit")
        pads = list(g.pads.values())
        readers = [pads[i % len(pads)] for i in range(sensors)]
        n = int(round(duration_s * physics_hz))
        jaw_q = np.empty((n, len(g.jaw.joints)))  # the jaw's joint positions; the opening is computed after the loop
        force = np.empty(n)
        both = np.empty(n, dtype=bool)
        jaw, body, cl = g.jaw, g.body, world.client
        jaw_body, jaw_idx = jaw.joints[0].body, [j.index for j in jaw.joints]
        links = [pad.link_index for pad in pads]
        jaw.set_velocity(-close_speed_m_s, force_n)
        wall0 = time.perf_counter()
        for i in range(n):
            world.step()
            if readers and i % sensor_every == 0:
                for r in readers:
                    r._cache_step = -1  # each reader computes its own contacts, as separate devices would
                    r.taxel_forces_n()
            # every pad's normal force from one contact query of the gripper (the sum PadModel.normal_force_n
            # takes per pad, in the same order): one pybullet call per step instead of one per pad
            per_link = dict.fromkeys(links, 0.0)
            for cp in pb.getContactPoints(bodyA=body, physicsClientId=cl):
                if cp[3] in per_link:
                    per_link[cp[3]] += cp[9]
            fl = list(per_link.values())
            jaw_q[i] = [st[0] for st in pb.getJointStates(jaw_body, jaw_idx, physicsClientId=cl)]
            force[i] = sum(fl) / len(fl)
            both[i] = min(fl) > contact_threshold_n
        wall = time.perf_counter() - wall0
        # time and opening as World.time_s and Actuator.position give them, for every step at once
        t = np.arange(1, n + 1) * world.dt_s
        dist = ((jaw_q - jaw.offsets) * jaw.ratios).sum(axis=1) / float((jaw.ratios ** 2).sum())
    finally:
        world.close()
    first_i = int(np.argmax(both)) if both.any() else -1
    steady_i = -1
    if first_i >= 0:
        rate = np.gradient(dist, t)
        hold = max(1, int(round(rest_hold_s * physics_hz)))
        slow = np.abs(rate) < rest_speed_m_s
        run = 0
        for i in range(first_i + 1, n):
            run = run + 1 if slow[i] else 0
            if run >= hold:
                steady_i = i - hold + 1
                break
    nan = float("nan")
    return SqueezeResult(
        object=object_name, state=state, instance=instance, seed=seed, gripper=gripper, force_target_n=force_n,
        t_s=[round(float(x), 6) for x in t], distance_m=[float(x) for x in dist], force_n=[float(x) for x in force],
        first_contact_s=float(t[first_i]) if first_i >= 0 else nan,
        steady_s=float(t[steady_i]) if steady_i >= 0 else nan,
        first_distance_m=float(dist[first_i]) if first_i >= 0 else nan,
        steady_distance_m=float(dist[steady_i]) if steady_i >= 0 else nan,
        steady_force_n=float(force[steady_i]) if steady_i >= 0 else nan,
        physics_hz=physics_hz, real_time_factor=duration_s / wall if wall > 0 else nan)


def plot(result: SqueezeResult, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    a1.plot(result.t_s, np.asarray(result.distance_m) * 1000)
    a1.set_ylabel("finger distance (mm)")
    a2.plot(result.t_s, result.force_n, color="C1")
    a2.set_ylabel("grip force (N)")
    a2.set_xlabel("time (s)")
    for ax in (a1, a2):
        for x, lab in ((result.first_contact_s, "first contact"), (result.steady_s, "steady")):
            if math.isfinite(x):
                ax.axvline(x, ls="--", color="gray", lw=0.8)
    a1.set_title(f"{result.object} ({result.state}), {result.force_target_n:g} N, seed {result.seed}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- CLI -----------------------------------------------------------------------------------------------------------

def register_squeeze(sub: Any) -> None:
    p = sub.add_parser("squeeze", help="squeeze one object with the parallel gripper and report how it feels",
                       description="Close the parallel gripper on one emulated object under a force-limited close "
                                   "and report finger distance and force over time (in-process, no devices).")
    p.add_argument("--object", required=True, help="object name (touchstack emulate objects)")
    p.add_argument("--state", default=None, help="object state (default: its first)")
    p.add_argument("--force", type=float, default=20.0, help="force limit per finger in N (default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--instance", type=int, default=0, help="which instance of the object class (default 0)")
    p.add_argument("--gripper", default="pr2", help="parallel gripper (default pr2)")
    p.add_argument("--duration", type=float, default=10.0, help="trial length in simulated s (default 10)")
    p.add_argument("--speed", type=float, default=0.02, help="closing speed of the opening in m/s (default 0.02)")
    p.add_argument("--solver-iterations", type=int, default=SOLVER_ITERATIONS,
                   help=f"pybullet solver iterations per step (default {SOLVER_ITERATIONS}, the rigs'; fewer run "
                        "faster, less exact)")
    p.add_argument("--friction", choices=("cone", "pyramid"), default="cone" if CONE_FRICTION else "pyramid",
                   help="Bullet's friction model (default %(default)s, the rigs'): the exact Coulomb cone or the "
                        "two-direction pyramid (cheaper per contact, up to sqrt(2) more static friction diagonally)")
    p.add_argument("--pyramid-friction", dest="friction", action="store_const", const="pyramid",
                   help="the same as --friction pyramid")
    p.add_argument("--json", action="store_true", help="print the full result as one JSON object")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="write a distance/force plot")
    p.set_defaults(func=_run_squeeze)


def _run_squeeze(args: argparse.Namespace) -> int:
    try:
        r = squeeze(args.object, args.state, args.force, seed=args.seed, instance=args.instance,
                    gripper=args.gripper, duration_s=args.duration, close_speed_m_s=args.speed,
                    solver_iterations=args.solver_iterations, cone_friction=args.friction == "cone")
    except (KeyError, ValueError) as e:
        print(f"touchstack emulate squeeze: error: {e.args[0] if e.args else e}", file=sys.stderr)
        return 2
    if args.plot:
        plot(r, args.plot)
    if args.json:
        print(json.dumps(r.to_json()))
        return 0

    def mm(x: float) -> str:
        return f"{x * 1000:.2f} mm" if math.isfinite(x) else "not reached"

    def s(x: float) -> str:
        return f"{x:.3f} s" if math.isfinite(x) else "not reached"

    print(f"{r.object} ({r.state}, instance {r.instance}, seed {r.seed}) squeezed by {r.gripper} at {r.force_target_n:g} N")
    print(f"  first contact  {s(r.first_contact_s)}  at {mm(r.first_distance_m)}")
    print(f"  steady         {s(r.steady_s)}  at {mm(r.steady_distance_m)}, {r.steady_force_n:.2f} N")
    print(f"  contact → rest {s(r.compression_time_s)}")
    print(f"  real-time factor {r.real_time_factor:.1f}x ({len(r.t_s)} steps at {r.physics_hz:g} Hz)")
    if args.plot:
        print(f"  plot: {args.plot}")
    return 0


def register_objects(sub: Any) -> None:
    p = sub.add_parser("objects", help="list the emulated objects with their parameters",
                       description="List every object class (assets/objects/*.toml): kind, states, material, "
                                   "parameters and per-instance variation.")
    p.add_argument("name", nargs="?", help="show only this object")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_run_objects)


def _run_objects(args: argparse.Namespace) -> int:
    rows = describe_objects()
    if args.name:
        rows = [r for r in rows if r["name"] == args.name]
        if not rows:
            print(f"touchstack emulate objects: error: no object {args.name!r}", file=sys.stderr)
            return 2
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for r in rows:
        labels = f" [{', '.join(r['labels'])}]" if r["labels"] else ""
        print(f"{r['name']}  ({r['kind']}, {r['material']}){labels}  {r['description']}")
        print(f"  states: {', '.join(r['states'])}")
        prm = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in r["parameters"].items())
        print(f"  {prm}")
        if r["vary"]:
            print("  per-instance σ: " + ", ".join(f"{k} {v:g}" for k, v in r["vary"].items()))
    return 0
