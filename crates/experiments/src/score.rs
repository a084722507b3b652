//! Success rates from window distributions ([`EpisodeScores`]): single inference (eq. 4) and
//! the majority vote (eq. 6) over the first `T` windows, for any notion of success (the class
//! itself, or its shape category for the generalization set).

use proprio_models::argmax;
use proprio_recognition::{metrics, EpisodeScores, MajorityVote};

/// Whether predicting class index `predicted` for episode `e` is a success.
pub type Success<'a> = &'a dyn Fn(&EpisodeScores, usize) -> bool;

/// The vote's distribution after the first `t` windows (sum of distributions / t, eq. 6).
pub fn vote_after(e: &EpisodeScores, m: usize, t: usize) -> Vec<f64> {
    let mut vote = MajorityVote::new(m);
    for k in 0..t.min(e.windows(m)) {
        vote.add(e.window(k, m))
            .expect("stored scores hold m finite probabilities per window");
    }
    vote.distribution()
}

/// Fraction of all windows whose single inference succeeds.
pub fn single(scores: &[EpisodeScores], m: usize, ok: Success) -> f64 {
    let (mut hit, mut n) = (0usize, 0usize);
    for e in scores {
        for t in 0..e.windows(m) {
            n += 1;
            hit += ok(e, argmax(e.window(t, m))) as usize;
        }
    }
    ratio(hit, n)
}

/// Fraction of episodes whose vote over the first `k` windows (all: `None`) succeeds.
pub fn vote(scores: &[EpisodeScores], m: usize, k: Option<usize>, ok: Success) -> f64 {
    let (mut hit, mut n) = (0usize, 0usize);
    for e in scores.iter().filter(|e| e.windows(m) > 0) {
        let t = k.unwrap_or(usize::MAX);
        n += 1;
        hit += ok(e, argmax(&vote_after(e, m, t))) as usize;
    }
    ratio(hit, n)
}

/// Mean over true labels of the vote's success (balanced accuracy, for imbalanced data).
pub fn vote_balanced(scores: &[EpisodeScores], m: usize, k: Option<usize>, ok: Success) -> f64 {
    let mut labels: Vec<&str> = scores.iter().map(|e| e.label.as_str()).collect();
    labels.sort_unstable();
    labels.dedup();
    let per: Vec<f64> = labels
        .iter()
        .map(|l| {
            let of: Vec<EpisodeScores> = scores.iter().filter(|e| e.label == *l).cloned().collect();
            vote(&of, m, k, ok)
        })
        .collect();
    per.iter().sum::<f64>() / per.len().max(1) as f64
}

/// Success of the vote after `t = 1, 2, …` windows, over the episodes that have `t` windows:
/// the real-time curve of §IV-E. Stops where no episode has `t` windows.
pub fn vote_curve(scores: &[EpisodeScores], m: usize, ok: Success) -> Vec<f64> {
    let longest = scores.iter().map(|e| e.windows(m)).max().unwrap_or(0);
    (1..=longest)
        .map(|t| {
            let (mut hit, mut n) = (0usize, 0usize);
            for e in scores.iter().filter(|e| e.windows(m) >= t) {
                n += 1;
                hit += ok(e, argmax(&vote_after(e, m, t))) as usize;
            }
            ratio(hit, n)
        })
        .collect()
}

/// Row-normalised confusion matrix of single inference (rows: true class, columns:
/// predicted), over episodes whose label is one of `classes`.
pub fn confusion(scores: &[EpisodeScores], classes: &[String]) -> Vec<Vec<f64>> {
    let m = classes.len();
    let (mut truth, mut predicted) = (Vec::new(), Vec::new());
    for e in scores {
        let Some(r) = classes.iter().position(|x| *x == e.label) else {
            continue;
        };
        for t in 0..e.windows(m) {
            truth.push(r);
            predicted.push(argmax(e.window(t, m)));
        }
    }
    metrics::confusion(&truth, &predicted, m)
        .into_iter()
        .map(|row| {
            let s: usize = row.iter().sum();
            row.iter()
                .map(|&x| if s > 0 { x as f64 / s as f64 } else { 0.0 })
                .collect()
        })
        .collect()
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}

/// Mean and (population) standard deviation.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(label: &str, probs: &[[f64; 2]]) -> EpisodeScores {
        EpisodeScores {
            id: label.into(),
            label: label.into(),
            probabilities: probs.iter().flatten().copied().collect(),
        }
    }

    #[test]
    fn vote_accumulates_what_single_windows_miss() {
        let classes = ["a".to_string(), "b".to_string()];
        let ok = |e: &EpisodeScores, p: usize| classes[p] == e.label;
        // Two of three windows are wrong, but the right one is confident: the vote is right.
        let s = vec![ep("a", &[[0.45, 0.55], [0.95, 0.05], [0.45, 0.55]])];
        assert!((single(&s, 2, &ok) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(vote(&s, 2, None, &ok), 1.0);
        assert_eq!(vote(&s, 2, Some(1), &ok), 0.0);
        assert_eq!(vote_curve(&s, 2, &ok), vec![0.0, 1.0, 1.0]);
        let c = confusion(&s, &classes);
        assert!((c[0][1] - 2.0 / 3.0).abs() < 1e-12 && c[1] == vec![0.0, 0.0]);
    }

    #[test]
    fn balanced_success_weights_labels_equally() {
        let classes = ["a".to_string(), "b".to_string()];
        let ok = |e: &EpisodeScores, p: usize| classes[p] == e.label;
        let s = vec![
            ep("a", &[[0.9, 0.1]]),
            ep("a", &[[0.9, 0.1]]),
            ep("a", &[[0.9, 0.1]]),
            ep("b", &[[0.9, 0.1]]),
        ];
        assert_eq!(vote(&s, 2, None, &ok), 0.75);
        assert_eq!(vote_balanced(&s, 2, None, &ok), 0.5);
        assert_eq!(mean_std(&[1.0, 3.0]), (2.0, 1.0));
    }
}
