//! The ridge classifier of MiniRocket: scikit-learn's `StandardScaler` then
//! `RidgeClassifierCV(alphas=np.logspace(-3, 3, 10))` (what aeon's `MiniRocketClassifier`
//! fits), with the regularisation chosen by efficient leave-one-out.
//!
//! * [`Standardizer`]: per-feature mean and population deviation of the training rows;
//!   constant features keep scale 1 (scikit-learn's rule).
//! * [`ridge_classifier_cv`]: one-vs-rest targets `±1` per class, an unpenalised intercept,
//!   sample weights (class weights) as scikit-learn's, and for each `α` the exact
//!   leave-one-out squared error, scikit-learn's `_RidgeGCV` criterion (the first `α` of the
//!   best score wins ties). scikit-learn decomposes `X Xᵀ` (`n ≤ p`) or `X` (`n > p`) once
//!   and reuses it for every `α`; we do the same with one Householder tridiagonalisation,
//!   `A = Q T Qᵀ`, of the smaller Gram matrix, since `(A + αI)⁻¹ = Q (T + αI)⁻¹ Qᵀ` and
//!   tridiagonal solves cost `O(m)`. The intercept's direction (`√w`) is deflated exactly
//!   before the reduction, which is scikit-learn's "cancel the regularisation of the
//!   intercept".
//! * The same decomposition gives, at the chosen `α`, the decision values of every training
//!   row by the model fitted *without its group* (closed-form leave-one-group-out): for
//!   windows cut from episodes, the groups are the episodes, so these values are honest
//!   held-out scores for calibrating probabilities without refitting.
//!
//! Cost: `O(n p min(n, p))` for the Gram matrix and `O(min(n, p)³)` for the reduction (its
//! matrix-vector half memory bound: about `4 min(n, p)³ / 3` bytes read), plus
//! `O(n · min(n, p))` per `α`.

use rayon::prelude::*;

use crate::linalg::{cholesky_solve, decompose_symmetric, dot, gram, matmul, TriFactor, View};
use crate::ModelError;

/// scikit-learn's `np.logspace(-3, 3, 10)`, the `alphas` of aeon's MiniRocket classifier.
pub fn default_alphas() -> Vec<f64> {
    // numpy: 10 ** linspace(-3, 3, 10), linspace = start + i * step, the last set to stop.
    let step = 6.0 / 9.0;
    (0..10)
        .map(|i| {
            let y = if i == 9 { 3.0 } else { -3.0 + i as f64 * step };
            10f64.powf(y)
        })
        .collect()
}

/// Per-feature standardisation `(x - mean) / scale`, fitted as scikit-learn's
/// `StandardScaler` (population variance in `f64`; a feature constant to rounding keeps
/// scale 1).
#[derive(Debug, Clone, PartialEq)]
pub struct Standardizer {
    pub mean: Vec<f64>,
    pub scale: Vec<f64>,
}

impl Standardizer {
    /// Fits on `n` rows of `p` features (row-major).
    pub fn fit(x: &[f32], n: usize, p: usize) -> Standardizer {
        assert_eq!(x.len(), n * p, "standardizer: wrong shape");
        let mut sum = vec![0.0f64; p];
        for row in x.chunks_exact(p.max(1)).take(n) {
            for (s, &v) in sum.iter_mut().zip(row) {
                *s += f64::from(v);
            }
        }
        let nf = n as f64;
        let mean: Vec<f64> = sum.iter().map(|s| s / nf).collect();
        let mut ss = vec![0.0f64; p];
        for row in x.chunks_exact(p.max(1)).take(n) {
            for ((s, &v), m) in ss.iter_mut().zip(row).zip(&mean) {
                let d = f64::from(v) - m;
                *s += d * d;
            }
        }
        let eps = f64::EPSILON;
        let scale = ss
            .iter()
            .zip(&mean)
            .map(|(s, m)| {
                let var = s / nf;
                // scikit-learn's `_is_constant_feature`.
                let bound = nf * eps * var + (nf * m * eps).powi(2);
                if var <= bound {
                    1.0
                } else {
                    var.sqrt()
                }
            })
            .collect();
        Standardizer { mean, scale }
    }

    /// The standardised rows, in `f64`.
    pub fn apply(&self, x: &[f32]) -> Vec<f64> {
        let p = self.mean.len();
        let mut out = vec![0.0f64; x.len()];
        out.par_chunks_mut(p.max(1))
            .zip(x.par_chunks(p.max(1)))
            .for_each(|(o, r)| {
                for j in 0..p {
                    o[j] = (f64::from(r[j]) - self.mean[j]) / self.scale[j];
                }
            });
        out
    }
}

/// A fitted ridge classifier (see [`ridge_classifier_cv`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RidgeFit {
    /// The chosen regularisation.
    pub alpha: f64,
    /// Score of each `α` of the grid: minus the mean squared leave-one-out error of the `±1`
    /// targets (scikit-learn's `best_score_` is the chosen one's).
    pub scores: Vec<f64>,
    /// The classes present in training, in increasing order: the columns of `coef`.
    pub classes: Vec<usize>,
    /// `k × p` row-major, on the features as given.
    pub coef: Vec<f64>,
    /// `k`.
    pub intercept: Vec<f64>,
    /// `n × k`: each row's decision values by the model fitted without the rows of its group
    /// (without the row alone when no groups are given), at the chosen `α`.
    pub held_out: Vec<f64>,
}

impl RidgeFit {
    /// scikit-learn's `best_score_`: the score of the chosen `α`.
    pub fn best_score(&self) -> f64 {
        self.scores[first_best(&self.scores)]
    }

    /// Decision values (`n × k`) of rows of `p` features.
    pub fn decision_function(&self, x: &[f64]) -> Vec<f64> {
        let k = self.classes.len();
        let p = self.coef.len() / k.max(1);
        x.chunks_exact(p.max(1))
            .flat_map(|row| {
                (0..k).map(move |c| dot(row, &self.coef[c * p..(c + 1) * p]) + self.intercept[c])
            })
            .collect()
    }
}

/// Ridge classifier with leave-one-out `α`, as scikit-learn's
/// `RidgeClassifierCV(alphas, class_weight)` with its default `cv=None`: `x` holds `n` rows of
/// `p` features (consumed as workspace), `labels` class indices, `sample_weight` positive
/// weights (class weights per row), `groups` an id per row (episodes) for
/// [`RidgeFit::held_out`].
pub fn ridge_classifier_cv(
    mut x: Vec<f64>,
    n: usize,
    p: usize,
    labels: &[usize],
    sample_weight: Option<&[f64]>,
    groups: Option<&[usize]>,
    alphas: &[f64],
) -> Result<RidgeFit, ModelError> {
    let data = |m: String| Err(ModelError::Data(m));
    if x.len() != n * p || labels.len() != n {
        return data(format!(
            "ridge: {} values and {} labels for {n} rows of {p} features",
            x.len(),
            labels.len()
        ));
    }
    if p == 0 || n == 0 {
        return data("ridge: no rows or no features".into());
    }
    if alphas.is_empty() || alphas.iter().any(|a| !(a.is_finite() && *a > 0.0)) {
        return Err(ModelError::InvalidParams(
            "alphas must be finite numbers > 0, at least one".into(),
        ));
    }
    if let Some(w) = sample_weight {
        if w.len() != n || w.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return data("ridge: sample weights must be one finite value > 0 per row".into());
        }
    }
    if let Some(g) = groups {
        if g.len() != n {
            return data("ridge: one group per row".into());
        }
    }
    let mut classes: Vec<usize> = labels.to_vec();
    classes.sort_unstable();
    classes.dedup();
    let k = classes.len();
    if k < 2 {
        return data(format!(
            "every training window is of class {}: a classifier needs windows of at least two classes",
            classes.first().copied().unwrap_or(0)
        ));
    }
    let col: Vec<usize> = labels
        .iter()
        .map(|l| classes.binary_search(l).expect("label among classes"))
        .collect();
    let sw: Vec<f64> = sample_weight.map_or_else(|| vec![1.0; n], <[f64]>::to_vec);
    let sqrt_sw: Vec<f64> = sw.iter().map(|w| w.sqrt()).collect();
    let sw_sum: f64 = sw.iter().sum();

    // Centre with the weighted means (scikit-learn's `_preprocess_data`), then scale rows by
    // √w (`_rescale_data`).
    let mut x_offset = vec![0.0f64; p];
    for (row, &w) in x.chunks_exact(p).zip(&sw) {
        for (o, &v) in x_offset.iter_mut().zip(row) {
            *o += w * v;
        }
    }
    x_offset.iter_mut().for_each(|o| *o /= sw_sum);
    let target = |i: usize, c: usize| if col[i] == c { 1.0 } else { -1.0 };
    let y_offset: Vec<f64> = (0..k)
        .map(|c| (0..n).map(|i| sw[i] * target(i, c)).sum::<f64>() / sw_sum)
        .collect();
    x.par_chunks_mut(p)
        .zip(sqrt_sw.par_iter())
        .for_each(|(row, &s)| {
            for (v, o) in row.iter_mut().zip(&x_offset) {
                *v = s * (*v - o);
            }
        });
    let ys: Vec<f64> = (0..n * k)
        .map(|ic| {
            let (i, c) = (ic / k, ic % k);
            sqrt_sw[i] * (target(i, c) - y_offset[c])
        })
        .collect();
    // Groups as lists of rows.
    let group_rows: Vec<Vec<usize>> = match groups {
        None => (0..n).map(|i| vec![i]).collect(),
        Some(g) => {
            let mut map = std::collections::BTreeMap::<usize, Vec<usize>>::new();
            for (i, &id) in g.iter().enumerate() {
                map.entry(id).or_default().push(i);
            }
            map.into_values().collect()
        }
    };
    let u: Vec<f64> = sqrt_sw.iter().map(|s| s / sw_sum.sqrt()).collect();

    let solved = if n <= p {
        eigen_mode(&x, n, p, &ys, k, &u, alphas, &group_rows)
    } else {
        covariance_mode(x, n, p, &ys, k, &u, alphas, &group_rows)
    };
    let intercept: Vec<f64> = (0..k)
        .map(|c| y_offset[c] - dot(&x_offset, &solved.coef[c * p..(c + 1) * p]))
        .collect();
    let held_out: Vec<f64> = (0..n * k)
        .map(|ic| {
            let (i, c) = (ic / k, ic % k);
            target(i, c) - solved.residual[ic] / sqrt_sw[i]
        })
        .collect();
    Ok(RidgeFit {
        alpha: alphas[solved.best],
        scores: solved.scores,
        classes,
        coef: solved.coef,
        intercept,
        held_out,
    })
}

/// What both decompositions give.
struct Solved {
    scores: Vec<f64>,
    best: usize,
    /// `k × p`.
    coef: Vec<f64>,
    /// `n × k` leave-one-group-out residuals in the √w-scaled space.
    residual: Vec<f64>,
}

/// Index of the first best score (scikit-learn keeps the first on ties).
fn first_best(scores: &[f64]) -> usize {
    let mut best = 0;
    for (i, &s) in scores.iter().enumerate() {
        if s > scores[best] {
            best = i;
        }
    }
    best
}

/// `B` (`m × k` row-major) solved column by column with `f`: the result `k × m` row-major
/// (columns contiguous).
fn solve_columns(f: &TriFactor, b: &[f64], m: usize, k: usize) -> Vec<f64> {
    let mut out = vec![0.0; k * m];
    for c in 0..k {
        let col = &mut out[c * m..(c + 1) * m];
        for j in 0..m {
            col[j] = b[j * k + c];
        }
        f.solve(col);
    }
    out
}

/// `n ≤ p`: the Gram matrix `X Xᵀ` (scikit-learn's "eigen" mode). With `u = √w / ‖√w‖`
/// (`X` is centred, so `X Xᵀ u = 0`), the intercept is unpenalised when the `u` direction is
/// left out of `G⁻¹ = (X Xᵀ + αI)⁻¹`: a Householder reflection `P₀` sends `u` to `e₀`, and
/// the rest is `E (T + αI)⁻¹ Eᵀ` with `E = P₀[:, 1..] Q'` from the reduction of
/// `(P₀ X Xᵀ P₀)[1.., 1..] = Q' T Q'ᵀ`. Dual coefficients `c = G⁻¹ y`, leave-one-out
/// residuals `c_i / G⁻¹_ii` (scikit-learn's), leave-group-out `(G⁻¹_gg)⁻¹ c_g`.
#[allow(clippy::too_many_arguments)]
fn eigen_mode(
    xs: &[f64],
    n: usize,
    p: usize,
    ys: &[f64],
    k: usize,
    u: &[f64],
    alphas: &[f64],
    groups: &[Vec<usize>],
) -> Solved {
    let xv = View::new(xs, n, p);
    let mut g = gram(xs, n, p);
    // P₀ = I - β v vᵀ with v = u + sign(u₀) e₀ (‖u‖ = 1).
    let mut v = u.to_vec();
    v[0] += if u[0] >= 0.0 { 1.0 } else { -1.0 };
    let beta = 2.0 / dot(&v, &v);
    // P₀ M P₀ = M - v wᵀ - w vᵀ, w = β M v - (β²/2)(vᵀ M v) v.
    let mv: Vec<f64> = g.par_chunks(n).map(|row| dot(row, &v)).collect();
    let vmv = dot(&v, &mv);
    let w: Vec<f64> = mv
        .iter()
        .zip(&v)
        .map(|(a, b)| beta * a - 0.5 * beta * beta * vmv * b)
        .collect();
    g.par_chunks_mut(n).enumerate().for_each(|(i, row)| {
        for j in 0..n {
            row[j] -= v[i] * w[j] + w[i] * v[j];
        }
    });
    let m = n - 1;
    let mut b = vec![0.0; m * m];
    for i in 0..m {
        b[i * m..(i + 1) * m].copy_from_slice(&g[(i + 1) * n + 1..(i + 2) * n]);
    }
    drop(g);
    let tri = decompose_symmetric(b, m);
    // E = P₀ [0; Q'] = [0; Q'] - β v (v[1..]ᵀ Q').
    let mut z = vec![0.0; m];
    for r in 0..m {
        let vr = v[r + 1];
        for (zj, &q) in z.iter_mut().zip(&tri.q[r * m..(r + 1) * m]) {
            *zj += vr * q;
        }
    }
    let mut e = vec![0.0; n * m];
    e.par_chunks_mut(m.max(1)).enumerate().for_each(|(i, row)| {
        let s = beta * v[i];
        for j in 0..m {
            let q = if i >= 1 { tri.q[(i - 1) * m + j] } else { 0.0 };
            row[j] = q - s * z[j];
        }
    });
    // R = Eᵀ y (m × k).
    let mut r = vec![0.0; m * k];
    for i in 0..n {
        let ei = &e[i * m..(i + 1) * m];
        for c in 0..k {
            let y = ys[i * k + c];
            for j in 0..m {
                r[j * k + c] += ei[j] * y;
            }
        }
    }
    let rows_of_e = |i: usize| &e[i * m..(i + 1) * m];
    let dual = |f: &TriFactor| -> (Vec<f64>, Vec<f64>) {
        let sr = solve_columns(f, &r, m, k);
        let c: Vec<f64> = (0..n * k)
            .into_par_iter()
            .map(|ic| dot(rows_of_e(ic / k), &sr[(ic % k) * m..(ic % k + 1) * m]))
            .collect();
        let diag: Vec<f64> = (0..n)
            .into_par_iter()
            .map_init(
                || vec![0.0; m],
                |buf, i| {
                    buf.copy_from_slice(rows_of_e(i));
                    f.solve(buf);
                    dot(rows_of_e(i), buf)
                },
            )
            .collect();
        (c, diag)
    };
    let mut scores = Vec::with_capacity(alphas.len());
    let mut best: Option<(usize, Vec<f64>, Vec<f64>)> = None;
    for (ai, &alpha) in alphas.iter().enumerate() {
        let f = TriFactor::new(&tri.d, &tri.e, alpha);
        let (c, diag) = dual(&f);
        let sse: f64 = (0..n * k).map(|ic| (c[ic] / diag[ic / k]).powi(2)).sum();
        scores.push(-sse / (n * k) as f64);
        if first_best(&scores) == ai {
            best = Some((ai, c, diag));
        }
    }
    let (bi, c, diag) = best.expect("at least one alpha");
    // coef = Xᵀ c (p × k), stored k × p.
    let coef_pk = matmul(xv.t(), View::new(&c, n, k));
    let coef = transpose(&coef_pk, p, k);
    let f = TriFactor::new(&tri.d, &tri.e, alphas[bi]);
    let residual = group_residuals(groups, n, k, |g: &[usize], out: &mut [f64]| {
        if let [i] = g {
            for cc in 0..k {
                out[cc] = c[i * k + cc] / diag[*i];
            }
            return;
        }
        let solved: Vec<Vec<f64>> = g
            .iter()
            .map(|&b| {
                let mut buf = rows_of_e(b).to_vec();
                f.solve(&mut buf);
                buf
            })
            .collect();
        let gl = g.len();
        let mut a = vec![0.0; gl * gl];
        for (ia, &ra) in g.iter().enumerate() {
            for ib in 0..gl {
                a[ia * gl + ib] = dot(rows_of_e(ra), &solved[ib]);
            }
        }
        for (ia, &ra) in g.iter().enumerate() {
            out[ia * k..(ia + 1) * k].copy_from_slice(&c[ra * k..(ra + 1) * k]);
        }
        if cholesky_solve(&mut a, gl, out, k).is_none() {
            // Not numerically positive definite (a group holding nearly all the weight):
            // the rows' own leave-one-out residuals instead.
            for (ia, &ra) in g.iter().enumerate() {
                for cc in 0..k {
                    out[ia * k + cc] = c[ra * k + cc] / diag[ra];
                }
            }
        }
    });
    Solved {
        scores,
        best: bi,
        coef,
        residual,
    }
}

/// `n > p`: the covariance `Xᵀ X = Q T Qᵀ` (scikit-learn's "svd" mode, where it takes the SVD
/// of `X` with an intercept column). With `Z = X Q` and `S = (T + αI)⁻¹`, the hat matrix is
/// `H = Z S Zᵀ + u uᵀ` (the intercept column `√w` is orthogonal to the centred `X`), the
/// fit `ŷ = Z S Zᵀ y` (`uᵀ y = 0` for centred targets), leave-one-out residuals
/// `(y_i - ŷ_i) / (1 - H_ii)`, leave-group-out `(I - H_gg)⁻¹ (y_g - ŷ_g)`.
#[allow(clippy::too_many_arguments)]
fn covariance_mode(
    xs: Vec<f64>,
    n: usize,
    p: usize,
    ys: &[f64],
    k: usize,
    u: &[f64],
    alphas: &[f64],
    groups: &[Vec<usize>],
) -> Solved {
    let cov = {
        let xv = View::new(&xs, n, p);
        matmul(xv.t(), xv)
    };
    let tri = decompose_symmetric(cov, p);
    let zm = matmul(View::new(&xs, n, p), View::new(&tri.q, p, p));
    drop(xs);
    let rows_of_z = |i: usize| &zm[i * p..(i + 1) * p];
    // R = Zᵀ y (p × k).
    let mut r = vec![0.0; p * k];
    for i in 0..n {
        let zi = rows_of_z(i);
        for c in 0..k {
            let y = ys[i * k + c];
            for j in 0..p {
                r[j * k + c] += zi[j] * y;
            }
        }
    }
    let fit = |f: &TriFactor| -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let sr = solve_columns(f, &r, p, k);
        let yhat: Vec<f64> = (0..n * k)
            .into_par_iter()
            .map(|ic| dot(rows_of_z(ic / k), &sr[(ic % k) * p..(ic % k + 1) * p]))
            .collect();
        let h: Vec<f64> = (0..n)
            .into_par_iter()
            .map_init(
                || vec![0.0; p],
                |buf, i| {
                    buf.copy_from_slice(rows_of_z(i));
                    f.solve(buf);
                    dot(rows_of_z(i), buf) + u[i] * u[i]
                },
            )
            .collect();
        (sr, yhat, h)
    };
    let mut scores = Vec::with_capacity(alphas.len());
    let mut best = None;
    for (ai, &alpha) in alphas.iter().enumerate() {
        let f = TriFactor::new(&tri.d, &tri.e, alpha);
        let (sr, yhat, h) = fit(&f);
        let sse: f64 = (0..n * k)
            .map(|ic| ((ys[ic] - yhat[ic]) / (1.0 - h[ic / k])).powi(2))
            .sum();
        scores.push(-sse / (n * k) as f64);
        if first_best(&scores) == ai {
            best = Some((ai, sr, yhat, h));
        }
    }
    let (bi, sr, yhat, h) = best.expect("at least one alpha");
    // coef = Q S R: (p × p)(p × k), stored k × p.
    let coef_pk = matmul(View::new(&tri.q, p, p), View::new(&sr, k, p).t());
    let coef = transpose(&coef_pk, p, k);
    let f = TriFactor::new(&tri.d, &tri.e, alphas[bi]);
    let residual = group_residuals(groups, n, k, |g: &[usize], out: &mut [f64]| {
        if let [i] = g {
            for c in 0..k {
                out[c] = (ys[i * k + c] - yhat[i * k + c]) / (1.0 - h[*i]);
            }
            return;
        }
        let solved: Vec<Vec<f64>> = g
            .iter()
            .map(|&b| {
                let mut buf = rows_of_z(b).to_vec();
                f.solve(&mut buf);
                buf
            })
            .collect();
        let gl = g.len();
        let mut a = vec![0.0; gl * gl];
        for (ia, &ra) in g.iter().enumerate() {
            for (ib, &rb) in g.iter().enumerate() {
                let hab = dot(rows_of_z(ra), &solved[ib]) + u[ra] * u[rb];
                a[ia * gl + ib] = if ia == ib { 1.0 - hab } else { -hab };
            }
        }
        for (ia, &ra) in g.iter().enumerate() {
            for c in 0..k {
                out[ia * k + c] = ys[ra * k + c] - yhat[ra * k + c];
            }
        }
        if cholesky_solve(&mut a, gl, out, k).is_none() {
            for (ia, &ra) in g.iter().enumerate() {
                for c in 0..k {
                    out[ia * k + c] = (ys[ra * k + c] - yhat[ra * k + c]) / (1.0 - h[ra]);
                }
            }
        }
    });
    Solved {
        scores,
        best: bi,
        coef,
        residual,
    }
}

/// Runs `solve(group rows, out: |g| × k)` over the groups in parallel and scatters the
/// results into an `n × k` array.
fn group_residuals(
    groups: &[Vec<usize>],
    n: usize,
    k: usize,
    solve: impl Fn(&[usize], &mut [f64]) + Sync,
) -> Vec<f64> {
    let parts: Vec<Vec<f64>> = groups
        .par_iter()
        .map(|g| {
            let mut out = vec![0.0; g.len() * k];
            solve(g, &mut out);
            out
        })
        .collect();
    let mut res = vec![0.0; n * k];
    for (g, part) in groups.iter().zip(&parts) {
        for (ia, &i) in g.iter().enumerate() {
            res[i * k..(i + 1) * k].copy_from_slice(&part[ia * k..(ia + 1) * k]);
        }
    }
    res
}

fn transpose(a: &[f64], rows: usize, cols: usize) -> Vec<f64> {
    let mut t = vec![0.0; rows * cols];
    for i in 0..rows {
        for j in 0..cols {
            t[j * rows + i] = a[i * cols + j];
        }
    }
    t
}

/// The inverse temperature `β` of `softmax(β s)` that minimises the (weighted) negative
/// log-likelihood of the true classes under held-out decision values `s` (`n × k`; `col` the
/// true column of each row), by golden-section search on `ln β` over `[β_min, β_max]` (the
/// likelihood is convex in `β`; with perfectly separated held-out scores it keeps falling, and
/// the bound is the answer).
pub(crate) fn fit_inverse_temperature(
    s: &[f64],
    k: usize,
    col: &[usize],
    weight: &[f64],
    bounds: (f64, f64),
) -> f64 {
    let nll = |beta: f64| -> f64 {
        let mut total = 0.0;
        for (i, row) in s.chunks_exact(k).enumerate() {
            let mx = row.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
            let lse = mx * beta
                + row
                    .iter()
                    .map(|&v| (beta * (v - mx)).exp())
                    .sum::<f64>()
                    .ln();
            total += weight[i] * (lse - beta * row[col[i]]);
        }
        total
    };
    let (mut lo, mut hi) = (bounds.0.ln(), bounds.1.ln());
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let mut a = hi - g * (hi - lo);
    let mut b = lo + g * (hi - lo);
    let (mut fa, mut fb) = (nll(a.exp()), nll(b.exp()));
    for _ in 0..80 {
        if fa <= fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - g * (hi - lo);
            fa = nll(a.exp());
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + g * (hi - lo);
            fb = nll(b.exp());
        }
    }
    // The interval's ends too: the optimum may be a bound.
    let mid = 0.5 * (lo + hi);
    let candidates = [bounds.0.ln(), mid, bounds.1.ln()];
    let mut best = (candidates[1], nll(candidates[1].exp()));
    for &c in &candidates {
        let v = nll(c.exp());
        if v < best.1 {
            best = (c, v);
        }
    }
    best.0.exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn alphas_are_numpys_logspace() {
        let a = default_alphas();
        // numpy: np.logspace(-3, 3, 10)
        let want = [
            0.001,
            0.004641588833612777,
            0.021544346900318832,
            0.1,
            0.46415888336127775,
            2.154434690031882,
            10.0,
            46.41588833612773,
            215.44346900318823,
            1000.0,
        ];
        for (x, y) in a.iter().zip(want) {
            assert!((x - y).abs() <= 1e-15 * y, "{x} vs {y}");
        }
    }

    /// Brute force: refit without each group and predict it, against the closed form.
    #[test]
    fn held_out_values_are_refits_without_the_group() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for (n, p) in [(14usize, 30usize), (30, 6)] {
            let x: Vec<f64> = (0..n * p).map(|_| rng.random::<f64>() - 0.5).collect();
            let labels: Vec<usize> = (0..n).map(|i| i % 3).collect();
            let groups: Vec<usize> = (0..n).map(|i| i / 3).collect();
            let w: Vec<f64> = (0..n).map(|i| 1.0 + (i % 2) as f64).collect();
            let one_alpha = [0.7];
            let full = ridge_classifier_cv(
                x.clone(),
                n,
                p,
                &labels,
                Some(&w),
                Some(&groups),
                &one_alpha,
            )
            .unwrap();
            for g in 0..n.div_ceil(3) {
                let keep: Vec<usize> = (0..n).filter(|&i| groups[i] != g).collect();
                let xk: Vec<f64> = keep
                    .iter()
                    .flat_map(|&i| x[i * p..(i + 1) * p].to_vec())
                    .collect();
                let lk: Vec<usize> = keep.iter().map(|&i| labels[i]).collect();
                let wk: Vec<f64> = keep.iter().map(|&i| w[i]).collect();
                let fit = ridge_classifier_cv(xk, keep.len(), p, &lk, Some(&wk), None, &one_alpha)
                    .unwrap();
                for i in (0..n).filter(|&i| groups[i] == g) {
                    let d = fit.decision_function(&x[i * p..(i + 1) * p]);
                    for (c, want) in d.iter().enumerate() {
                        let got = full.held_out[i * 3 + c];
                        assert!(
                            (got - want).abs() < 1e-8,
                            "n {n} p {p} row {i}: {got} vs {want}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn one_class_is_an_error_naming_the_fix() {
        let e = ridge_classifier_cv(vec![0.0; 6], 3, 2, &[1, 1, 1], None, None, &[1.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least two classes"), "{e}");
    }

    #[test]
    fn temperature_fits_calibrated_scores() {
        // Scores whose softmax at β = 2 is the true distribution: samples drawn from it.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut s, mut col) = (Vec::new(), Vec::new());
        for _ in 0..4000 {
            let row = [
                rng.random::<f64>(),
                rng.random::<f64>(),
                rng.random::<f64>(),
            ];
            let e: Vec<f64> = row.iter().map(|v| (2.0 * v).exp()).collect();
            let z: f64 = e.iter().sum();
            let r = rng.random::<f64>() * z;
            let c = if r < e[0] {
                0
            } else if r < e[0] + e[1] {
                1
            } else {
                2
            };
            s.extend_from_slice(&row);
            col.push(c);
        }
        let beta = fit_inverse_temperature(&s, 3, &col, &vec![1.0; col.len()], (0.01, 100.0));
        assert!((beta - 2.0).abs() < 0.4, "beta {beta}");
        // Separable: as confident as floating point can tell (the likelihood is 1 to
        // rounding from β ≈ 18 on with these margins).
        let beta = fit_inverse_temperature(
            &[1.0, -1.0, -1.0, 1.0],
            2,
            &[0, 1],
            &[1.0, 1.0],
            (0.01, 100.0),
        );
        assert!(beta > 10.0, "beta {beta}");
    }
}
