//! Cross-validation with whole groups held out (e.g. by action plan or session), so that a
//! score measures generalization to plans the model never saw.

use std::collections::BTreeMap;

use proprio_data::Dataset;
use proprio_models::Trainer;
use serde::Serialize;

use crate::calibration::{train_calibrated, CalibrationSplit};
use crate::certainty::{early_curve, CalibrationReport, EarlyReport, StopRule, VoteTrace};
use crate::distance::FeatureDistance;
use crate::evaluate::{calibration_json, episode_scores, evaluate, Evaluation};
use crate::metrics::auroc;
use crate::pipeline::build_windows;
use crate::pipeline::{PipelineConfig, Recognizer, TrainSummary};
use crate::RecognitionError;
use rayon::prelude::*;

/// One fold: which groups were held out and how the model trained on the rest did on them.
#[derive(Debug, Clone, Serialize)]
pub struct Fold {
    pub held_out: Vec<String>,
    pub train_episodes: usize,
    pub test_episodes: usize,
    pub train: TrainSummary,
    pub evaluation: Evaluation,
}

/// All folds and the mean of their figures.
#[derive(Debug, Clone, Serialize)]
pub struct CvReport {
    pub group_key: String,
    pub folds: Vec<Fold>,
    pub mean_window_accuracy: f64,
    pub mean_window_balanced_accuracy: f64,
    pub mean_vote_accuracy: f64,
    pub mean_vote_balanced_accuracy: f64,
    /// Calibration of the held-out episodes of all folds together.
    pub calibration: CalibrationReport,
    /// Stopping early, over the held-out episodes of all folds.
    pub early: EarlyReport,
}

impl CvReport {
    /// The classes of the folds' confusions (the dataset's, the same in every fold).
    pub fn classes(&self) -> &[String] {
        self.folds
            .first()
            .map_or(&[], |f| f.evaluation.classes.as_slice())
    }

    /// The confusion of the held-out episodes by vote, all folds together (rows: true class,
    /// columns: predicted, in [`CvReport::classes`] order).
    pub fn confusion(&self) -> Vec<Vec<usize>> {
        let m = self.classes().len();
        let mut total = vec![vec![0; m]; m];
        for f in &self.folds {
            for (i, row) in f.evaluation.confusion.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    total[i][j] += v;
                }
            }
        }
        total
    }

    pub fn summary_json(&self) -> serde_json::Value {
        serde_json::json!({
            "group_key": self.group_key,
            "folds": self.folds.iter().map(|f| {
                let mut v = f.evaluation.summary_json();
                v["held_out"] = serde_json::json!(f.held_out);
                v["train_episodes"] = serde_json::json!(f.train_episodes);
                v
            }).collect::<Vec<_>>(),
            "mean": {
                "window_accuracy": self.mean_window_accuracy,
                "window_balanced_accuracy": self.mean_window_balanced_accuracy,
                "vote_accuracy": self.mean_vote_accuracy,
                "vote_balanced_accuracy": self.mean_vote_balanced_accuracy,
            },
            "calibration": calibration_json(&self.calibration),
            "early": self.early.points,
            "early_certainty": self.early.certainty,
            "early_min_windows": self.early.min_windows,
            "fixed_vote_hm": self.early.fixed_vote.hm,
        })
    }

    /// The accuracy–earliness curve of all folds with another minimum of windows.
    pub fn early_with(&self, min_windows: usize) -> EarlyReport {
        let traces: Vec<VoteTrace> = self
            .folds
            .iter()
            .flat_map(|f| f.evaluation.traces.iter().cloned())
            .collect();
        early_curve(&traces, min_windows)
    }
}

/// The groups a fold holds out, and their episode indices (sorted).
pub type FoldGroups = (Vec<String>, Vec<usize>);

/// Assigns groups to `k` folds: groups in natural order (numbers numerically), group `i`
/// to fold `i mod k`. Deterministic, so that every model is compared on the same folds.
pub fn group_folds(
    groups: &BTreeMap<String, Vec<usize>>,
    k: usize,
) -> Result<Vec<FoldGroups>, RecognitionError> {
    if k < 2 {
        return Err(RecognitionError::setting(
            "folds",
            k,
            "cross-validation needs at least 2 folds",
        ));
    }
    if groups.len() < k {
        return Err(RecognitionError::setting(
            "folds",
            k,
            format!(
                "as many folds need at least {k} groups, the data has {} ({})",
                groups.len(),
                groups.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    let mut names: Vec<&String> = groups.keys().collect();
    names.sort_by(|a, b| match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => x.total_cmp(&y),
        _ => a.cmp(b),
    });
    let mut folds = vec![(Vec::new(), Vec::new()); k];
    for (i, name) in names.into_iter().enumerate() {
        folds[i % k].0.push(name.clone());
        folds[i % k].1.extend_from_slice(&groups[name]);
    }
    for f in &mut folds {
        f.1.sort_unstable();
    }
    Ok(folds)
}

/// Cross-validates: for each fold, trains on the other groups (with a vote calibrator fitted
/// on episodes of the training groups held out by `calibration`) and evaluates on it.
/// `on_fold` is called after each fold (for progress).
#[allow(clippy::too_many_arguments)]
pub fn cross_validate(
    ds: &Dataset,
    group_key: &str,
    k: usize,
    cfg: &PipelineConfig,
    trainer: &dyn Trainer,
    vote_windows: Option<usize>,
    calibration: &CalibrationSplit,
    mut on_fold: impl FnMut(usize, &Fold),
) -> Result<CvReport, RecognitionError> {
    let groups = ds.groups(group_key)?;
    let folds = group_folds(&groups, k)?;
    let mut out = Vec::new();
    for (i, (held_out, test_idx)) in folds.into_iter().enumerate() {
        let train_idx: Vec<usize> = (0..ds.len())
            .filter(|j| test_idx.binary_search(j).is_err())
            .collect();
        let train_ds = ds.subset(&train_idx);
        let test_ds = ds.subset(&test_idx);
        let (rec, summary, _) = train_calibrated(&train_ds, cfg, trainer, calibration)?;
        let evaluation = evaluate(&rec, &test_ds, vote_windows)?;
        let fold = Fold {
            held_out,
            train_episodes: train_ds.len(),
            test_episodes: test_ds.len(),
            train: summary,
            evaluation,
        };
        on_fold(i, &fold);
        out.push(fold);
    }
    let mean = |f: fn(&Evaluation) -> f64| {
        out.iter().map(|x| f(&x.evaluation)).sum::<f64>() / out.len() as f64
    };
    let traces: Vec<VoteTrace> = out
        .iter()
        .flat_map(|f| f.evaluation.traces.iter().cloned())
        .collect();
    Ok(CvReport {
        calibration: CalibrationReport::new(&traces),
        early: early_curve(&traces, StopRule::DEFAULT_MIN_WINDOWS),
        group_key: group_key.to_string(),
        mean_window_accuracy: mean(|e| e.window_accuracy),
        mean_window_balanced_accuracy: mean(|e| e.window_balanced_accuracy),
        mean_vote_accuracy: mean(|e| e.vote_accuracy),
        mean_vote_balanced_accuracy: mean(|e| e.vote_balanced_accuracy),
        folds: out,
    })
}

/// The certainty below which `cv --open-set` calls an episode unknown, unless told.
pub const OPEN_SET_REJECT_BELOW: f64 = 0.5;

/// One train/test split of the open-set evaluation: one object left out of training
/// entirely, one fold of groups held out for testing.
#[derive(Debug, Clone)]
pub struct OpenSetSplit {
    /// The object the model never sees.
    pub unknown: String,
    /// The held-out groups.
    pub held_out: Vec<String>,
    /// Training episodes: the other groups, without the unknown object.
    pub train: Vec<usize>,
    /// Test episodes of the known objects, in the held-out groups.
    pub known_test: Vec<usize>,
    /// Test episodes of the unknown object, in the held-out groups (the same plans, so that
    /// known and unknown differ by the object only).
    pub unknown_test: Vec<usize>,
}

/// Every class in turn left out, times every fold of [`group_folds`].
pub fn open_set_splits(
    ds: &Dataset,
    group_key: &str,
    k: usize,
) -> Result<Vec<OpenSetSplit>, RecognitionError> {
    if ds.classes.len() < 3 {
        return Err(RecognitionError::Mismatch(format!(
            "the open-set evaluation leaves one object out and needs at least 2 others; the data has {} ({})",
            ds.classes.len(),
            ds.classes.join(", ")
        )));
    }
    let folds = group_folds(&ds.groups(group_key)?, k)?;
    let labels = ds.labels();
    let mut out = Vec::new();
    for (o, name) in ds.classes.iter().enumerate() {
        for (held_out, test_idx) in &folds {
            let (mut known_test, mut unknown_test) = (Vec::new(), Vec::new());
            for &i in test_idx {
                if labels[i] == o {
                    unknown_test.push(i);
                } else {
                    known_test.push(i);
                }
            }
            out.push(OpenSetSplit {
                unknown: name.clone(),
                held_out: held_out.clone(),
                train: (0..ds.len())
                    .filter(|&i| labels[i] != o && test_idx.binary_search(&i).is_err())
                    .collect(),
                known_test,
                unknown_test,
            });
        }
    }
    Ok(out)
}

/// The open-set scores of one left-out object, its folds together.
#[derive(Debug, Clone, Serialize)]
pub struct OpenSetObject {
    pub unknown: String,
    pub known_episodes: usize,
    pub unknown_episodes: usize,
    /// AUROC of known against unknown by the vote's raw certainty (top share).
    pub auroc_raw: f64,
    /// ... by the calibrated certainty (the maximum calibrated probability).
    pub auroc_calibrated: f64,
    /// ... by the energy score of the windows ([`VoteTrace::new`]).
    pub auroc_energy: f64,
    /// ... by the windows' distance to the nearest known class in the classifier's input
    /// space, nearer being more known ([`crate::distance`]).
    pub auroc_distance: f64,
    /// Known episodes named right and not rejected, over all known episodes.
    pub known_accuracy: f64,
    /// Known episodes not rejected.
    pub known_accepted: f64,
    /// Unknown episodes rejected.
    pub unknown_rejected: f64,
}

/// The open-set evaluation: per left-out object, and the mean over objects.
#[derive(Debug, Clone, Serialize)]
pub struct OpenSetReport {
    pub group_key: String,
    /// The rejection threshold of the accuracies.
    pub reject_below: f64,
    pub objects: Vec<OpenSetObject>,
    pub mean: OpenSetMean,
}

#[derive(Debug, Clone, Serialize)]
pub struct OpenSetMean {
    pub auroc_raw: f64,
    pub auroc_calibrated: f64,
    pub auroc_energy: f64,
    pub auroc_distance: f64,
    pub known_accuracy: f64,
    pub unknown_rejected: f64,
}

/// The vote traces of `ds` on `rec`: known episodes labelled by the model's classes, the
/// others unknown; with each episode's mean distance to the known classes by `distance`.
fn traces_of(
    rec: &Recognizer,
    ds: &Dataset,
    distance: Option<&FeatureDistance>,
) -> Result<Vec<VoteTrace>, RecognitionError> {
    let m = rec.n_classes();
    let map = rec.preprocessor.channel_map(&ds.channels)?;
    let mut out = Vec::new();
    // Chunks of episodes bound the memory of windows at stride 1.
    for (chunk, scores) in ds
        .episodes
        .chunks(64)
        .zip(episode_scores(rec, ds)?.chunks(64))
    {
        let dist: Vec<Option<f64>> = match distance {
            None => vec![None; chunk.len()],
            Some(f) => {
                let labels = vec![0; chunk.len()];
                let set = build_windows(&rec.preprocessor, chunk, &labels, &map, rec.window, 1);
                let w = &set.windows;
                let per: Vec<f64> = (0..w.len())
                    .into_par_iter()
                    .map(|i| f.nearest(w.get(i)))
                    .collect();
                let mut sums = vec![(0.0, 0usize); chunk.len()];
                for (i, d) in per.into_iter().enumerate() {
                    sums[w.episodes[i]].0 += d;
                    sums[w.episodes[i]].1 += 1;
                }
                sums.into_iter()
                    .map(|(s, n)| (n > 0).then(|| s / n as f64))
                    .collect()
            }
        };
        for ((s, e), d) in scores.iter().zip(chunk).zip(dist) {
            if s.windows(m) == 0 {
                continue;
            }
            let label = rec.classes.iter().position(|c| *c == e.label);
            let mut t = VoteTrace::new(
                &s.probabilities,
                m,
                label,
                e.len(),
                rec.window,
                rec.calibrator.as_ref(),
            );
            t.distance = d;
            out.push(t);
        }
    }
    Ok(out)
}

/// Open-set evaluation: for each object, for each fold of groups, trains (with a calibrator)
/// on the other groups without that object, and scores how well the certainty, the energy
/// score and the distance to the known classes tell its episodes in the held-out groups from
/// those of the known objects. The
/// decisions use the vote of all windows of an episode. `on_split` is called after each split.
#[allow(clippy::too_many_arguments)]
pub fn open_set(
    ds: &Dataset,
    group_key: &str,
    k: usize,
    cfg: &PipelineConfig,
    trainer: &dyn Trainer,
    calibration: &CalibrationSplit,
    reject_below: f64,
    mut on_split: impl FnMut(usize, usize, &OpenSetSplit),
) -> Result<OpenSetReport, RecognitionError> {
    let rule = StopRule::new(None, 1, Some(reject_below))?;
    let splits = open_set_splits(ds, group_key, k)?;
    let mut per: BTreeMap<String, Vec<VoteTrace>> = BTreeMap::new();
    for (i, split) in splits.iter().enumerate() {
        let mut train_ds = ds.subset(&split.train);
        train_ds.classes.retain(|c| *c != split.unknown);
        let (rec, _, _) = train_calibrated(&train_ds, cfg, trainer, calibration)?;
        let distance = FeatureDistance::fit(
            &rec.windows(&train_ds, cfg.stride)?.windows,
            rec.n_classes(),
        );
        let entry = per.entry(split.unknown.clone()).or_default();
        let mut test = split.known_test.clone();
        test.extend_from_slice(&split.unknown_test);
        entry.extend(traces_of(&rec, &ds.subset(&test), distance.as_ref())?);
        on_split(i, splits.len(), split);
    }
    let objects: Vec<OpenSetObject> = ds
        .classes
        .iter()
        .filter_map(|o| per.get(o).map(|t| (o, t)))
        .map(|(o, traces)| {
            let (known, unknown): (Vec<&VoteTrace>, Vec<&VoteTrace>) =
                traces.iter().partition(|t| t.label.is_some());
            let score = |set: &[&VoteTrace], f: &dyn Fn(&VoteTrace) -> f64| -> Vec<f64> {
                set.iter().map(|t| f(t)).collect()
            };
            let auc = |f: &dyn Fn(&VoteTrace) -> f64| auroc(&score(&known, f), &score(&unknown, f));
            let last = |t: &VoteTrace| t.windows();
            let frac = |n: usize, of: usize| n as f64 / of.max(1) as f64;
            let accepted: Vec<&&VoteTrace> = known
                .iter()
                .filter(|t| !rule.rejects(t.certainty(last(t))))
                .collect();
            let right = accepted
                .iter()
                .filter(|t| t.label == Some(t.predictions[last(t) - 1]))
                .count();
            OpenSetObject {
                unknown: o.clone(),
                known_episodes: known.len(),
                unknown_episodes: unknown.len(),
                auroc_raw: auc(&|t| t.raw[last(t) - 1]),
                auroc_calibrated: auc(&|t| t.certainty(last(t))),
                auroc_energy: auc(&|t| t.energy),
                auroc_distance: auc(&|t| -t.distance.unwrap_or(f64::INFINITY)),
                known_accuracy: frac(right, known.len()),
                known_accepted: frac(accepted.len(), known.len()),
                unknown_rejected: frac(
                    unknown
                        .iter()
                        .filter(|t| rule.rejects(t.certainty(last(t))))
                        .count(),
                    unknown.len(),
                ),
            }
        })
        .collect();
    let mean = |f: fn(&OpenSetObject) -> f64| {
        let v: Vec<f64> = objects.iter().map(f).filter(|x| x.is_finite()).collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    Ok(OpenSetReport {
        group_key: group_key.to_string(),
        reject_below,
        mean: OpenSetMean {
            auroc_raw: mean(|o| o.auroc_raw),
            auroc_calibrated: mean(|o| o.auroc_calibrated),
            auroc_energy: mean(|o| o.auroc_energy),
            auroc_distance: mean(|o| o.auroc_distance),
            known_accuracy: mean(|o| o.known_accuracy),
            unknown_rejected: mean(|o| o.unknown_rejected),
        },
        objects,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folds_hold_out_whole_groups_in_natural_order() {
        let mut g = BTreeMap::new();
        for (name, idx) in [
            ("1", vec![0, 1]),
            ("2", vec![2]),
            ("10", vec![3]),
            ("3", vec![4, 5]),
        ] {
            g.insert(name.to_string(), idx);
        }
        let f = group_folds(&g, 2).unwrap();
        assert_eq!(f[0].0, vec!["1", "3"]);
        assert_eq!(f[0].1, vec![0, 1, 4, 5]);
        assert_eq!(f[1].0, vec!["2", "10"]);
        assert!(group_folds(&g, 5)
            .unwrap_err()
            .to_string()
            .contains("at least 5 groups"));
        assert!(group_folds(&g, 1).is_err());
    }
}
