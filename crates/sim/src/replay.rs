//! Replay of recorded episodes (system identification): every recorded episode is run again on
//! the simulated hand from its own start, and the simulated one is written in the recording's
//! own channels and units, so that the two can be compared step by step
//! ([`crate::fidelity`]) and a model trained on one can be evaluated on the other.
//!
//! For each recorded episode:
//! 1. the object is placed at the recorded first pose, taken from the camera frame to the palm
//!    frame by `[replay]`'s transform (part of the calibration);
//! 2. the hand grasps it until each actuator feels the load it recorded at the first state;
//! 3. the actuators are driven with the recorded target positions, each held until the next
//!    recorded time stamp (the steps are not exactly 0.1 s apart). The recorded positions and
//!    the simulated ones share one physical zero up to a calibration offset, so the targets are
//!    shifted by the difference of the first-state positions.
//!
//! Units are the OpenHand node's: positions and targets normalised (fraction of the configured
//! travel), loads in signed Present Current counts (the sign of each actuator as recorded),
//! the object pose in the recorder's frame, tip forces in the recording's units
//! (`replay.tip_force_per_newton`).

use std::collections::BTreeMap;

use proprio_data::{Channel, Dataset, Episode, Role};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::SharedShape;
use rayon::prelude::*;

use crate::actuator::Registers;
use crate::config::SimConfig;
use crate::episode::{dropped_below, grasp_to, sensor_counts, EndReason};
use crate::generate::mix;
use crate::hand::{object_shape, Hand};
use crate::objects::ObjectSpec;
use crate::SimError;

/// Which channels of a recording hold what. Every name must be a channel of the recorded
/// dataset (targets, pose, tips and time are read as `truth` channels).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayColumns {
    /// Actuator positions (normalised), actuator 1 then 2.
    pub angles: [String; 2],
    /// Actuator loads (signed Present Current counts).
    pub torques: [String; 2],
    /// Action columns, copied to the replay as recorded (none or two).
    pub actions: Vec<String>,
    /// Commanded target positions (normalised).
    pub targets: [String; 2],
    /// Object pose x, y (m) and yaw (rad) in the recorder's frame.
    pub pose: [String; 3],
    /// Fingertip force readings, if simulated too.
    pub tips: Option<[String; 2]>,
    /// Time stamp (s) of each step.
    pub time: String,
}

impl ReplayColumns {
    /// The columns of the OpenHand recordings ([`proprio_data::openhand`]).
    pub fn openhand() -> Self {
        use proprio_data::openhand as oh;
        let s = |x: &str| x.to_string();
        ReplayColumns {
            angles: oh::ANGLES.map(s),
            torques: oh::TORQUES.map(s),
            actions: oh::ACTIONS.map(s).to_vec(),
            targets: oh::TARGETS.map(s),
            pose: oh::POSE.map(s),
            tips: Some(oh::TIPS.map(s)),
            time: s(oh::TIME),
        }
    }

    /// The channels a replayed dataset has, in this order: angles, torques, actions, then the
    /// truth channels (targets, time, pose, tips).
    pub fn channels(&self) -> Vec<Channel> {
        let mut c: Vec<Channel> = Vec::new();
        c.extend(self.angles.iter().map(|n| Channel::new(n, Role::Angle)));
        c.extend(self.torques.iter().map(|n| Channel::new(n, Role::Torque)));
        c.extend(self.actions.iter().map(|n| Channel::new(n, Role::Action)));
        c.extend(
            self.truth()
                .into_iter()
                .map(|n| Channel::new(n, Role::Truth)),
        );
        c
    }

    /// The names read as truth channels: targets, time, pose, tips.
    pub fn truth(&self) -> Vec<String> {
        let mut t: Vec<String> = self.targets.to_vec();
        t.push(self.time.clone());
        t.extend(self.pose.iter().cloned());
        if let Some(tips) = &self.tips {
            t.extend(tips.iter().cloned());
        }
        t
    }

    /// The channel indices of these columns in `ds` (the one place that looks them up, for the
    /// replay, the fidelity and the calibration); a missing one is an `err` naming it, `which`
    /// dataset it is missing from, and the channels there are.
    pub(crate) fn indices(
        &self,
        ds: &Dataset,
        which: &str,
        err: fn(String) -> SimError,
    ) -> Result<ChannelIndices, SimError> {
        let find = |name: &str, what: &str| {
            ds.channel_index(name).ok_or_else(|| {
                err(format!(
                    "the {which} has no channel `{name}` ({what}); it has: {}",
                    ds.channels
                        .iter()
                        .map(|c| c.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })
        };
        let two = |n: &[String; 2], what: &str| -> Result<[usize; 2], SimError> {
            Ok([find(&n[0], what)?, find(&n[1], what)?])
        };
        if !(self.actions.is_empty() || self.actions.len() == 2) {
            return Err(err(format!(
                "actions: expected none or two columns, got {}",
                self.actions.len()
            )));
        }
        Ok(ChannelIndices {
            angles: two(&self.angles, "actuator positions")?,
            torques: two(&self.torques, "actuator loads")?,
            actions: self
                .actions
                .iter()
                .map(|a| find(a, "actions"))
                .collect::<Result<_, _>>()?,
            targets: two(&self.targets, "target positions")?,
            pose: [
                find(&self.pose[0], "object pose x")?,
                find(&self.pose[1], "object pose y")?,
                find(&self.pose[2], "object pose yaw")?,
            ],
            tips: self
                .tips
                .as_ref()
                .map(|t| two(t, "tip forces"))
                .transpose()?,
            time: find(&self.time, "time stamps")?,
        })
    }
}

/// Channel indices of [`ReplayColumns`] in one dataset.
#[derive(Debug, Clone)]
pub(crate) struct ChannelIndices {
    pub(crate) angles: [usize; 2],
    pub(crate) torques: [usize; 2],
    pub(crate) actions: Vec<usize>,
    pub(crate) targets: [usize; 2],
    pub(crate) pose: [usize; 3],
    pub(crate) tips: Option<[usize; 2]>,
    pub(crate) time: usize,
}

/// How to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Recorded steps replayed per episode (at most this many actions; shorter recordings keep
    /// their own length).
    pub steps: usize,
    pub seed: u64,
    /// Measurement noise on the simulated readings.
    pub noise: bool,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            steps: 100,
            seed: 0,
            noise: true,
        }
    }
}

/// What one recorded episode gives the replay.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedEpisode {
    pub object: String,
    /// Object pose at the first state, recorder's frame.
    pub start_pose: [f64; 3],
    /// |load| at the first state, Present Current counts.
    pub first_load: [f64; 2],
    /// Actuator positions at the first state (normalised).
    pub first_position: [f64; 2],
    /// Target positions per state (normalised).
    pub targets: Vec<[f64; 2]>,
    /// Time stamps per state (s).
    pub times: Vec<f64>,
}

/// One simulated state of a replay, in the recording's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayState {
    /// Actuator positions (normalised, shifted to the recording's zero).
    pub position: [f64; 2],
    /// |Present Current| counts.
    pub load: [f64; 2],
    /// Object pose in the recorder's frame.
    pub pose: [f64; 3],
    /// Pad contact force, recording units.
    pub tip_force: [f64; 2],
}

/// A replayed episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Replayed {
    pub states: Vec<ReplayState>,
    pub end_reason: EndReason,
    /// Grasps that failed at the recorded start pose (each retried a little off it).
    pub failed_grasps: usize,
}

/// Replays one recorded episode on a fresh hand.
pub fn replay_episode(
    cfg: &SimConfig,
    shape: &SharedShape,
    rec: &RecordedEpisode,
    noise: bool,
    seed: u64,
) -> Replayed {
    let regs = Registers::from_config(&cfg.actuator);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut noise_rng = ChaCha8Rng::seed_from_u64(rng.random());
    let start = cfg.replay.camera_to_palm(&rec.object, rec.start_pose);
    let threshold = rec
        .first_load
        .map(|counts| counts * regs.current_per_count * regs.torque_constant);
    let attempts = cfg.grasp.max_attempts.max(1);
    let mut grasped = None;
    for attempt in 0..attempts {
        let mut hand = Hand::new(cfg);
        // the recorded pose first, then a little off it (the marker's own noise)
        let jitter = if attempt == 0 { 0.0 } else { 0.002 };
        let pose = [
            start[0] + jitter * rng.random_range(-1.0..=1.0),
            start[1] + jitter * rng.random_range(-1.0..=1.0),
            start[2],
        ];
        hand.insert_object(shape.clone(), pose);
        if grasp_to(&mut hand, threshold) {
            grasped = Some((hand, attempt));
            break;
        }
    }
    let Some((mut hand, failed_grasps)) = grasped else {
        return Replayed {
            states: Vec::new(),
            end_reason: EndReason::NoGrasp,
            failed_grasps: attempts,
        };
    };
    // The settled grasp relaxes below the close's threshold as the object shifts into the
    // fingers; the real first state holds the load the close left. Servo the goals to it.
    match_load(&mut hand, threshold);
    if !(hand.object_touches(0) && hand.object_touches(1)) || dropped_below(&hand) {
        return Replayed {
            states: Vec::new(),
            end_reason: EndReason::NoGrasp,
            failed_grasps: failed_grasps + 1,
        };
    }
    // the recording's zero: the simulated position at the first state is the recorded one
    let offset: [f64; 2] = std::array::from_fn(|i| {
        rec.first_position[i] - regs.rad_to_normalized(hand.actuators[i].theta)
    });
    let n = rec.targets.len().min(rec.times.len());
    let mut states = Vec::with_capacity(n);
    let mut no_contact = 0.0;
    // PROPRIO_SIM_DEBUG=1: trace every replayed step on stderr
    let trace = std::env::var_os("PROPRIO_SIM_DEBUG").is_some();
    for t in 0..n {
        let (pos, cur) = sensor_counts(&hand, &regs, noise.then_some(&mut noise_rng));
        let pose = hand
            .object_pose()
            .map(|p| cfg.replay.palm_to_camera(&rec.object, p))
            .unwrap_or([f64::NAN; 3]);
        states.push(ReplayState {
            position: std::array::from_fn(|i| {
                regs.rad_to_normalized(regs.counts_to_rad(pos[i])) + offset[i]
            }),
            load: cur.map(|c| (c as f64).abs()),
            pose,
            tip_force: std::array::from_fn(|i| {
                hand.contact_force(i) * cfg.replay.tip_force_per_newton
            }),
        });
        if t + 1 == n {
            break;
        }
        let interval = (rec.times[t + 1] - rec.times[t])
            .clamp(cfg.replay.min_interval, cfg.replay.max_interval);
        if t > 0 {
            if hand.object_touches(0) || hand.object_touches(1) {
                no_contact = 0.0;
            } else {
                no_contact += interval;
            }
            if no_contact >= cfg.episode.drop_no_contact_time - 1e-9 || dropped_below(&hand) {
                return Replayed {
                    states,
                    end_reason: EndReason::Dropped,
                    failed_grasps,
                };
            }
        }
        if t >= cfg.replay.grasp_goal_states {
            for i in 0..2 {
                hand.actuators[i].goal = regs.normalized_to_rad(rec.targets[t][i] - offset[i]);
            }
        }
        if trace {
            let (a, b) = (&hand.actuators[0], &hand.actuators[1]);
            eprintln!(
                "t={t} goal=[{:.4},{:.4}] theta=[{:.4},{:.4}] tau=[{:.3},{:.3}] T=[{:.1},{:.1}] Ts=[{:.1},{:.1}] q1=[{:.3},{:.3}] q2=[{:.3},{:.3}] pose={:?}",
                a.goal, b.goal, a.theta, b.theta, a.torque, b.torque, hand.tension[0], hand.tension[1], hand.spool_tension[0], hand.spool_tension[1],
                hand.finger_state(0).q[0], hand.finger_state(0).q[1], hand.finger_state(1).q[0], hand.finger_state(1).q[1],
                hand.object_pose()
            );
        }
        hand.run(((interval / cfg.sim.dt).round() as usize).max(1));
    }
    Replayed {
        states,
        end_reason: EndReason::PlanEnded,
        failed_grasps,
    }
}

/// Moves each actuator's goal (an integral loop at 50 Hz, at most 2 s) until its load is
/// `target` (N·m) within two current counts.
fn match_load(hand: &mut Hand, target: [f64; 2]) {
    let regs = Registers::from_config(&hand.cfg.actuator);
    let tolerance = 2.0 * regs.current_per_count * regs.torque_constant;
    // goal change per N·m of missing load: half the servo's own lag per N·m
    let gain: [f64; 2] =
        std::array::from_fn(|i| 0.5 / (hand.cfg.actuator.stall_torque * hand.actuators[i].kp()));
    let tick = ((0.02 / hand.cfg.sim.dt).round() as usize).max(1);
    for _ in 0..100 {
        let mut done = true;
        for i in 0..2 {
            let err = target[i] - hand.actuators[i].torque;
            if err.abs() > tolerance {
                done = false;
                hand.actuators[i].goal += gain[i] * err;
            }
        }
        if done {
            break;
        }
        hand.run(tick);
    }
}

/// Counts of a replay run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReplaySummary {
    pub episodes: usize,
    /// Replays that dropped the object before their recording ended.
    pub drops: usize,
    /// Episodes left out because no grasp held (listed by id).
    pub no_grasp: Vec<String>,
}

/// The recorded episodes of `ds` as the replay needs them, with each episode's index.
pub fn recorded_episodes(
    ds: &Dataset,
    cols: &ReplayColumns,
    steps: usize,
) -> Result<Vec<RecordedEpisode>, SimError> {
    recorded_with(ds, &cols.indices(ds, "recording", SimError::Replay)?, steps)
}

fn recorded_with(
    ds: &Dataset,
    r: &ChannelIndices,
    steps: usize,
) -> Result<Vec<RecordedEpisode>, SimError> {
    ds.episodes
        .iter()
        .map(|e| {
            if e.is_empty() {
                return Err(SimError::Replay(format!(
                    "episode `{}` has no states",
                    e.id
                )));
            }
            let n = e.len().min(steps + 1);
            let s0 = e.state(0);
            let times: Vec<f64> = (0..n).map(|t| e.state(t)[r.time]).collect();
            for t in 0..n {
                let bad =
                    |what: &str| SimError::Replay(format!("episode `{}`, step {t}: {what}", e.id));
                let st = e.state(t);
                if r.targets.iter().any(|&c| !st[c].is_finite()) {
                    return Err(bad("the target position is missing or not a number"));
                }
                if !times[t].is_finite() {
                    return Err(bad("the time stamp is missing or not a number"));
                }
                if t > 0 && times[t] <= times[t - 1] {
                    return Err(bad(&format!(
                        "time stamps must increase ({} s after {} s)",
                        times[t],
                        times[t - 1]
                    )));
                }
            }
            let start_pose = r.pose.map(|c| s0[c]);
            if start_pose.iter().any(|v| !v.is_finite()) {
                return Err(SimError::Replay(format!(
                    "episode `{}`: the first object pose is missing ({:?})",
                    e.id, start_pose
                )));
            }
            Ok(RecordedEpisode {
                object: e.label.clone(),
                start_pose,
                first_load: r.torques.map(|c| s0[c].abs()),
                first_position: r.angles.map(|c| s0[c]),
                targets: (0..n).map(|t| r.targets.map(|c| e.state(t)[c])).collect(),
                times,
            })
        })
        .collect()
}

/// The shapes of the objects `ds` records, by label; an unknown label is an error that lists
/// the known ones.
pub fn shapes_for(
    ds: &Dataset,
    objects: &[ObjectSpec],
) -> Result<BTreeMap<String, SharedShape>, SimError> {
    let mut shapes = BTreeMap::new();
    for e in &ds.episodes {
        if shapes.contains_key(&e.label) {
            continue;
        }
        let Some(spec) = objects.iter().find(|o| o.name == e.label) else {
            return Err(SimError::Object(format!(
                "episode `{}` holds `{}`, which the simulator does not know; known objects: {}",
                e.id,
                e.label,
                objects
                    .iter()
                    .map(|o| o.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        };
        shapes.insert(e.label.clone(), object_shape(spec));
    }
    Ok(shapes)
}

/// Replays every episode of the recording `ds` (in parallel; episode `i` seeded from
/// `seed` and `i`, so the result does not depend on the thread count) and writes the result in
/// the recording's channels and units: same episode ids, labels, classes and metadata, plus
/// `end_reason` (`steps` or `drop`) and `source = proprio-sim replay`. `progress` is called
/// once per finished episode.
pub fn replay(
    cfg: &SimConfig,
    ds: &Dataset,
    cols: &ReplayColumns,
    objects: &[ObjectSpec],
    opts: &ReplayOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<(Dataset, ReplaySummary), SimError> {
    cfg.validate()?;
    if ds.is_empty() {
        return Err(SimError::Replay("the recording holds no episodes".into()));
    }
    let r = cols.indices(ds, "recording", SimError::Replay)?;
    let shapes = shapes_for(ds, objects)?;
    let recorded = recorded_with(ds, &r, opts.steps)?;
    // each actuator's load sign as recorded (the OpenHand node reports actuator 1 negative)
    let sign: [f64; 2] = std::array::from_fn(|i| {
        let sum: f64 = ds.episodes.iter().map(|e| e.state(0)[r.torques[i]]).sum();
        if sum < 0.0 {
            -1.0
        } else {
            1.0
        }
    });
    let replayed: Vec<Replayed> = recorded
        .par_iter()
        .enumerate()
        .map(|(i, rec)| {
            let out = replay_episode(
                cfg,
                &shapes[&rec.object],
                rec,
                opts.noise,
                mix(opts.seed).wrapping_add(i as u64),
            );
            progress();
            out
        })
        .collect();
    let channels = cols.channels();
    let mut summary = ReplaySummary::default();
    let mut episodes = Vec::new();
    for ((e, rec), out) in ds.episodes.iter().zip(&recorded).zip(replayed) {
        if out.end_reason == EndReason::NoGrasp {
            summary.no_grasp.push(e.id.clone());
            continue;
        }
        if out.end_reason == EndReason::Dropped {
            summary.drops += 1;
        }
        let mut values = Vec::with_capacity(out.states.len() * channels.len());
        for (t, s) in out.states.iter().enumerate() {
            values.extend_from_slice(&s.position);
            values.extend((0..2).map(|i| sign[i] * s.load[i]));
            // the action applied after this state; the last replayed state carries none
            let last = t + 1 == out.states.len();
            values.extend(
                r.actions
                    .iter()
                    .map(|&c| if last { 0.0 } else { e.state(t)[c] }),
            );
            values.extend_from_slice(&rec.targets[t]);
            values.push(rec.times[t]);
            values.extend_from_slice(&s.pose);
            if r.tips.is_some() {
                values.extend_from_slice(&s.tip_force);
            }
        }
        let mut ep = Episode::new(e.id.clone(), e.label.clone(), channels.len(), values);
        ep.meta = e.meta.clone();
        ep.meta
            .insert("end_reason".into(), out.end_reason.as_str().into());
        ep.meta
            .insert("failed_grasps".into(), out.failed_grasps.to_string());
        ep.meta.insert("source".into(), "proprio-sim replay".into());
        episodes.push(ep);
    }
    summary.episodes = episodes.len();
    let ds = Dataset::with_classes(channels, ds.classes.clone(), episodes)?;
    Ok((ds, summary))
}
