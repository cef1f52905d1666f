"""``touchstack adjectives``: train/evaluate round trip on a subset of phac2_train.npz, the --json schema, raw-check."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from touchstack.apps.cli import main
from touchstack.perception import adjectives as ad

PHAC2 = Path("/work/shared/data/phac2/phac2_train.npz")
RAW = Path("/work/shared/data/biotac_penn")


@pytest.fixture(scope="module")
def split_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A train and a test file in phac2_train.npz's layout, split object-wise by the seed's rule."""
    data = ad.load_feature_file(PHAC2)
    rng = np.random.default_rng(5)
    names = ("soft", "metallic", "sticky")
    train, test = {}, {}
    for a in names:
        tr, te = ad.seed_split(data[a].labels, data[a].object_ids, rng)
        train[a], test[a] = data[a].subset(tr), data[a].subset(te)
    d = tmp_path_factory.mktemp("adj")
    ad.save_feature_file(d / "train.npz", train)
    ad.save_feature_file(d / "test.npz", test)
    return d / "train.npz", d / "test.npz"


def test_train_then_evaluate_json(split_files: tuple[Path, Path], tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    train, test = split_files
    assert main(["adjectives", "train", "--features", str(train), "--out", str(tmp_path / "m"),
                 "--splits", "2", "--jobs", "1"]) == 0
    meta = json.loads((tmp_path / "m" / "models.json").read_text())["meta"]
    assert meta["features_sha256"] == ad.file_digest(train) and meta["config"]["n_splits"] == 2
    capsys.readouterr()
    assert main(["adjectives", "evaluate", "--model", str(tmp_path / "m"), "--features", str(test), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["means"]) == {"static", "dynamic", "combined", "mkl"}
    for k, v in out["means"].items():
        assert set(v) == {"precision", "recall", "f1"} and all(0.0 <= x <= 1.0 for x in v.values()), k
    assert set(out["per_adjective"]) == {"soft", "metallic", "sticky"}
    assert set(out["per_adjective"]["soft"]["mkl"]) == {"precision", "recall", "f1"}
    assert out["averaged_over"] == ["soft", "metallic"]
    assert out["seed_table8"]["mkl"]["f1"] == 0.77
    assert "warning" not in out
    # the means are the plain average of the per-adjective scores the seed averages
    assert out["means"]["static"]["f1"] == pytest.approx(
        np.mean([out["per_adjective"][a]["static"]["f1"] for a in ("soft", "metallic")]))
    # the table form prints both our means and the seed's Table 8
    assert main(["adjectives", "evaluate", "--model", str(tmp_path / "m"), "--features", str(test)]) == 0
    text = capsys.readouterr().out
    assert "seed P" in text and "sticky*" in text and "0.77" in text
    # evaluating the training file itself is flagged
    assert main(["adjectives", "evaluate", "--model", str(tmp_path / "m"), "--features", str(train), "--json"]) == 0
    assert "training scores" in json.loads(capsys.readouterr().out)["warning"]


def test_cli_errors_name_the_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["adjectives", "evaluate", "--model", str(tmp_path), "--features", str(PHAC2)]) == 2
    assert "not a model directory" in capsys.readouterr().err
    assert main(["adjectives", "train", "--features", str(tmp_path / "x.npz"), "--out", str(tmp_path / "m")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["adjectives", "train", "--features", str(PHAC2), "--out", str(tmp_path / "m"),
                 "--adjectives", "fluffy"]) == 2
    assert "fluffy" in capsys.readouterr().err


def test_raw_check_classifies_the_five_objects(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["adjectives", "raw-check", "--data", str(RAW), "--folds", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["labels"] == ["bouncy_foam", "cork", "glass_bottle", "hard_rough_foam", "metal_bar"]
    conf = np.array(out["confusion"])
    assert conf.sum() == out["n_trials"] == 74
    assert out["accuracy"] == pytest.approx(np.trace(conf) / conf.sum())
    assert out["accuracy"] >= 0.9  # chance is 0.2
