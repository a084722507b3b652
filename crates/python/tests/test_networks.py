"""The paper's networks (FC-NN, LSTM, TCN) as scikit-learn classifiers, kept small."""

import pickle

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import cross_val_score
from sklearn.pipeline import make_pipeline

import proprio
from test_recognizer import needs_cli, python_lines, run

SMALL = {
    proprio.FCNN: dict(layers=[16, 8]),
    proprio.LSTM: dict(layers=[8, 8, 8]),
    proprio.TCN: dict(layers=[8, 8, 8], learning_rate=1e-2),  # the paper starts at 1e-4
}


def task(n=240, w=12, c=2, seed=0):
    """Windows whose class is the sign of channel 0's mean."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, w, c)).astype(np.float32)
    X[:, :, 0] += np.where(rng.random(n) < 0.5, 1.0, -1.0)[:, None]
    y = np.where(X[:, :, 0].mean(axis=1) > 0, "pos", "neg")
    return X, y


@pytest.mark.parametrize("cls", list(SMALL), ids=lambda c: c.__name__)
def test_network_fits_predicts_and_keeps_the_sklearn_conventions(cls):
    X, y = task()
    net = cls(epochs=30, random_state=0, **SMALL[cls])
    assert clone(net).get_params() == net.get_params()
    net.fit(X[:160], y[:160])
    assert list(net.classes_) == ["neg", "pos"] and net.n_features_in_ == 24
    assert net.model_.kind == cls.__name__.lower() and net.model_.input_shape == (12, 2)
    p = net.predict_proba(X[160:])
    assert p.shape == (80, 2)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-5)
    assert net.score(X[160:], y[160:]) > 0.8
    # The same seed, the same network; pickling keeps it exactly.
    again = cls(epochs=30, random_state=0, **SMALL[cls]).fit(X[:160], y[:160])
    np.testing.assert_array_equal(again.predict_proba(X[160:]), p)
    back = pickle.loads(pickle.dumps(net))
    np.testing.assert_array_equal(back.predict_proba(X[160:]), p)


def test_networks_in_a_pipeline_and_cross_val_score():
    X, y = task()
    pipe = make_pipeline(
        proprio.Preprocessor(), proprio.TCN(epochs=10, random_state=0, **SMALL[proprio.TCN])
    )
    assert cross_val_score(pipe, X, y, cv=3).mean() > 0.7


@pytest.mark.parametrize(
    "params, message",
    [
        (dict(augment="flip"), "augment: unknown `flip`"),
        (dict(layers=[]), "layers: give at least one layer"),
        (dict(epochs=-1), "epochs must be at least 0"),
        (dict(dropout=1.5), "dropout"),
    ],
)
def test_network_bad_parameters(params, message):
    X, y = task(n=40)
    with pytest.raises(ValueError, match=message):
        proprio.FCNN(**params).fit(X, y)


@needs_cli
def test_a_network_model_file_from_python_reads_in_the_cli(tmp_path):
    ds = proprio.simulate("cyl20,circle", episodes=4, steps=30, seed=3)
    data = tmp_path / "sim.parquet"
    ds.write_parquet(data)
    net = proprio.FCNN(epochs=3, random_state=0, **SMALL[proprio.FCNN])
    rec = proprio.Recognizer.train(ds, net, window=15, stride=5)
    model = tmp_path / "fcnn.proprio"
    rec.save(model)
    assert proprio.Recognizer.load(model).kind == "fcnn"
    assert python_lines(rec, ds) == run("recognize", "--model", model, "--data", data).splitlines()


def test_recognizer_refuses_sequence_networks_on_statistics():
    ds = proprio.simulate("cyl20,circle", episodes=2, steps=30, seed=3)
    with pytest.raises(ValueError, match="lstm reads a window as a sequence of states"):
        proprio.Recognizer.train(ds, proprio.LSTM(), window=15, window_features="stats")
    with pytest.raises(ValueError, match="use augment = none"):
        proprio.Recognizer.train(
            ds, proprio.FCNN(augment="delay"), window=15, window_features="stats"
        )
    rec = proprio.Recognizer.train(
        ds, proprio.FCNN(epochs=2, layers=[8]), window=15, window_features="stats"
    )
    assert rec.kind == "fcnn" and rec.pipeline["window_features"] == "stats"
