"""Real-time factor of a 10 s squeeze trial (``touchstack emulate squeeze``) with 0, 1, 2 and 4 sensor models
attached, and the cost per physics step, as ratios against a bare world step measured in the same run.

A "sensor model" here is one pad's full contact → per-taxel force computation (contact points, slip velocities,
spreading, footprint integration) run at each ``--sensor-hz`` rate (default 100 Hz, a typical tactile frame rate,
and 1000 Hz, every physics step, the worst case; the seeds' sensors sample at 24 Hz-2.2 kHz). Each reader
recomputes its own contacts, as separate device emulators would.

Solver variants ``ITER:cone|pyramid[:RESIDUAL]`` run the same trial under other pybullet solver settings, interleaved
case by case so the machine's drift hits them alike; the default compares the rigs' settings
(``world.SOLVER_ITERATIONS``/``CONE_FRICTION``, first) with exact cone friction (the rigs' setting before pyramid
friction became the default) in the same run. "step µs" is pybullet's ``stepSimulation`` alone (process CPU time),
the part of the trial's cost the solver settings decide.

The rig trials run the same squeeze on the main job's rig (``container-teensy``, the Teensy firmware emulator over
its wire protocol) twice: with the firmware's taxel scan rate (``[taxels] scan_hz``) and, as its baseline, with a
scan every 1 ms control period (``scan_hz = 1000``, what the firmware did before it had a scan timer).

    python benchmarks/bench_squeeze_rtf.py [--duration 10] [--repeat 3] [--sensor-hz 100 1000] [--variants ...]
                                           [--no-rig | --rig-only] [--json]

Wall-clock numbers depend on what else runs on the machine: the load average is printed with them; "CPU RTF"
(simulated time over this process's CPU time) is the steadier figure on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from typing import Any

import pybullet as p

from touchstack.emulators.squeeze import squeeze
from touchstack.emulators.teensy import load_params
from touchstack.emulators.world import CONE_FRICTION, SOLVER_ITERATIONS, World

DEFAULT_SCAN_HZ = float(load_params()["taxels"]["scan_hz"])


def bare_step_us(n: int = 5000) -> tuple[float, float]:
    """(wall µs, CPU µs) per step of a world holding only the floor: the baseline."""
    w = World()
    try:
        p.loadURDF("plane.urdf", physicsClientId=w.client)
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            w.step()
        return (time.perf_counter() - t0) / n * 1e6, (time.process_time() - c0) / n * 1e6
    finally:
        w.close()


def parse_variant(text: str) -> tuple[int, bool, float | None]:
    """``ITER:FRICTION[:RESIDUAL]`` (e.g. ``50:cone``, ``50:pyramid``, ``50:cone:1e-4``) → World's solver kwargs."""
    parts = text.split(":")
    if len(parts) not in (2, 3) or parts[1] not in ("cone", "pyramid"):
        raise SystemExit(f"bench_squeeze_rtf: variant {text!r} is not ITER:cone|pyramid[:RESIDUAL]")
    return int(parts[0]), parts[1] == "cone", float(parts[2]) if len(parts) == 3 else None


class _StepClock:
    """Process CPU time spent inside pybullet.stepSimulation while in the block (the module's function is swapped for
    a timed one, so every caller — World.step, a rig's world — is timed)."""

    def __init__(self) -> None:
        self.s = 0.0
        self._step = p.stepSimulation

    def __enter__(self) -> "_StepClock":
        def timed(**kw: Any) -> Any:
            c0 = time.process_time()
            try:
                return self._step(**kw)
            finally:
                self.s += time.process_time() - c0
        p.stepSimulation = timed
        return self

    def __exit__(self, *exc: object) -> None:
        p.stepSimulation = self._step


def trial(sensors: int, duration_s: float, sensor_hz: float, iterations: int = 50,
          cone: bool = True, residual: float | None = None) -> dict[str, Any]:
    c0 = time.process_time()
    with _StepClock() as clock:
        r = squeeze("water_bottle", "full_open", 20.0, seed=0, duration_s=duration_s, sensors=sensors,
                    sensor_every=max(1, int(round(1000.0 / sensor_hz))), solver_iterations=iterations,
                    cone_friction=cone, solver_residual_threshold=residual)
    cpu = time.process_time() - c0
    steps = len(r.t_s)
    return {"real_time_factor": r.real_time_factor, "wall_us_per_step": duration_s / r.real_time_factor / steps * 1e6,
            "cpu_us_per_step_incl_setup": cpu / steps * 1e6, "step_cpu_us": clock.s / steps * 1e6,
            # sim time over this process's CPU time: what the trial would reach with a core to itself
            "cpu_real_time_factor": duration_s / cpu}


def rig_trial(duration_s: float, scan_hz: float | None = None) -> dict[str, Any]:
    """The same squeeze on the main job's rig: ``container-teensy`` in lockstep (as fast as possible), its one device
    (the Teensy firmware emulator, which scans both pads' taxels at its ``[taxels] scan_hz``, or ``scan_hz`` here:
    1000 = every 1 ms control period, as the firmware did before it had a scan timer) closing at 20 mm/s with a
    20 N limit on the open/full water bottle, typed over its wire protocol."""
    import tempfile
    from pathlib import Path

    from touchstack.emulators.rig import Rig

    sets = [] if scan_hz is None else [f'gripper.params={{"taxels.scan_hz" = {scan_hz:g}.0}}']
    with tempfile.TemporaryDirectory() as tmp, Rig("container-teensy", seed=0, manual=True, sets=sets,
                                                    device_dir=Path(tmp) / "dev") as rig, _StepClock() as clock:
        rig.scene_command("place", object="water_bottle", state="full_open", instance=0, yaw_rad=0.0)
        emu = rig.emulator("gripper")
        for line in ("VLIM 20", "FLIM 20", "FORCE 20"):
            emu.on_bytes((line + "\n").encode(), rig.time_s)
        clock.s = 0.0
        t0, c0 = time.perf_counter(), time.process_time()
        rig.advance(duration_s)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"rig": "container-teensy", "devices": 1, "scan_hz": scan_hz or DEFAULT_SCAN_HZ,
            "step_cpu_us": clock.s / (duration_s * 1000.0) * 1e6,
            "real_time_factor": duration_s / wall,
            "cpu_real_time_factor": duration_s / cpu, "wall_us_per_step": wall / (duration_s * 1000.0) * 1e6}


def machine() -> dict[str, Any]:
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), "")
    except OSError:
        pass
    return {"cpu": model or platform.processor(), "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "load_average": os.getloadavg()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per trial (default 10)")
    ap.add_argument("--repeat", type=int, default=3, help="best of N per case (default 3)")
    ap.add_argument("--sensor-hz", type=float, nargs="+", default=[100.0, 1000.0],
                    help="sensor model rates to run (default 100 and 1000 = every physics step)")
    rig = f"{SOLVER_ITERATIONS}:{'cone' if CONE_FRICTION else 'pyramid'}"
    ap.add_argument("--variants", nargs="+", default=list(dict.fromkeys([rig, f"{SOLVER_ITERATIONS}:cone"])),
                    help=f"ITER:cone|pyramid[:RESIDUAL] solver settings to compare (default {rig}, the rigs', and "
                         f"{SOLVER_ITERATIONS}:cone; RESIDUAL: stop iterating at that squared velocity error)")
    ap.add_argument("--no-rig", action="store_true", help="skip the container-teensy rig trials")
    ap.add_argument("--rig-only", action="store_true", help="only the container-teensy rig trials")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    base = [bare_step_us() for _ in range(a.repeat)]
    base_wall = min(b[0] for b in base)
    base_cpu = min(b[1] for b in base)
    rows = []
    load0 = os.getloadavg()
    parsed = {v: parse_variant(v) for v in ([] if a.rig_only else a.variants)}
    cases = [(hz, n) for hz in a.sensor_hz for n in ((0, 1, 2, 4) if hz == a.sensor_hz[0] else (1, 2, 4))]
    for hz, n in cases:  # the variants interleaved per case, so the machine's drift hits them alike
        runs: dict[str, list[dict[str, Any]]] = {v: [] for v in parsed}
        for _ in range(a.repeat):
            for variant, (it, cone, residual) in parsed.items():
                runs[variant].append(trial(n, a.duration, hz, it, cone, residual))
        for variant, (it, cone, _res) in parsed.items():
            best = max(runs[variant], key=lambda r: r["real_time_factor"])
            best["step_cpu_us"] = min(r["step_cpu_us"] for r in runs[variant])
            best["sensors"], best["sensor_hz"], best["solver_iterations"] = n, hz, it
            best["friction"], best["variant"] = "cone" if cone else "pyramid", variant
            best["step_cost_vs_bare_step"] = best["wall_us_per_step"] / base_wall
            rows.append(best)
    rows.sort(key=lambda r: list(parsed).index(r["variant"]))
    rig_cases = [None, 1000.0]  # the firmware's scan rate, then a scan every control period (its baseline)
    rig_runs: list[list[dict[str, Any]]] = [[] for _ in rig_cases]
    for _ in range(0 if a.no_rig else a.repeat):
        for k, hz_ in enumerate(rig_cases):
            rig_runs[k].append(rig_trial(a.duration, hz_))
    rig_rows = [max(rs, key=lambda r: r["real_time_factor"]) | {"step_cpu_us": min(r["step_cpu_us"] for r in rs)}
                for rs in rig_runs if rs]
    out: dict[str, Any] = {"machine": machine(), "load_average_at_start": load0, "rig_trials": rig_rows,
                           "baseline": {"name": "bare world step (floor only)", "wall_us_per_step": base_wall,
                                        "cpu_us_per_step": base_cpu},
           "trial": {"object": "water_bottle", "state": "full_open", "force_n": 20.0, "gripper": "pr2",
                     "duration_s": a.duration, "physics_hz": 1000.0},
           "results": rows}
    if a.json:
        print(json.dumps(out, indent=1))
        return
    m: dict[str, Any] = out["machine"]  # type: ignore[assignment]
    print(f"machine: {m['cpu']} x{m['cores']}, python {m['python']}, load average {load0} at start, "
          f"{m['load_average']} at end")
    print(f"baseline: bare world step {base_wall:.1f} µs wall ({base_cpu:.1f} µs CPU)")
    print(f"trial: {a.duration:g} s squeeze of water_bottle/full_open at 20 N by the PR2 gripper, 1 kHz physics, "
          f"best of {a.repeat}")
    print(f"{'solver':>18} {'sensors':>8} {'at Hz':>7} {'RTF':>7} {'CPU RTF':>8} {'µs/step':>9} {'step µs':>8} "
          f"{'× bare step':>12}")
    for r in rows:
        print(f"{r['variant']:>18} {r['sensors']:>8} {r['sensor_hz']:>7g} "
              f"{r['real_time_factor']:>7.1f} {r['cpu_real_time_factor']:>8.1f} {r['wall_us_per_step']:>9.1f} "
              f"{r['step_cpu_us']:>8.1f} {r['step_cost_vs_bare_step']:>12.1f}")
    print("RTF: simulated / wall time; CPU RTF: simulated / this process's CPU time (setup included), what the "
          "trial reaches with a core to itself; step µs: CPU time in pybullet's stepSimulation per step (lowest of "
          "the repeats); × bare step: wall cost per step over the baseline's")
    first = a.variants[0] if a.variants and not a.rig_only else None
    for variant in a.variants[1:] if first else []:
        pairs = [(r, q) for r in rows if r["variant"] == first for q in rows
                 if q["variant"] == variant and (q["sensors"], q["sensor_hz"]) == (r["sensors"], r["sensor_hz"])]
        if pairs:
            ratio = sum(r["step_cpu_us"] for r, _ in pairs) / sum(q["step_cpu_us"] for _, q in pairs)
            print(f"{first} over {variant}: step CPU time x{ratio:.3f} (summed over the {len(pairs)} cases)")
    for variant in a.variants:
        worst = min((r for r in rows if r["variant"] == variant and r["sensors"] > 0 and
                     r["sensor_hz"] == a.sensor_hz[0]), key=lambda r: r["real_time_factor"], default=None)
        if worst is not None:
            cpu_worst = min(r["cpu_real_time_factor"] for r in rows if r["variant"] == variant and r["sensors"] > 0
                            and r["sensor_hz"] == a.sensor_hz[0])
            print(f"{variant}: lowest RTF with 1-4 sensors at {a.sensor_hz[0]:g} Hz: {worst['real_time_factor']:.1f}x "
                  f"({worst['sensors']} sensors) — {'meets' if worst['real_time_factor'] >= 10 else 'misses'} 10x; "
                  f"lowest CPU RTF {cpu_worst:.1f}x")
    for r in rig_rows:
        print(f"rig container-teensy (1 device, teensy-gripper firmware, taxel scan {r['scan_hz']:g} Hz), the "
              f"same squeeze in lockstep: RTF {r['real_time_factor']:.1f}x, CPU RTF {r['cpu_real_time_factor']:.1f}x, "
              f"{r['wall_us_per_step']:.0f} µs/step (stepSimulation {r['step_cpu_us']:.0f} µs CPU)")
    if len(rig_rows) == 2:
        r0, r1 = rig_rows
        print(f"rig: scan at {r0['scan_hz']:g} Hz over scan every 1 ms step: CPU RTF "
              f"{r0['cpu_real_time_factor'] / r1['cpu_real_time_factor']:.2f}x, wall RTF "
              f"{r0['real_time_factor'] / r1['real_time_factor']:.2f}x")


if __name__ == "__main__":
    main()
