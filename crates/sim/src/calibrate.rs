//! Calibration (system identification): the simulator's `[CAL]` parameters fitted to the real
//! recordings by replaying recorded episodes ([`crate::replay`]) and minimising their paired
//! error ([`crate::fidelity`]) with CMA-ES (the `cmaes` crate).
//!
//! The loss of a parameter vector is the mean, over the fit episodes, of the mean NRMSE of the
//! compared channels, each capped at [`NRMSE_CAP`] (so that one spinning replay cannot dominate),
//! plus half the mean relative error of the channels' ranges over the episode (so that a replay
//! that does not move cannot win), plus half the first-state object position error in units of
//! 5 mm, plus one for each replay that drops where its recording did not; and once, the
//! systematic error (per object and actuator channel, the replays' mean error averaged over the
//! object's episodes: an offset that every replay shares, which a per-episode NRMSE counts like
//! noise but a classifier trained on replays carries into every real episode). CMA-ES searches a box in
//! which each parameter runs over `[lo, hi]` (logarithmically for scale parameters), started at
//! the current configuration. Every evaluated point is appended to a cache file, so a
//! calibration that is stopped and run again with the same seed reproduces the same points,
//! finds their losses in the cache and goes on where it stopped.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use cmaes::{CMAESOptions, DVector};
use proprio_data::Dataset;
use serde::{Deserialize, Serialize};

use crate::config::SimConfig;
use crate::fidelity::{fidelity, FidelityReport};
use crate::objects::ObjectSpec;
use crate::replay::{replay, ReplayColumns, ReplayOptions};
use crate::SimError;

/// Each channel's NRMSE enters the loss capped at this value.
pub const NRMSE_CAP: f64 = 3.0;
/// The first-state object position error enters the loss in units of this (m), capped at
/// [`NRMSE_CAP`], with this weight: the NRMSE is zero-referenced and does not see where the
/// grasp put the object.
pub const START_SCALE: f64 = 0.005;
pub const START_WEIGHT: f64 = 0.5;
/// The relative error of each channel's range over the episode, |range_sim − range_real| /
/// range_real (capped at [`NRMSE_CAP`]), enters with this weight: a replay that does not move
/// scores NRMSE ≈ 1 without it, which would beat a replay that moves, a little wrongly.
pub const RANGE_WEIGHT: f64 = 0.5;
/// The systematic error ([`systematic_error`]) enters once, with this weight by default
/// (`CalibrationOptions::systematic_weight`): a per-episode NRMSE counts an offset shared by
/// every replay of an object like noise, but a classifier trained on the replays carries that
/// offset into every real episode (CALIBRATION.md, "Fidelity and transfer").
pub const SYSTEMATIC_WEIGHT: f64 = 1.0;
/// The pose gain error ([`gain_error`]) enters once, with this weight by default
/// (`CalibrationOptions::gain_weight`): the NRMSE of a pose channel whose replay barely moves
/// is about 1, which a replay that moves as far as the real object but a little out of step
/// does not beat, so a loss without it lets the simulated fingers squeeze where the real ones
/// move the object (fit 14; CALIBRATION.md, "The object must move").
pub const GAIN_WEIGHT: f64 = 1.0;

/// One fitted parameter: its key in the configuration (`section.name`) and its range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Parameter {
    pub key: &'static str,
    pub lo: f64,
    pub hi: f64,
    /// Searched on a logarithmic scale.
    pub log: bool,
}

const fn p(key: &'static str, lo: f64, hi: f64, log: bool) -> Parameter {
    Parameter { key, lo, hi, log }
}

/// The fidelity channels of the object's pose (see [`loss_weighted`]).
pub const POSE_CHANNELS: [&str; 3] = ["x", "y", "yaw"];

/// The parameters the calibration fits: the `[CAL]` ones of `config/default.toml` (the tendon's
/// routing friction and creep, the open stops, the gearbox's friction among them), those the
/// contact physics needs (pad friction, contact compliance, joint friction) and the camera
/// transform (offset and rotation). The open stops, the creep and the rotation joined with fit
/// 21, the gearbox's backdrive ratio with fit 26 (fit 29 sets it outside the search, from the lag
/// while opening: CALIBRATION.md), its breakaway ratio and Stribeck speed with fit 32. Not
/// searched: the servo's P gain, which [`servo_p_gain`] identifies directly, and the per-object
/// `replay.yaw_offsets` (0: the markers sit square on the objects).
pub const PARAMETERS: [Parameter; 24] = [
    p("tendon.stiffness", 3000.0, 200000.0, true),
    p("tendon.spool_radius", 0.005, 0.012, false),
    p("tendon.routing_friction", 0.0, 1.5, false),
    p("tendon.routing_creep_rate", 0.0, 5.0, false),
    p("tendon.pulley_radius_proximal", 0.004, 0.014, false),
    p("tendon.pulley_radius_distal", 0.003, 0.012, false),
    p("finger.spring_stiffness_proximal", 0.005, 1.0, true),
    p("finger.spring_stiffness_distal", 0.01, 1.5, true),
    p("finger.spring_preload", 0.0, 1.0, false),
    p("finger.rest_angle_proximal", -0.4, 0.0, false),
    p("finger.rest_angle_distal", -0.1, 0.3, false),
    p("finger.pad_friction", 0.3, 2.0, false),
    p("finger.joint_friction", 0.0003, 0.03, true),
    p("finger.joint_friction_per_tension", 0.0, 0.01, false),
    p("actuator.gear_friction", 0.0, 0.4, false),
    p("actuator.gear_friction_load", 0.0, 0.9, false),
    p("actuator.gear_backdrive_ratio", 0.0, 2.0, false),
    p("actuator.gear_static_ratio", 1.0, 3.0, false),
    p("actuator.gear_stribeck_speed", 0.0, 0.05, false),
    p("sim.contact_frequency", 50.0, 5000.0, true),
    p("hand.base_separation", 0.055, 0.085, false),
    p("replay.camera_dx", -0.01, 0.01, false),
    p("replay.camera_dy", 0.02, 0.06, false),
    p("replay.camera_dyaw", -0.15, 0.15, false),
];

impl Parameter {
    /// The box coordinate (0..1) of a value.
    pub fn to_unit(&self, v: f64) -> f64 {
        let u = if self.log {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        u.clamp(0.0, 1.0)
    }

    /// The value of a box coordinate (clamped to the box).
    pub fn from_unit(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.log {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }
}

/// The leaves (`section.name`, TOML text) in which `v` differs from `default`.
fn changed_leaves(
    v: &toml::Value,
    default: &toml::Value,
    prefix: &str,
    out: &mut Vec<(String, String)>,
) {
    match (v, default) {
        (toml::Value::Table(t), toml::Value::Table(d)) => {
            for (k, x) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match d.get(k) {
                    Some(y) => changed_leaves(x, y, &key, out),
                    None => out.push((key, x.to_string())),
                }
            }
        }
        _ if v != default => out.push((prefix.to_string(), v.to_string())),
        _ => {}
    }
}

fn lookup<'a>(v: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(v, |v, k| v.get(k))
}

/// The value of `key` (`section.name`) in `cfg`.
pub fn get(cfg: &SimConfig, key: &str) -> Result<f64, SimError> {
    let v = toml::Value::try_from(cfg).map_err(|e| SimError::Config(e.to_string()))?;
    lookup(&v, key)
        .and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
        .ok_or_else(|| SimError::Config(format!("no numeric parameter `{key}`")))
}

/// `cfg` with the parameters set to `values` (keys of `params`).
pub fn with_values(
    cfg: &SimConfig,
    params: &[Parameter],
    values: &[f64],
) -> Result<SimConfig, SimError> {
    let mut v = toml::Value::try_from(cfg).map_err(|e| SimError::Config(e.to_string()))?;
    for (p, &x) in params.iter().zip(values) {
        let (section, name) = p
            .key
            .split_once('.')
            .ok_or_else(|| SimError::Config(format!("parameter `{}` has no section", p.key)))?;
        let slot = v
            .get_mut(section)
            .and_then(|s| s.get_mut(name))
            .ok_or_else(|| SimError::Config(format!("no parameter `{}`", p.key)))?;
        *slot = toml::Value::Float(x);
    }
    let cfg: SimConfig = v
        .try_into()
        .map_err(|e: toml::de::Error| SimError::Config(e.to_string()))?;
    cfg.validate()?;
    Ok(cfg)
}

/// The TOML overrides that set `params` to `values`, plus `extra` (key, TOML value) pairs,
/// one `[section]` table per section in order of first appearance.
pub fn overrides_toml(params: &[Parameter], values: &[f64], extra: &[(&str, String)]) -> String {
    let mut sections: Vec<(String, Vec<String>)> = Vec::new();
    let entries = params
        .iter()
        .zip(values)
        .map(|(p, x)| (p.key, format!("{x:.6e}")))
        .chain(extra.iter().map(|(k, v)| (*k, v.clone())));
    for (key, value) in entries {
        let (s, name) = key.split_once('.').unwrap_or(("", key));
        let line = format!("{name} = {value}");
        match sections.iter_mut().find(|(n, _)| n == s) {
            Some((_, lines)) => lines.push(line),
            None => sections.push((s.to_string(), vec![line])),
        }
    }
    sections
        .iter()
        .map(|(s, lines)| format!("[{s}]\n{}\n", lines.join("\n")))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The loss of a fidelity report (see the module documentation), every channel weighted alike,
/// the systematic error at [`SYSTEMATIC_WEIGHT`], the pose gain error at [`GAIN_WEIGHT`].
pub fn loss(report: &FidelityReport) -> f64 {
    CalibrationOptions::default().loss(report)
}

/// How far the replays' object moves from as far as the real one: per object and pose channel
/// (x, y, yaw), |1 − the median over its pairs of the [`gain`](crate::fidelity::gain)|, capped
/// at [`NRMSE_CAP`], averaged over the channels and then over the objects. 0: the replays move
/// the object, in the real motion's direction, as far as the hand did.
pub fn gain_error(report: &FidelityReport) -> f64 {
    mean_over_channels_and_objects(report.per_object.values().map(|g| {
        report
            .channels
            .iter()
            .zip(&g.gain)
            .filter(|(c, _)| POSE_CHANNELS.contains(&c.as_str()))
            .filter_map(|(_, q)| q.map(|q| (1.0 - q.median).abs().min(NRMSE_CAP)))
            .collect()
    }))
}

/// The mean over the objects of each object's mean over its channels' values (objects with no
/// value left out; 0 when none has one).
fn mean_over_channels_and_objects(objects: impl Iterator<Item = Vec<f64>>) -> f64 {
    let means: Vec<f64> = objects
        .filter(|v| !v.is_empty())
        .map(|v| v.iter().sum::<f64>() / v.len() as f64)
        .collect();
    if means.is_empty() {
        0.0
    } else {
        means.iter().sum::<f64>() / means.len() as f64
    }
}

/// The systematic part of a report's error, over the actuator channels (lag, load: what a
/// classifier sees; the pose channels' offsets are not carried into any model): per object and
/// channel, the mean over its pairs of the [`bias`](crate::fidelity::bias) (the replays' mean
/// error in units of the real motion), its absolute value capped at [`NRMSE_CAP`], averaged
/// over the channels and then over the objects.
pub fn systematic_error(report: &FidelityReport) -> f64 {
    let actuator: Vec<bool> = report
        .channels
        .iter()
        .map(|c| !POSE_CHANNELS.contains(&c.as_str()))
        .collect();
    let mut per_object: std::collections::BTreeMap<&str, Vec<(f64, usize)>> = Default::default();
    for p in &report.pairs {
        let acc = per_object
            .entry(p.object.as_str())
            .or_insert_with(|| vec![(0.0, 0); report.channels.len()]);
        for (a, b) in acc.iter_mut().zip(&p.bias) {
            if let Some(b) = b {
                a.0 += b;
                a.1 += 1;
            }
        }
    }
    mean_over_channels_and_objects(per_object.values().map(|acc| {
        acc.iter()
            .zip(&actuator)
            .filter(|((_, n), a)| **a && *n > 0)
            .map(|((total, n), _)| (total / *n as f64).abs().min(NRMSE_CAP))
            .collect()
    }))
}

/// The per-episode part of the loss, with the object's pose channels (`x`, `y`, `yaw`: truth,
/// which no model sees) weighted by `pose_weight` against the actuator channels (lag, load:
/// what the models see) in each episode's weighted mean NRMSE; no systematic term.
pub fn loss_weighted(report: &FidelityReport, pose_weight: f64) -> f64 {
    let weights: Vec<f64> = report
        .channels
        .iter()
        .map(|c| {
            if POSE_CHANNELS.contains(&c.as_str()) {
                pose_weight
            } else {
                1.0
            }
        })
        .collect();
    let mut total = 0.0;
    for p in &report.pairs {
        let (mut sum, mut wsum) = (0.0, 0.0);
        for (x, w) in p.nrmse.iter().zip(&weights) {
            if let Some(x) = x {
                sum += w * x.min(NRMSE_CAP);
                wsum += w;
            }
        }
        let mean = if wsum > 0.0 { sum / wsum } else { NRMSE_CAP };
        let spans: Vec<f64> = p
            .ranges
            .iter()
            .filter(|r| r[0] > 0.0 && r[1].is_finite())
            .map(|r| ((r[1] - r[0]).abs() / r[0]).min(NRMSE_CAP))
            .collect();
        let span = if spans.is_empty() {
            NRMSE_CAP
        } else {
            spans.iter().sum::<f64>() / spans.len() as f64
        };
        total += RANGE_WEIGHT * span;
        // where the grasp put the object, against where the camera saw it
        let start = (p.start_offset / START_SCALE).min(NRMSE_CAP);
        total += mean
            + START_WEIGHT * start
            + if p.sim_dropped && !p.real_dropped {
                1.0
            } else {
                0.0
            };
    }
    // replays that never grasped count as the worst
    total += NRMSE_CAP * report.unmatched_real.len() as f64;
    total / (report.pairs.len() + report.unmatched_real.len()).max(1) as f64
}

/// Replays `real` under `cfg` and scores it against the recording.
pub fn evaluate(
    cfg: &SimConfig,
    real: &Dataset,
    cols: &ReplayColumns,
    objects: &[ObjectSpec],
    opts: &ReplayOptions,
) -> Result<FidelityReport, SimError> {
    let (sim, _) = replay(cfg, real, cols, objects, opts, &|| {})?;
    if sim.is_empty() {
        // no replay grasped its object: every episode is unmatched (the worst loss)
        return Ok(FidelityReport::unmatched(real, opts.steps));
    }
    fidelity(real, &sim, cols, opts.steps)
}

/// Sensor noise from the recordings' residuals: the σ of the current and of the position
/// readings, in counts, from the second differences of every episode's first `steps` states
/// (robust: 1.4826 · median |Δ²x| / √6, which white noise of σ gives; of whole counts the
/// grouped median, interpolated within its count), taken where the servo
/// holds: over three readings whose target has not moved for [`HELD_STEPS`] steps, so the shaft
/// and its current are still and what changes is the sensor. Over every step (what fits 1-30
/// took) the motion at 10 Hz counts as noise: on the OpenHand recordings 3.63 current and 0.61
/// position counts, where the held servos read the same position in 77 % of consecutive states
/// (white noise of σ 0.61 before the rounding gives 42 %) and their current within a count or two
/// (CALIBRATION.md, "Sensor noise where the servo holds"). Recordings with fewer than
/// [`MIN_HELD_WINDOWS`] such windows per channel kind fall back to every step.
pub fn sensor_noise(
    real: &Dataset,
    cols: &ReplayColumns,
    counts_per_normalized: f64,
    steps: usize,
) -> Result<SensorNoise, SimError> {
    let ix = cols.indices(real, "recording", SimError::Calibration)?;
    let (loads, angles, targets) = (ix.torques, ix.angles, ix.targets);
    // a target that moved by less than half a position count has not moved
    let still = 0.5 / counts_per_normalized;
    let sigma = |chans: [usize; 2], scale: f64| {
        let (mut held, mut all) = (Vec::new(), Vec::new());
        for e in &real.episodes {
            for (&c, &tc) in chans.iter().zip(&targets) {
                let x: Vec<f64> = e.channel(c).take(steps + 1).collect();
                let tg: Vec<f64> = e.channel(tc).take(steps + 1).collect();
                for t in 2..x.len() {
                    let d2 = ((x[t] - 2.0 * x[t - 1] + x[t - 2]) * scale).abs();
                    if !d2.is_finite() {
                        continue;
                    }
                    all.push(d2);
                    // the target unchanged from HELD_STEPS steps before the window to its end
                    if t >= HELD_STEPS + 2
                        && tg[t - HELD_STEPS - 2..=t]
                            .windows(2)
                            .all(|w| (w[1] - w[0]).abs() < still)
                    {
                        held.push(d2);
                    }
                }
            }
        }
        let n = held.len();
        let d2 = if n >= MIN_HELD_WINDOWS { held } else { all };
        (1.4826 * median_abs(d2) / 6f64.sqrt(), n)
    };
    // both kinds see the same targets, so the same held windows (but for unreadable values)
    let (current_counts, held_windows) = sigma(loads, 1.0);
    let (position_counts, _) = sigma(angles, counts_per_normalized);
    Ok(SensorNoise {
        current_counts,
        position_counts,
        held_windows,
    })
}

/// The sensors' noise as [`sensor_noise`] reads it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensorNoise {
    /// σ of the current readings, counts.
    pub current_counts: f64,
    /// σ of the position readings, counts.
    pub position_counts: f64,
    /// Windows where the servos hold (of the current readings, both actuators): at least
    /// [`MIN_HELD_WINDOWS`], the noise is read over them; fewer, over every step.
    pub held_windows: usize,
}

impl SensorNoise {
    /// Whether the noise was read where the servos hold (not over every step).
    pub fn from_holds(&self) -> bool {
        self.held_windows >= MIN_HELD_WINDOWS
    }

    /// Where the noise was read, in words (for `calibrate`'s report and its fit's provenance).
    pub fn source(&self) -> String {
        if self.from_holds() {
            format!("where the servos hold, {} windows", self.held_windows)
        } else {
            format!(
                "over every step: only {} windows where the servos hold",
                self.held_windows
            )
        }
    }
}

/// The median of non-negative values; of whole counts (every value within 0.05 of an integer:
/// the readings' quantisation) the grouped median, interpolated within the class of width one
/// count (half a count for 0) that holds it, so that it moves with the data instead of jumping
/// between whole counts: held positions read the same count in about two windows of three,
/// where the plain median is 0 or 1 by a few per cent either way.
fn median_abs(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    if !v.iter().all(|x| (x - x.round()).abs() < 0.05) {
        return v[v.len() / 2];
    }
    let half = v.len() as f64 / 2.0;
    let mut below = 0usize;
    let mut i = 0;
    while i < v.len() {
        let k = v[i].round();
        let n = v[i..].iter().take_while(|x| x.round() == k).count();
        if (below + n) as f64 >= half {
            let (lo, width) = if k == 0.0 { (0.0, 0.5) } else { (k - 0.5, 1.0) };
            return lo + width * (half - below as f64) / n as f64;
        }
        below += n;
        i += n;
    }
    v[v.len() - 1]
}

/// Steps a target must have held before the three readings of a noise window (so the servo
/// has come to rest: it settles within a step or two at 10 Hz).
pub const HELD_STEPS: usize = 2;
/// Held windows needed (per channel kind, over both actuators) to read the noise from holds.
pub const MIN_HELD_WINDOWS: usize = 100;

/// The turns per normalised position unit that the recorder used, from the quantum of its
/// position readings: one Present Position count is `1 / (counts_per_turn · travel)` of a unit,
/// so every step of a recorded position is a whole number of quanta. The recorder's travel is
/// not in the files (the OpenHand node's Model O class has 0.7 turn, its T42 classes
/// 0.75-0.95), and it sets the scale of every position and lag. `None` where the readings are
/// not quantised (filtered or simulated data) or too few of them move.
pub fn normalized_travel_from_quantum(
    real: &Dataset,
    cols: &ReplayColumns,
    counts_per_turn: u32,
    steps: usize,
) -> Result<Option<f64>, SimError> {
    let ix = cols.indices(real, "recording", SimError::Calibration)?;
    let mut d: Vec<f64> = Vec::new();
    for e in &real.episodes {
        for &c in &ix.angles {
            let x: Vec<f64> = e.channel(c).take(steps + 1).collect();
            d.extend(
                x.windows(2)
                    .map(|w| (w[1] - w[0]).abs())
                    .filter(|v| v.is_finite() && *v > 1e-12),
            );
        }
    }
    if d.len() < 100 {
        return Ok(None);
    }
    d.sort_by(f64::total_cmp);
    // A first guess well inside the smallest steps (a stray rounding step below one quantum
    // cannot set it), refined over every step that is a whole number of quanta (CSV files keep
    // about six digits, so each step carries its own rounding).
    let q0 = d[d.len() / 100];
    let (mut sum_d, mut sum_k, mut on, mut near) = (0.0, 0.0, 0usize, 0usize);
    for &v in &d {
        let r = v / q0;
        if r > 16.5 {
            continue;
        }
        near += 1;
        let k = r.round();
        if k >= 1.0 && (r - k).abs() < 0.15 {
            sum_d += v;
            sum_k += k;
            on += 1;
        }
    }
    if near < 100 || (on as f64) < 0.95 * near as f64 {
        return Ok(None);
    }
    // to a thousandth of a turn: the node's travels are given to a hundredth, and the six digits
    // of a CSV file leave the estimate about 2·10⁻⁴ off
    let travel = sum_k / sum_d / counts_per_turn as f64;
    Ok(Some((travel * 1000.0).round() / 1000.0))
}

/// The servo's lag per unit of load in the recordings, rad per N·m: the least-squares slope of
/// `target(t − 1) − position(t)` (the goal in force when state t is read) on |load(t)|, over
/// the states from the third on (the first two hold the close's load).
pub fn servo_lag_per_torque(
    real: &Dataset,
    cols: &ReplayColumns,
    cfg: &SimConfig,
    steps: usize,
) -> Result<f64, SimError> {
    let regs = crate::actuator::Registers::from_config(&cfg.actuator);
    let ix = cols.indices(real, "recording", SimError::Calibration)?;
    let (mut sx, mut sy, mut sxx, mut sxy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..2 {
        let (a, l, g) = (ix.angles[i], ix.torques[i], ix.targets[i]);
        for e in &real.episodes {
            for t in 3..e.len().min(steps + 1) {
                let lag = regs.normalized_to_rad(e.state(t - 1)[g] - e.state(t)[a]);
                let tau = e.state(t)[l].abs() * regs.current_per_count * regs.torque_constant;
                if lag.is_finite() && tau.is_finite() {
                    sx += tau;
                    sy += lag;
                    sxx += tau * tau;
                    sxy += tau * lag;
                    n += 1.0;
                }
            }
        }
    }
    let var = sxx - sx * sx / n;
    if n < 10.0 || var <= 0.0 {
        return Err(SimError::Calibration(
            "too few states to identify the servo's lag".into(),
        ));
    }
    Ok((sxy - sx * sy / n) / var)
}

/// The Position P Gain that gives the simulated servo the recordings' lag per N·m (the
/// simulated lag is τ / (τ_stall · kp), and kp is proportional to the gain).
pub fn servo_p_gain(cfg: &SimConfig, lag_per_torque: f64) -> f64 {
    let a = crate::actuator::Actuator::new(&cfg.actuator);
    let sim = 1.0 / (cfg.actuator.stall_torque * a.kp());
    cfg.actuator.position_p_gain * sim / lag_per_torque
}

/// What the recordings tell without a fit: the sensors' noise and the servo's lag under load.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measured {
    /// The sensors' noise ([`sensor_noise`]).
    pub noise: SensorNoise,
    /// The servo's lag per unit of load, rad per N·m ([`servo_lag_per_torque`]).
    pub lag_per_torque: f64,
    /// The Position P Gain that gives the simulated servo that lag ([`servo_p_gain`]).
    pub position_p_gain: f64,
    /// Turns per normalised position unit, from the positions' quantum
    /// ([`normalized_travel_from_quantum`]); `None`: not quantised, the configuration's kept.
    pub normalized_travel: Option<f64>,
}

/// Measures on the first `steps` states of `real`'s episodes what needs no fit (the travel of
/// a position unit, the sensor noise, then the servo's lag and its P gain), and returns `base`
/// with it set, the starting point of [`calibrate`].
pub fn measure(
    base: &SimConfig,
    real: &Dataset,
    cols: &ReplayColumns,
    steps: usize,
) -> Result<(SimConfig, Measured), SimError> {
    let mut cfg = base.clone();
    // the travel first: the position noise in counts and the lag in rad are read through it
    let travel = normalized_travel_from_quantum(real, cols, base.actuator.counts_per_turn, steps)?;
    if let Some(t) = travel {
        cfg.actuator.normalized_travel = t;
    }
    let regs = crate::actuator::Registers::from_config(&cfg.actuator);
    let counts_per_normalized = regs.normalized_travel * regs.counts_per_turn as f64;
    let noise = sensor_noise(real, cols, counts_per_normalized, steps)?;
    cfg.sensor.current_noise_counts = noise.current_counts;
    cfg.sensor.position_noise_counts = noise.position_counts;
    let lag = servo_lag_per_torque(real, cols, &cfg, steps)?;
    cfg.actuator.position_p_gain = servo_p_gain(&cfg, lag);
    let measured = Measured {
        noise,
        lag_per_torque: lag,
        position_p_gain: cfg.actuator.position_p_gain,
        normalized_travel: travel,
    };
    Ok((cfg, measured))
}

/// How to calibrate.
#[derive(Debug, Clone)]
pub struct CalibrationOptions {
    pub generations: usize,
    /// CMA-ES population; `None`: its default (4 + 3 ln d).
    pub population: Option<usize>,
    /// Initial step in box coordinates (each parameter's range is 1).
    pub sigma: f64,
    pub seed: u64,
    pub replay: ReplayOptions,
    /// Evaluation cache (JSON lines); `None`: no cache, no resume.
    pub cache: Option<PathBuf>,
    /// Weight of the object's pose channels in the loss ([`loss_weighted`]); 1: all alike.
    pub pose_weight: f64,
    /// Weight of the [`systematic_error`] in the loss (default [`SYSTEMATIC_WEIGHT`]; 0: the
    /// loss of fits 1-13, per episode only).
    pub systematic_weight: f64,
    /// Weight of the [`gain_error`] in the loss (default [`GAIN_WEIGHT`]; 0: the loss of fit 14).
    pub gain_weight: f64,
    /// Keys of [`PARAMETERS`] held at the start's value instead of searched (empty: all searched).
    pub hold: Vec<String>,
}

impl CalibrationOptions {
    /// The parameters this calibration searches: [`PARAMETERS`] less the held ones; an error
    /// for a held key that is not one of them.
    pub fn searched(&self) -> Result<Vec<Parameter>, SimError> {
        for key in &self.hold {
            if !PARAMETERS.iter().any(|p| p.key == key) {
                return Err(SimError::Calibration(format!(
                    "cannot hold `{key}`: not a calibrated parameter (they are {})",
                    PARAMETERS
                        .iter()
                        .map(|p| p.key)
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        }
        Ok(PARAMETERS
            .iter()
            .filter(|p| !self.hold.iter().any(|k| k == p.key))
            .copied()
            .collect())
    }
}

impl CalibrationOptions {
    /// The loss these options minimise: [`loss_weighted`] plus the weighted
    /// [`systematic_error`] and [`gain_error`].
    pub fn loss(&self, report: &FidelityReport) -> f64 {
        loss_weighted(report, self.pose_weight)
            + self.systematic_weight * systematic_error(report)
            + self.gain_weight * gain_error(report)
    }
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            generations: 30,
            population: None,
            sigma: 0.15,
            seed: 0,
            replay: ReplayOptions::default(),
            cache: None,
            pose_weight: 1.0,
            systematic_weight: SYSTEMATIC_WEIGHT,
            gain_weight: GAIN_WEIGHT,
            hold: Vec::new(),
        }
    }
}

/// What a calibration found.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    pub parameters: Vec<Parameter>,
    pub initial: Vec<f64>,
    pub fitted: Vec<f64>,
    pub loss_initial: f64,
    pub loss_fitted: f64,
    /// `replay.camera_mirror_x` chosen (the lower loss at the start of the two settings), and
    /// the loss of each setting (unmirrored, mirrored) at the start.
    pub camera_mirror_x: bool,
    pub mirror_losses: [f64; 2],
    pub evaluations: usize,
    /// Evaluations whose loss came from the cache.
    pub cached: usize,
    pub generations: usize,
    /// Best loss after each generation.
    pub history: Vec<f64>,
}

impl Calibration {
    /// `base` (the configuration the fit started from) with the fitted values and the chosen
    /// camera mirror.
    pub fn config(&self, base: &SimConfig) -> Result<SimConfig, SimError> {
        let mut cfg = with_values(base, &self.parameters, &self.fitted)?;
        cfg.replay.camera_mirror_x = self.camera_mirror_x;
        Ok(cfg)
    }

    /// The fit as TOML overrides of the defaults: the fitted parameters, the camera mirror,
    /// what was `measured`, and every other setting in which `base` (the start) differs from
    /// the defaults (say `[sim] pgs_iterations`), so that the file alone gives the fitted hand;
    /// an error unless it loads as a configuration.
    pub fn overrides(&self, base: &SimConfig, measured: &Measured) -> Result<String, SimError> {
        let mut extra: Vec<(String, String)> = vec![
            (
                "replay.camera_mirror_x".into(),
                self.camera_mirror_x.to_string(),
            ),
            (
                "sensor.current_noise_counts".into(),
                format!("{:.4}", measured.noise.current_counts),
            ),
            (
                "sensor.position_noise_counts".into(),
                format!("{:.4}", measured.noise.position_counts),
            ),
            (
                "actuator.position_p_gain".into(),
                format!("{:.1}", measured.position_p_gain),
            ),
        ];
        if let Some(t) = measured.normalized_travel {
            extra.push(("actuator.normalized_travel".into(), format!("{t:.6}")));
        }
        // the held parameters too, so that the file gives them even where they equal today's
        // defaults (which may change)
        for p in PARAMETERS
            .iter()
            .filter(|p| !self.parameters.iter().any(|q| q.key == p.key))
        {
            extra.push((p.key.to_string(), format!("{:.6e}", get(base, p.key)?)));
        }
        let written: Vec<String> = self
            .parameters
            .iter()
            .map(|p| p.key.to_string())
            .chain(extra.iter().map(|(k, _)| k.clone()))
            .collect();
        let as_toml =
            |c: &SimConfig| toml::Value::try_from(c).map_err(|e| SimError::Config(e.to_string()));
        let mut start = Vec::new();
        changed_leaves(
            &as_toml(base)?,
            &as_toml(&SimConfig::default())?,
            "",
            &mut start,
        );
        extra.extend(start.into_iter().filter(|(k, _)| !written.contains(k)));
        let extra: Vec<(&str, String)> =
            extra.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
        let body = overrides_toml(&self.parameters, &self.fitted, &extra);
        SimConfig::from_toml_overrides(&body)?;
        Ok(body)
    }
}

/// One evaluated point. The point and the loss are stored as their bits too, so that a resumed
/// run finds exactly the points (and gets exactly the losses) that it asks for again.
#[derive(Serialize, Deserialize)]
struct CacheLine {
    x: Vec<f64>,
    loss: f64,
    x_bits: Vec<u64>,
    loss_bits: u64,
}

/// The first line of a cache file: what its losses were computed for.
#[derive(Serialize, Deserialize)]
struct CacheSetup {
    setup: String,
}

/// A fingerprint of everything a loss depends on besides the point: the starting configuration,
/// the fit episodes, the replay options and the searched parameters. A cache made for other
/// settings would hand back losses of another problem.
fn setup_fingerprint(base: &SimConfig, real: &Dataset, opts: &CalibrationOptions) -> String {
    let text = serde_json::to_string(&(
        toml::to_string(base).unwrap_or_default(),
        real.episodes
            .iter()
            .map(|e| e.id.as_str())
            .collect::<Vec<_>>(),
        (opts.replay.steps, opts.replay.seed, opts.replay.noise),
        opts.searched()
            .unwrap_or_default()
            .iter()
            .map(|p| (p.key, p.lo, p.hi, p.log))
            .collect::<Vec<_>>(),
    ))
    .expect("the setup serializes")
        // a weighted loss is another setup; the default keeps the fingerprints of older caches
        + &if opts.pose_weight == 1.0 {
            String::new()
        } else {
            format!("pose_weight={}", opts.pose_weight)
        }
        + &format!("systematic_weight={}", opts.systematic_weight)
        + &if opts.gain_weight == 0.0 {
            String::new()
        } else {
            format!("gain_weight={}", opts.gain_weight)
        };
    // FNV-1a, 64 bits: stable across runs and platforms (std's hasher is not)
    let h = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    format!("{h:016x}")
}

/// Reads the evaluations of a cache made for `setup` into `cache` and opens it for appending
/// (a new file starts with the setup line). A cache of another setup is an error.
fn open_cache(
    path: &Path,
    setup: &str,
    cache: &mut HashMap<Vec<u64>, f64>,
) -> Result<std::fs::File, SimError> {
    let err = |m: String| SimError::Calibration(format!("{}: {m}", path.display()));
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(err(e.to_string())),
    };
    let mut lines = text.lines();
    if let Some(first) = lines.next() {
        match serde_json::from_str::<CacheSetup>(first) {
            Ok(c) if c.setup == setup => {}
            _ => {
                return Err(err(
                    "this evaluation cache was made for other settings (fit episodes, steps, seed, starting configuration or parameters); remove it or write to another --out".into(),
                ))
            }
        }
    }
    let n = text.lines().count();
    for (i, line) in lines.enumerate() {
        // a line cut short by an interrupted run (the last one) is ignored
        match serde_json::from_str::<CacheLine>(line) {
            Ok(c) => {
                cache.insert(c.x_bits, f64::from_bits(c.loss_bits));
            }
            Err(_) if i + 2 == n => {}
            Err(_) => {
                return Err(err(format!(
                    "line {}: not a cache line; remove the file to start afresh",
                    i + 2
                )))
            }
        }
    }
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| err(e.to_string()))?;
    let line = if text.is_empty() {
        serde_json::to_string(&CacheSetup {
            setup: setup.to_string(),
        })
        .expect("the setup line serializes")
            + "\n"
    } else if !text.ends_with('\n') {
        // the cut line must not run into the next one
        "\n".to_string()
    } else {
        String::new()
    };
    f.write_all(line.as_bytes())
        .map_err(|e| err(e.to_string()))?;
    Ok(f)
}

fn cache_key(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// Fits `PARAMETERS` of `base` (less `opts.hold`) to the episodes of `real` (the fit set). `progress(generation,
/// best loss)` is called after each generation.
pub fn calibrate(
    base: &SimConfig,
    real: &Dataset,
    cols: &ReplayColumns,
    objects: &[ObjectSpec],
    opts: &CalibrationOptions,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<Calibration, SimError> {
    if real.is_empty() {
        return Err(SimError::Calibration("no episodes to fit".into()));
    }
    if opts.generations == 0 {
        return Err(SimError::Calibration(
            "generations must be at least 1".into(),
        ));
    }
    // a held key that is not a parameter is refused before any replay
    let params = opts.searched()?;
    // Which way the camera's x runs is a discrete choice: take the better one at the start.
    let mut mirror_losses = [0.0; 2];
    for (k, mirror) in [false, true].into_iter().enumerate() {
        let mut c = base.clone();
        c.replay.camera_mirror_x = mirror;
        mirror_losses[k] = opts.loss(&evaluate(&c, real, cols, objects, &opts.replay)?);
    }
    let mut base = base.clone();
    base.replay.camera_mirror_x = mirror_losses[1] < mirror_losses[0];
    let base = &base;
    let initial: Vec<f64> = params
        .iter()
        .map(|p| get(base, p.key))
        .collect::<Result<_, _>>()?;
    let mut cache: HashMap<Vec<u64>, f64> = HashMap::new();
    let setup = setup_fingerprint(base, real, opts);
    let mut cache_file = match &opts.cache {
        Some(path) => Some(open_cache(path, &setup, &mut cache)?),
        None => None,
    };
    let mut evaluations = 0;
    let mut cached = 0;
    let failure: std::cell::RefCell<Option<SimError>> = Default::default();
    let mut eval = |x: &[f64]| -> f64 {
        evaluations += 1;
        if let Some(&l) = cache.get(&cache_key(x)) {
            cached += 1;
            return l;
        }
        let values: Vec<f64> = params.iter().zip(x).map(|(p, &u)| p.from_unit(u)).collect();
        let l = match with_values(base, &params, &values)
            .and_then(|cfg| evaluate(&cfg, real, cols, objects, &opts.replay))
        {
            Ok(r) => opts.loss(&r),
            Err(e) => {
                failure.borrow_mut().get_or_insert(e);
                f64::INFINITY
            }
        };
        cache.insert(cache_key(x), l);
        if let Some(f) = cache_file.as_mut() {
            let line = serde_json::to_string(&CacheLine {
                x: x.to_vec(),
                loss: l,
                x_bits: cache_key(x),
                loss_bits: l.to_bits(),
            })
            .expect("a cache line serializes");
            let _ = writeln!(f, "{line}");
        }
        l
    };
    let start: Vec<f64> = params
        .iter()
        .zip(&initial)
        .map(|(p, &v)| p.to_unit(v))
        .collect();
    let loss_initial = eval(&start);
    if let Some(e) = failure.borrow_mut().take() {
        return Err(e);
    }
    let mut best = (start.clone(), loss_initial);
    let mut history = Vec::new();
    {
        let objective = |x: &DVector<f64>| {
            let v: Vec<f64> = x.iter().map(|u| u.clamp(0.0, 1.0)).collect();
            // points outside the box cost their distance to it, so that the search stays inside
            let outside: f64 = x.iter().map(|u| (u - u.clamp(0.0, 1.0)).abs()).sum();
            let l = eval(&v);
            if l < best.1 {
                best = (v, l);
            }
            l + outside
        };
        let mut options = CMAESOptions::new(start.clone(), opts.sigma)
            .seed(opts.seed)
            .max_generations(opts.generations);
        if let Some(p) = opts.population {
            options = options.population_size(p.max(2));
        }
        let mut state = options
            .build(objective)
            .map_err(|e| SimError::Calibration(format!("CMA-ES options: {e:?}")))?;
        for g in 0..opts.generations {
            let done = state.next();
            let b = state
                .overall_best_individual()
                .map_or(f64::INFINITY, |i| i.value);
            history.push(b);
            progress(g + 1, b);
            if done.is_some() {
                break;
            }
        }
    }
    if let Some(e) = failure.into_inner() {
        return Err(e);
    }
    let fitted: Vec<f64> = params
        .iter()
        .zip(&best.0)
        .map(|(p, &u)| p.from_unit(u))
        .collect();
    Ok(Calibration {
        parameters: params,
        initial,
        fitted,
        loss_initial,
        loss_fitted: best.1,
        camera_mirror_x: base.replay.camera_mirror_x,
        mirror_losses,
        evaluations,
        cached,
        generations: history.len(),
        history,
    })
}

/// Parses a plan list such as `1-6`, `7` or `1,3,5-6`; an empty list is an error.
pub fn parse_plans(text: &str) -> Result<Vec<String>, SimError> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let bad = || {
            SimError::Calibration(format!(
                "plan range `{part}`: expected a number or a range such as 1-6"
            ))
        };
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (u32, u32) = (
                    a.trim().parse().map_err(|_| bad())?,
                    b.trim().parse().map_err(|_| bad())?,
                );
                if a > b {
                    return Err(SimError::Calibration(format!(
                        "plan range `{part}` is empty: {a} is after {b}"
                    )));
                }
                out.extend((a..=b).map(|p| p.to_string()));
            }
            None => out.push(part.parse::<u32>().map_err(|_| bad())?.to_string()),
        }
    }
    if out.is_empty() {
        return Err(SimError::Calibration(format!(
            "the plan list `{text}` names no plan"
        )));
    }
    Ok(out)
}

/// The episodes of `ds` whose `key` (e.g. `plan`) is one of `values`, at most `per_object` of
/// each object (spread evenly over its episodes, in file order); an empty selection is an
/// error.
pub fn select_episodes(
    ds: &Dataset,
    key: &str,
    values: &[String],
    per_object: Option<usize>,
) -> Result<Dataset, SimError> {
    let mut by_object: std::collections::BTreeMap<&str, Vec<usize>> = Default::default();
    for (i, e) in ds.episodes.iter().enumerate() {
        if e.get(key).is_some_and(|v| values.iter().any(|w| w == v)) {
            by_object.entry(e.label.as_str()).or_default().push(i);
        }
    }
    let mut chosen = Vec::new();
    for idx in by_object.values() {
        match per_object {
            Some(k) if k < idx.len() => {
                chosen.extend((0..k).map(|j| idx[j * idx.len() / k]));
            }
            _ => chosen.extend(idx),
        }
    }
    chosen.sort_unstable();
    if chosen.is_empty() {
        return Err(SimError::Calibration(format!(
            "no episode has {key} in {{{}}}",
            values.join(", ")
        )));
    }
    Ok(ds.subset(&chosen))
}

/// Writes `text` to `path` through a temporary file beside it.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), SimError> {
    Ok(proprio_data::io::write_atomic(path, text.as_bytes())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_of_whole_counts_is_interpolated_within_its_count() {
        // three zeros of five: the median's class is 0 (0 to 0.5 count), 2.5 of its 3 values
        assert!((median_abs(vec![1.0, 0.0, 0.0, 1.0, 0.0]) - 0.5 * 2.5 / 3.0).abs() < 1e-12);
        // two zeros of five: the class of 1 (0.5 to 1.5), 0.5 of its 3 values
        assert!((median_abs(vec![1.0, 0.0, 1.0, 0.0, 1.0]) - (0.5 + 0.5 / 3.0)).abs() < 1e-12);
        // readings off the counts: the plain median
        assert_eq!(median_abs(vec![0.3, 0.1, 0.2]), 0.2);
        assert!(median_abs(vec![]).is_nan());
    }

    #[test]
    fn parameters_exist_and_map_to_their_box() {
        let cfg = SimConfig::default();
        for p in PARAMETERS {
            let v = get(&cfg, p.key).unwrap();
            assert!(
                (p.lo..=p.hi).contains(&v),
                "{}: default {v} outside [{}, {}]",
                p.key,
                p.lo,
                p.hi
            );
            assert!((p.from_unit(p.to_unit(v)) - v).abs() <= 1e-9 * v.abs().max(1.0));
        }
        let values: Vec<f64> = PARAMETERS.iter().map(|p| p.from_unit(0.25)).collect();
        let c = with_values(&cfg, &PARAMETERS, &values).unwrap();
        for (p, v) in PARAMETERS.iter().zip(&values) {
            assert_eq!(get(&c, p.key).unwrap(), *v);
        }
        let over = SimConfig::from_toml_overrides(&overrides_toml(
            &PARAMETERS,
            &values,
            &[("sensor.current_noise_counts", "2.5".into())],
        ))
        .unwrap();
        assert_eq!(over.sensor.current_noise_counts, 2.5);
        for (p, v) in PARAMETERS.iter().zip(&values) {
            assert!((get(&over, p.key).unwrap() - v).abs() <= 1e-6 * v.abs());
        }
    }

    #[test]
    fn a_calibration_gives_its_config_and_overrides() {
        let base = SimConfig::default();
        let fitted: Vec<f64> = PARAMETERS.iter().map(|p| p.from_unit(0.75)).collect();
        let cal = Calibration {
            parameters: PARAMETERS.to_vec(),
            initial: PARAMETERS
                .iter()
                .map(|p| get(&base, p.key).unwrap())
                .collect(),
            fitted: fitted.clone(),
            loss_initial: 1.0,
            loss_fitted: 0.5,
            camera_mirror_x: !base.replay.camera_mirror_x,
            mirror_losses: [1.0, 1.1],
            evaluations: 10,
            cached: 0,
            generations: 1,
            history: vec![0.5],
        };
        let cfg = cal.config(&base).unwrap();
        assert_eq!(cfg.replay.camera_mirror_x, cal.camera_mirror_x);
        for (p, v) in PARAMETERS.iter().zip(&fitted) {
            assert_eq!(get(&cfg, p.key).unwrap(), *v);
        }
        let measured = Measured {
            noise: SensorNoise {
                current_counts: 1.25,
                position_counts: 0.5,
                held_windows: 1000,
            },
            lag_per_torque: 0.03,
            position_p_gain: 812.0,
            normalized_travel: Some(0.75),
        };
        let text = cal.overrides(&SimConfig::default(), &measured).unwrap();
        let over = SimConfig::from_toml_overrides(&text).unwrap();
        assert_eq!(over.replay.camera_mirror_x, cal.camera_mirror_x);
        assert_eq!(over.sensor.current_noise_counts, 1.25);
        assert_eq!(over.sensor.position_noise_counts, 0.5);
        assert_eq!(over.actuator.position_p_gain, 812.0);
        assert_eq!(over.actuator.normalized_travel, 0.75);
        // a travel that was not measured is not written: the configuration's stays
        let kept = cal
            .overrides(
                &SimConfig::default(),
                &Measured {
                    normalized_travel: None,
                    ..measured
                },
            )
            .unwrap();
        assert!(!kept.contains("normalized_travel"), "{kept}");
        for (p, v) in PARAMETERS.iter().zip(&fitted) {
            assert!((get(&over, p.key).unwrap() - v).abs() <= 1e-6 * v.abs());
        }
        // the start's settings outside the box go into the file too, and nothing else of it:
        // the file alone gives the fitted hand
        let start = SimConfig::from_toml_overrides(
            "[sim]\npgs_iterations = 4\n[finger]\ndistal_length = 0.06\n[replay.yaw_offsets]\nsqr = 0.25\n",
        )
        .unwrap();
        let text = cal.overrides(&start, &measured).unwrap();
        let over = SimConfig::from_toml_overrides(&text).unwrap();
        assert_eq!(over.sim.pgs_iterations, 4, "{text}");
        assert_eq!(over.finger.distal_length, 0.06);
        assert_eq!(over.replay.yaw_offsets, start.replay.yaw_offsets);
        assert_eq!(over.replay.camera_mirror_x, cal.camera_mirror_x);
        assert_eq!(over.sensor.current_noise_counts, 1.25);
        assert_eq!(text.matches("pgs_iterations").count(), 1);
        assert!(!text.contains("proximal_length"), "{text}");
        // a held parameter (not searched) is written with the start's value, even the default's
        let held = Calibration {
            parameters: PARAMETERS[1..].to_vec(),
            initial: cal.initial[1..].to_vec(),
            fitted: fitted[1..].to_vec(),
            ..cal
        };
        let text = held.overrides(&SimConfig::default(), &measured).unwrap();
        let v: toml::Value = toml::from_str(&text).unwrap();
        let (section, name) = PARAMETERS[0].key.split_once('.').unwrap();
        let written = v[section][name].as_float().unwrap();
        let default = get(&SimConfig::default(), PARAMETERS[0].key).unwrap();
        assert!((written - default).abs() <= 1e-6 * default, "{text}");
    }

    #[test]
    fn the_committed_fits_load_and_lie_in_the_box() {
        for text in [
            include_str!("../config/fitted-openhand.toml"),
            include_str!("../config/fitted-openhand-fit1.toml"),
            include_str!("../config/fitted-openhand-fit5.toml"),
            include_str!("../config/fitted-openhand-fit14.toml"),
            include_str!("../config/fitted-openhand-fit15.toml"),
            include_str!("../config/fitted-openhand-fit16.toml"),
            include_str!("../config/fitted-openhand-fit17.toml"),
            include_str!("../config/fitted-openhand-fit24.toml"),
            include_str!("../config/fitted-openhand-fit29.toml"),
            include_str!("../config/fitted-openhand-fit31.toml"),
            include_str!("../config/fitted-openhand-fit32.toml"),
        ] {
            let cfg = SimConfig::from_toml_overrides(text).unwrap();
            for p in PARAMETERS {
                let v = get(&cfg, p.key).unwrap();
                assert!((p.lo..=p.hi).contains(&v), "{}: {v}", p.key);
            }
        }
    }

    /// The default hand is fit 32, value for value: the file that says how it was fitted and
    /// the defaults cannot drift apart. Fit 32 is fit 31 but for the five parameters its search
    /// moved and the P gain it identified; fit 31 is fit 29 but for the sensor noise, and fit 29
    /// fit 24 but for the backdrive ratio.
    #[test]
    fn the_default_hand_is_fit_32() {
        let load = |text: &str| SimConfig::from_toml_overrides(text).unwrap();
        let fit = load(include_str!("../config/fitted-openhand-fit32.toml"));
        assert_eq!(fit, SimConfig::default());
        assert_ne!(fit, SimConfig::unfitted("").unwrap());
        // what fit 32's search moved (and its P gain, identified on its fit episodes)
        let searched = |mut c: SimConfig| {
            let (a, b) = (&mut c.actuator, &fit.actuator);
            a.gear_friction = b.gear_friction;
            a.gear_friction_load = b.gear_friction_load;
            a.gear_static_ratio = b.gear_static_ratio;
            a.gear_stribeck_speed = b.gear_stribeck_speed;
            a.position_p_gain = b.position_p_gain;
            c.tendon.routing_creep_rate = fit.tendon.routing_creep_rate;
            c
        };
        let fit31 = load(include_str!("../config/fitted-openhand-fit31.toml"));
        assert_eq!(fit31.actuator.gear_static_ratio, 1.0);
        assert_eq!(searched(fit31.clone()), fit);
        let mut fit29 = load(include_str!("../config/fitted-openhand-fit29.toml"));
        assert_eq!(fit29.sensor.current_noise_counts, 3.6316);
        fit29.sensor = fit31.sensor.clone();
        assert_eq!(fit29, fit31);
        let mut fit24 = load(include_str!("../config/fitted-openhand-fit24.toml"));
        assert_eq!(fit24.actuator.gear_backdrive_ratio, 1.0);
        fit24.actuator.gear_backdrive_ratio = 0.0;
        fit24.sensor = fit31.sensor.clone();
        assert_eq!(fit24, fit31);
    }

    /// The fits since fit 16 name every calibrated parameter, so that a later default cannot
    /// leak into them (fit 15's file, which had no joint friction per tension, took fit 17's
    /// when fit 17 became the default, until its value was written into it).
    #[test]
    fn the_recent_fits_name_every_calibrated_parameter() {
        for text in [
            include_str!("../config/fitted-openhand-fit15.toml"),
            include_str!("../config/fitted-openhand-fit16.toml"),
            include_str!("../config/fitted-openhand-fit17.toml"),
            include_str!("../config/fitted-openhand-fit24.toml"),
            include_str!("../config/fitted-openhand-fit29.toml"),
            include_str!("../config/fitted-openhand-fit31.toml"),
            include_str!("../config/fitted-openhand-fit32.toml"),
        ] {
            let v: toml::Value = toml::from_str(text).unwrap();
            for p in PARAMETERS {
                assert!(lookup(&v, p.key).is_some(), "{} missing", p.key);
            }
        }
    }

    #[test]
    fn plan_lists() {
        assert_eq!(parse_plans("1-3,7").unwrap(), vec!["1", "2", "3", "7"]);
        assert!(parse_plans("").is_err());
        assert!(parse_plans("5-2")
            .unwrap_err()
            .to_string()
            .contains("empty"));
        assert!(parse_plans("a").is_err());
    }
}
