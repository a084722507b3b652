//! The recognition pipeline of `proprio-recognition`: windows, the preprocessing, model bundles
//! (`Recognizer`), streaming recognition and the majority vote.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use proprio_data::{Channel, Dataset, Episode, Role, Windows};
use proprio_recognition::pipeline::{windows_for, WindowSet};
use proprio_recognition::{
    Bundle, ClassWeight, FeatureSet, FilterChoice, LowPass, MajorityVote, PipelineConfig,
    Preprocessor, RecognitionError, Recognizer, Reference, Source, StepOutput, StreamingRecognizer,
    TrainSummary, WindowFeatures,
};
use pyo3::exceptions::{PyIndexError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{data_err, detached, model_err, windows_of, Model, PyDataset};

/// A recognition error as a Python exception with the library's message: `OSError` for a file,
/// `ValueError` otherwise.
pub(crate) fn rec_err(e: RecognitionError) -> PyErr {
    match e {
        RecognitionError::Data(d) => data_err(d),
        RecognitionError::Model(m) => model_err(m),
        e @ RecognitionError::Bundle { .. } => PyOSError::new_err(e.to_string()),
        e => PyValueError::new_err(e.to_string()),
    }
}

fn parse<T: std::str::FromStr<Err = String>>(v: &str) -> PyResult<T> {
    v.parse::<T>().map_err(PyValueError::new_err)
}

fn internal(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(format!("internal error in proprio: {e}"))
}

/// `(n, rows * c)` float32 rows, the window labels, episode indices and start steps.
type WindowArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
);

fn window_arrays(py: Python<'_>, set: WindowSet) -> PyResult<WindowArrays<'_>> {
    let w = set.windows;
    let n = w.len();
    let x = Array2::from_shape_vec((n, w.w * w.c), w.data).map_err(internal)?;
    let to_i64 = |v: Vec<usize>| v.into_iter().map(|u| u as i64).collect::<Vec<i64>>();
    Ok((
        x.into_pyarray(py),
        to_i64(w.labels).into_pyarray(py),
        to_i64(w.episodes).into_pyarray(py),
        to_i64(w.starts).into_pyarray(py),
    ))
}

fn filter_of(
    cutoff: Option<f64>,
    order: usize,
    rate_hz: f64,
) -> Result<Option<LowPass>, RecognitionError> {
    cutoff.map(|c| LowPass::new(c, order, rate_hz)).transpose()
}

/// Windows of `dataset` (`proprio_recognition::pipeline::windows_for`): the channels of the
/// `features` roles, zero-referenced to each episode's first state (`reference = first`), not
/// standardized, not filtered. Returns the rows `(n, w * c)`, class indices of the dataset,
/// episode indices, start steps and the channels `(name, role)`.
#[pyfunction]
#[pyo3(signature = (dataset, w, stride=1, *, features="angles,torques", reference="first"))]
pub(crate) fn windows<'py>(
    py: Python<'py>,
    dataset: &PyDataset,
    w: usize,
    stride: usize,
    features: &str,
    reference: &str,
) -> PyResult<(WindowArrays<'py>, Vec<(String, &'static str)>)> {
    let features: FeatureSet = parse(features)?;
    let reference: Reference = parse(reference)?;
    let ds = &dataset.inner;
    let (set, channels) = detached(py, || {
        Windows::try_count(0, w, stride).map_err(data_err)?;
        let mut pre = Preprocessor::fit(ds, &features, reference, None).map_err(rec_err)?;
        // Zero-referencing alone: standardizing with mean 0 and deviation 1 leaves each value
        // exactly as it is.
        pre.mean.iter_mut().for_each(|m| *m = 0.0);
        pre.std.iter_mut().for_each(|s| *s = 1.0);
        let set = windows_for(&pre, ds, w, stride).map_err(rec_err)?;
        Ok((set, pre.channels))
    })?;
    let channels = channels
        .into_iter()
        .map(|c| (c.name, c.role.as_str()))
        .collect();
    Ok((window_arrays(py, set)?, channels))
}

/// The states of windows `x` (`(n, w * c)`, float64) as one episode of `c` signal channels.
fn states_dataset(x: &PyReadonlyArray2<'_, f64>, c: usize) -> PyResult<Dataset> {
    let view = x.as_array();
    let values: Vec<f64> = view.iter().copied().collect();
    let channels = (0..c)
        .map(|k| Channel::new(format!("x{k}"), Role::Signal))
        .collect();
    let ep = Episode::try_new("windows", "-", c, values).map_err(data_err)?;
    Dataset::new(channels, vec![ep]).map_err(data_err)
}

/// The preprocessor of windows of `c` channels, without zero-referencing (windows of
/// [`windows`] are referenced already).
fn window_preprocessor(
    c: usize,
    mean: Vec<f64>,
    std: Vec<f64>,
    filter: Option<LowPass>,
    window_features: WindowFeatures,
) -> Preprocessor {
    Preprocessor {
        channels: (0..c)
            .map(|k| Channel::new(format!("x{k}"), Role::Signal))
            .collect(),
        reference: Reference::None,
        filter,
        mean,
        std,
        window_features,
    }
}

/// Per-channel mean and standard deviation of every state of the windows `x` (`(n, w * c)`):
/// `Preprocessor::fit` (Welford; a constant channel keeps deviation 1).
#[pyfunction]
pub(crate) fn fit_standardization(
    py: Python<'_>,
    x: PyReadonlyArray2<'_, f64>,
    w: usize,
    c: usize,
) -> PyResult<(Vec<f64>, Vec<f64>)> {
    if w == 0 || c == 0 || x.as_array().ncols() != w * c {
        return Err(PyValueError::new_err(format!(
            "windows of {w} × {c} need {} values per row, X has {}",
            w * c,
            x.as_array().ncols()
        )));
    }
    let ds = states_dataset(&x, c)?;
    drop(x);
    detached(py, move || {
        let p = Preprocessor::fit(&ds, &FeatureSet::All, Reference::None, None).map_err(rec_err)?;
        Ok((p.mean, p.std))
    })
}

/// The model input of windows `x` (`(n, w * c)`, float64): each state standardized with
/// `mean`/`std` (`Preprocessor::standardize`), then each window filtered and laid out as
/// `window_features` says (`Preprocessor::window`). Returns `(n, rows * c)` float32 rows and
/// `rows`.
#[pyfunction]
#[pyo3(signature = (x, w, c, mean, std, *, filter=None, filter_order=4, rate_hz=10.0,
    window_features="raw"))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn preprocess_windows<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    w: usize,
    c: usize,
    mean: Vec<f64>,
    std: Vec<f64>,
    filter: Option<f64>,
    filter_order: usize,
    rate_hz: f64,
    window_features: &str,
) -> PyResult<(Bound<'py, PyArray2<f32>>, usize)> {
    let wf: WindowFeatures = parse(window_features)?;
    let view = x.as_array();
    if w == 0 || c == 0 || view.ncols() != w * c {
        return Err(PyValueError::new_err(format!(
            "windows of {w} × {c} need {} values per row, X has {}",
            w * c,
            view.ncols()
        )));
    }
    if mean.len() != c || std.len() != c {
        return Err(PyValueError::new_err(format!(
            "the standardization has {} means and {} deviations for {c} channels",
            mean.len(),
            std.len()
        )));
    }
    let n = view.nrows();
    let data: Vec<f64> = view.iter().copied().collect();
    drop(x);
    let (out, rows) = detached(py, move || {
        let f = filter_of(filter, filter_order, rate_hz).map_err(rec_err)?;
        let pre = window_preprocessor(c, mean, std, f, wf);
        let rows = pre.rows(w);
        let mut out = Vec::with_capacity(n * rows * c);
        let mut buf = vec![0.0; w * c];
        for win in data.chunks(w * c) {
            buf.copy_from_slice(win);
            for state in buf.chunks_mut(c) {
                pre.standardize(state);
            }
            pre.window(&buf, &mut out);
        }
        Ok((out, rows))
    })?;
    let a = Array2::from_shape_vec((n, rows * c), out).map_err(internal)?;
    Ok((a.into_pyarray(py), rows))
}

/// A fitted preprocessing of `proprio-recognition` (`Preprocessor::fit` on a dataset), with
/// the pipeline settings it came from.
#[pyclass(module = "proprio._proprio", name = "FittedPipeline", frozen)]
pub(crate) struct FittedPipeline {
    pre: Preprocessor,
    cfg: PipelineConfig,
    summary: TrainSummary,
}

/// Fits the preprocessing on `dataset` as `proprio train` does (`Preprocessor::fit`: the
/// `features` channels, zero-referenced, standardized with the statistics of all training
/// states, a fixed low-pass `filter` in Hz or none) and returns it with the training windows.
/// `class_weight` and `seed` are those the classifier is then fitted with, stored in the
/// model file's pipeline configuration.
#[pyfunction]
#[pyo3(signature = (dataset, *, window=100, stride=1, features="angles,torques",
    reference="first", filter=None, filter_order=4, rate_hz=10.0, window_features="raw",
    class_weight="none", seed=0))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_pipeline<'py>(
    py: Python<'py>,
    dataset: &PyDataset,
    window: usize,
    stride: usize,
    features: &str,
    reference: &str,
    filter: Option<&str>,
    filter_order: usize,
    rate_hz: f64,
    window_features: &str,
    class_weight: &str,
    seed: u64,
) -> PyResult<(FittedPipeline, WindowArrays<'py>)> {
    let filter: FilterChoice = match filter {
        None => FilterChoice::None,
        Some(f) => parse(f)?,
    };
    if filter == FilterChoice::Auto {
        return Err(PyValueError::new_err(
            "filter = auto: the search trains a classifier per candidate, which only \
             `proprio train --filter auto` does; give a cutoff in Hz or None",
        ));
    }
    let cfg = PipelineConfig {
        features: parse(features)?,
        reference: parse(reference)?,
        filter,
        filter_order,
        rate_hz,
        window,
        stride,
        class_weight: parse::<ClassWeight>(class_weight)?,
        window_features: parse(window_features)?,
        seed,
    };
    let ds = &dataset.inner;
    let (fitted, set) = detached(py, || {
        cfg.validate().map_err(rec_err)?;
        if ds.is_empty() {
            return Err(PyValueError::new_err("the training data has no episodes"));
        }
        let f = match cfg.filter {
            FilterChoice::Cutoff(c) => filter_of(Some(c), cfg.filter_order, cfg.rate_hz),
            _ => Ok(None),
        }
        .map_err(rec_err)?;
        let mut pre = Preprocessor::fit(ds, &cfg.features, cfg.reference, f).map_err(rec_err)?;
        pre.window_features = cfg.window_features;
        let set = windows_for(&pre, ds, cfg.window, cfg.stride).map_err(rec_err)?;
        let summary = TrainSummary {
            episodes: ds.len(),
            skipped_short: set.skipped_short,
            windows: set.windows.len(),
            filter_search: Vec::new(),
        };
        Ok((
            FittedPipeline {
                pre,
                cfg: cfg.clone(),
                summary,
            },
            set,
        ))
    })?;
    Ok((fitted, window_arrays(py, set)?))
}

#[pymethods]
impl FittedPipeline {
    /// Rows of the classifier's input per window.
    #[getter]
    fn rows(&self) -> usize {
        self.pre.rows(self.cfg.window)
    }

    #[getter]
    fn channels(&self) -> Vec<(String, &'static str)> {
        channel_list(&self.pre.channels)
    }
}

fn channel_list(channels: &[Channel]) -> Vec<(String, &'static str)> {
    channels
        .iter()
        .map(|c| (c.name.clone(), c.role.as_str()))
        .collect()
}

/// A trained recognizer with its provenance: a model bundle, as `proprio train` writes it.
#[pyclass(module = "proprio._proprio", name = "Recognizer", frozen)]
pub(crate) struct PyRecognizer {
    bundle: Arc<Bundle>,
}

impl PyRecognizer {
    fn rec(&self) -> &Recognizer {
        &self.bundle.recognizer
    }
}

/// The step outputs of a stream as columns: `step`, `probabilities` `(k, m)`, `prediction`,
/// `certainty`, `calibrated` (NaN without a calibrator), `windows`.
fn outputs_dict<'py>(
    py: Python<'py>,
    out: Vec<StepOutput>,
    m: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let k = out.len();
    let mut probs = Vec::with_capacity(k * m);
    let (mut step, mut pred, mut cert, mut cal, mut wins) = (
        Vec::with_capacity(k),
        Vec::with_capacity(k),
        Vec::with_capacity(k),
        Vec::with_capacity(k),
        Vec::with_capacity(k),
    );
    for o in out {
        step.push(o.step as i64);
        pred.push(o.prediction as i64);
        cert.push(o.certainty);
        cal.push(o.calibrated.unwrap_or(f64::NAN));
        wins.push(o.windows as i64);
        probs.extend(o.probabilities);
    }
    let d = PyDict::new(py);
    d.set_item("step", step.into_pyarray(py))?;
    d.set_item(
        "probabilities",
        Array2::from_shape_vec((k, m), probs)
            .map_err(internal)?
            .into_pyarray(py),
    )?;
    d.set_item("prediction", pred.into_pyarray(py))?;
    d.set_item("certainty", cert.into_pyarray(py))?;
    d.set_item("calibrated", cal.into_pyarray(py))?;
    d.set_item("windows", wins.into_pyarray(py))?;
    Ok(d)
}

#[pymethods]
impl PyRecognizer {
    /// Reads a model file (`Bundle::load` with the decoders of `proprio-models` and
    /// `proprio-neural`: every kind the CLI reads).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyRecognizer> {
        let bundle = detached(py, move || {
            let bytes = std::fs::read(&path).map_err(|e| {
                rec_err(RecognitionError::Bundle {
                    path: path.display().to_string(),
                    message: format!("cannot read model file: {e}"),
                })
            })?;
            Bundle::from_bytes(&bytes, &[crate::decode]).map_err(|message| {
                PyValueError::new_err(
                    RecognitionError::Bundle {
                        path: path.display().to_string(),
                        message,
                    }
                    .to_string(),
                )
            })
        })?;
        Ok(PyRecognizer {
            bundle: Arc::new(bundle),
        })
    }

    /// A recognizer from a preprocessing fitted by `fit_pipeline` and a model fitted on its
    /// windows; `classes` names the model's classes in its class-index order.
    /// `settings` go into the file's provenance (`Source::settings`), e.g. the estimator's
    /// parameters: the file's `model` (the CLI registry's hyper-parameters) stays empty, as
    /// the estimators' parameters are not all the registry's.
    #[staticmethod]
    #[pyo3(signature = (pipeline, model, classes, *, settings=Vec::new()))]
    fn assemble(
        pipeline: &FittedPipeline,
        model: &Model,
        classes: Vec<String>,
        settings: Vec<(String, String)>,
    ) -> PyResult<PyRecognizer> {
        let classifier = crate::decode(model.inner.kind(), &model.inner.to_bytes())
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "model kind `{}` cannot go into a model file",
                    model.inner.kind()
                ))
            })?
            .map_err(model_err)?;
        if classifier.n_classes() != classes.len() {
            return Err(PyValueError::new_err(format!(
                "the model has {} classes, {} class names given",
                classifier.n_classes(),
                classes.len()
            )));
        }
        let expected = (
            pipeline.pre.rows(pipeline.cfg.window),
            pipeline.pre.n_channels(),
        );
        if classifier.input_shape() != expected {
            return Err(PyValueError::new_err(format!(
                "the preprocessing makes windows of {} × {} (rows × channels), but the model \
                 was fitted on {} × {}",
                expected.0,
                expected.1,
                classifier.input_shape().0,
                classifier.input_shape().1
            )));
        }
        let bundle = Bundle {
            recognizer: Recognizer {
                classes,
                preprocessor: pipeline.pre.clone(),
                window: pipeline.cfg.window,
                classifier,
                calibrator: None,
            },
            source: Source {
                episode_col: None,
                label_col: None,
                settings,
            },
            summary: pipeline.summary.clone(),
            pipeline: Some(pipeline.cfg.clone()),
            model: None,
        };
        Ok(PyRecognizer {
            bundle: Arc::new(bundle),
        })
    }

    /// Writes the model file (`Bundle::save`, atomic), which `proprio eval`, `recognize` and
    /// `live` read.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        detached(py, || self.bundle.save(&path).map_err(rec_err))
    }

    #[getter]
    fn classes(&self) -> Vec<String> {
        self.rec().classes.clone()
    }

    /// Window length `w` (states).
    #[getter]
    fn window(&self) -> usize {
        self.rec().window
    }

    /// Rows of the classifier's input per window (`w`, or the statistics' rows).
    #[getter]
    fn rows(&self) -> usize {
        self.rec().preprocessor.rows(self.rec().window)
    }

    /// The model's input channels `(name, role)`, in the order `recognize` reads them.
    #[getter]
    fn channels(&self) -> Vec<(String, &'static str)> {
        channel_list(&self.rec().preprocessor.channels)
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.rec().classifier.kind()
    }

    /// Whether the vote's certainty is calibrated (the model file has a calibrator).
    #[getter]
    fn calibrated(&self) -> bool {
        self.rec().calibrator.is_some()
    }

    /// The pipeline configuration stored in the file, as JSON (`None` in old files).
    #[getter]
    fn pipeline(&self) -> PyResult<Option<String>> {
        self.bundle
            .pipeline
            .as_ref()
            .map(|p| serde_json::to_string(p).map_err(internal))
            .transpose()
    }

    /// The classifier's hyper-parameters stored in the file, as JSON (`None` when absent).
    #[getter]
    fn model_spec(&self) -> PyResult<Option<String>> {
        self.bundle
            .model
            .as_ref()
            .map(|m| serde_json::to_string(m).map_err(internal))
            .transpose()
    }

    /// The classifier, as the estimators hold it.
    #[getter]
    fn model(&self) -> PyResult<Model> {
        let c = &self.rec().classifier;
        let inner = crate::decode(c.kind(), &c.to_bytes())
            .ok_or_else(|| internal(format!("no decoder for `{}`", c.kind())))?
            .map_err(model_err)?;
        Ok(Model { inner })
    }

    /// All windows of `dataset` at `stride`, preprocessed as in training and streaming
    /// (`Recognizer::windows`); labels are this model's class indices.
    #[pyo3(signature = (dataset, stride=1))]
    fn windows<'py>(
        &self,
        py: Python<'py>,
        dataset: &PyDataset,
        stride: usize,
    ) -> PyResult<WindowArrays<'py>> {
        let set = detached(py, || {
            Windows::try_count(0, self.rec().window, stride).map_err(data_err)?;
            self.rec().windows(&dataset.inner, stride).map_err(rec_err)
        })?;
        window_arrays(py, set)
    }

    /// Probabilities of windows `x` (`(n, rows * c)` float32): `Recognizer::predict_proba`.
    fn predict_proba<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rec = self.rec();
        let windows = windows_of(&x, self.rows(), rec.preprocessor.n_channels(), None)?;
        let m = rec.n_classes();
        let p = detached(py, || rec.predict_proba(&windows).map_err(rec_err))?;
        let a = Array2::from_shape_vec((windows.len(), m), p).map_err(internal)?;
        Ok(a.into_pyarray(py))
    }

    /// The states of episode `i` of `dataset` in the model's channels and order
    /// (`Preprocessor::channel_map`): a `(steps, c)` float64 array.
    fn states_of<'py>(
        &self,
        py: Python<'py>,
        dataset: &PyDataset,
        i: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let ds = &dataset.inner;
        let ep = ds.episodes.get(i).ok_or_else(|| {
            PyIndexError::new_err(format!(
                "episode {i} out of range for {} episodes",
                ds.len()
            ))
        })?;
        let map = self
            .rec()
            .preprocessor
            .channel_map(&ds.channels)
            .map_err(rec_err)?;
        let mut out = Vec::with_capacity(ep.len() * map.len());
        for t in 0..ep.len() {
            let s = ep.state(t);
            out.extend(map.iter().map(|&k| s[k]));
        }
        let a = Array2::from_shape_vec((ep.len(), map.len()), out).map_err(internal)?;
        Ok(a.into_pyarray(py))
    }

    /// Streams the states of one episode (`(steps, c)`, the model's channels in order)
    /// through `StreamingRecognizer`, step by step as `proprio recognize` does; one output per
    /// step from the `w`-th on (columns, see `outputs_dict`).
    #[pyo3(signature = (states, vote_windows=None))]
    fn recognize<'py>(
        &self,
        py: Python<'py>,
        states: PyReadonlyArray2<'py, f64>,
        vote_windows: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let view = states.as_array();
        let c = view.ncols();
        let data: Vec<f64> = view.iter().copied().collect();
        drop(states);
        let rec = self.rec();
        let out = detached(py, move || {
            let mut s = rec.stream().vote_windows(vote_windows);
            let mut out = Vec::new();
            for state in data.chunks(c.max(1)) {
                if let Some(o) = s.push(state).map_err(rec_err)? {
                    out.push(o);
                }
            }
            Ok(out)
        })?;
        outputs_dict(py, out, rec.n_classes())
    }

    /// A live stream: `push` one state at a time.
    #[pyo3(signature = (vote_windows=None))]
    fn stream(&self, vote_windows: Option<usize>) -> PyStream {
        let bundle = Arc::clone(&self.bundle);
        // SAFETY: the recognizer lives in `bundle`, an `Arc` that the stream holds and never
        // mutates: its address is stable and it outlives `stream`, which is declared (and so
        // dropped) first.
        let rec: &'static Recognizer = unsafe { &*(&bundle.recognizer as *const Recognizer) };
        PyStream {
            stream: std::sync::Mutex::new(rec.stream().vote_windows(vote_windows)),
            _bundle: bundle,
        }
    }

    fn __repr__(&self) -> String {
        let r = self.rec();
        format!(
            "Recognizer(kind={:?}, classes={:?}, window={}, channels={:?})",
            r.classifier.kind(),
            r.classes,
            r.window,
            r.preprocessor
                .channels
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
        )
    }
}

/// A `StreamingRecognizer` over a recognizer it keeps alive.
#[pyclass(module = "proprio._proprio", name = "Stream", frozen)]
pub(crate) struct PyStream {
    stream: std::sync::Mutex<StreamingRecognizer<'static>>,
    _bundle: Arc<Bundle>,
}

#[pymethods]
impl PyStream {
    /// Takes the next state (the model's channels, in order); `None` until a whole window has
    /// arrived, then a dict: `step`, `probabilities`, `prediction`, `certainty`, `calibrated`
    /// (`None` without a calibrator), `windows`.
    fn push<'py>(&self, py: Python<'py>, state: Vec<f64>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let mut s = self
            .stream
            .lock()
            .map_err(|_| internal("a previous push panicked"))?;
        let Some(o) = s.push(&state).map_err(rec_err)? else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("step", o.step)?;
        d.set_item("probabilities", o.probabilities.into_pyarray(py))?;
        d.set_item("prediction", o.prediction)?;
        d.set_item("certainty", o.certainty)?;
        d.set_item("calibrated", o.calibrated)?;
        d.set_item("windows", o.windows)?;
        Ok(Some(d))
    }

    /// The vote so far: `(prediction or None, certainty, windows, distribution)`.
    fn vote(&self) -> PyResult<(Option<usize>, f64, usize, Vec<f64>)> {
        let s = self
            .stream
            .lock()
            .map_err(|_| internal("a previous push panicked"))?;
        let v = s.vote();
        Ok((v.prediction(), v.certainty(), v.count(), v.distribution()))
    }
}

/// The majority vote of paper eq. 6 (`proprio_recognition::MajorityVote`).
#[pyclass(module = "proprio._proprio", name = "MajorityVote")]
pub(crate) struct PyMajorityVote {
    inner: MajorityVote,
}

#[pymethods]
impl PyMajorityVote {
    #[new]
    fn new(n_classes: usize) -> Self {
        PyMajorityVote {
            inner: MajorityVote::new(n_classes),
        }
    }

    /// Adds the distributions of windows, `(k, m)`: each row is one `MajorityVote::add`; a bad
    /// row is an error and leaves the rows after it out (those before it stay added).
    fn add_rows(&mut self, p: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        for row in p.as_array().rows() {
            let row: Vec<f64> = row.iter().copied().collect();
            self.inner.add(&row).map_err(rec_err)?;
        }
        Ok(())
    }

    /// Adds one window's distribution.
    fn add(&mut self, p: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let row: Vec<f64> = p.as_array().iter().copied().collect();
        self.inner.add(&row).map_err(rec_err)
    }

    #[getter]
    fn count(&self) -> usize {
        self.inner.count()
    }

    #[getter]
    fn prediction(&self) -> Option<usize> {
        self.inner.prediction()
    }

    #[getter]
    fn certainty(&self) -> f64 {
        self.inner.certainty()
    }

    #[getter]
    fn distribution(&self) -> Vec<f64> {
        self.inner.distribution()
    }
}
