"""The estimators against scikit-learn's conventions and checks."""

import pickle
import threading
import time

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.datasets import make_classification
from sklearn.ensemble import RandomForestClassifier
from sklearn.model_selection import cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import parametrize_with_checks

import proprio

# Every check of scikit-learn that our estimators are expected to fail, with the reason. The
# list is exact: parametrize_with_checks marks each as xfail (strict), so a check that starts
# passing fails the suite until it is removed from here.
RF_EXPECTED_FAILURES = {}
SVM_EXPECTED_FAILURES = {
    "check_class_weight_classifiers": (
        "predict is the argmax of the Platt probabilities (as in the CLI and the majority vote), "
        "which per-class C weights barely move; scikit-learn's SVC predicts by one-vs-one votes. "
        "With probability=False our SVM predicts by votes and passes the check "
        "(test_svm_class_weights_move_the_votes)."
    ),
}


def expected_failed_checks(estimator):
    if isinstance(estimator, proprio.RandomForest):
        return RF_EXPECTED_FAILURES
    if isinstance(estimator, proprio.SVM):
        return SVM_EXPECTED_FAILURES
    return {}


@parametrize_with_checks(
    [proprio.RandomForest(n_estimators=10, random_state=0), proprio.SVM(random_state=0)],
    expected_failed_checks=expected_failed_checks,
    xfail_strict=True,
)
def test_sklearn_checks(estimator, check):
    check(estimator)


def blobs(n=300, d=6, classes=3, seed=0):
    X, y = make_classification(
        n_samples=n,
        n_features=d,
        n_informative=4,
        n_redundant=0,
        n_classes=classes,
        random_state=seed,
    )
    return X, np.array(["a", "b", "c", "d"])[y]


def test_params_round_trip_and_clone():
    rf = proprio.RandomForest(n_estimators=7, max_depth=3, max_features=0.5, random_state=4)
    p = rf.get_params()
    assert p["n_estimators"] == 7 and p["max_depth"] == 3 and p["max_features"] == 0.5
    rf.set_params(min_samples_leaf=5)
    assert clone(rf).get_params()["min_samples_leaf"] == 5
    X, y = blobs()
    rf.fit(X, y)
    assert clone(rf).get_params() == rf.get_params()
    assert not hasattr(clone(rf), "model_")


def test_fit_predict_attributes_and_accuracy_against_sklearn():
    X, y = blobs(n=600)
    Xtr, ytr, Xte, yte = X[:400], y[:400], X[400:], y[400:]
    rf = proprio.RandomForest(random_state=0).fit(Xtr, ytr)
    assert list(rf.classes_) == ["a", "b", "c"]
    assert rf.n_features_in_ == 6
    assert rf.model_.kind == "rf" and rf.model_.n_classes == 3
    p = rf.predict_proba(Xte)
    assert p.shape == (200, 3) and p.dtype == np.float64
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-9)
    pred = rf.predict(Xte)
    np.testing.assert_array_equal(pred, rf.classes_[p.argmax(axis=1)])
    ours = rf.score(Xte, yte)
    theirs = RandomForestClassifier(random_state=0).fit(Xtr, ytr).score(Xte, yte)
    # Same algorithm and defaults: within a few points of scikit-learn's forest.
    assert ours > 0.6 and abs(ours - theirs) < 0.08, (ours, theirs)


def test_same_seed_same_forest_other_seed_other_forest():
    X, y = blobs()
    p0 = proprio.RandomForest(n_estimators=20, random_state=3).fit(X, y).predict_proba(X)
    p1 = proprio.RandomForest(n_estimators=20, random_state=3).fit(X, y).predict_proba(X)
    p2 = proprio.RandomForest(n_estimators=20, random_state=4).fit(X, y).predict_proba(X)
    np.testing.assert_array_equal(p0, p1)
    assert not np.array_equal(p0, p2)


def test_windows_in_three_dimensions_equal_their_flattening():
    rng = np.random.default_rng(0)
    X3 = rng.normal(size=(200, 5, 2))
    y = (X3[:, :, 0].mean(axis=1) > 0).astype(int)
    rf3 = proprio.RandomForest(n_estimators=15, random_state=1).fit(X3, y)
    rf2 = proprio.RandomForest(n_estimators=15, random_state=1).fit(X3.reshape(200, 10), y)
    assert rf3.model_.input_shape == (5, 2) and rf2.model_.input_shape == (1, 10)
    assert rf3.n_features_in_ == 10
    np.testing.assert_array_equal(rf3.predict_proba(X3), rf2.predict_proba(X3.reshape(200, 10)))
    # Flattened rows are windows of the fitted shape.
    np.testing.assert_array_equal(rf3.predict_proba(X3), rf3.predict_proba(X3.reshape(200, 10)))


def test_pickle_keeps_the_model_exactly():
    X, y = blobs()
    rf = proprio.RandomForest(n_estimators=10, random_state=0).fit(X, y)
    back = pickle.loads(pickle.dumps(rf))
    assert hasattr(rf, "model_"), "pickling must leave the estimator fitted"
    np.testing.assert_array_equal(back.predict_proba(X), rf.predict_proba(X))
    assert back.model_.to_bytes() == rf.model_.to_bytes()


def test_inside_a_pipeline_and_cross_val_score():
    X, y = blobs(n=300)
    pipe = make_pipeline(StandardScaler(), proprio.RandomForest(n_estimators=20, random_state=0))
    scores = cross_val_score(pipe, X, y, cv=3)
    assert scores.shape == (3,) and scores.mean() > 0.6, scores


def test_svm_against_sklearn_svc():
    from sklearn.svm import SVC

    X, y = blobs(n=400)
    Xtr, ytr, Xte = X[:300], y[:300], X[300:]
    # The same solver (LIBSVM) and defaults: one-vs-one votes decide as SVC's predict does.
    votes = proprio.SVM(probability=False).fit(Xtr, ytr)
    np.testing.assert_array_equal(votes.predict(Xte), SVC().fit(Xtr, ytr).predict(Xte))
    # Platt probabilities: fitted on cross-validation folds of another random stream, so
    # close to SVC(probability=True)'s, not equal.
    svm = proprio.SVM(random_state=0).fit(Xtr, ytr)
    assert svm.model_.kind == "svm"
    p = svm.predict_proba(Xte)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-9)
    with pytest.warns(FutureWarning):  # scikit-learn 1.9 deprecates probability=True
        theirs = SVC(probability=True, random_state=0).fit(Xtr, ytr).predict_proba(Xte)
    assert np.abs(p - theirs).max() < 0.1
    assert np.mean(p.argmax(axis=1) == theirs.argmax(axis=1)) > 0.95


def test_svm_class_weights_move_the_votes():
    from sklearn.utils.estimator_checks import check_class_weight_classifiers

    check_class_weight_classifiers("SVM", proprio.SVM(probability=False, random_state=0))


def test_class_weight_balanced_and_dict():
    X, y = blobs(n=300)
    rf = proprio.RandomForest(n_estimators=10, class_weight="balanced", random_state=0).fit(X, y)
    assert rf.score(X, y) > 0.9
    heavy = proprio.RandomForest(
        n_estimators=10, class_weight={"a": 1000.0, "b": 1e-4, "c": 1e-4}, random_state=0
    ).fit(X, y)
    # A bootstrap drawn in proportion to the class weights holds class `a` alone.
    assert np.mean(heavy.predict(X) == "a") > 0.95


def test_the_gil_is_released_during_fit():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(6000, 40))
    y = (X[:, :3].sum(axis=1) > 0).astype(int)
    rf = proprio.RandomForest(n_estimators=150, random_state=0)
    t = threading.Thread(target=rf.fit, args=(X, y))
    gaps, last = [], time.perf_counter()
    start = last
    t.start()
    while t.is_alive():
        now = time.perf_counter()
        gaps.append(now - last)
        last = now
    took = time.perf_counter() - start
    assert hasattr(rf, "model_")
    assert took > 0.3, f"the fit took {took:.2f} s: too short to tell"
    # Holding the GIL, the fit would stop this loop for its whole duration.
    assert max(gaps) < 0.5 * took, (max(gaps), took)
