//! MultiRocket-Hydra: aeon's `MultiRocketHydraClassifier` (Dempster, Schmidt and Webb 2023),
//! not one of the paper's classifiers (kind `multirocket-hydra`).
//!
//! The features of [`HydraTransform`] scaled by [`SparseScaler`], then those of
//! [`MultiRocketTransform`] standardised (scikit-learn's `StandardScaler`), concatenated in
//! that order; then MiniRocket's head (`head.rs`): a ridge classifier with leave-one-out `α`
//! from `logspace(-3, 3, 10)`, and `softmax(β s)` of its scores with `β` fitted on the ridge's
//! leave-one-episode-out scores. The MultiRocket standardisation and Hydra's `1 / σ` are folded
//! into the ridge's weights; Hydra's mean stays, since it applies only where a feature is
//! non-zero.
//!
//! Defaults are aeon's: MultiRocket with `n_kernels = 6250` (49,728 features) and at most 32
//! dilations per kernel, Hydra with `k = 8` kernels per group, `g = 64` groups and at most 8
//! channels per group (1,024 features per dilation). Windows need at least 10 time steps (the
//! first differences' kernels span 9).

use proprio_data::Windows;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::head::{check_memory, ridge_windows, SoftmaxRidge};
use crate::hydra::HydraScratch;
use crate::multirocket::{check_steps, MultiScratch};
use crate::ridge::{default_alphas, Standardizer};
use crate::{
    assert_input_shape, check_input_shape, Classifier, HydraTransform, ModelError,
    MultiRocketTransform, SparseScaler, TimeSteps, Trainer, TrainingSet,
};

/// Unchecked hyper-parameters of [`MultiRocketHydra`]; [`MultiRocketHydraParams::check`]
/// validates them.
///
/// | parameter | default (aeon's) |
/// | --- | --- |
/// | `n_kernels` | 6,250 MultiRocket features asked per representation (84 · 74 used) |
/// | `max_dilations` | 32 (per kernel) |
/// | `hydra_kernels` | 8 per group |
/// | `hydra_groups` | 64 per dilation |
/// | `hydra_max_channels` | 8 per group |
/// | `alphas` | `logspace(-3, 3, 10)` |
///
/// ```
/// use proprio_data::Windows;
/// use proprio_models::{Classifier, MultiRocketHydra, Trainer, TrainingSet};
///
/// let mut windows = Windows::new(20, 1);
/// for i in 0..12 {
///     let up = i % 2 == 0;
///     let x: Vec<f32> = (0..20)
///         .map(|t| if up { t as f32 } else { -(t as f32) } + (i as f32 * t as f32).sin())
///         .collect();
///     windows.push(&x, usize::from(up), i, 0);
/// }
/// let trainer = MultiRocketHydra::params().n_kernels(840).hydra_groups(8).check().unwrap();
/// let data = TrainingSet { windows: &windows, n_classes: 2, class_weight: None, seed: 0 };
/// let model = trainer.fit(&data).unwrap();
/// assert_eq!(model.score(&windows), 1.0);
/// assert!(MultiRocketHydra::params().hydra_kernels(0).check().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct MultiRocketHydraParams {
    n_kernels: usize,
    max_dilations: usize,
    hydra_kernels: usize,
    hydra_groups: usize,
    hydra_max_channels: usize,
    alphas: Vec<f64>,
}

impl Default for MultiRocketHydraParams {
    fn default() -> Self {
        MultiRocketHydraParams {
            n_kernels: 6_250,
            max_dilations: 32,
            hydra_kernels: 8,
            hydra_groups: 64,
            hydra_max_channels: 8,
            alphas: default_alphas(),
        }
    }
}

impl MultiRocketHydraParams {
    /// MultiRocket: features asked per representation, at least 84 (aeon's `n_kernels`).
    pub fn n_kernels(mut self, n: usize) -> Self {
        self.n_kernels = n;
        self
    }
    /// MultiRocket: most dilations per kernel, at least 1.
    pub fn max_dilations(mut self, n: usize) -> Self {
        self.max_dilations = n;
        self
    }
    /// Hydra: kernels per group, at least 1 (aeon's `n_kernels` of Hydra).
    pub fn hydra_kernels(mut self, n: usize) -> Self {
        self.hydra_kernels = n;
        self
    }
    /// Hydra: groups per dilation, at least 1 (aeon's `n_groups`).
    pub fn hydra_groups(mut self, n: usize) -> Self {
        self.hydra_groups = n;
        self
    }
    /// Hydra: most channels summed per group, at least 2.
    pub fn hydra_max_channels(mut self, n: usize) -> Self {
        self.hydra_max_channels = n;
        self
    }
    /// The ridge's `α` grid, positive values.
    pub fn alphas(mut self, a: Vec<f64>) -> Self {
        self.alphas = a;
        self
    }
    /// See [`MultiRocketHydraParams::n_kernels`].
    pub fn get_n_kernels(&self) -> usize {
        self.n_kernels
    }
    /// See [`MultiRocketHydraParams::max_dilations`].
    pub fn get_max_dilations(&self) -> usize {
        self.max_dilations
    }
    /// See [`MultiRocketHydraParams::hydra_kernels`].
    pub fn get_hydra_kernels(&self) -> usize {
        self.hydra_kernels
    }
    /// See [`MultiRocketHydraParams::hydra_groups`].
    pub fn get_hydra_groups(&self) -> usize {
        self.hydra_groups
    }

    /// Validates the parameters; the error names the offending parameter.
    pub fn check(self) -> Result<MultiRocketHydraValidParams, ModelError> {
        let bad = |m: String| Err(ModelError::InvalidParams(m));
        if !(84..=1_000_000).contains(&self.n_kernels) {
            return bad(format!(
                "n_kernels (MultiRocket) must be between 84 and 1,000,000, got {}",
                self.n_kernels
            ));
        }
        if self.max_dilations == 0 {
            return bad("max_dilations must be at least 1, got 0".into());
        }
        if !(1..=256).contains(&self.hydra_kernels) {
            return bad(format!(
                "hydra_kernels must be between 1 and 256, got {}",
                self.hydra_kernels
            ));
        }
        if !(1..=4096).contains(&self.hydra_groups) {
            return bad(format!(
                "hydra_groups must be between 1 and 4,096, got {}",
                self.hydra_groups
            ));
        }
        if self.hydra_max_channels < 2 {
            return bad(format!(
                "hydra_max_channels must be at least 2, got {}",
                self.hydra_max_channels
            ));
        }
        if self.alphas.is_empty() || self.alphas.iter().any(|a| !(a.is_finite() && *a > 0.0)) {
            return bad(format!(
                "alphas must be finite numbers > 0, at least one, got {:?}",
                self.alphas
            ));
        }
        Ok(MultiRocketHydraValidParams(self))
    }
}

/// Validated [`MultiRocketHydraParams`]: a [`Trainer`] of kind `"multirocket-hydra"`.
#[derive(Debug, Clone, PartialEq)]
pub struct MultiRocketHydraValidParams(MultiRocketHydraParams);

impl MultiRocketHydraValidParams {
    /// The validated parameters.
    pub fn params(&self) -> &MultiRocketHydraParams {
        &self.0
    }

    /// Fits both transforms, the scalers, the ridge and the temperature; [`Trainer::fit`]
    /// boxes the result.
    pub fn fit_multirocket_hydra(
        &self,
        data: &TrainingSet<'_>,
    ) -> Result<MultiRocketHydra, ModelError> {
        let p = &self.0;
        check_steps(data.windows)?;
        crate::minirocket::check_windows(data.windows)?;
        data.validate()?;
        let windows = ridge_windows(data, "MultiRocket-Hydra")?;
        let windows = windows.as_ref();
        let (n, w, c) = (windows.len(), windows.w, windows.c);
        let hydra = HydraTransform::fit(
            w,
            c,
            p.hydra_kernels,
            p.hydra_groups,
            p.hydra_max_channels,
            data.seed,
        )?;
        let pm_asked = 8 * 84 * (p.n_kernels / 84);
        check_memory("MultiRocket-Hydra", n, hydra.n_features() + pm_asked)?;
        let multirocket =
            MultiRocketTransform::fit(windows, p.n_kernels, p.max_dilations, data.seed)?;
        let (ph, pm) = (hydra.n_features(), multirocket.n_features());
        let pf = ph + pm;
        let fh = hydra.transform(windows)?;
        let sparse = SparseScaler::fit(&fh, n, ph);
        let fm = multirocket.transform(windows)?;
        let standard = Standardizer::fit(&fm, n, pm);
        let mut x = vec![0.0f64; n * pf];
        x.par_chunks_mut(pf)
            .zip(fh.par_chunks(ph).zip(fm.par_chunks(pm)))
            .for_each(|(row, (h, m))| {
                let (xh, xm) = row.split_at_mut(ph);
                for (j, (o, &v)) in xh.iter_mut().zip(h).enumerate() {
                    *o = sparse.apply_one(j, v);
                }
                for (j, (o, &v)) in xm.iter_mut().zip(m).enumerate() {
                    *o = (f64::from(v) - standard.mean[j]) / standard.scale[j];
                }
            });
        drop((fh, fm));
        let mut head = SoftmaxRidge::fit(x, n, pf, windows, data.class_weight, &p.alphas)?;
        // Hydra: coef_j (s_j - μ_j) / σ_j where s_j ≠ 0; only 1 / σ folds in.
        head.fold(0, &vec![0.0; ph], &sparse.scale);
        head.fold(ph, &standard.mean, &standard.scale);
        Ok(MultiRocketHydra {
            n_classes: data.n_classes,
            hydra,
            hydra_mean: sparse.mean,
            multirocket,
            head,
        })
    }
}

impl Trainer for MultiRocketHydraValidParams {
    fn kind(&self) -> &'static str {
        "multirocket-hydra"
    }
    fn fit(&self, data: &TrainingSet<'_>) -> Result<Box<dyn Classifier>, ModelError> {
        Ok(Box::new(self.fit_multirocket_hydra(data)?))
    }
    fn needs_time_steps(&self) -> Option<TimeSteps> {
        Some(TimeSteps {
            reason: "multirocket-hydra convolves each window along its time steps".into(),
            unless: None,
        })
    }
}

/// A fitted MultiRocket-Hydra classifier (see [`MultiRocketHydraParams`] and the module
/// documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MultiRocketHydra {
    n_classes: usize,
    hydra: HydraTransform,
    /// The sparse scaler's means of Hydra's features (its `1 / σ` is in the weights).
    hydra_mean: Vec<f64>,
    multirocket: MultiRocketTransform,
    /// Weights over `[Hydra, MultiRocket]` features, scalings folded in.
    head: SoftmaxRidge,
}

/// Format version stored in front of the serialized model.
const FORMAT_VERSION: u32 = 1;

/// Work buffers of one window.
struct Work {
    hydra: HydraScratch,
    multi: MultiScratch,
    fh: Vec<f32>,
    fm: Vec<f32>,
    scores: Vec<f64>,
}

impl MultiRocketHydra {
    /// Default (aeon's) hyper-parameters, to adjust and [`MultiRocketHydraParams::check`].
    pub fn params() -> MultiRocketHydraParams {
        MultiRocketHydraParams::default()
    }

    /// The fitted Hydra transform.
    pub fn hydra(&self) -> &HydraTransform {
        &self.hydra
    }
    /// The fitted MultiRocket transform.
    pub fn multirocket(&self) -> &MultiRocketTransform {
        &self.multirocket
    }
    /// The ridge's chosen regularisation.
    pub fn alpha(&self) -> f64 {
        self.head.alpha
    }
    /// The fitted inverse temperature `β` of `softmax(β s)`.
    pub fn inverse_temperature(&self) -> f64 {
        self.head.beta
    }

    fn work(&self) -> Work {
        Work {
            hydra: self.hydra.scratch(),
            multi: self.multirocket.scratch(),
            fh: vec![0.0; self.hydra.n_features()],
            fm: vec![0.0; self.multirocket.n_features()],
            scores: vec![0.0; self.head.classes.len()],
        }
    }

    /// One window's ridge scores into `s.scores`.
    fn scores(&self, x: &[f32], s: &mut Work) {
        self.hydra.transform_window(x, &mut s.fh, &mut s.hydra);
        self.multirocket
            .transform_window(x, &mut s.fm, &mut s.multi);
        let (ph, pm) = (s.fh.len(), s.fm.len());
        let p = ph + pm;
        for (c, o) in s.scores.iter_mut().enumerate() {
            let coef = &self.head.coef[c * p..(c + 1) * p];
            let mut h = 0.0;
            for ((&v, &m), &w) in s.fh.iter().zip(&self.hydra_mean).zip(&coef[..ph]) {
                let r = f64::from(v.max(0.0).sqrt());
                if r != 0.0 {
                    h += w * (r - m);
                }
            }
            *o = self.head.intercept[c] + h + crate::head::dot_f32(&s.fm, &coef[ph..]);
        }
    }

    /// Ridge scores (`windows.len() × k`, the present classes in increasing order).
    pub fn decision_function(&self, windows: &Windows) -> Result<Vec<f64>, ModelError> {
        check_input_shape("MultiRocket-Hydra", self.input_shape(), windows)?;
        let k = self.head.classes.len();
        let mut out = vec![0.0; windows.len() * k];
        out.par_chunks_mut(k)
            .zip(windows.data.par_chunks(windows.dim()))
            .for_each_init(
                || self.work(),
                |s, (o, x)| {
                    self.scores(x, s);
                    o.copy_from_slice(&s.scores);
                },
            );
        Ok(out)
    }

    /// Reads a model written by [`Classifier::to_bytes`], checking that it is well formed.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let corrupt = |m: String| ModelError::Corrupt(format!("multirocket-hydra: {m}"));
        let ((version, model), rest): ((u32, MultiRocketHydra), _) =
            postcard::take_from_bytes(bytes).map_err(|e| corrupt(e.to_string()))?;
        if version != FORMAT_VERSION {
            return Err(corrupt(format!(
                "format version {version}, expected {FORMAT_VERSION}"
            )));
        }
        if !rest.is_empty() {
            return Err(corrupt(format!("{} trailing bytes", rest.len())));
        }
        model.hydra.validate().map_err(corrupt)?;
        model.multirocket.validate().map_err(corrupt)?;
        if model.hydra.input_shape() != model.multirocket.input_shape() {
            return Err(corrupt("the two transforms read other windows".into()));
        }
        if model.hydra_mean.len() != model.hydra.n_features()
            || model.hydra_mean.iter().any(|v| !v.is_finite())
        {
            return Err(corrupt("Hydra's means do not fit its features".into()));
        }
        let p = model.hydra.n_features() + model.multirocket.n_features();
        model.head.validate(model.n_classes, p).map_err(corrupt)?;
        Ok(model)
    }
}

impl Classifier for MultiRocketHydra {
    fn kind(&self) -> &'static str {
        "multirocket-hydra"
    }
    fn n_classes(&self) -> usize {
        self.n_classes
    }
    fn input_shape(&self) -> (usize, usize) {
        self.multirocket.input_shape()
    }
    fn predict_proba(&self, windows: &Windows) -> Vec<f64> {
        assert_input_shape(self.kind(), self.input_shape(), windows);
        let m = self.n_classes;
        let mut out = vec![0.0; windows.len() * m];
        out.par_chunks_mut(m)
            .zip(windows.data.par_chunks(windows.dim()))
            .for_each_init(
                || self.work(),
                |s, (row, x)| {
                    self.scores(x, s);
                    self.head.softmax_into(&mut s.scores, row);
                },
            );
        out
    }
    fn to_bytes(&self) -> Vec<u8> {
        postcard::to_stdvec(&(FORMAT_VERSION, self)).expect("serializing to memory cannot fail")
    }
}
