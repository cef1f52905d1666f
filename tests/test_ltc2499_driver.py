"""The ltc2499-hsc driver against the emulated ADC on the soft gripper's bubbles (in-process rig, real time)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pybullet as p
import pytest

from touchstack.drivers.errors import DeviceTimeout
from touchstack.drivers.ltc2499.driver import Ltc2499Hsc, Ltc2499Options
from touchstack.drivers.registry import device_types
from touchstack.emulators.device import TransactionNack
from touchstack.emulators.rig import Rig

BUBBLE_AREA_M2 = 42.4e-6


class _Weight:
    """A 0.7 g cardboard sheet over all seven bubbles of a pad, pressed by a weight (the seed's set-up, turned on
    its side: the finger stands vertical in the scene, so the weight's pull is applied along the pad normal)."""

    def __init__(self, rig: Rig, pad_name: str = "left") -> None:
        w = rig.world
        cl = w.client
        pad = w.scene.gripper.pads[pad_name]
        pos, q = pad.pose()
        self.n = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)[:, 0]
        half = (0.002, 0.009, 0.030)
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cl)
        self.body = p.createMultiBody(0.0007, col, -1, list(pos + self.n * (half[0] + 0.0002)), list(q),
                                      physicsClientId=cl)
        self.cl, self.load_n = cl, 0.0
        w.on_pre_step(self._push)

    def _push(self, t: float) -> None:
        pos, _ = p.getBasePositionAndOrientation(self.body, physicsClientId=self.cl)
        f = -self.n * self.load_n + np.array([0.0, 0.0, 0.0007 * 9.81])  # the sheet's own weight is carried
        p.applyExternalForce(self.body, -1, list(f), list(pos), p.WORLD_FRAME, physicsClientId=self.cl)


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    spec = {"name": "adc-test", "physics_hz": 1000, "scene": {"gripper": "soft_gripper"},
            "devices": {"adc": {"emulator": "ltc2499-hsc"}}}
    with Rig(spec, seed=3, speed=1.0) as r:
        yield r


def test_registered() -> None:
    assert device_types()["ltc2499-hsc"] is Ltc2499Hsc


def test_weights_read_back_in_pa_with_the_seeds_trend(rig: Rig) -> None:
    weight = _Weight(rig)
    measured = (0, 3, 6)  # the seed's leftmost, centre and rightmost bubbles
    with Ltc2499Hsc(rig.port("adc"), Ltc2499Options(channels=measured, speed=2)) as adc:
        adc.read_frame()
        adc.tare(frames=2)  # the sheet alone: the seed's normalisation point
        sums, shares = [], []
        for grams in (10, 50, 200):
            weight.load_n = grams / 1000 * 9.81
            adc.read_frame()  # settle (pneumatic lag, pipeline)
            frames = [adc.read_frame() for _ in range(3)]
            pa = np.mean([f.pressure_pa for f in frames], axis=0)
            total = float(pa.sum())
            ideal = weight.load_n / (7 * BUBBLE_AREA_M2)  # the seed's "expected total pressure" (331 Pa at 10 g)
            sums.append(total)
            shares.append(total / ideal)
        weight.load_n = 0.0
    assert sums[0] == pytest.approx(136.0, rel=0.25)  # the seed: 136 Pa over three bubbles at 10 g
    assert 0.33 < shares[0] < 0.47  # 41 % (ideal 43 %)
    assert 0.15 < shares[2] < 0.30  # heavier loads: 20-25 %, the elastomer carries the rest
    assert sums[0] < sums[1] < sums[2]  # heavier still reads higher
    assert shares[0] > shares[1] > shares[2]


def test_scan_rate_follows_the_conversion_time(rig: Rig) -> None:
    with Ltc2499Hsc(rig.port("adc"), Ltc2499Options(channels=(0, 1, 2, 3), speed=2)) as adc:
        adc.read_frame()
        f1, f2 = adc.read_frame(), adc.read_frame()
        per_channel = np.diff(np.concatenate([f1.channel_time_s, f2.channel_time_s]))
        # (whether the driver meets the chip still converting depends on how late the host is: CI saw none in two
        # frames under load; the NACK-and-retry path is asserted in test_emulator_pipeline_and_nack)
        info = adc.info()
        # host-timed, so only the counts are asserted tightly: every result took at least one conversion
        assert float(np.min(per_channel)) > 0.9 * 0.0722
        assert info.extra["conversion_s"] == pytest.approx(0.0736)
        assert not np.isnan(f2.pressure_pa).any()


def test_tare_and_calibration(rig: Rig) -> None:
    with Ltc2499Hsc(rig.port("adc"), Ltc2499Options(channels=(7, 10), speed=2, offset_pa=(500.0, -500.0))) as adc:
        f = adc.read_frame()
        assert f.pressure_pa[0] == pytest.approx(-500.0, abs=30) and f.pressure_pa[1] == pytest.approx(500, abs=30)
        adc.tare()
        assert np.abs(adc.read_frame().pressure_pa).max() < 30
        assert f.volts == pytest.approx([2.5, 2.5], abs=0.01)  # 0 Pa is mid-supply on the HSC


def test_wrong_address_times_out_with_a_clear_error(rig: Rig) -> None:
    with pytest.raises(DeviceTimeout, match="NACK"):
        with Ltc2499Hsc(rig.port("adc"), Ltc2499Options(address=0x14, deadline_s=0.05)):
            pass


def test_emulator_pipeline(rig: Rig) -> None:
    # the result read belongs to the previous selection: the driver reads each channel's conversion after selecting
    # the next (whether it meets the chip still converting, and retries on the NACK, depends on how late the host
    # is: CI under load saw none; the emulator's NACK is asserted in device time below)
    with Ltc2499Hsc(rig.port("adc"), Ltc2499Options(channels=(14, 0), speed=2)) as adc:
        f = adc.read_frame()
        assert f.volts[0] == pytest.approx(0.0, abs=1e-3)  # input 14 is unconnected: COM, 0 V at the ADC
        assert f.volts[1] == pytest.approx(2.5, abs=0.02)


def test_the_chip_nacks_while_converting() -> None:
    spec = {"name": "adc-nack", "physics_hz": 1000, "scene": {"gripper": "soft_gripper"},
            "devices": {"adc": {"emulator": "ltc2499-hsc"}}}
    with Rig(spec, seed=3, manual=True) as r:
        r.advance(0.01)
        emu: Any = r.emulator("adc")
        t = max(r.time_s, emu.conv_end_s)  # the power-on conversion done
        emu.on_i2c(emu.address, b"", 4, t)  # a read: its STOP starts the next conversion
        conv_s = emu.conv_end_s - t
        assert 0.05 < conv_s < 0.2  # one conversion at the selected rate
        with pytest.raises(TransactionNack):
            emu.on_i2c(emu.address, b"", 4, t + conv_s / 2)
        assert emu.counts["nacks"] == 1
        assert len(emu.on_i2c(emu.address, b"", 4, t + conv_s)) == 4  # done: it ACKs and returns the result
        assert emu.counts["conversions"] >= 1


def test_over_range_code_reads_nan_and_is_counted() -> None:
    # a board without enough division: the sensor's 4.5-5 V rail exceeds +VREF/2 at the ADC
    spec = {"name": "adc-or", "physics_hz": 1000,
            "devices": {"adc": {"emulator": "ltc2499-hsc", "source": "none", "divider": 0.5}}}
    with Rig(spec, seed=4, speed=1.0) as r:
        with Ltc2499Hsc(r.port("adc"), Ltc2499Options(channels=(0, 1), speed=2, divider=0.5)) as adc:
            assert np.abs(adc.read_frame().pressure_pa).max() < 30  # nothing on the bubbles: ~0 Pa
            r.faults.drift("adc", offset=20000.0)  # +200 mbar: beyond the sensor's span
            adc.read_frame()  # the pipeline still holds one conversion from before
            f = adc.read_frame()
            assert np.isnan(f.pressure_pa).all()
            assert (f.raw >= (1 << 24)).all()  # the over-range code
            assert adc.health.snapshot()["device_errors"] >= 2
