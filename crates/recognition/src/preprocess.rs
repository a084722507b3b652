//! Preprocessing of paper §II-B, fitted on training data and stored in the model so that
//! training, evaluation and streaming apply exactly the same steps:
//!
//! 1. feature selection by channel role (`--features angles,torques`);
//! 2. zero-referencing: `x̃_j = x_j − x_0` (removes per-session offsets);
//! 3. standardization with the training statistics;
//! 4. the zero-phase low-pass filter, applied to each window on its own.
//!
//! Why per window: a forward-backward filter over a whole episode would let a window see
//! states after its last one, which a hand recognizing in real time cannot. Filtering each
//! window makes an offline window and a live window bit-identical.

use std::fmt;
use std::str::FromStr;

use proprio_data::{Channel, Dataset, Episode, Role};
use serde::{Deserialize, Serialize};

use crate::filter::LowPass;
use crate::RecognitionError;

/// Zero-referencing of each episode (`--reference`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Reference {
    /// Subtract the episode's first state from all its states (the paper's choice).
    #[default]
    First,
    /// Use raw values.
    None,
}

impl FromStr for Reference {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "first" => Ok(Reference::First),
            "none" => Ok(Reference::None),
            _ => Err(format!(
                "unknown reference `{s}`: expected `first` or `none`"
            )),
        }
    }
}

impl fmt::Display for Reference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Reference::First => "first",
            Reference::None => "none",
        })
    }
}

/// The low-pass filter choice (`--filter none|auto|<cutoff Hz>`), stored as that text.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum FilterChoice {
    #[default]
    None,
    /// The paper's "optimized" filter: cutoff and order chosen by validation accuracy.
    Auto,
    /// A fixed cutoff in Hz.
    Cutoff(f64),
}

impl FromStr for FilterChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "none" => Ok(FilterChoice::None),
            "auto" => Ok(FilterChoice::Auto),
            _ => s
                .trim_end_matches("Hz")
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|c| c.is_finite() && *c > 0.0)
                .map(FilterChoice::Cutoff)
                .ok_or_else(|| {
                    format!("unknown filter `{s}`: expected `none`, `auto` or a cutoff in Hz such as `2.5`")
                }),
        }
    }
}

impl From<FilterChoice> for String {
    fn from(f: FilterChoice) -> String {
        f.to_string()
    }
}

impl TryFrom<String> for FilterChoice {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl fmt::Display for FilterChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FilterChoice::None => f.write_str("none"),
            FilterChoice::Auto => f.write_str("auto"),
            FilterChoice::Cutoff(c) => write!(f, "{c}"),
        }
    }
}

/// Which channel roles are features (`--features`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum FeatureSet {
    /// Every channel that may be a feature (all roles but `truth`).
    All,
    /// Channels of these roles.
    Roles(Vec<Role>),
}

impl Default for FeatureSet {
    /// The paper's best state: torques and angles (Table I).
    fn default() -> Self {
        FeatureSet::Roles(vec![Role::Angle, Role::Torque])
    }
}

impl FromStr for FeatureSet {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.trim() == "all" {
            return Ok(FeatureSet::All);
        }
        let mut roles = Vec::new();
        for part in s.split(',').filter(|p| !p.trim().is_empty()) {
            let r: Role = part.parse().map_err(|_| {
                format!("unknown feature `{}`: expected a comma list of angles, torques, actions, signal, or `all`", part.trim())
            })?;
            if r == Role::Truth {
                return Err("ground truth channels can never be features".into());
            }
            if !roles.contains(&r) {
                roles.push(r);
            }
        }
        if roles.is_empty() {
            return Err("no features given: expected e.g. `angles,torques` or `all`".into());
        }
        Ok(FeatureSet::Roles(roles))
    }
}

impl fmt::Display for FeatureSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FeatureSet::All => f.write_str("all"),
            FeatureSet::Roles(r) => {
                let names: Vec<String> = r.iter().map(|r| format!("{r}s")).collect();
                f.write_str(&names.join(","))
            }
        }
    }
}

impl FeatureSet {
    pub fn includes(&self, role: Role) -> bool {
        match self {
            FeatureSet::All => role.is_feature(),
            FeatureSet::Roles(r) => r.contains(&role),
        }
    }
}

/// What a classifier sees of a window (`--window-features`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WindowFeatures {
    /// The window's states, flattened to `w·n` values (the paper's representation).
    #[default]
    Raw,
    /// Summary statistics of each channel over the window ([`STATS`]).
    Stats,
    /// Both: the raw states, then the statistics.
    #[serde(rename = "raw+stats")]
    RawStats,
}

/// Names of the per-channel statistics of [`WindowFeatures::Stats`], in order. They are
/// computed on each channel and again on its first difference (velocity), so a window gives
/// `2 * STATS.len()` rows.
pub const STATS: [&str; 13] = [
    "mean",
    "std",
    "min",
    "max",
    "q10",
    "q25",
    "median",
    "q75",
    "q90",
    "mean|diff|",
    "std(diff)",
    "slope",
    "last-first",
];

impl FromStr for WindowFeatures {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "raw" => Ok(WindowFeatures::Raw),
            "stats" => Ok(WindowFeatures::Stats),
            "raw+stats" => Ok(WindowFeatures::RawStats),
            _ => Err(format!(
                "unknown window features `{s}`: expected raw, stats or raw+stats"
            )),
        }
    }
}

impl fmt::Display for WindowFeatures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            WindowFeatures::Raw => "raw",
            WindowFeatures::Stats => "stats",
            WindowFeatures::RawStats => "raw+stats",
        })
    }
}

impl WindowFeatures {
    /// Rows of `c` values a window of `w` states becomes: statistics are laid out as extra
    /// rows, one per statistic, so a window stays a `rows × c` block.
    pub fn rows(self, w: usize) -> usize {
        match self {
            WindowFeatures::Raw => w,
            WindowFeatures::Stats => 2 * STATS.len(),
            WindowFeatures::RawStats => w + 2 * STATS.len(),
        }
    }

    /// Whether the window keeps its time order (sequence models need it).
    pub fn is_sequence(self) -> bool {
        self == WindowFeatures::Raw
    }
}

/// Appends the [`STATS`] of each channel of a filtered window (`w × c`, row-major) to `out`,
/// one row per statistic: first of the channels, then of their first differences
/// (`d_0 = x_1 − x_0`, `d_t = x_t − x_{t−1}`, so the difference series keeps length `w`).
///
/// Why these: on real OpenHand recordings, statistics generalize to unseen action plans
/// better than the raw states, whose time alignment an RF cannot learn (see the README).
fn push_stats(x: &[f64], c: usize, out: &mut Vec<f32>) {
    let w = x.len() / c;
    let start = out.len();
    out.resize(start + 2 * STATS.len() * c, 0.0);
    let mut series = vec![0.0; w];
    let mut diffs = vec![0.0; w];
    for k in 0..c {
        for t in 0..w {
            series[t] = x[t * c + k];
        }
        for t in 0..w {
            diffs[t] = if w < 2 {
                0.0
            } else if t == 0 {
                series[1] - series[0]
            } else {
                series[t] - series[t - 1]
            };
        }
        for (block, s) in [&series, &diffs].into_iter().enumerate() {
            for (j, v) in series_stats(s).iter().enumerate() {
                out[start + (block * STATS.len() + j) * c + k] = *v as f32;
            }
        }
    }
}

/// The [`STATS`] of one series (population moments; numpy's linear quantiles).
fn series_stats(x: &[f64]) -> [f64; 13] {
    let w = x.len();
    let n = w as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let pos = p * (w - 1) as f64;
        let i = pos.floor() as usize;
        let frac = pos - i as f64;
        if i + 1 < w {
            sorted[i] + frac * (sorted[i + 1] - sorted[i])
        } else {
            sorted[i]
        }
    };
    let nd = (w.saturating_sub(1)).max(1) as f64;
    let d = x.windows(2).map(|p| p[1] - p[0]);
    let mad = d.clone().map(f64::abs).sum::<f64>() / nd;
    let dmean = d.clone().sum::<f64>() / nd;
    let dstd = (d.map(|v| (v - dmean).powi(2)).sum::<f64>() / nd).sqrt();
    let tc = (n - 1.0) / 2.0;
    let (mut num, mut den) = (0.0, 0.0);
    for (i, v) in x.iter().enumerate() {
        let t = i as f64 - tc;
        num += t * v;
        den += t * t;
    }
    let slope = if den > 0.0 { num / den } else { 0.0 };
    [
        mean,
        var.sqrt(),
        sorted[0],
        sorted[w - 1],
        q(0.10),
        q(0.25),
        q(0.50),
        q(0.75),
        q(0.90),
        mad,
        dstd,
        slope,
        x[w - 1] - x[0],
    ]
}

/// Fitted preprocessing: which channels, how referenced, standardized and filtered.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Preprocessor {
    /// The model's input channels, by name and role, in feature order.
    pub channels: Vec<Channel>,
    pub reference: Reference,
    pub filter: Option<LowPass>,
    /// Per-channel mean and standard deviation of the (referenced) training states.
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    /// What the classifier sees of each window.
    #[serde(default)]
    pub window_features: WindowFeatures,
}

impl Preprocessor {
    /// Fits the standardization on `train` (channels chosen by `features`).
    pub fn fit(
        train: &Dataset,
        features: &FeatureSet,
        reference: Reference,
        filter: Option<LowPass>,
    ) -> Result<Self, RecognitionError> {
        let idx: Vec<usize> = (0..train.channels.len())
            .filter(|&i| features.includes(train.channels[i].role))
            .collect();
        if idx.is_empty() {
            let have: Vec<String> = train
                .channels
                .iter()
                .map(|c| format!("{} ({})", c.name, c.role))
                .collect();
            return Err(RecognitionError::setting(
                "features",
                features,
                format!(
                    "no channel has a selected role; the data has: {}",
                    have.join(", ")
                ),
            ));
        }
        let channels: Vec<Channel> = idx.iter().map(|&i| train.channels[i].clone()).collect();
        let c = channels.len();
        let mut p = Preprocessor {
            channels,
            reference,
            filter,
            mean: vec![0.0; c],
            std: vec![1.0; c],
            window_features: WindowFeatures::Raw,
        };
        // Welford over all referenced training states, per channel.
        let mut n = 0.0;
        let mut mean = vec![0.0; c];
        let mut m2 = vec![0.0; c];
        for ep in &train.episodes {
            let sel = select(ep, &idx);
            let prepared = p.reference_only(&sel);
            for state in prepared.chunks(c) {
                n += 1.0;
                for k in 0..c {
                    let d = state[k] - mean[k];
                    mean[k] += d / n;
                    m2[k] += d * (state[k] - mean[k]);
                }
            }
        }
        if n == 0.0 {
            return Err(RecognitionError::Mismatch("no training states".into()));
        }
        p.mean = mean;
        // A constant channel keeps std 1 so that it maps to 0 rather than to NaN.
        p.std = m2
            .iter()
            .map(|&s| {
                let sd = (s / n).sqrt();
                if sd > 1e-12 {
                    sd
                } else {
                    1.0
                }
            })
            .collect();
        Ok(p)
    }

    pub fn n_channels(&self) -> usize {
        self.channels.len()
    }

    /// For each model channel, its index among `channels` (matched by name).
    pub fn channel_map(&self, channels: &[Channel]) -> Result<Vec<usize>, RecognitionError> {
        self.channels
            .iter()
            .map(|want| {
                channels
                    .iter()
                    .position(|c| c.name == want.name)
                    .ok_or_else(|| {
                        let have: Vec<&str> = channels.iter().map(|c| c.name.as_str()).collect();
                        RecognitionError::Mismatch(format!(
                        "the model needs channel `{}` ({}), which the data lacks; the data has: {}",
                        want.name,
                        want.role,
                        have.join(", ")
                    ))
                    })
            })
            .collect()
    }

    fn reference_only(&self, raw: &[f64]) -> Vec<f64> {
        let c = self.n_channels();
        let mut out = raw.to_vec();
        if raw.len() >= c {
            let first = raw[..c].to_vec();
            for state in out.chunks_mut(c) {
                self.reference_state(state, &first);
            }
        }
        out
    }

    /// Zero-referencing (§II-B) of one state against its episode's first state, `x_j − x_0`
    /// (nothing with [`Reference::None`]). Offline windows and the streaming recognizer both
    /// go through here, so that they compute the same numbers.
    pub fn reference_state(&self, state: &mut [f64], first: &[f64]) {
        if self.reference == Reference::First {
            for (v, f) in state.iter_mut().zip(first) {
                *v -= f;
            }
        }
    }

    /// Referenced and standardized states of an episode given in model channel order.
    pub fn prepare(&self, raw: &[f64]) -> Vec<f64> {
        let c = self.n_channels();
        let mut out = self.reference_only(raw);
        for state in out.chunks_mut(c) {
            self.standardize(state);
        }
        out
    }

    /// Standardizes one (already referenced) state in place.
    pub fn standardize(&self, state: &mut [f64]) {
        for (k, v) in state.iter_mut().enumerate() {
            *v = (*v - self.mean[k]) / self.std[k];
        }
    }

    /// The model's input for one window of prepared states (`w * c` values, row-major):
    /// each channel low-pass filtered within the window, then laid out as
    /// [`WindowFeatures`] says (`rows(w) * c` values appended to `out`).
    pub fn window(&self, prepared: &[f64], out: &mut Vec<f32>) {
        let c = self.n_channels();
        let filtered: std::borrow::Cow<'_, [f64]> = match &self.filter {
            None => prepared.into(),
            Some(f) => {
                let w = prepared.len() / c;
                let mut x = vec![0.0; w * c];
                let mut series = Vec::with_capacity(w);
                for k in 0..c {
                    series.clear();
                    series.extend(prepared.iter().skip(k).step_by(c).copied());
                    for (t, v) in f.filtfilt(&series).into_iter().enumerate() {
                        x[t * c + k] = v;
                    }
                }
                x.into()
            }
        };
        if self.window_features != WindowFeatures::Stats {
            out.extend(filtered.iter().map(|&v| v as f32));
        }
        if self.window_features != WindowFeatures::Raw {
            push_stats(&filtered, c, out);
        }
    }

    /// Rows of the classifier's input for windows of `w` states.
    pub fn rows(&self, w: usize) -> usize {
        self.window_features.rows(w)
    }
}

/// The values of the channels `idx` of an episode, row-major.
pub fn select(ep: &Episode, idx: &[usize]) -> Vec<f64> {
    let mut out = Vec::with_capacity(ep.len() * idx.len());
    for t in 0..ep.len() {
        let s = ep.state(t);
        out.extend(idx.iter().map(|&i| s[i]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ds() -> Dataset {
        let ch = vec![
            Channel::new("a", Role::Angle),
            Channel::new("t", Role::Torque),
            Channel::new("x", Role::Truth),
        ];
        let e1 = Episode::new(
            "1",
            "p",
            3,
            vec![1.0, 10.0, 0.0, 2.0, 12.0, 0.0, 3.0, 14.0, 0.0],
        );
        let e2 = Episode::new(
            "2",
            "q",
            3,
            vec![5.0, 0.0, 0.0, 5.0, 2.0, 0.0, 5.0, 4.0, 0.0],
        );
        Dataset::new(ch, vec![e1, e2]).unwrap()
    }

    #[test]
    fn parses_feature_sets() {
        assert_eq!(
            "angles,torques".parse::<FeatureSet>().unwrap(),
            FeatureSet::default()
        );
        assert_eq!("all".parse::<FeatureSet>().unwrap(), FeatureSet::All);
        assert!("truth".parse::<FeatureSet>().is_err());
        assert!("angles,speed"
            .parse::<FeatureSet>()
            .unwrap_err()
            .contains("speed"));
        assert_eq!(
            "2.5".parse::<FilterChoice>().unwrap(),
            FilterChoice::Cutoff(2.5)
        );
        assert!("-1".parse::<FilterChoice>().is_err());
    }

    #[test]
    fn all_never_selects_truth() {
        let p = Preprocessor::fit(&ds(), &FeatureSet::All, Reference::First, None).unwrap();
        let names: Vec<&str> = p.channels.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["a", "t"]);
    }

    #[test]
    fn zero_references_then_standardizes_with_training_stats() {
        let p = Preprocessor::fit(&ds(), &FeatureSet::default(), Reference::First, None).unwrap();
        // referenced angles: 0,1,2,0,0,0 -> mean 0.5; torques: 0,2,4,0,2,4 -> mean 2
        assert!((p.mean[0] - 0.5).abs() < 1e-12);
        assert!((p.mean[1] - 2.0).abs() < 1e-12);
        let sd_a = ((0.25 + 0.25 + 2.25 + 0.75) / 6.0f64).sqrt();
        assert!((p.std[0] - sd_a).abs() < 1e-12);
        let x = p.prepare(&[1.0, 10.0, 2.0, 12.0]);
        assert!((x[0] - (0.0 - 0.5) / sd_a).abs() < 1e-12);
        assert!((x[2] - (1.0 - 0.5) / sd_a).abs() < 1e-12);
    }

    #[test]
    fn window_stats_follow_their_definitions() {
        let mut p =
            Preprocessor::fit(&ds(), &FeatureSet::default(), Reference::None, None).unwrap();
        p.window_features = WindowFeatures::RawStats;
        // channel 0: 0, 1, 3 ; channel 1: 2, 2, 2
        let x = [0.0, 2.0, 1.0, 2.0, 3.0, 2.0];
        let mut out = Vec::new();
        p.window(&x, &mut out);
        assert_eq!(out.len(), p.rows(3) * 2);
        assert_eq!(&out[..6], &[0.0, 2.0, 1.0, 2.0, 3.0, 2.0]);
        let at = |block: usize, name: &str, k: usize| {
            out[6 + (block * STATS.len() + STATS.iter().position(|n| *n == name).unwrap()) * 2 + k]
        };
        let s = |name: &str, k: usize| at(0, name, k);
        assert!((s("mean", 0) - 4.0 / 3.0).abs() < 1e-6);
        assert!((s("std", 0) - (14.0f32 / 9.0).sqrt()).abs() < 1e-6);
        assert_eq!((s("min", 0), s("max", 0)), (0.0, 3.0));
        // numpy.quantile([0, 1, 3], [0.1, 0.25, 0.5, 0.75, 0.9]) = 0.2, 0.5, 1, 2, 2.6
        for (name, v) in [
            ("q10", 0.2),
            ("q25", 0.5),
            ("median", 1.0),
            ("q75", 2.0),
            ("q90", 2.6),
        ] {
            assert!((s(name, 0) - v).abs() < 1e-6, "{name}");
        }
        assert_eq!(s("last-first", 0), 3.0);
        assert!((s("slope", 0) - 1.5).abs() < 1e-6);
        assert_eq!(s("mean|diff|", 0), 1.5);
        assert_eq!(s("std(diff)", 0), 0.5);
        assert_eq!(
            (s("std", 1), s("slope", 1), s("mean|diff|", 1)),
            (0.0, 0.0, 0.0)
        );
        // differences of channel 0: 1, 1, 2
        assert!((at(1, "mean", 0) - 4.0 / 3.0).abs() < 1e-6);
        assert_eq!(at(1, "last-first", 0), 1.0);
        assert_eq!(at(1, "max", 1), 0.0);
        p.window_features = WindowFeatures::Stats;
        let mut only = Vec::new();
        p.window(&x, &mut only);
        assert_eq!(only, out[6..].to_vec());
    }

    #[test]
    fn reports_missing_channels_by_name() {
        let p = Preprocessor::fit(&ds(), &FeatureSet::default(), Reference::None, None).unwrap();
        let e = p
            .channel_map(&[Channel::new("a", Role::Angle)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`t`") && e.contains("torque"), "{e}");
    }

    #[test]
    fn no_selected_channel_is_an_error() {
        let fs: FeatureSet = "actions".parse().unwrap();
        let e = Preprocessor::fit(&ds(), &fs, Reference::None, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("features = actions"), "{e}");
    }
}
