"""Streaming baseline zeroing matches the offline zeroing of seed 001 on a real recording."""

from __future__ import annotations

import numpy as np

from touchstack.perception import haptic_static as hs
from touchstack.perception.biotac_baseline import StreamingBaseline

from biotac_helpers import DATA

TRIAL = "glass_bottle_pdc100_1cm_01"


def test_streaming_equals_offline_zeroing() -> None:
    with np.load(DATA / "glass_bottle.npz") as z:
        f = {k: z[f"{TRIAL}__finger_0__{k}"].astype(float) for k in ("pdc", "pac", "tdc", "tac", "electrodes")}
    signals = hs.FingerSignals(f["pdc"], f["pac"], f["tdc"], f["tac"], f["electrodes"])
    other = hs.FingerSignals(f["pdc"], f["pac"], f["tdc"], f["tac"], f["electrodes"])
    offline = hs.zero_by_precontact(hs.TrialRecording((signals, other)), 300).fingers[0]
    b = StreamingBaseline(300)
    out = [b.add(f["pdc"][k], f["pac"][k], f["tdc"][k], f["tac"][k], f["electrodes"][k]) for k in range(1000)]
    assert all(o is None for o in out[:299]) and b.ready
    for k in range(299, 1000):
        o = out[k]
        assert o is not None
        assert np.isclose(o.pdc, offline.pdc[k]) and np.isclose(o.tac, offline.tac[k]) and o.tdc == offline.tdc[k]
        assert np.allclose(o.pac, offline.pac[k]) and np.allclose(o.electrodes, offline.electrodes[k])
    # zeroed signals sit at zero before contact and PDC rises on contact
    assert abs(np.mean([o.pdc for o in out[299:400]])) < 2
    assert max(o.pdc for o in out[299:]) > 100


def test_missing_samples_are_left_out() -> None:
    b = StreamingBaseline(2)
    assert b.add(10.0, np.array([1.0, np.nan]), 30.0, 5.0, np.array([100.0, np.nan])) is None
    o = b.add(12.0, np.array([3.0, 5.0]), 31.0, np.nan, np.array([np.nan, 50.0]))
    assert o is not None
    assert o.pdc == 1.0 and np.allclose(o.pac, [0.0, 2.0]) and np.isnan(o.tac)
    assert np.allclose(o.electrodes[1], 0.0) and np.isnan(o.electrodes[0])
