"""The physics source of the BioTac emulator on the biotac-gripper rig's scene, read through the driver."""

from __future__ import annotations

import numpy as np
import pytest

import touchstack.drivers.biotac.driver as drv
from touchstack.drivers.biotac import codec as bt
from touchstack.drivers.biotac.driver import BioTac
from touchstack.emulators.rig import Rig

from biotac_helpers import LockstepRigAdapter


def squeeze(obj: str, state: str, seconds: float, *, offset_m: tuple[float, float] = (0.0, 0.0),
            force_n: float = 8.0, monkeypatch: pytest.MonkeyPatch,
            sets: tuple[str, ...] = ()) -> tuple[list, list, list, object]:
    """Frames (sensor 0) at rest, then while the jaw closes on the object with ``force_n``."""
    objects = f'scene.objects=[{{name="{obj}", state="{state}"}}]'
    with Rig("biotac-gripper", manual=True, seed=3, sets=[objects, *sets]) as rig:
        if offset_m != (0.0, 0.0):
            rig.scene.place_object(offset_m=offset_m)
        adapter = LockstepRigAdapter(rig)
        monkeypatch.setattr(drv, "open_spi", lambda port, bit_rate_hz: adapter)
        with BioTac("spi+tcp://rig:0") as dev:
            rest = [dev.read_frames()[0] for _ in range(50)]
            rig.scene.gripper.jaw.drive(-0.04, force_n)
            pressed = [dev.read_frames()[0] for _ in range(int(seconds * 100))]
            centre = adapter.emu.source.sensors[0].contact_centre_m
            assert dev.stats.missing_samples == 0
    return rest, pressed, [f.device_time_s for f in pressed], centre


def electrodes(frames: list) -> np.ndarray:
    return np.array([f.raw_electrodes for f in frames], dtype=np.float64)


def test_rest_values_in_the_sheets_ranges(monkeypatch: pytest.MonkeyPatch) -> None:
    rest, _, _, _ = squeeze("ball", "soft", 0.01, monkeypatch=monkeypatch)
    f = rest[-1]
    assert 800 <= f.raw_pdc <= 2700 and 1800 <= f.raw_tdc <= 3100
    assert abs(np.mean([r.raw_pac for r in rest]) - 2048) < 20 and abs(f.raw_tac - 2048) < 20
    assert np.all((1900 <= f.raw_electrodes) & (f.raw_electrodes <= 3700))
    pac = np.concatenate([r.raw_pac for r in rest])
    assert 0.5 < pac.std() < 5  # the sensor's noise, not a constant


@pytest.mark.parametrize("offset_m", [(0.0, 0.0), (0.0, 0.008), (0.0, -0.008)])
def test_pressing_raises_pdc_and_moves_the_nearest_electrodes_most(monkeypatch: pytest.MonkeyPatch,
                                                                   offset_m: tuple[float, float]) -> None:
    rest, pressed, _, centre = squeeze("ball", "soft", 2.0, offset_m=offset_m, monkeypatch=monkeypatch)
    pdc0 = np.mean([f.pdc_pa for f in rest])
    pdc1 = np.mean([f.pdc_pa for f in pressed[-30:]])
    assert pdc1 - pdc0 > 5000  # 8 N over the skin's effective area: ~16 kPa
    # a transient on contact in PAC (AC pressure), which then settles back towards mid-scale
    pac = np.concatenate([f.pac_pa for f in pressed])
    assert np.abs(pac).max() > 100 and abs(np.mean(np.concatenate([f.pac_pa for f in pressed[-20:]]))) < 50
    assert centre is not None
    d_counts = np.abs(electrodes(pressed[-30:]).mean(0) - electrodes(rest).mean(0))
    pos = bt.electrode_positions_m()[:, :2]
    dist = np.linalg.norm(pos - centre, axis=1)
    order = np.argsort(dist)
    assert int(np.argmax(d_counts)) in order[:2], (np.argmax(d_counts), order[:4], d_counts.round())
    assert d_counts.max() > 3 * d_counts[order[-6:]].max()


def test_cold_steel_cools_the_finger_faster_than_foam(monkeypatch: pytest.MonkeyPatch) -> None:
    """Objects at room temperature touching the heated finger: TDC falls and TAC rises above mid-scale (cooling),
    far more on steel (high effusivity) than on foam."""
    out = {}
    for obj, state in (("dummy", "default"), ("ball", "soft")):
        rest, pressed, _, _ = squeeze(obj, state, 6.0, force_n=10.0, monkeypatch=monkeypatch)
        tdc0 = np.mean([f.tdc_c for f in rest])
        tac0 = np.mean([f.tac_c_s for f in rest])
        out[obj] = (np.mean([f.tdc_c for f in pressed[-50:]]) - tdc0,
                    np.mean([f.tac_c_s for f in pressed[-200:]]) - tac0)
    d_tdc_steel, d_tac_steel = out["dummy"]
    d_tdc_foam, d_tac_foam = out["ball"]
    assert d_tdc_steel < -0.02 and d_tac_steel < -0.003  # °C and °C/s: cooling
    assert d_tdc_steel < 5 * d_tdc_foam and d_tac_steel < 5 * min(d_tac_foam, 0.0) - 0.002


def pac_while_sliding(obj: str, monkeypatch: pytest.MonkeyPatch) -> tuple[float, float]:
    """PAC spread (Pa) while the grasped object is held still, then dragged down between the pads at 2 cm/s."""
    import pybullet as p

    with Rig("biotac-gripper", manual=True, seed=3, sets=[f'scene.objects=[{{name="{obj}"}}]']) as rig:
        adapter = LockstepRigAdapter(rig)
        monkeypatch.setattr(drv, "open_spi", lambda port, bit_rate_hz: adapter)
        cl, body = rig.world.client, rig.scene.object.body
        pos0 = p.getBasePositionAndOrientation(body, physicsClientId=cl)[0]
        # a stiff spring to a moving point: the object is pulled through the grasp (friction resists)
        cid = p.createConstraint(body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos0, physicsClientId=cl)
        drag = {"v": 0.0, "z": pos0[2]}

        def pull(_t: float) -> None:
            drag["z"] += drag["v"] * rig.world.dt_s
            p.changeConstraint(cid, (pos0[0], pos0[1], drag["z"]), maxForce=200, physicsClientId=cl)

        rig.world.on_pre_step(pull)
        with BioTac("spi+tcp://rig:0") as dev:
            rig.scene.gripper.jaw.drive(-0.04, 8.0)
            for _ in range(150):
                dev.read_frames()
            hold = np.concatenate([dev.read_frames()[0].pac_pa for _ in range(50)])
            drag["v"] = -0.02
            slide = np.concatenate([dev.read_frames()[0].pac_pa for _ in range(50)])
    return float(hold.std()), float(slide.std())


def test_slip_over_texture_shows_in_pac(monkeypatch: pytest.MonkeyPatch) -> None:
    """Sliding over rough wood makes the AC pressure vibrate far above the sensor's noise; smooth steel hardly."""
    wood_hold, wood_slide = pac_while_sliding("rigid_block", monkeypatch)
    _, steel_slide = pac_while_sliding("dummy", monkeypatch)
    assert wood_hold < 2.0  # at rest: the sensor's own noise (2 counts × 0.37 Pa)
    assert wood_slide > 10 * wood_hold and wood_slide > 10 * steel_slide


def test_hot_object_warms_the_finger(monkeypatch: pytest.MonkeyPatch) -> None:
    """The other direction: steel at 60 °C, above the heated finger's ~35 °C, warms the core (TDC up, TAC below
    mid-scale, i.e. a positive rate)."""
    rest, pressed, _, _ = squeeze("dummy", "default", 4.0, force_n=10.0, monkeypatch=monkeypatch,
                                  sets=("biotac.object_temperature_c=60.0",))
    assert np.mean([f.tdc_c for f in pressed[-50:]]) - np.mean([f.tdc_c for f in rest]) > 0.01
    assert np.mean([f.tac_c_s for f in pressed[-200:]]) - np.mean([f.tac_c_s for f in rest]) > 0.003
    assert np.mean([f.raw_tac for f in pressed[-200:]]) < np.mean([f.raw_tac for f in rest])

