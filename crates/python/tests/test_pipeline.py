"""Windows and the preprocessing: shapes and groups against counts computed here, the
transformer against NumPy, and both inside scikit-learn's pipeline and cross-validation."""

import pickle

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import GroupKFold, cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.utils.estimator_checks import parametrize_with_checks

import proprio

W, STRIDE = 20, 5


# scikit-learn's transformer checks, all of them (2-D X is windows of one state).
@parametrize_with_checks(
    [
        proprio.Preprocessor(),
        proprio.Preprocessor(filter=2.0, window_features="raw+stats", output="flat"),
    ]
)
def test_sklearn_checks(estimator, check):
    check(estimator)


@pytest.fixture(scope="module")
def sim():
    # Three sessions, so that the `session` metadata groups episodes.
    return proprio.simulate("cyl20,circle,sqr", episodes=6, steps=40, seed=11, sessions=3)


def feature_columns(ds, roles=("angle", "torque")):
    return [k for k, (_, role) in enumerate(ds.channels) if role in roles]


def test_windows_shapes_and_groups_match_counts_computed_here(sim):
    X, y, groups = proprio.windows(sim, W, STRIDE)
    cols = feature_columns(sim)
    lengths = [sim.episode(i).shape[0] for i in range(len(sim))]
    counts = [(n - W) // STRIDE + 1 if n >= W else 0 for n in lengths]
    assert X.shape == (sum(counts), W, len(cols)) and X.dtype == np.float32
    assert y.shape == groups.shape == (sum(counts),)
    expected_groups = np.repeat(sim.ids, counts)
    np.testing.assert_array_equal(groups, expected_groups)
    np.testing.assert_array_equal(y, np.repeat(sim.labels, counts))
    # Each window: its episode's states from its start, minus the episode's first state.
    w = proprio.windows(sim, W, STRIDE)
    assert w.channels == [sim.channels[k] for k in cols]
    for k in [0, 1, len(X) // 2, len(X) - 1]:
        ep = sim.episode(w.episodes[k])[:, cols]
        s = w.starts[k]
        assert s % STRIDE == 0
        np.testing.assert_array_equal(X[k], (ep[s : s + W] - ep[0]).astype(np.float32))


def test_windows_options(sim):
    cols = feature_columns(sim, ("angle", "torque", "action"))
    X, _, _ = proprio.windows(sim, W, W, features="angles,torques,actions", reference="none")
    assert X.shape[2] == len(cols)
    np.testing.assert_array_equal(X[0], sim.episode(0)[:W, cols].astype(np.float32))
    _, _, sessions = proprio.windows(sim, W, STRIDE, groups="session")
    assert sorted(set(sessions)) == sorted(set(sim.meta("session")))
    # Episodes shorter than the window give none.
    X, y, g = proprio.windows(sim, 10_000)
    assert X.shape == (0, 10_000, 4) and len(y) == len(g) == 0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(w=0), "window length 0"),
        (dict(w=5, stride=0), "window stride 0"),
        (dict(w=5, features="speed"), "unknown feature `speed`"),
        (dict(w=5, features="truth"), "ground truth channels can never be features"),
        (dict(w=5, reference="last"), "unknown reference `last`"),
        (dict(w=5, groups="nope"), "groups `nope`: no episode has this metadata key"),
    ],
)
def test_windows_bad_input_is_a_value_error(sim, kwargs, message):
    with pytest.raises(ValueError, match=message):
        proprio.windows(sim, **kwargs)


def test_preprocessor_standardizes_with_the_training_states(sim):
    X, _, _ = proprio.windows(sim, W, STRIDE)
    pre = proprio.Preprocessor().fit(X)
    states = X.reshape(-1, X.shape[2]).astype(np.float64)
    np.testing.assert_allclose(pre.mean_, states.mean(axis=0), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(pre.scale_, states.std(axis=0), rtol=1e-10)
    Z = pre.transform(X)
    assert Z.shape == X.shape and Z.dtype == np.float32
    expected = ((X.astype(np.float64) - pre.mean_) / pre.scale_).astype(np.float32)
    np.testing.assert_array_equal(Z, expected)
    flat = proprio.Preprocessor(output="flat").fit(X).transform(X)
    np.testing.assert_array_equal(flat, expected.reshape(len(X), -1))
    # Flattened rows are windows of the fitted shape.
    np.testing.assert_array_equal(pre.transform(X.reshape(len(X), -1)), Z)
    raw = proprio.Preprocessor(standardize=False).fit(X).transform(X)
    np.testing.assert_array_equal(raw, X)


def test_preprocessor_filter_and_statistics(sim):
    X, _, _ = proprio.windows(sim, W, STRIDE)
    plain = proprio.Preprocessor().fit(X).transform(X)
    smooth = proprio.Preprocessor(filter=1.0).fit(X).transform(X)
    assert smooth.shape == plain.shape
    # A low-pass at a fifth of Nyquist: less step-to-step variation in every channel.
    tv = lambda a: np.abs(np.diff(a, axis=1)).sum(axis=(0, 1))  # noqa: E731
    assert (tv(smooth) < tv(plain)).all()
    stats = proprio.Preprocessor(window_features="stats").fit(X).transform(X)
    assert stats.shape == (len(X), 26, X.shape[2])
    both = proprio.Preprocessor(window_features="raw+stats").fit(X).transform(X)
    np.testing.assert_array_equal(both[:, :W], plain)
    np.testing.assert_array_equal(both[:, W:], stats)
    # The statistics' first row is each channel's mean over the window.
    np.testing.assert_allclose(stats[:, 0], plain.astype(np.float64).mean(axis=1), atol=1e-5)


@pytest.mark.parametrize(
    "params, message",
    [
        (dict(filter=-1.0), "cutoff"),
        (dict(filter="auto"), "the `auto` search needs a classifier"),
        (dict(filter=9.0), "Nyquist"),
        (dict(window_features="fft"), "unknown window features `fft`"),
        (dict(output="table"), "output must be"),
    ],
)
def test_preprocessor_bad_parameters(sim, params, message):
    X, _, _ = proprio.windows(sim, W, STRIDE)
    with pytest.raises(ValueError, match=message):
        proprio.Preprocessor(**params).fit(X)


def test_preprocessor_refuses_other_windows_and_nan(sim):
    X, _, _ = proprio.windows(sim, W, STRIDE)
    pre = proprio.Preprocessor().fit(X)
    with pytest.raises(ValueError, match="fitted on 20 × 4"):
        pre.transform(X[:, :10])
    bad = X.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError):
        pre.transform(bad)


def test_in_a_pipeline_with_random_forest_and_group_k_fold(sim):
    X, y, groups = proprio.windows(sim, W, STRIDE)
    pipe = make_pipeline(
        proprio.Preprocessor(filter=2.0), proprio.RandomForest(n_estimators=30, random_state=0)
    )
    cv = GroupKFold(n_splits=3)
    scores = cross_val_score(pipe, X, y, groups=groups, cv=cv)
    assert scores.shape == (3,)
    # The same as each step by hand: the preprocessing fitted on the training fold alone.
    # (Accuracy on so few simulated episodes is near chance; the OpenHand test scores.)
    for score, (train, test) in zip(scores, cv.split(X, y, groups)):
        assert not set(groups[train]) & set(groups[test])
        pre = proprio.Preprocessor(filter=2.0).fit(X[train])
        rf = proprio.RandomForest(n_estimators=30, random_state=0)
        rf.fit(pre.transform(X[train]), y[train])
        assert score == rf.score(pre.transform(X[test]), y[test])
    fitted = clone(pipe).fit(X, y)
    assert fitted.score(X, y) > 0.9
    assert fitted[-1].model_.input_shape == (W, 4)
    back = pickle.loads(pickle.dumps(fitted))
    np.testing.assert_array_equal(back.predict_proba(X), fitted.predict_proba(X))
    assert pipe.get_params()["preprocessor__filter"] == 2.0
    # The statistics, flattened, into scikit-learn's own forest.
    from sklearn.ensemble import RandomForestClassifier

    sk = make_pipeline(
        proprio.Preprocessor(window_features="stats", output="flat"),
        RandomForestClassifier(n_estimators=30, random_state=0),
    )
    assert cross_val_score(sk, X, y, groups=groups, cv=cv).shape == (3,)
