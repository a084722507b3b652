//! MultiRocket (Tan, Dempster, Bergmeir and Webb, *MultiRocket: multiple pooling operators and
//! transformations for fast and effective time series classification*, DMKD 2022), as aeon's
//! `MultiRocket` computes it (multivariate and univariate alike).
//!
//! MiniRocket's 84 kernels and their dilations, channel combinations and biases
//! ([`MiniRocketTransform`]) fitted twice: on the windows and on their first differences
//! (`w - 1` steps, so its own dilations). For every bias of both, four pooling operators of
//! the convolution output `C` minus the bias, in aeon's order:
//!
//! * PPV, the proportion of positive values;
//! * LSPV, the longest stretch of positive values (aeon: the longest gap between two positions
//!   where `C < b`, counting from position 0 and to the last position);
//! * MPV, the mean of the positive values; aeon sums `C + b` (not `C - b`) over the positions
//!   where `C > b`, and so do we, to give its features; 0 when there are none;
//! * MIPV, the mean index of the positive values, -1 when there are none.
//!
//! Features are laid out as aeon's: `[PPV, LSPV, MPV, MIPV]` of the raw windows, each a block of
//! `n` (one value per bias), then the same four blocks of the differences. aeon's default
//! `n_kernels = 6250` gives `84 · 74 = 6,216` biases per representation and 49,728 features.
//!
//! **aeon's transform of the differences reads the four taps before the kernel's centre one
//! step late** (`end = n_timepoints - padding` where the differenced series has
//! `n_timepoints - 1` steps), while its biases of the differences are fitted on the correct
//! convolution. We compute the same (`lag` 1 in `minirocket.rs`'s `channel_arrays`), so that
//! features equal aeon's; at dilation 1 the tap before the centre then coincides with it.
//! Tested against aeon on a fixture (`tests/fixtures/make_multirocket_hydra_fixture.py`).
//!
//! **aeon convolves the differences over the channel combinations drawn for the raw
//! windows** (`_transform_multi` reads `n_channels_per_combination` and `channel_indices` of
//! `parameters`, not of `parameters1`), though it fitted the differences' biases on
//! combinations of their own; we do the same ([`MultiRocketTransform::from_parts`]).
//!
//! The random draws (channels per pair, the training window of each pair's biases) come from
//! ChaCha8 streams of the seed, as MiniRocket's: same distribution as aeon's, other draws.

use proprio_data::Windows;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::minirocket::{check_windows, Scratch};
use crate::{check_input_shape, MiniRocketTransform, ModelError};

/// The pooling operators per bias.
pub const N_POOLING: usize = 4;
/// Seed offset of the differences' draws (the raw windows' use the seed itself).
const DIFF_SEED: u64 = 0x6d75_6c74_6964_6966;

/// The shortest window: its differences need MiniRocket's 9 steps.
pub const MIN_STEPS: usize = 10;

/// Biases pooled together: the lanes of [`pooled`].
const LANES: usize = 8;

/// The four pooled features of `C - b` over `c` for up to [`LANES`] biases `b` at once, as
/// aeon's `_transform_multi` computes them for each bias (the same sums in the same order),
/// one pass over `c` with the biases in lanes and no branches. Lanes beyond `biases.len()`
/// hold NaN and are not returned.
#[inline(always)]
fn pooled(c: &[f32], biases: &[f32]) -> [[f32; N_POOLING]; LANES] {
    let mut b = [f32::NAN; LANES];
    b[..biases.len()].copy_from_slice(biases);
    let mut count = [0i32; LANES];
    let mut index = [0i32; LANES];
    let mut sum = [0.0f64; LANES];
    let mut last = [0i32; LANES];
    let mut max_stretch = [0i32; LANES];
    for (j, &v) in c.iter().enumerate() {
        let j = j as i32;
        for l in 0..LANES {
            let (pos, neg) = (v > b[l], v < b[l]);
            count[l] += i32::from(pos);
            index[l] += if pos { j } else { 0 };
            sum[l] += if pos { f64::from(v + b[l]) } else { 0.0 };
            // The longest gap between positions below the bias (from position 0).
            let stretch = j - last[l];
            max_stretch[l] = if neg && stretch > max_stretch[l] {
                stretch
            } else {
                max_stretch[l]
            };
            last[l] = if neg { j } else { last[l] };
        }
    }
    let mut out = [[0.0f32; N_POOLING]; LANES];
    for l in 0..biases.len() {
        // And to the last position.
        let stretch = (c.len() as i32 - 1 - last[l]).max(max_stretch[l]);
        let ppv = f64::from(count[l]);
        let (mpv, mipv) = if count[l] > 0 {
            (sum[l] / ppv, f64::from(index[l]) / ppv)
        } else {
            (0.0, -1.0)
        };
        out[l] = [
            (ppv / c.len() as f64) as f32,
            stretch as f32,
            mpv as f32,
            mipv as f32,
        ];
    }
    out
}

/// The pooled features of every bias of a pair into `out` (`[PPV, LSPV, MPV, MIPV]` blocks of
/// `n`, the pair's features from `f0`), in AVX2 where the processor has it (the same
/// operations in wider registers: the same numbers).
fn pool_pair(c: &[f32], biases: &[f32], f0: usize, n: usize, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2.
        return unsafe { pool_pair_avx2(c, biases, f0, n, out) };
    }
    pool_pair_any(c, biases, f0, n, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn pool_pair_avx2(c: &[f32], biases: &[f32], f0: usize, n: usize, out: &mut [f32]) {
    pool_pair_any(c, biases, f0, n, out)
}

#[inline(always)]
fn pool_pair_any(c: &[f32], biases: &[f32], f0: usize, n: usize, out: &mut [f32]) {
    for (i, chunk) in biases.chunks(LANES).enumerate() {
        let values = pooled(c, chunk);
        for (l, v) in values.iter().take(chunk.len()).enumerate() {
            let f = f0 + i * LANES + l;
            for (m, &x) in v.iter().enumerate() {
                out[m * n + f] = finite(x);
            }
        }
    }
}

/// numpy's `nan_to_num` in `f32`.
#[inline]
fn finite(v: f32) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(f32::MIN, f32::MAX)
    }
}

/// Work buffers of one window.
pub(crate) struct MultiScratch {
    raw: Scratch,
    diff: Scratch,
    /// The window's first differences, time-major.
    dx: Vec<f32>,
}

/// The fitted MultiRocket transform: MiniRocket's parameters on the windows and on their first
/// differences.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MultiRocketTransform {
    raw: MiniRocketTransform,
    diff: MiniRocketTransform,
}

impl MultiRocketTransform {
    /// Fits both representations on training windows (at least [`MIN_STEPS`] steps):
    /// `n_kernels` features asked per representation (aeon's `n_kernels`, 6,250 by default;
    /// rounded down to a multiple of 84), at most `max_dilations` per kernel.
    pub fn fit(
        windows: &Windows,
        n_kernels: usize,
        max_dilations: usize,
        seed: u64,
    ) -> Result<Self, ModelError> {
        check_steps(windows)?;
        check_windows(windows)?;
        let raw = MiniRocketTransform::fit(windows, n_kernels, max_dilations, seed)?;
        let diff = MiniRocketTransform::fit(
            &differences(windows),
            n_kernels,
            max_dilations,
            seed ^ DIFF_SEED,
        )?;
        Self::from_parts(raw, diff)
    }

    /// A transform from both representations' fitted parameters (e.g. aeon's): `diff` reads
    /// windows one step shorter than `raw`, with as many features. As aeon's transform does,
    /// the differences are then convolved over the channel combinations of `raw` (pair by
    /// pair), not over those `diff`'s biases were fitted with.
    pub fn from_parts(
        raw: MiniRocketTransform,
        diff: MiniRocketTransform,
    ) -> Result<Self, ModelError> {
        let diff = diff
            .with_channels_of(&raw)
            .map_err(ModelError::InvalidParams)?;
        let t = MultiRocketTransform { raw, diff };
        t.validate().map_err(ModelError::InvalidParams)?;
        Ok(t)
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        self.raw.validate()?;
        self.diff.validate()?;
        let ((w, c), (w1, c1)) = (self.raw.input_shape(), self.diff.input_shape());
        if w1 + 1 != w || c1 != c {
            return Err(format!(
                "the differences' transform reads {w1} × {c1}, the windows are {w} × {c}"
            ));
        }
        if self.raw.n_features() != self.diff.n_features() {
            return Err(format!(
                "{} biases of the windows, {} of their differences",
                self.raw.n_features(),
                self.diff.n_features()
            ));
        }
        Ok(())
    }

    /// The transform of the windows.
    pub fn raw(&self) -> &MiniRocketTransform {
        &self.raw
    }
    /// The transform of the first differences.
    pub fn diff(&self) -> &MiniRocketTransform {
        &self.diff
    }
    /// Number of features: 4 per bias of each representation.
    pub fn n_features(&self) -> usize {
        N_POOLING * (self.raw.n_features() + self.diff.n_features())
    }
    /// The `(w, c)` window shape.
    pub fn input_shape(&self) -> (usize, usize) {
        self.raw.input_shape()
    }

    pub(crate) fn scratch(&self) -> MultiScratch {
        let (w, c) = self.raw.input_shape();
        MultiScratch {
            raw: Scratch::new(w, c),
            diff: Scratch::new(w - 1, c),
            dx: vec![0.0; (w - 1) * c],
        }
    }

    /// The features of every window, `windows.len() × n_features` row-major, in parallel over
    /// windows; non-finite values become finite as aeon's `nan_to_num` makes them.
    pub fn transform(&self, windows: &Windows) -> Result<Vec<f32>, ModelError> {
        check_input_shape("MultiRocket transform", self.input_shape(), windows)?;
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

    /// One window's features into `out`.
    pub(crate) fn transform_window(&self, x: &[f32], out: &mut [f32], s: &mut MultiScratch) {
        let n = self.raw.n_features();
        let c = self.raw.input_shape().1;
        let (head, tail) = out.split_at_mut(N_POOLING * n);
        self.raw
            .for_each_pair(x, &mut s.raw, 0, |f0, region, biases| {
                pool_pair(region, biases, f0, n, head)
            });
        for (o, (a, b)) in s.dx.iter_mut().zip(x.iter().zip(&x[c..])) {
            *o = b - a;
        }
        self.diff
            .for_each_pair(&s.dx, &mut s.diff, 1, |f0, region, biases| {
                pool_pair(region, biases, f0, n, tail)
            });
    }
}

/// The first differences of every window (`w - 1` steps), labels and episodes kept.
fn differences(windows: &Windows) -> Windows {
    let (w, c) = (windows.w, windows.c);
    let mut out = Windows::new(w - 1, c);
    let mut dx = vec![0.0f32; (w - 1) * c];
    for i in 0..windows.len() {
        let x = windows.get(i);
        for (o, (a, b)) in dx.iter_mut().zip(x.iter().zip(&x[c..])) {
            *o = b - a;
        }
        out.push(
            &dx,
            windows.labels[i],
            windows.episodes[i],
            windows.starts[i],
        );
    }
    out
}

/// Windows long enough for the differences' kernels, with a message that says what to change.
pub(crate) fn check_steps(windows: &Windows) -> Result<(), ModelError> {
    if windows.w < MIN_STEPS {
        return Err(ModelError::Data(format!(
            "MultiRocket needs windows of at least {MIN_STEPS} time steps (its kernels span 9 steps of the windows' first differences), \
             these have {}: use a longer window (--window {MIN_STEPS} or more)",
            windows.w
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The operators written out on a small output, several biases at once.
    #[test]
    fn pooling_operators_follow_aeon() {
        let c = [1.0f32, 3.0, -1.0, 0.5, 4.0, 4.0, 0.0];
        let out = pooled(&c, &[0.5, 9.0]);
        let [ppv, lspv, mpv, mipv] = out[0];
        assert_eq!(ppv, 4.0 / 7.0);
        // Below the bias at 2 and 6: gaps 2, 4, and 0 to the end.
        assert_eq!(lspv, 4.0);
        // aeon adds the bias: (1.5 + 3.5 + 4.5 + 4.5) / 4.
        assert_eq!(mpv, 3.5);
        assert_eq!(mipv, (0.0 + 1.0 + 4.0 + 5.0) / 4.0);
        // All below: the longest gap is one step.
        assert_eq!(out[1], [0.0, 1.0, 0.0, -1.0]);
        // None below: the whole output, to its last position.
        assert_eq!(pooled(&c, &[-5.0])[0][1], 6.0);
        // More biases than lanes, into their blocks.
        let biases: Vec<f32> = (0..11).map(|i| i as f32 * 0.5 - 1.0).collect();
        let mut all = vec![0.0; 4 * 11];
        pool_pair(&c, &biases, 0, 11, &mut all);
        for (i, &b) in biases.iter().enumerate() {
            let one = pooled(&c, &[b])[0];
            for m in 0..4 {
                assert_eq!(all[m * 11 + i], one[m], "bias {b}, operator {m}");
            }
        }
        assert_eq!(finite(f32::NAN), 0.0);
        assert_eq!(finite(f32::INFINITY), f32::MAX);
    }
}
