"""Our forest inside scikit-learn's cross-validation by group, on the real OpenHand recordings."""

import time
from pathlib import Path

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.model_selection import GroupKFold, cross_val_score

import proprio

# The shared data sits beside the checkout: <root>/../shared (CI lays a copy there too).
OPENHAND = Path(__file__).resolve().parents[3].parent / "shared/data/openhand/train.csv.gz"

W, STRIDE, STEPS = 50, 10, 100


def stats_windows(ds, plans):
    """Windows of statistics of the first STEPS states of every episode of `plans`, each
    episode zero-referenced to its first state: mean, std, min, max and last - first of each
    channel. Returns X, y (labels) and groups (plans)."""
    X, y, groups = [], [], []
    plan_of = ds.meta("plan")
    for i, (label, plan) in enumerate(zip(ds.labels, plan_of)):
        if int(plan) not in plans:
            continue
        states = ds.episode(i)[:STEPS]
        states = states - states[0]
        for s in range(0, len(states) - W + 1, STRIDE):
            win = states[s : s + W]
            X.append(
                np.concatenate(
                    [win.mean(0), win.std(0), win.min(0), win.max(0), win[-1] - win[0]]
                )
            )
            y.append(label)
            groups.append(plan)
    return np.array(X), np.array(y), np.array(groups)


@pytest.mark.skipif(not OPENHAND.exists(), reason=f"no shared OpenHand data at {OPENHAND}")
def test_random_forest_in_cross_val_score_with_group_k_fold_on_openhand():
    t0 = time.perf_counter()
    ds = proprio.read(
        OPENHAND,
        episode="episode",
        label="object",
        angles="actuator_pos_1,actuator_pos_2",
        torques="actuator_load_1,actuator_load_2",
        groups="plan",
    )
    assert len(ds) == 1450 and ds.classes == ["crescent", "cyl20", "cyl30", "ellipse", "obj", "sqr"]
    X, y, groups = stats_windows(ds, plans={1, 2, 3})
    assert X.shape[1] == 20 and sorted(set(groups)) == ["1", "2", "3"]
    cv = GroupKFold(n_splits=3)
    # Balanced accuracy: cyl30 is half of the windows, which a constant answer would score in
    # accuracy; balanced, chance is 1/6 (six objects). Each fold holds out one whole plan.
    score = dict(groups=groups, cv=cv, scoring="balanced_accuracy")
    ours = cross_val_score(proprio.RandomForest(n_estimators=50, random_state=0), X, y, **score)
    theirs = cross_val_score(RandomForestClassifier(n_estimators=50, random_state=0), X, y, **score)
    assert ours.shape == (3,)
    assert ours.mean() > 1 / 6 + 0.03, ours
    # The same algorithm on the same folds scores as scikit-learn's forest.
    assert abs(ours.mean() - theirs.mean()) < 0.05, (ours, theirs)
    print(f"OpenHand plans 1-3: {len(X)} windows, ours {ours.round(3)}, sklearn {theirs.round(3)},"
          f" {time.perf_counter() - t0:.1f} s")
