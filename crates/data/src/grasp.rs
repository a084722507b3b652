//! The paper's grasp, defined once: every actuator closes (a goal ramp) until it feels the load
//! threshold; then those that the settling object unloaded close a little further; then the
//! goals hold still while the grasp settles, and the plan starts.
//!
//! [`CloseToLoad`] is that procedure as a tick-by-tick controller with no clock and no I/O of
//! its own. Two drivers run it, each at its own [`GraspProcedure::tick`]:
//! * the simulator (`proprio_sim::episode::grasp_to`) steps the physics one tick per call, and
//!   lets go of the object when every finger holds it;
//! * the real hand's session (`proprio_hand::session::close_to_load`) commands the servos, sleeps
//!   one tick and reads the loads back.
//!
//! Time is counted in ticks, not read from a clock, so both drivers make the same decisions from
//! the same loads, and a slow bus delays the grasp instead of changing it.
//!
//! ```
//! use proprio_data::grasp::{CloseToLoad, GraspPhase, GraspProcedure};
//! let procedure = GraspProcedure { tick: 0.1, ..GraspProcedure::DEFAULT };
//! let mut grasp = CloseToLoad::new(procedure, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
//! // finger 1 already feels the threshold, finger 2 does not: only goal 2 closes
//! assert_eq!(grasp.tick(&[1.2, 0.1], &[true, true]), GraspPhase::Closing);
//! assert_eq!(grasp.goals()[0], 0.0);
//! assert!((grasp.goals()[1] - 0.08).abs() < 1e-12); // 0.8 rad/s for one 0.1 s tick
//! // now both hold: the object may be let go, and re-tightening starts
//! assert_eq!(grasp.tick(&[1.2, 1.1], &[true, true]), GraspPhase::Retightening);
//! assert!(grasp.holds());
//! ```

use crate::DataError;

/// How to close the hand on an object. [`GraspProcedure::DEFAULT`] is the real hand's (`proprio
/// live`, `proprio record`): the threshold of the real recordings (80 present-current counts of
/// an XM430, 0.215 A, 0.383 N·m), and a close loop of 20 ms, which a Dynamixel bus at 57,600
/// baud keeps up with. The simulator reads its own values from the `[grasp]` section of its
/// configuration (`crates/sim/config/default.toml`): a 5 ms tick (its fit was made so),
/// no minimum re-tightening (the paper records once the close reaches the threshold) and a
/// settle that goes on until the object is still.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspProcedure {
    /// Each actuator closes until its torque reaches this (N·m).
    pub load_threshold: f64,
    /// Goal ramp while closing and re-tightening (rad/s).
    pub close_speed: f64,
    /// A close that has not reached the threshold on every actuator after this is no grasp (s).
    pub close_timeout: f64,
    /// Then, for at most this long, actuators below the threshold close further (s)...
    pub retighten_time: f64,
    /// ... and for at least this long, even when none is below it (s; the real hand's object
    /// shifts when the hand that held it lets go, at a moment the controller does not know).
    pub retighten_min_time: f64,
    /// ... by at most this much (rad).
    pub retighten_max: f64,
    /// Then the goals hold still for this long before the plan (s).
    pub settle_time: f64,
    /// Period of the close loop (s).
    pub tick: f64,
}

impl GraspProcedure {
    /// The real hand's procedure (see the type's documentation).
    pub const DEFAULT: GraspProcedure = GraspProcedure {
        // 80 counts × 2.69 mA = 0.215 A, × the XM430's 4.1 N·m / 2.3 A
        load_threshold: 0.215 * 4.1 / 2.3,
        close_speed: 0.8,
        close_timeout: 4.0,
        retighten_time: 1.5,
        retighten_min_time: 1.5,
        retighten_max: 0.15,
        settle_time: 1.5,
        tick: 0.02,
    };

    /// Checks every field; errors name the field.
    pub fn check(&self) -> Result<(), DataError> {
        let fields = [
            ("load_threshold", self.load_threshold),
            ("close_speed", self.close_speed),
            ("close_timeout", self.close_timeout),
            ("retighten_time", self.retighten_time),
            ("retighten_min_time", self.retighten_min_time),
            ("retighten_max", self.retighten_max),
            ("settle_time", self.settle_time),
        ];
        for (name, v) in fields {
            if !(v.is_finite() && v >= 0.0) {
                return Err(DataError::Invalid(format!(
                    "grasp {name} = {v}: a finite number ≥ 0"
                )));
            }
        }
        if !(self.tick.is_finite() && self.tick > 0.0) {
            return Err(DataError::Invalid(format!(
                "grasp tick = {}: a period in seconds > 0",
                self.tick
            )));
        }
        Ok(())
    }

    /// Ticks that the settle lasts.
    pub fn settle_ticks(&self) -> usize {
        (self.settle_time / self.tick).round() as usize
    }
}

impl Default for GraspProcedure {
    fn default() -> Self {
        GraspProcedure::DEFAULT
    }
}

/// What the coming tick of a grasp is (returned by [`CloseToLoad::tick`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspPhase {
    /// Command [`CloseToLoad::goals`] and wait one tick: still closing.
    Closing,
    /// Command the goals and wait one tick: re-tightening.
    Retightening,
    /// Hold the goals for one tick: settling.
    Settling,
    /// The grasp is done: the goals hold it. No tick to wait.
    Done,
    /// The close did not reach the threshold on every actuator in time: no grasp.
    TimedOut,
}

/// The grasp procedure, one tick at a time (see the [module documentation](self)).
#[derive(Debug, Clone)]
pub struct CloseToLoad {
    procedure: GraspProcedure,
    threshold: Vec<f64>,
    goals: Vec<f64>,
    /// Goals at the end of the close (re-tightening adds at most `retighten_max` to them).
    closed: Vec<f64>,
    held: Vec<bool>,
    phase: GraspPhase,
    /// Seconds in the current phase (closing, re-tightening), counted in ticks.
    t: f64,
    settled: usize,
}

impl CloseToLoad {
    /// Starts a grasp from `goals` (the actuators' goals now), closing each actuator until its
    /// load reaches its `threshold` (N·m; one per actuator).
    pub fn new(
        procedure: GraspProcedure,
        goals: &[f64],
        threshold: &[f64],
    ) -> Result<CloseToLoad, DataError> {
        procedure.check()?;
        if goals.len() != threshold.len() || goals.is_empty() {
            return Err(DataError::Invalid(format!(
                "grasp: {} goals and {} thresholds (one of each per actuator)",
                goals.len(),
                threshold.len()
            )));
        }
        // (a threshold at or below the load already felt is reached at once: a replay may ask so)
        if let Some(t) = threshold.iter().find(|t| !t.is_finite()) {
            return Err(DataError::Invalid(format!(
                "grasp threshold {t}: a finite load"
            )));
        }
        Ok(CloseToLoad {
            procedure,
            threshold: threshold.to_vec(),
            goals: goals.to_vec(),
            closed: goals.to_vec(),
            held: vec![false; goals.len()],
            phase: GraspPhase::Closing,
            t: 0.0,
            settled: 0,
        })
    }

    /// The goals to command now.
    pub fn goals(&self) -> &[f64] {
        &self.goals
    }

    /// Which actuators have reached their threshold while closing.
    pub fn held(&self) -> &[bool] {
        &self.held
    }

    /// Whether every actuator has reached its threshold: the close is over, and the object may
    /// be let go (the simulator releases it then).
    pub fn holds(&self) -> bool {
        self.held.iter().all(|&h| h)
    }

    pub fn procedure(&self) -> &GraspProcedure {
        &self.procedure
    }

    /// One tick: `loads` are the actuators' torques measured now (N·m), `touching` whether each
    /// finger touches the object (a real hand cannot tell: pass `true`). Updates the goals and
    /// says what the coming tick is. Panics if the slices' lengths differ from the goals'.
    pub fn tick(&mut self, loads: &[f64], touching: &[bool]) -> GraspPhase {
        assert_eq!(loads.len(), self.goals.len(), "one load per actuator");
        assert_eq!(touching.len(), self.goals.len(), "one contact per actuator");
        let p = self.procedure;
        let step = p.close_speed * p.tick;
        self.phase = match self.phase {
            GraspPhase::Closing => {
                if self.t >= p.close_timeout {
                    GraspPhase::TimedOut
                } else {
                    for j in 0..self.goals.len() {
                        if !self.held[j] {
                            if loads[j] >= self.threshold[j] && touching[j] {
                                // stop the ramp: the position loop now holds this goal
                                self.held[j] = true;
                            } else {
                                self.goals[j] += step;
                            }
                        }
                    }
                    if self.holds() {
                        // re-tightening starts at once, from the same loads
                        self.closed = self.goals.clone();
                        self.t = 0.0;
                        self.retighten(loads)
                    } else {
                        self.t += p.tick;
                        GraspPhase::Closing
                    }
                }
            }
            GraspPhase::Retightening => self.retighten(loads),
            GraspPhase::Settling => self.settle(),
            done @ (GraspPhase::Done | GraspPhase::TimedOut) => done,
        };
        self.phase
    }

    /// One tick of re-tightening: the object shifted into the grasp and unloaded some tendons.
    fn retighten(&mut self, loads: &[f64]) -> GraspPhase {
        let p = self.procedure;
        if self.t >= p.retighten_time {
            return self.settle();
        }
        let mut ramping = false;
        for j in 0..self.goals.len() {
            if loads[j] < self.threshold[j] && self.goals[j] < self.closed[j] + p.retighten_max {
                self.goals[j] += p.close_speed * p.tick;
                ramping = true;
            }
        }
        if !ramping && self.t >= p.retighten_min_time - 1e-9 {
            // all at the threshold or at their limit, and the minimum time is up
            return self.settle();
        }
        self.t += p.tick;
        GraspPhase::Retightening
    }

    fn settle(&mut self) -> GraspPhase {
        if self.settled < self.procedure.settle_ticks() {
            self.settled += 1;
            GraspPhase::Settling
        } else {
            GraspPhase::Done
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drives a grasp against a "hand" whose load is `gain` × (goal − contact) beyond a contact.
    fn run(procedure: GraspProcedure, contact: f64, gain: f64) -> (Vec<GraspPhase>, CloseToLoad) {
        let mut g = CloseToLoad::new(procedure, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let mut phases = Vec::new();
        for _ in 0..10_000 {
            let loads: Vec<f64> = g
                .goals()
                .iter()
                .map(|&q| (gain * (q - contact)).max(0.0))
                .collect();
            let phase = g.tick(&loads, &[true, true]);
            phases.push(phase);
            if matches!(phase, GraspPhase::Done | GraspPhase::TimedOut) {
                break;
            }
        }
        (phases, g)
    }

    fn count(phases: &[GraspPhase], p: GraspPhase) -> usize {
        phases.iter().filter(|&&q| q == p).count()
    }

    #[test]
    fn closes_to_the_threshold_then_retightens_and_settles_for_the_stated_ticks() {
        let p = GraspProcedure {
            tick: 0.1,
            retighten_min_time: 0.5,
            settle_time: 0.3,
            ..GraspProcedure::DEFAULT
        };
        // load 1 N·m at goal 0.5 rad: reached after ceil(0.5 / 0.08) = 7 ramps
        let (phases, g) = run(p, 0.3, 5.0);
        assert_eq!(count(&phases, GraspPhase::Closing), 7);
        // nothing to re-tighten (both at the threshold): the minimum 0.5 s, in ticks
        assert_eq!(count(&phases, GraspPhase::Retightening), 5);
        assert_eq!(count(&phases, GraspPhase::Settling), 3);
        assert_eq!(phases.last(), Some(&GraspPhase::Done));
        assert!((g.goals()[0] - 7.0 * 0.08).abs() < 1e-12);
        assert_eq!(g.goals()[0], g.goals()[1]);
    }

    #[test]
    fn no_load_times_out_after_close_timeout() {
        let p = GraspProcedure {
            tick: 0.1,
            close_timeout: 1.0,
            ..GraspProcedure::DEFAULT
        };
        let (phases, _) = run(p, 100.0, 1.0);
        assert_eq!(phases.last(), Some(&GraspPhase::TimedOut));
        // ticks at t = 0, 0.1, ..., 0.9 (float sums: 10 or 11)
        let closing = count(&phases, GraspPhase::Closing);
        assert!((10..=11).contains(&closing), "{closing}");
    }

    #[test]
    fn retightening_adds_at_most_retighten_max_to_an_unloaded_actuator() {
        let p = GraspProcedure {
            tick: 0.01,
            ..GraspProcedure::DEFAULT
        };
        let mut g = CloseToLoad::new(p, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        assert_eq!(g.tick(&[2.0, 2.0], &[true, true]), GraspPhase::Retightening);
        let closed = g.goals().to_vec();
        // the object shifted: actuator 2 feels nothing from now on
        let mut phase = GraspPhase::Retightening;
        while phase != GraspPhase::Done {
            phase = g.tick(&[2.0, 0.0], &[true, true]);
        }
        assert_eq!(g.goals()[0], closed[0]);
        let added = g.goals()[1] - closed[1];
        assert!(
            added >= 0.15 - 1e-9 && added < 0.15 + 0.008 + 1e-9,
            "{added}"
        );
    }

    #[test]
    fn a_finger_that_feels_the_load_without_the_object_keeps_closing() {
        let p = GraspProcedure {
            tick: 0.1,
            ..GraspProcedure::DEFAULT
        };
        let mut g = CloseToLoad::new(p, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        assert_eq!(g.tick(&[2.0, 2.0], &[true, false]), GraspPhase::Closing);
        assert_eq!(g.held(), &[true, false]);
        assert!(g.goals()[1] > 0.0);
    }

    #[test]
    fn bad_procedures_name_their_field() {
        let e = CloseToLoad::new(
            GraspProcedure {
                tick: 0.0,
                ..GraspProcedure::DEFAULT
            },
            &[0.0],
            &[1.0],
        )
        .unwrap_err();
        assert!(e.to_string().contains("tick"), "{e}");
        let e = GraspProcedure {
            close_speed: f64::NAN,
            ..GraspProcedure::DEFAULT
        }
        .check()
        .unwrap_err();
        assert!(e.to_string().contains("close_speed"), "{e}");
        assert!(CloseToLoad::new(GraspProcedure::DEFAULT, &[0.0, 0.0], &[1.0]).is_err());
    }
}
