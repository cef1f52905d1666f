"""Dynamixel sync-read rate for 3 servos at 57600 and 1 000 000 baud: the touchstack driver against the official SDK
on the same emulated bus, both against the wire limit; and the LTC2499 scan rate against the chip's conversion time.

Ratios, each against a baseline measured or computed in the same run:
* touchstack sync reads/s ÷ SDK GroupSyncRead reads/s (same rig process, same servos, same item: Present Position);
* each ÷ the wire limit: baud / (10 bits × bytes per transaction), the request (14 + 3 bytes) plus three 15-byte
  status packets; and ÷ the wire limit including the servos' return delay (3 × 500 µs at the MX-28 default);
* pressure channels scanned/s ÷ 1 / (typical conversion time) at 1x and 2x.

The rig runs in its own process at real time (as ``touchstack emulate``), physics at 1 kHz: the emulator takes a
request at a step boundary and answers at one, so no transaction completes in under ~2-3 ms of simulated time; at
1 Mbaud that, not the wire, is the emulator's limit (a real bus at 1 Mbaud is limited by the USB latency timer
instead). Rates are wall-clock transactions per second, which at real time equal simulated ones.

Run: ``/work/venv/bin/python benchmarks/bench_dynamixel.py [--seconds 3]``
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from dxl_rigproc import RigProcess, write_rig  # noqa: E402

from touchstack.drivers.dynamixel.driver import DynamixelBus, DynamixelOptions  # noqa: E402

IDS = (1, 2, 3)
ITEM_ADDR, ITEM_LEN = 132, 4  # Present Position (Protocol 2.0)


def machine() -> str:
    return f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, Python {platform.python_version()}"


def wire_limit_hz(baud: int, return_delay_s: float = 0.0) -> float:
    request = 14 + len(IDS)
    replies = len(IDS) * (11 + ITEM_LEN)
    return 1.0 / ((request + replies) * 10 / baud + len(IDS) * return_delay_s)


def bench_touchstack(port: str, baud: int, seconds: float) -> tuple[float, int]:
    with DynamixelBus(port, DynamixelOptions(protocol=2.0, baud=baud, ids=IDS, stream_rate_hz=0)) as bus:
        bus.sync_read_raw(ITEM_ADDR, ITEM_LEN, IDS)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            bus.sync_read_raw(ITEM_ADDR, ITEM_LEN, IDS)
            n += 1
        dt = time.perf_counter() - t0
        return n / dt, bus.health.snapshot()["retries"]


def bench_sdk(port: str, baud: int, seconds: float) -> tuple[float, int]:
    from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, PacketHandler, PortHandler

    ph = PortHandler(port)
    ph.openPort()
    ph.setBaudRate(baud)
    pk = PacketHandler(2.0)
    gr = GroupSyncRead(ph, pk, ITEM_ADDR, ITEM_LEN)
    for i in IDS:
        gr.addParam(i)
    gr.txRxPacket()
    n = fails = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        if gr.txRxPacket() == COMM_SUCCESS:
            n += 1
        else:
            fails += 1
    dt = time.perf_counter() - t0
    ph.closePort()
    return n / dt, fails


def bench_pressure(tmp: Path, seconds: float) -> list[tuple[int, float, float]]:
    from touchstack.drivers.ltc2499 import codec as lc
    from touchstack.drivers.ltc2499.driver import Ltc2499Hsc, Ltc2499Options

    out = []
    with RigProcess("soft-gripper", seed=0) as rig:
        for speed in (1, 2):
            with Ltc2499Hsc(rig.port("adc"), Ltc2499Options(channels=(0, 3, 6, 7, 10, 13), speed=speed)) as adc:
                adc.read_frame()
                n, t0 = 0, time.perf_counter()
                while time.perf_counter() - t0 < seconds:
                    n += adc.read_frame().pressure_pa.size
                rate = n / (time.perf_counter() - t0)
            typ = lc.CONVERSION_S[(speed, lc.Rejection.HZ_50_60)][1]
            out.append((speed, rate, 1.0 / typ))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="wall seconds per measurement")
    ap.add_argument("--rounds", type=int, default=2, help="alternating rounds per baud rate (best kept)")
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        print(f"{'baud':>8} {'touchstack/s':>13} {'SDK/s':>8} {'wire/s':>8} {'wire+delay/s':>13} "
              f"{'ts/SDK':>7} {'ts/wire':>8} {'SDK/wire':>9} {'ts/(w+d)':>9} {'SDK fails':>9} {'ts retries':>10}")
        for baud in (57600, 1_000_000):
            rig_file = write_rig(tmp / f"dxl{baud}.toml", f"bench-dxl-{baud}",
                                 {"dxl": {"emulator": "dynamixel-bus", "protocol": 2.0, "baud": baud,
                                          "ids": list(IDS)}})
            ts = sdk = 0.0
            retries = fails = 0
            with RigProcess(rig_file, seed=0) as rig:
                port = rig.port("dxl")
                for _ in range(args.rounds):  # alternate, keep each side's best round (a busy machine is noisy)
                    r_ts, r_retries = bench_touchstack(port, baud, args.seconds)
                    r_sdk, r_fails = bench_sdk(port, baud, args.seconds)
                    ts, sdk = max(ts, r_ts), max(sdk, r_sdk)
                    retries, fails = retries + r_retries, fails + r_fails
            wire, wire_d = wire_limit_hz(baud), wire_limit_hz(baud, 0.0005)
            print(f"{baud:>8} {ts:>13.1f} {sdk:>8.1f} {wire:>8.1f} {wire_d:>13.1f} {ts / sdk:>7.2f} "
                  f"{ts / wire:>8.3f} {sdk / wire:>9.3f} {ts / wire_d:>9.3f} {fails:>9} {retries:>10}")
        print()
        print(f"{'speed':>6} {'channels/s':>11} {'1/t_conv':>9} {'ratio':>6}")
        for speed, rate, limit in bench_pressure(tmp, args.seconds):
            print(f"{speed:>5}x {rate:>11.2f} {limit:>9.2f} {rate / limit:>6.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

