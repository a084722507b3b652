//! Classification metrics: accuracy, balanced accuracy and the confusion matrix, with
//! scikit-learn's definitions; calibration (expected calibration error, Brier score) and the
//! area under the ROC curve.

/// `confusion[true][predicted]` counts.
pub fn confusion(truth: &[usize], predicted: &[usize], n_classes: usize) -> Vec<Vec<usize>> {
    let mut m = vec![vec![0; n_classes]; n_classes];
    for (&t, &p) in truth.iter().zip(predicted) {
        m[t][p] += 1;
    }
    m
}

/// Fraction of correct predictions (0 for no samples).
pub fn accuracy(truth: &[usize], predicted: &[usize]) -> f64 {
    if truth.is_empty() {
        return 0.0;
    }
    truth.iter().zip(predicted).filter(|(t, p)| t == p).count() as f64 / truth.len() as f64
}

/// Mean recall over the classes that occur in `truth` (sklearn's `balanced_accuracy_score`).
pub fn balanced_accuracy(truth: &[usize], predicted: &[usize], n_classes: usize) -> f64 {
    let m = confusion(truth, predicted, n_classes);
    let recalls: Vec<f64> = m
        .iter()
        .enumerate()
        .filter_map(|(i, row)| {
            let n: usize = row.iter().sum();
            (n > 0).then(|| row[i] as f64 / n as f64)
        })
        .collect();
    if recalls.is_empty() {
        0.0
    } else {
        recalls.iter().sum::<f64>() / recalls.len() as f64
    }
}

/// Bins of the expected calibration error (equal width over [0, 1]).
pub const ECE_BINS: usize = 10;

/// One bin of a reliability diagram: mean confidence, accuracy and count of its votes.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ReliabilityBin {
    pub confidence: f64,
    pub accuracy: f64,
    pub count: usize,
}

/// The non-empty bins of [`ECE_BINS`] equal-width bins of `confidence` (the top class's
/// probability; 1.0 falls in the last bin) with the accuracy of their predictions.
pub fn reliability(confidence: &[f64], correct: &[bool]) -> Vec<ReliabilityBin> {
    let mut sums = vec![(0.0, 0usize, 0usize); ECE_BINS];
    for (&c, &ok) in confidence.iter().zip(correct) {
        let b = ((c * ECE_BINS as f64) as usize).min(ECE_BINS - 1);
        sums[b].0 += c;
        sums[b].1 += ok as usize;
        sums[b].2 += 1;
    }
    sums.into_iter()
        .filter(|s| s.2 > 0)
        .map(|(c, hits, n)| ReliabilityBin {
            confidence: c / n as f64,
            accuracy: hits as f64 / n as f64,
            count: n,
        })
        .collect()
}

/// Expected calibration error (Guo et al. 2017): `Σ_b n_b / n · |acc_b − conf_b|` over
/// [`ECE_BINS`] equal-width bins of the top class's probability (0 for no samples).
pub fn ece(confidence: &[f64], correct: &[bool]) -> f64 {
    let n = confidence.len();
    if n == 0 {
        return 0.0;
    }
    reliability(confidence, correct)
        .iter()
        .map(|b| b.count as f64 / n as f64 * (b.accuracy - b.confidence).abs())
        .sum()
}

/// Multi-class Brier score: mean over samples of `Σ_i (p_i − [i = truth])²` (0 is perfect,
/// 2 the worst).
pub fn brier(distributions: &[Vec<f64>], truth: &[usize]) -> f64 {
    if truth.is_empty() {
        return 0.0;
    }
    distributions
        .iter()
        .zip(truth)
        .map(|(p, &t)| {
            p.iter()
                .enumerate()
                .map(|(i, &v)| (v - (i == t) as u8 as f64).powi(2))
                .sum::<f64>()
        })
        .sum::<f64>()
        / truth.len() as f64
}

/// Area under the ROC curve of a score that should be higher for `positive` than for
/// `negative` samples: the probability that a random positive scores above a random
/// negative, ties counting one half (Mann–Whitney; sklearn's `roc_auc_score`). NaN when
/// either side is empty.
pub fn auroc(positive: &[f64], negative: &[f64]) -> f64 {
    if positive.is_empty() || negative.is_empty() {
        return f64::NAN;
    }
    let mut all: Vec<(f64, bool)> = positive
        .iter()
        .map(|&s| (s, true))
        .chain(negative.iter().map(|&s| (s, false)))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Sum of the positives' mid-ranks.
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < all.len() {
        let mut j = i;
        while j < all.len() && all[j].0 == all[i].0 {
            j += 1;
        }
        let mid = (i + j + 1) as f64 / 2.0;
        rank_sum += mid * all[i..j].iter().filter(|x| x.1).count() as f64;
        i = j;
    }
    let (p, n) = (positive.len() as f64, negative.len() as f64);
    (rank_sum - p * (p + 1.0) / 2.0) / (p * n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_metrics_by_hand() {
        // Two votes at 0.95 (one right), two at 0.55 (both right):
        // bins 9 and 5: 0.5·|0.5 − 0.95| + 0.5·|1 − 0.55| = 0.45.
        let c = [0.95, 0.95, 0.55, 0.55];
        let ok = [true, false, true, true];
        assert!((ece(&c, &ok) - 0.45).abs() < 1e-12);
        assert_eq!(reliability(&c, &ok).len(), 2);
        assert!((ece(&[1.0], &[true])).abs() < 1e-12);
        // Brier: [0.8, 0.2] for class 0 → 0.04 + 0.04; [0.5, 0.5] for class 1 → 0.5.
        let b = brier(&[vec![0.8, 0.2], vec![0.5, 0.5]], &[0, 1]);
        assert!((b - (0.08 + 0.5) / 2.0).abs() < 1e-12);
    }

    #[test]
    fn auroc_matches_sklearn() {
        // sklearn: roc_auc_score([1,1,1,0,0], [0.9,0.4,0.4,0.4,0.1]) = 0.8333...
        let a = auroc(&[0.9, 0.4, 0.4], &[0.4, 0.1]);
        assert!((a - 5.0 / 6.0).abs() < 1e-12, "{a}");
        assert_eq!(auroc(&[1.0], &[0.0]), 1.0);
        assert_eq!(auroc(&[0.0], &[1.0]), 0.0);
        assert!(auroc(&[], &[1.0]).is_nan());
    }

    #[test]
    fn matches_sklearn() {
        // sklearn: y_true=[0,0,0,0,1,1,2], y_pred=[0,0,0,1,1,0,2]
        // accuracy_score = 5/7, balanced_accuracy_score = (3/4 + 1/2 + 1)/3 = 0.75
        let t = [0, 0, 0, 0, 1, 1, 2];
        let p = [0, 0, 0, 1, 1, 0, 2];
        assert!((accuracy(&t, &p) - 5.0 / 7.0).abs() < 1e-12);
        assert!((balanced_accuracy(&t, &p, 3) - 0.75).abs() < 1e-12);
        assert_eq!(
            confusion(&t, &p, 3),
            vec![vec![3, 1, 0], vec![1, 1, 0], vec![0, 0, 1]]
        );
    }

    #[test]
    fn absent_classes_do_not_count() {
        // class 2 never occurs in truth: sklearn averages recall over classes 0 and 1 only
        let t = [0, 1];
        let p = [0, 2];
        assert!((balanced_accuracy(&t, &p, 3) - 0.5).abs() < 1e-12);
    }
}
