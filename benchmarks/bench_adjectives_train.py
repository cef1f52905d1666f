"""Training all seed-001 adjective classifiers on the whole published PHAC-2 training set (phac2_train.npz).

Done-when: the full training (24 adjectives x static/dynamic/combined/MKL, every hyperparameter by object-wise CV:
6 kernels (a in quarters + the alignment weight) x 9 C x 16 seed-rule validation splits = 864 SVM fits per adjective,
scalers and kernels refitted per split, then the refits) takes under 10 minutes on this 2-core machine. Reported as wall time and as a ratio against a baseline measured in the same run: one plain
linear SVM fit (sklearn SVC, precomputed linear kernel, C = 1, balanced weights) on one adjective's whole training
set, i.e. how many plain SVM fits the full training costs. The load average is printed because other jobs share the
machine's cores and slow both numbers alike.

Run: ``/work/venv/bin/python benchmarks/bench_adjectives_train.py [--jobs 2] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

DATA = Path("/work/shared/data/phac2/phac2_train.npz")
BUDGET_S = 600.0


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}, "
            f"load average {load:.1f}")


def baseline_fit_s(data: dict, repeats: int = 15) -> float:
    """Median wall time of one plain SVM fit on one adjective's full training set (530 trials x 204 features)."""
    from sklearn.svm import SVC

    from touchstack.perception.adjectives import Scaler

    d = data["hard"]
    s, dy = Scaler.fit(d.static, True)(d.static), Scaler.fit(d.dynamic, False)(d.dynamic)
    k = s @ s.T / np.mean(np.sum(s * s, axis=1)) + dy @ dy.T / np.mean(np.sum(dy * dy, axis=1))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        SVC(kernel="precomputed", C=1.0, class_weight="balanced").fit(k, d.labels)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def fits_per_adjective() -> int:
    """CV fits of the default TrainConfig (the refits, four per adjective, are left out)."""
    from touchstack.perception import adjectives as ad

    cfg = ad.TrainConfig()
    kernels = sorted({a for k in ad.KINDS for a in ad.a_values(k, cfg)})
    splits = cfg.n_splits if cfg.validation == "seed_rule" else max(2, cfg.n_splits)
    return len(kernels) * len(cfg.c_grid) * splits * max(1, cfg.n_repeats)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--out", type=Path, help="also save the trained models here (a `touchstack adjectives` model dir)")
    args = ap.parse_args()

    from touchstack.perception import adjectives as ad

    start_machine = machine()
    data = ad.load_feature_file(DATA)
    base_before = baseline_fit_s(data)
    cpu0 = resource.getrusage(resource.RUSAGE_SELF).ru_utime
    t0 = time.perf_counter()
    models = {m.adjective: m for m in ad.train_all(data, ad.TrainConfig(), n_jobs=args.jobs)}
    wall = time.perf_counter() - t0
    cpu_main = resource.getrusage(resource.RUSAGE_SELF).ru_utime - cpu0
    base_after = baseline_fit_s(data)
    if args.out:
        ad.save_models(args.out, {a: models[a] for a in data}, meta={
            "features": str(DATA), "features_sha256": ad.file_digest(DATA), "train_wall_s": wall,
            "config": {"n_splits": ad.TrainConfig().n_splits, "seed": ad.TrainConfig().seed}})
    base = statistics.mean([base_before, base_after])
    res = {
        "machine_start": start_machine, "machine_end": machine(), "jobs": args.jobs,
        "adjectives": len(models), "classifiers_per_adjective": len(ad.KINDS),
        "train_wall_s": wall, "budget_s": BUDGET_S, "within_budget": wall < BUDGET_S,
        "baseline_single_svm_fit_s": base, "baseline_before_s": base_before, "baseline_after_s": base_after,
        "ratio_train_over_single_fit": wall / base, "main_process_cpu_s": cpu_main,
        "svm_fits_per_adjective": fits_per_adjective(),
    }
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        print(f"machine: {res['machine_start']}  (end: {res['machine_end']})")
        print(f"baseline: one plain SVM fit on 530 x 204 = {base * 1e3:.1f} ms "
              f"(median of 15, before {base_before * 1e3:.1f} / after {base_after * 1e3:.1f} ms)")
        print(f"full training: {len(models)} adjectives x {len(ad.KINDS)} classifiers "
              f"({res['svm_fits_per_adjective']} CV fits each), jobs={args.jobs}: "
              f"{wall:.1f} s wall = {wall / base:.0f} x the single fit; budget {BUDGET_S:.0f} s -> "
              f"{'PASS' if wall < BUDGET_S else 'FAIL'}")
    return 0 if wall < BUDGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
