"""The Teensy firmware's taxel scan (docs/teensy-protocol.md "Taxel scan"): the ADC is read on a timer at
[taxels] scan_hz and for every stream frame; between scans the firmware holds the last scan."""

from __future__ import annotations

import numpy as np

from touchstack.drivers.teensy import codec as c
from teensy_spring import SpringPlant
from touchstack.emulators.teensy import TeensyFirmware, load_params


class ScanLog(SpringPlant):
    """The spring plant, remembering the device time of every taxel read (the firmware's ADC scans)."""

    def __init__(self) -> None:
        super().__init__()
        self.now_s = 0.0
        self.reads: list[float] = []

    def taxel_forces_n(self) -> np.ndarray:
        self.reads.append(self.now_s)
        return super().taxel_forces_n()


def _run(commands: list[str], seconds: float, params: dict[str, object] | None = None
         ) -> tuple[ScanLog, TeensyFirmware, list[tuple[float, tuple[int, ...]]], bytes]:
    """Squeeze the spring with ``commands``; (plant, firmware, held mN per control period, every byte written)."""
    plant = ScanLog()
    out = bytearray()
    fw = TeensyFirmware(plant, np.random.default_rng(3), dt_s=0.001, write=out.extend, params=load_params(params))
    for cmd in commands:
        fw.on_bytes((cmd + "\n").encode())
    held = []
    for k in range(1, int(round(seconds * 1000)) + 1):
        plant.now_s = k * 0.001
        fw.step(plant.now_s)
        held.append((plant.now_s, tuple(int(v) for v in fw._last_mn)))
    return plant, fw, held, bytes(out)


def _frames(raw: bytes) -> list[c.Sample]:
    lines = [c.parse_device_line(x) for x in raw.split(b"\n") if x.strip()]
    return [x for x in lines if isinstance(x, c.Sample)]


def test_held_taxels_change_only_at_scan_instants() -> None:
    plant, fw, held, _ = _run(["CLOSE 5"], 1.0)
    period_ms = int(round(1000 * fw.scan_period_s))
    assert period_ms == 5  # the default 200 Hz
    # the ADC is read at the multiples of the scan period in device time (and at the first control period after
    # power-up), not every 1 ms control period
    assert [round(t * 1000) for t in plant.reads] == [1] + list(range(period_ms, 1001, period_ms))
    changed = [round(t * 1000) for (t, v), (_, v0) in zip(held[1:], held) if v != v0]
    assert len(changed) > 50  # the noise and the squeeze move the reading at (nearly) every scan ...
    assert all(ms % period_ms == 0 for ms in changed)  # ... and only there
    # the firmware's control saw the squeeze through the held scan
    assert max(sum(v) for _, v in held) > 1000


def test_every_frame_carries_a_scan_of_its_own_time() -> None:
    for rate in (1000, 300, 100):
        plant, fw, _, raw = _run([f"STREAM {rate}", "CLOSE 5"], 0.5)
        frames = _frames(raw)
        assert len(frames) >= rate * 0.5 - 1
        scans_us = {int(round(t * 1e6)) for t in plant.reads}
        assert {f.t_us for f in frames} <= scans_us, rate
        # above scan_hz the scans follow the frames (no extra timer scans); below it the timer keeps scan_hz
        if rate >= 200:
            assert len(plant.reads) == len(frames), rate
        else:
            assert len(plant.reads) <= 0.5 / fw.scan_period_s + 3
    # a GET frame reads the ADC when it is asked for, between the timer's scans
    plant, fw, _, _ = _run(["CLOSE 5"], 0.302)
    n = len(plant.reads)
    fw.on_bytes(b"GET\n")
    assert len(plant.reads) == n + 1 and fw._scan_t_s == fw.t_s
    fw.on_bytes(b"GET\n")  # the same control period: the scan it took is still this period's
    assert len(plant.reads) == n + 1
    # at 1000 Hz each frame's taxels are a new reading (noise alone changes some count every scan)
    frames = _frames(_run(["STREAM 1000", "CLOSE 5"], 0.2)[3])
    taxels = [f.taxels_mn for f in frames]
    assert all(a != b for a, b in zip(taxels, taxels[1:]))


def test_scan_rate_is_a_parameter_and_deterministic() -> None:
    every, fw, _, raw1 = _run(["STREAM 50", "CLOSE 5"], 0.3, {"taxels.scan_hz": 1000.0})
    assert len(every.reads) == 300 and fw.scan_period_s == 0.001
    raw2 = _run(["STREAM 50", "CLOSE 5"], 0.3, {"taxels.scan_hz": 1000.0})[3]
    assert raw1 == raw2 and _run(["STREAM 50", "CLOSE 5"], 0.3)[3] == _run(["STREAM 50", "CLOSE 5"], 0.3)[3]
