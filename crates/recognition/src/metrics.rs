//! Classification metrics: accuracy, balanced accuracy and the confusion matrix, with
//! scikit-learn's definitions.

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

#[cfg(test)]
mod tests {
    use super::*;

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
