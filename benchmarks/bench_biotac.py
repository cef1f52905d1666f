"""BioTac through emulator + driver: frames per second in fast mode, and exact replay of one full real trial of each
of the five biotac_penn objects.

For each object the rig (``touchstack emulate biotac-gripper --fast``, its own process, as in use) replays one whole
recorded trial through the SPI protocol; the driver reads it over the rig's ``spi+tcp://`` link and every raw value of
both fingers is compared with the npz. Ratios, each against a baseline of the same run:

* link fps ÷ 100 frames/s — the real sensor's rate (44 slots at 4400 slots/s): how much faster than real time a
  recorded trial can be replayed and decoded;
* link fps ÷ in-process fps — the same emulator and driver with no socket and no rig (batches handed straight to
  ``on_spi``), measured here on the same trial: what the link and the rig's step loop cost. Over the link a batch is
  answered after its wire time in simulated time (10 ms per frame), so link fps / 100 is at most the rig's real-time
  factor in --fast mode: the physics step rate bounds it. Rig and driver run in two processes, so on a multi-core
  machine the link can beat the single-process baseline.

Also the physics source's fps on the default rig (gripper and three objects in the world).

Frames are per sensor pair (one sample frame of both BioTacs). ``frames_per_batch`` 1 (the Penn ROS node: 10 ms
batches) and 5 (SynTouch's example: 50 ms) are both measured.

Run: ``/work/venv/bin/python benchmarks/bench_biotac.py [--trial-suffix pdc100_1cm_01] [--objects cork,...]``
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
from typing import Any

import numpy as np

OBJECTS = ("bouncy_foam", "cork", "glass_bottle", "hard_rough_foam", "metal_bar")
REAL_FPS = 100.0
DATA = Path("/work/shared/data/biotac_penn")
if not DATA.exists():
    DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "biotac_penn"


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}, "
            f"load average {load:.1f}")


def load_trial(obj: str, trial: str) -> dict[str, np.ndarray]:
    with np.load(DATA / f"{obj}.npz") as z:
        return {k[len(trial) + 2:]: z[k].astype(np.int64) for k in z.files if k.startswith(trial + "__")}


def compare(frames: tuple[Any, ...], rec: dict[str, np.ndarray], k: int) -> int:
    """Number of values of frame k that differ from the recording (missing ones count as different)."""
    bad = 0
    for f in frames:
        p = f"finger_{f.sensor}__"
        bad += int(f.raw_pdc != rec[p + "pdc"][k]) + int(f.raw_tdc != rec[p + "tdc"][k])
        bad += int(f.raw_tac != rec[p + "tac"][k])
        bad += int(np.count_nonzero(f.raw_pac != rec[p + "pac"][k]))
        bad += int(np.count_nonzero(f.raw_electrodes != rec[p + "electrodes"][k]))
    return bad


def read_trial(dev: Any, rec: dict[str, np.ndarray]) -> tuple[float, int, int]:
    """(fps, frames, differing values) reading the whole trial."""
    n = len(rec["timestamps"])
    bad = 0
    t0 = time.perf_counter()
    for k in range(n):
        bad += compare(dev.read_frames(), rec, k)
    return n / (time.perf_counter() - t0), n, bad


def in_process_fps(obj: str, trial: str, rec: dict[str, np.ndarray], fpb: int) -> float:
    """Baseline: emulator and driver in one process, batches handed straight to on_spi (no socket, no rig)."""
    import touchstack.drivers.biotac.driver as drv
    from touchstack.drivers.spi import SpiBatch, SpiTransport
    from touchstack.drivers.spi_codec import BATCH_SELECT, encode_batch
    from touchstack.emulators.biotac import BioTacEmulator
    from touchstack.emulators.device import EmulatorContext

    emu = BioTacEmulator(EmulatorContext(world=None, name="biotac",  # type: ignore[arg-type]
                                         options={"source": f"replay:{DATA / (obj + '.npz')}:{trial}"},
                                         rng=np.random.default_rng(0)))

    class Direct(SpiTransport):
        t_s = 0.0

        def shift(self, batch: SpiBatch) -> bytes:
            miso = emu.on_spi(encode_batch(batch, self.bit_rate_hz), BATCH_SELECT, self.t_s)
            self.t_s += batch.duration_s(self.bit_rate_hz)
            return miso[:len(batch)]

    saved = drv.open_spi
    drv.open_spi = lambda port, bit_rate_hz: Direct(port, bit_rate_hz)  # type: ignore[assignment]
    try:
        with drv.BioTac("direct:", drv.BioTacOptions(frames_per_batch=fpb)) as dev:
            fps, _, bad = read_trial(dev, rec)
    finally:
        drv.open_spi = saved  # type: ignore[assignment]
    if bad:
        raise SystemExit(f"in-process replay of {trial} differs in {bad} values")
    return fps


def start_rig(tmp: str, *sets: str) -> tuple[subprocess.Popen[bytes], str]:
    exe = Path(sys.executable).with_name("touchstack")
    pj = Path(tmp) / "ports.json"
    args = [str(exe), "emulate", "biotac-gripper", "--fast", "--ports-json", str(pj), "--status-every", "0"]
    for s in sets:
        args += ["--set", s]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not pj.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise SystemExit("touchstack emulate biotac-gripper did not start")
        time.sleep(0.05)
    time.sleep(0.2)
    return proc, json.loads(pj.read_text())["biotac"]["port"]


def physics_run(frames: int) -> float:
    """fps of the default rig (physics source, gripper and objects in the scene), jaw open."""
    from touchstack.drivers.biotac.driver import BioTac

    with tempfile.TemporaryDirectory() as tmp:
        proc, port = start_rig(tmp)
        try:
            with BioTac(port) as dev:
                t0 = time.perf_counter()
                for _ in range(frames):
                    dev.read_frames()
                return frames / (time.perf_counter() - t0)
        finally:
            proc.terminate()
            proc.wait(timeout=10)


def link_run(obj: str, trial: str, rec: dict[str, np.ndarray], fpb: int) -> dict[str, Any]:
    """A fresh rig process replaying ``trial`` (so the replay starts at its first frame); the driver reads it all.
    The scene's objects are left out: a replay does not touch them, and an emptier world steps faster."""
    from touchstack.drivers.biotac.driver import BioTac, BioTacOptions

    with tempfile.TemporaryDirectory() as tmp:
        proc, port = start_rig(tmp, f"biotac.source=replay:{DATA / (obj + '.npz')}:{trial}", "scene.objects=[]")
        try:
            with BioTac(port, BioTacOptions(frames_per_batch=fpb)) as dev:
                fps, n, bad = read_trial(dev, rec)
                return {"object": obj, "trial": trial, "frames_per_batch": fpb, "frames": n, "fps": fps,
                        "differing_values": bad, "missing": dev.stats.missing_samples}
        finally:
            proc.terminate()
            proc.wait(timeout=10)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trial-suffix", default="pdc100_1cm_01", help="trial per object: <object>_<suffix>")
    ap.add_argument("--objects", default=",".join(OBJECTS))
    ap.add_argument("--json", default="", help="also write the results here")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    rows: list[dict[str, Any]] = []
    for obj in args.objects.split(","):
        trial = f"{obj}_{args.trial_suffix}"
        rec = load_trial(obj, trial)
        for fpb in (1, 5):
            base = in_process_fps(obj, trial, rec, fpb)
            r = link_run(obj, trial, rec, fpb)
            r["in_process_fps"] = base
            rows.append(r)
            print(f"{trial:34s} fpb={fpb}  {r['frames']:5d} frames  exact={r['differing_values'] == 0}  "
                  f"link {r['fps']:7.1f} fps = {r['fps'] / REAL_FPS:5.2f}x real 100 fps = "
                  f"{r['fps'] / base:4.2f}x in-process ({base:7.1f} fps)", flush=True)
    ok = all(r["differing_values"] == 0 and r["missing"] == 0 for r in rows)
    phys = physics_run(1000)
    print(f"physics source (default rig, gripper + 3 objects): {phys:.1f} fps = {phys / REAL_FPS:.2f}x real")
    for fpb in (1, 5):
        sel = [r for r in rows if r["frames_per_batch"] == fpb]
        fps = np.array([r["fps"] for r in sel])
        print(f"frames_per_batch={fpb}: median {np.median(fps):.1f} fps over the link = "
              f"{np.median(fps) / REAL_FPS:.2f}x the real sensor; min {fps.min():.1f}")
    print(f"every value of every trial reproduced exactly: {ok}")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine(), "rows": rows, "physics_fps": phys}, indent=1))
    if not ok:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
