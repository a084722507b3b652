//! MiniRocket (Dempster, Schmidt and Webb, *MINIROCKET: A Very Fast (Almost) Deterministic
//! Transform for Time Series Classification*, KDD 2021), multivariate, as the authors'
//! reference code and aeon's `MiniRocket` (formerly `MiniRocketMultivariate`) compute it,
//! with the ridge classifier of aeon's `MiniRocketClassifier`. Not one of the paper's
//! classifiers: an extra model (kind `minirocket`).
//!
//! **Transform** ([`MiniRocketTransform`]). 84 fixed kernels of length 9: weight -1
//! everywhere and 2 at three of the nine positions (every choice of three). Each kernel is
//! applied at a set of dilations spread exponentially up to `(w - 1) / 8`
//! ([`fit_dilations`]), with zero padding of `4 d` on each side for every other
//! (kernel, dilation) pair and none for the rest. For a multivariate window each
//! (dilation, kernel) pair sums its kernel's output over a random subset of 1 to 9 channels.
//! Each pair has a few biases, quantiles (at the golden-ratio sequence `k φ mod 1`) of its
//! output on one random training window; a feature is the proportion of positive values
//! (PPV) of the output minus a bias. 10,000 requested features give `84 · ⌊10000 / 84⌋ =
//! 9,996`. The computation follows aeon's step by step in `f32` (the same sums in the same
//! order), so features match aeon's given the same dilations, channels and biases (tested on
//! a fixture aeon writes, `tests/fixtures/make_minirocket_fixture.py`). The random choices
//! (channels, the window of each pair's biases) come from ChaCha8 streams of the seed, not
//! numpy's generator: same distribution, other draws.
//!
//! **Classifier** ([`MiniRocket`]). Features standardised, then a ridge classifier with
//! `α` from `logspace(-3, 3, 10)` chosen by efficient leave-one-out, as scikit-learn's
//! `RidgeClassifierCV` ([`crate::ridge`]). Its argmax is the prediction.
//!
//! **Probabilities.** A ridge classifier has scores, not probabilities (aeon's
//! `predict_proba` is one-hot), but the majority vote (eq. 6) sums probabilities. They are
//! `softmax(β s)` of the ridge scores `s`, with the inverse temperature `β` fitted by maximum
//! likelihood on *held-out* scores: for every training window, its scores from the ridge fitted
//! without that window's whole episode, obtained in closed form from the same decomposition
//! that chose `α` (no refit, no training data set aside). Held out by episode, not by window:
//! the overlapping windows of one episode are near copies, and scores with a neighbour in the
//! fit would be overconfident. We chose this over a logistic head because it keeps the ridge's
//! decisions (and so its accuracy) exactly, costs nothing extra, and uses every training
//! episode for the fit; a logistic regression on ~10,000 features would need its own
//! regularisation and iterations, and its probabilities calibrated on its own training
//! windows would be overconfident all the same. `β` is bounded to `[0.01, 100]` (scores are in
//! units of the `±1` targets): with separable held-out scores the likelihood keeps rising and
//! the bound is reached.
//!
//! Cost: the transform is `O(n · w · 84 · dilations · (channels + features per pair))`, in
//! parallel over windows; the ridge `O(n p min(n, p) + min(n, p)³)` for `n` windows of `p`
//! features, so thousands of training windows take seconds and tens of thousands minutes
//! (train on a larger stride).

use proprio_data::Windows;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::head::{check_memory, ridge_windows, SoftmaxRidge};
use crate::ridge::{default_alphas, Standardizer};
use crate::{
    assert_input_shape, check_input_shape, Classifier, ModelError, TimeSteps, Trainer, TrainingSet,
};

/// Length of every kernel: the shortest window MiniRocket reads.
pub const KERNEL_LENGTH: usize = 9;
/// Number of kernels (3 of 9 positions weighted 2).
pub const N_KERNELS: usize = 84;
/// Most channels one (dilation, kernel) pair sums over.
const MAX_COMBINATION_CHANNELS: usize = 9;

/// The 84 kernels: the positions of the three weights 2, in `itertools.combinations(range(9),
/// 3)` order (the reference's).
const fn kernels() -> [[usize; 3]; N_KERNELS] {
    let mut out = [[0usize; 3]; N_KERNELS];
    let mut i = 0;
    let mut a = 0;
    while a < 9 {
        let mut b = a + 1;
        while b < 9 {
            let mut c = b + 1;
            while c < 9 {
                out[i] = [a, b, c];
                i += 1;
                c += 1;
            }
            b += 1;
        }
        a += 1;
    }
    out
}
const KERNELS: [[usize; 3]; N_KERNELS] = kernels();

/// The reference's `_fit_dilations`: for windows of `n_timepoints` steps and `n_features`
/// features, the distinct dilations `⌊2^(i · log2((w - 1) / 8) / (D - 1))⌋`, `i < D =
/// min(⌊n_features / 84⌋, max_dilations)`, and the number of features of each kernel at
/// each dilation (proportional to how often the dilation occurs, the remainder handed out
/// from the smallest dilation on).
///
/// ```
/// let (d, f) = proprio_models::minirocket_dilations(100, 10_000, 32);
/// assert_eq!(d.first(), Some(&1));
/// assert!(*d.last().unwrap() <= 99 / 8);
/// assert_eq!(f.iter().sum::<usize>(), 10_000 / 84);
/// ```
pub fn fit_dilations(
    n_timepoints: usize,
    n_features: usize,
    max_dilations: usize,
) -> (Vec<usize>, Vec<usize>) {
    assert!(n_timepoints >= KERNEL_LENGTH && n_features >= N_KERNELS && max_dilations >= 1);
    let per_kernel = n_features / N_KERNELS;
    let num = per_kernel.min(max_dilations);
    let multiplier = per_kernel as f64 / num as f64;
    let max_exponent = ((n_timepoints - 1) as f64 / 8.0).log2();
    // np.logspace(0, max_exponent, num, base=2).astype(np.int32): numpy's linspace is
    // i * (stop / (num - 1)), its last point exactly `stop`.
    let mut values: Vec<usize> = (0..num)
        .map(|i| {
            let y = if num == 1 {
                0.0
            } else if i == num - 1 {
                max_exponent
            } else {
                i as f64 * (max_exponent / (num - 1) as f64)
            };
            2f64.powf(y) as usize
        })
        .collect();
    values.sort_unstable();
    let mut dilations: Vec<usize> = Vec::new();
    let mut counts: Vec<usize> = Vec::new();
    for v in values {
        if dilations.last() == Some(&v) {
            *counts.last_mut().unwrap() += 1;
        } else {
            dilations.push(v);
            counts.push(1);
        }
    }
    let mut per_dilation: Vec<usize> = counts
        .iter()
        .map(|&c| (c as f64 * multiplier) as usize)
        .collect();
    let mut remainder = per_kernel - per_dilation.iter().sum::<usize>();
    let mut i = 0;
    while remainder > 0 {
        per_dilation[i] += 1;
        remainder -= 1;
        i = (i + 1) % per_dilation.len();
    }
    (dilations, per_dilation)
}

/// The reference's `_quantiles(n)`: `(k φ) mod 1` for `k = 1..=n`, `φ` the golden ratio.
fn quantiles(n: usize) -> Vec<f32> {
    let phi = (5f64.sqrt() + 1.0) / 2.0;
    (1..=n).map(|k| ((k as f64 * phi) % 1.0) as f32).collect()
}

/// numba's `np.quantile` (which the reference's jitted `_fit_biases` calls) of sorted values:
/// rank `1 + (n - 1) q`, linear between the neighbouring order statistics, in `f64`.
fn quantile_of_sorted(sorted: &[f64], q: f32) -> f32 {
    let n = sorted.len();
    if n == 1 {
        return sorted[0] as f32;
    }
    let percentile = f64::from(q) * 100.0;
    let val = if percentile == 100.0 {
        sorted[n - 1]
    } else if percentile == 0.0 {
        sorted[0]
    } else {
        let rank = 1.0 + (n - 1) as f64 * (percentile / 100.0);
        let f = rank.floor();
        let m = rank - f;
        let k = f as usize - 1;
        sorted[k] * (1.0 - m) + sorted[k + 1] * m
    };
    val as f32
}

/// One channel's `C_alpha` (the sum of `-x` over the nine dilated taps) and `C_gamma` (the
/// nine taps of `3x`, zero where they fall in the padding), built as the reference builds
/// them: `alpha` holds `w` values, `gamma` `9 w`. The four taps before the centre lie
/// `(4 - g) d - lag` steps back: `lag` is 0 but for aeon's MultiRocket transform of first
/// differences (see `multirocket.rs`), which reads them one step late.
fn channel_arrays(x: &[f32], d: usize, lag: usize, alpha: &mut [f32], gamma: &mut [f32]) {
    let t_len = x.len();
    for t in 0..t_len {
        alpha[t] = -x[t];
        gamma[4 * t_len + t] = 3.0 * x[t];
    }
    // Taps before the centre: index g shifts by (4 - g) d.
    for g in 0..4 {
        let off = (4 - g) * d - lag;
        let row = &mut gamma[g * t_len..(g + 1) * t_len];
        row[..off].fill(0.0);
        for t in off..t_len {
            alpha[t] += -x[t - off];
            row[t] = 3.0 * x[t - off];
        }
    }
    // Taps after the centre: index g reads (g - 4) d ahead.
    for g in 5..9 {
        let off = (g - 4) * d;
        let row = &mut gamma[g * t_len..(g + 1) * t_len];
        for t in 0..t_len - off {
            alpha[t] += -x[t + off];
            row[t] = 3.0 * x[t + off];
        }
        row[t_len - off..].fill(0.0);
    }
}

/// Work buffers of one window.
pub(crate) struct Scratch {
    /// The window channel-major, `c × w`.
    x: Vec<f32>,
    /// `c × w`.
    alpha: Vec<f32>,
    /// `c × 9 × w`.
    gamma: Vec<f32>,
    /// One (dilation, kernel) output, `w`.
    out: Vec<f32>,
}

impl Scratch {
    pub(crate) fn new(w: usize, c: usize) -> Scratch {
        Scratch {
            x: vec![0.0; w * c],
            alpha: vec![0.0; w * c],
            gamma: vec![0.0; 9 * w * c],
            out: vec![0.0; w],
        }
    }

    /// Loads a window given time-major (`[step][channel]`, as [`Windows`] stores it).
    fn load(&mut self, window: &[f32], w: usize, c: usize) {
        for t in 0..w {
            for ch in 0..c {
                self.x[ch * w + t] = window[t * c + ch];
            }
        }
    }

    /// `C_alpha`, `C_gamma` of the listed channels at dilation `d` (taps before the centre
    /// `lag` steps late, see [`channel_arrays`]).
    fn dilate(&mut self, channels: impl Iterator<Item = usize>, w: usize, d: usize, lag: usize) {
        for ch in channels {
            channel_arrays(
                &self.x[ch * w..(ch + 1) * w],
                d,
                lag,
                &mut self.alpha[ch * w..(ch + 1) * w],
                &mut self.gamma[ch * 9 * w..(ch + 1) * 9 * w],
            );
        }
    }

    /// The output of `kernel` summed over `channels` (after [`Scratch::dilate`]), into `out`:
    /// per channel `((C_alpha + C_gamma[a]) + C_gamma[b]) + C_gamma[c]`, channels added in
    /// order, as the reference.
    fn kernel_output(&mut self, channels: &[u32], kernel: usize, w: usize) {
        let [a, b, c] = KERNELS[kernel];
        self.out.fill(0.0);
        for &ch in channels {
            let ch = ch as usize;
            let al = &self.alpha[ch * w..(ch + 1) * w];
            let g = &self.gamma[ch * 9 * w..(ch + 1) * 9 * w];
            let (ga, gb, gc) = (
                &g[a * w..(a + 1) * w],
                &g[b * w..(b + 1) * w],
                &g[c * w..(c + 1) * w],
            );
            for t in 0..w {
                self.out[t] += ((al[t] + ga[t]) + gb[t]) + gc[t];
            }
        }
    }
}

/// Proportion of `values` above `bias`, as the reference's `_PPV(C, b).mean()` (an `f64`
/// mean, stored as `f32`).
#[inline]
fn ppv(values: &[f32], bias: f32) -> f32 {
    let count: u32 = values.iter().map(|&v| u32::from(v > bias)).sum();
    (f64::from(count) / values.len() as f64) as f32
}

/// The fitted MiniRocket transform: dilations, features per dilation, the channels of each
/// (dilation, kernel) pair and the biases. Maps a window of `w × c` to
/// [`MiniRocketTransform::n_features`] PPV features, ordered by dilation, then kernel, then
/// bias (the reference's order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MiniRocketTransform {
    n_timepoints: usize,
    n_channels: usize,
    dilations: Vec<usize>,
    features_per_dilation: Vec<usize>,
    /// Start of each pair's channels in `channels` (`84 · dilations + 1` offsets).
    offsets: Vec<usize>,
    channels: Vec<u32>,
    biases: Vec<f32>,
}

impl MiniRocketTransform {
    /// Fits dilations, channel combinations and biases on training windows, as the
    /// reference's `fit` (channels and bias windows drawn from `seed`).
    pub fn fit(
        windows: &Windows,
        n_features: usize,
        max_dilations: usize,
        seed: u64,
    ) -> Result<Self, ModelError> {
        check_windows(windows)?;
        if n_features < N_KERNELS {
            return Err(ModelError::InvalidParams(format!(
                "n_features must be at least {N_KERNELS} (one per kernel), got {n_features}"
            )));
        }
        if max_dilations == 0 {
            return Err(ModelError::InvalidParams(
                "max_dilations must be at least 1, got 0".into(),
            ));
        }
        let (w, c) = (windows.w, windows.c);
        let (dilations, per_dilation) = fit_dilations(w, n_features, max_dilations);
        let n_pairs = N_KERNELS * dilations.len();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let max_ch = c.min(MAX_COMBINATION_CHANNELS);
        let max_exponent = ((max_ch + 1) as f64).log2();
        let mut combinations = Vec::with_capacity(n_pairs);
        let mut pool: Vec<usize> = (0..c).collect();
        for _ in 0..n_pairs {
            // ⌊2^U(0, log2(max + 1))⌋ channels, a uniform subset of them.
            let u: f64 = rng.random::<f64>() * max_exponent;
            let k = (2f64.powf(u) as usize).clamp(1, max_ch);
            for i in 0..k {
                let j = i + rng.random_range(0..c - i);
                pool.swap(i, j);
            }
            combinations.push(pool[..k].to_vec());
        }
        let mut pick = ChaCha8Rng::seed_from_u64(seed);
        pick.set_stream(1);
        let examples: Vec<usize> = (0..n_pairs)
            .map(|_| pick.random_range(0..windows.len()))
            .collect();
        let placeholder = vec![0.0; N_KERNELS * per_dilation.iter().sum::<usize>()];
        Self::from_parts(w, c, dilations, per_dilation, &combinations, placeholder)?
            .with_biases_from(windows, &examples)
    }

    /// A transform from its parts (e.g. another implementation's fitted parameters):
    /// `combinations` lists the channels of each (dilation, kernel) pair, dilation-major.
    pub fn from_parts(
        n_timepoints: usize,
        n_channels: usize,
        dilations: Vec<usize>,
        features_per_dilation: Vec<usize>,
        combinations: &[Vec<usize>],
        biases: Vec<f32>,
    ) -> Result<Self, ModelError> {
        let mut offsets = Vec::with_capacity(combinations.len() + 1);
        let mut channels = Vec::new();
        offsets.push(0);
        for comb in combinations {
            channels.extend(comb.iter().map(|&ch| ch.min(u32::MAX as usize) as u32));
            offsets.push(channels.len());
        }
        let t = MiniRocketTransform {
            n_timepoints,
            n_channels,
            dilations,
            features_per_dilation,
            offsets,
            channels,
            biases,
        };
        t.validate().map_err(ModelError::InvalidParams)?;
        Ok(t)
    }

    /// The same transform with each pair's biases recomputed from the training window
    /// `examples[pair]` (the reference's `_fit_biases` given its random draws).
    pub fn with_biases_from(
        mut self,
        windows: &Windows,
        examples: &[usize],
    ) -> Result<Self, ModelError> {
        check_windows(windows)?;
        self.check_shape(windows)?;
        let n_pairs = self.n_pairs();
        if examples.len() != n_pairs || examples.iter().any(|&e| e >= windows.len()) {
            return Err(ModelError::InvalidParams(format!(
                "one training window per (dilation, kernel) pair: {n_pairs} indices below {}",
                windows.len()
            )));
        }
        let (w, c) = (self.n_timepoints, self.n_channels);
        let q = quantiles(self.biases.len());
        let starts = self.feature_starts();
        let per_pair: Vec<Vec<f32>> = (0..n_pairs)
            .into_par_iter()
            .map_init(
                || Scratch::new(w, c),
                |s, pair| {
                    let (j, kernel) = (pair / N_KERNELS, pair % N_KERNELS);
                    s.load(windows.get(examples[pair]), w, c);
                    let chans = self.pair_channels(pair);
                    s.dilate(chans.iter().map(|&ch| ch as usize), w, self.dilations[j], 0);
                    s.kernel_output(chans, kernel, w);
                    let mut sorted: Vec<f64> = s.out.iter().map(|&v| f64::from(v)).collect();
                    sorted.sort_unstable_by(f64::total_cmp);
                    let f0 = starts[pair];
                    (f0..f0 + self.features_per_dilation[j])
                        .map(|f| quantile_of_sorted(&sorted, q[f]))
                        .collect()
                },
            )
            .collect();
        self.biases = per_pair.concat();
        Ok(self)
    }

    /// The same transform over the channel combinations of `other`, pair by pair (cycling
    /// through `other`'s pairs should it have fewer).
    pub(crate) fn with_channels_of(mut self, other: &MiniRocketTransform) -> Result<Self, String> {
        let m = other.n_pairs();
        let mut offsets = vec![0];
        let mut channels = Vec::new();
        for pair in 0..self.n_pairs() {
            channels.extend_from_slice(other.pair_channels(pair % m));
            offsets.push(channels.len());
        }
        self.offsets = offsets;
        self.channels = channels;
        self.validate()?;
        Ok(self)
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        let (w, c) = (self.n_timepoints, self.n_channels);
        if w < KERNEL_LENGTH || c == 0 {
            return Err(format!(
                "windows of {w} steps and {c} channels: MiniRocket needs at least {KERNEL_LENGTH} steps and 1 channel"
            ));
        }
        if self.dilations.is_empty() || self.dilations.len() != self.features_per_dilation.len() {
            return Err("one feature count per dilation, at least one dilation".into());
        }
        if let Some(d) = self.dilations.iter().find(|&&d| d == 0 || 8 * d >= w) {
            return Err(format!(
                "dilation {d} does not fit windows of {w} steps (1 ≤ d ≤ (w - 1) / 8)"
            ));
        }
        if self.features_per_dilation.contains(&0) {
            return Err("every dilation has at least one feature per kernel".into());
        }
        let n_pairs = self.n_pairs();
        if self.offsets.len() != n_pairs + 1 || self.offsets[n_pairs] != self.channels.len() {
            return Err(format!(
                "{} channel combinations for {n_pairs} (dilation, kernel) pairs",
                self.offsets.len().saturating_sub(1)
            ));
        }
        for pair in 0..n_pairs {
            let (a, b) = (self.offsets[pair], self.offsets[pair + 1]);
            if a >= b || b > self.channels.len() {
                return Err(format!("pair {pair} has no channel"));
            }
            let chans = &self.channels[a..b];
            if chans.iter().any(|&ch| ch as usize >= c) {
                return Err(format!(
                    "pair {pair} names a channel beyond the {c} channels"
                ));
            }
            for (i, ch) in chans.iter().enumerate() {
                if chans[..i].contains(ch) {
                    return Err(format!("pair {pair} lists channel {ch} twice"));
                }
            }
        }
        let n_features = N_KERNELS * self.features_per_dilation.iter().sum::<usize>();
        if self.biases.len() != n_features {
            return Err(format!(
                "{} biases for {n_features} features",
                self.biases.len()
            ));
        }
        if self.biases.iter().any(|b| !b.is_finite()) {
            return Err("biases must be finite".into());
        }
        Ok(())
    }

    fn check_shape(&self, windows: &Windows) -> Result<(), ModelError> {
        check_input_shape(
            "MiniRocket transform",
            (self.n_timepoints, self.n_channels),
            windows,
        )
    }

    fn n_pairs(&self) -> usize {
        N_KERNELS * self.dilations.len()
    }

    fn pair_channels(&self, pair: usize) -> &[u32] {
        &self.channels[self.offsets[pair]..self.offsets[pair + 1]]
    }

    /// Index of each pair's first feature.
    fn feature_starts(&self) -> Vec<usize> {
        let mut starts = Vec::with_capacity(self.n_pairs());
        let mut f = 0;
        for &nf in &self.features_per_dilation {
            for _ in 0..N_KERNELS {
                starts.push(f);
                f += nf;
            }
        }
        starts
    }

    /// Number of features of a window.
    pub fn n_features(&self) -> usize {
        self.biases.len()
    }
    /// The `(w, c)` window shape.
    pub fn input_shape(&self) -> (usize, usize) {
        (self.n_timepoints, self.n_channels)
    }
    /// The dilations, increasing.
    pub fn dilations(&self) -> &[usize] {
        &self.dilations
    }
    /// Features of each kernel at each dilation.
    pub fn features_per_dilation(&self) -> &[usize] {
        &self.features_per_dilation
    }
    /// The channels of (dilation `j`, kernel `k`) are `combination(84 j + k)`.
    pub fn combination(&self, pair: usize) -> Vec<usize> {
        self.pair_channels(pair)
            .iter()
            .map(|&c| c as usize)
            .collect()
    }
    /// The biases, in feature order.
    pub fn biases(&self) -> &[f32] {
        &self.biases
    }

    /// The features of every window, `windows.len() × n_features` row-major, in parallel over
    /// windows. Non-finite values give finite features (a NaN is above no bias).
    pub fn transform(&self, windows: &Windows) -> Result<Vec<f32>, ModelError> {
        self.check_shape(windows)?;
        let p = self.n_features();
        let d = windows.dim();
        let mut out = vec![0.0f32; windows.len() * p];
        out.par_chunks_mut(p)
            .zip(windows.data.par_chunks(d))
            .for_each_init(
                || Scratch::new(self.n_timepoints, self.n_channels),
                |s, (o, x)| self.transform_window(x, o, s),
            );
        Ok(out)
    }

    /// One window's features into `out`.
    fn transform_window(&self, window: &[f32], out: &mut [f32], s: &mut Scratch) {
        self.for_each_pair(window, s, 0, |f0, region, biases| {
            for (o, &b) in out[f0..f0 + biases.len()].iter_mut().zip(biases) {
                *o = ppv(region, b);
            }
        });
    }

    /// Calls `pool(first feature, output, biases)` for every (dilation, kernel) pair of one
    /// window (time-major), in feature order: `output` is the pair's convolution output,
    /// restricted to the steps where the kernel lies inside the window for every other pair
    /// (the reference's padding rule), `biases` the pair's. `lag` as in [`channel_arrays`] (0
    /// for MiniRocket).
    pub(crate) fn for_each_pair(
        &self,
        window: &[f32],
        s: &mut Scratch,
        lag: usize,
        mut pool: impl FnMut(usize, &[f32], &[f32]),
    ) {
        let (w, c) = (self.n_timepoints, self.n_channels);
        s.load(window, w, c);
        let mut f0 = 0;
        for (j, (&d, &nf)) in self
            .dilations
            .iter()
            .zip(&self.features_per_dilation)
            .enumerate()
        {
            s.dilate(0..c, w, d, lag);
            let padding = 4 * d;
            for kernel in 0..N_KERNELS {
                let pair = j * N_KERNELS + kernel;
                s.kernel_output(self.pair_channels(pair), kernel, w);
                // Every other pair reads only the steps where the kernel lies inside the window.
                let region = if (j % 2 + kernel) % 2 == 0 {
                    &s.out[..]
                } else {
                    &s.out[padding..w - padding]
                };
                pool(f0, region, &self.biases[f0..f0 + nf]);
                f0 += nf;
            }
        }
    }
}

/// What MiniRocket needs of training windows, with messages that say what to change.
pub(crate) fn check_windows(windows: &Windows) -> Result<(), ModelError> {
    if windows.is_empty() {
        return Err(ModelError::Data("no training windows".into()));
    }
    if windows.w < KERNEL_LENGTH {
        return Err(ModelError::Data(format!(
            "MiniRocket needs windows of at least {KERNEL_LENGTH} time steps (its kernels span {KERNEL_LENGTH} steps at dilation 1), \
             these have {}: use a longer window (--window {KERNEL_LENGTH} or more)",
            windows.w
        )));
    }
    windows
        .validate()
        .map_err(|e| ModelError::Data(e.to_string()))?;
    windows
        .check_finite()
        .map_err(|e| ModelError::Data(format!("{e}: clean or drop those steps before training")))?;
    Ok(())
}

/// Unchecked hyper-parameters of [`MiniRocket`]; [`MiniRocketParams::check`] validates them.
///
/// Defaults are aeon's `MiniRocketClassifier`:
///
/// | parameter | default |
/// | --- | --- |
/// | `n_features` | 10,000 (84 · ⌊n / 84⌋ = 9,996 used) |
/// | `max_dilations` | 32 (per kernel) |
/// | `alphas` | `logspace(-3, 3, 10)` (ridge regularisation grid) |
///
/// Class weights of the [`TrainingSet`] are the ridge's sample weights
/// (`RidgeClassifierCV(class_weight=...)`).
///
/// ```
/// use proprio_data::Windows;
/// use proprio_models::{Classifier, MiniRocket, Trainer, TrainingSet};
///
/// let params = MiniRocket::params();
/// assert_eq!(params.get_n_features(), 10_000);
/// assert_eq!(params.get_max_dilations(), 32);
///
/// // Two classes of 20-step windows: a rising and a falling ramp, with a wiggle.
/// let mut windows = Windows::new(20, 1);
/// for i in 0..12 {
///     let up = i % 2 == 0;
///     let x: Vec<f32> = (0..20)
///         .map(|t| if up { t as f32 } else { -(t as f32) } + (i as f32 * t as f32).sin())
///         .collect();
///     windows.push(&x, usize::from(up), i, 0);
/// }
/// let trainer = MiniRocket::params().n_features(840).check().unwrap();
/// let data = TrainingSet { windows: &windows, n_classes: 2, class_weight: None, seed: 0 };
/// let model = trainer.fit(&data).unwrap();
/// assert_eq!(model.score(&windows), 1.0);
/// assert!(MiniRocket::params().n_features(10).check().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct MiniRocketParams {
    n_features: usize,
    max_dilations: usize,
    alphas: Vec<f64>,
}

impl Default for MiniRocketParams {
    fn default() -> Self {
        MiniRocketParams {
            n_features: 10_000,
            max_dilations: 32,
            alphas: default_alphas(),
        }
    }
}

impl MiniRocketParams {
    /// Features asked for, at least 84 (rounded down to a multiple of 84).
    pub fn n_features(mut self, n: usize) -> Self {
        self.n_features = n;
        self
    }
    /// Most dilations per kernel, at least 1.
    pub fn max_dilations(mut self, n: usize) -> Self {
        self.max_dilations = n;
        self
    }
    /// The ridge's `α` grid, positive values.
    pub fn alphas(mut self, a: Vec<f64>) -> Self {
        self.alphas = a;
        self
    }
    /// See [`MiniRocketParams::n_features`].
    pub fn get_n_features(&self) -> usize {
        self.n_features
    }
    /// See [`MiniRocketParams::max_dilations`].
    pub fn get_max_dilations(&self) -> usize {
        self.max_dilations
    }
    /// See [`MiniRocketParams::alphas`].
    pub fn get_alphas(&self) -> &[f64] {
        &self.alphas
    }

    /// Validates the parameters; the error names the offending parameter.
    pub fn check(self) -> Result<MiniRocketValidParams, ModelError> {
        let bad = |m: String| Err(ModelError::InvalidParams(m));
        if self.n_features < N_KERNELS {
            return bad(format!(
                "n_features must be at least {N_KERNELS} (one per kernel), got {}",
                self.n_features
            ));
        }
        if self.n_features > 1_000_000 {
            return bad(format!(
                "n_features must be at most 1,000,000, got {}",
                self.n_features
            ));
        }
        if self.max_dilations == 0 {
            return bad("max_dilations must be at least 1, got 0".into());
        }
        if self.alphas.is_empty() || self.alphas.iter().any(|a| !(a.is_finite() && *a > 0.0)) {
            return bad(format!(
                "alphas must be finite numbers > 0, at least one, got {:?}",
                self.alphas
            ));
        }
        Ok(MiniRocketValidParams(self))
    }
}

/// Validated [`MiniRocketParams`]: a [`Trainer`] of kind `"minirocket"`.
#[derive(Debug, Clone, PartialEq)]
pub struct MiniRocketValidParams(MiniRocketParams);

impl MiniRocketValidParams {
    /// The validated parameters.
    pub fn params(&self) -> &MiniRocketParams {
        &self.0
    }

    /// Fits the transform, the ridge and the temperature; [`Trainer::fit`] boxes the result.
    pub fn fit_minirocket(&self, data: &TrainingSet<'_>) -> Result<MiniRocket, ModelError> {
        let p = &self.0;
        check_windows(data.windows)?;
        data.validate()?;
        let windows = ridge_windows(data, "MiniRocket")?;
        let windows = windows.as_ref();
        let n = windows.len();
        let n_features = N_KERNELS * (p.n_features / N_KERNELS);
        check_memory("MiniRocket", n, n_features)?;
        let transform =
            MiniRocketTransform::fit(windows, p.n_features, p.max_dilations, data.seed)?;
        let features = transform.transform(windows)?;
        let pf = transform.n_features();
        let scaler = Standardizer::fit(&features, n, pf);
        let x = scaler.apply(&features);
        drop(features);
        let mut head = SoftmaxRidge::fit(x, n, pf, windows, data.class_weight, &p.alphas)?;
        // Standardisation folded into the weights: s = Σ_j coef_j (f_j - μ_j) / σ_j + b.
        head.fold(0, &scaler.mean, &scaler.scale);
        Ok(MiniRocket {
            n_classes: data.n_classes,
            transform,
            head,
        })
    }
}

impl Trainer for MiniRocketValidParams {
    fn kind(&self) -> &'static str {
        "minirocket"
    }
    fn fit(&self, data: &TrainingSet<'_>) -> Result<Box<dyn Classifier>, ModelError> {
        Ok(Box::new(self.fit_minirocket(data)?))
    }
    fn needs_time_steps(&self) -> Option<TimeSteps> {
        Some(TimeSteps {
            reason: "minirocket convolves each window along its time steps".into(),
            unless: None,
        })
    }
}

/// A fitted MiniRocket classifier (see [`MiniRocketParams`] and the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MiniRocket {
    n_classes: usize,
    transform: MiniRocketTransform,
    /// The ridge on the features, standardisation folded in (serialized as the five fields
    /// `classes`, `coef`, `intercept`, `alpha`, `beta` that version 1 held here).
    head: SoftmaxRidge,
}

/// Format version stored in front of the serialized model.
const FORMAT_VERSION: u32 = 1;

impl MiniRocket {
    /// Default (aeon's) hyper-parameters, to adjust and [`MiniRocketParams::check`].
    pub fn params() -> MiniRocketParams {
        MiniRocketParams::default()
    }

    /// The fitted transform.
    pub fn transform(&self) -> &MiniRocketTransform {
        &self.transform
    }

    /// The ridge's chosen regularisation.
    pub fn alpha(&self) -> f64 {
        self.head.alpha
    }

    /// The fitted inverse temperature `β` of `softmax(β s)`.
    pub fn inverse_temperature(&self) -> f64 {
        self.head.beta
    }

    /// Ridge scores (`windows.len() × k`, the present classes in increasing order).
    pub fn decision_function(&self, windows: &Windows) -> Result<Vec<f64>, ModelError> {
        self.transform.check_shape(windows)?;
        let k = self.head.classes.len();
        let mut out = vec![0.0; windows.len() * k];
        let d = windows.dim();
        out.par_chunks_mut(k)
            .zip(windows.data.par_chunks(d))
            .for_each_init(
                || self.workspace(),
                |(s, f), (o, x)| self.scores(x, s, f, o),
            );
        Ok(out)
    }

    fn workspace(&self) -> (Scratch, Vec<f32>) {
        let (w, c) = self.transform.input_shape();
        (Scratch::new(w, c), vec![0.0; self.transform.n_features()])
    }

    fn scores(&self, x: &[f32], s: &mut Scratch, f: &mut [f32], out: &mut [f64]) {
        self.transform.transform_window(x, f, s);
        self.head.scores_f32(f, out);
    }

    /// Reads a model written by [`Classifier::to_bytes`], checking that it is well formed.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let corrupt = |m: String| ModelError::Corrupt(format!("minirocket: {m}"));
        let ((version, model), rest): ((u32, MiniRocket), _) =
            postcard::take_from_bytes(bytes).map_err(|e| corrupt(e.to_string()))?;
        if version != FORMAT_VERSION {
            return Err(corrupt(format!(
                "format version {version}, expected {FORMAT_VERSION}"
            )));
        }
        if !rest.is_empty() {
            return Err(corrupt(format!("{} trailing bytes", rest.len())));
        }
        model.transform.validate().map_err(corrupt)?;
        model
            .head
            .validate(model.n_classes, model.transform.n_features())
            .map_err(corrupt)?;
        Ok(model)
    }
}

impl Classifier for MiniRocket {
    fn kind(&self) -> &'static str {
        "minirocket"
    }
    fn n_classes(&self) -> usize {
        self.n_classes
    }
    fn input_shape(&self) -> (usize, usize) {
        self.transform.input_shape()
    }
    fn predict_proba(&self, windows: &Windows) -> Vec<f64> {
        assert_input_shape(self.kind(), self.input_shape(), windows);
        let m = self.n_classes;
        let k = self.head.classes.len();
        let d = windows.dim();
        let mut out = vec![0.0; windows.len() * m];
        out.par_chunks_mut(m)
            .zip(windows.data.par_chunks(d))
            .for_each_init(
                || (self.workspace(), vec![0.0f64; k]),
                |((s, f), sc), (row, x)| {
                    self.scores(x, s, f, sc);
                    self.head.softmax_into(sc, row);
                },
            );
        out
    }
    fn to_bytes(&self) -> Vec<u8> {
        postcard::to_stdvec(&(FORMAT_VERSION, self)).expect("serializing to memory cannot fail")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_are_the_84_choices_of_three_positions() {
        assert_eq!(KERNELS[0], [0, 1, 2]);
        assert_eq!(KERNELS[1], [0, 1, 3]);
        assert_eq!(KERNELS[83], [6, 7, 8]);
        let mut all: Vec<[usize; 3]> = KERNELS.to_vec();
        all.dedup();
        assert_eq!(all.len(), 84);
    }

    /// The dilated sums against the kernel written out: Σ_j w_j x[t + (j - 4) d], zero padded.
    #[test]
    fn kernel_output_is_the_dilated_convolution() {
        let (w, d) = (30usize, 3usize);
        let x: Vec<f32> = (0..w).map(|t| ((t * 7) % 5) as f32 - 2.0).collect();
        let mut s = Scratch::new(w, 1);
        s.load(&x, w, 1);
        s.dilate(0..1, w, d, 0);
        for kernel in [0, 17, 83] {
            s.kernel_output(&[0], kernel, w);
            for t in 0..w {
                let mut want = 0.0f32;
                for j in 0..9 {
                    let wj = if KERNELS[kernel].contains(&j) {
                        2.0
                    } else {
                        -1.0
                    };
                    let at = t as isize + (j as isize - 4) * d as isize;
                    if (0..w as isize).contains(&at) {
                        want += wj * x[at as usize];
                    }
                }
                assert_eq!(s.out[t], want, "kernel {kernel}, t {t}");
            }
        }
    }

    #[test]
    fn quantiles_follow_the_golden_ratio() {
        let q = quantiles(3);
        assert!((q[0] - 0.618034).abs() < 1e-6);
        assert!((q[1] - 0.236068).abs() < 1e-6);
        assert!((q[2] - 0.854102).abs() < 1e-6);
        let sorted = [1.0, 2.0, 4.0];
        assert_eq!(quantile_of_sorted(&sorted, 0.5), 2.0);
        assert_eq!(quantile_of_sorted(&sorted, 0.75), 3.0);
        assert_eq!(quantile_of_sorted(&sorted, 1.0), 4.0);
    }
}
