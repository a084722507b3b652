//! Dynamixel XM430-W350 in position mode, and the conversions between physical units and the
//! servo's raw registers.
//!
//! The model: the goal is followed by a velocity-limited profile; the firmware's proportional
//! position loop sets the PWM duty `u = clamp(Kp·(profile − θ), ±1)` with
//! `Kp = KPP/128 · (4096/2π) / 885` per radian (e-manual: output PWM = KPP/128 × error in pulses,
//! 885 = 100 % PWM); the DC motor then gives `τ = τ_stall·(u − ω/ω₀)` (its linear speed–torque
//! line), capped by the current limit `|τ| ≤ K_τ·I_lim`; the output shaft with the reflected
//! rotor inertia `J` obeys `J·ω̇ = τ − τ_load`. Under load the present position therefore lags the
//! goal by about `τ_load / (τ_stall·Kp)`. Present current is `τ / K_τ`, `K_τ = τ_stall/I_stall`.
//!
//! The gearbox adds Coulomb friction `F = F₀ + c·|τ_load|` at the output (stick-slip): the shaft
//! stays still while `|τ − τ_load|` is within `F`, and slides against `F` beyond it. So a held
//! shaft's present current is the position loop's, set by its error, anywhere within
//! `τ_load ± F`: high while closing, low while opening, as on the real servos.
//!
//! While the motor drives the load, the friction follows a Stribeck curve,
//! `F(ω) = F·(1 + (s − 1)·exp(−(ω/ω_s)²))` with the breakaway ratio `s`
//! (`actuator.gear_static_ratio`) and the Stribeck speed `ω_s` (`actuator.gear_stribeck_speed`):
//! a shaft at rest or barely turning meets up to `s·F`, so one that a relaxing tendon would let
//! creep forward stays put. While the tendon drives the shaft (opening), it slides against `F`
//! alone. `s = 1` is one Coulomb friction, the model of every fit before fit 32.

use std::f64::consts::TAU;

use crate::config::ActuatorSection;

/// Register conversions of an XM430 (and the OpenHand node's normalised position).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Registers {
    pub counts_per_turn: u32,
    pub current_per_count: f64,
    /// N·m per A.
    pub torque_constant: f64,
    /// Turns per normalised position unit (OpenHand `max_close`).
    pub normalized_travel: f64,
}

impl Registers {
    pub fn from_config(a: &ActuatorSection) -> Self {
        Registers {
            counts_per_turn: a.counts_per_turn,
            current_per_count: a.current_per_count,
            torque_constant: a.stall_torque / a.stall_current,
            normalized_travel: a.normalized_travel,
        }
    }
    /// Present Position counts of an angle (rad), rounded to the nearest count.
    pub fn rad_to_counts(&self, rad: f64) -> i64 {
        (rad * self.counts_per_turn as f64 / TAU).round() as i64
    }
    pub fn counts_to_rad(&self, counts: i64) -> f64 {
        counts as f64 * TAU / self.counts_per_turn as f64
    }
    /// Present Current counts of a torque (N·m) through the torque constant.
    pub fn torque_to_current_counts(&self, torque: f64) -> i64 {
        (torque / self.torque_constant / self.current_per_count).round() as i64
    }
    pub fn current_counts_to_torque(&self, counts: i64) -> f64 {
        counts as f64 * self.current_per_count * self.torque_constant
    }
    /// The OpenHand node's normalised position (fraction of the configured travel) of an angle.
    pub fn rad_to_normalized(&self, rad: f64) -> f64 {
        rad / (TAU * self.normalized_travel)
    }
    pub fn normalized_to_rad(&self, n: f64) -> f64 {
        n * TAU * self.normalized_travel
    }
}

/// One servo's dynamic state.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    /// Output shaft angle, rad (0 = the open position where the tendon just gets taut).
    pub theta: f64,
    /// rad/s.
    pub omega: f64,
    /// Goal position, rad.
    pub goal: f64,
    /// Velocity-limited profile towards the goal, rad.
    pub profile: f64,
    /// Motor torque at the output of the last step, N·m (what the current sensor sees).
    pub torque: f64,
    kp: f64,
    stall_torque: f64,
    no_load_speed: f64,
    torque_limit: f64,
    velocity_limit: f64,
    inertia: f64,
    friction: f64,
    friction_load: f64,
    backdrive_ratio: f64,
    static_ratio: f64,
    stribeck_speed: f64,
}

impl Actuator {
    pub fn new(a: &ActuatorSection) -> Self {
        let kt = a.stall_torque / a.stall_current;
        Actuator {
            theta: 0.0,
            omega: 0.0,
            goal: 0.0,
            profile: 0.0,
            torque: 0.0,
            kp: a.position_p_gain / 128.0 * (a.counts_per_turn as f64 / TAU) / 885.0,
            stall_torque: a.stall_torque,
            no_load_speed: a.no_load_speed,
            torque_limit: kt * a.current_limit,
            velocity_limit: a.velocity_limit,
            inertia: a.rotor_inertia,
            friction: a.gear_friction,
            friction_load: a.gear_friction_load,
            backdrive_ratio: a.gear_backdrive_ratio,
            static_ratio: a.gear_static_ratio,
            stribeck_speed: a.gear_stribeck_speed,
        }
    }

    /// Proportional gain, PWM fraction per rad.
    pub fn kp(&self) -> f64 {
        self.kp
    }

    /// Advances by `dt` against the load torque the tendon puts on the spool.
    pub fn step(&mut self, dt: f64, load: f64) {
        let dv = self.velocity_limit * dt;
        self.profile += (self.goal - self.profile).clamp(-dv, dv);
        let u = (self.kp * (self.profile - self.theta)).clamp(-1.0, 1.0);
        let drive = self.stall_torque * u;
        let held = drive.clamp(-self.torque_limit, self.torque_limit);
        // The torque the gearbox's friction must give to stop the shaft within this step.
        let needed = held - load + self.inertia * self.omega / dt;
        // The mesh's load-dependent loss differs with the direction of the power flow: the motor
        // driving the load (the shaft turns against it) or the load driving the motor (it turns
        // the way the tendon pulls, as a finger opens under tension).
        let driving = needed * load >= 0.0;
        let per_load = if driving {
            self.friction_load
        } else {
            self.friction_load * self.backdrive_ratio
        };
        // Stribeck: the friction rises from its sliding value towards the breakaway value as the
        // shaft slows, and is the breakaway value at rest.
        let stiction = if !driving {
            0.0
        } else if self.omega == 0.0 {
            1.0
        } else if self.stribeck_speed > 0.0 {
            (-(self.omega / self.stribeck_speed).powi(2)).exp()
        } else {
            0.0
        };
        let friction =
            (self.friction + per_load * load.abs()) * (1.0 + (self.static_ratio - 1.0) * stiction);
        if friction > 0.0 {
            // the shaft sticks if the gearbox can give the friction that stops it
            if needed.abs() <= friction {
                self.omega = 0.0;
                self.torque = held;
                return;
            }
            let (omega, tau) = self.slide(dt, drive, load + friction.copysign(needed));
            // Friction stops a shaft, it never turns it back within a step.
            self.omega = if omega * needed < 0.0 { 0.0 } else { omega };
            self.theta += self.omega * dt;
            self.torque = tau;
            return;
        }
        let (omega, tau) = self.slide(dt, drive, load);
        self.omega = omega;
        self.theta += omega * dt;
        self.torque = tau;
    }

    /// The shaft's new speed and the motor torque, moving against `resist` (load and
    /// friction): back-EMF damping implicit, the torque capped at the current limit.
    fn slide(&self, dt: f64, drive: f64, resist: f64) -> (f64, f64) {
        let b = self.stall_torque / self.no_load_speed; // back-EMF damping, implicit
        let mut omega =
            (self.inertia * self.omega + dt * (drive - resist)) / (self.inertia + dt * b);
        let mut tau = drive - b * omega;
        if tau.abs() > self.torque_limit {
            tau = self.torque_limit.copysign(tau);
            omega = self.omega + dt * (tau - resist) / self.inertia;
        }
        (omega, tau)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SimConfig;

    #[test]
    fn registers_round_trip() {
        let r = Registers::from_config(&SimConfig::default().actuator);
        assert_eq!(r.rad_to_counts(TAU), 4096);
        assert!((r.counts_to_rad(2048) - std::f64::consts::PI).abs() < 1e-12);
        // 2.3 A stall current ↔ 4.1 N·m.
        assert_eq!(
            r.torque_to_current_counts(4.1),
            (2.3f64 / 0.00269).round() as i64
        );
        assert!((r.normalized_to_rad(r.rad_to_normalized(1.3)) - 1.3).abs() < 1e-12);
    }

    #[test]
    fn lags_under_load_and_tracks_free() {
        // The frictionless servo: its lag is the load over the position loop's stiffness.
        let mut cfg = SimConfig::default();
        cfg.actuator.gear_friction = 0.0;
        cfg.actuator.gear_friction_load = 0.0;
        let mut a = Actuator::new(&cfg.actuator);
        a.goal = 0.5;
        for _ in 0..5000 {
            a.step(0.001, 0.0);
        }
        assert!((a.theta - 0.5).abs() < 1e-3, "free: {}", a.theta);
        for _ in 0..5000 {
            a.step(0.001, 0.5);
        }
        let lag = a.goal - a.theta;
        let expect = 0.5 / (cfg.actuator.stall_torque * a.kp());
        assert!(
            (lag - expect).abs() < 0.05 * expect,
            "lag {lag} vs {expect}"
        );
        assert!((a.torque - 0.5).abs() < 1e-6);
    }

    #[test]
    fn gear_friction_holds_the_shaft_and_the_current_follows_the_position_error() {
        let mut cfg = SimConfig::default();
        cfg.actuator.gear_friction = 0.2;
        cfg.actuator.gear_friction_load = 0.0;
        cfg.actuator.gear_static_ratio = 1.0; // one Coulomb friction
        let mut a = Actuator::new(&cfg.actuator);
        // Hold a 0.3 N·m load: the shaft settles where the drive is within the friction band.
        a.goal = 0.1;
        for _ in 0..5000 {
            a.step(0.001, 0.3);
        }
        let closing = a.torque;
        assert!(a.omega.abs() < 1e-9, "at rest: {}", a.omega);
        assert!(
            (closing - 0.5).abs() < 0.02,
            "closing: motor gives load + friction, {closing}"
        );
        // Opening a little: the load back-drives the shaft until the drive is load − friction.
        a.goal -= 0.1;
        for _ in 0..5000 {
            a.step(0.001, 0.3);
        }
        assert!(
            (a.torque - 0.1).abs() < 0.02,
            "opening: load − friction, {}",
            a.torque
        );
        // Within the band the shaft does not move at all: a small goal change only changes the
        // current.
        let theta = a.theta;
        a.goal += 0.01;
        for _ in 0..1000 {
            a.step(0.001, 0.3);
        }
        assert_eq!(a.theta, theta);
        assert!(a.torque > 0.1 + 0.01);
    }

    #[test]
    fn the_backdriven_gearbox_loses_its_own_share_of_the_load() {
        // Closing against a 0.3 N·m load, then opening under it, with only the mesh's
        // load-dependent loss (0.5 per N·m): closing gives load · (1 + 0.5) whatever the
        // backdrive ratio, opening load · (1 − 0.5 · ratio).
        for (ratio, opening) in [(1.0, 0.15), (0.4, 0.24), (0.0, 0.3)] {
            let mut cfg = SimConfig::default();
            cfg.actuator.gear_friction = 0.0;
            cfg.actuator.gear_friction_load = 0.5;
            cfg.actuator.gear_backdrive_ratio = ratio;
            cfg.actuator.gear_static_ratio = 1.0;
            let mut a = Actuator::new(&cfg.actuator);
            a.goal = 0.1;
            for _ in 0..5000 {
                a.step(0.001, 0.3);
            }
            assert!(
                (a.torque - 0.45).abs() < 0.01,
                "ratio {ratio}, closing: {}",
                a.torque
            );
            a.goal -= 0.1;
            for _ in 0..5000 {
                a.step(0.001, 0.3);
            }
            assert!(
                (a.torque - opening).abs() < 0.01,
                "ratio {ratio}, opening: {} (expected {opening})",
                a.torque
            );
        }
    }

    #[test]
    fn a_shaft_at_rest_holds_until_its_breakaway_friction() {
        // Close against 0.3 N·m with 0.2 N·m of sliding friction: the shaft comes to rest at the
        // sliding edge, drive = 0.5. Then the tendon relaxes to 0.25 N·m: with one friction
        // (ratio 1) the shaft slides on until the drive is 0.45; with a breakaway friction twice
        // the sliding one it stays where it is, and the current with it.
        // (A shaft that comes to rest at the sliding edge may creep on at a vanishing speed: the
        // Stribeck speed counts it as at rest.)
        for (ratio, moves) in [(1.0, true), (2.0, false)] {
            let mut cfg = SimConfig::default();
            cfg.actuator.gear_friction = 0.2;
            cfg.actuator.gear_friction_load = 0.0;
            cfg.actuator.gear_static_ratio = ratio;
            cfg.actuator.gear_stribeck_speed = 0.01;
            let mut a = Actuator::new(&cfg.actuator);
            a.goal = 0.2;
            for _ in 0..5000 {
                a.step(0.001, 0.3);
            }
            assert!(a.omega.abs() < 1e-9, "ratio {ratio}: at rest, {}", a.omega);
            assert!((a.torque - 0.5).abs() < 0.02, "ratio {ratio}: {}", a.torque);
            let theta = a.theta;
            for _ in 0..5000 {
                a.step(0.001, 0.25);
            }
            assert_eq!(
                a.theta != theta,
                moves,
                "ratio {ratio}: {} → {}",
                theta,
                a.theta
            );
            let expect = if moves { 0.45 } else { 0.5 };
            assert!(
                (a.torque - expect).abs() < 0.02,
                "ratio {ratio}: current {} (expected {expect})",
                a.torque
            );
        }
    }

    #[test]
    fn a_slow_shaft_meets_more_friction_than_a_fast_one() {
        // Ramping the goal against 0.3 N·m with 0.1 N·m of sliding friction: the mean current
        // over the ramp with a breakaway twice the sliding friction, less the one with a single
        // friction. Far below the Stribeck speed the shaft meets (nearly) the breakaway friction,
        // 0.1 N·m more; far above it, the sliding friction alone.
        let mean_torque = |ratio: f64, speed: f64| {
            let mut cfg = SimConfig::default();
            cfg.actuator.gear_friction = 0.1;
            cfg.actuator.gear_friction_load = 0.0;
            cfg.actuator.gear_static_ratio = ratio;
            cfg.actuator.gear_stribeck_speed = 0.05;
            let mut a = Actuator::new(&cfg.actuator);
            let (n, dt) = (4000, 0.001);
            let mut sum = 0.0;
            // the first half of the ramp brings the shaft from resting against the load to
            // closing; the second half is measured
            for i in 0..2 * n {
                a.goal += speed * dt;
                a.step(dt, 0.3);
                if i >= n {
                    sum += a.torque;
                }
            }
            sum / n as f64
        };
        let slow = mean_torque(2.0, 0.005) - mean_torque(1.0, 0.005);
        let fast = mean_torque(2.0, 0.5) - mean_torque(1.0, 0.5);
        assert!(slow > 0.07, "slow: {slow}");
        assert!(fast.abs() < 0.02, "fast: {fast}");
    }
}
