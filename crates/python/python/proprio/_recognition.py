"""The recognition pipeline: windows, the preprocessing, model files, streaming and the vote.

Thin wrappers over ``proprio-recognition`` (``proprio._proprio``); the work runs in Rust with
the GIL released.
"""

from __future__ import annotations

import json
import numbers
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, clone
from sklearn.utils.validation import check_is_fitted, validate_data

from . import _proprio


class Windows(tuple):
    """``(X, y, groups)``, which unpacks as a tuple, with what else the windows know:
    ``episodes`` (the index of each window's episode in its dataset), ``starts`` (the step each
    window starts at) and ``channels`` (``(name, role)`` of the last axis of X)."""

    def __new__(cls, X, y, groups, *, episodes, starts, channels):
        self = super().__new__(cls, (X, y, groups))
        self.X, self.y, self.groups = X, y, groups
        self.episodes, self.starts, self.channels = episodes, starts, channels
        return self


def _groups_of(dataset, episodes, groups):
    if groups is None or groups == "episode":
        return np.asarray(dataset.ids, dtype=object)[episodes]
    if isinstance(groups, str):
        values = dataset.meta(groups)
        if all(v is None for v in values):
            raise ValueError(
                f"groups `{groups}`: no episode has this metadata key; the data has: "
                f"{', '.join(['episode'] + list(dataset.meta_keys))}"
            )
        return np.asarray(values, dtype=object)[episodes]
    raise ValueError(f"groups must be 'episode', a metadata key or None, got {groups!r}")


def windows(dataset, w, stride=1, *, features="angles,torques", reference="first", groups="episode"):
    """Windows of ``w`` states every ``stride`` steps of each episode, as NumPy arrays.

    Returns ``(X, y, groups)`` (a :class:`Windows`): X ``(n, w, c)`` float32 with the channels of
    the ``features`` roles (``"angles,torques"``, the paper's best state; ``"all"``), each
    episode zero-referenced to its first state (``reference="first"``, paper §II-B: a step of
    the episode, so it is done here; ``"none"`` keeps raw values), neither standardized nor
    filtered (that is :class:`Preprocessor`'s); y the episode's label of each window; groups its
    episode id (``groups="episode"``) or a metadata value such as the action plan
    (``groups="plan"``), for ``GroupKFold``. An episode shorter than ``w`` gives no window.
    """
    (x, labels, episodes, starts), channels = _proprio.windows(
        dataset._inner, _int("w", w), _int("stride", stride), features=features, reference=reference
    )
    X = x.reshape(len(x), w, len(channels))
    y = np.asarray(dataset.classes, dtype=object)[labels]
    return Windows(
        X,
        y,
        _groups_of(dataset, episodes, groups),
        episodes=episodes,
        starts=starts,
        channels=channels,
    )


def _int(name, v):
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise ValueError(f"{name} must be an int, got {v!r}")
    if v < 0:
        raise ValueError(f"{name} must be at least 0, got {v}")
    return int(v)


def _filter_text(f):
    """``None``, a cutoff in Hz, or the library's text (``"2.5"``, ``"none"``)."""
    if f is None:
        return None
    if isinstance(f, bool):
        raise ValueError(f"filter must be None or a cutoff in Hz, not {f!r}")
    if isinstance(f, numbers.Real):
        return repr(float(f))
    return str(f)


def _cutoff(f):
    """The filter of a :class:`Preprocessor`: ``None`` or a cutoff in Hz."""
    if f is None or (isinstance(f, str) and f.strip() == "none"):
        return None
    if isinstance(f, bool) or not isinstance(f, (numbers.Real, str)):
        raise ValueError(f"filter must be None or a cutoff in Hz, got {f!r}")
    if isinstance(f, str):
        try:
            return float(f.strip().removesuffix("Hz"))
        except ValueError:
            raise ValueError(
                f"filter `{f}`: expected None or a cutoff in Hz such as 2.5 (the `auto` "
                "search needs a classifier: `proprio train --filter auto`)"
            ) from None
    return float(f)


class Preprocessor(TransformerMixin, BaseEstimator):
    """The per-window preprocessing of paper §II-B as a scikit-learn transformer.

    X holds windows ``(n, w, c)`` (from :func:`windows`, which zero-references each episode:
    a window alone does not know its episode's first state), or flattened rows ``(n, w * c)``
    of windows of the shape fitted on (2-D X at fit time is windows of one state).

    * ``standardize``: each channel standardized with the mean and deviation of every state of
      the training windows (``Preprocessor::fit``'s Welford; a constant channel keeps
      deviation 1);
    * ``filter``: ``None`` or a cutoff in Hz: the zero-phase Butterworth low-pass of order
      ``filter_order`` at ``rate_hz``, applied to each window on its own
      (``Preprocessor::window``, as training and streaming do);
    * ``window_features``: ``"raw"`` (the states), ``"stats"`` (13 statistics of each channel
      and of its differences, 26 rows) or ``"raw+stats"``.

    ``transform`` returns windows ``(n, rows, c)`` float32 (``output="windows"``, what proprio's
    estimators read) or flattened rows (``output="flat"``, for scikit-learn's).
    """

    def __init__(
        self,
        *,
        standardize=True,
        filter=None,
        filter_order=4,
        rate_hz=10.0,
        window_features="raw",
        output="windows",
    ):
        self.standardize = standardize
        self.filter = filter
        self.filter_order = filter_order
        self.rate_hz = rate_hz
        self.window_features = window_features
        self.output = output

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        # The output is float32 (the models read float32), whatever the input.
        tags.transformer_tags.preserves_dtype = ["float32"]
        return tags

    @staticmethod
    def _shape(X):
        if getattr(X, "ndim", None) == 3:
            X = np.asarray(X)
            n, w, c = X.shape
            return X.reshape(n, w * c), (w, c)
        return X, None

    def fit(self, X, y=None):
        """Fits the standardization on the states of the windows X."""
        X, shape = self._shape(X)
        X = validate_data(self, X, dtype=np.float64, order="C")
        self.window_shape_ = shape if shape is not None else (1, X.shape[1])
        w, c = self.window_shape_
        if self.output not in ("windows", "flat"):
            raise ValueError(f"output must be 'windows' or 'flat', got {self.output!r}")
        if self.standardize:
            mean, std = _proprio.fit_standardization(X, w, c)
        else:
            mean, std = [0.0] * c, [1.0] * c
        self.mean_ = np.asarray(mean)
        self.scale_ = np.asarray(std)
        # Checks the filter and the window features once, on one window.
        _, self.rows_ = self._run(X[:1])
        return self

    def _run(self, X):
        w, c = self.window_shape_
        return _proprio.preprocess_windows(
            X,
            w,
            c,
            self.mean_.tolist(),
            self.scale_.tolist(),
            filter=_cutoff(self.filter),
            filter_order=_int("filter_order", self.filter_order),
            rate_hz=float(self.rate_hz),
            window_features=self.window_features,
        )

    def transform(self, X):
        """The model input of windows X: ``(n, rows, c)`` float32, or ``(n, rows * c)``."""
        check_is_fitted(self, "mean_")
        X, shape = self._shape(X)
        if shape is not None and shape != self.window_shape_:
            raise ValueError(
                f"X holds windows of {shape[0]} × {shape[1]}, the preprocessor was fitted on "
                f"{self.window_shape_[0]} × {self.window_shape_[1]}"
            )
        X = validate_data(self, X, reset=False, dtype=np.float64, order="C")
        out, rows = self._run(X)
        if self.output == "flat":
            return out
        return out.reshape(len(out), rows, self.window_shape_[1])


@dataclass
class Steps:
    """What streaming recognition said at each step from the ``w``-th state on (one row per
    step): ``step`` (index of the newest state), ``probabilities`` ``(k, m)`` of the newest
    window, ``prediction`` (the vote's class so far, by name), ``certainty`` (its top sum over
    the windows so far), ``calibrated`` (the certainty calibrated, NaN without a calibrator)
    and ``windows`` (voted so far)."""

    step: np.ndarray
    probabilities: np.ndarray
    prediction: np.ndarray
    certainty: np.ndarray
    calibrated: np.ndarray
    windows: np.ndarray

    def __len__(self):
        return len(self.step)

    @property
    def final(self):
        """The vote's answer after the last step (``None`` before a whole window)."""
        return self.prediction[-1] if len(self.prediction) else None

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(
            dict(
                step=self.step,
                predicted=self.prediction,
                certainty=self.certainty,
                calibrated=self.calibrated,
                windows=self.windows,
            )
        )


class Stream:
    """Live recognition: :meth:`push` one state at a time (the model's channels, in order)."""

    def __init__(self, inner, classes):
        self._inner = inner
        self._classes = classes

    def push(self, state):
        """``None`` until a whole window has arrived, then a dict: ``step``, ``probabilities``,
        ``prediction`` (a class name), ``certainty``, ``calibrated`` (``None`` without a
        calibrator), ``windows``."""
        out = self._inner.push(np.asarray(state, dtype=np.float64).tolist())
        if out is not None:
            out["prediction"] = self._classes[out["prediction"]]
        return out

    @property
    def vote(self):
        """The vote so far: ``(prediction or None, certainty, windows, distribution)``."""
        p, c, k, d = self._inner.vote()
        return (None if p is None else self._classes[p], c, k, np.asarray(d))


class Recognizer:
    """A trained recognizer: preprocessing, window length, classifier, classes; one model file.

    Files are shared with the CLI both ways: :meth:`load` reads what ``proprio train`` writes
    (rf, svm, minirocket, multirocket-hydra; the networks' files need the CLI), :meth:`save`
    writes what ``proprio eval``, ``recognize`` and ``live`` read.
    """

    def __init__(self, inner):
        self._inner = inner

    @classmethod
    def load(cls, path):
        """Reads a model file (``OSError`` when it cannot be read, ``ValueError`` when it is
        not a valid model file)."""
        return cls(_proprio.Recognizer.load(path))

    def save(self, path):
        """Writes the model file (atomically)."""
        self._inner.save(path)

    @classmethod
    def train(
        cls,
        dataset,
        estimator=None,
        *,
        window=100,
        stride=1,
        features="angles,torques",
        reference="first",
        filter=None,
        filter_order=4,
        rate_hz=10.0,
        window_features="raw",
    ):
        """Trains on ``dataset`` as ``proprio train`` does: the preprocessing fitted on all
        training states (``Preprocessor::fit``), windows of ``window`` states every
        ``stride`` steps, then ``estimator`` (a proprio classifier, default
        ``RandomForest(random_state=0)``; it is cloned) fitted on them. ``filter``: ``None``
        or a cutoff in Hz (``"auto"`` is the CLI's). The file written by :meth:`save` has no
        calibrator (``proprio train`` fits one on held-out episodes)."""
        from . import RandomForest, _Classifier, _seed

        estimator = RandomForest(random_state=0) if estimator is None else clone(estimator)
        if not isinstance(estimator, _Classifier):
            raise ValueError(
                f"estimator must be a proprio classifier (RandomForest, SVM), got "
                f"{type(estimator).__name__}: a model file holds a proprio model"
            )
        if window_features != "raw":
            # `PipelineConfig::check_trainer`, as `proprio train` refuses the pair.
            from . import FCNN, _Network

            if isinstance(estimator, _Network) and not isinstance(estimator, FCNN):
                raise ValueError(
                    f"window_features = {window_features}: {estimator._network} reads a window "
                    "as a sequence of states, but these windows are statistics, not time steps; "
                    "use window_features = raw"
                )
            if isinstance(estimator, FCNN):
                if estimator.augment == "delay":
                    raise ValueError(
                        f"window_features = {window_features}: the delay augmentation shifts "
                        "windows in time, but these windows are statistics, not time steps; "
                        "use augment = none"
                    )
                # No time to shift in statistics (the CLI's registry does the same).
                estimator.set_params(augment="none")
        # The seed the fit will use, drawn now when random_state is not one, so that the
        # model file names it (as `proprio train --seed`).
        seed = _seed(estimator.random_state)
        estimator.set_params(random_state=seed)
        fitted, (x, labels, _, _) = _proprio.fit_pipeline(
            dataset._inner,
            window=_int("window", window),
            stride=_int("stride", stride),
            features=features,
            reference=reference,
            filter=_filter_text(filter),
            filter_order=_int("filter_order", filter_order),
            rate_hz=float(rate_hz),
            window_features=window_features,
            class_weight="balanced" if estimator.class_weight == "balanced" else "none",
            seed=seed,
        )
        if len(x) == 0:
            longest = max((dataset.episode(i).shape[0] for i in range(len(dataset))), default=0)
            raise ValueError(
                f"window = {window}: no training windows: all {len(dataset)} episodes are "
                f"shorter than the window length (the longest has {longest} states)"
            )
        X = x.reshape(len(x), fitted.rows, len(fitted.channels))
        y = np.asarray(dataset.classes, dtype=object)[labels]
        estimator.fit(X, y)
        settings = [
            ("written by", f"proprio {_proprio.__version__} (Python)"),
            ("estimator", repr(estimator)),
        ]
        return cls(
            _proprio.Recognizer.assemble(
                fitted,
                estimator.model_,
                [str(c) for c in estimator.classes_],
                settings=settings,
            )
        )

    @property
    def classes(self):
        return self._inner.classes

    @property
    def window(self):
        """Window length ``w`` (states)."""
        return self._inner.window

    @property
    def channels(self):
        """The model's input channels ``(name, role)``, in the order states are read."""
        return self._inner.channels

    @property
    def kind(self):
        return self._inner.kind

    @property
    def calibrated(self):
        """Whether the vote's certainty is calibrated (the file has a calibrator)."""
        return self._inner.calibrated

    @property
    def pipeline(self):
        """The pipeline configuration stored in the file (a dict; ``None`` in old files)."""
        p = self._inner.pipeline
        return None if p is None else json.loads(p)

    @property
    def model(self):
        """The classifier (``proprio._proprio.Model``)."""
        return self._inner.model

    def windows(self, dataset, stride=1, *, groups="episode"):
        """All windows of ``dataset``, preprocessed exactly as in training and streaming:
        ``(X, y, groups)``, X ``(n, rows, c)`` float32."""
        x, labels, episodes, starts = self._inner.windows(dataset._inner, _int("stride", stride))
        X = x.reshape(len(x), self._inner.rows, len(self.channels))
        y = np.asarray(self.classes, dtype=object)[labels]
        return Windows(
            X,
            y,
            _groups_of(dataset, episodes, groups),
            episodes=episodes,
            starts=starts,
            channels=self.channels,
        )

    def predict_proba(self, X):
        """Probabilities ``(n, m)`` of preprocessed windows X (from :meth:`windows`)."""
        X = np.ascontiguousarray(X, dtype=np.float32)
        return self._inner.predict_proba(X.reshape(len(X), -1))

    def recognize(self, states, *, episode=None, vote_windows=None):
        """Streams states step by step through the recognizer, as ``proprio recognize``:
        ``states`` is a ``(steps, c)`` array of the model's channels in order (one episode),
        or a :class:`Dataset` (its channels matched by name), then ``episode`` picks one
        (an index or an id) and ``None`` streams each. Returns :class:`Steps` (a dict of them
        by episode id for a whole dataset). ``vote_windows``: stop adding to the vote after
        that many windows."""
        from . import Dataset

        if isinstance(states, Dataset):
            if episode is None:
                return {
                    id_: self._steps(self._inner.states_of(states._inner, i), vote_windows)
                    for i, id_ in enumerate(states.ids)
                }
            if isinstance(episode, str):
                if episode not in states.ids:
                    raise ValueError(f"no episode `{episode}` ({len(states)} episodes)")
                episode = states.ids.index(episode)
            return self._steps(self._inner.states_of(states._inner, episode), vote_windows)
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 2:
            raise ValueError(
                f"states must be a (steps, channels) array, got {states.ndim} dimensions"
            )
        return self._steps(states, vote_windows)

    def _steps(self, states, vote_windows):
        out = self._inner.recognize(np.ascontiguousarray(states), vote_windows)
        classes = np.asarray(self.classes, dtype=object)
        out["prediction"] = classes[out["prediction"]]
        return Steps(**out)

    def stream(self, vote_windows=None):
        """A :class:`Stream` for live states."""
        return Stream(self._inner.stream(vote_windows), self.classes)

    def __repr__(self):
        return repr(self._inner)


class MajorityVote:
    """The majority vote of paper eq. 6, ``argmax_i Σ_t p_t`` (``MajorityVote`` of
    ``proprio-recognition``).

    ``classes``: a number of classes, or their names (then :attr:`prediction` is a name).
    """

    def __init__(self, classes):
        if isinstance(classes, numbers.Integral) and not isinstance(classes, bool):
            self.classes = None
            n = int(classes)
        else:
            self.classes = np.asarray(list(classes), dtype=object)
            n = len(self.classes)
        self._inner = _proprio.MajorityVote(n)

    @classmethod
    def of(cls, estimator, X):
        """The vote of a fitted classifier over the windows X of one episode."""
        vote = cls(estimator.classes_)
        vote.add(estimator.predict_proba(X))
        return vote

    def add(self, p):
        """Adds one window's distribution ``(m,)``, or several ``(k, m)``."""
        p = np.ascontiguousarray(p, dtype=np.float64)
        if p.ndim == 1:
            self._inner.add(p)
        elif p.ndim == 2:
            self._inner.add_rows(p)
        else:
            raise ValueError(f"a distribution has 1 or 2 dimensions, got {p.ndim}")
        return self

    @property
    def count(self):
        """Windows voted so far."""
        return self._inner.count

    @property
    def prediction_index(self):
        return self._inner.prediction

    @property
    def prediction(self):
        """The class with the largest sum (a name when the vote has names; ``None`` before the
        first window)."""
        i = self._inner.prediction
        if i is None or self.classes is None:
            return i
        return self.classes[i]

    @property
    def certainty(self):
        """The top sum over the windows: the mean probability of the predicted class."""
        return self._inner.certainty

    @property
    def distribution(self):
        """``Σ p_t / T``."""
        return np.asarray(self._inner.distribution)

    def __repr__(self):
        return (
            f"MajorityVote(prediction={self.prediction!r}, certainty={self.certainty:.4f}, "
            f"windows={self.count})"
        )
