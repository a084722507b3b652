//! RBF C-SVC with LIBSVM semantics (through the pure-Rust `libsvm-rs`), configured as
//! scikit-learn's `SVC(C=1, gamma="scale", probability=True)`.
//!
//! Multi-class is one-vs-one; probabilities are LIBSVM's `-b 1`: a Platt sigmoid per pair of
//! classes, fitted on the decision values of an internal 5-fold cross-validation, then coupled
//! pairwise (Wu, Lin and Weng 2004).
//!
//! We drive `libsvm-rs`'s solver per pair of classes rather than calling its multi-class
//! `svm_train` with `probability`, for three reasons:
//!
//! * Determinism: `libsvm-rs` shuffles the Platt cross-validation with a process-wide replica
//!   of libc `rand()` that is seeded once and cannot be reseeded, so two fits in one process (or
//!   concurrent fits) would see different folds. We draw the folds from a ChaCha stream of the
//!   training seed and the pair index instead, otherwise exactly as
//!   `svm_binary_svc_probability`.
//! * Speed: the RBF kernel matrix is computed once, with dense vectorised dot products, and
//!   handed to the solver in LIBSVM's precomputed-kernel format; LIBSVM would recompute sparse
//!   dot products for each of the `k(k-1)/2` pair problems and 5 folds of each (about 10×
//!   faster on OpenHand windows). Above `GRAM_MAX_WINDOWS` (12,000) windows LIBSVM computes the
//!   kernel itself.
//! * Parallelism: pairs and folds are trained concurrently on rayon.
//!
//! The binary models are assembled into the multi-class model `svm_train` returns (a test
//! checks equality with `svm_train` on the path without the kernel matrix).

use libsvm_rs::predict::predict_values;
use libsvm_rs::probability::{multiclass_probability, sigmoid_predict, sigmoid_train};
use libsvm_rs::train::svm_train;
use libsvm_rs::{KernelType, SvmModel, SvmNode, SvmParameter, SvmProblem, SvmType};
use proprio_data::Windows;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::linalg::dot;
use crate::{assert_input_shape, Classifier, ModelError, Trainer, TrainingSet};

/// The RBF kernel width `γ` of `exp(-γ‖x - y‖²)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Gamma {
    /// scikit-learn's default: `1 / (n_features · Var(X))` over all training values
    /// (1 when the training values are constant).
    Scale,
    /// `1 / n_features` (LIBSVM's default).
    Auto,
    /// A fixed positive value.
    Value(f64),
}

impl std::str::FromStr for Gamma {
    type Err = String;
    /// `scale`, `auto` or a positive number.
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "scale" => Ok(Gamma::Scale),
            "auto" => Ok(Gamma::Auto),
            g => match g.parse::<f64>() {
                Ok(v) if v.is_finite() && v > 0.0 => Ok(Gamma::Value(v)),
                _ => Err(format!(
                    "gamma `{g}`: expected scale, auto or a positive number"
                )),
            },
        }
    }
}

impl std::fmt::Display for Gamma {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Gamma::Scale => f.write_str("scale"),
            Gamma::Auto => f.write_str("auto"),
            Gamma::Value(v) => write!(f, "{v}"),
        }
    }
}

/// Unchecked hyper-parameters of an [`Svm`]; [`SvmParams::check`] validates them.
///
/// Defaults are scikit-learn's `SVC(probability=True)`:
///
/// | parameter | default |
/// | --- | --- |
/// | `c` | 1.0 |
/// | `gamma` | [`Gamma::Scale`] |
/// | `tol` | 1e-3 (LIBSVM's `-e`) |
/// | `cache_mb` | 200 (kernel cache per solver, MiB) |
/// | `shrinking` | `true` |
/// | `probability` | `true` (Platt scaling; `false`: one-vs-one votes as probabilities) |
///
/// Class weights of the [`TrainingSet`] multiply `C` per class (`-wi`).
///
/// ```
/// use proprio_data::Windows;
/// use proprio_models::{Classifier, Gamma, Svm, Trainer, TrainingSet};
///
/// let params = Svm::params();
/// assert_eq!(params.get_c(), 1.0);
/// assert_eq!(params.get_gamma(), Gamma::Scale);
/// assert_eq!(params.get_tol(), 1e-3);
/// assert!(params.get_probability());
///
/// let mut windows = Windows::new(1, 1);
/// for i in 0..40 {
///     let x = i as f32 / 4.0 - 5.0;
///     windows.push(&[x], usize::from(x > 0.0), i, 0);
/// }
/// let trainer = Svm::params().c(10.0).check().unwrap();
/// let data = TrainingSet { windows: &windows, n_classes: 2, class_weight: None, seed: 0 };
/// let model = trainer.fit(&data).unwrap();
/// assert!(model.score(&windows) > 0.9);
/// assert!(Svm::params().c(0.0).check().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SvmParams {
    c: f64,
    gamma: Gamma,
    tol: f64,
    cache_mb: f64,
    shrinking: bool,
    probability: bool,
}

impl Default for SvmParams {
    fn default() -> Self {
        SvmParams {
            c: 1.0,
            gamma: Gamma::Scale,
            tol: 1e-3,
            cache_mb: 200.0,
            shrinking: true,
            probability: true,
        }
    }
}

impl SvmParams {
    /// Regularisation `C > 0`.
    pub fn c(mut self, c: f64) -> Self {
        self.c = c;
        self
    }
    /// RBF kernel width.
    pub fn gamma(mut self, g: Gamma) -> Self {
        self.gamma = g;
        self
    }
    /// Stopping tolerance of the solver, `> 0`.
    pub fn tol(mut self, tol: f64) -> Self {
        self.tol = tol;
        self
    }
    /// Kernel cache size in MiB, `> 0`.
    pub fn cache_mb(mut self, mb: f64) -> Self {
        self.cache_mb = mb;
        self
    }
    /// LIBSVM's shrinking heuristic.
    pub fn shrinking(mut self, s: bool) -> Self {
        self.shrinking = s;
        self
    }
    /// Platt-scaled probabilities (about 5× the training time, as in LIBSVM).
    pub fn probability(mut self, p: bool) -> Self {
        self.probability = p;
        self
    }

    /// See [`SvmParams::c`].
    pub fn get_c(&self) -> f64 {
        self.c
    }
    /// See [`SvmParams::gamma`].
    pub fn get_gamma(&self) -> Gamma {
        self.gamma
    }
    /// See [`SvmParams::tol`].
    pub fn get_tol(&self) -> f64 {
        self.tol
    }
    /// See [`SvmParams::cache_mb`].
    pub fn get_cache_mb(&self) -> f64 {
        self.cache_mb
    }
    /// See [`SvmParams::shrinking`].
    pub fn get_shrinking(&self) -> bool {
        self.shrinking
    }
    /// See [`SvmParams::probability`].
    pub fn get_probability(&self) -> bool {
        self.probability
    }

    /// Validates the parameters; the error names the offending parameter.
    pub fn check(self) -> Result<SvmValidParams, ModelError> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ModelError::InvalidParams(format!(
                    "{name} must be a finite number > 0, got {v}"
                )))
            }
        };
        positive("c", self.c)?;
        positive("tol", self.tol)?;
        positive("cache_mb", self.cache_mb)?;
        if let Gamma::Value(g) = self.gamma {
            positive("gamma", g)?;
        }
        Ok(SvmValidParams(self, true))
    }
}

/// Validated [`SvmParams`]: a [`Trainer`] of kind `"svm"`.
#[derive(Debug, Clone, PartialEq)]
pub struct SvmValidParams(SvmParams, bool);

/// Number of folds of LIBSVM's probability cross-validation.
const PLATT_FOLDS: usize = 5;

impl SvmValidParams {
    /// The validated parameters.
    pub fn params(&self) -> &SvmParams {
        &self.0
    }

    /// Without the precomputed kernel matrix (LIBSVM computes every kernel value itself): the
    /// reference path of the tests.
    #[cfg(test)]
    fn without_gram(mut self) -> Self {
        self.1 = false;
        self
    }

    /// Fits an SVM; [`Trainer::fit`] boxes the result.
    pub fn fit_svm(&self, data: &TrainingSet<'_>) -> Result<Svm, ModelError> {
        data.validate()?;
        let p = &self.0;
        let win = data.windows;
        let d = win.dim();
        if d == 0 {
            return Err(ModelError::Data("windows have no features".into()));
        }
        if d > i32::MAX as usize - 1 || data.n_classes > i32::MAX as usize {
            return Err(ModelError::Data(
                "too many features or classes for LIBSVM".into(),
            ));
        }
        let gamma = match p.gamma {
            Gamma::Value(g) => g,
            Gamma::Auto => 1.0 / d as f64,
            Gamma::Scale => {
                let var = variance(&win.data);
                if var > 0.0 {
                    1.0 / (d as f64 * var)
                } else {
                    1.0
                }
            }
        };
        // Windows of a zero-weight class would get C = 0, which LIBSVM cannot solve: such a
        // class is left out of training (its probability is then 0).
        let keep: Vec<usize> = (0..win.len())
            .filter(|&i| data.weight_of(i) > 0.0)
            .collect();
        if keep.is_empty() {
            return Err(ModelError::Data(
                "every training window has class weight 0".into(),
            ));
        }
        let problem = SvmProblem {
            labels: keep.iter().map(|&i| win.labels[i] as f64).collect(),
            instances: keep.iter().map(|&i| to_nodes(win.get(i))).collect(),
        };
        let present = present_classes(&problem.labels);
        if present.len() == 1 {
            return Ok(Svm::new(
                data.n_classes,
                win.w,
                win.c,
                Inner::Constant(present[0]),
            ));
        }
        let weight = match data.class_weight {
            Some(cw) => present
                .iter()
                .map(|&k| (k as i32, cw[k]))
                .filter(|&(_, w)| w != 1.0)
                .collect(),
            None => Vec::new(),
        };
        let param = SvmParameter {
            svm_type: SvmType::CSvc,
            kernel_type: KernelType::Rbf,
            gamma,
            c: p.c,
            eps: p.tol,
            cache_size: p.cache_mb,
            shrinking: p.shrinking,
            probability: false,
            weight,
            ..SvmParameter::default()
        };
        param
            .validate()
            .map_err(|e| ModelError::InvalidParams(e.to_string()))?;
        libsvm_rs::set_quiet(true);
        let gram = (keep.len() <= GRAM_MAX_WINDOWS && self.1).then(|| {
            let x: Vec<&[f32]> = keep.iter().map(|&i| win.get(i)).collect();
            Gram::new(&x, gamma)
        });
        let model = train_one_vs_one(
            &problem,
            &param,
            &present,
            gram.as_ref(),
            p.probability,
            data.seed,
        );
        Ok(Svm::new(
            data.n_classes,
            win.w,
            win.c,
            Inner::Model(Box::new(model)),
        ))
    }
}

/// Largest training set whose kernel matrix is precomputed (`n² · 8` bytes: 1.2 GB here);
/// larger sets let LIBSVM compute kernel values itself, with its cache.
const GRAM_MAX_WINDOWS: usize = 12_000;

/// The RBF kernel matrix of the training windows, computed once with dense, vectorised dot
/// products: LIBSVM's own kernel evaluates sparse dot products again for every one of the
/// `k(k-1)/2` pair problems and the 5 Platt folds of each, which dominated the training time.
struct Gram {
    n: usize,
    k: Vec<f64>,
}

impl Gram {
    fn new(x: &[&[f32]], gamma: f64) -> Gram {
        let n = x.len();
        let xs: Vec<Vec<f64>> = x
            .iter()
            .map(|r| r.iter().map(|&v| f64::from(v)).collect())
            .collect();
        let sq: Vec<f64> = xs.iter().map(|r| dot(r, r)).collect();
        let mut k = vec![0.0; n * n];
        // Upper triangle by rows in parallel, then mirrored.
        k.par_chunks_mut(n).enumerate().for_each(|(i, row)| {
            for j in i..n {
                // LIBSVM's training formula: exp(-γ (‖x_i‖² + ‖x_j‖² - 2 x_i·x_j)).
                row[j] = (-gamma * (sq[i] + sq[j] - 2.0 * dot(&xs[i], &xs[j]))).exp();
            }
        });
        for i in 0..n {
            for j in 0..i {
                k[i * n + j] = k[j * n + i];
            }
        }
        Gram { n, k }
    }

    fn get(&self, i: usize, j: usize) -> f64 {
        self.k[i * self.n + j]
    }
}

/// One binary problem of the one-vs-one scheme: the windows of class `a` (label +1) then of
/// class `b` (label -1), in training order, as LIBSVM's `svm_train` builds it.
struct PairProblem {
    rows: Vec<usize>,
    labels: Vec<f64>,
    /// `C` of each side (`C · class weight`).
    cp: f64,
    cn: f64,
}

impl PairProblem {
    /// Instances of the pair's windows at pair positions `idx`: kernel rows (LIBSVM's
    /// precomputed format, `0:serial` then `K(x, x_1..x_l)`) with a Gram matrix, else the
    /// windows themselves.
    fn instances(
        &self,
        problem: &SvmProblem,
        gram: Option<&Gram>,
        idx: &[usize],
    ) -> Vec<Vec<SvmNode>> {
        idx.iter()
            .map(|&t| match gram {
                Some(g) => {
                    let r = self.rows[t];
                    let mut row = Vec::with_capacity(self.rows.len() + 1);
                    row.push(SvmNode {
                        index: 0,
                        value: (t + 1) as f64,
                    });
                    row.extend(self.rows.iter().enumerate().map(|(j, &c)| SvmNode {
                        index: j as i32 + 1,
                        value: g.get(r, c),
                    }));
                    row
                }
                None => problem.instances[self.rows[t]].clone(),
            })
            .collect()
    }
}

/// Trains the `k(k-1)/2` binary C-SVCs (and with `probability` their Platt sigmoids) and
/// assembles them into the multi-class RBF model that LIBSVM's `svm_train` would return: same
/// sub-problems in the same order, same `C` per side, same solver, so the same model up to
/// the rounding of kernel values when they come from the Gram matrix.
fn train_one_vs_one(
    problem: &SvmProblem,
    param: &SvmParameter,
    classes: &[usize],
    gram: Option<&Gram>,
    probability: bool,
    seed: u64,
) -> SvmModel {
    let weighted_c = |k: usize| {
        param
            .weight
            .iter()
            .find(|(l, _)| *l == k as i32)
            .map_or(param.c, |&(_, w)| param.c * w)
    };
    // Rows of each class in training order: LIBSVM's grouping.
    let groups: Vec<Vec<usize>> = classes
        .iter()
        .map(|&k| {
            (0..problem.labels.len())
                .filter(|&r| problem.labels[r] as usize == k)
                .collect()
        })
        .collect();
    let mut pairs = Vec::new();
    for a in 0..classes.len() {
        for b in a + 1..classes.len() {
            let rows: Vec<usize> = groups[a].iter().chain(&groups[b]).copied().collect();
            let labels = (0..rows.len())
                .map(|t| if t < groups[a].len() { 1.0 } else { -1.0 })
                .collect();
            pairs.push(PairProblem {
                rows,
                labels,
                cp: weighted_c(classes[a]),
                cn: weighted_c(classes[b]),
            });
        }
    }
    // The binary solver's parameters, as LIBSVM's probability folds set them (C = 1 with
    // per-side weights is C·w per side).
    let binary_param = |pair: &PairProblem| SvmParameter {
        kernel_type: if gram.is_some() {
            KernelType::Precomputed
        } else {
            KernelType::Rbf
        },
        probability: false,
        c: 1.0,
        weight: vec![(1, pair.cp), (-1, pair.cn)],
        ..param.clone()
    };
    // Each pair: the final binary model and, in parallel, its Platt cross-validation.
    let trained: Vec<PairFit> = pairs
        .par_iter()
        .enumerate()
        .map(|(p, pair)| {
            let bp = binary_param(pair);
            let all: Vec<usize> = (0..pair.rows.len()).collect();
            let (fit, platt) = rayon::join(
                || {
                    let sub = SvmProblem {
                        labels: pair.labels.clone(),
                        instances: pair.instances(problem, gram, &all),
                    };
                    binary_alphas(&svm_train(&sub, &bp), sub.labels.len())
                },
                || probability.then(|| platt_sigmoid(problem, gram, pair, &bp, seed, p)),
            );
            (fit.0, fit.1, platt)
        })
        .collect();

    // Assemble as LIBSVM's `svm_train` does for classification.
    let k = classes.len();
    let mut start = vec![0usize; k];
    for a in 1..k {
        start[a] = start[a - 1] + groups[a - 1].len();
    }
    let grouped: Vec<usize> = groups.concat();
    let l = grouped.len();
    let mut nonzero = vec![false; l];
    let mut p = 0;
    for a in 0..k {
        for b in a + 1..k {
            let alpha = &trained[p].0;
            let (ca, cb) = (groups[a].len(), groups[b].len());
            for t in 0..ca {
                nonzero[start[a] + t] |= alpha[t] != 0.0;
            }
            for t in 0..cb {
                nonzero[start[b] + t] |= alpha[ca + t] != 0.0;
            }
            p += 1;
        }
    }
    let n_sv: Vec<usize> = (0..k)
        .map(|a| {
            nonzero[start[a]..start[a] + groups[a].len()]
                .iter()
                .filter(|&&z| z)
                .count()
        })
        .collect();
    let total_sv: usize = n_sv.iter().sum();
    let mut nz_start = vec![0usize; k];
    for a in 1..k {
        nz_start[a] = nz_start[a - 1] + n_sv[a - 1];
    }
    let mut sv = Vec::with_capacity(total_sv);
    let mut sv_indices = Vec::with_capacity(total_sv);
    for g in 0..l {
        if nonzero[g] {
            sv.push(problem.instances[grouped[g]].clone());
            sv_indices.push(grouped[g] + 1);
        }
    }
    let mut sv_coef = vec![vec![0.0; total_sv]; k - 1];
    let mut p = 0;
    for a in 0..k {
        for b in a + 1..k {
            let alpha = &trained[p].0;
            let (ca, cb) = (groups[a].len(), groups[b].len());
            let mut q = nz_start[a];
            for t in 0..ca {
                if nonzero[start[a] + t] {
                    sv_coef[b - 1][q] = alpha[t];
                    q += 1;
                }
            }
            let mut q = nz_start[b];
            for t in 0..cb {
                if nonzero[start[b] + t] {
                    sv_coef[a][q] = alpha[ca + t];
                    q += 1;
                }
            }
            p += 1;
        }
    }
    let (prob_a, prob_b) = if probability {
        trained.iter().map(|t| t.2.unwrap_or((0.0, 0.0))).unzip()
    } else {
        (Vec::new(), Vec::new())
    };
    SvmModel {
        param: SvmParameter {
            probability,
            ..param.clone()
        },
        nr_class: k,
        sv,
        sv_coef,
        rho: trained.iter().map(|t| t.1).collect(),
        prob_a,
        prob_b,
        prob_density_marks: Vec::new(),
        sv_indices,
        label: classes.iter().map(|&c| c as i32).collect(),
        n_sv,
    }
}

/// A trained pair: `alpha_t · y_t` per position, `rho`, and the Platt sigmoid `(A, B)`.
type PairFit = (Vec<f64>, f64, Option<(f64, f64)>);

/// `(alpha_t · y_t for every position t of the problem, rho)` of a binary model whose problem
/// lists its +1 windows first (so LIBSVM keeps the order and labels it `[1, -1]`).
fn binary_alphas(model: &SvmModel, l: usize) -> (Vec<f64>, f64) {
    let mut alpha = vec![0.0; l];
    // Should LIBSVM ever order the labels `[-1, 1]`, its decision function is negated.
    let sign = if model.label.first() == Some(&-1) {
        -1.0
    } else {
        1.0
    };
    for (q, &i) in model.sv_indices.iter().enumerate() {
        alpha[i - 1] = sign * model.sv_coef[0][q];
    }
    (alpha, sign * model.rho[0])
}

impl Trainer for SvmValidParams {
    fn kind(&self) -> &'static str {
        "svm"
    }
    fn fit(&self, data: &TrainingSet<'_>) -> Result<Box<dyn Classifier>, ModelError> {
        Ok(Box::new(self.fit_svm(data)?))
    }
}

/// Population variance of all values (numpy's `X.var()`), accumulated in f64.
fn variance(x: &[f32]) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    x.iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / n
}

/// LIBSVM's sparse form of a window (1-based indices; zeros may be omitted).
fn to_nodes(x: &[f32]) -> Vec<SvmNode> {
    x.iter()
        .enumerate()
        .filter(|(_, &v)| v != 0.0)
        .map(|(j, &v)| SvmNode {
            index: j as i32 + 1,
            value: f64::from(v),
        })
        .collect()
}

/// Class indices in order of first appearance: LIBSVM's internal class order.
fn present_classes(labels: &[f64]) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    for &l in labels {
        let k = l as usize;
        if !out.contains(&k) {
            out.push(k);
        }
    }
    out
}

/// Platt sigmoid `(A, B)` of one pair, as LIBSVM's `svm_binary_svc_probability`: decision
/// values of a 5-fold cross-validation (folds drawn from `(seed, pair index)`), then
/// `sigmoid_train`.
fn platt_sigmoid(
    problem: &SvmProblem,
    gram: Option<&Gram>,
    pair: &PairProblem,
    bp: &SvmParameter,
    seed: u64,
    pair_index: usize,
) -> (f64, f64) {
    let l = pair.rows.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(pair_index as u64);
    let mut perm: Vec<usize> = (0..l).collect();
    for i in 0..l {
        let j = i + rng.random_range(0..l - i);
        perm.swap(i, j);
    }
    let nr_fold = PLATT_FOLDS.min(l);
    let fold_values: Vec<Vec<f64>> = (0..nr_fold)
        .into_par_iter()
        .map(|fold| {
            let begin = fold * l / nr_fold;
            let end = (fold + 1) * l / nr_fold;
            let train: Vec<usize> = perm[..begin].iter().chain(&perm[end..]).copied().collect();
            let labels: Vec<f64> = train.iter().map(|&t| pair.labels[t]).collect();
            let p_count = labels.iter().filter(|&&y| y > 0.0).count();
            let n_count = labels.len() - p_count;
            if p_count == 0 && n_count == 0 {
                return vec![0.0; end - begin];
            } else if n_count == 0 {
                return vec![1.0; end - begin];
            } else if p_count == 0 {
                return vec![-1.0; end - begin];
            }
            let sub = SvmProblem {
                labels,
                instances: pair.instances(problem, gram, &train),
            };
            let submodel = svm_train(&sub, bp);
            let held_out = pair.instances(problem, gram, &perm[begin..end]);
            held_out
                .iter()
                .map(|x| {
                    let mut dv = [0.0];
                    predict_values(&submodel, x, &mut dv);
                    // LIBSVM's sign correction: positive means the +1 class.
                    dv[0] * f64::from(submodel.label[0])
                })
                .collect()
        })
        .collect();
    let mut dec = vec![0.0; l];
    for (fold, values) in fold_values.iter().enumerate() {
        let begin = fold * l / nr_fold;
        for (k, &v) in values.iter().enumerate() {
            dec[perm[begin + k]] = v;
        }
    }
    sigmoid_train(&dec, &pair.labels)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Inner {
    /// Training saw one class only: it gets probability 1 (LIBSVM has no model then).
    Constant(usize),
    Model(Box<SvmModel>),
}

/// A fitted RBF C-SVC (see [`SvmParams`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Svm {
    n_classes: usize,
    w: usize,
    c: usize,
    inner: Inner,
    /// Dense support vectors, `n_sv × w·c`, for fast kernel rows (derived from `inner`).
    dense_sv: Vec<f64>,
}

/// Serialized form of an [`Svm`] (the dense copy is rebuilt on load).
#[derive(Serialize, Deserialize)]
struct SvmRepr {
    version: u32,
    n_classes: usize,
    w: usize,
    c: usize,
    inner: Inner,
}

/// Format version stored in front of the serialized SVM.
const FORMAT_VERSION: u32 = 1;

impl Svm {
    /// Default (scikit-learn) hyper-parameters, to adjust and [`SvmParams::check`].
    pub fn params() -> SvmParams {
        SvmParams::default()
    }

    fn new(n_classes: usize, w: usize, c: usize, inner: Inner) -> Svm {
        let d = w * c;
        let dense_sv = match &inner {
            Inner::Constant(_) => Vec::new(),
            Inner::Model(m) => {
                let mut dense = vec![0.0; m.sv.len() * d];
                for (row, sv) in dense.chunks_mut(d.max(1)).zip(&m.sv) {
                    for node in sv {
                        row[node.index as usize - 1] = node.value;
                    }
                }
                dense
            }
        };
        Svm {
            n_classes,
            w,
            c,
            inner,
            dense_sv,
        }
    }

    /// Number of support vectors (0 for a one-class model).
    pub fn n_support_vectors(&self) -> usize {
        match &self.inner {
            Inner::Constant(_) => 0,
            Inner::Model(m) => m.sv.len(),
        }
    }

    /// The kernel width the model was fitted with (`None` for a one-class model).
    pub fn gamma(&self) -> Option<f64> {
        match &self.inner {
            Inner::Constant(_) => None,
            Inner::Model(m) => Some(m.param.gamma),
        }
    }

    /// Reads a model written by [`Classifier::to_bytes`], checking that it is well formed.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let corrupt = |m: String| ModelError::Corrupt(format!("svm: {m}"));
        let (r, rest): (SvmRepr, _) =
            postcard::take_from_bytes(bytes).map_err(|e| corrupt(e.to_string()))?;
        if r.version != FORMAT_VERSION {
            return Err(corrupt(format!(
                "format version {}, expected {FORMAT_VERSION}",
                r.version
            )));
        }
        if !rest.is_empty() {
            return Err(corrupt(format!("{} trailing bytes", rest.len())));
        }
        let d =
            r.w.checked_mul(r.c)
                .filter(|&d| d > 0)
                .ok_or_else(|| corrupt("bad shape".into()))?;
        match &r.inner {
            Inner::Constant(k) if *k >= r.n_classes => {
                return Err(corrupt(format!("class {k} out of range")))
            }
            Inner::Constant(_) => {}
            // libsvm-rs validated the model's own consistency while deserializing.
            Inner::Model(m) => {
                let ok = m.param.svm_type == SvmType::CSvc
                    && m.param.kernel_type == KernelType::Rbf
                    && m.label
                        .iter()
                        .all(|&l| l >= 0 && (l as usize) < r.n_classes)
                    && m.sv
                        .iter()
                        .flatten()
                        .all(|n| n.index >= 1 && n.index as usize <= d && n.value.is_finite())
                    && m.n_sv.len() == m.nr_class
                    && m.n_sv.iter().sum::<usize>() == m.sv.len()
                    && (m.prob_a.is_empty() || m.prob_a.len() == m.nr_class * (m.nr_class - 1) / 2);
                if !ok {
                    return Err(corrupt(
                        "model does not fit its classes or window shape".into(),
                    ));
                }
            }
        }
        Ok(Svm::new(r.n_classes, r.w, r.c, r.inner))
    }

    #[allow(clippy::needless_range_loop)] // i < j index pairs read best as in LIBSVM
    /// Probabilities of a block of windows under `model`, written to `out` (rows of
    /// `n_classes`).
    fn model_proba(&self, model: &SvmModel, x: &[f32], out: &mut [f64]) {
        let d = self.w * self.c;
        let n_sv = model.sv.len();
        let rows = x.len() / d;
        let k = model.nr_class;
        let gamma = model.param.gamma;
        let xs: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        // Kernel values of the block against every support vector: each support vector row is
        // read once per block, not once per window.
        let mut kv = vec![0.0; rows * n_sv];
        for (s, sv) in self.dense_sv.chunks_exact(d).enumerate() {
            for r in 0..rows {
                kv[r * n_sv + s] = (-gamma * sq_dist(&xs[r * d..(r + 1) * d], sv)).exp();
            }
        }
        let mut start = vec![0usize; k];
        for i in 1..k {
            start[i] = start[i - 1] + model.n_sv[i - 1];
        }
        let mut dec = vec![0.0; k * (k - 1) / 2];
        let mut pairwise = vec![vec![0.0; k]; k];
        let mut est = vec![0.0; k];
        for r in 0..rows {
            let kval = &kv[r * n_sv..(r + 1) * n_sv];
            // As libsvm-rs's `predict_values` for C-SVC.
            let mut p = 0;
            for i in 0..k {
                for j in i + 1..k {
                    let (si, sj) = (start[i], start[j]);
                    let (ci, cj) = (model.n_sv[i], model.n_sv[j]);
                    let coef1 = &model.sv_coef[j - 1];
                    let coef2 = &model.sv_coef[i];
                    let mut sum = 0.0;
                    for t in si..si + ci {
                        sum += coef1[t] * kval[t];
                    }
                    for t in sj..sj + cj {
                        sum += coef2[t] * kval[t];
                    }
                    dec[p] = sum - model.rho[p];
                    p += 1;
                }
            }
            let row = &mut out[r * self.n_classes..(r + 1) * self.n_classes];
            row.iter_mut().for_each(|v| *v = 0.0);
            if model.prob_a.is_empty() {
                // No probability model: the share of one-vs-one votes.
                let mut p = 0;
                for i in 0..k {
                    for j in i + 1..k {
                        let winner = if dec[p] > 0.0 { i } else { j };
                        row[model.label[winner] as usize] += 1.0 / (k * (k - 1) / 2) as f64;
                        p += 1;
                    }
                }
                continue;
            }
            // As libsvm-rs's `predict_probability`.
            let min_prob = 1e-7;
            let mut p = 0;
            for i in 0..k {
                for j in i + 1..k {
                    let q = sigmoid_predict(dec[p], model.prob_a[p], model.prob_b[p])
                        .clamp(min_prob, 1.0 - min_prob);
                    pairwise[i][j] = q;
                    pairwise[j][i] = 1.0 - q;
                    p += 1;
                }
            }
            if k == 2 {
                est[0] = pairwise[0][1];
                est[1] = pairwise[1][0];
            } else {
                multiclass_probability(k, &pairwise, &mut est);
            }
            let s: f64 = est.iter().sum();
            for (i, &e) in est.iter().enumerate() {
                row[model.label[i] as usize] = e / s;
            }
        }
    }
}

/// `‖x - y‖²`, in 4 independent lanes so that it vectorises.
#[inline]
fn sq_dist(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (xc, yc) = (x.chunks_exact(4), y.chunks_exact(4));
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (a, b) in xc.zip(yc) {
        for l in 0..4 {
            let t = a[l] - b[l];
            acc[l] += t * t;
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (a, b) in xr.iter().zip(yr) {
        s += (a - b) * (a - b);
    }
    s
}

impl Classifier for Svm {
    fn kind(&self) -> &'static str {
        "svm"
    }
    fn n_classes(&self) -> usize {
        self.n_classes
    }
    fn input_shape(&self) -> (usize, usize) {
        (self.w, self.c)
    }
    fn predict_proba(&self, windows: &Windows) -> Vec<f64> {
        assert_input_shape(self.kind(), self.input_shape(), windows);
        let m = self.n_classes;
        let d = windows.dim();
        let mut out = vec![0.0; windows.len() * m];
        match &self.inner {
            Inner::Constant(k) => out.chunks_mut(m).for_each(|row| row[*k] = 1.0),
            Inner::Model(model) => {
                const BLOCK: usize = 16;
                out.par_chunks_mut(BLOCK * m)
                    .zip(windows.data.par_chunks(BLOCK * d))
                    .for_each(|(o, x)| self.model_proba(model, x, o));
            }
        }
        out
    }
    fn to_bytes(&self) -> Vec<u8> {
        let repr = SvmRepr {
            version: FORMAT_VERSION,
            n_classes: self.n_classes,
            w: self.w,
            c: self.c,
            inner: self.inner.clone(),
        };
        postcard::to_stdvec(&repr).expect("serializing to memory cannot fail")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{blobs, imbalanced};

    fn fit(windows: &Windows, k: usize, seed: u64, params: SvmParams) -> Svm {
        let data = TrainingSet {
            windows,
            n_classes: k,
            class_weight: None,
            seed,
        };
        params.check().unwrap().fit_svm(&data).unwrap()
    }

    #[test]
    fn learns_separable_classes() {
        let (train, test) = (blobs(4, 40, 0), blobs(4, 25, 1));
        let svm = fit(&train, 4, 0, Svm::params());
        let acc = svm.score(&test);
        assert!(acc > 0.95, "accuracy {acc}");
        for row in svm.predict_proba(&test).chunks(4) {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            assert!(row.iter().all(|&x| (0.0..=1.0).contains(&x)));
        }
    }

    #[test]
    fn probabilities_match_libsvm_predict() {
        // Our blocked dense prediction must agree with libsvm-rs's own.
        let (train, test) = (blobs(3, 30, 2), blobs(3, 10, 3));
        let svm = fit(&train, 3, 0, Svm::params());
        let Inner::Model(model) = &svm.inner else {
            panic!("expected a model")
        };
        let ours = svm.predict_proba(&test);
        for i in 0..test.len() {
            let (_, est) =
                libsvm_rs::predict::predict_probability(model, &to_nodes(test.get(i))).unwrap();
            for (j, &l) in model.label.iter().enumerate() {
                assert!((ours[i * 3 + l as usize] - est[j]).abs() < 1e-6);
            }
        }
    }

    /// Our one-vs-one assembly against libsvm-rs's own `svm_train` on the same problem.
    #[test]
    fn one_vs_one_assembly_is_libsvms() {
        let train = blobs(3, 25, 10);
        // Some overlap, so that there are bounded and free support vectors.
        let mut noisy = train.clone();
        noisy.labels[0] = 1;
        noisy.labels[5] = 2;
        let data = TrainingSet {
            windows: &noisy,
            n_classes: 3,
            class_weight: Some(&[1.0, 2.0, 0.5]),
            seed: 0,
        };
        let params = Svm::params().probability(false).check().unwrap();
        let reference_path = params.clone().without_gram().fit_svm(&data).unwrap();
        let gram_path = params.fit_svm(&data).unwrap();
        let (Inner::Model(ours), Inner::Model(gm)) = (&reference_path.inner, &gram_path.inner)
        else {
            panic!("expected models")
        };
        let problem = SvmProblem {
            labels: noisy.labels.iter().map(|&l| l as f64).collect(),
            instances: (0..noisy.len()).map(|i| to_nodes(noisy.get(i))).collect(),
        };
        let libsvm = svm_train(&problem, &ours.param);
        // Without the Gram matrix: exactly LIBSVM's model.
        assert_eq!(**ours, libsvm);
        // With it: the same model up to kernel rounding.
        assert_eq!(gm.label, libsvm.label);
        assert_eq!(gm.sv_indices, libsvm.sv_indices);
        for (a, b) in gm.rho.iter().zip(&libsvm.rho) {
            assert!((a - b).abs() < 1e-6, "rho {a} vs {b}");
        }
        let test = blobs(3, 10, 11);
        assert_eq!(gram_path.predict(&test), reference_path.predict(&test));
    }

    #[test]
    fn gamma_scale_is_sklearns() {
        let train = blobs(2, 20, 4);
        let svm = fit(&train, 2, 0, Svm::params());
        let expected = 1.0 / (train.dim() as f64 * variance(&train.data));
        assert!((svm.gamma().unwrap() - expected).abs() < 1e-15);
        let auto = fit(&train, 2, 0, Svm::params().gamma(Gamma::Auto));
        assert_eq!(auto.gamma(), Some(1.0 / train.dim() as f64));
    }

    #[test]
    fn same_seed_same_model_on_any_thread_count() {
        let train = blobs(3, 30, 5);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let four = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        let a = one.install(|| fit(&train, 3, 7, Svm::params())).to_bytes();
        let b = four.install(|| fit(&train, 3, 7, Svm::params())).to_bytes();
        let c = fit(&train, 3, 7, Svm::params()).to_bytes();
        assert_eq!(a, b);
        assert_eq!(a, c);
        // Another seed draws other Platt folds, hence other sigmoids.
        assert_ne!(a, fit(&train, 3, 8, Svm::params()).to_bytes());
    }

    #[test]
    fn round_trip_gives_identical_probabilities() {
        let (train, test) = (blobs(3, 30, 6), blobs(3, 10, 7));
        let svm = fit(&train, 4, 0, Svm::params());
        let back = Svm::from_bytes(&svm.to_bytes()).unwrap();
        assert_eq!(back, svm);
        let p = svm.predict_proba(&test);
        assert_eq!(back.predict_proba(&test), p);
        // Class 3 never occurs in training.
        assert!(p.chunks(4).all(|r| r[3] == 0.0));
        let boxed = crate::decode("svm", &svm.to_bytes()).unwrap().unwrap();
        assert_eq!(boxed.predict_proba(&test), p);
        assert_eq!(boxed.kind(), "svm");
    }

    #[test]
    fn one_class_training_is_constant() {
        let mut train = blobs(1, 10, 8);
        train.labels.iter_mut().for_each(|l| *l = 2);
        let svm = fit(&train, 3, 0, Svm::params());
        assert_eq!(svm.predict(&train), vec![2; train.len()]);
        let back = Svm::from_bytes(&svm.to_bytes()).unwrap();
        assert_eq!(back, svm);
    }

    #[test]
    fn corrupt_bytes_are_rejected() {
        let svm = fit(&blobs(2, 15, 9), 2, 0, Svm::params());
        let bytes = svm.to_bytes();
        for bad in [&bytes[..bytes.len() / 2], &[0xffu8; 9][..], &[][..]] {
            assert!(matches!(Svm::from_bytes(bad), Err(ModelError::Corrupt(_))));
        }
        let mut wrong_shape = svm.clone();
        wrong_shape.w = 1;
        wrong_shape.c = 1;
        assert!(matches!(
            Svm::from_bytes(&wrong_shape.to_bytes()),
            Err(ModelError::Corrupt(_))
        ));
    }

    #[test]
    fn class_weights_shift_predictions() {
        let (train, test) = imbalanced(8);
        let count_minority = |cw: Option<&[f64]>| {
            let data = TrainingSet {
                windows: &train,
                n_classes: 2,
                class_weight: cw,
                seed: 0,
            };
            // Votes, not Platt probabilities: the weights act on the decision function.
            let svm = Svm::params()
                .probability(false)
                .check()
                .unwrap()
                .fit_svm(&data)
                .unwrap();
            svm.predict(&test).iter().filter(|&&p| p == 1).count()
        };
        let plain = count_minority(None);
        let weights = crate::balanced_class_weights(&train.labels, 2);
        let weighted = count_minority(Some(&weights));
        assert!(
            weighted > plain,
            "minority predictions: plain {plain}, balanced {weighted}"
        );
    }

    #[test]
    fn invalid_params_name_the_parameter() {
        let msg = |p: SvmParams| p.check().unwrap_err().to_string();
        assert!(msg(Svm::params().c(0.0)).contains("c must"));
        assert!(msg(Svm::params().c(f64::NAN)).contains("c must"));
        assert!(msg(Svm::params().gamma(Gamma::Value(-1.0))).contains("gamma"));
        assert!(msg(Svm::params().tol(0.0)).contains("tol"));
        assert!(msg(Svm::params().cache_mb(-1.0)).contains("cache_mb"));
    }
}
