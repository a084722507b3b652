#!/usr/bin/env python3
"""The calibration loss of a replay, split by plan set, from `proprio fidelity --json`
(crates/sim/CALIBRATION.md: the loss columns of fits 15-25).

    proprio simulate --replay REC $COLS [--config F] --out R.parquet
    proprio fidelity --real REC --sim R.parquet $COLS --json > R.json
    python3 scripts/fidelity_loss.py REC [--per-object] [--per-plan] R.json [R2.json ...]

For each report: the three terms of `calibrate`'s loss (per-episode mean capped NRMSE + range
term + start offset + sim-only drops, the systematic error, the pose gain error) over plans 1-6
and over plan 7; then the median NRMSE per channel over all pairs and over plan 7, the median
gains, yaw's gain over x's, and the drops. The constants are those of `calibrate.rs`.
`--per-object` averages the per-episode term per object first, then over the objects, as
`calibrate` weighs its fit set (the same number of episodes per object); by default every pair
weighs the same, so the objects with most episodes (cyl30: half of them) weigh most.
`--per-plan` adds a line with the whole loss of each plan on its own.
"""
import csv, gzip, json, sys
import numpy as np

CAP, START_SCALE, START_WEIGHT, RANGE_WEIGHT = 3.0, 0.005, 0.5, 0.5
POSE = ('x', 'y', 'yaw')


def plans_of(rec):
    with gzip.open(rec, 'rt') if rec.endswith('.gz') else open(rec) as f:
        return {r['episode']: int(r['plan']) for r in csv.DictReader(f)}


def terms(r, plan_of, plans, per_object=False):
    P = [p for p in r['pairs'] if plan_of[p['id']] in plans]
    unmatched = [u for u in r['unmatched_real'] if plan_of.get(u) in plans]
    total = 0.0
    by_object = {}
    for p in P:
        v = [min(x, CAP) for x in p['nrmse'] if x is not None]
        mean = sum(v) / len(v) if v else CAP
        sp = [min(abs(b - a) / a, CAP) for a, b in p['ranges'] if a > 0 and np.isfinite(b)]
        span = sum(sp) / len(sp) if sp else CAP
        e = (RANGE_WEIGHT * span + mean + START_WEIGHT * min(p['start_offset'] / START_SCALE, CAP)
             + (1 if p['sim_dropped'] and not p['real_dropped'] else 0))
        total += e
        by_object.setdefault(p['object'], []).append(e)
    total += CAP * len(unmatched)
    per = total / max(1, len(P) + len(unmatched))
    if per_object and by_object:
        # (an unmatched recording has no object here: it counts in the default weighting only)
        per = float(np.mean([np.mean(v) for v in by_object.values()]))
    systematic, gain = [], []
    for o in sorted({p['object'] for p in P}):
        Q = [p for p in P if p['object'] == o]
        s = [min(abs(np.mean(b)), CAP) for i, c in enumerate(r['channels']) if c not in POSE
             for b in [[p['bias'][i] for p in Q if p['bias'][i] is not None]] if b]
        g = [min(abs(1 - np.median(v)), CAP) for i, c in enumerate(r['channels']) if c in POSE
             for v in [[p['gain'][i] for p in Q if p['gain'][i] is not None]] if v]
        if s:
            systematic.append(np.mean(s))
        if g:
            gain.append(np.mean(g))
    return per, np.mean(systematic), np.mean(gain)


def main():
    args = sys.argv[1:]
    per_object, per_plan = '--per-object' in args, '--per-plan' in args
    args = [a for a in args if a not in ('--per-object', '--per-plan')]
    if len(args) < 2:
        sys.exit('usage: fidelity_loss.py REC [--per-object] [--per-plan] R.json [R2.json ...]')
    plan_of = plans_of(args[0])
    for f in args[1:]:
        r = json.load(open(f))
        ch, P = r['channels'], r['pairs']
        parts = []
        for name, plans in (('1-6', {1, 2, 3, 4, 5, 6}), ('7', {7})):
            a, b, c = terms(r, plan_of, plans, per_object)
            parts.append(f"plans {name}: {a:.3f} + {b:.3f} + {c:.3f} = {a + b + c:.3f}")
        med = lambda ps, k, i: np.median([p[k][i] for p in ps if p[k][i] is not None])
        p7 = [p for p in P if plan_of[p['id']] == 7]
        g = [med(P, 'gain', i) for i in range(len(ch))]
        drops = sum(1 for p in P if p['sim_dropped'] and not p['real_dropped'])
        print(f, ' | '.join(parts))
        if per_plan:
            print('   per plan', ' '.join(f'{p}: {sum(terms(r, plan_of, {p}, per_object)):.3f}'
                                      for p in sorted(set(plan_of.values()))))
        print('   NRMSE all', ' '.join(f'{med(P, "nrmse", i):.2f}' for i in range(len(ch))),
              '| plan 7', ' '.join(f'{med(p7, "nrmse", i):.3f}' for i in range(len(ch))))
        print('   gains', ' '.join(f'{c}={x:.2f}' for c, x in zip(ch, g)),
              f'| yaw/x {g[ch.index("yaw")] / g[ch.index("x")]:.2f} | sim-only drops {drops}',
              f'| unmatched {len(r["unmatched_real"])}')


if __name__ == '__main__':
    main()
