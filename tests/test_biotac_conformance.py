"""MultimodalFingertip conformance, run on the biotac driver (against the real emulator, in-process adapter):
lifecycle order, typed frames, units consistent with the raw counts, device time and sequence, missing semantics."""

from __future__ import annotations

import numpy as np
import pytest

import touchstack.drivers.biotac.driver as drv
from touchstack.drivers import FingertipFrame, LifecycleError, MultimodalFingertip
from touchstack.drivers.base import State
from touchstack.drivers.biotac import codec as bt

from biotac_helpers import EmulatedAdapter, make_emulator, replay_spec


@pytest.fixture
def fingertip(monkeypatch: pytest.MonkeyPatch) -> MultimodalFingertip:  # type: ignore[type-arg]
    adapter = EmulatedAdapter(make_emulator(source=replay_spec("glass_bottle", "glass_bottle_pdc150_1cm_01"),
                                            parity_fault_rate=0.01))
    monkeypatch.setattr(drv, "open_spi", lambda port, bit_rate_hz: adapter)
    return drv.BioTac("spi+tcp://emulated:0")


def test_lifecycle_order(fingertip: MultimodalFingertip) -> None:  # type: ignore[type-arg]
    with pytest.raises(LifecycleError, match="start"):
        fingertip.read_frame()
    fingertip.open()
    with pytest.raises(LifecycleError):
        fingertip.start()
    fingertip.configure()
    fingertip.start()
    assert fingertip.state is State.RUNNING
    fingertip.read_frame()
    fingertip.close()
    fingertip.close()  # idempotent
    assert fingertip.state is State.CLOSED
    with pytest.raises(LifecycleError):
        fingertip.read_frame()


def test_frames(fingertip: MultimodalFingertip) -> None:  # type: ignore[type-arg]
    with fingertip:
        assert fingertip.family == "fingertip" and fingertip.sensors
        frames = [fingertip.read_frame() for _ in range(200)]
        info = fingertip.info()
    assert info.type == "biotac" and info.serial
    per_sensor: dict[int, list[FingertipFrame]] = {}
    for f in frames:
        assert isinstance(f, FingertipFrame)
        per_sensor.setdefault(f.sensor, []).append(f)
        assert f.pac_pa.shape == f.raw_pac.shape == f.pac_time_s.shape
        assert f.electrodes_ohm.shape == f.raw_electrodes.shape
        # physical values are the codec's conversion of the raw counts; -1 ↔ NaN
        assert np.allclose(f.pac_pa, bt.pac_pa(f.raw_pac), equal_nan=True)
        assert np.allclose(f.electrodes_ohm, bt.electrode_ohm(f.raw_electrodes), equal_nan=True)
        for phys, raw, conv in ((f.pdc_pa, f.raw_pdc, bt.pdc_pa), (f.tdc_c, f.raw_tdc, bt.tdc_c),
                                (f.tac_c_s, f.raw_tac, bt.tac_c_s)):
            assert (np.isnan(phys) and raw == -1) or phys == pytest.approx(float(conv(raw)))
        n_missing = int((f.raw_pac == -1).sum() + (f.raw_electrodes == -1).sum()) + \
            sum(int(v == -1) for v in (f.raw_pdc, f.raw_tdc, f.raw_tac))
        assert f.missing == n_missing
        assert np.all(f.pac_time_s >= f.device_time_s) and np.all(np.diff(f.pac_time_s) > 0)
    assert set(per_sensor) == set(fingertip.sensors)
    for fs in per_sensor.values():
        assert [f.seq for f in fs] == list(range(len(fs)))  # no gaps
        t = np.array([f.device_time_s for f in fs])
        assert np.allclose(np.diff(t), 0.01)
    assert sum(f.missing for f in frames) > 0  # the fault option did make bad words, and they were marked
