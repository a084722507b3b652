#!/usr/bin/env python3
"""How far the object comes back when plan 7 winds actuator 1 back (crates/sim/CALIBRATION.md,
"Plan 7's held finger and the routing's band").

    python3 scripts/plan7_return.py REC R.parquet [R2.parquet ...]

Plan 7 closes actuator 1 over steps 16-44 while actuator 2 holds, and winds it back over steps
44-64. Per episode: the object's travel in x over steps 16-44 and its return over 44-64 (mm, in
the travel's direction); printed: the medians over plan 7's episodes of |travel|, the return and
the return's share of the travel, for the recording and for each replay file (its plan-7 episodes).
"""
import sys
import numpy as np
import pandas as pd


def stats(xs):
    a, b = [], []
    for x in xs.values():
        if len(x) >= 65:
            a.append((x[44] - x[16]) * 1000)
            b.append((x[64] - x[44]) * 1000)
    a, b = np.array(a), np.array(b)
    share = -b / np.where(np.abs(a) > 0.1, a, np.nan)
    return np.median(np.abs(a)), np.median(-b * np.sign(a)), np.nanmedian(share)


def main():
    real = pd.read_csv(sys.argv[1])
    r7 = real[real.plan == 7]
    R = {e: g.object_x_m.values for e, g in r7.groupby('episode')}
    print('%-16s travel %.2f mm, return %.2f mm, share %.2f' % (('recording',) + stats(R)))
    for f in sys.argv[2:]:
        s = pd.read_parquet(f)
        S = {e: g.object_x_m.values for e, g in s[s.episode.isin(R)].groupby('episode')}
        print('%-16s travel %.2f mm, return %.2f mm, share %.2f' % ((f.split('/')[-1],) + stats(S)))


if __name__ == '__main__':
    main()
