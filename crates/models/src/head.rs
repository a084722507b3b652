//! The classifier head that MiniRocket and MultiRocket-Hydra share: a ridge classifier with
//! leave-one-out `α` ([`crate::ridge`]) on standardised features, and probabilities
//! `softmax(β s)` of its scores `s`, `β` fitted on the ridge's closed-form
//! leave-one-episode-out scores (the module documentation of `minirocket.rs` says why).
//!
//! What each model does before the head (its transform, its scaling) stays in its module;
//! here are the training windows the ridge may use, the memory bound, the fit, the scores and
//! the softmax, and the checks of a decoded head.

use std::borrow::Cow;

use proprio_data::Windows;
use serde::{Deserialize, Serialize};

use crate::ridge::{fit_inverse_temperature, ridge_classifier_cv};
use crate::{ModelError, TrainingSet};

/// Bounds of the fitted inverse temperature (scores are in units of the `±1` targets).
const BETA_BOUNDS: (f64, f64) = (0.01, 100.0);
/// Estimated memory above which training is refused with advice rather than attempted.
const MAX_TRAIN_BYTES: f64 = 12.0 * (1u64 << 30) as f64;

/// The training windows the ridge sees: those of classes of weight > 0 (a ridge weight must
/// be > 0). An error names what to fix when none are left or all are of one class.
pub(crate) fn ridge_windows<'a>(
    data: &TrainingSet<'a>,
    model: &str,
) -> Result<Cow<'a, Windows>, ModelError> {
    let all = data.windows;
    let keep: Vec<usize> = (0..all.len())
        .filter(|&i| data.weight_of(i) > 0.0)
        .collect();
    let windows = if keep.len() == all.len() {
        Cow::Borrowed(all)
    } else {
        Cow::Owned(all.select(&keep))
    };
    if windows.is_empty() {
        return Err(ModelError::Data(
            "every training window has class weight 0".into(),
        ));
    }
    let first = windows.labels[0];
    if windows.labels.iter().all(|&l| l == first) {
        return Err(ModelError::Data(format!(
            "all {} training windows are of class {first}: {model}'s ridge classifier needs windows of at least two classes \
             (add episodes of another object)",
            windows.len()
        )));
    }
    Ok(windows)
}

/// Refuses a ridge on `n` windows of `p` features whose estimated memory is too large, with
/// advice.
pub(crate) fn check_memory(model: &str, n: usize, p: usize) -> Result<(), ModelError> {
    let small = n.min(p) as f64;
    let bytes = n as f64 * p as f64 * if n > p { 20.0 } else { 12.0 } + 3.0 * 8.0 * small * small;
    if bytes > MAX_TRAIN_BYTES {
        return Err(ModelError::Data(format!(
            "{model} on {n} training windows of {p} features would need about {:.0} GiB for its ridge classifier: \
             train on fewer windows (a larger --stride) or fewer features",
            bytes / (1u64 << 30) as f64
        )));
    }
    Ok(())
}

/// A fitted ridge with its softmax temperature. Its fields serialize in this order (postcard
/// writes a nested struct as its fields in sequence, so a model that held these five fields
/// itself reads the same bytes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct SoftmaxRidge {
    /// Classes present in training: the ridge's columns, increasing.
    pub classes: Vec<usize>,
    /// `k × p` row-major.
    pub coef: Vec<f64>,
    pub intercept: Vec<f64>,
    /// The chosen regularisation.
    pub alpha: f64,
    /// Inverse temperature of the softmax.
    pub beta: f64,
}

impl SoftmaxRidge {
    /// Fits on `x`, `n` standardised rows of `p` features (consumed), for `windows`' labels and
    /// episodes (the groups of the held-out scores), with the class weights as sample weights.
    pub fn fit(
        x: Vec<f64>,
        n: usize,
        p: usize,
        windows: &Windows,
        class_weight: Option<&[f64]>,
        alphas: &[f64],
    ) -> Result<SoftmaxRidge, ModelError> {
        let weights: Vec<f64> = (0..n)
            .map(|i| class_weight.map_or(1.0, |cw| cw[windows.labels[i]]))
            .collect();
        let ridge = ridge_classifier_cv(
            x,
            n,
            p,
            &windows.labels,
            class_weight.map(|_| &weights[..]),
            Some(&windows.episodes),
            alphas,
        )?;
        let k = ridge.classes.len();
        let col: Vec<usize> = windows
            .labels
            .iter()
            .map(|l| ridge.classes.binary_search(l).expect("present class"))
            .collect();
        let beta = fit_inverse_temperature(&ridge.held_out, k, &col, &weights, BETA_BOUNDS);
        Ok(SoftmaxRidge {
            classes: ridge.classes,
            coef: ridge.coef,
            intercept: ridge.intercept,
            alpha: ridge.alpha,
            beta,
        })
    }

    /// Number of features.
    pub fn n_features(&self) -> usize {
        self.coef.len() / self.classes.len().max(1)
    }

    /// Folds a standardisation `(f_j - mean_j) / scale_j` of the features `from..from +
    /// mean.len()` into the weights: the scores then read those features unscaled.
    pub fn fold(&mut self, from: usize, mean: &[f64], scale: &[f64]) {
        let p = self.n_features();
        for c in 0..self.classes.len() {
            for (j, (m, s)) in mean.iter().zip(scale).enumerate() {
                let v = self.coef[c * p + from + j] / s;
                self.coef[c * p + from + j] = v;
                self.intercept[c] -= v * m;
            }
        }
    }

    /// The scores of `f32` features into `out` (`k`).
    pub fn scores_f32(&self, f: &[f32], out: &mut [f64]) {
        let p = f.len();
        for (c, o) in out.iter_mut().enumerate() {
            *o = self.intercept[c] + dot_f32(f, &self.coef[c * p..(c + 1) * p]);
        }
    }

    /// `softmax(β s)` of the scores `s` (overwritten) into `row` (one column per class of the
    /// model; classes absent in training keep 0).
    pub fn softmax_into(&self, s: &mut [f64], row: &mut [f64]) {
        let mx = s.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        let mut z = 0.0;
        for v in s.iter_mut() {
            *v = (self.beta * (*v - mx)).exp();
            z += *v;
        }
        for (c, &v) in self.classes.iter().zip(s.iter()) {
            row[*c] = v / z;
        }
    }

    /// Checks a decoded head against `n_classes` and `p` features.
    pub fn validate(&self, n_classes: usize, p: usize) -> Result<(), String> {
        let k = self.classes.len();
        let classes_ok = k >= 2
            && self.classes.windows(2).all(|c| c[0] < c[1])
            && self.classes.iter().all(|&c| c < n_classes);
        if !classes_ok {
            return Err("classes out of order or out of range".into());
        }
        if self.coef.len() != k * p
            || self.intercept.len() != k
            || self
                .coef
                .iter()
                .chain(&self.intercept)
                .any(|v| !v.is_finite())
            || !(self.beta.is_finite() && self.beta > 0.0)
            || !(self.alpha.is_finite() && self.alpha > 0.0)
        {
            return Err("ridge weights do not fit the features or are not finite".into());
        }
        Ok(())
    }
}

/// `Σ f_j w_j` in `f64`, in 4 independent lanes.
#[inline]
pub(crate) fn dot_f32(f: &[f32], w: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (fc, wc) = (f.chunks_exact(4), w.chunks_exact(4));
    let (fr, wr) = (fc.remainder(), wc.remainder());
    for (a, b) in fc.zip(wc) {
        for l in 0..4 {
            acc[l] += f64::from(a[l]) * b[l];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (a, b) in fr.iter().zip(wr) {
        s += f64::from(*a) * b;
    }
    s
}
