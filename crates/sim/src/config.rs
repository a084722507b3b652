//! Simulator parameters: one documented TOML file (`config/default.toml`, embedded), optionally
//! overridden key by key by a user file.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::SimError;

/// The embedded default configuration, with the source of every value.
pub const DEFAULT_TOML: &str = include_str!("../config/default.toml");
/// The hand before its fit to the recordings, as overrides of the defaults ([`SimConfig::unfitted`]).
pub const UNFITTED_TOML: &str = include_str!("../config/unfitted.toml");

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    pub dt: f64,
    pub control_hz: f64,
    pub length_unit: f64,
    pub solver_iterations: usize,
    /// rapier's internal PGS iterations per substep (`num_internal_pgs_iterations`, its default
    /// 1): the velocity rows of contacts, limits and joint friction are each solved this many
    /// times; with one, a finger's two joint-friction rows undo each other (CALIBRATION.md).
    #[serde(default = "one")]
    pub pgs_iterations: usize,
    pub contact_frequency: f64,
    pub friction_in_bias_pass: bool,
    pub warmstart_joints: bool,
    pub finger_joints: FingerJoints,
    pub gravity: f64,
}

/// How the finger chains are jointed in rapier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FingerJoints {
    /// Reduced-coordinate multibody joints (the default), one multibody per finger: the links
    /// stay exactly connected, so one solver substep suffices.
    Multibody,
    /// Impulse (constraint) joints, the earlier model: the links may separate by ≈ 0.3 mm at a
    /// joint under a grasp load at 1 ms substeps (use `solver_iterations = 2`).
    Impulse,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandSection {
    pub base_separation: f64,
    pub palm_width: f64,
    pub palm_thickness: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerSection {
    pub proximal_length: f64,
    pub distal_length: f64,
    pub link_width: f64,
    pub proximal_mass: f64,
    pub distal_mass: f64,
    pub pad_thickness: f64,
    pub pad_friction: f64,
    pub link_friction: f64,
    pub rest_angle_proximal: f64,
    pub rest_angle_distal: f64,
    pub max_angle_proximal: f64,
    pub max_angle_distal: f64,
    pub spring_stiffness_proximal: f64,
    pub spring_stiffness_distal: f64,
    pub spring_preload: f64,
    pub joint_damping: f64,
    pub joint_friction: f64,
    /// Coulomb friction torque of each joint per newton of its tendon's tension (N·m/N): the
    /// tendon wrapped over a joint's pulley presses it onto its pin, so a loaded finger's joints
    /// stick where a released one's turn freely. Added to `joint_friction` every step; multibody
    /// joints only. 0: the friction does not depend on the load (the model of fits 1-15).
    #[serde(default)]
    pub joint_friction_per_tension: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TendonSection {
    pub spool_radius: f64,
    pub pulley_radius_proximal: f64,
    pub pulley_radius_distal: f64,
    pub stiffness: f64,
    pub damping: f64,
    pub slack: f64,
    /// Capstan exponent μ·φ of the tendon's routing between spool and finger: the spool-side
    /// tension stays within `exp(±routing_friction)` of the finger-side one, and the tendon
    /// slips through the routing only beyond that (0: no routing friction).
    #[serde(default)]
    pub routing_friction: f64,
    /// Rate (1/s, the inverse of a time constant) at which a tendon held in the routing's
    /// friction band still creeps towards equal tension on both sides (the servo's dither and
    /// the tendon's own creep keep the routing from sticking for good); 0: it sticks until the
    /// band's edge, and a large rate is no band at all.
    #[serde(default)]
    pub routing_creep_rate: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSection {
    pub stall_torque: f64,
    pub stall_current: f64,
    pub no_load_speed: f64,
    pub position_p_gain: f64,
    pub current_limit: f64,
    pub velocity_limit: f64,
    pub rotor_inertia: f64,
    /// Coulomb friction of the gearbox at the output shaft (N·m), constant part.
    pub gear_friction: f64,
    /// Gearbox friction per N·m of load torque (the gear mesh's load-dependent loss) while the
    /// motor drives the load.
    pub gear_friction_load: f64,
    /// The load-dependent friction while the load drives the motor (the tendon turns the shaft
    /// open), as a multiple of `gear_friction_load`; 1 (the default, and every fit before fit
    /// 26): the same both ways.
    #[serde(default = "unity")]
    pub gear_backdrive_ratio: f64,
    /// The gearbox's breakaway friction as a multiple of its sliding friction (the Stribeck
    /// curve's top): a shaft at rest stays while the torque across it is within this many times
    /// the friction; 1 (where a file omits it, and every fit before fit 32): one Coulomb
    /// friction for both.
    #[serde(default = "unity")]
    pub gear_static_ratio: f64,
    /// Speed (rad/s at the output) below which the friction rises towards the breakaway value:
    /// `F(ω) = F·(1 + (ratio − 1)·exp(−(ω/ω_s)²))`, so a shaft that a relaxing tendon lets creep
    /// forward sticks as a real gearbox does; 0: only a shaft exactly at rest.
    #[serde(default)]
    pub gear_stribeck_speed: f64,
    pub counts_per_turn: u32,
    pub current_per_count: f64,
    pub normalized_travel: f64,
    pub recorded_action_gain: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspSection {
    pub close_speed: f64,
    pub load_threshold: f64,
    pub close_timeout: f64,
    pub retighten_time: f64,
    pub retighten_min_time: f64,
    pub retighten_max: f64,
    pub settle_time: f64,
    /// Period of the close loop (s; rounded to whole physics steps).
    pub tick: f64,
    pub still_window: f64,
    pub still_distance: f64,
    pub still_radius: f64,
    pub settle_max: f64,
    pub max_attempts: usize,
    pub start_x: f64,
    pub start_y: f64,
    pub start_y_jitter: f64,
    pub object_areal_density: f64,
    pub object_friction: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeSection {
    pub drop_no_contact_time: f64,
    pub drop_below_tips: f64,
    pub max_reruns: usize,
    pub primitive_min_steps: usize,
    pub primitive_max_steps: usize,
    pub action_step: f64,
    pub max_excursion: f64,
}

impl GraspSection {
    /// The grasp procedure these values give, on a simulator of physics step `dt` (s) whose
    /// actuators turn a current (A) into `torque_constant` N·m per A. The tick is rounded to
    /// whole physics steps (at least one); [`GraspSection::tick_steps`] gives how many.
    pub fn procedure(&self, dt: f64, torque_constant: f64) -> proprio_data::grasp::GraspProcedure {
        proprio_data::grasp::GraspProcedure {
            load_threshold: self.load_threshold * torque_constant,
            close_speed: self.close_speed,
            close_timeout: self.close_timeout,
            retighten_time: self.retighten_time,
            retighten_min_time: self.retighten_min_time,
            retighten_max: self.retighten_max,
            settle_time: self.settle_time,
            tick: dt * self.tick_steps(dt) as f64,
        }
    }

    /// Physics steps per tick of the close loop.
    pub fn tick_steps(&self, dt: f64) -> usize {
        ((self.tick / dt).round() as usize).max(1)
    }
}

impl EpisodeSection {
    /// The parameters of random action plans.
    pub fn plan_params(&self) -> crate::plan::PlanParams {
        crate::plan::PlanParams {
            action_step: self.action_step,
            max_excursion: self.max_excursion,
            primitive_min_steps: self.primitive_min_steps,
            primitive_max_steps: self.primitive_max_steps,
        }
    }
}

/// How a recorded episode is replayed (`proprio simulate --replay`): the camera-to-palm
/// transform of the recorded object pose and the units of the recorded tip forces.
///
/// Palm frame from camera frame: `(x, y) = (camera_dx, camera_dy) + R(camera_dyaw)·(s·x_cam, −y_cam)`
/// (`R(α)` the rotation by α; at α = 0, `x = s·x_cam + camera_dx`, `y = camera_dy − y_cam`),
/// `yaw = s·yaw_cam + camera_dyaw + yaw_offsets[object]`, with `s = −1` when
/// `camera_mirror_x` (the recorder's y grows away from the palm; mirroring x is the same as
/// swapping the two fingers). The yaw keeps the sign of x although y is flipped: the recorder
/// swapped the marker's x and y (a reflection) but took the yaw from the unswapped rotation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplaySection {
    pub camera_dx: f64,
    pub camera_dy: f64,
    pub camera_dyaw: f64,
    pub camera_mirror_x: bool,
    /// Per object: the yaw of its outline's frame relative to its marker (rad).
    #[serde(default)]
    pub yaw_offsets: std::collections::BTreeMap<String, f64>,
    /// Recorded tip-force units per newton of pad normal force.
    pub tip_force_per_newton: f64,
    /// Physics steps of a replayed interval: the recorded time stamps are followed, but an
    /// interval is clamped to this range (s), so a stalled recorder cannot stall the replay.
    pub min_interval: f64,
    pub max_interval: f64,
    /// States read after the first one while the servos still hold the grasp's goal: the
    /// recorder's first target reaches them late.
    pub grasp_goal_states: usize,
}

impl ReplaySection {
    fn sign(&self) -> f64 {
        if self.camera_mirror_x {
            -1.0
        } else {
            1.0
        }
    }

    /// Palm-frame pose of a camera-frame pose of `object`.
    pub fn camera_to_palm(&self, object: &str, p: [f64; 3]) -> [f64; 3] {
        let s = self.sign();
        let off = self.yaw_offsets.get(object).copied().unwrap_or(0.0);
        let (sin, cos) = self.camera_dyaw.sin_cos();
        let (u, w) = (s * p[0], -p[1]);
        [
            self.camera_dx + cos * u - sin * w,
            self.camera_dy + sin * u + cos * w,
            s * p[2] + self.camera_dyaw + off,
        ]
    }

    /// Camera-frame pose of a palm-frame pose (the inverse of [`Self::camera_to_palm`]).
    pub fn palm_to_camera(&self, object: &str, p: [f64; 3]) -> [f64; 3] {
        let s = self.sign();
        let off = self.yaw_offsets.get(object).copied().unwrap_or(0.0);
        let yaw = s * (p[2] - self.camera_dyaw - off);
        let (sin, cos) = self.camera_dyaw.sin_cos();
        let (dx, dy) = (p[0] - self.camera_dx, p[1] - self.camera_dy);
        let (u, w) = (cos * dx + sin * dy, -sin * dx + cos * dy);
        [
            s * u,
            -w,
            (yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI,
        ]
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSection {
    pub position_noise_counts: f64,
    pub current_noise_counts: f64,
    pub session_angle_offset: f64,
    pub session_torque_offset: f64,
    pub session_torque_gain: f64,
}

/// All parameters of the simulator (see `config/default.toml` for units and sources).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    pub sim: SimSection,
    pub hand: HandSection,
    pub finger: FingerSection,
    pub tendon: TendonSection,
    pub actuator: ActuatorSection,
    pub grasp: GraspSection,
    pub episode: EpisodeSection,
    pub sensor: SensorSection,
    pub replay: ReplaySection,
}

impl Default for SimConfig {
    fn default() -> Self {
        toml::from_str(DEFAULT_TOML).expect("the embedded default configuration parses")
    }
}

fn merge(base: &mut toml::Value, over: toml::Value) {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

impl SimConfig {
    /// The defaults with the keys of `text` (TOML, any subset) replacing theirs.
    pub fn from_toml_overrides(text: &str) -> Result<Self, SimError> {
        let mut base: toml::Value = toml::from_str(DEFAULT_TOML).expect("default parses");
        let over: toml::Value =
            toml::from_str(text).map_err(|e| SimError::Config(e.to_string()))?;
        merge(&mut base, over);
        let cfg: SimConfig = base
            .try_into()
            .map_err(|e: toml::de::Error| SimError::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The hand before its fit to the recordings (`config/unfitted.toml`: no gearbox or
    /// routing friction, the earlier springs, tendon and servo gain), with `extra` (TOML) over
    /// it: for checks of the model's equations and for tests that must not move with a refit.
    pub fn unfitted(extra: &str) -> Result<Self, SimError> {
        let mut over: toml::Value = toml::from_str(UNFITTED_TOML).expect("unfitted parses");
        let extra: toml::Value =
            toml::from_str(extra).map_err(|e| SimError::Config(e.to_string()))?;
        merge(&mut over, extra);
        Self::from_toml_overrides(&toml::to_string(&over).expect("TOML serializes"))
    }

    /// Loads a user file (TOML) over the defaults.
    pub fn from_file(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SimError::Config(format!("{}: {e}", path.display())))?;
        Self::from_toml_overrides(&text)
            .map_err(|e| SimError::Config(format!("{}: {e}", path.display())))
    }

    /// Physics steps per control step.
    pub fn substeps(&self) -> usize {
        ((1.0 / self.sim.control_hz) / self.sim.dt).round().max(1.0) as usize
    }

    pub fn validate(&self) -> Result<(), SimError> {
        let pos = [
            ("sim.dt", self.sim.dt),
            ("sim.control_hz", self.sim.control_hz),
            ("tendon.spool_radius", self.tendon.spool_radius),
            ("tendon.stiffness", self.tendon.stiffness),
            ("actuator.stall_torque", self.actuator.stall_torque),
            ("actuator.stall_current", self.actuator.stall_current),
            ("actuator.no_load_speed", self.actuator.no_load_speed),
            ("actuator.rotor_inertia", self.actuator.rotor_inertia),
            (
                "actuator.current_per_count",
                self.actuator.current_per_count,
            ),
            ("finger.proximal_length", self.finger.proximal_length),
            ("finger.distal_length", self.finger.distal_length),
        ];
        for (k, v) in pos {
            if !(v > 0.0 && v.is_finite()) {
                return Err(SimError::Config(format!("{k} must be positive, got {v}")));
            }
        }
        for (k, v) in [
            ("actuator.gear_friction", self.actuator.gear_friction),
            (
                "actuator.gear_friction_load",
                self.actuator.gear_friction_load,
            ),
            (
                "actuator.gear_backdrive_ratio",
                self.actuator.gear_backdrive_ratio,
            ),
            (
                "actuator.gear_stribeck_speed",
                self.actuator.gear_stribeck_speed,
            ),
            ("tendon.routing_friction", self.tendon.routing_friction),
            ("tendon.routing_creep_rate", self.tendon.routing_creep_rate),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(SimError::Config(format!(
                    "{k} must be zero or positive, got {v}"
                )));
            }
        }
        if !(self.actuator.gear_static_ratio >= 1.0 && self.actuator.gear_static_ratio.is_finite())
        {
            return Err(SimError::Config(format!(
                "actuator.gear_static_ratio must be at least 1 (breakaway friction is never below sliding friction), got {}",
                self.actuator.gear_static_ratio
            )));
        }
        if !(self.replay.min_interval > 0.0 && self.replay.max_interval >= self.replay.min_interval)
        {
            return Err(SimError::Config(
                "replay.min_interval must be positive and at most replay.max_interval".into(),
            ));
        }
        if self.episode.primitive_min_steps == 0
            || self.episode.primitive_max_steps < self.episode.primitive_min_steps
        {
            return Err(SimError::Config(
                "episode.primitive_{min,max}_steps invalid".into(),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_and_overrides_merge() {
        let d = SimConfig::default();
        assert_eq!(d.finger.proximal_length, 0.0625);
        let c = SimConfig::from_toml_overrides("[tendon]\nspool_radius = 0.01\n").unwrap();
        assert_eq!(c.tendon.spool_radius, 0.01);
        assert_eq!(c.tendon.stiffness, d.tendon.stiffness);
        assert!(SimConfig::from_toml_overrides("[tendon]\nbogus = 1\n").is_err());
        assert_eq!(d.substeps(), (0.1 / d.sim.dt).round() as usize);
    }

    #[test]
    fn camera_transform_round_trips() {
        for mirror in [false, true] {
            let mut r = SimConfig::default().replay;
            r.camera_mirror_x = mirror;
            r.camera_dyaw = 0.3;
            r.yaw_offsets.insert("sqr".into(), -0.2);
            let cam = [0.004, 0.13, 2.5];
            let palm = r.camera_to_palm("sqr", cam);
            // the camera's rotation turns the recorded displacement: its length is kept, its
            // direction turned by camera_dyaw
            let (u, w) = (palm[0] - r.camera_dx, palm[1] - r.camera_dy);
            assert!(((u * u + w * w).sqrt() - (0.004f64.hypot(0.13))).abs() < 1e-12);
            let turned = w.atan2(u) - (-0.13f64).atan2(if mirror { -0.004 } else { 0.004 });
            assert!((turned - 0.3).abs() < 1e-12, "{mirror}: {turned}");
            let back = r.palm_to_camera("sqr", palm);
            for k in 0..3 {
                assert!((back[k] - cam[k]).abs() < 1e-12, "{mirror} {k}: {back:?}");
            }
            // no rotation: the recorder's y grows away from the palm, the palm frame's y to it
            r.camera_dyaw = 0.0;
            let palm = r.camera_to_palm("sqr", cam);
            assert!((palm[1] - (r.camera_dy - 0.13)).abs() < 1e-12);
        }
    }
}

fn one() -> usize {
    1
}

fn unity() -> f64 {
    1.0
}
