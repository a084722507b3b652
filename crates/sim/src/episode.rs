//! One episode: random start pose between the open fingers, close both actuators until the load
//! threshold holds the object (a failed grasp is retried and counted), record the first state,
//! then run the action plan at the control rate until it ends or the object drops.

#![allow(clippy::needless_range_loop)] // two actuators, indexed in parallel arrays

use proprio_data::grasp::{CloseToLoad, GraspPhase};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::SharedShape;

use crate::actuator::Registers;
use crate::config::SimConfig;
use crate::hand::Hand;
use crate::objects::ObjectSpec;
use crate::plan::ActionPlan;

/// Why an episode ended: proprio-data's [`EndReason`], each episode's `end_reason`. A simulated
/// episode ends by [`PlanEnded`](EndReason::PlanEnded) (`steps`), [`Dropped`](EndReason::Dropped)
/// (`drop`) or [`NoGrasp`](EndReason::NoGrasp) (`no_grasp`), never by the hand's other reasons.
pub use proprio_data::EndReason;

/// Per-recording-session calibration errors of the two sensors (applied to the readings only).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Session {
    pub angle_offset: [f64; 2],
    pub torque_offset: [f64; 2],
    pub torque_gain: [f64; 2],
}

impl Session {
    /// The identity calibration (no offsets, unit gains).
    pub fn ideal() -> Session {
        Session {
            angle_offset: [0.0; 2],
            torque_offset: [0.0; 2],
            torque_gain: [1.0; 2],
        }
    }

    /// Session `index`'s errors, drawn from `seed` (same seed and index → same session).
    pub fn draw(cfg: &SimConfig, seed: u64, index: usize) -> Session {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e55_1011_0000_0000 ^ index as u64);
        let s = &cfg.sensor;
        let mut n = || normal(&mut rng);
        Session {
            angle_offset: [s.session_angle_offset * n(), s.session_angle_offset * n()],
            torque_offset: [s.session_torque_offset * n(), s.session_torque_offset * n()],
            torque_gain: [
                1.0 + s.session_torque_gain * n(),
                1.0 + s.session_torque_gain * n(),
            ],
        }
    }
}

pub(crate) fn normal(rng: &mut impl Rng) -> f64 {
    // Box–Muller
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// What to simulate in one episode.
#[derive(Debug, Clone)]
pub struct EpisodeOptions {
    /// The plan (its length is the number of steps).
    pub plan: ActionPlan,
    pub session: Session,
    /// Measurement noise on (the default) or off (exact quantised readings).
    pub noise: bool,
}

/// Number of values per recorded state.
pub const N_CHANNELS: usize = 15;

/// A simulated episode.
#[derive(Debug, Clone, PartialEq)]
pub struct SimEpisode {
    /// Row-major states, [`N_CHANNELS`] per state, in the order of [`crate::channels`].
    pub values: Vec<f64>,
    pub end_reason: EndReason,
    /// Grasp attempts that failed before the one used.
    pub failed_grasps: usize,
    /// Object pose at the first recorded state.
    pub start_pose: [f64; 3],
}

impl SimEpisode {
    pub fn len(&self) -> usize {
        self.values.len() / N_CHANNELS
    }
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
    pub fn state(&self, t: usize) -> &[f64] {
        &self.values[t * N_CHANNELS..(t + 1) * N_CHANNELS]
    }
}

/// Closes both actuators on the held object until each feels the load threshold, lets the object
/// go, and settles. Returns whether both fingers hold it.
pub fn grasp(hand: &mut Hand) -> bool {
    let regs = Registers::from_config(&hand.cfg.actuator);
    let cfg = &hand.cfg;
    let threshold = cfg
        .grasp
        .procedure(cfg.sim.dt, regs.torque_constant)
        .load_threshold;
    grasp_to(hand, [threshold; 2])
}

/// [`grasp`] with a load threshold (actuator torque, N·m) per actuator: a replayed episode
/// closes each actuator to the load the real one recorded at its first state.
///
/// The close, the re-tightening and the first `settle_time` are the one grasp procedure of
/// [`proprio_data::grasp`] (the real hand's session drives it too), here one tick of physics per
/// call; the object is let go once every finger holds it.
pub fn grasp_to(hand: &mut Hand, threshold: [f64; 2]) -> bool {
    let cfg = hand.cfg.clone();
    let regs = Registers::from_config(&cfg.actuator);
    let tick = cfg.grasp.tick_steps(cfg.sim.dt);
    let procedure = cfg.grasp.procedure(cfg.sim.dt, regs.torque_constant);
    let goals = [hand.actuators[0].goal, hand.actuators[1].goal];
    let Ok(mut close) = CloseToLoad::new(procedure, &goals, &threshold) else {
        return false;
    };
    let debug = std::env::var_os("PROPRIO_SIM_DEBUG").is_some();
    let mut released = false;
    loop {
        let loads = [hand.actuators[0].torque, hand.actuators[1].torque];
        let touching = [hand.object_touches(0), hand.object_touches(1)];
        let phase = close.tick(&loads, &touching);
        if !released && close.holds() {
            if debug {
                eprintln!(
                    "closed theta=[{:.3},{:.3}] tau=[{:.3},{:.3}] pose={:?}",
                    hand.actuators[0].theta,
                    hand.actuators[1].theta,
                    loads[0],
                    loads[1],
                    hand.object_pose()
                );
            }
            // the object now rests in the fingers alone
            hand.release_object();
            released = true;
        }
        match phase {
            GraspPhase::TimedOut => {
                if debug {
                    eprintln!(
                        "no grasp: held={:?} tau=[{:.3},{:.3}] touch={touching:?}",
                        close.held(),
                        loads[0],
                        loads[1]
                    );
                }
                return false;
            }
            GraspPhase::Done => break,
            GraspPhase::Closing | GraspPhase::Retightening | GraspPhase::Settling => {
                for (a, &g) in hand.actuators.iter_mut().zip(close.goals()) {
                    a.goal = g;
                }
                hand.run(tick);
            }
        }
    }
    if debug {
        eprintln!(
            "grasped: goals [{:.3},{:.3}] tau=[{:.3},{:.3}]",
            hand.actuators[0].goal,
            hand.actuators[1].goal,
            hand.actuators[0].torque,
            hand.actuators[1].torque
        );
    }
    // The settle goes on until the object is still (the real set-up confirms the grasp with a
    // camera before recording), at most `settle_max`.
    let window = ((cfg.grasp.still_window / cfg.sim.dt).round() as usize).max(1);
    let mut settled = cfg.grasp.settle_time;
    let mut still = false;
    while !still {
        let Some(p0) = hand.object_pose() else {
            return false;
        };
        hand.run(window);
        settled += window as f64 * cfg.sim.dt;
        let p1 = hand.object_pose().unwrap_or([f64::NAN; 3]);
        still = object_moved(p0, p1, &cfg) <= cfg.grasp.still_distance;
        if !still && settled >= cfg.grasp.settle_max - 1e-9 {
            break;
        }
    }
    if debug {
        eprintln!(
            "settled after {settled:.2} s still={still} touch=[{},{}] pose={:?} tip={:.3}",
            hand.object_touches(0),
            hand.object_touches(1),
            hand.object_pose(),
            hand.lowest_tip()
        );
    }
    still && hand.object_touches(0) && hand.object_touches(1) && !dropped_below(hand)
}

/// How far the object moved between two poses: the larger of its translation and the arc its
/// rotation sweeps at `grasp.still_radius`.
fn object_moved(p0: [f64; 3], p1: [f64; 3], cfg: &SimConfig) -> f64 {
    let d = (p1[0] - p0[0]).hypot(p1[1] - p0[1]);
    let a = (p1[2] - p0[2]).abs() * cfg.grasp.still_radius;
    if d.is_nan() || a.is_nan() {
        f64::INFINITY
    } else {
        d.max(a)
    }
}

pub(crate) fn dropped_below(hand: &Hand) -> bool {
    match hand.object_pose() {
        Some(p) => p[1] < hand.lowest_tip() - hand.cfg.episode.drop_below_tips,
        None => true,
    }
}

/// Builds a hand holding `shape` in a fresh grasp: random start poses until a grasp holds.
/// Returns the hand and the number of failed attempts, or `None` after `max_attempts`.
pub fn grasped_hand(
    cfg: &SimConfig,
    shape: &SharedShape,
    rng: &mut impl Rng,
) -> (Option<Hand>, usize) {
    let g = &cfg.grasp;
    for attempt in 0..g.max_attempts.max(1) {
        let mut hand = Hand::new(cfg);
        let pose = [
            rng.random_range(-g.start_x..=g.start_x),
            g.start_y + rng.random_range(-g.start_y_jitter..=g.start_y_jitter),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        ];
        hand.insert_object(shape.clone(), pose);
        if grasp(&mut hand) {
            return (Some(hand), attempt);
        }
    }
    (None, g.max_attempts.max(1))
}

/// What the two servos report: Present Position and Present Current counts, after the
/// encoder jitter and current noise of `[sensor]` when `noise` is given.
pub(crate) fn sensor_counts(
    hand: &Hand,
    regs: &Registers,
    mut noise: Option<&mut ChaCha8Rng>,
) -> ([i64; 2], [i64; 2]) {
    let s = &hand.cfg.sensor;
    let mut pos = [0; 2];
    let mut cur = [0; 2];
    for i in 0..2 {
        let a = &hand.actuators[i];
        let (pn, cn) = match noise.as_deref_mut() {
            Some(rng) => (
                s.position_noise_counts * normal(rng),
                s.current_noise_counts * normal(rng),
            ),
            None => (0.0, 0.0),
        };
        pos[i] = (regs.rad_to_counts(a.theta) as f64 + pn).round() as i64;
        let current = a.torque / regs.torque_constant / regs.current_per_count;
        cur[i] = (current + cn).round() as i64;
    }
    (pos, cur)
}

/// Records one state: sensor readings (quantised, noisy, with session errors), the action about
/// to be applied, and the ground truth.
fn record(
    hand: &Hand,
    regs: &Registers,
    opts: &EpisodeOptions,
    action: [f64; 2],
    noise: &mut ChaCha8Rng,
    out: &mut Vec<f64>,
) {
    let (pos_counts, cur_counts) = sensor_counts(hand, regs, opts.noise.then_some(noise));
    let mut angle = [0.0; 2];
    let mut torque = [0.0; 2];
    for i in 0..2 {
        angle[i] = regs.counts_to_rad(pos_counts[i]) + opts.session.angle_offset[i];
        torque[i] = regs.current_counts_to_torque(cur_counts[i]) * opts.session.torque_gain[i]
            + opts.session.torque_offset[i];
    }
    let pose = hand.object_pose().unwrap_or([f64::NAN; 3]);
    let f1 = hand.finger_state(0);
    let f2 = hand.finger_state(1);
    out.extend_from_slice(&[
        angle[0],
        angle[1],
        torque[0],
        torque[1],
        action[0],
        action[1],
        pose[0],
        pose[1],
        pose[2],
        f1.q[0],
        f1.q[1],
        f2.q[0],
        f2.q[1],
        hand.tension[0],
        hand.tension[1],
    ]);
}

/// Runs the plan on a grasped hand and records the episode: `plan.len() + 1` states when the
/// plan completes (state `t` with the action applied after it; the last with zero action), fewer
/// when the object drops (the last recorded state is the one where the drop was detected).
pub fn run_on_hand(
    hand: &mut Hand,
    opts: &EpisodeOptions,
    noise_seed: u64,
) -> (Vec<f64>, EndReason) {
    let cfg = hand.cfg.clone();
    let regs = Registers::from_config(&cfg.actuator);
    let mut noise = ChaCha8Rng::seed_from_u64(noise_seed);
    let sub = cfg.substeps();
    let ctrl_dt = sub as f64 * cfg.sim.dt;
    let mut values = Vec::with_capacity((opts.plan.actions.len() + 1) * N_CHANNELS);
    let mut no_contact = 0.0;
    let n = opts.plan.actions.len();
    for t in 0..=n {
        let action = if t < n {
            opts.plan.actions[t]
        } else {
            [0.0; 2]
        };
        record(hand, &regs, opts, action, &mut noise, &mut values);
        if t > 0 {
            if hand.object_touches(0) || hand.object_touches(1) {
                no_contact = 0.0;
            } else {
                no_contact += ctrl_dt;
            }
            if no_contact >= cfg.episode.drop_no_contact_time - 1e-9 || dropped_below(hand) {
                // the drop state carries no action
                let last = values.len() - N_CHANNELS;
                values[last + 4] = 0.0;
                values[last + 5] = 0.0;
                return (values, EndReason::Dropped);
            }
        }
        if t == n {
            break;
        }
        for i in 0..2 {
            hand.actuators[i].goal += action[i];
        }
        hand.run(sub);
    }
    (values, EndReason::PlanEnded)
}

/// One complete episode from `seed`: grasp (retrying failures) and plan.
pub fn run_episode(
    cfg: &SimConfig,
    shape: &SharedShape,
    opts: &EpisodeOptions,
    seed: u64,
) -> SimEpisode {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (hand, failed) = grasped_hand(cfg, shape, &mut rng);
    let Some(mut hand) = hand else {
        return SimEpisode {
            values: Vec::new(),
            end_reason: EndReason::NoGrasp,
            failed_grasps: failed,
            start_pose: [f64::NAN; 3],
        };
    };
    let start_pose = hand.object_pose().unwrap();
    let (values, end_reason) = run_on_hand(&mut hand, opts, rng.random());
    SimEpisode {
        values,
        end_reason,
        failed_grasps: failed,
        start_pose,
    }
}

/// Convenience: the episode of an object spec (builds its shape).
pub fn run_object_episode(
    cfg: &SimConfig,
    spec: &ObjectSpec,
    opts: &EpisodeOptions,
    seed: u64,
) -> SimEpisode {
    run_episode(cfg, &crate::hand::object_shape(spec), opts, seed)
}
