//! What the vote's certainty is good for: stopping early when sure ([`StopRule`]), answering
//! `unknown` when never sure ([`StopRule::reject_below`]), and how well both work on labelled
//! episodes: the calibration of the vote ([`CalibrationReport`]) and the accuracy–earliness
//! trade-off of early classification ([`early_curve`]: accuracy, earliness and their harmonic
//! mean, as TEASER and ECEC report it).

use proprio_models::argmax;
use serde::Serialize;

use crate::calibration::{check_probability, vote_steps, VoteCalibrator};
use crate::metrics::{brier, ece, reliability, ReliabilityBin};
use crate::RecognitionError;

/// The vote lengths at which calibration is reported.
pub const REPORT_WINDOWS: [usize; 4] = [1, 5, 10, 25];

/// The thresholds `P` of the accuracy–earliness curve.
pub const STOP_GRID: [f64; 14] = [
    0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 0.99, 1.0,
];

/// The fixed vote the curve is compared with: the first 25 windows.
pub const FIXED_VOTE_WINDOWS: usize = 25;

/// When to stop recognizing, and when to answer `unknown`.
///
/// ```
/// use proprio_recognition::StopRule;
/// let r = StopRule::new(Some(0.8), 3, None)?;
/// assert!(!r.stops(0.9, 2) && r.stops(0.9, 3) && !r.stops(0.7, 9));
/// assert!(!StopRule::new(Some(1.0), 1, None)?.stops(1.0, 100)); // 1: never stop early
/// assert!(StopRule::new(Some(1.5), 1, None).is_err());
/// assert!(StopRule::new(None, 0, None).is_err());
/// # Ok::<(), proprio_recognition::RecognitionError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopRule {
    /// Stop at the first step whose certainty is at least this (`None` or 1: never).
    pub stop_at: Option<f64>,
    /// ... once at least this many windows have voted.
    pub min_windows: usize,
    /// Answer `unknown` while the certainty is below this.
    pub reject_below: Option<f64>,
}

impl StopRule {
    /// The fewest windows before a stop, by default: a calibrated certainty already accounts
    /// for how few windows voted.
    pub const DEFAULT_MIN_WINDOWS: usize = 1;

    /// A checked rule: probabilities in `[0, 1]`, `min_windows ≥ 1`.
    pub fn new(
        stop_at: Option<f64>,
        min_windows: usize,
        reject_below: Option<f64>,
    ) -> Result<Self, RecognitionError> {
        if let Some(p) = stop_at {
            check_probability("stop_at", p)?;
        }
        if let Some(p) = reject_below {
            check_probability("reject_below", p)?;
        }
        if min_windows < 1 {
            return Err(RecognitionError::setting(
                "min_windows",
                min_windows,
                "the vote needs at least 1 window before it can stop",
            ));
        }
        Ok(StopRule {
            stop_at,
            min_windows,
            reject_below,
        })
    }

    /// Whether a vote of `windows` windows with this certainty is sure enough to stop. A
    /// threshold of 1 never stops: no certainty measured before the end proves the answer.
    pub fn stops(&self, certainty: f64, windows: usize) -> bool {
        self.stop_at
            .is_some_and(|p| p < 1.0 && certainty >= p && windows >= self.min_windows)
    }

    /// Whether this certainty is too low to name a known object.
    pub fn rejects(&self, certainty: f64) -> bool {
        self.reject_below.is_some_and(|p| certainty < p)
    }
}

/// The vote of one episode after each window: what stopping, rejecting and calibration are
/// scored on.
#[derive(Debug, Clone)]
pub struct VoteTrace {
    /// The true class, `None` for an object the model does not know.
    pub label: Option<usize>,
    /// States in the episode (`z`).
    pub states: usize,
    /// The model's window length `w`.
    pub window: usize,
    /// Raw certainty (top share) after `k = 1, 2, …` windows.
    pub raw: Vec<f64>,
    /// Calibrated certainty after each window, with a calibrator.
    pub calibrated: Option<Vec<f64>>,
    pub predictions: Vec<usize>,
    /// The vote's distribution after each of [`REPORT_WINDOWS`] the episode reaches.
    pub distributions: Vec<Vec<f64>>,
    /// The energy score of all windows (see [`VoteTrace::new`]).
    pub energy: f64,
    /// The mean over windows of their distance to the nearest known class
    /// ([`crate::distance`]), where it was measured.
    pub distance: Option<f64>,
}

impl VoteTrace {
    /// The trace of window distributions `probabilities` (`windows × m`, stride 1, in order).
    ///
    /// Its energy score, for telling unknown objects: `log Σ_i exp(mean_t log p_t,i)`, the
    /// (negative) energy of the windows' mean log-probabilities taken as logits (Liu et al.
    /// 2020), with `p` floored at 1e-3 as forests give zeros. It is 0 when every window gives
    /// the same distribution and falls as the windows disagree, which the sum of eq. 6
    /// averages away.
    pub fn new(
        probabilities: &[f64],
        m: usize,
        label: Option<usize>,
        states: usize,
        window: usize,
        calibrator: Option<&VoteCalibrator>,
    ) -> Self {
        let mut raw = Vec::new();
        let mut predictions = Vec::new();
        let mut distributions = Vec::new();
        for (i, v) in vote_steps(probabilities, m).enumerate() {
            raw.push(v.certainty());
            predictions.push(v.prediction().expect("a vote of one window or more"));
            if REPORT_WINDOWS.contains(&(i + 1)) {
                distributions.push(v.distribution());
            }
        }
        let calibrated = calibrator.map(|c| {
            raw.iter()
                .enumerate()
                .map(|(i, &r)| c.certainty(r, i + 1))
                .collect()
        });
        let n = raw.len().max(1) as f64;
        let mut mean_log = vec![0.0; m];
        for p in probabilities.chunks(m) {
            for (s, &x) in mean_log.iter_mut().zip(p) {
                *s += x.max(1e-3).ln() / n;
            }
        }
        let top = mean_log.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let energy = top + mean_log.iter().map(|x| (x - top).exp()).sum::<f64>().ln();
        VoteTrace {
            label,
            states,
            window,
            raw,
            calibrated,
            predictions,
            distributions,
            energy,
            distance: None,
        }
    }

    pub fn windows(&self) -> usize {
        self.raw.len()
    }

    /// The certainty the hand acts on after `k ≥ 1` windows: calibrated when it can be.
    pub fn certainty(&self, k: usize) -> f64 {
        self.calibrated.as_ref().unwrap_or(&self.raw)[k - 1]
    }

    /// The number of windows at which `rule` stops (all of them if it never does).
    pub fn stop(&self, rule: &StopRule) -> usize {
        (1..=self.windows())
            .find(|&k| rule.stops(self.certainty(k), k))
            .unwrap_or(self.windows())
    }

    /// The fraction of the episode's states used after `k` windows: `(w + k − 1) / z`.
    pub fn earliness(&self, k: usize) -> f64 {
        (self.window + k - 1) as f64 / self.states as f64
    }

    fn right(&self, k: usize) -> bool {
        self.label == Some(self.predictions[k - 1])
    }
}

/// The calibrated distribution of a vote: the top class gets the calibrated certainty, the
/// others share the rest in proportion to their sums.
pub fn calibrated_distribution(dist: &[f64], calibrated: f64) -> Vec<f64> {
    let top = argmax(dist);
    let rest = 1.0 - dist[top];
    let m = dist.len();
    dist.iter()
        .enumerate()
        .map(|(i, &p)| match (i == top, rest > 0.0) {
            (true, _) => calibrated,
            (false, true) => p / rest * (1.0 - calibrated),
            (false, false) => (1.0 - calibrated) / (m - 1).max(1) as f64,
        })
        .collect()
}

/// Calibration of the vote after [`REPORT_WINDOWS`] windows, over the episodes that reach
/// them (top-label ECE, multi-class Brier), raw and calibrated.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationReport {
    pub windows: Vec<usize>,
    /// Episodes scored at each vote length.
    pub episodes: Vec<usize>,
    pub ece_raw: Vec<f64>,
    /// `None` without a calibrator.
    pub ece_calibrated: Option<Vec<f64>>,
    pub brier_raw: Vec<f64>,
    pub brier_calibrated: Option<Vec<f64>>,
    /// Reliability diagrams at each vote length: raw, calibrated.
    #[serde(skip)]
    pub reliability: Vec<(Vec<ReliabilityBin>, Option<Vec<ReliabilityBin>>)>,
}

impl CalibrationReport {
    /// Over labelled traces (the unknown ones are left out).
    pub fn new(traces: &[VoteTrace]) -> Self {
        let calibrated = traces.iter().all(|t| t.calibrated.is_some()) && !traces.is_empty();
        let mut r = CalibrationReport {
            windows: REPORT_WINDOWS.to_vec(),
            episodes: Vec::new(),
            ece_raw: Vec::new(),
            ece_calibrated: calibrated.then(Vec::new),
            brier_raw: Vec::new(),
            brier_calibrated: calibrated.then(Vec::new),
            reliability: Vec::new(),
        };
        for (j, &k) in REPORT_WINDOWS.iter().enumerate() {
            let at: Vec<&VoteTrace> = traces
                .iter()
                .filter(|t| t.label.is_some() && t.windows() >= k)
                .collect();
            let truth: Vec<usize> = at.iter().map(|t| t.label.unwrap()).collect();
            let ok: Vec<bool> = at.iter().map(|t| t.right(k)).collect();
            let raw: Vec<f64> = at.iter().map(|t| t.raw[k - 1]).collect();
            let dist: Vec<Vec<f64>> = at.iter().map(|t| t.distributions[j].clone()).collect();
            r.episodes.push(at.len());
            r.ece_raw.push(ece(&raw, &ok));
            r.brier_raw.push(brier(&dist, &truth));
            let mut cal_bins = None;
            if calibrated {
                let cal: Vec<f64> = at
                    .iter()
                    .map(|t| t.calibrated.as_ref().unwrap()[k - 1])
                    .collect();
                let cdist: Vec<Vec<f64>> = dist
                    .iter()
                    .zip(&cal)
                    .map(|(d, &c)| calibrated_distribution(d, c))
                    .collect();
                r.ece_calibrated.as_mut().unwrap().push(ece(&cal, &ok));
                r.brier_calibrated
                    .as_mut()
                    .unwrap()
                    .push(brier(&cdist, &truth));
                cal_bins = Some(reliability(&cal, &ok));
            }
            r.reliability.push((reliability(&raw, &ok), cal_bins));
        }
        r
    }
}

/// One point of the accuracy–earliness curve.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct EarlyPoint {
    /// The threshold `--stop-at` (NaN for the fixed vote).
    pub p: f64,
    pub accuracy: f64,
    /// Mean fraction of the episode's states used.
    pub earliness: f64,
    /// Harmonic mean of accuracy and `1 − earliness`.
    pub hm: f64,
}

impl EarlyPoint {
    fn of(p: f64, stops: impl Iterator<Item = (bool, f64)>) -> Self {
        let (mut n, mut hits, mut early) = (0usize, 0usize, 0.0);
        for (ok, e) in stops {
            n += 1;
            hits += ok as usize;
            early += e;
        }
        let accuracy = hits as f64 / n.max(1) as f64;
        let earliness = early / n.max(1) as f64;
        let hm = if accuracy + (1.0 - earliness) > 0.0 {
            2.0 * accuracy * (1.0 - earliness) / (accuracy + 1.0 - earliness)
        } else {
            0.0
        };
        EarlyPoint {
            p,
            accuracy,
            earliness,
            hm,
        }
    }
}

/// The accuracy–earliness trade-off of stopping at each `P` of [`STOP_GRID`].
#[derive(Debug, Clone, Serialize)]
pub struct EarlyReport {
    /// `calibrated` or `raw`: which certainty the stops compared with `P`.
    pub certainty: &'static str,
    pub min_windows: usize,
    pub points: Vec<EarlyPoint>,
    /// The vote of the first [`FIXED_VOTE_WINDOWS`] windows (all, in shorter episodes).
    pub fixed_vote: EarlyPoint,
}

impl EarlyReport {
    /// The point of the best harmonic mean (the lowest `P` of equals).
    pub fn best(&self) -> EarlyPoint {
        self.points
            .iter()
            .copied()
            .reduce(|best, q| if q.hm > best.hm { q } else { best })
            .unwrap_or(self.fixed_vote)
    }
}

/// Stops every labelled trace at each `P` of the grid, with at least `min_windows` windows.
pub fn early_curve(traces: &[VoteTrace], min_windows: usize) -> EarlyReport {
    let known: Vec<&VoteTrace> = traces.iter().filter(|t| t.label.is_some()).collect();
    let points = STOP_GRID
        .iter()
        .map(|&p| {
            let rule = StopRule {
                stop_at: Some(p),
                min_windows,
                reject_below: None,
            };
            EarlyPoint::of(
                p,
                known.iter().map(|t| {
                    let k = t.stop(&rule);
                    (t.right(k), t.earliness(k))
                }),
            )
        })
        .collect();
    let fixed_vote = EarlyPoint::of(
        f64::NAN,
        known.iter().map(|t| {
            let k = FIXED_VOTE_WINDOWS.min(t.windows());
            (t.right(k), t.earliness(k))
        }),
    );
    EarlyReport {
        certainty: if known.iter().all(|t| t.calibrated.is_some()) && !known.is_empty() {
            "calibrated"
        } else {
            "raw"
        },
        min_windows,
        points,
        fixed_vote,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Windows of two classes: the first `wrong` windows favour class 1, the rest class 0.
    fn trace(wrong: usize, n: usize) -> VoteTrace {
        let p: Vec<f64> = (0..n)
            .flat_map(|t| if t < wrong { [0.3, 0.7] } else { [0.9, 0.1] })
            .collect();
        VoteTrace::new(&p, 2, Some(0), n + 9, 10, None)
    }

    #[test]
    fn stop_at_one_never_stops_and_zero_stops_at_the_first_window() {
        let t = trace(0, 20);
        let never = StopRule::new(Some(1.0), 1, None).unwrap();
        let first = StopRule::new(Some(0.0), 1, None).unwrap();
        assert_eq!(t.stop(&never), 20);
        assert_eq!(t.stop(&first), 1);
        assert_eq!(t.stop(&StopRule::new(Some(0.0), 4, None).unwrap()), 4);
        let c = early_curve(&[t], 1);
        assert_eq!(c.points[0].earliness, 10.0 / 29.0);
        assert_eq!(c.points.last().unwrap().earliness, 1.0);
        // 20 windows: the fixed vote of 25 uses them all.
        assert_eq!(c.fixed_vote.earliness, 1.0);
    }

    #[test]
    fn a_sure_early_stop_beats_the_full_vote_on_harmonic_mean() {
        // Right from the first window: stopping at once keeps the accuracy and saves time.
        let c = early_curve(&[trace(0, 40), trace(0, 40)], 1);
        assert_eq!(c.points[0].accuracy, 1.0);
        assert!(c.best().hm > c.fixed_vote.hm);
        // Wrong for the first 5 windows: stopping at the first window is wrong.
        let c = early_curve(&[trace(5, 40)], 1);
        assert_eq!(c.points[0].accuracy, 0.0);
        assert_eq!(c.fixed_vote.accuracy, 1.0);
    }

    #[test]
    fn energy_falls_when_windows_disagree() {
        let agree = trace(0, 10).energy;
        let split = trace(5, 10).energy;
        assert!(agree.abs() < 1e-12, "{agree}");
        assert!(split < -0.1, "{split}");
    }

    #[test]
    fn calibrated_distributions_sum_to_one() {
        let d = calibrated_distribution(&[0.5, 0.3, 0.2], 0.8);
        assert!((d.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(d[0], 0.8);
        assert!((d[1] - 0.12).abs() < 1e-12);
        let d = calibrated_distribution(&[1.0, 0.0, 0.0], 0.9);
        assert!((d[1] - 0.05).abs() < 1e-12);
    }
}
