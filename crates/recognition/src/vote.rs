//! The majority vote of paper eq. 6: `i* = argmax_i Σ_{t=1..T} p_t`.

use proprio_models::argmax;

use crate::RecognitionError;

/// Accumulates window probability distributions of one episode.
///
/// ```
/// use proprio_recognition::MajorityVote;
/// let mut v = MajorityVote::new(3);
/// v.add(&[0.6, 0.3, 0.1])?;
/// v.add(&[0.2, 0.7, 0.1])?;
/// v.add(&[0.1, 0.8, 0.1])?;
/// assert_eq!(v.prediction(), Some(1));
/// assert!((v.certainty() - 1.8 / 3.0).abs() < 1e-12);
/// assert!(v.add(&[0.5, 0.5]).is_err()); // two classes where the vote has three
/// # Ok::<(), proprio_recognition::RecognitionError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct MajorityVote {
    sums: Vec<f64>,
    count: usize,
}

impl MajorityVote {
    pub fn new(n_classes: usize) -> Self {
        MajorityVote {
            sums: vec![0.0; n_classes],
            count: 0,
        }
    }

    /// Adds one window's distribution `p_t`. A distribution of another length than the vote's
    /// classes, or with a value that is not a finite number, is an error and leaves the vote
    /// as it was.
    pub fn add(&mut self, p: &[f64]) -> Result<(), RecognitionError> {
        if p.len() != self.sums.len() {
            return Err(RecognitionError::Mismatch(format!(
                "a window's distribution has {} classes, the vote {}",
                p.len(),
                self.sums.len()
            )));
        }
        if let Some(k) = p.iter().position(|x| !x.is_finite()) {
            return Err(RecognitionError::Mismatch(format!(
                "a window's probability of class {k} is {}, not a finite number",
                p[k]
            )));
        }
        for (s, &x) in self.sums.iter_mut().zip(p) {
            *s += x;
        }
        self.count += 1;
        Ok(())
    }

    /// Number of windows `T` so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The class with the largest sum, or `None` before the first window.
    pub fn prediction(&self) -> Option<usize> {
        (self.count > 0).then(|| argmax(&self.sums))
    }

    /// The top sum divided by `T` (0 before the first window): the mean probability of the
    /// predicted class.
    pub fn certainty(&self) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        self.sums[argmax(&self.sums)] / self.count as f64
    }

    /// The accumulated distribution `Σ p_t / T`.
    pub fn distribution(&self) -> Vec<f64> {
        let t = self.count.max(1) as f64;
        self.sums.iter().map(|s| s / t).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_not_counts_decide() {
        // Two windows weakly for class 0, one strongly for class 1: the sum picks 1
        // (0.4+0.4+0.0 = 0.8 vs 0.35+0.35+1.0 = 1.7), a count of argmaxes would pick 0.
        let mut v = MajorityVote::new(3);
        v.add(&[0.4, 0.35, 0.25]).unwrap();
        v.add(&[0.4, 0.35, 0.25]).unwrap();
        v.add(&[0.0, 1.0, 0.0]).unwrap();
        assert_eq!(v.prediction(), Some(1));
        assert!((v.certainty() - 1.7 / 3.0).abs() < 1e-12);
        let d = v.distribution();
        assert!((d.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn empty_vote_has_no_prediction() {
        let v = MajorityVote::new(2);
        assert_eq!(v.prediction(), None);
        assert_eq!(v.certainty(), 0.0);
    }

    #[test]
    fn bad_distributions_are_errors_and_change_nothing() {
        let mut v = MajorityVote::new(2);
        v.add(&[0.7, 0.3]).unwrap();
        let before = v.clone();
        let e = v.add(&[0.2, 0.3, 0.5]).unwrap_err().to_string();
        assert!(e.contains("3 classes") && e.contains("the vote 2"), "{e}");
        let e = v.add(&[f64::NAN, 1.0]).unwrap_err().to_string();
        assert!(e.contains("class 0") && e.contains("NaN"), "{e}");
        assert_eq!(v, before);
    }
}
