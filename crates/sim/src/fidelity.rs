//! Fidelity of the simulator: a replayed episode ([`crate::replay`]) against its recording,
//! step by step.
//!
//! For each pair (matched by episode id) and each channel, the NRMSE over the first `steps`
//! steps of the zero-referenced signals:
//!
//! ```text
//! NRMSE = RMSE(sim − real) / RMS(real − real₀)      (both zero-referenced)
//! ```
//!
//! so 0 is a perfect replay and 1.0 is no better than predicting no motion. Channels: the
//! actuator position lag (target − present, where the physics shows: the position itself
//! mostly follows the command), the load, and the object's x, y and yaw (unwrapped).

use std::collections::BTreeMap;
use std::path::Path;

use proprio_data::{Dataset, EndReason, Episode};
use serde::Serialize;

use crate::replay::{ChannelIndices, ReplayColumns};
use crate::SimError;

/// The compared channels, in the order of [`PairScore::nrmse`].
pub const CHANNELS: [&str; 7] = ["lag_1", "lag_2", "load_1", "load_2", "x", "y", "yaw"];

/// One recorded episode against its replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairScore {
    pub id: String,
    pub object: String,
    /// Per channel of [`CHANNELS`]; `None` where the real signal does not move (or fewer than
    /// three states are shared).
    pub nrmse: Vec<Option<f64>>,
    /// States compared.
    pub states: usize,
    /// The recording ended (dropped) within the compared steps.
    pub real_dropped: bool,
    /// The replay dropped the object before its recording ended.
    pub sim_dropped: bool,
    /// Per channel of [`CHANNELS`]: the range (max − min) of the zero-referenced signal over
    /// the compared states, real and simulated (the scatter plots; the calibration's loss).
    pub ranges: Vec<[f64; 2]>,
    /// Distance (m) between the simulated and the recorded object position at the first state.
    pub start_offset: f64,
    /// Per channel of [`CHANNELS`]: the [`gain`] of the replay on the recording (1.0 = the same
    /// amplitude; 0.5 = it moves half as far). NRMSE mixes amplitude and shape; the gain
    /// separates them.
    pub gain: Vec<Option<f64>>,
    /// Per channel of [`CHANNELS`]: the [`bias`] of the replay, its mean error in units of the
    /// real motion. Averaged over many episodes it is the systematic part of the error, which a
    /// classifier trained on replays carries into every real episode.
    pub bias: Vec<Option<f64>>,
}

/// First quartile, median and third quartile of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quartiles {
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub n: usize,
}

impl Quartiles {
    /// `None` for an empty set.
    pub fn of(values: &[f64]) -> Option<Quartiles> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            // linear interpolation between order statistics (numpy's default)
            let h = (v.len() - 1) as f64 * p;
            let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
            v[lo] + (h - lo as f64) * (v[hi] - v[lo])
        };
        Some(Quartiles {
            q1: q(0.25),
            median: q(0.5),
            q3: q(0.75),
            n: v.len(),
        })
    }
}

/// Quartiles of each channel over a group of pairs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupSummary {
    /// Per channel of [`CHANNELS`].
    pub nrmse: Vec<Option<Quartiles>>,
    /// Per channel of [`CHANNELS`]: quartiles of the pairs' [`gain`].
    pub gain: Vec<Option<Quartiles>>,
    pub pairs: usize,
    /// Replays that dropped where the recording did not.
    pub sim_only_drops: usize,
    /// Recordings that dropped where the replay did not.
    pub real_only_drops: usize,
}

/// The whole comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FidelityReport {
    pub channels: Vec<String>,
    pub steps: usize,
    pub overall: GroupSummary,
    pub per_object: BTreeMap<String, GroupSummary>,
    pub pairs: Vec<PairScore>,
    /// Recorded episodes with no replay (e.g. no grasp), and replays with no recording.
    pub unmatched_real: Vec<String>,
    pub unmatched_sim: Vec<String>,
}

impl FidelityReport {
    /// The report of a replay in which no episode of `real` was grasped: every one unmatched.
    pub fn unmatched(real: &Dataset, steps: usize) -> FidelityReport {
        FidelityReport {
            channels: CHANNELS.iter().map(|c| c.to_string()).collect(),
            steps,
            overall: summarize(std::iter::empty()),
            per_object: BTreeMap::new(),
            pairs: Vec::new(),
            unmatched_real: real.episodes.iter().map(|e| e.id.clone()).collect(),
            unmatched_sim: Vec::new(),
        }
    }

    /// Median NRMSE of each channel over all pairs (`NaN` where none is defined).
    pub fn medians(&self) -> Vec<f64> {
        self.overall
            .nrmse
            .iter()
            .map(|q| q.map_or(f64::NAN, |q| q.median))
            .collect()
    }

    /// A Markdown table: one row per object and overall, median [q1–q3] per channel.
    pub fn markdown(&self) -> String {
        let mut out = format!(
            "| object | pairs | {} | sim-only drops | real-only drops |\n|---|---:|{}---:|---:|\n",
            self.channels.join(" | "),
            "---|".repeat(self.channels.len())
        );
        let row = |name: &str, g: &GroupSummary| {
            let cells: Vec<String> = g.nrmse.iter().map(|q| quartile_cell(q.as_ref())).collect();
            format!(
                "| {name} | {} | {} | {} | {} |\n",
                g.pairs,
                cells.join(" | "),
                g.sim_only_drops,
                g.real_only_drops
            )
        };
        for (o, g) in &self.per_object {
            out += &row(o, g);
        }
        out += &row("**all**", &self.overall);
        out
    }

    /// A Markdown table of the gains (replay on recording, least squares): one row per object
    /// and overall, median [q1–q3] per channel.
    pub fn gain_markdown(&self) -> String {
        let mut out = format!(
            "| object | {} |\n|---|{}\n",
            self.channels.join(" | "),
            "---|".repeat(self.channels.len())
        );
        let row = |name: &str, g: &GroupSummary| {
            let cells: Vec<String> = g.gain.iter().map(|q| quartile_cell(q.as_ref())).collect();
            format!("| {name} | {} |\n", cells.join(" | "))
        };
        for (o, g) in &self.per_object {
            out += &row(o, g);
        }
        out += &row("**all**", &self.overall);
        out
    }
}

fn quartile_cell(q: Option<&Quartiles>) -> String {
    match q {
        Some(q) => format!("{:.2} [{:.2}–{:.2}]", q.median, q.q1, q.q3),
        None => "–".into(),
    }
}

/// The compared channels' indices in one dataset.
type Signals = ChannelIndices;

impl ChannelIndices {
    /// The compared series of `e` over its first `n` states, zero-referenced (yaw unwrapped).
    fn series(&self, e: &Episode, n: usize) -> Vec<Vec<f64>> {
        let col = |c: usize| e.channel(c).take(n).collect::<Vec<f64>>();
        let mut out = Vec::with_capacity(CHANNELS.len());
        for i in 0..2 {
            let (t, a) = (col(self.targets[i]), col(self.angles[i]));
            out.push(t.iter().zip(&a).map(|(t, a)| t - a).collect());
        }
        for i in 0..2 {
            out.push(col(self.torques[i]));
        }
        out.push(col(self.pose[0]));
        out.push(col(self.pose[1]));
        out.push(unwrap(&col(self.pose[2])));
        for s in &mut out {
            let s0 = s[0];
            s.iter_mut().for_each(|v| *v -= s0);
        }
        out
    }
}

/// Continuous angle series from one wrapped to (−π, π].
pub fn unwrap(a: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(a.len());
    let mut acc = 0.0;
    for (i, &v) in a.iter().enumerate() {
        if i == 0 {
            acc = v;
        } else {
            let d = (v - a[i - 1] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            acc += d;
        }
        out.push(acc);
    }
    out
}

/// RMSE(sim − real) / RMS(real) of two zero-referenced series over their common length;
/// `None` when the real one does not move or either has a non-finite value.
pub fn nrmse(real: &[f64], sim: &[f64]) -> Option<f64> {
    let n = real.len().min(sim.len());
    if n < 3 {
        return None;
    }
    let (mut err, mut scale) = (0.0, 0.0);
    for t in 0..n {
        err += (sim[t] - real[t]).powi(2);
        scale += real[t].powi(2);
    }
    if !(err.is_finite() && scale.is_finite()) || scale <= 1e-24 {
        return None;
    }
    Some((err / scale).sqrt())
}

/// The least-squares gain of a zero-referenced simulated series on the real one over their
/// common length, Σ real·sim / Σ real²: the factor by which the simulation scales the real
/// motion. `None` when the real one does not move or either has a non-finite value.
pub fn gain(real: &[f64], sim: &[f64]) -> Option<f64> {
    let n = real.len().min(sim.len());
    if n < 3 {
        return None;
    }
    let (mut cross, mut scale) = (0.0, 0.0);
    for t in 0..n {
        cross += real[t] * sim[t];
        scale += real[t].powi(2);
    }
    if !(cross.is_finite() && scale.is_finite()) || scale <= 1e-24 {
        return None;
    }
    Some(cross / scale)
}

/// The mean error of a zero-referenced simulated series against the real one over their common
/// length, in units of the real motion: mean(sim − real) / RMS(real). Its square is the part
/// of [`nrmse`]² that an offset explains. `None` when the real one does not move.
pub fn bias(real: &[f64], sim: &[f64]) -> Option<f64> {
    let n = real.len().min(sim.len());
    if n < 3 {
        return None;
    }
    let (mut err, mut scale) = (0.0, 0.0);
    for t in 0..n {
        err += sim[t] - real[t];
        scale += real[t].powi(2);
    }
    if !(err.is_finite() && scale.is_finite()) || scale <= 1e-24 {
        return None;
    }
    Some(err / n as f64 / (scale / n as f64).sqrt())
}

fn range(s: &[f64]) -> f64 {
    let (lo, hi) = s
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    if lo.is_finite() {
        hi - lo
    } else {
        f64::NAN
    }
}

/// Scores one pair over its first `steps` steps (`steps + 1` states).
fn score_pair(
    real: &Episode,
    sim: &Episode,
    rs: &Signals,
    ss: &Signals,
    steps: usize,
) -> PairScore {
    let window = steps + 1;
    let n = real.len().min(sim.len()).min(window);
    let r = rs.series(real, n);
    let s = ss.series(sim, n);
    let (r0, s0) = (real.state(0), sim.state(0));
    let start_offset = (r0[rs.pose[0]] - s0[ss.pose[0]]).hypot(r0[rs.pose[1]] - s0[ss.pose[1]]);
    let real_dropped = match real.get("end_reason") {
        Some(reason) if real.len() < window => reason == EndReason::Dropped.as_str(),
        _ => real.len() < window,
    };
    let sim_dropped = sim.get("end_reason") == Some(EndReason::Dropped.as_str())
        || sim.len() < real.len().min(window);
    PairScore {
        id: real.id.clone(),
        object: real.label.clone(),
        nrmse: r.iter().zip(&s).map(|(r, s)| nrmse(r, s)).collect(),
        states: n,
        real_dropped,
        sim_dropped,
        ranges: r
            .iter()
            .zip(&s)
            .map(|(r, s)| [range(r), range(s)])
            .collect(),
        start_offset,
        gain: r.iter().zip(&s).map(|(r, s)| gain(r, s)).collect(),
        bias: r.iter().zip(&s).map(|(r, s)| bias(r, s)).collect(),
    }
}

fn summarize<'a>(pairs: impl Iterator<Item = &'a PairScore> + Clone) -> GroupSummary {
    let quartiles = |of: fn(&PairScore) -> &Vec<Option<f64>>| {
        (0..CHANNELS.len())
            .map(|c| {
                let v: Vec<f64> = pairs.clone().filter_map(|p| of(p)[c]).collect();
                Quartiles::of(&v)
            })
            .collect()
    };
    GroupSummary {
        nrmse: quartiles(|p| &p.nrmse),
        gain: quartiles(|p| &p.gain),
        pairs: pairs.clone().count(),
        sim_only_drops: pairs
            .clone()
            .filter(|p| p.sim_dropped && !p.real_dropped)
            .count(),
        real_only_drops: pairs.filter(|p| p.real_dropped && !p.sim_dropped).count(),
    }
}

/// Compares every episode of `sim` with the episode of `real` of the same id.
pub fn fidelity(
    real: &Dataset,
    sim: &Dataset,
    cols: &ReplayColumns,
    steps: usize,
) -> Result<FidelityReport, SimError> {
    if steps < 2 {
        return Err(SimError::Fidelity(format!(
            "steps must be at least 2, got {steps}"
        )));
    }
    let rs = cols.indices(real, "real dataset", SimError::Fidelity)?;
    let ss = cols.indices(sim, "simulated dataset", SimError::Fidelity)?;
    let by_id: BTreeMap<&str, &Episode> = sim.episodes.iter().map(|e| (e.id.as_str(), e)).collect();
    let mut pairs = Vec::new();
    let mut unmatched_real = Vec::new();
    for e in &real.episodes {
        match by_id.get(e.id.as_str()) {
            Some(s) if !s.is_empty() && !e.is_empty() => {
                pairs.push(score_pair(e, s, &rs, &ss, steps))
            }
            _ => unmatched_real.push(e.id.clone()),
        }
    }
    if pairs.is_empty() {
        return Err(SimError::Fidelity(
            "no episode id of the simulated dataset is in the real one: pass the replay of this recording".into(),
        ));
    }
    let real_ids: std::collections::BTreeSet<&str> =
        real.episodes.iter().map(|e| e.id.as_str()).collect();
    let unmatched_sim = sim
        .episodes
        .iter()
        .filter(|e| !real_ids.contains(e.id.as_str()))
        .map(|e| e.id.clone())
        .collect();
    let mut per_object = BTreeMap::new();
    let objects: std::collections::BTreeSet<&str> =
        pairs.iter().map(|p| p.object.as_str()).collect();
    for o in objects {
        per_object.insert(
            o.to_string(),
            summarize(pairs.iter().filter(|p| p.object == o)),
        );
    }
    Ok(FidelityReport {
        channels: CHANNELS.iter().map(|c| c.to_string()).collect(),
        steps,
        overall: summarize(pairs.iter()),
        per_object,
        pairs,
        unmatched_real,
        unmatched_sim,
    })
}

/// Writes the figures: for the first `per_object` pairs of each object, the real (solid)
/// against the simulated (dashed) zero-referenced load, lag and yaw
/// (`overlay_<object>_<k>.png`); and `scatter_load.png`, `scatter_yaw.png`: the per-episode
/// range of the zero-referenced load of actuator 1 and of the yaw, simulated against real.
/// Returns the files written.
pub fn plots(
    report: &FidelityReport,
    real: &Dataset,
    sim: &Dataset,
    cols: &ReplayColumns,
    dir: &Path,
    per_object: usize,
) -> Result<Vec<std::path::PathBuf>, SimError> {
    use proprio_plot::{LineChart, Panels, Series};
    std::fs::create_dir_all(dir)
        .map_err(|e| SimError::Fidelity(format!("{}: {e}", dir.display())))?;
    let plot_err = |e: proprio_plot::PlotError| SimError::Fidelity(e.to_string());
    let rs = cols.indices(real, "real dataset", SimError::Fidelity)?;
    let ss = cols.indices(sim, "simulated dataset", SimError::Fidelity)?;
    let find = |ds: &'_ Dataset, id: &str| ds.episodes.iter().find(|e| e.id == id).cloned();
    let mut written = Vec::new();
    for object in report.per_object.keys() {
        for (k, p) in report
            .pairs
            .iter()
            .filter(|p| &p.object == object)
            .take(per_object)
            .enumerate()
        {
            let (Some(re), Some(se)) = (find(real, &p.id), find(sim, &p.id)) else {
                continue;
            };
            let n = p.states;
            let (r, s) = (rs.series(&re, n), ss.series(&se, n));
            let pts = |v: &[f64]| -> Vec<(f64, f64)> {
                v.iter().enumerate().map(|(t, &y)| (t as f64, y)).collect()
            };
            let panel = |title: &str, unit: &str, chans: &[usize]| {
                let mut c = LineChart::new(title, "step", unit);
                for (j, &ch) in chans.iter().enumerate() {
                    c = c
                        .series(Series::new(format!("{} real", CHANNELS[ch]), pts(&r[ch])).color(j))
                        .series(
                            Series::new(format!("{} sim", CHANNELS[ch]), pts(&s[ch]))
                                .color(j)
                                .dashed(),
                        );
                }
                c
            };
            let fig = Panels::new(
                vec![
                    panel("load − load₀", "counts", &[2, 3]),
                    panel("lag − lag₀ (target − position)", "normalised", &[0, 1]),
                    panel("object x, y − first", "m", &[4, 5]),
                    panel("object yaw − first", "rad", &[6]),
                ],
                2,
            )
            .title(format!("{}: real (solid) and replayed (dashed)", p.id))
            .size(1400, 900);
            let path = dir.join(format!("overlay_{object}_{k}.png"));
            proprio_plot::save(&fig, &path).map_err(plot_err)?;
            written.push(path);
        }
    }
    for (name, title, get) in [
        (
            "scatter_load.png",
            "Range of load₁ − load₁,₀ per episode (counts)",
            (|p: &PairScore| p.ranges[2]) as fn(&PairScore) -> [f64; 2],
        ),
        (
            "scatter_yaw.png",
            "Range of the yaw per episode (rad)",
            |p: &PairScore| p.ranges[6],
        ),
    ] {
        let mut chart = LineChart::new(title, "real", "simulated");
        let mut hi: f64 = 0.0;
        for (i, o) in report.per_object.keys().enumerate() {
            let pts: Vec<(f64, f64)> = report
                .pairs
                .iter()
                .filter(|p| &p.object == o)
                .map(get)
                .filter(|v| v[0].is_finite() && v[1].is_finite())
                .map(|v| (v[0], v[1]))
                .collect();
            hi = pts.iter().fold(hi, |h, p| h.max(p.0).max(p.1));
            chart = chart.series(Series::new(o.clone(), pts).color(i).points_only());
        }
        chart = chart.series(
            Series::new("sim = real", vec![(0.0, 0.0), (hi, hi)])
                .color(report.per_object.len())
                .dashed(),
        );
        let path = dir.join(name);
        chart.size(900, 800).save(&path).map_err(plot_err)?;
        written.push(path);
    }
    Ok(written)
}
