"""proprio: kinesthetic in-hand object recognition, from Python.

Thin bindings over the Rust crates of proprio (the compiled module ``proprio._proprio``):

* :class:`RandomForest`, :class:`SVM` and the paper's networks :class:`FCNN`, :class:`LSTM`,
  :class:`TCN`, scikit-learn classifiers (``fit``, ``predict``, ``predict_proba``, ``score``,
  ``get_params``/``set_params``; they work in ``Pipeline``, ``clone``, ``cross_val_score`` and
  ``GroupKFold``);
* :func:`read`, :func:`simulate` and :func:`replay`, which return a :class:`Dataset`
  (``to_pandas()`` and ``Dataset.from_pandas``: one row per step, as the native Parquet
  format); :func:`render` draws an episode (PNG bytes, or a file);
* :func:`windows` (arrays of windows, labels and groups) and :class:`Preprocessor` (a
  scikit-learn transformer: standardization, low-pass filter, window statistics);
* :class:`Recognizer` (model files shared with the CLI, streaming recognition step by step)
  and :class:`MajorityVote`.

X is a NumPy array of windows, ``(n, w, channels)``, or flattened, ``(n, features)``. The work
(fitting, predicting, reading, simulating) runs in Rust with the GIL released, and Ctrl-C
interrupts a long fit; a Rust error becomes a ``ValueError`` with the same message (``OSError``
for files).
"""

from __future__ import annotations

import numbers

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils import check_random_state
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from . import _proprio

__all__ = [
    "RandomForest",
    "SVM",
    "FCNN",
    "LSTM",
    "TCN",
    "Preprocessor",
    "Recognizer",
    "Stream",
    "MajorityVote",
    "Dataset",
    "read",
    "simulate",
    "replay",
    "render",
    "windows",
    "__version__",
]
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


class _Network(_Classifier):
    """What the three networks share: burn on the CPU, the paper's hyper-parameters by default
    (each ``None`` keeps the network's own value, ``NeuralParams::new``)."""

    _kind = "network"
    _network = None

    def __init__(
        self,
        *,
        epochs=None,
        batch_size=None,
        patience=None,
        learning_rate=None,
        dropout=None,
        l1=None,
        augment=None,
        layers=None,
        class_weight=None,
        random_state=None,
    ):
        self.epochs = epochs
        self.batch_size = batch_size
        self.patience = patience
        self.learning_rate = learning_rate
        self.dropout = dropout
        self.l1 = l1
        self.augment = augment
        self.layers = layers
        self.class_weight = class_weight
        self.random_state = random_state

    def _fit_params(self):
        opt = lambda name, v: None if v is None else _count(name, v)  # noqa: E731
        lr = self.learning_rate
        if lr is not None:
            lr = (float(lr), 1e-6) if isinstance(lr, numbers.Real) else tuple(map(float, lr))
        return dict(
            network=self._network,
            epochs=opt("epochs", self.epochs),
            batch_size=opt("batch_size", self.batch_size),
            patience=opt("patience", self.patience),
            learning_rate=lr,
            dropout=None if self.dropout is None else float(self.dropout),
            l1=None if self.l1 is None else float(self.l1),
            augment=self.augment,
            layers=None if self.layers is None else [_count("layers", n) for n in self.layers],
        )


class FCNN(_Network):
    """The paper's fully-connected network (proprio's ``fcnn``: 128 and 64 units, dropout 0.1,
    L1 1e-4, Adam from 1e-3, delay augmentation), on the flattened window.

    ``epochs`` (at most; early stopping after ``patience`` epochs without a better validation
    loss), ``batch_size``, ``learning_rate`` (a start, or ``(start, floor)``), ``dropout``,
    ``l1``, ``augment`` (``"none"`` or ``"delay"``), ``layers`` (units per hidden layer),
    ``class_weight``, ``random_state``: ``None`` keeps the paper's value. The validation split
    holds out windows (a window array has no episodes).
    """

    _network = "fcnn"


class LSTM(_Network):
    """The paper's LSTM (proprio's ``lstm``: three layers of 128, 64, 32 units): the window read
    as a sequence of states. Parameters as :class:`FCNN`."""

    _network = "lstm"


class TCN(_Network):
    """The paper's temporal convolutional network (proprio's ``tcn``: residual dilated causal
    blocks of 256, 256, 128 filters, dilations 1, 2, 4). Parameters as :class:`FCNN`."""

    _network = "tcn"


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

        df = pd.DataFrame(self._inner.columns())
        # What a table cannot say, for from_pandas: each channel's role.
        df.attrs["proprio_roles"] = dict(self.channels)
        return df

    _ROLE_FIELDS = {
        "angle": "angles",
        "torque": "torques",
        "action": "actions",
        "signal": "signals",
        "truth": "truth",
    }

    @classmethod
    def from_pandas(cls, df, *, episode="episode", label="label", order=None, **columns):
        """A dataset from a DataFrame with one row per step (as :meth:`to_pandas` gives).

        ``columns`` name the channel columns by role, as :func:`read` (``angles``, ``torques``,
        ``actions``, ``signals``, ``truth``) and the metadata columns (``groups``); without
        channel columns, the roles :meth:`to_pandas` stored in ``df.attrs`` are used and every
        other column but ``episode``, ``label`` and ``step`` is metadata. ``order``: a column
        to sort the steps of an episode by (default ``step`` when there is one). Read by
        proprio's own reader, through a Parquet file (needs pyarrow).
        """
        import os
        import tempfile

        unknown = set(columns) - set(cls._ROLE_FIELDS.values()) - {"groups"}
        if unknown:
            raise TypeError(f"from_pandas() got unexpected columns: {', '.join(sorted(unknown))}")
        if not any(k in columns for k in cls._ROLE_FIELDS.values()):
            roles = df.attrs.get("proprio_roles")
            if not roles:
                raise ValueError(
                    "say which columns are channels (angles=, torques=, actions=, signals=, "
                    "truth=): this DataFrame does not come from Dataset.to_pandas"
                )
            for name, role in roles.items():
                columns.setdefault(cls._ROLE_FIELDS[role], []).append(name)
            if "groups" not in columns:
                taken = {episode, label, "step", *roles}
                columns["groups"] = [c for c in df.columns if c not in taken]
        if order is None and "step" in df.columns:
            order = "step"
        with tempfile.TemporaryDirectory(prefix="proprio-df-") as tmp:
            path = os.path.join(tmp, "table.parquet")
            df.to_parquet(path, index=False)
            return read(path, format="parquet", episode=episode, label=label, order=order,
                        **columns)  # fmt: skip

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


# The pipeline and the simulator's other tools (they use the classes above).
from ._recognition import MajorityVote, Preprocessor, Recognizer, Stream, windows  # noqa: E402
from ._sim import render, replay  # noqa: E402
