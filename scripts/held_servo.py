#!/usr/bin/env python3
"""The servos while they hold, recording against replays (crates/sim/CALIBRATION.md, "Sensor
noise where the servo holds, and the gearbox's breakaway friction").

    python3 scripts/held_servo.py REC R.parquet [R2.parquet ...]

Over steps 3-99 of every episode that has a replay in the first file, the held states of each
actuator: its target has not moved (by half a count or more) for 2 steps or more and its lag
(target − present) exceeds 3 Present Position counts. For plans 1-6 and plan 7: the share of held
states whose position reads the same count as the state before ("still") and the share one count
or more closed ("forward"), and the median load per count of lag; printed for the recording, then
for each replay.
"""
import sys
import numpy as np
import pandas as pd

# Present Position counts per normalised unit: actuator.normalized_travel (0.75 turn) × 4096
COUNTS = 0.75 * 4096
CLOSING_SIGN = {1: -1, 2: 1}  # the recorded sign of each actuator's closing effort
HELD_STEPS = 2  # as calibrate::HELD_STEPS


def held(d, k):
    d = d.copy()
    d['t'] = d.groupby('episode').cumcount()
    step = d.groupby('episode')[f'target_pos_{k}'].diff() * COUNTS
    moved = (step.abs() >= 0.5) | step.isna()
    run = moved.groupby(d.episode).cumsum()
    d['age'] = d.groupby([d.episode, run]).cumcount()
    d['lag'] = (d[f'target_pos_{k}'] - d[f'actuator_pos_{k}']) * COUNTS
    d['load'] = CLOSING_SIGN[k] * d[f'actuator_load_{k}']
    d['dpos'] = d.groupby('episode')[f'actuator_pos_{k}'].diff() * COUNTS
    return d[(d.t >= 3) & (d.t < 100) & (d.age >= HELD_STEPS) & (d.lag > 3)]


def report(name, d):
    parts = []
    for k in (1, 2):
        h = held(d, k)
        for label, plans in (('plans 1-6', range(1, 7)), ('plan 7', (7,))):
            x = h[h.plan.isin(plans)]
            parts.append(f'a{k} {label}: still {(x.dpos.abs() < 0.5).mean():.2f} forward {(x.dpos >= 0.5).mean():.2f}'
                         f' load/lag {(x.load / x.lag).median():.2f} (n {len(x)})')
    print(f'{name:14s} ' + ' | '.join(parts))


def main():
    if len(sys.argv) < 3:
        sys.exit('usage: held_servo.py REC R.parquet [R2.parquet ...]')
    real = pd.read_csv(sys.argv[1])
    sims = [(f.split('/')[-1], pd.read_parquet(f)) for f in sys.argv[2:]]
    for _, s in sims:
        s['plan'] = s['plan'].astype(int)
    ids = set(real.episode) & set(sims[0][1].episode)
    report('recording', real[real.episode.isin(ids)])
    for name, s in sims:
        report(name, s[s.episode.isin(ids)])


if __name__ == '__main__':
    main()
