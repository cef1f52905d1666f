"""``touchstack adjectives``: seed 001's haptic adjective classifiers on PHAC-2-layout feature files.

  train      --features FILE.npz --out MODEL_DIR   every hyperparameter by object-wise CV inside FILE
  evaluate   --model MODEL_DIR --features FILE.npz [--json]   P/R/F1 per adjective and means, beside the seed's Table 8
  nested     --features FILE.npz [--repeats N] [--json]       generalisation estimate: outer seed-rule object splits
             carved out of FILE, trained on the rest (inner CV only), scored on the held-out objects
  raw-check  --data DIR [--json]   five-object classification from static features of the raw BioTac recordings
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

MEAN_KEYS = ("precision", "recall", "f1")


def register(sub: Any) -> None:
    p = sub.add_parser("adjectives", help="haptic adjective classifiers (seed 001) on PHAC-2 feature files",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    s = p.add_subparsers(dest="adjectives_cmd", metavar="ACTION")

    t = s.add_parser("train", help="train static/dynamic/combined/MKL SVMs per adjective")
    t.add_argument("--features", required=True, type=Path, help="feature file in phac2_train.npz's key layout")
    t.add_argument("--out", required=True, type=Path, help="model directory to write")
    _common(t)
    t.set_defaults(func=cmd_train)

    e = s.add_parser("evaluate", help="score a trained model on a feature file")
    e.add_argument("--model", required=True, type=Path)
    e.add_argument("--features", required=True, type=Path)
    e.add_argument("--json", action="store_true", help="print JSON instead of tables")
    e.set_defaults(func=cmd_evaluate)

    n = s.add_parser("nested", help="object-wise nested generalisation estimate inside one feature file")
    n.add_argument("--features", required=True, type=Path)
    n.add_argument("--repeats", type=int, default=3, help="outer splits (default 3)")
    n.add_argument("--outer-seed", type=int, default=1000)
    n.add_argument("--json", action="store_true")
    n.add_argument("--out", type=Path, help="also write the full JSON result here")
    _common(n)
    n.set_defaults(func=cmd_nested)

    r = s.add_parser("raw-check", help="classify the five raw-recording objects with trials held out")
    r.add_argument("--data", type=Path, default=Path("/work/shared/data/biotac_penn"),
                   help="folder of biotac_penn *.npz files (default: the shared data folder)")
    r.add_argument("--folds", type=int, default=5, help="CV folds over trials (with --hold-out trial)")
    r.add_argument("--hold-out", choices=("trial", "setpoint"), default="trial",
                   help="hold out trials (stratified k-fold) or a whole PDC set point (leave one of 100/150/200 out)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--dynamic", action="store_true",
                   help="classify with the HMM (dynamic) features instead of the static ones (slower)")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_raw_check)

    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="parallel processes")
    p.add_argument("--splits", type=int, default=None, help="seed-rule validation splits per adjective (default 8)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the validation splits")
    p.add_argument("--adjectives", default=None, help="comma-separated subset (default: all in the file)")


def _config(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from touchstack.perception.adjectives import TrainConfig

    kw: dict[str, Any] = {"seed": args.seed}
    if args.splits is not None:
        if args.splits < 1:
            raise ValueError("--splits must be at least 1")
        kw["n_splits"] = args.splits
    return TrainConfig(**kw)


def _fail(cmd: str, e: Exception) -> int:
    print(f"touchstack adjectives {cmd}: error: {e}", file=sys.stderr)
    return 2


def _load(path: Path, adjectives: str | None = None):  # type: ignore[no-untyped-def]
    from touchstack.perception.adjectives import load_feature_file

    data = load_feature_file(path)
    if adjectives:
        want = [a.strip() for a in adjectives.split(",") if a.strip()]
        unknown = [a for a in want if a not in data]
        if unknown:
            raise KeyError(f"adjective(s) {unknown} not in {path}; it has {sorted(data)}")
        data = {a: data[a] for a in want}
    return data


def cmd_train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from touchstack.perception import adjectives as ad

    try:
        data = _load(args.features, args.adjectives)
        cfg = _config(args)
    except (OSError, ValueError, KeyError) as e:
        return _fail("train", e)
    t0 = time.perf_counter()
    models = {}
    with tqdm(total=len(data), desc="adjectives", unit="adj", file=sys.stderr) as bar:
        for m in ad.train_all(data, cfg, n_jobs=args.jobs):
            models[m.adjective] = m
            bar.set_postfix_str(m.adjective)
            bar.update()
    models = {a: models[a] for a in data}  # file order
    wall = time.perf_counter() - t0
    ad.save_models(args.out, models, meta={
        "features": str(args.features), "features_sha256": ad.file_digest(args.features),
        "config": {"c_grid": cfg.c_grid, "a_grid": cfg.a_grid, "thresholds": cfg.thresholds,
                   "n_splits": cfg.n_splits, "seed": cfg.seed},
        "train_wall_s": wall})
    print(f"trained {len(models)} adjectives x {len(ad.KINDS)} classifiers in {wall:.1f} s -> {args.out}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from touchstack.perception import adjectives as ad

    try:
        models, meta = ad.load_models(args.model)
        data = _load(args.features)
        res = ad.evaluate(models, data)
    except (OSError, ValueError, KeyError) as e:
        return _fail("evaluate", e)
    ref = ad.seed_reference()["table8"]
    if meta.get("features_sha256") and meta["features_sha256"] == ad.file_digest(args.features):
        res["warning"] = "evaluated on the model's own training file: these are training scores, not generalisation"
    res["seed_table8"] = ref
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    print_report(res, ref)
    return 0


def print_report(res: dict, ref: dict) -> None:
    kinds = list(res["means"])
    head = f"{'adjective':<13}" + "".join(f"{k:>21}" for k in kinds)
    print(head)
    print(f"{'':<13}" + "".join(f"{'P    R    F1':>21}" for _ in kinds) + "   trials (+)")
    for a, row in res["per_adjective"].items():
        mark = "*" if a not in res["averaged_over"] else " "
        cells = "".join(f"{row[k]['precision']:>9.2f}{row[k]['recall']:>6.2f}{row[k]['f1']:>6.2f}" for k in kinds)
        print(f"{a + mark:<13}{cells}   {row['n_trials']} ({row['n_positive_trials']})")
    print(f"* left out of the means, as in the seed ({len(res['averaged_over'])} adjectives averaged)\n")
    print(f"{'classifier':<11}{'ours P':>8}{'R':>6}{'F1':>6}   {'seed P':>7}{'R':>6}{'F1':>6}")
    for k in kinds:
        o, s = res["means"][k], ref.get(k, {})
        print(f"{k:<11}{o['precision']:>8.2f}{o['recall']:>6.2f}{o['f1']:>6.2f}   "
              f"{s.get('precision', float('nan')):>7.2f}{s.get('recall', float('nan')):>6.2f}"
              f"{s.get('f1', float('nan')):>6.2f}")
    if res.get("warning"):
        print(f"\nwarning: {res['warning']}")


def cmd_nested(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from touchstack.perception import adjectives as ad

    try:
        data = _load(args.features, args.adjectives)
        cfg = _config(args)
        if args.repeats < 1:
            raise ValueError("--repeats must be at least 1")
    except (OSError, ValueError, KeyError) as e:
        return _fail("nested", e)
    t0 = time.perf_counter()
    with tqdm(total=args.repeats * len(data), desc="outer splits x adjectives", file=sys.stderr) as bar:
        res = ad.nested_evaluate(data, args.repeats, args.outer_seed, cfg, args.jobs,
                                 on_result=lambda r, a: bar.update())
    res["wall_s"] = time.perf_counter() - t0
    res["seed_table8"] = ad.seed_reference()["table8"]
    if args.out:
        args.out.write_text(json.dumps(res, indent=1))
    if args.json:
        print(json.dumps({k: v for k, v in res.items() if k != "repeats"} | {
            "per_repeat_means": [r["means"] for r in res["repeats"]]}, indent=1))
        return 0
    last = res["repeats"][-1]
    print(f"nested object-wise estimate from {args.features} ({args.repeats} outer splits, "
          f"{res['wall_s']:.0f} s); last split per adjective:")
    print_report(last, res["seed_table8"])
    print(f"\nmean F1 over {args.repeats} outer splits (sd over splits):")
    for k, v in res["means"].items():
        print(f"  {k:<9} P {v['precision']:.3f}  R {v['recall']:.3f}  F1 {v['f1']:.3f}  "
              f"(sd {res['f1_sd_over_repeats'][k]:.3f})   seed F1 {res['seed_table8'][k]['f1']:.2f}")
    print("note: the published dynamic features come from HMMs trained on the file's own positives, so objects held\n"
          "out here were seen by those HMMs: dynamic/combined/MKL estimates are optimistic, static ones are not.")
    return 0


def cmd_raw_check(args: argparse.Namespace) -> int:
    from touchstack.perception import biotac_objects as bo

    try:
        trials = bo.load_biotac_penn(args.data)
        if args.dynamic:
            if args.hold_out != "trial":
                raise ValueError("--dynamic supports --hold-out trial only")
            res = bo.classify_objects_dynamic(trials, folds=args.folds, seed=args.seed)
        else:
            res = bo.classify_objects(trials, folds=args.folds, seed=args.seed, hold_out=args.hold_out)
    except (OSError, ValueError) as e:
        return _fail("raw-check", e)
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    labels = res["labels"]
    feats = res["features"] if "features" in res else f"{res['n_features']} static features"
    print(f"{res['n_trials']} trials of {len(labels)} objects from {args.data}; {feats} "
          f"({', '.join(res['phases'])}); "
          + (f"{res['folds']}-fold CV over trials, stratified by object" if res["hold_out"] == "trial"
             else f"leave one PDC set point out ({res['folds']} folds)"))
    print(f"accuracy {res['accuracy']:.3f} ({res['n_correct']}/{res['n_trials']})   chance {1 / len(labels):.2f}")
    w = max(len(s) for s in labels)
    print("confusion (rows true, columns predicted):")
    print(" " * (w + 2) + " ".join(f"{s[:6]:>6}" for s in labels))
    for s, row in zip(labels, res["confusion"]):
        print(f"{s:<{w + 2}}" + " ".join(f"{v:>6d}" for v in row))
    return 0
