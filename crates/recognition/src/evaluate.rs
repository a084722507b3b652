//! Evaluation of a recognizer on labelled episodes: every window by single inference, and
//! every episode by the majority vote over its first `K` windows.

use proprio_data::Dataset;
use serde::Serialize;
use serde_json::json;

use crate::certainty::{early_curve, CalibrationReport, EarlyReport, StopRule, VoteTrace};
use crate::metrics::{accuracy, balanced_accuracy, confusion};
use crate::pipeline::{build_windows, Recognizer};
use crate::vote::MajorityVote;
use crate::RecognitionError;

/// The outcome for one episode.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeResult {
    pub id: String,
    /// True class index.
    pub label: usize,
    /// Majority-vote prediction.
    pub predicted: usize,
    pub certainty: f64,
    /// Windows voted.
    pub windows: usize,
    /// Fraction of this episode's windows that single inference got right.
    pub window_accuracy: f64,
}

/// Scores of single inference and of the vote.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub classes: Vec<String>,
    pub window_count: usize,
    pub window_accuracy: f64,
    pub window_balanced_accuracy: f64,
    /// Windows by single inference: rows true class, columns predicted.
    pub window_confusion: Vec<Vec<usize>>,
    pub episode_count: usize,
    pub vote_accuracy: f64,
    pub vote_balanced_accuracy: f64,
    /// Episodes by vote: rows true class, columns predicted.
    pub confusion: Vec<Vec<usize>>,
    /// Episodes shorter than the window, not scored.
    pub skipped_short: usize,
    pub episodes: Vec<EpisodeResult>,
    /// Calibration of the vote after 1, 5, 10 and 25 windows.
    pub calibration: CalibrationReport,
    /// Stopping early at each threshold (with [`StopRule::DEFAULT_MIN_WINDOWS`]; recompute
    /// with [`early_curve`] for another).
    pub early: EarlyReport,
    /// Every episode's vote after each window: what the two reports above are made of.
    #[serde(skip)]
    pub traces: Vec<VoteTrace>,
}

impl Evaluation {
    /// The machine-readable summary printed by `proprio eval --json`.
    pub fn summary_json(&self) -> serde_json::Value {
        json!({
            "classes": self.classes,
            "windows": {
                "count": self.window_count,
                "accuracy": self.window_accuracy,
                "balanced_accuracy": self.window_balanced_accuracy,
            },
            "episodes": {
                "count": self.episode_count,
                "vote_accuracy": self.vote_accuracy,
                "vote_balanced_accuracy": self.vote_balanced_accuracy,
            },
            "confusion": self.confusion,
            "calibration": calibration_json(&self.calibration),
            "early": self.early.points,
            "early_certainty": self.early.certainty,
            "early_min_windows": self.early.min_windows,
            "fixed_vote_hm": self.early.fixed_vote.hm,
            "fixed_vote": {
                "windows": crate::certainty::FIXED_VOTE_WINDOWS,
                "accuracy": self.early.fixed_vote.accuracy,
                "earliness": self.early.fixed_vote.earliness,
            },
        })
    }
}

/// The `calibration` object of `eval --json` (`null` lists without a calibrator).
pub fn calibration_json(c: &CalibrationReport) -> serde_json::Value {
    json!({
        "windows": c.windows,
        "episodes": c.episodes,
        "ece_raw": c.ece_raw,
        "ece_calibrated": c.ece_calibrated,
        "brier_raw": c.brier_raw,
        "brier_calibrated": c.brier_calibrated,
    })
}

/// Scores `rec` on every episode of `ds` (all `z − w + 1` windows of each).
/// `vote_windows` limits the vote to each episode's first `K` windows (default all).
pub fn evaluate(
    rec: &Recognizer,
    ds: &Dataset,
    vote_windows: Option<usize>,
) -> Result<Evaluation, RecognitionError> {
    if vote_windows == Some(0) {
        return Err(RecognitionError::setting(
            "vote_windows",
            0,
            "the vote needs at least 1 window",
        ));
    }
    let labels = rec.labels_of(ds)?;
    let map = rec.preprocessor.channel_map(&ds.channels)?;
    let m = rec.n_classes();
    let mut win_truth = Vec::new();
    let mut win_pred = Vec::new();
    let mut episodes = Vec::new();
    let mut traces = Vec::new();
    let mut skipped_short = 0;
    // Chunks of episodes bound the memory of windows at stride 1.
    const CHUNK: usize = 64;
    for (ci, chunk) in ds.episodes.chunks(CHUNK).enumerate() {
        let chunk_labels = &labels[ci * CHUNK..ci * CHUNK + chunk.len()];
        let set = build_windows(&rec.preprocessor, chunk, chunk_labels, &map, rec.window, 1);
        skipped_short += set.skipped_short;
        let probs = rec.predict_proba(&set.windows)?;
        let mut votes: Vec<MajorityVote> = (0..chunk.len()).map(|_| MajorityVote::new(m)).collect();
        let mut hits = vec![(0usize, 0usize); chunk.len()];
        let mut per: Vec<Vec<f64>> = vec![Vec::new(); chunk.len()];
        for (j, p) in probs.chunks(m).enumerate() {
            let e = set.windows.episodes[j];
            per[e].extend_from_slice(p);
            let pred = proprio_models::argmax(p);
            let truth = chunk_labels[e];
            win_truth.push(truth);
            win_pred.push(pred);
            hits[e].1 += 1;
            if pred == truth {
                hits[e].0 += 1;
            }
            if vote_windows.is_none_or(|k| votes[e].count() < k) {
                votes[e].add(p)?;
            }
        }
        for (e, vote) in votes.iter().enumerate() {
            if !per[e].is_empty() {
                traces.push(VoteTrace::new(
                    &per[e],
                    m,
                    Some(chunk_labels[e]),
                    chunk[e].len(),
                    rec.window,
                    rec.calibrator.as_ref(),
                ));
            }
            if let Some(pred) = vote.prediction() {
                episodes.push(EpisodeResult {
                    id: chunk[e].id.clone(),
                    label: chunk_labels[e],
                    predicted: pred,
                    certainty: vote.certainty(),
                    windows: vote.count(),
                    window_accuracy: hits[e].0 as f64 / hits[e].1 as f64,
                });
            }
        }
    }
    if episodes.is_empty() {
        return Err(RecognitionError::Mismatch(format!(
            "nothing to evaluate: all {} episodes are shorter than the model's window length {}",
            ds.len(),
            rec.window
        )));
    }
    let ep_truth: Vec<usize> = episodes.iter().map(|e| e.label).collect();
    let ep_pred: Vec<usize> = episodes.iter().map(|e| e.predicted).collect();
    Ok(Evaluation {
        classes: rec.classes.clone(),
        window_count: win_truth.len(),
        window_accuracy: accuracy(&win_truth, &win_pred),
        window_balanced_accuracy: balanced_accuracy(&win_truth, &win_pred, m),
        window_confusion: confusion(&win_truth, &win_pred, m),
        episode_count: episodes.len(),
        vote_accuracy: accuracy(&ep_truth, &ep_pred),
        vote_balanced_accuracy: balanced_accuracy(&ep_truth, &ep_pred, m),
        confusion: confusion(&ep_truth, &ep_pred, m),
        skipped_short,
        episodes,
        calibration: CalibrationReport::new(&traces),
        early: early_curve(&traces, StopRule::DEFAULT_MIN_WINDOWS),
        traces,
    })
}

/// The probability distribution of every window (stride 1, in time order) of one episode.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct EpisodeScores {
    pub id: String,
    /// The episode's own label (it need not be a class of the model: generalization objects).
    pub label: String,
    /// `windows × m`, row `t` for the window ending at state `t + w − 1`.
    pub probabilities: Vec<f64>,
}

impl EpisodeScores {
    /// Number of windows scored.
    pub fn windows(&self, m: usize) -> usize {
        self.probabilities.len() / m.max(1)
    }

    /// The distribution of window `t`.
    pub fn window(&self, t: usize, m: usize) -> &[f64] {
        &self.probabilities[t * m..(t + 1) * m]
    }
}

/// Every window's distribution for every episode of `ds`, without needing its labels to be
/// classes of the model: the raw material of single-inference, vote, real-time and
/// generalization scores. Episodes shorter than the window get no windows.
pub fn episode_scores(
    rec: &Recognizer,
    ds: &Dataset,
) -> Result<Vec<EpisodeScores>, RecognitionError> {
    let map = rec.preprocessor.channel_map(&ds.channels)?;
    let m = rec.n_classes();
    let mut out = Vec::with_capacity(ds.len());
    const CHUNK: usize = 64;
    for chunk in ds.episodes.chunks(CHUNK) {
        let labels = vec![0usize; chunk.len()];
        let set = build_windows(&rec.preprocessor, chunk, &labels, &map, rec.window, 1);
        let probs = rec.predict_proba(&set.windows)?;
        let mut per: Vec<Vec<f64>> = vec![Vec::new(); chunk.len()];
        for (j, p) in probs.chunks(m).enumerate() {
            per[set.windows.episodes[j]].extend_from_slice(p);
        }
        for (ep, probabilities) in chunk.iter().zip(per) {
            out.push(EpisodeScores {
                id: ep.id.clone(),
                label: ep.label.clone(),
                probabilities,
            });
        }
    }
    Ok(out)
}
