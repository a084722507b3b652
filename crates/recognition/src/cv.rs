//! Cross-validation with whole groups held out (e.g. by action plan or session), so that a
//! score measures generalization to plans the model never saw.

use std::collections::BTreeMap;

use proprio_data::Dataset;
use proprio_models::Trainer;
use serde::Serialize;

use crate::evaluate::{evaluate, Evaluation};
use crate::pipeline::{train, PipelineConfig, TrainSummary};
use crate::RecognitionError;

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
            }
        })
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

/// Cross-validates: for each fold, trains on the other groups and evaluates on it.
/// `on_fold` is called after each fold (for progress).
pub fn cross_validate(
    ds: &Dataset,
    group_key: &str,
    k: usize,
    cfg: &PipelineConfig,
    trainer: &dyn Trainer,
    vote_windows: Option<usize>,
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
        let (rec, summary) = train(&train_ds, cfg, trainer)?;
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
    Ok(CvReport {
        group_key: group_key.to_string(),
        mean_window_accuracy: mean(|e| e.window_accuracy),
        mean_window_balanced_accuracy: mean(|e| e.window_balanced_accuracy),
        mean_vote_accuracy: mean(|e| e.vote_accuracy),
        mean_vote_balanced_accuracy: mean(|e| e.vote_balanced_accuracy),
        folds: out,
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
