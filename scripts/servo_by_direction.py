#!/usr/bin/env python3
"""The servos' lag and load by the direction the target moves, recording against replays
(crates/sim/CALIBRATION.md, "The backdriven gearbox").

    python3 scripts/servo_by_direction.py REC [--plans 1-6] R.parquet [R2.parquet ...]

Over steps 3-99 of every episode that has a replay in the first file: per actuator, the median
lag (target − present, in Present Position counts) and the median load in its closing sense
(counts; positive = the servo pulls the tendon), for the states where the target closes (it
moved up by more than half a count since the state before), holds, or opens; and the least-squares
fit lag = a + b·load + c·Δtarget. Printed for the recording, then for each replay file;
`--plans A-B` keeps the episodes of those plans only.
"""
import sys
import numpy as np
import pandas as pd

# Present Position counts per normalised unit: actuator.normalized_travel (0.75 turn, measured
# from the recordings' quantum) × counts_per_turn, as in crates/sim/config/default.toml
COUNTS = 0.75 * 4096
CLOSING_SIGN = {1: -1, 2: 1}  # the recorded sign of each actuator's closing effort


def states(d, ids):
    d = d[d.episode.isin(ids)].copy()
    d['t'] = d.groupby('episode').cumcount()
    return d[(d.t >= 3) & (d.t < 100)]


def report(name, d):
    for k in (1, 2):
        lag = (d[f'target_pos_{k}'] - d[f'actuator_pos_{k}']).values * COUNTS
        load = d[f'actuator_load_{k}'].values
        step = d.groupby('episode')[f'target_pos_{k}'].diff().values * COUNTS
        ok = np.isfinite(step)
        X = np.c_[np.ones(ok.sum()), load[ok], step[ok]]
        a, b, c = np.linalg.lstsq(X, lag[ok], rcond=None)[0]
        parts = []
        for label, m in (('closing', step > 0.5), ('holding', np.abs(step) <= 0.5), ('opening', step < -0.5)):
            m &= ok
            parts.append(f'{label} lag {np.median(lag[m]):+.2f} load {np.median(CLOSING_SIGN[k] * load[m]):+.1f}')
        print(f'{name:14s} actuator {k}: ' + ' | '.join(parts)
              + f' | lag = {a:+.2f} {b:+.4f}·load {c:+.3f}·Δtarget')


def main():
    usage = 'usage: servo_by_direction.py REC [--plans A-B] R.parquet [R2.parquet ...]'
    if len(sys.argv) < 2:
        sys.exit(usage)
    args = sys.argv[2:]
    real = pd.read_csv(sys.argv[1])
    if args[:1] == ['--plans']:
        try:
            lo, hi = map(int, args[1].split('-'))
        except (IndexError, ValueError):
            sys.exit(f'--plans wants a range of plan numbers such as 1-6\n{usage}')
        real = real[real.plan.between(lo, hi)]
        args = args[2:]
        if real.empty:
            sys.exit(f'no recorded episode of plans {lo}-{hi} in {sys.argv[1]}')
    sims = [(f.split('/')[-1], pd.read_parquet(f)) for f in args]
    ids = set(real.episode) & (set(sims[0][1].episode) if sims else set(real.episode))
    report('recording', states(real, ids))
    for name, s in sims:
        report(name, states(s, ids))


if __name__ == '__main__':
    main()
