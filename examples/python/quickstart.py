"""proprio from Python, in the order of a notebook: simulate, fit, cross-validate by group, vote,
plot.

    pip install ./crates/python matplotlib pandas
    python examples/python/quickstart.py [OUT_DIR]

Runs headless (matplotlib's Agg backend) and writes OUT_DIR/quickstart.png (the vote's
certainty rising step by step), OUT_DIR/episode.png (the simulated hand) and
OUT_DIR/model.proprio (a model file the `proprio` CLI reads: `proprio recognize --model ...`).
"""

import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402
from sklearn.model_selection import GroupKFold, cross_val_score  # noqa: E402
from sklearn.pipeline import make_pipeline  # noqa: E402

import proprio  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)
t0 = time.perf_counter()

# 1. Simulate: the paper's eight objects, 12 episodes each, on 4 pre-defined action plans
#    (episode k of an object runs plan k mod 4, as the paper's recordings do).
ds = proprio.simulate("paper", episodes=12, steps=100, seed=0, plans=4)
print(ds)
print(ds.to_pandas().head(3))  # one row per step, as the Parquet files

# 2. Windows of 50 states every 10 steps (angles and torques, zero-referenced per episode),
#    grouped by action plan.
X, y, plans = proprio.windows(ds, 50, 10, groups="plan")
print(f"windows {X.shape}, {len(set(plans))} plans")

# 3. Cross-validate by group: each fold holds out one whole action plan, as the paper's
#    generalization to sequences never trained on.
pipe = make_pipeline(
    proprio.Preprocessor(filter=2.0, window_features="stats"),  # low-pass, 13×2 statistics
    proprio.RandomForest(n_estimators=100, random_state=0),
)
scores = cross_val_score(pipe, X, y, groups=plans, cv=GroupKFold(n_splits=4))
print(f"single windows, unseen plans: {scores.round(3)} (chance {1 / len(ds.classes):.3f})")

# 4. The majority vote (paper eq. 6) over each held-out episode's windows, for the first fold.
train, test = next(GroupKFold(n_splits=4).split(X, y, plans))
pipe.fit(X[train], y[train])
w = proprio.windows(ds, 50, 10, groups="plan")
right = 0
episodes = sorted(set(w.episodes[test]))
for e in episodes:
    mine = w.episodes == e
    vote = proprio.MajorityVote.of(pipe, X[mine])
    right += vote.prediction == ds.labels[e]
print(f"majority vote on {len(episodes)} held-out episodes: {right / len(episodes):.3f}")

# 5. A recognizer as one model file (shared with the CLI), streaming step by step. (Trained on
#    every episode, so the curves below are of episodes it has seen.)
rec = proprio.Recognizer.train(
    ds,
    proprio.RandomForest(n_estimators=100, random_state=0),
    window=50,
    stride=5,
    filter=2.0,
    window_features="stats",
)
rec.save(out / "model.proprio")
rec = proprio.Recognizer.load(out / "model.proprio")
last = len(ds) - 1
steps = rec.recognize(ds, episode=last)
print(f"episode {ds.ids[last]} ({ds.labels[last]}): recognized as {steps.final}, "
      f"certainty {steps.certainty[-1]:.3f}")

# 6. Plot: the vote's certainty and the newest window's probabilities, step by step.
fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
for e in range(0, len(ds), 12):
    s = rec.recognize(ds, episode=e)
    a.plot(s.step, s.certainty, label=ds.labels[e])
a.set(xlabel="step (10 Hz)", ylabel="certainty of the vote", title="majority vote, streaming")
a.legend(fontsize=7, ncol=2)
for k, name in enumerate(rec.classes):
    b.plot(steps.step, steps.probabilities[:, k], label=name)
b.set(xlabel="step", ylabel="probability", title=f"window probabilities, {ds.labels[last]}")
b.legend(fontsize=7, ncol=2)
fig.tight_layout()
fig.savefig(out / "quickstart.png", dpi=100)
proprio.render(ds, last, out / "episode.png", frames=5)
print(f"wrote {out / 'quickstart.png'}, {out / 'episode.png'}, {out / 'model.proprio'} "
      f"in {time.perf_counter() - t0:.1f} s")
