"""Bad input gives a Python exception with the Rust message; nothing panics."""

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

import proprio
from proprio import _proprio


def data(n=60, d=4, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    return X, (X[:, 0] > 0).astype(int)


def test_unfitted_predict_is_a_value_error():
    X, _ = data()
    with pytest.raises(NotFittedError):
        proprio.RandomForest().predict(X)
    assert issubclass(NotFittedError, ValueError)


def test_nan_in_fit_and_predict_gives_the_models_message():
    X, y = data()
    bad = X.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match=r"cannot train: window 3 .* NaN or infinite value \(NaN\) at step 0, channel 2"):
        proprio.RandomForest(n_estimators=3).fit(bad, y)
    rf = proprio.RandomForest(n_estimators=3, random_state=0).fit(X, y)
    bad[3, 2] = np.inf
    with pytest.raises(ValueError, match=r"cannot predict: window 3 .* \(inf\)"):
        rf.predict_proba(bad)


def test_wrong_shapes():
    X, y = data()
    rf = proprio.RandomForest(n_estimators=3, random_state=0).fit(X, y)
    with pytest.raises(ValueError, match="4 features"):
        rf.predict(X[:, :3])
    with pytest.raises(ValueError):
        proprio.RandomForest().fit(X, y[:-1])
    with pytest.raises(ValueError):
        proprio.RandomForest().fit(X[0], y)
    # Windows of another shape with as many values: the model's own check.
    rf3 = proprio.RandomForest(n_estimators=3, random_state=0).fit(X.reshape(60, 2, 2), y)
    with pytest.raises(
        ValueError,
        match=r"windows of 4 × 1 \(states × channels\), but the rf model was fitted on 2 × 2",
    ):
        rf3.predict(X.reshape(60, 4, 1))


def test_bad_hyper_parameters_give_the_builders_messages():
    X, y = data()
    cases = [
        (dict(n_estimators=0), "invalid hyper-parameter: n_trees must be at least 1, got 0"),
        (dict(max_depth=0), "max_depth must be at least 1"),
        (dict(min_samples_split=1), "min_samples_split must be at least 2, got 1"),
        (dict(max_features=2.0), r"max_features = Fraction\(2\): must be in \(0, 1\]"),
        (dict(max_features=9), r"max_features = Count\(9\) exceeds the 4 features"),
        (dict(max_features="cube"), "max features `cube`"),
        (dict(class_weight="even"), "class_weight `even`"),
    ]
    for params, message in cases:
        with pytest.raises(ValueError, match=message):
            proprio.RandomForest(**params).fit(X, y)
    with pytest.raises(ValueError, match="invalid hyper-parameter: c must be a finite number > 0"):
        proprio.SVM(C=-1.0).fit(X, y)
    with pytest.raises(ValueError, match="gamma must be a finite number > 0"):
        proprio.SVM(gamma=-0.5).fit(X, y)


def test_the_extension_checks_its_own_input():
    X, y = data()
    X32 = np.ascontiguousarray(X, dtype=np.float32)
    with pytest.raises(ValueError, match="label index -1 is negative"):
        _proprio.fit_random_forest(X32, 1, 4, np.full(60, -1, dtype=np.int64), 2)
    with pytest.raises(ValueError, match="label 5 out of range for 2 classes"):
        _proprio.fit_random_forest(X32, 1, 4, np.full(60, 5, dtype=np.int64), 2)
    with pytest.raises(ValueError, match="windows hold 240 values, expected 60 windows × 1 × 3 = 180"):
        _proprio.fit_random_forest(X32, 1, 3, y.astype(np.int64), 2)
    with pytest.raises(ValueError, match="corrupt model: random forest"):
        _proprio.Model.from_bytes("rf", b"\x01\x02\x03")
    with pytest.raises(ValueError, match="corrupt model: neural"):
        _proprio.Model.from_bytes("tcn", b"")
    with pytest.raises(ValueError, match="unknown model kind `gbm`"):
        _proprio.Model.from_bytes("gbm", b"")


def test_data_errors():
    with pytest.raises(OSError, match="no-such-file.csv"):
        proprio.read("/nonexistent/no-such-file.csv", label="object")
    with pytest.raises(ValueError, match="cannot tell the format"):
        proprio.read("/tmp/data.json")
    with pytest.raises(ValueError, match="unknown object `sphere`"):
        proprio.simulate("sphere", episodes=1)
    with pytest.raises(ValueError, match="sessions must be ≥ 1"):
        proprio.simulate("circle", episodes=1, sessions=0)
