#!/usr/bin/env python3
"""Where a replayed file differs from the recording in what a classifier sees
(crates/sim/CALIBRATION.md, "Fidelity and transfer").

    python3 scripts/transfer_probe.py REPLAY.parquet [RECORDING.csv.gz]

Reads the first 100 steps of every episode of both files (zero-referenced actuator positions
and loads, the 400 values of the paper's angles-and-torques window), and prints:
  * the late load bias: mean of sim − real over steps 10-99 and all episodes, per actuator;
  * the spread ratio: the across-episode standard deviation of the load, sim / real;
  * the mean zero-referenced load at a few steps, real and sim;
  * a transfer proxy: scikit-learn's balanced random forest (200 trees, 3 seeds) trained on
    the replays and scored (balanced accuracy) on the recording, on all four channels, on the
    positions alone and on the loads alone; and real -> real by plan for the same subsets.
Not the project's protocol (that is `proprio reproduce --only simreal`): one window per
episode and no vote, quick enough to compare configurations.
"""
import sys

import numpy as np
import pandas as pd
from sklearn.ensemble import RandomForestClassifier
from sklearn.metrics import balanced_accuracy_score

CH = ["actuator_pos_1", "actuator_pos_2", "actuator_load_1", "actuator_load_2"]
STEPS = 100


def episodes(df, label):
    df = df.copy()
    df["t"] = df.groupby("episode").cumcount()
    df = df[df.t < STEPS]
    X, y, plan = [], [], []
    for _, e in df.groupby("episode", sort=True):
        if len(e) < STEPS:
            continue
        a = e[CH].to_numpy(float)
        X.append((a - a[0]).T)
        y.append(e[label].iloc[0])
        plan.append(int(e.plan.iloc[0]))
    return np.array(X), np.array(y), np.array(plan)


def forest(Xtr, ytr, Xte, yte, seeds=3):
    acc = []
    for s in range(seeds):
        rf = RandomForestClassifier(200, class_weight="balanced", n_jobs=-1, random_state=s)
        rf.fit(Xtr.reshape(len(Xtr), -1), ytr)
        acc.append(balanced_accuracy_score(yte, rf.predict(Xte.reshape(len(Xte), -1))))
    return float(np.mean(acc))


def main():
    sim_path = sys.argv[1]
    real_path = sys.argv[2] if len(sys.argv) > 2 else "../shared/data/openhand/train.csv.gz"
    real = pd.read_csv(real_path, usecols=["episode", "object", "plan"] + CH)
    sim = pd.read_parquet(sim_path, columns=["episode", "label", "plan"] + CH)
    R, yr, pr = episodes(real, "object")
    S, ys, _ = episodes(sim, "label")
    late = [S[:, c, 10:].mean() - R[:, c, 10:].mean() for c in (2, 3)]
    spread = [S[:, c, 10:].std(0).mean() / R[:, c, 10:].std(0).mean() for c in (2, 3)]
    print(f"episodes: real {len(yr)}, replayed {len(ys)}")
    print(f"late load bias (sim - real, steps 10-99, counts): {late[0]:+.1f} {late[1]:+.1f}")
    print(f"load spread across episodes, sim / real: {spread[0]:.2f} {spread[1]:.2f}")
    steps = [1, 2, 3, 5, 10, 20, 40, 60, 99]
    for c in (2, 3):
        print(f"mean load_{c - 1} - load_{c - 1}(0) at steps {steps}:")
        print("  real", np.round(R[:, c, steps].mean(0)).astype(int).tolist())
        print("  sim ", np.round(S[:, c, steps].mean(0)).astype(int).tolist())
    for name, cs in (("all four", [0, 1, 2, 3]), ("positions", [0, 1]), ("loads", [2, 3])):
        s2r = forest(S[:, cs], ys, R[:, cs], yr)
        r2r = np.mean([forest(R[pr != p][:, cs], yr[pr != p], R[pr == p][:, cs], yr[pr == p], 1)
                       for p in sorted(set(pr))])
        print(f"balanced accuracy, {name}: replays -> real {s2r:.3f}; real -> real by plan {r2r:.3f}")


if __name__ == "__main__":
    main()
