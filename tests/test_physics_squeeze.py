"""Done-when of issue 3 for the inspection tool: the water bottle's four states, seed after seed, rank the way seed 000
reports, and the output is a pure function of the seed."""

from __future__ import annotations

import json
import math

import pytest

from touchstack.apps.cli import main
from touchstack.emulators.squeeze import squeeze

STATES = ("full_closed", "full_open", "empty_closed", "empty_open")
DURATION_S = 10.0  # the 10 s trial of the issue; open/full creeps longest (rest after 4-7 s at 20 N)


@pytest.fixture(scope="module")
def trials() -> dict[int, dict[str, object]]:
    return {seed: {s: squeeze("water_bottle", s, 20.0, seed=seed, duration_s=DURATION_S) for s in STATES}
            for seed in (0, 1, 2)}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_water_bottle_states_rank_like_seed_000(trials: dict, seed: int) -> None:
    r = trials[seed]
    for s in STATES:
        assert math.isfinite(r[s].first_contact_s), f"{s}: fingers never touched both sides"
        assert math.isfinite(r[s].steady_s), f"{s}: never came to rest"
    dist = {s: r[s].steady_distance_m for s in STATES}
    assert max(dist, key=dist.get) == "full_closed", dist
    assert min(dist, key=dist.get) == "empty_open", dist
    dt = {s: r[s].compression_time_s for s in STATES}
    assert max(dt, key=dt.get) == "full_open", dt
    # all four start from the same undeformed bottle: first contact at its diameter
    firsts = [r[s].first_distance_m for s in STATES]
    assert max(firsts) - min(firsts) < 0.002
    for s in STATES:
        assert abs(r[s].steady_force_n - 20.0) < 1.5, (s, r[s].steady_force_n)


def test_same_seed_identical_and_seeds_differ(trials: dict) -> None:
    again = squeeze("water_bottle", "full_open", 20.0, seed=1, duration_s=DURATION_S)
    ref = trials[1]["full_open"]
    a, b = again.to_json(), ref.to_json()
    a.pop("real_time_factor"), b.pop("real_time_factor")  # wall-clock speed, the only non-simulated field
    assert a == b  # bit-identical arrays and features
    other = trials[2]["full_open"]
    assert other.distance_m != ref.distance_m
    assert other.steady_distance_m != ref.steady_distance_m


def test_cli_json_has_the_contract_fields(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["emulate", "squeeze", "--object", "water_bottle", "--state", "empty_open", "--force", "20",
               "--seed", "0", "--duration", "3", "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("t_s", "distance_m", "force_n", "first_contact_s", "steady_s", "steady_distance_m",
              "steady_force_n", "real_time_factor"):
        assert k in d, k
    assert len(d["t_s"]) == len(d["distance_m"]) == len(d["force_n"]) == 3000
    assert d["t_s"][0] > 0 and d["t_s"][-1] == pytest.approx(3.0)
    assert d["first_contact_s"] < d["steady_s"]


def test_cli_rejects_unknown_state_and_excess_force(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["emulate", "squeeze", "--object", "soda_can", "--state", "empty_closed"]) == 2
    assert "no state 'empty_closed'" in capsys.readouterr().err
    assert main(["emulate", "squeeze", "--object", "water_bottle", "--force", "150"]) == 2
    assert "limit" in capsys.readouterr().err


def test_plot_is_written(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "sq.png"
    assert main(["emulate", "squeeze", "--object", "rigid_block", "--duration", "3", "--plot", str(out)]) == 0
    assert out.stat().st_size > 5000
