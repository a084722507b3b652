//! `proprio._proprio`: the Rust half of the `proprio` Python package.
//!
//! Thin bindings, no logic of their own: every function converts its arguments, calls the
//! library crates (`proprio-data`, `proprio-models`, `proprio-sim`) with the GIL released, and
//! converts the result back. The scikit-learn conventions (label encoding, `n_features_in_`,
//! `get_params`) live in the Python layer, `python/proprio/__init__.py`.
//!
//! Errors: a library error becomes a `ValueError` with the library's message (`OSError` for a
//! file that cannot be opened or written); a panic (a bug) is caught before it reaches Python
//! and becomes a `RuntimeError` naming it.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::mpsc::{channel, RecvTimeoutError};
use std::time::Duration;

mod neural;
mod recog;
mod simpy;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use proprio_data::io::{read_dataset, write_parquet, CsvColumns, Format, ReadOptions};
use proprio_data::{DataError, Dataset, Windows};
use proprio_models::{
    argmax, balanced_class_weights, Classifier, Gamma, MaxFeatures, ModelError, RandomForest, Svm,
    Trainer, TrainingSet,
};
use proprio_sim::{select_objects, simulate as sim_simulate, ActionPlan, PlanSource, SimConfig};
use proprio_sim::{SimError, SimOptions};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString};

pub(crate) fn model_err(e: ModelError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn data_err(e: DataError) -> PyErr {
    match e {
        DataError::Io { .. } => PyOSError::new_err(e.to_string()),
        e => PyValueError::new_err(e.to_string()),
    }
}

pub(crate) fn sim_err(e: SimError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A panic's payload as a `RuntimeError`.
fn panic_err(payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let why = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".into());
    PyRuntimeError::new_err(format!(
        "internal error in proprio (a panic, please report it): {why}"
    ))
}

/// Runs `work` without the GIL, turning a panic into a `RuntimeError`: no panic crosses into
/// Python.
pub(crate) fn detached<T: Send>(
    py: Python<'_>,
    work: impl FnOnce() -> PyResult<T> + Send,
) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(work)))
        .unwrap_or_else(|payload| Err(panic_err(payload)))
}

/// Runs long `work` (a fit, a simulation) on a thread of its own while this thread, without
/// the GIL, waits for it and every 50 ms takes the GIL to check for signals
/// (`Python::check_signals`): Ctrl-C raises `KeyboardInterrupt` at once. The library has no
/// way to stop a fit midway, so the abandoned work runs on to its end in the background and
/// its result is dropped. A panic becomes a `RuntimeError`, as in [`detached`].
pub(crate) fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce() -> PyResult<T> + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = channel();
    std::thread::Builder::new()
        .name("proprio-work".into())
        .spawn(move || {
            // The receiver is gone when the caller was interrupted: nothing to tell.
            let _ = tx.send(catch_unwind(AssertUnwindSafe(work)));
        })
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start a worker thread: {e}")))?;
    // A `Receiver` is not `Sync`: the closure below borrows it through a mutex.
    let rx = std::sync::Mutex::new(rx);
    loop {
        let next = py.detach(|| match rx.lock() {
            Ok(rx) => rx.recv_timeout(Duration::from_millis(50)),
            Err(_) => Err(RecvTimeoutError::Disconnected),
        });
        match next {
            Ok(done) => return done.unwrap_or_else(|payload| Err(panic_err(payload))),
            Err(RecvTimeoutError::Timeout) => py.check_signals()?,
            Err(RecvTimeoutError::Disconnected) => {
                return Err(PyRuntimeError::new_err(
                    "internal error in proprio: the worker thread ended without a result",
                ))
            }
        }
    }
}

/// Windows of `w` states × `c` channels from the rows of `x` (each row one flattened window,
/// `[step][channel]`), labelled `y` (0 when predicting).
pub(crate) fn windows_of(
    x: &PyReadonlyArray2<'_, f32>,
    w: usize,
    c: usize,
    y: Option<Vec<usize>>,
) -> PyResult<Windows> {
    let view = x.as_array();
    let n = view.nrows();
    let data: Vec<f32> = match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    };
    let labels = match y {
        Some(y) => {
            if y.len() != n {
                return Err(PyValueError::new_err(format!(
                    "X has {n} windows but y has {} labels",
                    y.len()
                )));
            }
            y
        }
        None => vec![0; n],
    };
    let windows = Windows {
        w,
        c,
        data,
        labels,
        episodes: (0..n).collect(),
        starts: vec![0; n],
    };
    windows.validate().map_err(data_err)?;
    Ok(windows)
}

fn labels_of(y: &PyReadonlyArray1<'_, i64>) -> PyResult<Vec<usize>> {
    y.as_array()
        .iter()
        .map(|&l| {
            usize::try_from(l)
                .map_err(|_| PyValueError::new_err(format!("label index {l} is negative")))
        })
        .collect()
}

/// `None`, `"balanced"` (the CLI's `--class-weight balanced`) or one weight per class.
fn class_weights(
    spec: Option<&Bound<'_, PyAny>>,
    labels: &[usize],
    n_classes: usize,
) -> PyResult<Option<Vec<f64>>> {
    let Some(spec) = spec.filter(|s| !s.is_none()) else {
        return Ok(None);
    };
    if let Ok(s) = spec.cast::<PyString>() {
        let s = s.to_str()?;
        return match s {
            "balanced" => Ok(Some(balanced_class_weights(labels, n_classes))),
            other => Err(PyValueError::new_err(format!(
                "class_weight `{other}`: expected None, \"balanced\" or one weight per class"
            ))),
        };
    }
    Ok(Some(spec.extract::<Vec<f64>>()?))
}

/// scikit-learn's `max_features`: `None` (all), `"sqrt"`, `"log2"`, an int (a count) or a float
/// in (0, 1] (a fraction); the library's [`MaxFeatures`] checks the range.
fn max_features_of(v: &Bound<'_, PyAny>) -> PyResult<MaxFeatures> {
    if v.is_none() {
        return Ok(MaxFeatures::All);
    }
    if v.is_instance_of::<PyBool>() {
        return Err(PyValueError::new_err(
            "max_features must be None, \"sqrt\", \"log2\", an int or a float, not a bool",
        ));
    }
    if v.is_instance_of::<PyInt>() {
        let n: i64 = v.extract()?;
        return usize::try_from(n).map(MaxFeatures::Count).map_err(|_| {
            PyValueError::new_err(format!("max_features must be at least 1, got {n}"))
        });
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(MaxFeatures::Fraction(v.extract()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        let s = s.to_str()?;
        if s == "all" {
            return Err(PyValueError::new_err(
                "max_features `all`: pass None for every feature",
            ));
        }
        return s.parse::<MaxFeatures>().map_err(PyValueError::new_err);
    }
    Err(PyTypeError::new_err(
        "max_features must be None, \"sqrt\", \"log2\", an int or a float",
    ))
}

/// The RBF width: `"scale"`, `"auto"` or a positive float.
fn gamma_of(v: &Bound<'_, PyAny>) -> PyResult<Gamma> {
    if let Ok(s) = v.cast::<PyString>() {
        return match s.to_str()? {
            "scale" => Ok(Gamma::Scale),
            "auto" => Ok(Gamma::Auto),
            other => Err(PyValueError::new_err(format!(
                "gamma `{other}`: expected \"scale\", \"auto\" or a positive float"
            ))),
        };
    }
    if v.is_instance_of::<PyBool>() {
        return Err(PyValueError::new_err(
            "gamma must be a string or a float, not a bool",
        ));
    }
    // The library's check refuses values that are not finite and positive.
    Ok(Gamma::Value(v.extract::<f64>()?))
}

/// The model of `kind` in `bytes` (`Classifier::to_bytes`): the decoders of `proprio-models`
/// and `proprio-neural`, as the CLI's registry; `None` for a kind neither knows.
pub(crate) fn decode(kind: &str, bytes: &[u8]) -> Option<Result<Box<dyn Classifier>, ModelError>> {
    proprio_models::decode(kind, bytes).or_else(|| proprio_neural::decode(kind, bytes))
}

/// A fitted classifier of `proprio-models` (any kind), as `Box<dyn Classifier>`.
#[pyclass(module = "proprio._proprio", name = "Model", frozen)]
pub(crate) struct Model {
    pub(crate) inner: Box<dyn Classifier>,
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_with(
    py: Python<'_>,
    trainer: Box<dyn Trainer>,
    x: PyReadonlyArray2<'_, f32>,
    w: usize,
    c: usize,
    y: PyReadonlyArray1<'_, i64>,
    n_classes: usize,
    class_weight: Option<&Bound<'_, PyAny>>,
    seed: u64,
) -> PyResult<Model> {
    let labels = labels_of(&y)?;
    let cw = class_weights(class_weight, &labels, n_classes)?;
    let windows = windows_of(&x, w, c, Some(labels))?;
    drop((x, y));
    let inner = interruptible(py, move || {
        let data = TrainingSet {
            windows: &windows,
            n_classes,
            class_weight: cw.as_deref(),
            seed,
        };
        trainer.fit(&data).map_err(model_err)
    })?;
    Ok(Model { inner })
}

/// Fits a Random Forest (`RandomForest::params()` with these values, then `check()`).
#[pyfunction]
#[pyo3(signature = (x, w, c, y, n_classes, *, n_trees=100, max_depth=None, min_samples_split=2,
    min_samples_leaf=1, max_features=None, bootstrap=true, class_weight=None, seed=0))]
#[allow(clippy::too_many_arguments)]
fn fit_random_forest(
    py: Python<'_>,
    x: PyReadonlyArray2<'_, f32>,
    w: usize,
    c: usize,
    y: PyReadonlyArray1<'_, i64>,
    n_classes: usize,
    n_trees: usize,
    max_depth: Option<usize>,
    min_samples_split: usize,
    min_samples_leaf: usize,
    max_features: Option<&Bound<'_, PyAny>>,
    bootstrap: bool,
    class_weight: Option<&Bound<'_, PyAny>>,
    seed: u64,
) -> PyResult<Model> {
    let max_features = match max_features {
        Some(v) => max_features_of(v)?,
        None => MaxFeatures::All,
    };
    let trainer = RandomForest::params()
        .n_trees(n_trees)
        .max_depth(max_depth)
        .min_samples_split(min_samples_split)
        .min_samples_leaf(min_samples_leaf)
        .max_features(max_features)
        .bootstrap(bootstrap)
        .check()
        .map_err(model_err)?;
    fit_with(
        py,
        Box::new(trainer),
        x,
        w,
        c,
        y,
        n_classes,
        class_weight,
        seed,
    )
}

/// Fits an RBF C-SVC (`Svm::params()` with these values, then `check()`).
#[pyfunction]
#[pyo3(signature = (x, w, c, y, n_classes, *, svm_c=1.0, gamma=None, tol=1e-3, cache_mb=200.0,
    shrinking=true, probability=true, class_weight=None, seed=0))]
#[allow(clippy::too_many_arguments)]
fn fit_svm(
    py: Python<'_>,
    x: PyReadonlyArray2<'_, f32>,
    w: usize,
    c: usize,
    y: PyReadonlyArray1<'_, i64>,
    n_classes: usize,
    svm_c: f64,
    gamma: Option<&Bound<'_, PyAny>>,
    tol: f64,
    cache_mb: f64,
    shrinking: bool,
    probability: bool,
    class_weight: Option<&Bound<'_, PyAny>>,
    seed: u64,
) -> PyResult<Model> {
    let gamma = match gamma {
        Some(g) if !g.is_none() => gamma_of(g)?,
        _ => Gamma::Scale,
    };
    let trainer = Svm::params()
        .c(svm_c)
        .gamma(gamma)
        .tol(tol)
        .cache_mb(cache_mb)
        .shrinking(shrinking)
        .probability(probability)
        .check()
        .map_err(model_err)?;
    fit_with(
        py,
        Box::new(trainer),
        x,
        w,
        c,
        y,
        n_classes,
        class_weight,
        seed,
    )
}

#[pymethods]
impl Model {
    /// The model kind (`rf`, `svm`, ...), as in model bundles.
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    #[getter]
    fn n_classes(&self) -> usize {
        self.inner.n_classes()
    }

    /// `(w, c)`: states × channels of the windows the model was fitted on.
    #[getter]
    fn input_shape(&self) -> (usize, usize) {
        self.inner.input_shape()
    }

    /// Probabilities, `(n, n_classes)`: `Classifier::try_predict_proba`.
    fn predict_proba<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f32>,
        w: usize,
        c: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let windows = windows_of(&x, w, c, None)?;
        let m = self.inner.n_classes();
        let p = detached(py, || {
            self.inner.try_predict_proba(&windows).map_err(model_err)
        })?;
        let n = windows.len();
        let a = Array2::from_shape_vec((n, m), p)
            .map_err(|e| PyRuntimeError::new_err(format!("internal error in proprio: {e}")))?;
        Ok(a.into_pyarray(py))
    }

    /// Class indices, `(n,)`: the argmax of each window's probabilities (the first on ties).
    fn predict<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f32>,
        w: usize,
        c: usize,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let windows = windows_of(&x, w, c, None)?;
        let m = self.inner.n_classes();
        let idx = detached(py, || {
            let p = self.inner.try_predict_proba(&windows).map_err(model_err)?;
            Ok(p.chunks(m.max(1))
                .map(|r| argmax(r) as i64)
                .collect::<Vec<i64>>())
        })?;
        Ok(idx.into_pyarray(py))
    }

    /// The fitted parameters (`Classifier::to_bytes`), read back by [`Model::from_bytes`].
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_bytes())
    }

    /// Reads a model of `kind` from the bytes of `to_bytes` ([`decode`]).
    #[staticmethod]
    fn from_bytes(kind: &str, data: &[u8]) -> PyResult<Model> {
        match decode(kind, data) {
            Some(r) => Ok(Model {
                inner: r.map_err(model_err)?,
            }),
            None => Err(PyValueError::new_err(format!(
                "unknown model kind `{kind}`"
            ))),
        }
    }

    fn __repr__(&self) -> String {
        let (w, c) = self.inner.input_shape();
        format!(
            "Model(kind={:?}, n_classes={}, input_shape=({w}, {c}))",
            self.inner.kind(),
            self.inner.n_classes()
        )
    }
}

/// A `proprio_data::Dataset`: episodes sharing one channel list, and the class list.
#[pyclass(module = "proprio._proprio", name = "Dataset", frozen)]
pub(crate) struct PyDataset {
    pub(crate) inner: Dataset,
}

impl PyDataset {
    fn meta_keys_vec(&self) -> Vec<String> {
        let keys: std::collections::BTreeSet<&String> = self
            .inner
            .episodes
            .iter()
            .flat_map(|e| e.meta.keys())
            .collect();
        keys.into_iter().cloned().collect()
    }
}

#[pymethods]
impl PyDataset {
    fn __len__(&self) -> usize {
        self.inner.episodes.len()
    }

    /// Class names, in class-index order.
    #[getter]
    fn classes(&self) -> Vec<String> {
        self.inner.classes.clone()
    }

    /// `(name, role)` of each channel, in column order.
    #[getter]
    fn channels(&self) -> Vec<(String, &'static str)> {
        self.inner
            .channels
            .iter()
            .map(|c| (c.name.clone(), c.role.as_str()))
            .collect()
    }

    /// Episode ids, in order.
    #[getter]
    fn ids(&self) -> Vec<String> {
        self.inner.episodes.iter().map(|e| e.id.clone()).collect()
    }

    /// Each episode's label (class name).
    #[getter]
    fn labels(&self) -> Vec<String> {
        self.inner
            .episodes
            .iter()
            .map(|e| e.label.clone())
            .collect()
    }

    /// The metadata keys of any episode (e.g. `plan`, `session`), sorted.
    #[getter]
    fn meta_keys(&self) -> Vec<String> {
        self.meta_keys_vec()
    }

    /// One metadata value per episode (`None` where an episode lacks the key).
    fn meta(&self, key: &str) -> Vec<Option<String>> {
        self.inner
            .episodes
            .iter()
            .map(|e| e.get(key).map(str::to_string))
            .collect()
    }

    /// The states of episode `i`: a `(steps, channels)` float64 array.
    fn episode<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.episodes.len();
        let e = self.inner.episodes.get(i).ok_or_else(|| {
            pyo3::exceptions::PyIndexError::new_err(format!(
                "episode {i} out of range for {n} episodes"
            ))
        })?;
        let a = Array2::from_shape_vec((e.len(), e.n_channels), e.values.clone())
            .map_err(|err| PyRuntimeError::new_err(format!("internal error in proprio: {err}")))?;
        Ok(a.into_pyarray(py))
    }

    /// The table of the native Parquet layout, column by column (`episode`, `label`, `step`,
    /// the metadata keys, the channels): one row per step, an empty episode one row whose
    /// step and channels are missing (NaN).
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let ds = &self.inner;
        let keys = self.meta_keys_vec();
        let rows: usize = ds.episodes.iter().map(|e| e.len().max(1)).sum();
        let any_empty = ds.episodes.iter().any(|e| e.is_empty());
        let mut episode = Vec::with_capacity(rows);
        let mut label = Vec::with_capacity(rows);
        let mut step_i: Vec<i64> = Vec::with_capacity(rows);
        let mut step_f: Vec<f64> = Vec::new();
        let mut metas: Vec<Vec<Option<&str>>> =
            keys.iter().map(|_| Vec::with_capacity(rows)).collect();
        let mut chans: Vec<Vec<f64>> = ds
            .channels
            .iter()
            .map(|_| Vec::with_capacity(rows))
            .collect();
        for e in &ds.episodes {
            let n = e.len();
            for t in 0..n.max(1) {
                episode.push(e.id.as_str());
                label.push(e.label.as_str());
                for (m, k) in metas.iter_mut().zip(&keys) {
                    m.push(e.get(k));
                }
                if n == 0 {
                    step_f.push(f64::NAN);
                    chans.iter_mut().for_each(|c| c.push(f64::NAN));
                } else {
                    step_i.push(t as i64);
                    step_f.push(t as f64);
                    for (c, &v) in chans.iter_mut().zip(e.state(t)) {
                        c.push(v);
                    }
                }
            }
        }
        let out = PyDict::new(py);
        out.set_item("episode", PyList::new(py, episode)?)?;
        out.set_item("label", PyList::new(py, label)?)?;
        if any_empty {
            out.set_item("step", step_f.into_pyarray(py))?;
        } else {
            out.set_item("step", step_i.into_pyarray(py))?;
        }
        for (k, m) in keys.iter().zip(metas) {
            out.set_item(k, PyList::new(py, m)?)?;
        }
        for (ch, v) in ds.channels.iter().zip(chans) {
            out.set_item(&ch.name, v.into_pyarray(py))?;
        }
        Ok(out)
    }

    /// Writes the native Parquet file (`proprio_data::io::write_parquet`, atomic).
    fn write_parquet(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        detached(py, || write_parquet(&self.inner, &path).map_err(data_err))
    }

    fn __repr__(&self) -> String {
        let ds = &self.inner;
        format!(
            "Dataset({} episodes, {} states, classes {:?}, channels {:?})",
            ds.episodes.len(),
            ds.episodes.iter().map(|e| e.len()).sum::<usize>(),
            ds.classes,
            ds.channels
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
        )
    }
}

/// A list of column names: a list of strings, or one comma-separated string (as the CLI's
/// `--angle-cols a,b`).
fn names(v: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(Vec::new());
    };
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(s
            .to_str()?
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(str::to_string)
            .collect());
    }
    v.extract::<Vec<String>>()
}

/// Reads a recording (`proprio_data::io::read_dataset`): CSV (plain or gzip), UEA `.ts` or
/// Parquet; the columns name CSV columns as the CLI's `--episode-col`, `--angle-cols`, ...
#[pyfunction]
#[pyo3(signature = (path, *, format=None, episode=None, label=None, angles=None, torques=None,
    actions=None, signals=None, truth=None, groups=None, order=None))]
#[allow(clippy::too_many_arguments)]
fn read(
    py: Python<'_>,
    path: PathBuf,
    format: Option<&str>,
    episode: Option<String>,
    label: Option<String>,
    angles: Option<&Bound<'_, PyAny>>,
    torques: Option<&Bound<'_, PyAny>>,
    actions: Option<&Bound<'_, PyAny>>,
    signals: Option<&Bound<'_, PyAny>>,
    truth: Option<&Bound<'_, PyAny>>,
    groups: Option<&Bound<'_, PyAny>>,
    order: Option<String>,
) -> PyResult<PyDataset> {
    let format = format
        .map(|f| f.parse::<Format>().map_err(PyValueError::new_err))
        .transpose()?;
    let opts = ReadOptions {
        format,
        columns: CsvColumns {
            episode,
            label,
            angles: names(angles)?,
            torques: names(torques)?,
            actions: names(actions)?,
            signals: names(signals)?,
            truth: names(truth)?,
            groups: names(groups)?,
            order,
        },
    };
    let inner = detached(py, move || read_dataset(&path, &opts).map_err(data_err))?;
    Ok(PyDataset { inner })
}

/// Simulated episodes (`proprio_sim::simulate`): `objects` as the CLI's `--objects` (`paper`,
/// `generalization`, `openhand`, names, a JSON file), `plans` the number of fixed plans
/// (`--plans`; `None`: random primitives), `config` a TOML file over the default hand.
#[pyfunction]
#[pyo3(signature = (objects="paper", *, episodes=10, steps=100, seed=0, sessions=1,
    keep_drops=false, noise=true, plans=None, plan_seed=0, config=None))]
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    objects: &str,
    episodes: usize,
    steps: usize,
    seed: u64,
    sessions: usize,
    keep_drops: bool,
    noise: bool,
    plans: Option<usize>,
    plan_seed: u64,
    config: Option<PathBuf>,
) -> PyResult<PyDataset> {
    let objects = objects.to_string();
    let inner = interruptible(py, move || {
        let cfg = match &config {
            Some(p) => SimConfig::from_file(p).map_err(sim_err)?,
            None => SimConfig::default(),
        };
        let objects = select_objects(&objects).map_err(sim_err)?;
        let plans = match plans {
            None => PlanSource::Random,
            Some(0) => return Err(PyValueError::new_err("plans must be at least 1")),
            Some(k) => PlanSource::Plans {
                plans: ActionPlan::fixed_set(&cfg.episode.plan_params(), k, steps, plan_seed),
                steps: None,
            },
        };
        let opts = SimOptions {
            episodes,
            steps,
            seed,
            sessions,
            keep_drops,
            plans,
            noise,
        };
        let (ds, _summary) = sim_simulate(&cfg, &objects, &opts, &|| {}).map_err(sim_err)?;
        Ok(ds)
    })?;
    Ok(PyDataset { inner })
}

#[pymodule]
fn _proprio(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_class::<PyDataset>()?;
    m.add_function(wrap_pyfunction!(fit_random_forest, m)?)?;
    m.add_function(wrap_pyfunction!(fit_svm, m)?)?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_class::<recog::FittedPipeline>()?;
    m.add_class::<recog::PyRecognizer>()?;
    m.add_class::<recog::PyStream>()?;
    m.add_class::<recog::PyMajorityVote>()?;
    m.add_function(wrap_pyfunction!(neural::fit_network, m)?)?;
    m.add_function(wrap_pyfunction!(recog::windows, m)?)?;
    m.add_function(wrap_pyfunction!(recog::fit_standardization, m)?)?;
    m.add_function(wrap_pyfunction!(recog::preprocess_windows, m)?)?;
    m.add_function(wrap_pyfunction!(recog::fit_pipeline, m)?)?;
    m.add_function(wrap_pyfunction!(simpy::replay, m)?)?;
    m.add_function(wrap_pyfunction!(simpy::render, m)?)?;
    m.add_function(wrap_pyfunction!(simpy::openhand_replay_columns, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
