"""Model files shared with the CLI both ways, streaming recognition and the majority vote."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import proprio

ROOT = Path(__file__).resolve().parents[3]
W, STRIDE = 20, 5


def cli_binary():
    """The `proprio` binary: $PROPRIO_BIN, or the workspace's debug or release build
    (`cargo build -p proprio`)."""
    if os.environ.get("PROPRIO_BIN"):
        return Path(os.environ["PROPRIO_BIN"])
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "proprio"
        if p.exists():
            return p
    return None


CLI = cli_binary()
needs_cli = pytest.mark.skipif(
    CLI is None, reason="no proprio binary: run `cargo build -p proprio` or set PROPRIO_BIN"
)


def run(*args):
    out = subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    ds = proprio.simulate("cyl20,circle", episodes=10, steps=40, seed=2)
    path = tmp_path_factory.mktemp("data") / "sim.parquet"
    ds.write_parquet(path)
    return ds, path


def python_lines(rec, ds):
    """`proprio recognize`'s CSV, written from the Python recognizer's step outputs with the
    CLI's formats (`{:.6}`)."""
    lines = ["episode,step,predicted,certainty,calibrated"]
    for id_, steps in rec.recognize(ds).items():
        for t, p, c, cal in zip(steps.step, steps.prediction, steps.certainty, steps.calibrated):
            cal = "" if np.isnan(cal) else f"{cal:.6f}"
            lines.append(f"{id_},{t},{p},{c:.6f},{cal}")
    return lines


def assert_same_probabilities(rec, ds, model, data):
    """`proprio recognize --probabilities` writes each step's window probabilities at full
    precision: Python's must be the same floats, bit for bit."""
    out = run("recognize", "--model", model, "--data", data, "--probabilities").splitlines()
    header = out[0].split(",")
    assert header[5:] == [f"p_{c}" for c in rec.classes]
    cli = {}
    for line in out[1:]:
        f = line.split(",")
        cli.setdefault(f[0], []).append([float(v) for v in f[5:]])
    py = {id_: s.probabilities for id_, s in rec.recognize(ds).items()}
    assert sorted(cli) == sorted(py)
    for id_, rows in cli.items():
        np.testing.assert_array_equal(np.array(rows), py[id_])


def python_eval(rec, ds):
    """`proprio eval --json`'s window count and accuracy, and its confusion matrix of the
    episodes' votes, from the Python recognizer."""
    X, y, _ = rec.windows(ds)
    P = rec.predict_proba(X)
    pred = np.asarray(rec.classes, dtype=object)[P.argmax(axis=1)]
    finals = {id_: s.final for id_, s in rec.recognize(ds).items()}
    labels = dict(zip(ds.ids, ds.labels))
    confusion = [
        [sum(labels[i] == a and finals[i] == b for i in ds.ids) for b in rec.classes]
        for a in rec.classes
    ]
    return len(X), float(np.sum(pred == y)) / len(X), confusion


@needs_cli
def test_a_cli_model_file_gives_the_same_numbers_in_python(sim, tmp_path):
    ds, data = sim
    model = tmp_path / "cli.proprio"
    run("train", "--data", data, "--out", model, "--window", W, "--stride", STRIDE,
        "--trees", 10, "--calibration-held-out", 0.3)
    rec = proprio.Recognizer.load(model)
    assert rec.kind == "rf" and rec.window == W and rec.classes == ["circle", "cyl20"]
    assert rec.calibrated, "with 6 held-out episodes the CLI fits a calibrator"
    assert rec.pipeline["stride"] == STRIDE
    assert [n for n, _ in rec.channels] == ["angle_1", "angle_2", "torque_1", "torque_2"]
    # Every step of every episode: the vote's class, certainty and calibrated certainty.
    cli = run("recognize", "--model", model, "--data", data).splitlines()
    assert len(cli) > 100
    assert python_lines(rec, ds) == cli
    assert_same_probabilities(rec, ds, model, data)
    # Single windows: count, accuracy and confusion of `proprio eval`.
    ev = json.loads(run("eval", "--model", model, "--data", data, "--json"))
    n, acc, confusion = python_eval(rec, ds)
    assert ev["windows"]["count"] == n
    assert ev["windows"]["accuracy"] == acc
    assert ev["confusion"] == confusion


@needs_cli
def test_a_python_model_file_gives_the_same_numbers_in_the_cli(sim, tmp_path):
    ds, data = sim
    rf = proprio.RandomForest(n_estimators=10, max_depth=6, random_state=1)
    rec = proprio.Recognizer.train(ds, rf, window=W, stride=STRIDE, filter=2.0)
    assert not rec.calibrated
    model = tmp_path / "py.proprio"
    rec.save(model)
    cli = run("recognize", "--model", model, "--data", data).splitlines()
    assert python_lines(rec, ds) == cli
    assert_same_probabilities(rec, ds, model, data)
    ev = json.loads(run("eval", "--model", model, "--data", data, "--json"))
    n, acc, confusion = python_eval(rec, ds)
    assert (ev["windows"]["count"], ev["windows"]["accuracy"], ev["confusion"]) == (
        n,
        acc,
        confusion,
    )
    # ... and the file reads back in Python as it was written.
    back = proprio.Recognizer.load(model)
    assert back.pipeline == rec.pipeline and back.pipeline["filter"] == "2"
    assert back.pipeline["seed"] == 1 and back.pipeline["class_weight"] == "none"
    X, _, _ = rec.windows(ds)
    np.testing.assert_array_equal(back.predict_proba(X), rec.predict_proba(X))


def test_streamed_probabilities_are_those_of_the_offline_windows_bit_for_bit(sim):
    ds, _ = sim
    rec = proprio.Recognizer.train(
        ds, proprio.RandomForest(n_estimators=10, random_state=0), window=W, filter=2.0
    )
    X, _, _ = rec.windows(ds, stride=1)
    w = rec.windows(ds, stride=1)
    P = rec.predict_proba(X)
    for i in [0, len(ds) - 1]:
        steps = rec.recognize(ds, episode=i)
        mine = w.episodes == i
        np.testing.assert_array_equal(steps.probabilities, P[mine])
        np.testing.assert_array_equal(steps.step, w.starts[mine] + W - 1)
        # The vote over them: eq. 6, the running mean of the probabilities.
        vote = proprio.MajorityVote(rec.classes).add(P[mine])
        assert steps.final == vote.prediction
        assert steps.certainty[-1] == vote.certainty
        # A live stream gives the same, one state at a time.
        stream = rec.stream()
        states = rec._inner.states_of(ds._inner, i)
        outs = [o for o in (stream.push(s) for s in states) if o is not None]
        np.testing.assert_array_equal(np.array([o["probabilities"] for o in outs]), P[mine])
        assert outs[-1]["prediction"] == steps.final and outs[-1]["calibrated"] is None
        assert stream.vote[0] == steps.final and stream.vote[2] == len(outs)
    # The model the recognizer holds predicts as the recognizer does.
    np.testing.assert_array_equal(rec.model.predict_proba(X.reshape(len(X), -1), W, 4), P)


def test_recognize_options_and_states(sim, tmp_path):
    ds, _ = sim
    rec = proprio.Recognizer.train(ds, proprio.RandomForest(n_estimators=5, random_state=0), window=W)
    by_id = rec.recognize(ds.episode(0)[:, :4])  # angles, torques: the model's channels
    assert np.array_equal(by_id.probabilities, rec.recognize(ds, episode=ds.ids[0]).probabilities)
    capped = rec.recognize(ds, episode=0, vote_windows=3)
    assert capped.windows.max() == 3 and len(capped) == len(by_id)
    df = capped.to_pandas()
    assert list(df.columns) == ["step", "predicted", "certainty", "calibrated", "windows"]
    assert len(rec.recognize(ds.episode(0)[: W - 1, :4])) == 0
    with pytest.raises(ValueError, match="a state has 3 values, the model reads 4 channels"):
        rec.recognize(ds.episode(0)[:, :3])
    with pytest.raises(ValueError, match="non-finite value"):
        rec.recognize(np.full((W, 4), np.nan))
    with pytest.raises(ValueError, match="the model needs channel `torque_1`"):
        other = proprio.simulate("cyl20", episodes=1, steps=30, seed=0)
        angles = proprio.read(_only_angles(other, tmp_path), episode="episode", label="label",
                              angles="angle_1,angle_2")
        rec.recognize(angles, episode=0)


def _only_angles(src, tmp):
    """A CSV file of `src` with its angle channels alone."""
    keep = ["episode", "label", "step"] + [n for n, r in src.channels if r == "angle"]
    path = tmp / "angles.csv"
    src.to_pandas()[keep].to_csv(path, index=False)
    return path


def test_model_file_errors(tmp_path, sim):
    with pytest.raises(OSError, match="cannot read model file"):
        proprio.Recognizer.load(tmp_path / "missing.proprio")
    junk = tmp_path / "junk.proprio"
    junk.write_bytes(b"not a model at all")
    with pytest.raises(ValueError, match="not a proprio model file"):
        proprio.Recognizer.load(junk)
    ds, _ = sim
    rec = proprio.Recognizer.train(ds, proprio.RandomForest(n_estimators=3), window=W)
    good = tmp_path / "m.proprio"
    rec.save(good)
    blob = bytearray(good.read_bytes())
    blob[-1] ^= 0xFF
    junk.write_bytes(bytes(blob))
    with pytest.raises(ValueError, match="corrupt"):
        proprio.Recognizer.load(junk)
    with pytest.raises(OSError, match="cannot write"):
        rec.save(tmp_path / "no" / "such" / "dir" / "m.proprio")
    with pytest.raises(ValueError, match="no training windows"):
        proprio.Recognizer.train(ds, window=1000)
    with pytest.raises(ValueError, match="`auto` search|filter = auto"):
        proprio.Recognizer.train(ds, window=W, filter="auto")
    from sklearn.ensemble import RandomForestClassifier

    with pytest.raises(ValueError, match="must be a proprio classifier"):
        proprio.Recognizer.train(ds, RandomForestClassifier(), window=W)


def test_majority_vote_sums_probabilities():
    v = proprio.MajorityVote(["a", "b", "c"])
    assert v.prediction is None and v.certainty == 0.0 and v.count == 0
    # Two windows weakly for `a`, one strongly for `b`: the sums pick `b`.
    v.add([0.4, 0.35, 0.25]).add(np.array([[0.4, 0.35, 0.25], [0.0, 1.0, 0.0]]))
    assert v.prediction == "b" and v.prediction_index == 1 and v.count == 3
    assert abs(v.certainty - 1.7 / 3) < 1e-12
    np.testing.assert_allclose(v.distribution, [0.8 / 3, 1.7 / 3, 0.5 / 3])
    with pytest.raises(ValueError, match="a window's distribution has 2 classes, the vote 3"):
        v.add([0.5, 0.5])
    with pytest.raises(ValueError, match="not a finite number"):
        v.add([np.nan, 0.5, 0.5])
    assert v.count == 3
    n = proprio.MajorityVote(2).add([0.3, 0.7])
    assert n.prediction == 1


def test_majority_vote_of_an_estimator(sim):
    ds, _ = sim
    X, y, groups = proprio.windows(ds, W, STRIDE)
    rf = proprio.RandomForest(n_estimators=10, random_state=0).fit(X, y)
    first = groups == ds.ids[0]
    vote = proprio.MajorityVote.of(rf, X[first])
    P = rf.predict_proba(X[first])
    assert vote.count == first.sum()
    assert vote.prediction == rf.classes_[P.sum(axis=0).argmax()]


def test_the_model_file_names_the_seed_and_class_weight(sim):
    ds, _ = sim
    rf = proprio.RandomForest(n_estimators=3, class_weight="balanced")  # random_state None
    rec = proprio.Recognizer.train(ds, rf, window=W, stride=STRIDE)
    assert rec.pipeline["class_weight"] == "balanced"
    seed = rec.pipeline["seed"]
    # The drawn seed is the one the forest was fitted with: refitting with it gives the same.
    again = proprio.Recognizer.train(
        ds, rf.set_params(random_state=seed), window=W, stride=STRIDE
    )
    X, _, _ = rec.windows(ds)
    np.testing.assert_array_equal(again.predict_proba(X), rec.predict_proba(X))
