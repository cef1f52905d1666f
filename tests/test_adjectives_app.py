"""``touchstack run adjectives`` end to end on the rig (biotac-explore), kept small: five objects, two trials each, a
0.5 s Hold, 2 cm slides and the small HMM grid. One run (module fixture) feeds every assertion: the report and figure are written,
the EPs happened on the rig in the seed's order with the seed's timing on device time, and the physics shows in the
recordings (a foam block squeezes deeper than a steel one; the slides move the hand down their length)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from touchstack.apps import adjectives as app
from touchstack.apps.cli import build_parser
from touchstack.control import exploration as ex

OBJECTS = ["steel_block", "glass_block", "wood_block", "foam_block", "denim_pad"]
# ten trials are the fewest the object-wise evaluation can score (five objects, two trials each): about 3 minutes on
# a quiet 2-core machine, 6 or more when other rigs share it, so this module has its own timeout
pytestmark = pytest.mark.timeout(1200)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("adjectives")
    args = build_parser().parse_args(["run", "adjectives", "--objects", *OBJECTS, "--trials-per-object", "2",
                                      "--hold-s", "0.5", "--slide-m", "0.02", "--hmm-grid", "small", "--seed", "3", "--out", str(out),
                                      "--json", str(out / "result.json")])
    assert args.func(args) == 0
    return out


def test_report_and_figure_are_written(run_dir: Path) -> None:
    res = json.loads((run_dir / "result.json").read_text())
    assert res["trials"] == 10 and res["failed_trials"] == 0, res["trial_rows"]
    # adjectives with >= 2 positive and >= 3 negative objects among the five
    assert res["adjectives"] == ["compressible", "cool", "slippery", "smooth", "soft"]
    for kind in ("static", "dynamic", "combined", "mkl"):
        m = res["means"][kind]
        assert all(0.0 <= m[k] <= 1.0 for k in ("precision", "recall", "f1"))
    report = (run_dir / "report.md").read_text()
    assert "| mkl |" in report and "| soft |" in report and "fig8_static_pca.png" in report
    assert (run_dir / "fig8_static_pca.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(res["pca"]["objects"]) == 5


def test_the_eps_ran_in_order_on_device_time(run_dir: Path) -> None:
    trials = app.load_recordings(run_dir / "recordings.npz")
    for t in trials:
        st = t.rec.state
        dt = float(np.median(np.diff(t.rec.t_s)))
        assert dt == pytest.approx(0.01, abs=1e-6)  # resampled to 100 Hz on the servo's clock
        order = [s for i, s in enumerate(st) if i == 0 or st[i - 1] != s]
        assert [s for s in order if s in ex.EP_STATES] == list(ex.EP_STATES), (t.obj, order)
        assert order.index("TAP_CLOSE") < order.index(ex.SQUEEZE)
        # the controller steps on each BioTac frame; they reach the app at 50-70 Hz of physics time, with gaps up to
        # ~0.2 s when the host falls behind, so a state ends at the first frame past its deadline
        late_s = 0.25
        assert 0.5 - 0.02 <= np.sum(st == ex.HOLD) * dt <= 0.5 + late_s
        z = t.rec.height_m
        for ep, speed in ((ex.SLOW_SLIDE, 0.01), (ex.FAST_SLIDE, 0.025)):
            seg = z[st == ep]
            # the hand goes down the slide's 2 cm (the arm's position loop lags a little)
            assert 0.015 < seg[0] - seg.min() < 0.0225, (t.obj, ep, seg[0], seg.min())
            assert 0.02 / speed + 0.3 - 0.02 <= np.sum(st == ep) * dt <= 0.02 / speed + 0.3 + late_s
        pdc = t.rec.frames[:, :, 0] - t.rec.frames[: t.rec.n_precontact, :, 0].mean(axis=0)
        sq = st == ex.SQUEEZE
        peak = pdc[sq].max(axis=0)
        # the larger finger reaches the PDC set point; the other touches too (the floor's friction lets the two
        # differ when the object is not perfectly centred). Resampled linearly onto 100 Hz of servo time, the peak
        # frame can fall between grid points: up to one frame's rise (~5-8 counts on the soft objects) is lost
        assert peak.max() >= 150.0 - 10 and peak.min() > ex.ExploreConfig().contact_counts, (t.obj, peak)


def test_compliance_shows_in_the_squeeze(run_dir: Path) -> None:
    trials = app.load_recordings(run_dir / "recordings.npz")
    depth = {o: np.mean([t.rec.squeeze_depth_m for t in trials if t.obj == o]) for o in OBJECTS}
    assert depth["foam_block"] > 5 * depth["steel_block"]
    assert depth["foam_block"] > depth["denim_pad"] > depth["glass_block"]
