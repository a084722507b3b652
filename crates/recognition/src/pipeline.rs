//! Training a [`Recognizer`]: preprocessing fitted on the training episodes, windows of
//! length `w` (§II-C), class weights, and any [`Trainer`].

use proprio_data::{Dataset, Episode, Windows};
use proprio_models::{balanced_class_weights, Classifier, Trainer, TrainingSet};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::calibration::VoteCalibrator;
use crate::filter::{LowPass, LowPassSpec};
use crate::preprocess::{
    select, FeatureSet, FilterChoice, Preprocessor, Reference, WindowFeatures,
};
use crate::stream::StreamingRecognizer;
use crate::vote::MajorityVote;
use crate::{Fix, RecognitionError};

/// How to weight classes in training (`--class-weight`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClassWeight {
    #[default]
    None,
    /// `n / (m · count(class))`, as scikit-learn's `balanced`.
    Balanced,
}

impl std::fmt::Display for ClassWeight {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ClassWeight::None => "none",
            ClassWeight::Balanced => "balanced",
        })
    }
}

impl std::str::FromStr for ClassWeight {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "none" => Ok(ClassWeight::None),
            "balanced" => Ok(ClassWeight::Balanced),
            _ => Err(format!(
                "unknown class weight `{s}`: expected `none` or `balanced`"
            )),
        }
    }
}

/// Everything about training except the classifier's own hyper-parameters: the one
/// configuration of the pipeline, stored in every model file ([`crate::Bundle::pipeline`]).
///
/// Defaults: angles and torques, zero-referencing, no filter, 10 Hz, `w = 100`, stride 1,
/// no class weights, seed 0. A field left out of a serialized configuration takes its default.
///
/// ```
/// use proprio_recognition::{PipelineConfig, WindowFeatures};
/// let cfg = PipelineConfig { window: 50, window_features: WindowFeatures::Stats, ..Default::default() };
/// let json = serde_json::to_string(&cfg).unwrap();
/// assert_eq!(serde_json::from_str::<PipelineConfig>(&json).unwrap(), cfg);
/// assert!(PipelineConfig { stride: 0, ..cfg }.validate().is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    pub features: FeatureSet,
    pub reference: Reference,
    pub filter: FilterChoice,
    /// Filter order for a fixed cutoff (`auto` chooses its own).
    pub filter_order: usize,
    /// Sample rate in Hz.
    pub rate_hz: f64,
    /// Window length `w`.
    pub window: usize,
    /// Step between training windows.
    pub stride: usize,
    pub class_weight: ClassWeight,
    /// What the classifier sees of a window.
    pub window_features: WindowFeatures,
    pub seed: u64,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            features: FeatureSet::default(),
            reference: Reference::First,
            filter: FilterChoice::None,
            filter_order: 4,
            rate_hz: 10.0,
            window: 100,
            stride: 1,
            class_weight: ClassWeight::None,
            window_features: WindowFeatures::Raw,
            seed: 0,
        }
    }
}

impl PipelineConfig {
    /// Checks each field on its own; [`PipelineConfig::check_trainer`] checks the pair.
    pub fn validate(&self) -> Result<(), RecognitionError> {
        if self.window == 0 {
            return Err(RecognitionError::setting(
                "window",
                0,
                "a window has at least 1 state",
            ));
        }
        if self.stride == 0 {
            return Err(RecognitionError::setting(
                "stride",
                0,
                "the stride must be at least 1",
            ));
        }
        if let FilterChoice::Cutoff(c) = self.filter {
            LowPass::new(c, self.filter_order, self.rate_hz)?;
        }
        Ok(())
    }

    /// Whether `trainer` can learn from the windows of this configuration: a trainer that
    /// needs time steps (a sequence model, a delay augmentation) cannot read statistics.
    pub fn check_trainer(&self, trainer: &dyn Trainer) -> Result<(), RecognitionError> {
        if self.window_features.is_sequence() {
            return Ok(());
        }
        match trainer.needs_time_steps() {
            None => Ok(()),
            Some(need) => {
                let fix = match need.unless {
                    Some((field, value)) => Fix::new(field, value),
                    None => Fix::new("window_features", WindowFeatures::Raw),
                };
                Err(RecognitionError::setting(
                    "window_features",
                    self.window_features,
                    format!(
                        "{}, but these windows are statistics, not time steps",
                        need.reason
                    ),
                )
                .with_fix(fix))
            }
        }
    }
}

/// One candidate of the `auto` filter search and its validation accuracy.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FilterTrial {
    /// `None` is "no filter".
    pub filter: Option<LowPassSpec>,
    pub accuracy: f64,
}

/// What training did, for the user and for the model file.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TrainSummary {
    pub episodes: usize,
    /// Episodes shorter than `w`, skipped.
    pub skipped_short: usize,
    pub windows: usize,
    /// The `auto` filter search, when it ran.
    pub filter_search: Vec<FilterTrial>,
}

/// A trained recognizer: preprocessing, window length, classifier and class names.
pub struct Recognizer {
    pub classes: Vec<String>,
    pub preprocessor: Preprocessor,
    pub window: usize,
    pub classifier: Box<dyn Classifier>,
    /// The vote's calibrator ([`crate::calibration`]); `None` in files written before it, or
    /// trained without held-out episodes.
    pub calibrator: Option<VoteCalibrator>,
}

/// Windows of a dataset for a recognizer, with what was skipped.
pub struct WindowSet {
    pub windows: Windows,
    pub skipped_short: usize,
}

impl std::fmt::Debug for Recognizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recognizer")
            .field("kind", &self.classifier.kind())
            .field("classes", &self.classes)
            .field("window", &self.window)
            .field("preprocessor", &self.preprocessor)
            .field("calibrated", &self.calibrator.is_some())
            .finish()
    }
}

impl Recognizer {
    pub fn n_classes(&self) -> usize {
        self.classes.len()
    }

    /// Class index, in this model's class list, of every episode of `ds`.
    pub fn labels_of(&self, ds: &Dataset) -> Result<Vec<usize>, RecognitionError> {
        ds.episodes
            .iter()
            .map(|e| {
                self.classes.iter().position(|c| *c == e.label).ok_or_else(|| {
                    RecognitionError::Mismatch(format!(
                        "episode `{}` has label `{}`, which is not a class of the model (classes: {})",
                        e.id,
                        e.label,
                        self.classes.join(", ")
                    ))
                })
            })
            .collect()
    }

    /// All windows of the episodes of `ds` at `stride`, preprocessed exactly as in training
    /// and streaming. Labels are this model's class indices.
    pub fn windows(&self, ds: &Dataset, stride: usize) -> Result<WindowSet, RecognitionError> {
        let labels = self.labels_of(ds)?;
        let map = self.preprocessor.channel_map(&ds.channels)?;
        Ok(build_windows(
            &self.preprocessor,
            &ds.episodes,
            &labels,
            &map,
            self.window,
            stride,
        ))
    }

    /// Probability distributions of windows (`len × m`); windows of another shape than the
    /// classifier's, or with a value that is not finite, are an error.
    pub fn predict_proba(&self, windows: &Windows) -> Result<Vec<f64>, RecognitionError> {
        Ok(self.classifier.try_predict_proba(windows)?)
    }

    /// The calibrated certainty of a vote, with a calibrator.
    pub fn calibrated(&self, vote: &MajorityVote) -> Option<f64> {
        self.calibrator
            .as_ref()
            .map(|c| c.certainty(vote.certainty(), vote.count()))
    }

    /// A streaming recognizer fed one raw state (the model's channels, in order) at a time.
    pub fn stream(&self) -> StreamingRecognizer<'_> {
        StreamingRecognizer::new(self)
    }
}

/// All windows of the episodes of `ds` at `stride`, made by a fitted preprocessor `pre` as
/// training makes them (labels are `ds`'s own class indices; an episode shorter than
/// `window` gives none). A window length or stride of 0, or a channel of `pre` that `ds`
/// lacks, is an error. For callers that fit the preprocessing without a classifier (the
/// Python bindings); [`Recognizer::windows`] is the same with a model's classes.
pub fn windows_for(
    pre: &Preprocessor,
    ds: &Dataset,
    window: usize,
    stride: usize,
) -> Result<WindowSet, RecognitionError> {
    Windows::try_count(0, window, stride)?;
    let map = pre.channel_map(&ds.channels)?;
    Ok(build_windows(
        pre,
        &ds.episodes,
        &ds.labels(),
        &map,
        window,
        stride,
    ))
}

/// Windows of `episodes` (labels and window episode indices follow the slice's order).
pub(crate) fn build_windows(
    pre: &Preprocessor,
    episodes: &[Episode],
    labels: &[usize],
    map: &[usize],
    w: usize,
    stride: usize,
) -> WindowSet {
    let c = pre.n_channels();
    let parts: Vec<Windows> = episodes
        .par_iter()
        .enumerate()
        .map(|(i, ep)| {
            let mut out = Windows::new(pre.rows(w), c);
            let n = Windows::count(ep.len(), w, stride);
            if n == 0 {
                return out;
            }
            let prepared = pre.prepare(&select(ep, map));
            out.data.reserve(n * pre.rows(w) * c);
            for k in 0..n {
                let start = k * stride;
                pre.window(&prepared[start * c..(start + w) * c], &mut out.data);
                out.labels.push(labels[i]);
                out.episodes.push(i);
                out.starts.push(start);
            }
            out
        })
        .collect();
    let skipped_short = episodes.iter().filter(|e| e.len() < w).count();
    let mut windows = Windows::new(pre.rows(w), c);
    windows
        .data
        .reserve(parts.iter().map(|p| p.data.len()).sum());
    for p in &parts {
        windows.append(p);
    }
    WindowSet {
        windows,
        skipped_short,
    }
}

/// Trains a recognizer on `train` with `trainer`.
pub fn train(
    train: &Dataset,
    cfg: &PipelineConfig,
    trainer: &dyn Trainer,
) -> Result<(Recognizer, TrainSummary), RecognitionError> {
    cfg.validate()?;
    cfg.check_trainer(trainer)?;
    if train.is_empty() {
        return Err(RecognitionError::Mismatch(
            "the training data has no episodes".into(),
        ));
    }
    let mut summary = TrainSummary {
        episodes: train.len(),
        ..Default::default()
    };
    let filter = match cfg.filter {
        FilterChoice::None => None,
        FilterChoice::Cutoff(c) => Some(LowPass::new(c, cfg.filter_order, cfg.rate_hz)?),
        FilterChoice::Auto => {
            let (best, trials) = search_filter(train, cfg, trainer)?;
            summary.filter_search = trials;
            best
        }
    };
    let (rec, set) = fit_with_filter(train, cfg, trainer, filter)?;
    summary.skipped_short = set.skipped_short;
    summary.windows = set.windows.len();
    Ok((rec, summary))
}

fn fit_with_filter(
    train: &Dataset,
    cfg: &PipelineConfig,
    trainer: &dyn Trainer,
    filter: Option<LowPass>,
) -> Result<(Recognizer, WindowSet), RecognitionError> {
    let mut pre = Preprocessor::fit(train, &cfg.features, cfg.reference, filter)?;
    pre.window_features = cfg.window_features;
    let map = pre.channel_map(&train.channels)?;
    let labels = train.labels();
    let set = build_windows(&pre, &train.episodes, &labels, &map, cfg.window, cfg.stride);
    if set.windows.is_empty() {
        return Err(RecognitionError::setting(
            "window",
            cfg.window,
            format!(
                "no training windows: all {} episodes are shorter than the window length \
                 (the longest has {} states)",
                train.len(),
                train.episodes.iter().map(|e| e.len()).max().unwrap_or(0)
            ),
        ));
    }
    let n_classes = train.classes.len();
    let weights = match cfg.class_weight {
        ClassWeight::None => None,
        ClassWeight::Balanced => Some(balanced_class_weights(&set.windows.labels, n_classes)),
    };
    let ts = TrainingSet {
        windows: &set.windows,
        n_classes,
        class_weight: weights.as_deref(),
        seed: cfg.seed,
    };
    let classifier = trainer.fit(&ts)?;
    Ok((
        Recognizer {
            classes: train.classes.clone(),
            preprocessor: pre,
            window: cfg.window,
            classifier,
            calibrator: None,
        },
        set,
    ))
}

/// The paper's "optimized" low-pass filter: holds out a quarter of the training episodes
/// (stratified by class, seeded), trains on the rest with each candidate, and keeps the one
/// with the best validation accuracy of single windows. Candidates: no filter; order 4 at
/// cutoffs of 10, 20, 30, 50 and 70% of the Nyquist frequency; then orders 2 and 6 at the best
/// cutoff. Ties keep the simpler (earlier) candidate.
fn search_filter(
    train: &Dataset,
    cfg: &PipelineConfig,
    trainer: &dyn Trainer,
) -> Result<(Option<LowPass>, Vec<FilterTrial>), RecognitionError> {
    let (fit_idx, val_idx) = stratified_split(&train.labels(), train.classes.len(), 0.25, cfg.seed);
    if fit_idx.is_empty() || val_idx.is_empty() {
        return Err(RecognitionError::setting(
            "filter",
            "auto",
            "the search needs at least two episodes per class to hold some out for validation",
        ));
    }
    let fit_ds = train.subset(&fit_idx);
    let val_ds = train.subset(&val_idx);
    let nyq = cfg.rate_hz / 2.0;
    let mut trials: Vec<FilterTrial> = Vec::new();
    let mut try_filter = |f: Option<LowPass>| -> Result<f64, RecognitionError> {
        let (rec, _) = fit_with_filter(&fit_ds, cfg, trainer, f.clone())?;
        let val = rec.windows(&val_ds, cfg.stride)?;
        let acc = rec.classifier.score(&val.windows);
        trials.push(FilterTrial {
            filter: f.map(|f| f.spec()),
            accuracy: acc,
        });
        Ok(acc)
    };
    let mut best: (f64, Option<LowPass>) = (try_filter(None)?, None);
    for frac in [0.1, 0.2, 0.3, 0.5, 0.7] {
        let f = LowPass::new(frac * nyq, 4, cfg.rate_hz)?;
        let acc = try_filter(Some(f.clone()))?;
        if acc > best.0 {
            best = (acc, Some(f));
        }
    }
    if let Some(b) = best.1.clone() {
        for order in [2, 6] {
            let f = LowPass::new(b.spec().cutoff_hz, order, cfg.rate_hz)?;
            let acc = try_filter(Some(f.clone()))?;
            if acc > best.0 {
                best = (acc, Some(f));
            }
        }
    }
    Ok((best.1, trials))
}

/// Splits item indices into (keep, held out), holding out `fraction` of each class (at least
/// one item of a class with two or more), seeded.
pub fn stratified_split(
    labels: &[usize],
    n_classes: usize,
    fraction: f64,
    seed: u64,
) -> (Vec<usize>, Vec<usize>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_f11e);
    let mut keep = Vec::new();
    let mut held = Vec::new();
    for class in 0..n_classes {
        let mut idx: Vec<usize> = (0..labels.len()).filter(|&i| labels[i] == class).collect();
        idx.shuffle(&mut rng);
        let n_held = if idx.len() >= 2 {
            ((idx.len() as f64 * fraction).round() as usize).clamp(1, idx.len() - 1)
        } else {
            0
        };
        held.extend_from_slice(&idx[..n_held]);
        keep.extend_from_slice(&idx[n_held..]);
    }
    keep.sort_unstable();
    held.sort_unstable();
    (keep, held)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stratified_split_holds_out_every_class() {
        let labels = [0, 0, 0, 0, 1, 1, 1, 1, 2];
        let (k, h) = stratified_split(&labels, 3, 0.25, 1);
        assert_eq!(k.len() + h.len(), labels.len());
        assert!(h.iter().any(|&i| labels[i] == 0));
        assert!(h.iter().any(|&i| labels[i] == 1));
        assert!(k.contains(&8), "a class with one item stays in training");
        assert_eq!(stratified_split(&labels, 3, 0.25, 1), (k, h));
    }
}
