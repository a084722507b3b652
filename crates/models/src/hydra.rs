//! Hydra (Dempster, Schmidt and Webb, *Hydra: competing convolutional kernels for fast and
//! accurate time series classification*, DMKD 2023), as aeon's `HydraTransformer` computes it
//! (its torch module `_HydraInternal`, the authors' code).
//!
//! Dilations `2^0 .. 2^⌊log2((w - 1) / 8)⌋`. At each dilation, for the windows and for their
//! first differences (`divisor = min(2, g)` representations), `h = g / divisor` groups of `k`
//! random kernels of length 9 (normal weights, each kernel minus its mean and divided by its
//! absolute sum), zero padding `4 d` on each side. A group reads one series: for a univariate
//! window the channel itself, for a multivariate one the sum of `clip(c / 2, 2,
//! max_num_channels)` channels drawn with replacement. At every time step the `k` kernels of a
//! group compete: the one of largest output adds that output to its "max" feature, the one of
//! smallest output adds 1 to its "min" feature. Features are laid out as aeon's: per dilation,
//! per representation, the `h × k` max features then the `h × k` min features (`2 · 2 · g · k`
//! = 1,024 per dilation with aeon's `k = 8`, `g = 64`).
//!
//! [`SparseScaler`] is aeon's `_SparseScaler` of these features (square roots of the clipped
//! counts, standardised where non-zero), what `MultiRocketHydraClassifier` applies to them.
//!
//! The kernels and channels are drawn from ChaCha8 streams of the seed (aeon draws them from
//! torch's generator): same distributions, other draws; [`HydraTransform::from_parts`] takes
//! another implementation's. Given aeon's, the features equal aeon's within `f32` rounding
//! (tested on a fixture, `tests/fixtures/make_multirocket_hydra_fixture.py`).

use proprio_data::Windows;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{check_input_shape, ModelError};

/// Kernel length.
const KERNEL_LENGTH: usize = 9;

/// The fitted Hydra transform: its dilations, kernels and channels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HydraTransform {
    n_timepoints: usize,
    n_channels: usize,
    /// Kernels per group.
    k: usize,
    /// Groups per dilation (over both representations).
    g: usize,
    /// Channels summed per group (multivariate windows).
    channels_per_group: usize,
    dilations: Vec<usize>,
    /// `dilations × divisor × h × k × 9`.
    weights: Vec<f32>,
    /// `dilations × divisor × h × channels_per_group` (empty for univariate windows).
    channels: Vec<u32>,
}

/// Work buffers of one window.
pub(crate) struct HydraScratch {
    /// The window channel-major, `c × w`.
    x: Vec<f32>,
    /// Its first differences channel-major, `c × (w - 1)`.
    dx: Vec<f32>,
    /// One group's series, zero padded.
    padded: Vec<f32>,
    /// The group's kernel outputs, `k × w`.
    out: Vec<f32>,
}

impl HydraTransform {
    /// aeon's dilations for windows of `w` steps: powers of two up to `(w - 1) / 8`.
    pub fn dilations_for(w: usize) -> Vec<usize> {
        assert!(w >= KERNEL_LENGTH);
        let max_exponent = ((w - 1) as f64 / 8.0).log2();
        (0..=max_exponent as u32).map(|e| 1usize << e).collect()
    }

    /// Draws the kernels and channels (aeon's defaults: `k = 8`, `g = 64`, `max_num_channels
    /// = 8`) for windows of `w × c`.
    pub fn fit(
        w: usize,
        c: usize,
        k: usize,
        g: usize,
        max_num_channels: usize,
        seed: u64,
    ) -> Result<Self, ModelError> {
        if w < KERNEL_LENGTH || c == 0 {
            return Err(ModelError::Data(format!(
                "Hydra needs windows of at least {KERNEL_LENGTH} time steps and 1 channel, these have {w} and {c}"
            )));
        }
        if k == 0 || g == 0 || max_num_channels < 2 {
            return Err(ModelError::InvalidParams(format!(
                "Hydra needs k ≥ 1 kernels per group, g ≥ 1 groups and max_num_channels ≥ 2, got {k}, {g}, {max_num_channels}"
            )));
        }
        let dilations = Self::dilations_for(w);
        let divisor = g.min(2);
        let h = g / divisor;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(2);
        let n_kernels = dilations.len() * divisor * h * k;
        let mut weights = Vec::with_capacity(n_kernels * KERNEL_LENGTH);
        for _ in 0..n_kernels {
            let mut v = [0.0f64; KERNEL_LENGTH];
            for x in v.iter_mut() {
                *x = standard_normal(&mut rng);
            }
            let mean = v.iter().sum::<f64>() / KERNEL_LENGTH as f64;
            v.iter_mut().for_each(|x| *x -= mean);
            let abs: f64 = v.iter().map(|x| x.abs()).sum();
            weights.extend(v.iter().map(|x| (x / abs) as f32));
        }
        let per = (c / 2).clamp(2, max_num_channels);
        let channels = if c > 1 {
            (0..dilations.len() * divisor * h * per)
                .map(|_| rng.random_range(0..c) as u32)
                .collect()
        } else {
            Vec::new()
        };
        Self::from_parts(w, c, k, g, per, dilations, weights, channels)
    }

    /// A transform from its parts (e.g. aeon's `W` and `idx`): `weights` are `dilations ×
    /// divisor × h × k × 9`, `channels` `dilations × divisor × h × channels_per_group` (empty
    /// when `c = 1`), with `divisor = min(2, g)`, `h = g / divisor`.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        n_timepoints: usize,
        n_channels: usize,
        k: usize,
        g: usize,
        channels_per_group: usize,
        dilations: Vec<usize>,
        weights: Vec<f32>,
        channels: Vec<u32>,
    ) -> Result<Self, ModelError> {
        let t = HydraTransform {
            n_timepoints,
            n_channels,
            k,
            g,
            channels_per_group,
            dilations,
            weights,
            channels,
        };
        t.validate().map_err(ModelError::InvalidParams)?;
        Ok(t)
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        let (w, c, k, g) = (self.n_timepoints, self.n_channels, self.k, self.g);
        if w < KERNEL_LENGTH || c == 0 || k == 0 || g == 0 {
            return Err(format!(
                "Hydra of {w} steps, {c} channels, {k} kernels, {g} groups"
            ));
        }
        if self.dilations.is_empty() || self.dilations.iter().any(|&d| d == 0 || 8 * d >= w) {
            return Err(format!(
                "dilations {:?} do not fit windows of {w} steps",
                self.dilations
            ));
        }
        let (divisor, h) = self.groups();
        let n_groups = self.dilations.len() * divisor * h;
        if self.weights.len() != n_groups * k * KERNEL_LENGTH
            || self.weights.iter().any(|v| !v.is_finite())
        {
            return Err(format!(
                "{} kernel weights for {n_groups} groups of {k} kernels",
                self.weights.len()
            ));
        }
        let want = if c > 1 {
            n_groups * self.channels_per_group
        } else {
            0
        };
        if self.channels.len() != want || self.channels.iter().any(|&ch| ch as usize >= c) {
            return Err(format!(
                "{} channel indices for {n_groups} groups of {} channels below {c}",
                self.channels.len(),
                self.channels_per_group
            ));
        }
        Ok(())
    }

    /// `(divisor, h)`: the representations (windows, differences) and groups of each.
    fn groups(&self) -> (usize, usize) {
        let divisor = self.g.min(2);
        (divisor, self.g / divisor)
    }

    /// Number of features: `2 · g · k` per dilation.
    pub fn n_features(&self) -> usize {
        let (divisor, h) = self.groups();
        self.dilations.len() * divisor * 2 * h * self.k
    }
    /// The `(w, c)` window shape.
    pub fn input_shape(&self) -> (usize, usize) {
        (self.n_timepoints, self.n_channels)
    }
    /// The dilations.
    pub fn dilations(&self) -> &[usize] {
        &self.dilations
    }

    pub(crate) fn scratch(&self) -> HydraScratch {
        let (w, c) = (self.n_timepoints, self.n_channels);
        let pad = 8 * self.dilations.last().copied().unwrap_or(1);
        HydraScratch {
            x: vec![0.0; w * c],
            dx: vec![0.0; (w - 1) * c],
            padded: vec![0.0; w + pad],
            out: vec![0.0; self.k * w],
        }
    }

    /// The features of every window, `windows.len() × n_features` row-major, in parallel over
    /// windows. A non-finite input gives a finite feature (0 for NaN; aeon keeps the NaN).
    pub fn transform(&self, windows: &Windows) -> Result<Vec<f32>, ModelError> {
        check_input_shape("Hydra transform", self.input_shape(), windows)?;
        let p = self.n_features();
        let d = windows.dim();
        let mut out = vec![0.0f32; windows.len() * p];
        out.par_chunks_mut(p)
            .zip(windows.data.par_chunks(d))
            .for_each_init(
                || self.scratch(),
                |s, (o, x)| self.transform_window(x, o, s),
            );
        Ok(out)
    }

    /// One window (time-major) into `out`, in AVX2 where the processor has it (the same
    /// operations in wider registers: the same numbers).
    pub(crate) fn transform_window(&self, window: &[f32], out: &mut [f32], s: &mut HydraScratch) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2.
            return unsafe { self.transform_window_avx2(window, out, s) };
        }
        self.transform_window_any(window, out, s)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn transform_window_avx2(&self, window: &[f32], out: &mut [f32], s: &mut HydraScratch) {
        self.transform_window_any(window, out, s)
    }

    #[inline(always)]
    fn transform_window_any(&self, window: &[f32], out: &mut [f32], s: &mut HydraScratch) {
        let (w, c, k) = (self.n_timepoints, self.n_channels, self.k);
        let (divisor, h) = self.groups();
        for t in 0..w {
            for ch in 0..c {
                s.x[ch * w + t] = window[t * c + ch];
            }
        }
        for ch in 0..c {
            for t in 0..w - 1 {
                s.dx[ch * (w - 1) + t] = s.x[ch * w + t + 1] - s.x[ch * w + t];
            }
        }
        out.fill(0.0);
        let per = self.channels_per_group;
        let hk = h * k;
        for (di, &d) in self.dilations.iter().enumerate() {
            let pad = 4 * d;
            for dj in 0..divisor {
                let (src, len) = if dj == 0 { (&s.x, w) } else { (&s.dx, w - 1) };
                let block = (di * divisor + dj) * 2 * hk;
                let (max_f, min_f) = out[block..block + 2 * hk].split_at_mut(hk);
                let padded = &mut s.padded[..len + 2 * pad];
                padded.fill(0.0);
                for hh in 0..h {
                    let gi = (di * divisor + dj) * h + hh;
                    let z = &mut padded[pad..pad + len];
                    if c > 1 {
                        z.fill(0.0);
                        for &ch in &self.channels[gi * per..(gi + 1) * per] {
                            let row = &src[ch as usize * len..(ch as usize + 1) * len];
                            for (a, b) in z.iter_mut().zip(row) {
                                *a += b;
                            }
                        }
                    } else {
                        z.copy_from_slice(&src[..len]);
                    }
                    let y = &mut s.out[..k * len];
                    for kk in 0..k {
                        let wts = &self.weights[(gi * k + kk) * KERNEL_LENGTH..][..KERNEL_LENGTH];
                        let yk = &mut y[kk * len..(kk + 1) * len];
                        yk.fill(0.0);
                        for (j, &wj) in wts.iter().enumerate() {
                            let xs = &padded[j * d..j * d + len];
                            for (o, &v) in yk.iter_mut().zip(xs) {
                                *o += wj * v;
                            }
                        }
                    }
                    let (mx, mn) = (
                        &mut max_f[hh * k..(hh + 1) * k],
                        &mut min_f[hh * k..(hh + 1) * k],
                    );
                    for t in 0..len {
                        let (mut best, mut bi, mut worst, mut wi) = (y[t], 0, y[t], 0);
                        // Without branches: the winners are unpredictable.
                        for kk in 1..k {
                            let v = y[kk * len + t];
                            let (up, down) = (v > best, v < worst);
                            bi = if up { kk } else { bi };
                            best = if up { v } else { best };
                            wi = if down { kk } else { wi };
                            worst = if down { v } else { worst };
                        }
                        mx[bi] += best;
                        mn[wi] += 1.0;
                    }
                }
            }
        }
        for v in out.iter_mut() {
            if !v.is_finite() {
                *v = if v.is_nan() {
                    0.0
                } else {
                    v.clamp(f32::MIN, f32::MAX)
                };
            }
        }
    }
}

/// A standard normal draw (Box–Muller).
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// aeon's `_SparseScaler` of Hydra's features: `s = √max(x, 0)`, then `(s - μ) / σ` where
/// `s ≠ 0` and 0 elsewhere, with `μ` the mean of `s`, `σ` its sample deviation (`n - 1`) plus
/// `ε = (fraction of zeros)^4 + 1e-8`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SparseScaler {
    pub mean: Vec<f64>,
    pub scale: Vec<f64>,
}

impl SparseScaler {
    /// Fits on `n ≥ 2` rows of `p` features (row-major).
    pub fn fit(x: &[f32], n: usize, p: usize) -> SparseScaler {
        assert!(n >= 2 && x.len() == n * p, "sparse scaler: wrong shape");
        let root = |v: f32| f64::from(v.max(0.0).sqrt());
        let mut sum = vec![0.0f64; p];
        let mut zeros = vec![0usize; p];
        for row in x.chunks_exact(p) {
            for ((s, z), &v) in sum.iter_mut().zip(zeros.iter_mut()).zip(row) {
                let r = root(v);
                *s += r;
                *z += usize::from(r == 0.0);
            }
        }
        let mean: Vec<f64> = sum.iter().map(|s| s / n as f64).collect();
        let mut ss = vec![0.0f64; p];
        for row in x.chunks_exact(p) {
            for ((s, m), &v) in ss.iter_mut().zip(&mean).zip(row) {
                let d = root(v) - m;
                *s += d * d;
            }
        }
        let scale = ss
            .iter()
            .zip(&zeros)
            .map(|(s, &z)| (s / (n - 1) as f64).sqrt() + (z as f64 / n as f64).powi(4) + 1e-8)
            .collect();
        SparseScaler { mean, scale }
    }

    /// The scaled value of feature `j`.
    #[inline]
    pub fn apply_one(&self, j: usize, v: f32) -> f64 {
        let s = f64::from(v.max(0.0).sqrt());
        if s == 0.0 {
            0.0
        } else {
            (s - self.mean[j]) / self.scale[j]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dilations_are_powers_of_two_up_to_a_ninth_of_the_window() {
        assert_eq!(HydraTransform::dilations_for(9), vec![1]);
        assert_eq!(HydraTransform::dilations_for(100), vec![1, 2, 4, 8]);
        assert_eq!(HydraTransform::dilations_for(129), vec![1, 2, 4, 8, 16]);
    }

    /// One group written out: the counts of a univariate window against a direct convolution.
    #[test]
    fn counts_are_those_of_the_competing_kernels() {
        let (w, k, g) = (20usize, 3usize, 2usize);
        let t = HydraTransform::fit(w, 1, k, g, 8, 4).unwrap();
        assert_eq!(t.n_features(), t.dilations().len() * 2 * g * k);
        let x: Vec<f32> = (0..w)
            .map(|i| ((i * 7) % 5) as f32 - 2.0 + 0.1 * i as f32)
            .collect();
        let mut out = vec![0.0; t.n_features()];
        t.transform_window(&x, &mut out, &mut t.scratch());
        // Dilation 1, raw series: group 0's max then min features.
        let mut want_max = vec![0.0f32; k];
        let mut want_min = vec![0.0f32; k];
        for i in 0..w {
            let y: Vec<f32> = (0..k)
                .map(|kk| {
                    (0..9)
                        .map(|j| {
                            let at = i as isize + j as isize - 4;
                            let v = if (0..w as isize).contains(&at) {
                                x[at as usize]
                            } else {
                                0.0
                            };
                            t.weights[kk * 9 + j] * v
                        })
                        .sum()
                })
                .collect();
            let bi = (0..k).fold(0, |b, kk| if y[kk] > y[b] { kk } else { b });
            let wi = (0..k).fold(0, |b, kk| if y[kk] < y[b] { kk } else { b });
            want_max[bi] += y[bi];
            want_min[wi] += 1.0;
        }
        for kk in 0..k {
            assert!(
                (out[kk] - want_max[kk]).abs() < 1e-5,
                "{out:?} {want_max:?}"
            );
            assert_eq!(out[k + kk], want_min[kk]);
        }
        assert_eq!(out[k..2 * k].iter().sum::<f32>(), w as f32);
        // The differences: w - 1 steps of min counts.
        assert_eq!(out[3 * k..4 * k].iter().sum::<f32>(), (w - 1) as f32);
        // Each kernel has mean 0 and absolute sum 1.
        for kern in t.weights.chunks(9) {
            assert!(kern.iter().sum::<f32>().abs() < 1e-6);
            assert!((kern.iter().map(|v| v.abs()).sum::<f32>() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn the_sparse_scaler_standardises_non_zero_roots() {
        // Two features over three rows: [4, 0], [1, -2], [9, 4].
        let x = [4.0f32, 0.0, 1.0, -2.0, 9.0, 4.0];
        let s = SparseScaler::fit(&x, 3, 2);
        assert_eq!(s.mean, vec![2.0, 2.0 / 3.0]);
        assert!((s.scale[0] - (1.0 + 1e-8)).abs() < 1e-12);
        let sd1 = ((4.0 / 9.0 + 4.0 / 9.0 + 16.0 / 9.0) / 2.0f64).sqrt();
        assert!((s.scale[1] - (sd1 + (2.0f64 / 3.0).powi(4) + 1e-8)).abs() < 1e-12);
        assert_eq!(s.apply_one(1, -2.0), 0.0);
        assert!((s.apply_one(0, 9.0) - 1.0 / s.scale[0]).abs() < 1e-12);
    }
}
