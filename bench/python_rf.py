#!/usr/bin/env python3
"""proprio's RandomForest from Python against scikit-learn's RandomForestClassifier.

The same windows, the same machine, the same settings (100 trees, max_features="sqrt",
bootstrap, every core: `n_jobs=-1` for scikit-learn, rayon's pool for proprio), one process.
Times `fit` and `predict_proba` (wall clock and CPU time of all threads, data already in memory
as float32 arrays), each the median of `--repeats` runs, and prints the ratios proprio /
scikit-learn (below 1: proprio is faster).

The windows: the OpenHand recordings (`../shared/data/openhand/train.csv.gz`, or `--openhand`),
angles and torques, zero-referenced per episode, w = 50 every 10 steps, flattened (200
features), trained on plans 1-3 and predicted on plans 4-5; without the recordings, simulated
episodes of the paper's objects.

Usage: python3 bench/python_rf.py [--repeats 3] [--openhand FILE] [--trees 100]
"""

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import sklearn
from sklearn.ensemble import RandomForestClassifier

import proprio

ROOT = Path(__file__).resolve().parents[1]


def windows(openhand):
    if openhand.exists():
        ds = proprio.read(
            openhand,
            episode="episode",
            label="object",
            angles="actuator_pos_1,actuator_pos_2",
            torques="actuator_load_1,actuator_load_2",
            groups="plan",
        )
        what = f"OpenHand recordings ({openhand.name})"
        X, y, plan = proprio.windows(ds, 50, 10, groups="plan")
        train = np.isin(plan, ["1", "2", "3"])
    else:
        ds = proprio.simulate("paper", episodes=40, steps=100, seed=0, plans=5)
        what = "simulated episodes (paper objects, 40 each)"
        X, y, plan = proprio.windows(ds, 50, 10, groups="plan")
        train = np.isin(plan, ["0", "1", "2"])
    X = np.ascontiguousarray(X.reshape(len(X), -1), dtype=np.float32)
    return what, X[train], y[train], X[~train], y[~train]


def timed(f):
    t, c = time.perf_counter(), time.process_time()
    out = f()
    return out, time.perf_counter() - t, time.process_time() - c


def bench(makers, Xtr, ytr, Xte, repeats):
    """Times each maker's fit and predict_proba, `repeats` rounds, the makers taking turns
    within a round (so that both see the same load); returns the medians per maker."""
    runs = {name: dict(fit=[], fit_cpu=[], pred=[], pred_cpu=[]) for name in makers}
    last = {}
    for _ in range(repeats):
        for name, make in makers.items():
            model = make()
            _, s, c = timed(lambda: model.fit(Xtr, ytr))
            runs[name]["fit"].append(s)
            runs[name]["fit_cpu"].append(c)
            probs, s, c = timed(lambda: model.predict_proba(Xte))
            runs[name]["pred"].append(s)
            runs[name]["pred_cpu"].append(c)
            last[name] = (model, probs)
    out = {}
    for name, r in runs.items():
        out[name] = {k: statistics.median(v) for k, v in r.items()}
        out[name]["model"], out[name]["probs"] = last[name]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--trees", type=int, default=100)
    ap.add_argument(
        "--openhand", type=Path, default=ROOT.parent / "shared/data/openhand/train.csv.gz"
    )
    a = ap.parse_args()
    what, Xtr, ytr, Xte, yte = windows(a.openhand)
    load = os.getloadavg()[0]
    print(f"{what}: {len(Xtr)} training windows, {len(Xte)} test windows, {Xtr.shape[1]} features")
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
        f"proprio {proprio.__version__}, scikit-learn {sklearn.__version__}, "
        f"numpy {np.__version__}; {a.trees} trees, median of {a.repeats}"
    )
    r = bench(
        {
            "proprio": lambda: proprio.RandomForest(
                n_estimators=a.trees, max_features="sqrt", random_state=0
            ),
            "sklearn": lambda: RandomForestClassifier(
                n_estimators=a.trees, max_features="sqrt", n_jobs=-1, random_state=0
            ),
        },
        Xtr, ytr, Xte, a.repeats,
    )  # fmt: skip
    ours, theirs = r["proprio"], r["sklearn"]
    print(f"load average (1 min) before: {load:.2f}, after: {os.getloadavg()[0]:.2f}")
    print(f"{'':16} {'proprio':>10} {'sklearn':>10} {'ratio':>7}")
    for key, name in [
        ("fit", "fit wall s"),
        ("fit_cpu", "fit CPU s"),
        ("pred", "predict wall s"),
        ("pred_cpu", "predict CPU s"),
    ]:
        print(f"{name:16} {ours[key]:10.3f} {theirs[key]:10.3f} {ours[key] / theirs[key]:7.2f}")
    for name, r in [("proprio", ours), ("sklearn", theirs)]:
        acc = np.mean(r["model"].classes_[r["probs"].argmax(axis=1)] == yte)
        print(f"accuracy of single windows on the held-out plans, {name}: {acc:.3f}")


if __name__ == "__main__":
    main()
