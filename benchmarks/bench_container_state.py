"""Seed 000 experiment throughput: wall time of ``touchstack run container-state`` and trials per minute.

Ratios, each against a baseline from the same run or from the seed:
* device (simulated) seconds per wall second over the whole experiment — what the bus loop, the two extra processes
  and the re-placing between trials cost on top of the physics (the rig alone: ``touchstack emulate --fast`` prints
  its own real-time factor);
* trials per minute against the seed's real robot: Fig. 7 of seed 000 shows first contact ~6 s after the close starts
  and rest at ~6.75 s; with the open before and the wait after, about 8 s of robot time per trial before a person
  re-places the container (the paper gives no total; 8 s is read off the figure and excludes the re-placing).

Run: ``.venv/bin/python benchmarks/bench_container_state.py [--full] [--keep DIR] [-- extra app args]``
(``--keep DIR``: the app's report and JSON stay in DIR, so the full run is also the full experiment's evidence).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SEED_ROBOT_S_PER_TRIAL = 8.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--full", action="store_true", help="the seed's trial counts (§II-E and §III)")
    ap.add_argument("--gripper", default="teensy")
    ap.add_argument("--keep", metavar="DIR", help="keep the app's report and results.json in DIR")
    ap.add_argument("extra", nargs="*", help="further arguments for the app")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(args.keep) if args.keep else Path(tmp)
        d.mkdir(parents=True, exist_ok=True)
        out = d / "results.json"
        cmd = [sys.executable, "-m", "touchstack.apps.cli", "run", "container-state", "--gripper", args.gripper,
               "--json", str(out), "--out", str(d / "report"), *(["--full"] if args.full else []), *args.extra]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - t0
        r = json.loads(out.read_text())
    n = r["trials"]
    print(f"machine: {platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}; load "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{n} trials in {wall:.0f} s wall ({r['sim_s']:.0f} s of device time): "
          f"{r['sim_s'] / wall:.2f} device s per wall s")
    per_min = 60 * n / wall
    seed_per_min = 60 / SEED_ROBOT_S_PER_TRIAL
    if args.keep:
        print(f"report: {args.keep}/report/report.md, results: {args.keep}/results.json")
    print(f"{per_min:.1f} trials/min = {per_min / seed_per_min:.2f}x the seed robot's ~{seed_per_min:.1f} trials/min "
          f"(robot time only, {SEED_ROBOT_S_PER_TRIAL:g} s per trial from Fig. 7)")


if __name__ == "__main__":
    main()
