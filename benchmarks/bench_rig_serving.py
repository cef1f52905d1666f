"""What serving devices costs the rig: wall time per physics step with 0, 1, 2 and 4 streaming pty devices attached,
as ratios against a bare ``World.step`` measured in the same run; and the simulated round trip of a short exchange.

Devices are the framework's own test emulators (``tests/rig_emulators.py``: a counter streaming a ~25-byte line per
sample with seeded noise), so this measures the rig (wire model, fault hooks, queues, the I/O thread), not a device's
physics. Manual mode (the caller steps, no clock thread); a second figure runs the clock thread ``--fast`` with a host
reading every device over pyserial, as ``touchstack emulate --fast`` would.

    python benchmarks/bench_rig_serving.py [--sim-s 5] [--rate-hz 1000] [--json]

Wall-clock numbers depend on what else runs on the machine (the load average is printed with them); CPU time
(``time.process_time``, all of the process's threads) is the steadier figure on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import serial  # noqa: E402
from rig_emulators import rig_dict, wait_inbound  # noqa: E402

from touchstack.emulators.rig import Rig  # noqa: E402
from touchstack.emulators.world import World  # noqa: E402


def bare_step_us(steps: int) -> tuple[float, float]:
    """(wall µs, CPU µs) per step of an empty world: the baseline."""
    w = World()
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            w.step()
        return (time.perf_counter() - t0) / steps * 1e6, (time.process_time() - c0) / steps * 1e6
    finally:
        w.close()


def rig_step_us(n_devices: int, sim_s: float, rate_hz: float, tmp: Path) -> tuple[float, float]:
    """(wall µs, CPU µs of the whole process, I/O thread included) per step."""
    devs = {f"d{i}": {"emulator": "test-counter", "rate_hz": rate_hz, "baud": 2_000_000} for i in range(n_devices)}
    with Rig(rig_dict("bench", **devs), manual=True, device_dir=tmp / f"m{n_devices}") as r:
        r.advance(0.1)
        t0, c0 = time.perf_counter(), time.process_time()
        r.advance(sim_s)
        steps = round(sim_s * 1000)
        return (time.perf_counter() - t0) / steps * 1e6, (time.process_time() - c0) / steps * 1e6


def fast_rtf_with_readers(n_devices: int, sim_s: float, rate_hz: float, tmp: Path) -> dict[str, float]:
    devs = {f"d{i}": {"emulator": "test-counter", "rate_hz": rate_hz, "baud": 2_000_000} for i in range(n_devices)}
    got = [0] * n_devices
    stop = threading.Event()
    with Rig(rig_dict("bench", **devs), speed=None, device_dir=tmp / f"f{n_devices}") as r:
        ports = [serial.Serial(r.port(f"d{i}"), 2_000_000, timeout=0.05) for i in range(n_devices)]

        def read(i: int) -> None:
            while not stop.is_set():
                got[i] += len(ports[i].read(65536))

        threads = [threading.Thread(target=read, args=(i,), daemon=True) for i in range(n_devices)]
        for t in threads:
            t.start()
        t_start, w0 = r.time_s, time.perf_counter()
        r.wait_until(t_start + sim_s, timeout_s=600)
        rtf = (r.time_s - t_start) / (time.perf_counter() - w0)
        stop.set()
        for t in threads:
            t.join()
        overrun = sum(s.endpoint.overrun for s in r.slots.values())
        for p in ports:
            p.close()
    return {"rtf": rtf, "bytes_read": float(sum(got)), "overrun_bytes": float(overrun)}


def echo_round_trip_sim_s(tmp: Path) -> float:
    with Rig(rig_dict("bench", e={"emulator": "test-echo", "baud": 1_000_000}), manual=True, trace=True,
             device_dir=tmp / "echo") as r:
        with serial.Serial(r.port("e"), 1_000_000, timeout=2) as s:
            r.advance(0.01)
            s.write(b"0123456789")
            wait_inbound(r, "e")
            t0 = r.time_s
            r.advance(0.01)
            s.read(10)
        out = next(e for e in r.trace("e") if e.direction == "to_host")
        return out.t_s - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim-s", type=float, default=5.0)
    ap.add_argument("--rate-hz", type=float, default=1000.0, help="samples per second each device streams")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        base, base_cpu = bare_step_us(round(args.sim_s * 1000))
        res: dict[str, Any] = {
            "machine": f"{platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}",
            "load_average": os.getloadavg(), "bare_world_step_us": base, "bare_world_step_cpu_us": base_cpu,
            "devices": {}}
        for n in (0, 1, 2, 4):
            us, cpu = rig_step_us(n, args.sim_s, args.rate_hz, tmp)
            entry: dict[str, float] = {"step_us": us, "ratio_to_bare_step": us / base, "step_cpu_us": cpu,
                                       "cpu_ratio_to_bare_step": cpu / base_cpu}
            if n:
                entry.update({f"fast_{k}": v for k, v in fast_rtf_with_readers(n, args.sim_s, args.rate_hz,
                                                                              tmp).items()})
            res["devices"][n] = entry
        rt = echo_round_trip_sim_s(tmp)
        res["echo_10_bytes_1mbaud_round_trip_sim_s"] = rt
        res["echo_round_trip_ratio_to_wire_time"] = rt / (20 * 10 / 1e6)
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"machine: {res['machine']}; load average {res['load_average'][0]:.2f}")
    print(f"bare World.step: {base:.1f} µs wall, {base_cpu:.1f} µs CPU (baseline)")
    for n, e in res["devices"].items():
        line = (f"{n} streaming device(s): {e['step_us']:.1f} µs/step wall = {e['ratio_to_bare_step']:.2f}x bare, "
                f"{e['step_cpu_us']:.1f} µs CPU = {e['cpu_ratio_to_bare_step']:.2f}x bare")
        if n:
            line += (f"; --fast with readers: real-time factor {e['fast_rtf']:.1f}, "
                     f"{e['fast_bytes_read'] / 1e6:.2f} MB read, {e['fast_overrun_bytes']:.0f} B overrun")
        print(line)
    print(f"10-byte echo at 1 Mbaud: {rt * 1e3:.3f} ms simulated round trip = "
          f"{res['echo_round_trip_ratio_to_wire_time']:.2f}x its wire time (0.2 ms; physics steps are 1 ms)")


if __name__ == "__main__":
    main()
