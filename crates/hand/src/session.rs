//! What `live` and `record` share: closing the hand to a load threshold, running an action plan
//! at a fixed rate with safety checks and timing statistics, and opening the hand again. All of
//! it is generic over [`Hand`], so it runs the same on the real hand, on the
//! virtual hand of `proprio-virtual`, or on a test double. Action plans and where they come
//! from are [`proprio_data::plan`]'s.
//!
//! Safety, in every loop here: a stop flag (set by Ctrl-C) is polled at least every 10 ms; an
//! actuator whose torque is above [`Safety::load_limit`] is not pulled further (closing actions
//! are replaced by 0); any [`HandError`] ends the session, and [`ServoHand`](crate::ServoHand)
//! has switched the torque off before it returns one. [`release`] always ends with torque off.
//!
//! Time: every wait and every timestamp here comes from the hand's [`Clock`]
//! ([`Hand::clock`]): the wall clock by default, or a [`SimulatedClock`](crate::SimulatedClock)
//! under which a whole session runs in simulated time (each sleep returns at once with the
//! clock at its deadline), so that tests assert on what happened, not on how long it took.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use proprio_data::grasp::GraspPhase;
use proprio_data::{joint_channels, Channel, Role};

use crate::clock::{Clock, RealTime};
use crate::hand::{Hand, HandState};
use crate::HandError;

/// How a plan loop ended: proprio-data's [`EndReason`], each episode's `end_reason`.
pub use proprio_data::EndReason;

/// Why a session could not go on.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Hand(#[from] HandError),
    #[error("interrupted")]
    Interrupted,
    #[error("no grasp: within {timeout_s} s the loads reached {loads:.3?} N·m, short of the {threshold:.3} N·m threshold (is an object between the fingers?)")]
    NoGrasp {
        loads: Vec<f64>,
        threshold: f64,
        timeout_s: f64,
    },
    #[error("{0}")]
    Invalid(String),
    #[error("{0}")]
    Data(#[from] proprio_data::DataError),
}

/// How to close the hand on an object: the one grasp procedure, shared with the simulator.
pub use proprio_data::grasp::GraspProcedure;

/// Limits that keep the hand and the object safe.
#[derive(Debug, Clone, PartialEq)]
pub struct Safety {
    /// Above this torque (N·m) an actuator is not pulled further.
    pub load_limit: f64,
    /// How far (rad) a plan may take a goal from the grasp goal, either way.
    pub max_excursion: f64,
}

impl Safety {
    pub const DEFAULT: Safety = Safety {
        load_limit: 1.2,
        max_excursion: 0.6,
    };
}

impl Default for Safety {
    fn default() -> Self {
        Safety::DEFAULT
    }
}

/// A drop seen in the loads: every actuator below `load` N·m for `steps` consecutive steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropDetect {
    pub load: f64,
    pub steps: usize,
}

impl DropDetect {
    pub const DEFAULT: DropDetect = DropDetect {
        load: 0.05,
        steps: 5,
    };
}

impl Default for DropDetect {
    fn default() -> Self {
        DropDetect::DEFAULT
    }
}

/// The fixed-rate plan loop.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopConfig {
    /// Control period (paper: 10 Hz).
    pub period: Duration,
    pub safety: Safety,
    /// End the episode when the object drops (`None`: run the whole plan).
    pub drop: Option<DropDetect>,
}

impl LoopConfig {
    pub const DEFAULT: LoopConfig = LoopConfig {
        period: Duration::from_millis(100),
        safety: Safety::DEFAULT,
        drop: Some(DropDetect::DEFAULT),
    };
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig::DEFAULT
    }
}

/// The hand after a grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct Grasp {
    /// Angles before closing (where [`release`] returns).
    pub open: Vec<f64>,
    /// Goals holding the grasp.
    pub goals: Vec<f64>,
    /// Torques when the grasp settled (N·m).
    pub loads: Vec<f64>,
    /// Time spent closing, re-tightening and settling.
    pub duration: Duration,
}

/// Sleeps until `t` in real time, waking at least every 10 ms to check `stop`; spins the last
/// 1.5 ms for a precise wake-up. Returns false if stopped. ([`RealTime`]'s
/// [`Clock::sleep_until`]; the session's loops sleep on their hand's clock.)
pub fn sleep_until(t: Instant, stop: &AtomicBool) -> bool {
    RealTime.sleep_until(t, stop)
}

fn check(stop: &AtomicBool) -> Result<(), SessionError> {
    if stop.load(Ordering::SeqCst) {
        Err(SessionError::Interrupted)
    } else {
        Ok(())
    }
}

/// Torque on, then the grasp procedure of [`proprio_data::grasp`]: close every actuator (goal
/// ramp at `close_speed`) until its torque reaches the threshold (at most the safety's load
/// limit); re-tighten those the settling object unloaded; settle. One tick of the procedure per
/// `tick` of the hand's clock: command, sleep, read the loads. The torque stays on. On failure
/// the hand is left as it is: call [`release`].
pub fn close_to_load<H: Hand + ?Sized>(
    hand: &mut H,
    cfg: &GraspProcedure,
    safety: &Safety,
    stop: &AtomicBool,
) -> Result<Grasp, SessionError> {
    let clock = hand.clock();
    let t0 = clock.now();
    check(stop)?;
    let tick = Duration::from_secs_f64(cfg.tick);
    hand.enable()?;
    let s = hand.read_state()?;
    let open = s.angles.clone();
    let n = open.len();
    let threshold = cfg.load_threshold.min(safety.load_limit);
    let mut close = proprio_data::grasp::CloseToLoad::new(*cfg, &open, &vec![threshold; n])?;
    // a real hand cannot tell whether a finger touches the object: its load says so
    let touching = vec![true; n];
    let mut loads = s.torques;
    let mut next = clock.now();
    loop {
        let phase = close.tick(&loads, &touching);
        match phase {
            GraspPhase::TimedOut => {
                return Err(SessionError::NoGrasp {
                    loads,
                    threshold,
                    timeout_s: cfg.close_timeout,
                })
            }
            GraspPhase::Done => break,
            GraspPhase::Closing | GraspPhase::Retightening => hand.command_angles(close.goals())?,
            GraspPhase::Settling => {}
        }
        next += tick;
        if !clock.sleep_until(next, stop) {
            return Err(SessionError::Interrupted);
        }
        loads = hand.read_state()?.torques;
        if phase == GraspPhase::Settling && loads.iter().any(|&l| l > safety.load_limit) {
            return Err(SessionError::Invalid(format!(
                "load {loads:.3?} N·m above the limit {} N·m while settling",
                safety.load_limit
            )));
        }
    }
    Ok(Grasp {
        open,
        goals: close.goals().to_vec(),
        loads,
        duration: clock.now() - t0,
    })
}

/// Opens the hand: goals back to `open` (the angles before the grasp), waits until the
/// actuators get there (or `timeout` on the hand's clock), then switches the torque off. Not
/// interruptible: it is what an interruption does. With `open` empty, only switches the torque
/// off.
pub fn release<H: Hand + ?Sized>(
    hand: &mut H,
    open: &[f64],
    timeout: Duration,
) -> Result<(), HandError> {
    let moved = (|| -> Result<(), HandError> {
        if open.is_empty() {
            return Ok(());
        }
        hand.command_angles(open)?;
        let clock = hand.clock();
        let t0 = clock.now();
        while clock.now() - t0 < timeout {
            clock.sleep(Duration::from_millis(20));
            let s = hand.read_state()?;
            if s.angles.iter().zip(open).all(|(a, o)| (a - o).abs() < 0.05) {
                break;
            }
        }
        Ok(())
    })();
    let off = hand.stop();
    moved.and(off)
}

/// What a step callback tells the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop(EndReason),
}

/// Timing of a fixed-rate loop: each step's start (when its state was read) against its
/// deadline `t0 + k·period`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TimingReport {
    pub steps: usize,
    pub nominal_ms: f64,
    /// Mean and standard deviation of the intervals between step starts (ms).
    pub period_mean_ms: f64,
    pub period_std_ms: f64,
    /// The largest |interval − nominal| (ms).
    pub period_max_dev_ms: f64,
    /// Lateness of step starts after their deadlines: mean and max (ms).
    pub late_mean_ms: f64,
    pub late_max_ms: f64,
    /// Time from a step's start to its command sent (read, recognize, write): mean and max (ms).
    pub work_mean_ms: f64,
    pub work_max_ms: f64,
    /// Steps that started 10 % of a period or more after their deadline. A step a whole period
    /// late re-anchors the schedule (the loop does not burst to catch up).
    pub missed: usize,
}

impl std::fmt::Display for TimingReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} steps at {:.0} ms: period {:.2} ± {:.2} ms (max deviation {:.2} ms), start lateness mean {:.2} ms max {:.2} ms, work per step mean {:.2} ms max {:.2} ms, missed deadlines {}",
            self.steps,
            self.nominal_ms,
            self.period_mean_ms,
            self.period_std_ms,
            self.period_max_dev_ms,
            self.late_mean_ms,
            self.late_max_ms,
            self.work_mean_ms,
            self.work_max_ms,
            self.missed
        )
    }
}

#[derive(Debug, Default)]
struct Timer {
    starts: Vec<Instant>,
    late: Vec<f64>,
    work: Vec<f64>,
    missed: usize,
}

impl Timer {
    fn report(&self, period: Duration) -> TimingReport {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let nominal = ms(period);
        let intervals: Vec<f64> = self.starts.windows(2).map(|w| ms(w[1] - w[0])).collect();
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        let pm = mean(&intervals);
        let var = mean(
            &intervals
                .iter()
                .map(|x| (x - pm).powi(2))
                .collect::<Vec<_>>(),
        );
        TimingReport {
            steps: self.starts.len(),
            nominal_ms: nominal,
            period_mean_ms: pm,
            period_std_ms: var.sqrt(),
            period_max_dev_ms: intervals
                .iter()
                .map(|x| (x - nominal).abs())
                .fold(0.0, f64::max),
            late_mean_ms: mean(&self.late),
            late_max_ms: max(&self.late),
            work_mean_ms: mean(&self.work),
            work_max_ms: max(&self.work),
            missed: self.missed,
        }
    }
}

/// The channels of a session's states: `{joint}.angle`, `{joint}.torque`, `{joint}.action`
/// (the goal change applied after the state, rad).
pub fn session_channels(joints: &[String]) -> Vec<Channel> {
    let mut c = joint_channels(joints);
    c.extend(
        joints
            .iter()
            .map(|j| Channel::new(format!("{j}.action"), Role::Action)),
    );
    c
}

/// Which value of a session state (in [`session_channels`] order) feeds each of a model's
/// channels: by name when the model knows them all, else by role and order (the k-th angle
/// channel of the model reads the k-th joint's angle), so that a model trained on simulated
/// data (`angle_1`, `torque_1`, ...) or on another recording's names runs on this hand.
pub fn map_channels(model: &[Channel], session: &[Channel]) -> Result<Vec<usize>, SessionError> {
    if let Some(by_name) = model
        .iter()
        .map(|m| {
            session
                .iter()
                .position(|s| s.name == m.name && s.role == m.role)
        })
        .collect::<Option<Vec<_>>>()
    {
        return Ok(by_name);
    }
    let mut used = std::collections::BTreeMap::<Role, usize>::new();
    model
        .iter()
        .map(|m| {
            let k = used.entry(m.role).or_insert(0);
            let found = session
                .iter()
                .enumerate()
                .filter(|(_, s)| s.role == m.role)
                .nth(*k)
                .map(|(i, _)| i);
            *k += 1;
            found.ok_or_else(|| {
                SessionError::Invalid(format!(
                    "the model reads channel `{}` ({}), which this hand cannot give: it has {}",
                    m.name,
                    m.role,
                    session
                        .iter()
                        .map(|s| format!("{} ({})", s.name, s.role))
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })
        })
        .collect()
}

/// What a plan loop recorded.
#[derive(Debug)]
pub struct PlanRun {
    /// States in [`session_channels`] order, row-major.
    pub rows: Vec<f64>,
    pub n_channels: usize,
    pub end: EndReason,
    pub error: Option<SessionError>,
    pub timing: TimingReport,
    /// Closing actions withheld because the load was above the limit.
    pub clipped: usize,
}

impl PlanRun {
    pub fn len(&self) -> usize {
        self.rows.len() / self.n_channels.max(1)
    }
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
}

/// Runs `plan` on a grasped hand at `cfg.period` of the hand's clock: at each step, reads the
/// state, decides the action (the plan's, with closing withheld above the load limit and goals
/// kept within the excursion limit), records the state with that action, calls `on_step`
/// (which may stop the loop), and commands the new goals. A plan of n actions gives n + 1
/// states; the last state and the one where a drop stopped the loop carry action 0; where
/// `on_step` stopped it, the state keeps the action `on_step` saw (never commanded). The saved
/// rows are always exactly the rows `on_step` was given. Faults end the loop with the states so
/// far; the hand is not released here.
pub fn run_plan<H: Hand + ?Sized>(
    hand: &mut H,
    grasp: &Grasp,
    plan: &[[f64; 2]],
    cfg: &LoopConfig,
    stop: &AtomicBool,
    on_step: &mut dyn FnMut(usize, &HandState, &[f64]) -> Flow,
) -> PlanRun {
    let n_joints = grasp.goals.len();
    let n_channels = 3 * n_joints;
    let mut out = PlanRun {
        rows: Vec::with_capacity((plan.len() + 1) * n_channels),
        n_channels,
        end: EndReason::PlanEnded,
        error: None,
        timing: TimingReport::default(),
        clipped: 0,
    };
    if n_joints != 2 {
        out.end = EndReason::Fault;
        out.error = Some(SessionError::Invalid(format!(
            "action plans move two actuators; this hand has {n_joints}"
        )));
        return out;
    }
    let mut goals = grasp.goals.clone();
    let mut timer = Timer::default();
    let mut low_steps = 0;
    let period = cfg.period;
    let clock = hand.clock();
    let mut deadline = clock.now();
    for t in 0..=plan.len() {
        if !clock.sleep_until(deadline, stop) {
            out.end = EndReason::Interrupted;
            break;
        }
        let start = clock.now();
        let late = start.saturating_duration_since(deadline);
        timer.starts.push(start);
        timer.late.push(late.as_secs_f64() * 1e3);
        if late >= period / 10 {
            timer.missed += 1;
        }
        if late >= period {
            deadline = start; // re-anchor: never burst to catch up
        }
        let state = match hand.read_state() {
            Ok(s) => s,
            Err(e) => {
                out.end = EndReason::Fault;
                out.error = Some(e.into());
                timer.starts.pop();
                timer.late.pop();
                break;
            }
        };
        let mut action = if t < plan.len() {
            plan[t].to_vec()
        } else {
            vec![0.0; 2]
        };
        for j in 0..2 {
            if action[j] > 0.0 && state.torques[j] > cfg.safety.load_limit {
                action[j] = 0.0;
                out.clipped += 1;
            }
            let next = goals[j] + action[j];
            if (next - grasp.goals[j]).abs() > cfg.safety.max_excursion {
                action[j] = 0.0;
            }
        }
        if let Some(d) = cfg.drop {
            if state.torques.iter().all(|&l| l.abs() < d.load) {
                low_steps += 1;
            } else {
                low_steps = 0;
            }
        }
        // Stops the loop decides from the state alone are known before `on_step`, so the row
        // it sees (and a recognizer reads) already carries no action, as the saved row does.
        let dropped = cfg.drop.is_some_and(|d| low_steps >= d.steps);
        if dropped {
            action.iter_mut().for_each(|a| *a = 0.0);
        }
        out.rows.extend_from_slice(&state.angles);
        out.rows.extend_from_slice(&state.torques);
        out.rows.extend_from_slice(&action);
        let row_start = out.rows.len() - n_channels;
        let flow = on_step(t, &state, &out.rows[row_start..]);
        let stop_as = match flow {
            // A stop of `on_step` (certain, a fault of the recognizer) keeps the row as
            // `on_step` saw it: its action was decided but never commanded, and the saved
            // episode is exactly what the recognizer read.
            Flow::Stop(r) => Some(r),
            Flow::Continue if dropped => Some(EndReason::Dropped),
            Flow::Continue if t == plan.len() => Some(EndReason::PlanEnded),
            Flow::Continue => None,
        };
        if let Some(r) = stop_as {
            timer.work.push((clock.now() - start).as_secs_f64() * 1e3);
            out.end = r;
            break;
        }
        for j in 0..2 {
            goals[j] += action[j];
        }
        if let Err(e) = hand.command_angles(&goals) {
            out.end = EndReason::Fault;
            out.error = Some(e.into());
            break;
        }
        timer.work.push((clock.now() - start).as_secs_f64() * 1e3);
        deadline += period;
    }
    out.timing = timer.report(period);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_map_by_name_or_by_role() {
        let joints = vec!["motor1".to_string(), "motor2".to_string()];
        let s = session_channels(&joints);
        assert_eq!(s.len(), 6);
        let sim = vec![
            Channel::new("angle_1", Role::Angle),
            Channel::new("angle_2", Role::Angle),
            Channel::new("torque_1", Role::Torque),
            Channel::new("torque_2", Role::Torque),
            Channel::new("action_2", Role::Action),
        ];
        assert_eq!(map_channels(&sim, &s).unwrap(), vec![0, 1, 2, 3, 4]);
        let named = vec![
            Channel::new("motor2.torque", Role::Torque),
            Channel::new("motor1.angle", Role::Angle),
        ];
        assert_eq!(map_channels(&named, &s).unwrap(), vec![3, 0]);
        let signal = vec![Channel::new("x", Role::Signal)];
        let e = map_channels(&signal, &s).unwrap_err().to_string();
        assert!(e.contains("`x`") && e.contains("motor1.angle"), "{e}");
    }

    /// A hand that reports scripted torques and accepts every command, in simulated time.
    struct Scripted {
        joints: Vec<String>,
        torques: Vec<[f64; 2]>,
        t: usize,
        /// Every command received.
        commands: Vec<Vec<f64>>,
        clock: std::sync::Arc<crate::SimulatedClock>,
    }

    fn scripted(torques: Vec<[f64; 2]>) -> Scripted {
        Scripted {
            joints: vec!["a".into(), "b".into()],
            torques,
            t: 0,
            commands: Vec::new(),
            clock: Default::default(),
        }
    }

    impl Hand for Scripted {
        fn joint_names(&self) -> &[String] {
            &self.joints
        }
        fn read_state(&mut self) -> Result<HandState, HandError> {
            let k = self.t.min(self.torques.len() - 1);
            self.t += 1;
            Ok(HandState {
                angles: vec![0.1 * k as f64, -0.1 * k as f64],
                torques: self.torques[k].to_vec(),
                raw_positions: vec![0, 0],
                raw_currents: vec![0, 0],
            })
        }
        fn command_angles(&mut self, angles: &[f64]) -> Result<(), HandError> {
            self.commands.push(angles.to_vec());
            Ok(())
        }
        fn enable(&mut self) -> Result<(), HandError> {
            Ok(())
        }
        fn stop(&mut self) -> Result<(), HandError> {
            Ok(())
        }
        fn clock(&self) -> std::sync::Arc<dyn Clock> {
            self.clock.clone()
        }
    }

    /// On a simulated clock the loops take their time from it: the plan loop meets every
    /// deadline exactly, the grasp's duration and the release's timeout are simulated time, and
    /// none of it waits on the wall clock.
    #[test]
    fn the_loops_run_on_the_hand_clock() {
        let wall = Instant::now();
        let procedure = GraspProcedure {
            settle_time: 0.5,
            ..GraspProcedure::DEFAULT
        };
        let mut hand = scripted(vec![[1.0, 1.0]; 10]);
        let stop = AtomicBool::new(false);
        let g = close_to_load(&mut hand, &procedure, &Safety::default(), &stop).unwrap();
        // at the threshold at once: re-tighten for its minimum, then settle, in 20 ms ticks
        let ticks = (procedure.retighten_min_time + procedure.settle_time) / procedure.tick;
        let expect = Duration::from_secs_f64(ticks.round() * procedure.tick);
        let d = g.duration.as_secs_f64() - expect.as_secs_f64();
        assert!(
            d.abs() < 2.5 * procedure.tick,
            "{:?} vs {expect:?}",
            g.duration
        );
        assert_eq!(hand.clock.elapsed(), g.duration);
        let t0 = hand.clock.elapsed();
        let plan = vec![[0.0, 0.0]; 50];
        let run = run_plan(
            &mut hand,
            &g,
            &plan,
            &LoopConfig::DEFAULT,
            &stop,
            &mut |_, _, _| Flow::Continue,
        );
        assert_eq!(run.end, EndReason::PlanEnded);
        // 51 states, 100 ms apart: 5 s of simulated time, every deadline met exactly
        assert_eq!(hand.clock.elapsed() - t0, Duration::from_secs(5));
        let t = &run.timing;
        assert_eq!((t.steps, t.missed), (51, 0));
        assert!(
            (t.period_mean_ms - 100.0).abs() < 1e-9 && t.late_max_ms == 0.0,
            "{t}"
        );
        // The scripted hand never opens: the release gives up after its timeout, simulated.
        let t0 = hand.clock.elapsed();
        release(&mut hand, &[0.5, 0.5], Duration::from_secs(30)).unwrap();
        let waited = hand.clock.elapsed() - t0;
        assert!(
            waited >= Duration::from_secs(30) && waited < Duration::from_millis(30_040),
            "{waited:?}"
        );
        // 37 s of simulated time took a fraction of that on the wall clock
        assert!(
            wall.elapsed() < Duration::from_secs(30),
            "{:?}",
            wall.elapsed()
        );
    }

    /// Live equals offline: the rows saved are exactly the rows `on_step` (the recognizer) saw,
    /// actions included, when `on_step` stops the loop early and when a drop does.
    #[test]
    fn saved_rows_are_the_rows_on_step_saw() {
        let plan = vec![[0.01, -0.01]; 10];
        let grasp = Grasp {
            open: vec![0.0, 0.0],
            goals: vec![0.0, 0.0],
            loads: vec![0.3, 0.3],
            duration: Duration::ZERO,
        };
        let cfg = LoopConfig {
            period: Duration::from_millis(1),
            safety: Safety::default(),
            drop: Some(DropDetect {
                load: 0.05,
                steps: 2,
            }),
        };
        let stop = AtomicBool::new(false);
        // Certain at step 4 (on_step stops); then a drop: loads vanish from step 3 on.
        for (torques, stop_at, end) in [
            (vec![[0.3, 0.3]; 20], Some(4), EndReason::Certain),
            (
                vec![[0.3, 0.3], [0.3, 0.3], [0.3, 0.3], [0.0, 0.0]],
                None,
                EndReason::Dropped,
            ),
        ] {
            let mut hand = scripted(torques);
            let mut seen: Vec<f64> = Vec::new();
            let run = run_plan(&mut hand, &grasp, &plan, &cfg, &stop, &mut |t, _, row| {
                seen.extend_from_slice(row);
                if Some(t) == stop_at {
                    Flow::Stop(EndReason::Certain)
                } else {
                    Flow::Continue
                }
            });
            assert_eq!(run.end, end);
            assert_eq!(run.rows, seen, "{end:?}");
            let last = &run.rows[run.rows.len() - 6..];
            match end {
                // The action decided at the certain state stays, as the recognizer saw it.
                EndReason::Certain => assert_eq!(&last[4..], &[0.01, -0.01]),
                _ => assert_eq!(&last[4..], &[0.0, 0.0]),
            }
        }
    }

    /// The README's safety claims on the plan loop: goals stay within `max_excursion` of the
    /// grasp however far the plan pulls, and an actuator whose torque is above `load_limit`
    /// pulls no further (it may still open).
    #[test]
    fn goals_stay_within_the_excursion_and_a_loaded_actuator_pulls_no_further() {
        let safety = Safety::default();
        let grasp = Grasp {
            open: vec![0.0, 0.0],
            goals: vec![0.4, 0.5],
            loads: vec![0.3, 0.3],
            duration: Duration::ZERO,
        };
        let cfg = LoopConfig {
            period: Duration::from_millis(1),
            safety: safety.clone(),
            drop: None,
        };
        // 40 steps of +0.05 rad on both: 2 rad, far past the excursion; actuator 2 is loaded
        // above the limit throughout.
        let plan = vec![[0.05, 0.05]; 40];
        let mut hand = scripted(vec![[0.3, safety.load_limit + 0.5]; 50]);
        let stop = AtomicBool::new(false);
        let run = run_plan(&mut hand, &grasp, &plan, &cfg, &stop, &mut |_, _, _| {
            Flow::Continue
        });
        assert_eq!(run.end, EndReason::PlanEnded);
        assert!(!hand.commands.is_empty());
        for c in &hand.commands {
            assert!(
                c[0] <= grasp.goals[0] + safety.max_excursion + 1e-12,
                "{c:?} past the excursion"
            );
            assert_eq!(c[1], grasp.goals[1], "the loaded actuator moved: {c:?}");
        }
        // The clamp was reached, not merely never approached.
        let top = hand.commands.iter().map(|c| c[0]).fold(f64::MIN, f64::max);
        assert!(
            top > grasp.goals[0] + safety.max_excursion - 0.05 - 1e-12,
            "top goal {top}"
        );
        assert!(run.clipped >= plan.len(), "clipped {}", run.clipped);
    }

    /// The session's grasp is the procedure of `proprio_data::grasp` driven in real time: from
    /// the same loads, the goals it commands are the ones the procedure gives, tick by tick.
    #[test]
    fn the_session_commands_the_goals_of_the_one_grasp_procedure() {
        let procedure = GraspProcedure {
            tick: 0.001,
            retighten_time: 0.01,
            retighten_min_time: 0.005,
            settle_time: 0.003,
            ..GraspProcedure::DEFAULT
        };
        let thr = procedure.load_threshold;
        // actuator 1 reaches the threshold at the 4th read, actuator 2 at the 6th, then 2 is
        // unloaded by the settling object for three reads
        let mut torques = vec![[0.0, 0.0]; 4];
        torques.extend([
            [thr, 0.0],
            [thr, 0.1],
            [thr, thr],
            [thr, 0.0],
            [thr, 0.0],
            [thr, 0.0],
        ]);
        torques.extend(vec![[thr, thr]; 40]);
        let mut hand = scripted(torques.clone());
        let stop = AtomicBool::new(false);
        let g = close_to_load(&mut hand, &procedure, &Safety::default(), &stop).unwrap();
        let mut expect =
            proprio_data::grasp::CloseToLoad::new(procedure, &[0.0, 0.0], &[thr, thr]).unwrap();
        let mut commands = Vec::new();
        for load in &torques {
            match expect.tick(load, &[true, true]) {
                GraspPhase::Closing | GraspPhase::Retightening => {
                    commands.push(expect.goals().to_vec())
                }
                GraspPhase::Settling => {}
                GraspPhase::Done | GraspPhase::TimedOut => break,
            }
        }
        assert_eq!(hand.commands, commands);
        assert_eq!(g.goals, expect.goals());
        // it did close, and re-tightened actuator 2 after the unloading
        assert!(commands.len() > 6, "{commands:?}");
        assert!(g.goals[1] > g.goals[0], "{:?}", g.goals);
    }
}
