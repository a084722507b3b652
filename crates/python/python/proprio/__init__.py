"""proprio: kinesthetic in-hand object recognition, from Python.

Thin bindings over the Rust crates of proprio (the compiled module ``proprio._proprio``):

* :class:`RandomForest` and :class:`SVM`, scikit-learn classifiers (``fit``, ``predict``,
  ``predict_proba``, ``score``, ``get_params``/``set_params``; they work in ``Pipeline``,
  ``clone``, ``cross_val_score`` and ``GroupKFold``);
* :func:`read` and :func:`simulate`, which return a :class:`Dataset` (``to_pandas()``: one row
  per step, as the native Parquet format).

X is a NumPy array of windows, ``(n, w, channels)``, or flattened, ``(n, features)``. The work
(fitting, predicting, reading, simulating) runs in Rust with the GIL released; a Rust error
becomes a ``ValueError`` with the same message (``OSError`` for files).
"""

from __future__ import annotations

import numbers

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils import check_random_state
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from . import _proprio

__all__ = ["RandomForest", "SVM", "Dataset", "read", "simulate", "__version__"]
__version__ = _proprio.__version__


def _seed(random_state):
    """An int is the seed itself (``random_state=0`` is the CLI's ``--seed 0``); ``None`` or a
    ``RandomState`` draws one, as scikit-learn does."""
    if isinstance(random_state, numbers.Integral) and not isinstance(random_state, bool):
        if random_state < 0:
            raise ValueError(f"random_state must be non-negative, got {random_state}")
        return int(random_state)
    return int(check_random_state(random_state).randint(0, 2**31 - 1))


class _Classifier(ClassifierMixin, BaseEstimator):
    """What every proprio classifier shares: input validation and the Rust model."""

    _kind = None

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        # NaN and inf are refused by the Rust models themselves (with their message).
        tags.input_tags.allow_nan = False
        return tags

    @staticmethod
    def _flatten(X):
        """Windows ``(n, w, c)`` flattened to rows ``(n, w * c)`` (``[step][channel]``), and
        ``(w, c)``; other input unchanged, and ``None``."""
        if getattr(X, "ndim", None) == 3:
            X = np.asarray(X)
            n, w, c = X.shape
            return X.reshape(n, w * c), (w, c)
        return X, None

    def _fit_params(self):
        raise NotImplementedError

    def fit(self, X, y):
        """Fits on windows X, ``(n, w, channels)`` or ``(n, features)``, with labels y."""
        X, shape = self._flatten(X)
        # ensure_all_finite=False: the Rust model refuses NaN and inf itself, with its message.
        X, y = validate_data(
            self, X, y, dtype=np.float32, order="C", ensure_all_finite=False
        )
        check_classification_targets(y)
        self.window_shape_ = shape if shape is not None else (1, X.shape[1])
        self.classes_, codes = np.unique(y, return_inverse=True)
        w, c = self.window_shape_
        fit = getattr(_proprio, f"fit_{self._kind}")
        self.model_ = fit(
            X,
            w,
            c,
            codes.astype(np.int64),
            len(self.classes_),
            class_weight=self._class_weight(),
            seed=_seed(self.random_state),
            **self._fit_params(),
        )
        return self

    def _rows(self, X):
        """X for prediction: float32 rows, and the window shape they hold (flattened rows
        hold windows of the shape fitted on; validate_data checks their length)."""
        check_is_fitted(self, "model_")
        X, shape = self._flatten(X)
        X = validate_data(
            self, X, reset=False, dtype=np.float32, order="C", ensure_all_finite=False
        )
        return X, shape if shape is not None else self.window_shape_

    def _class_weight(self):
        cw = self.class_weight
        if cw is None or isinstance(cw, str):
            return cw
        if isinstance(cw, dict):
            known = set(self.classes_.tolist())
            unknown = [k for k in cw if k not in known]
            if unknown:
                raise ValueError(f"class_weight names classes not in y: {unknown}")
            return [float(cw.get(k, 1.0)) for k in self.classes_.tolist()]
        raise ValueError(
            f"class_weight must be None, 'balanced' or a dict, got {cw!r}"
        )

    def predict_proba(self, X):
        """Probabilities ``(n, n_classes)``, columns in the order of ``classes_``."""
        X, (w, c) = self._rows(X)
        return self.model_.predict_proba(X, w, c)

    def predict(self, X):
        """The class of each window (the most probable, the first on ties)."""
        X, (w, c) = self._rows(X)
        return self.classes_[self.model_.predict(X, w, c)]

    # Pickling: the Rust model travels as its own bytes (the model files' format), beside
    # what BaseEstimator keeps (its version check on unpickling included).
    def __getstate__(self):
        # A copy: for classes outside sklearn, BaseEstimator returns the live __dict__.
        state = dict(super().__getstate__())
        model = state.pop("model_", None)
        if model is not None:
            state["_model_bytes"] = (model.kind, model.to_bytes())
        return state

    def __setstate__(self, state):
        state = dict(state)
        blob = state.pop("_model_bytes", None)
        super().__setstate__(state)
        if blob is not None:
            self.model_ = _proprio.Model.from_bytes(*blob)


class RandomForest(_Classifier):
    """Random Forest with scikit-learn's ``RandomForestClassifier`` semantics (proprio's ``rf``).

    Parameters map to ``RandomForest::params()`` of ``proprio-models``: ``n_estimators``
    (``n_trees``), ``max_depth``, ``min_samples_split``, ``min_samples_leaf``, ``max_features``
    (``"sqrt"``, ``"log2"``, ``None`` for all, an int count or a float fraction), ``bootstrap``;
    ``class_weight`` is ``None``, ``"balanced"`` or a dict; ``random_state`` an int seed (the
    same seed and data give the same forest, as the CLI's ``--seed``), ``None`` or a
    ``RandomState``.
    """

    _kind = "random_forest"

    def __init__(
        self,
        n_estimators=100,
        *,
        max_depth=None,
        min_samples_split=2,
        min_samples_leaf=1,
        max_features="sqrt",
        bootstrap=True,
        class_weight=None,
        random_state=None,
    ):
        self.n_estimators = n_estimators
        self.max_depth = max_depth
        self.min_samples_split = min_samples_split
        self.min_samples_leaf = min_samples_leaf
        self.max_features = max_features
        self.bootstrap = bootstrap
        self.class_weight = class_weight
        self.random_state = random_state

    def _fit_params(self):
        return dict(
            n_trees=_count("n_estimators", self.n_estimators),
            max_depth=None if self.max_depth is None else _count("max_depth", self.max_depth),
            min_samples_split=_count("min_samples_split", self.min_samples_split),
            min_samples_leaf=_count("min_samples_leaf", self.min_samples_leaf),
            max_features=self.max_features,
            bootstrap=bool(self.bootstrap),
        )


class SVM(_Classifier):
    """RBF C-SVC with LIBSVM semantics, scikit-learn's ``SVC(probability=True)`` (proprio's ``svm``).

    Parameters map to ``Svm::params()`` of ``proprio-models``: ``C``, ``gamma`` (``"scale"``,
    ``"auto"`` or a positive float), ``tol``, ``cache_size`` (MiB), ``shrinking``,
    ``probability`` (Platt scaling; ``False``: one-vs-one votes as probabilities),
    ``class_weight`` and ``random_state`` as for :class:`RandomForest`.
    """

    _kind = "svm"

    def __init__(
        self,
        C=1.0,
        *,
        gamma="scale",
        tol=1e-3,
        cache_size=200.0,
        shrinking=True,
        probability=True,
        class_weight=None,
        random_state=None,
    ):
        self.C = C
        self.gamma = gamma
        self.tol = tol
        self.cache_size = cache_size
        self.shrinking = shrinking
        self.probability = probability
        self.class_weight = class_weight
        self.random_state = random_state

    def _fit_params(self):
        return dict(
            svm_c=float(self.C),
            gamma=self.gamma,
            tol=float(self.tol),
            cache_mb=float(self.cache_size),
            shrinking=bool(self.shrinking),
            probability=bool(self.probability),
        )


def _count(name, v):
    """A non-negative int hyper-parameter (the Rust builder checks its range)."""
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise ValueError(f"{name} must be an int, got {v!r}")
    if v < 0:
        raise ValueError(f"{name} must be at least 0, got {v}")
    return int(v)


class Dataset:
    """Episodes sharing one channel list, with the class list (``proprio_data::Dataset``)."""

    def __init__(self, inner):
        self._inner = inner

    def __len__(self):
        return len(self._inner)

    def __repr__(self):
        return repr(self._inner)

    @property
    def classes(self):
        """Class names, in class-index order."""
        return self._inner.classes

    @property
    def channels(self):
        """``(name, role)`` of each channel (roles: angle, torque, action, signal, truth)."""
        return self._inner.channels

    @property
    def ids(self):
        """Episode ids."""
        return self._inner.ids

    @property
    def labels(self):
        """Each episode's label."""
        return self._inner.labels

    @property
    def meta_keys(self):
        """Metadata keys (e.g. ``plan``, ``session``)."""
        return self._inner.meta_keys

    def meta(self, key):
        """One metadata value per episode (``None`` where missing)."""
        return self._inner.meta(key)

    def episode(self, i):
        """The states of episode ``i``: a ``(steps, channels)`` float64 array."""
        return self._inner.episode(i)

    def to_pandas(self):
        """A DataFrame with one row per step, as the native Parquet file: ``episode``,
        ``label``, ``step``, the metadata columns, then one float64 column per channel."""
        import pandas as pd

        return pd.DataFrame(self._inner.columns())

    def write_parquet(self, path):
        """Writes the native Parquet file (pandas and ``proprio`` read it back)."""
        self._inner.write_parquet(path)


def read(path, **columns):
    """Reads a recording into a :class:`Dataset`: CSV (plain or gzip), UEA ``.ts`` or Parquet.

    ``columns`` name the columns as the CLI's flags do: ``episode``, ``label``, ``angles``,
    ``torques``, ``actions``, ``signals``, ``truth``, ``groups`` (lists of names or one
    comma-separated string), ``order``, and ``format`` (``csv``, ``ts``, ``parquet``).
    """
    return Dataset(_proprio.read(path, **columns))


def simulate(objects="paper", *, episodes=10, steps=100, seed=0, **options):
    """Simulated episodes on the physics model of the hand, as a :class:`Dataset`.

    ``objects`` as the CLI's ``--objects`` (``"paper"``, ``"generalization"``, ``"openhand"``,
    names joined by commas, or a JSON file); ``episodes`` per object; the same seed gives the
    same episodes. Options: ``sessions``, ``keep_drops``, ``noise``, ``plans`` (a number of
    fixed plans, ``None`` for random ones), ``plan_seed``, ``config`` (a TOML file).
    """
    return Dataset(
        _proprio.simulate(objects, episodes=episodes, steps=steps, seed=seed, **options)
    )
