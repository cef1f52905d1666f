"""Same seed + same host input at the same simulation times → bit-identical device output, whatever the clock."""

from __future__ import annotations

import serial
from rig_emulators import rig_dict, wait_inbound

from touchstack.emulators.rig import Rig, TraceEvent

RIG = rig_dict(noisy={"emulator": "test-counter", "rate_hz": 500, "baud": 1_000_000},
               other={"emulator": "test-counter", "rate_hz": 50})


def _manual_run(seed: int, tmp_path) -> list[TraceEvent]:
    with Rig(RIG, seed=seed, manual=True, trace=True, device_dir=tmp_path) as r:
        with serial.Serial(r.port("noisy"), 1_000_000, timeout=1) as s:
            r.advance(0.2)
            s.write(b"??")  # host input at a known step
            wait_inbound(r, "noisy")
            r.advance(0.1)
            r.faults.drop("noisy", probability=0.2, count=40)
            r.faults.corrupt("noisy", probability=0.1)
            r.advance(0.3)
        return list(r.trace("noisy"))


def _key(trace: list[TraceEvent]) -> list[tuple[float, str, bytes]]:
    return [(e.t_s, e.direction, e.data) for e in trace]


def test_same_seed_same_bytes(tmp_path):
    a = _manual_run(3, tmp_path / "a")
    b = _manual_run(3, tmp_path / "b")
    assert _key(a) == _key(b)
    assert any(e.direction == "to_device" and e.data == b"??" for e in a)
    assert len(a) > 200


def test_different_seed_different_noise(tmp_path):
    a = b"".join(e.data for e in _manual_run(3, tmp_path / "a") if e.direction == "to_host")
    b = b"".join(e.data for e in _manual_run(4, tmp_path / "b") if e.direction == "to_host")
    assert a != b


def test_clock_mode_does_not_change_output(tmp_path):
    with Rig(RIG, seed=9, manual=True, trace=True, device_dir=tmp_path / "m") as r:
        r.advance(1.0)
        manual = _key(r.trace("other"))
    with Rig(RIG, seed=9, speed=None, trace=True, device_dir=tmp_path / "f") as r:
        r.wait_until(1.2)
        fast = [k for k in _key(r.trace("other")) if k[0] <= 1.0 + 1e-9]
    assert manual == fast and len(manual) > 40
