//! A vote certainty that means what it says: the calibrator of the majority vote's certainty,
//! fitted on held-out training episodes and stored in the model file.
//!
//! **Method: isotonic regression on the vote's certainty after `k` windows**, one map per band
//! of `k` ([`BANDS`]), not temperature scaling of the window probabilities. Why: what the hand
//! acts on (stop, reject) is the vote after `k` windows, and consecutive windows of one
//! episode overlap in `w − 1` states, so they are far from independent: a per-window
//! temperature fitted on single windows says nothing of how sure a sum of 30 nearly equal
//! windows should be. Isotonic regression needs no shape of the miscalibration (forests are
//! under-confident, networks over-confident: it fixes both) and keeps the order of
//! certainties, hence the vote's answers. Each held-out episode weighs the same in a band
//! (1 / its votes in the band), and each block of the fit is smoothed with one hit and one
//! miss (Laplace), so that a calibrated certainty is never exactly 0 or 1 from a finite sample.
//!
//! The split is by episode, never by window ([`CalibrationSplit`]): a whole fraction of the
//! training episodes (stratified by class), or whole groups (plans) when a group key is given,
//! is held out, a model is trained on the rest, its votes on the held-out episodes fit the
//! calibrator, and the model that is kept is then trained on all the episodes (the same model
//! as without calibration, for the same seed). With `folds ≥ 2` every training episode is
//! held out once (cross-fitting, as scikit-learn's `CalibratedClassifierCV(ensemble=False)`):
//! on the OpenHand recordings one held-out plan is a poor sample of the others' difficulty.

use std::collections::BTreeMap;

use proprio_data::Dataset;
use proprio_models::Trainer;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::evaluate::episode_scores;
use crate::pipeline::{stratified_split, train, PipelineConfig, Recognizer, TrainSummary};
use crate::vote::MajorityVote;
use crate::RecognitionError;

/// The fraction of the training episodes held out to fit the calibrator, by default.
pub const CALIBRATION_HELD_OUT: f64 = 0.2;

/// Lower edges of the bands of `k` (windows voted) with a map of their own: the vote after 1
/// window is a single inference; after 25 it is the paper's vote.
pub const BANDS: [usize; 6] = [1, 2, 5, 10, 25, 50];

/// A band is fitted only with at least this many held-out episodes voting in it; otherwise
/// the band below it covers it too.
pub const MIN_BAND_EPISODES: usize = 5;

/// One band's monotone map, as knots `(raw certainty, calibrated)` joined by straight lines
/// and constant beyond the ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IsotonicBand {
    /// Votes of at least this many windows use this band (up to the next band's edge).
    pub min_windows: usize,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Held-out episodes that voted in this band.
    pub episodes: usize,
}

impl IsotonicBand {
    fn apply(&self, raw: f64) -> f64 {
        let raw = quantize(raw);
        let (x, y) = (&self.x, &self.y);
        if raw <= x[0] {
            return y[0];
        }
        if raw >= x[x.len() - 1] {
            return y[y.len() - 1];
        }
        let i = x.partition_point(|&v| v <= raw);
        let (x0, x1, y0, y1) = (x[i - 1], x[i], y[i - 1], y[i]);
        if x1 == x0 {
            y1
        } else {
            y0 + (y1 - y0) * (raw - x0) / (x1 - x0)
        }
    }
}

/// The calibrator of the vote's certainty, stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VoteCalibrator {
    /// `isotonic-vote`: the method above (the only one; named so that files say which).
    pub method: String,
    pub bands: Vec<IsotonicBand>,
    /// How the held-out episodes were chosen, in words.
    pub held_out_by: String,
    pub held_out_episodes: usize,
}

/// The method name stored in files.
pub const METHOD: &str = "isotonic-vote";

impl VoteCalibrator {
    /// The calibrated certainty of a vote whose raw certainty (top share) is `raw` after
    /// `windows` windows.
    pub fn certainty(&self, raw: f64, windows: usize) -> f64 {
        let band = self
            .bands
            .iter()
            .rev()
            .find(|b| b.min_windows <= windows)
            .unwrap_or(&self.bands[0]);
        band.apply(raw)
    }

    /// Fits the calibrator on the votes of held-out episodes: for each, `(raw certainty,
    /// right)` after 1, 2, … windows. An error (in words) when there are too few episodes.
    pub fn fit(traces: &[Vec<(f64, bool)>], held_out_by: String) -> Result<Self, String> {
        let mut bands = Vec::new();
        for (b, &lo) in BANDS.iter().enumerate() {
            let hi = BANDS.get(b + 1).copied().unwrap_or(usize::MAX);
            let mut pts: Vec<(f64, f64, f64)> = Vec::new();
            let mut episodes = 0;
            for t in traces {
                let votes = &t[(lo - 1).min(t.len())..(hi - 1).min(t.len())];
                if votes.is_empty() {
                    continue;
                }
                episodes += 1;
                let w = 1.0 / votes.len() as f64;
                pts.extend(votes.iter().map(|&(c, ok)| (c, ok as u8 as f64, w)));
            }
            if episodes < MIN_BAND_EPISODES {
                continue;
            }
            let (x, y) = isotonic(&mut pts);
            bands.push(IsotonicBand {
                min_windows: lo,
                x,
                y,
                episodes,
            });
        }
        if bands.is_empty() {
            return Err(format!(
                "{} held-out episodes, the calibrator needs at least {MIN_BAND_EPISODES}",
                traces.len()
            ));
        }
        bands[0].min_windows = 1;
        Ok(VoteCalibrator {
            method: METHOD.into(),
            bands,
            held_out_by,
            held_out_episodes: traces.len(),
        })
    }
}

/// Weighted isotonic (non-decreasing) regression by pool-adjacent-violators on `(x, y,
/// weight)`, each block smoothed by one hit and one miss; returns the knots.
fn isotonic(pts: &mut [(f64, f64, f64)]) -> (Vec<f64>, Vec<f64>) {
    for p in pts.iter_mut() {
        p.0 = quantize(p.0);
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Equal certainties are one point (their mean outcome), whatever their order.
    let mut tied: Vec<(f64, f64, f64)> = Vec::new();
    for &(x, y, w) in pts.iter() {
        match tied.last_mut() {
            Some(t) if t.0 == x => {
                t.1 = (t.1 * t.2 + y * w) / (t.2 + w);
                t.2 += w;
            }
            _ => tied.push((x, y, w)),
        }
    }
    // Blocks: (Σ w·x, Σ w·y, Σ w).
    let pav = |items: &mut dyn Iterator<Item = (f64, f64, f64)>| {
        let mut blocks: Vec<(f64, f64, f64)> = Vec::new();
        for (x, y, w) in items {
            blocks.push((w * x, w * y, w));
            while blocks.len() > 1 {
                let n = blocks.len();
                let (a, b) = (blocks[n - 2], blocks[n - 1]);
                if a.1 / a.2 < b.1 / b.2 {
                    break;
                }
                blocks[n - 2] = (a.0 + b.0, a.1 + b.1, a.2 + b.2);
                blocks.pop();
            }
        }
        blocks
    };
    let raw = pav(&mut tied.into_iter());
    // Laplace smoothing can undo the order of two blocks of unequal weight: pool again.
    let smoothed = pav(&mut raw
        .iter()
        .map(|&(sx, sy, sw)| (sx / sw, (sy + 1.0) / (sw + 2.0), sw + 2.0)));
    smoothed
        .iter()
        .map(|&(sx, sy, sw)| (sx / sw, sy / sw))
        .unzip()
}

/// A certainty rounded to 1e-9: sums of equal window probabilities differ in their last bits
/// by the order of addition, and must still be one certainty to the fit and its use.
fn quantize(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

/// How the calibrator's episodes are held out of training.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSplit {
    /// Fraction of the episodes (or of the groups) held out, with one fold; 0 trains no
    /// calibrator.
    pub fraction: f64,
    /// Hold out whole groups of this metadata key (e.g. `plan`), as cross-validation by plan
    /// tests on plans the model never saw; `None`: episodes, stratified by class.
    pub group: Option<String>,
    /// 1: one held-out part of `fraction`. K ≥ 2: cross-fitting, every training episode held
    /// out once in K parts (K models more to train), so that the calibrator sees every group's
    /// difficulty rather than one group's.
    pub folds: usize,
}

impl Default for CalibrationSplit {
    fn default() -> Self {
        CalibrationSplit {
            fraction: CALIBRATION_HELD_OUT,
            group: None,
            folds: 1,
        }
    }
}

/// Parts held out in turn: (trained on, held out), and the rule in words.
type Parts = (Vec<(Vec<usize>, Vec<usize>)>, String);

impl CalibrationSplit {
    pub fn validate(&self) -> Result<(), RecognitionError> {
        if !(0.0..1.0).contains(&self.fraction) {
            return Err(RecognitionError::setting(
                "calibration_held_out",
                self.fraction,
                "the fraction of training episodes held out for the calibrator is in [0, 1)",
            ));
        }
        if self.folds == 0 {
            return Err(RecognitionError::setting(
                "calibration_folds",
                0,
                "1 holds out one part, K ≥ 2 holds out each of K parts in turn",
            ));
        }
        Ok(())
    }

    /// The parts held out in turn; `None` when nothing can be held out.
    fn parts(&self, ds: &Dataset, seed: u64) -> Option<Parts> {
        if self.fraction == 0.0 {
            return None;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xca1_1b8a7e);
        let groups: Option<BTreeMap<String, Vec<usize>>> = self
            .group
            .as_ref()
            .and_then(|g| ds.groups(g).ok())
            .filter(|g| g.len() >= 3);
        // Held-out sets, each a list of episode indices, and their names.
        let (held, by): (Vec<Vec<usize>>, String) = match groups {
            Some(groups) => {
                let mut names: Vec<&String> = groups.keys().collect();
                names.shuffle(&mut rng);
                let key = self.group.as_deref().unwrap_or_default();
                let sets: Vec<Vec<&String>> = if self.folds >= 2 {
                    let k = self.folds.min(names.len());
                    (0..k)
                        .map(|f| names.iter().skip(f).step_by(k).copied().collect())
                        .collect()
                } else {
                    let n = ((names.len() as f64 * self.fraction).round() as usize)
                        .clamp(1, names.len() - 1);
                    vec![names[..n].to_vec()]
                };
                let described: Vec<String> = sets
                    .iter()
                    .map(|set| {
                        let mut v: Vec<&str> = set.iter().map(|s| s.as_str()).collect();
                        v.sort_unstable();
                        v.join(",")
                    })
                    .collect();
                let held = sets
                    .iter()
                    .map(|set| set.iter().flat_map(|g| groups[*g].clone()).collect())
                    .collect();
                (held, format!("{key} {}", described.join(" | ")))
            }
            None if self.folds >= 2 => {
                let labels = ds.labels();
                let mut held = vec![Vec::new(); self.folds];
                for class in 0..ds.classes.len() {
                    let mut idx: Vec<usize> =
                        (0..ds.len()).filter(|&i| labels[i] == class).collect();
                    idx.shuffle(&mut rng);
                    for (j, i) in idx.into_iter().enumerate() {
                        held[j % self.folds].push(i);
                    }
                }
                (
                    held,
                    format!("each episode once, in {} parts by class", self.folds),
                )
            }
            None => {
                let (_, h) = stratified_split(&ds.labels(), ds.classes.len(), self.fraction, seed);
                (
                    vec![h],
                    format!(
                        "{:.0} % of the episodes of each class",
                        100.0 * self.fraction
                    ),
                )
            }
        };
        let parts: Vec<(Vec<usize>, Vec<usize>)> = held
            .into_iter()
            .map(|mut h| {
                h.sort_unstable();
                let keep = (0..ds.len())
                    .filter(|i| h.binary_search(i).is_err())
                    .collect();
                (keep, h)
            })
            .filter(|(k, h): &(Vec<usize>, Vec<usize>)| !k.is_empty() && !h.is_empty())
            .collect();
        (!parts.is_empty()).then_some((parts, by))
    }
}

/// What calibration did during training (for the user; the calibrator itself is in the
/// recognizer).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct CalibrationSummary {
    /// Why no calibrator was fitted, when none was.
    pub skipped: Option<String>,
}

/// Trains a recognizer with [`train`] and fits its vote calibrator on held-out training
/// episodes (module docs). When no calibrator can be fitted (too few episodes), the
/// recognizer comes without one and the summary says why.
pub fn train_calibrated(
    ds: &Dataset,
    cfg: &PipelineConfig,
    trainer: &dyn Trainer,
    split: &CalibrationSplit,
) -> Result<(Recognizer, TrainSummary, CalibrationSummary), RecognitionError> {
    split.validate()?;
    cfg.validate()?;
    let calibrator = match split.parts(ds, cfg.seed) {
        None if split.fraction == 0.0 => Err("no episodes held out (fraction 0)".to_string()),
        None => Err(format!(
            "too few episodes ({}) to hold some out for the calibrator",
            ds.len()
        )),
        Some((parts, by)) => {
            let mut traces: Vec<Vec<(f64, bool)>> = Vec::new();
            for (keep, held) in parts {
                let (rec, _) = train(&ds.subset(&keep), cfg, trainer)?;
                let held_ds = ds.subset(&held);
                let labels = rec.labels_of(&held_ds)?;
                let m = rec.n_classes();
                traces.extend(
                    episode_scores(&rec, &held_ds)?
                        .iter()
                        .zip(labels)
                        .filter(|(s, _)| s.windows(m) > 0)
                        .map(|(s, label)| {
                            vote_steps(&s.probabilities, m)
                                .map(|v| (v.certainty(), v.prediction() == Some(label)))
                                .collect::<Vec<_>>()
                        }),
                );
            }
            VoteCalibrator::fit(&traces, format!("held out: {by}"))
        }
    };
    let (mut rec, summary) = train(ds, cfg, trainer)?;
    let cal_summary = CalibrationSummary {
        skipped: calibrator.as_ref().err().cloned(),
    };
    rec.calibrator = calibrator.ok();
    Ok((rec, summary, cal_summary))
}

/// The vote after each window of `probabilities` (`windows × m`), in order.
pub fn vote_steps(probabilities: &[f64], m: usize) -> impl Iterator<Item = MajorityVote> + '_ {
    let mut vote = MajorityVote::new(m);
    probabilities.chunks(m).map(move |p| {
        vote.add(p)
            .expect("a classifier's distributions have m finite values");
        vote.clone()
    })
}

/// A probability setting (`stop_at`, `reject_below`) must lie in `[0, 1]`.
pub fn check_probability(field: &'static str, p: f64) -> Result<(), RecognitionError> {
    if !(0.0..=1.0).contains(&p) {
        return Err(RecognitionError::setting(
            field,
            p,
            "a certainty threshold is a probability in [0, 1]",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isotonic_is_monotone_smoothed_and_pools_violators() {
        let mut pts = vec![
            (0.1, 0.0, 1.0),
            (0.2, 1.0, 1.0),
            (0.3, 0.0, 1.0),
            (0.9, 1.0, 1.0),
        ];
        let (x, y) = isotonic(&mut pts);
        assert!(y.windows(2).all(|w| w[0] <= w[1]), "{y:?}");
        assert!(y.iter().all(|&v| v > 0.0 && v < 1.0), "{y:?}");
        // 0.2 and 0.3 pool: (1 + 1) / (2 + 2).
        assert_eq!(x.len(), 3);
        assert!((y[1] - 0.5).abs() < 1e-12, "{y:?}");
    }

    #[test]
    fn bands_need_enough_episodes_and_cover_every_k() {
        // 6 episodes of 3 windows: only bands 1 and 2 have votes.
        let traces: Vec<Vec<(f64, bool)>> = (0..6)
            .map(|i| vec![(0.5, i % 2 == 0), (0.6, true), (0.7, true)])
            .collect();
        let c = VoteCalibrator::fit(&traces, "test".into()).unwrap();
        assert_eq!(
            c.bands.iter().map(|b| b.min_windows).collect::<Vec<_>>(),
            [1, 2]
        );
        // k = 100 uses band 2; a certainty is always in (0, 1).
        let v = c.certainty(0.99, 100);
        assert!(v > 0.5 && v < 1.0, "{v}");
        assert!(VoteCalibrator::fit(&traces[..4], "test".into()).is_err());
    }

    #[test]
    fn probabilities_outside_0_1_are_errors_naming_the_field() {
        for p in [-0.1, 1.5, f64::NAN] {
            let e = check_probability("stop_at", p).unwrap_err().to_string();
            assert!(e.starts_with("stop_at = "), "{e}");
        }
        assert!(check_probability("stop_at", 0.0).is_ok());
        assert!(check_probability("stop_at", 1.0).is_ok());
    }
}
