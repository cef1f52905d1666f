"""The biotac driver against the real BioTac emulator through an in-process adapter (the rig's link minus TCP)."""

from __future__ import annotations

import logging

import numpy as np
import pytest

import touchstack.drivers.biotac.driver as drv
from touchstack.drivers import MultimodalFingertip
from touchstack.drivers.biotac.driver import BioTac, BioTacOptions
from touchstack.drivers.errors import DisconnectedError
from touchstack.drivers.registry import device_class

from biotac_helpers import DATA, EmulatedAdapter, make_emulator, replay_spec

OBJECTS = ("bouncy_foam", "cork", "glass_bottle", "hard_rough_foam", "metal_bar")


def open_driver(monkeypatch: pytest.MonkeyPatch, options: BioTacOptions | None = None,
                **emu_options: object) -> tuple[BioTac, EmulatedAdapter]:
    emu_options.setdefault("source", replay_spec("cork", "cork_pdc100_1cm_01"))
    adapter = EmulatedAdapter(make_emulator(**emu_options))
    monkeypatch.setattr(drv, "open_spi", lambda port, bit_rate_hz: adapter)
    dev = BioTac("spi+tcp://emulated:0", options)
    dev.__enter__()
    return dev, adapter


def recording(obj: str, trial: str) -> dict[str, np.ndarray]:
    with np.load(DATA / f"{obj}.npz") as z:
        return {k[len(trial) + 2:]: z[k] for k in z.files if k.startswith(trial + "__")}


def assert_frame_matches(frames: tuple, rec: dict[str, np.ndarray], k: int, allow_missing: bool = False) -> int:
    """Every raw value equals the recording (or is -1 and NaN when missing); returns the missing count."""
    missing = 0
    for f in frames:
        pre = f"finger_{f.sensor}__"
        for got, want, phys in ((np.array([f.raw_pdc]), rec[pre + "pdc"][k:k + 1], np.array([f.pdc_pa])),
                                (np.array([f.raw_tdc]), rec[pre + "tdc"][k:k + 1], np.array([f.tdc_c])),
                                (np.array([f.raw_tac]), rec[pre + "tac"][k:k + 1], np.array([f.tac_c_s])),
                                (f.raw_pac, rec[pre + "pac"][k], f.pac_pa),
                                (f.raw_electrodes, rec[pre + "electrodes"][k], f.electrodes_ohm)):
            bad = got == -1
            assert allow_missing or not bad.any(), (k, f.sensor, f.missing)
            assert np.array_equal(got[~bad], want[~bad].astype(np.int64)), (k, f.sensor)
            assert np.isnan(phys[bad]).all() and not np.isnan(phys[~bad]).any()
            missing += int(bad.sum())
        assert f.missing == sum(int(a) for a in (f.raw_pdc == -1, f.raw_tdc == -1, f.raw_tac == -1)) + \
            int((f.raw_pac == -1).sum() + (f.raw_electrodes == -1).sum())
    return missing


def test_registered_type() -> None:
    assert device_class("biotac") is BioTac
    assert issubclass(BioTac, MultimodalFingertip)


def test_properties_and_sensor_detection(monkeypatch: pytest.MonkeyPatch) -> None:
    dev, adapter = open_driver(monkeypatch, serials=["BT1207A2J13B0041", "BT1207A2J13B0042"])
    assert dev.sensors == (0, 1)
    s0 = dev.sensor_info[0]
    assert (s0.serial, s0.firmware, s0.flex_version, s0.cpu_speed_khz) == ("BT1207A2J13B0041", "0211", "10", 40000)
    info = dev.info()
    assert info.serial == "BT1207A2J13B0041,BT1207A2J13B0042" and info.firmware == "2.11"
    dev.close()
    assert adapter.closed
    dev, _ = open_driver(monkeypatch, serials=["XX-not-a-biotac", "BT2"])
    assert dev.sensors == (1,)
    dev.close()
    dev, _ = open_driver(monkeypatch, sensors=1)
    assert dev.sensors == (0,)
    dev.close()
    with pytest.raises(DisconnectedError, match="no BioTac answered"):
        open_driver(monkeypatch, serials=["nope", "nada"])
    with pytest.raises(DisconnectedError, match="3 expected"):
        open_driver(monkeypatch, BioTacOptions(expect_sensors=3))


def test_frames_carry_device_time_per_sample(monkeypatch: pytest.MonkeyPatch) -> None:
    dev, _ = open_driver(monkeypatch)
    assert dev.frame_rate_hz == pytest.approx(100.0)
    for k in range(3):
        a, b = dev.read_frames()
        assert (a.sensor, b.sensor, a.seq, b.seq) == (0, 1, k, k)
        assert a.device_time_s == pytest.approx(k * 0.01)
        assert a.pac_pa.shape == (22,) and a.electrodes_ohm.shape == (19,)
        assert np.allclose(np.diff(a.pac_time_s), 1 / 2200)
        assert a.pac_time_s[0] == pytest.approx(k * 0.01 + 1 / 4400)
        assert a.channel_time_s["electrodes"][1] == pytest.approx(k * 0.01 + 2 / 4400)
        assert a.channel_time_s["tdc"][0] == pytest.approx(k * 0.01 + 42 / 4400)
    f = dev.read_frame()  # read_frame: one sensor at a time, same seq for both
    assert (f.sensor, f.seq, dev.read_frame().sensor) == (0, 3, 1)
    dev.close()


@pytest.mark.parametrize("obj", OBJECTS)
def test_replay_start_of_each_object_is_exact(monkeypatch: pytest.MonkeyPatch, obj: str) -> None:
    trial = f"{obj}_pdc100_1cm_02"
    rec = recording(obj, trial)
    dev, _ = open_driver(monkeypatch, BioTacOptions(frames_per_batch=5), source=replay_spec(obj, trial))
    for k in range(400):
        assert_frame_matches(dev.read_frames(), rec, k)
    assert dev.stats.missing_samples == 0
    dev.close()


def test_parity_errors_are_counted_and_never_values(monkeypatch: pytest.MonkeyPatch) -> None:
    rec = recording("cork", "cork_pdc100_1cm_01")
    dev, adapter = open_driver(monkeypatch, parity_fault_rate=0.02)
    missing = sum(assert_frame_matches(dev.read_frames(), rec, k, allow_missing=True) for k in range(200))
    injected = sum(s.counts.injected for s in adapter.emu.bus.slaves if s is not None)
    assert injected > 100
    # every flipped word is caught and nothing else is lost; a flip that happens to turn a data word into a valid
    # error word (0xA4 → 0xA5 with a known code) counts as that error word, as it would on a real bus
    errors = sum((dev.stats.error_words or {}).values())
    assert dev.stats.parity_errors + errors == injected == missing
    assert errors <= injected // 50
    assert dev.health.protocol_errors == dev.stats.parity_errors
    dev.close()


def test_error_words_are_named_and_counted(monkeypatch: pytest.MonkeyPatch) -> None:
    rec = recording("cork", "cork_pdc100_1cm_01")
    dev, adapter = open_driver(monkeypatch, error_word_rate=0.01)
    missing = sum(assert_frame_matches(dev.read_frames(), rec, k, allow_missing=True) for k in range(100))
    words = dev.stats.error_words
    assert words and set(words) == {"parity error (the sensor saw a command with bad parity)"}
    assert sum(words.values()) == missing == dev.health.device_errors > 0
    dev.close()


def test_sensor_going_silent_mid_run_is_reported_once(monkeypatch: pytest.MonkeyPatch,
                                                      caplog: pytest.LogCaptureFixture) -> None:
    rec = recording("cork", "cork_pdc100_1cm_01")
    # the adapter's clock: properties take a few batches, then 10 ms per frame; sensor 1 stops 0.5 s in
    dev, adapter = open_driver(monkeypatch, silent_sensor=1, silent_after_s=0.5)
    caplog.set_level(logging.WARNING, logger="touchstack.drivers.biotac.driver")
    per_frame = []
    for k in range(150):
        a, b = dev.read_frames()
        assert_frame_matches((a,), rec, k)  # sensor 0 goes on untouched
        per_frame.append(b.missing)
    assert per_frame[0] == 0 and per_frame[-1] == 44
    assert all(m in (0, 44) or 0 < m < 44 for m in per_frame)
    stopped = [r for r in caplog.records if "stopped answering" in r.getMessage()]
    assert len(stopped) == 1 and "BioTac 1" in stopped[0].getMessage()
    assert dev.stats.silent_words >= 44 * 90
    dev.close()


def test_three_sensors_on_one_adapter(monkeypatch: pytest.MonkeyPatch) -> None:
    """All three chip selects fitted (physics source without a scene: the sensors rest untouched)."""
    dev, _ = open_driver(monkeypatch, BioTacOptions(frames_per_batch=2), source="physics", sensors=3,
                         serials=["BT01", "BT02", "BT03"])
    assert dev.sensors == (0, 1, 2)
    frames = [dev.read_frames() for _ in range(20)]
    assert all(len(f) == 3 and [x.sensor for x in f] == [0, 1, 2] for f in frames)
    last = frames[-1]
    assert [abs(f.raw_pdc - r) < 5 for f, r in zip(last, (860, 800, 855))] == [True] * 3
    assert dev.stats.missing_samples == 0
    dev.close()


def test_alternative_sequences(monkeypatch: pytest.MonkeyPatch) -> None:
    """The SP sequence on a (non-SP) BioTac: E20-E24 answer 'channel not recognised', marked missing and named;
    the pressure-only sequence runs at ~733 frames/s with no electrodes sampled."""
    dev, _ = open_driver(monkeypatch, BioTacOptions(sequence="sp_default"))
    f = dev.read_frames()[0]
    assert f.raw_electrodes.shape == (24,) and list(f.raw_electrodes[19:]) == [-1] * 5
    assert (f.raw_electrodes[:19] > 0).all() and f.missing == 5
    assert dev.stats.error_words == {"channel not recognised": 10}
    dev.close()
    dev, _ = open_driver(monkeypatch, BioTacOptions(sequence="pressure"))
    assert dev.frame_rate_hz == pytest.approx(4400 / 6)
    f = dev.read_frames()[0]
    assert f.raw_pac.shape == (3,) and (f.raw_electrodes == -1).all() and np.isnan(f.electrodes_ohm).all()
    assert f.raw_pdc > 0 and f.missing == 0  # not sampled is not missing
    dev.close()
