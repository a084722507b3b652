//! The hand: the [`Hand`] trait (read the state in SI units, command the actuators, stop), and
//! [`ServoHand`], its implementation on Dynamixel servos over any [`Bus`].
//!
//! `live` and `record` take any [`Hand`], so that the real hand, a hand on the
//! virtual servos and the simulator-driven virtual hand of `proprio-virtual` all plug in.

use std::sync::Arc;

use proprio_data::{joint_channels, Channel};

use crate::bus::Bus;
use crate::clock::{Clock, RealTime};
use crate::servo::{addr, counts_to_rad, rad_to_counts, HardwareErrors, OperatingMode, ServoModel};
use crate::HandError;

/// One reading of the hand's actuators, one entry per joint in [`Hand::joint_names`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct HandState {
    /// Actuator angles (rad), 0 at the servo's centre count.
    pub angles: Vec<f64>,
    /// Actuator torques (N·m), from the present current (see [`ServoModel`]).
    pub torques: Vec<f64>,
    /// Raw present positions (counts).
    pub raw_positions: Vec<i32>,
    /// Raw present currents (units of the model).
    pub raw_currents: Vec<i16>,
}

impl HandState {
    /// The state as a row of [`Hand::channels`]: angles, then torques.
    pub fn to_row(&self) -> Vec<f64> {
        self.angles.iter().chain(&self.torques).copied().collect()
    }
}

/// A hand whose actuators can be read and commanded.
pub trait Hand {
    /// Joint (actuator) names, in the order of states and commands.
    fn joint_names(&self) -> &[String];
    /// Reads every actuator's angle and torque.
    fn read_state(&mut self) -> Result<HandState, HandError>;
    /// Commands the actuators to these angles (rad), one per joint.
    fn command_angles(&mut self, angles: &[f64]) -> Result<(), HandError>;
    /// Switches the actuators' torque on (they hold and follow commands).
    fn enable(&mut self) -> Result<(), HandError>;
    /// Switches the actuators' torque off: the hand goes limp and releases.
    fn stop(&mut self) -> Result<(), HandError>;

    /// The channels of [`HandState::to_row`]: `{joint}.angle` for every joint, then
    /// `{joint}.torque` ([`joint_channels`]).
    fn channels(&self) -> Vec<Channel> {
        joint_channels(self.joint_names())
    }

    /// The clock that the loops driving this hand sleep on ([`crate::session`]): the wall clock
    /// unless the hand lives in simulated time.
    fn clock(&self) -> Arc<dyn Clock> {
        Arc::new(RealTime)
    }
}

/// How a [`ServoHand`] sets up its servos.
#[derive(Debug, Clone, PartialEq)]
pub struct HandConfig {
    /// Servo IDs, one per joint (OpenHand: the two fingers' tendons).
    pub ids: Vec<u8>,
    /// Joint names (default `motor{id}`).
    pub names: Vec<String>,
    /// The expected model; `None` accepts any known model, as found by ping.
    pub model: Option<ServoModel>,
    pub operating_mode: OperatingMode,
    /// Current limit (address 38) in the model's units; `None` keeps the servo's.
    pub current_limit: Option<u16>,
    /// Commands are clamped to these angles (rad), per joint: keeps the tendons in range.
    /// (Position mode accepts counts 0..=4095 only, i.e. -π..π - 2π/4096.)
    pub angle_limits: Vec<(f64, f64)>,
}

impl HandConfig {
    /// The Yale OpenHand Model O / T42 layout: two servos, IDs 1 and 2.
    pub fn openhand(ids: [u8; 2]) -> Self {
        HandConfig {
            ids: ids.to_vec(),
            names: ids.iter().map(|i| format!("motor{i}")).collect(),
            model: Some(ServoModel::XM430_W350),
            operating_mode: OperatingMode::CurrentBasedPosition,
            current_limit: None,
            // One turn, counts 0..=4095: the range of position mode.
            angle_limits: vec![(counts_to_rad(0), counts_to_rad(4095)); 2],
        }
    }
}

/// A hand on Dynamixel servos. Every fault that ends a session (a servo lost after retries, a
/// hardware error such as overload) stops the hand (torque off on every servo, with one sync
/// write that needs no reply) and returns [`HandError::Stopped`]. Dropping it switches the
/// torque off too.
pub struct ServoHand<B: Bus> {
    bus: B,
    config: HandConfig,
    models: Vec<ServoModel>,
    stopped: bool,
    clock: Arc<dyn Clock>,
}

impl<B: Bus> std::fmt::Debug for ServoHand<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServoHand")
            .field("config", &self.config)
            .field(
                "models",
                &self.models.iter().map(|m| m.name).collect::<Vec<_>>(),
            )
            .finish()
    }
}

impl<B: Bus> ServoHand<B> {
    /// Finds the servos (ping), checks their model and hardware status, and sets them up with
    /// torque off: operating mode and current limit. Call [`Hand::enable`] to hold.
    pub fn connect(mut bus: B, config: HandConfig) -> Result<Self, HandError> {
        if config.ids.is_empty() || config.names.len() != config.ids.len() {
            return Err(HandError::Invalid(format!(
                "{} servo IDs and {} joint names: need one name per ID",
                config.ids.len(),
                config.names.len()
            )));
        }
        if config.angle_limits.len() != config.ids.len() {
            return Err(HandError::Invalid("need one angle limit per servo".into()));
        }
        let mut models = Vec::new();
        let mut missing = Vec::new();
        let mut found = Vec::new();
        for &id in &config.ids {
            match bus.ping(id) {
                Ok(p) => {
                    found.push(id);
                    let model = match (config.model, ServoModel::from_model_number(p.model_number))
                    {
                        (Some(want), _) if want.model_number != p.model_number => {
                            return Err(HandError::WrongModel {
                                id,
                                model_number: p.model_number,
                                expected: want.name,
                                expected_number: want.model_number,
                            })
                        }
                        (Some(want), _) => want,
                        (None, Some(m)) => m,
                        (None, None) => {
                            return Err(HandError::WrongModel {
                                id,
                                model_number: p.model_number,
                                expected: "known model",
                                expected_number: 0,
                            })
                        }
                    };
                    models.push(model);
                }
                Err(HandError::Timeout { .. }) => missing.push(id),
                Err(e) => return Err(e),
            }
        }
        if !missing.is_empty() {
            return Err(HandError::Missing {
                ids: missing,
                found,
            });
        }
        let mut hand = ServoHand {
            bus,
            config,
            models,
            stopped: true,
            clock: Arc::new(RealTime),
        };
        let ids = hand.config.ids.clone();
        for &id in &ids {
            let hw = HardwareErrors(hand.bus.read(id, addr::HARDWARE_ERROR_STATUS, 1)?.data[0]);
            if !hw.is_empty() {
                return Err(HandError::Hardware { id, errors: hw });
            }
            hand.bus.write(id, addr::TORQUE_ENABLE, &[0])?;
            hand.bus.write(
                id,
                addr::OPERATING_MODE,
                &[hand.config.operating_mode as u8],
            )?;
            if let Some(limit) = hand.config.current_limit {
                hand.bus
                    .write(id, addr::CURRENT_LIMIT, &limit.to_le_bytes())?;
            }
        }
        Ok(hand)
    }

    /// The same hand on another clock ([`Hand::clock`]), e.g. the
    /// [`SimulatedClock`](crate::SimulatedClock) shared with a virtual hand in lockstep.
    pub fn with_clock(mut self, clock: Arc<dyn Clock>) -> Self {
        self.clock = clock;
        self
    }

    pub fn config(&self) -> &HandConfig {
        &self.config
    }

    /// The servo models found, per joint.
    pub fn models(&self) -> &[ServoModel] {
        &self.models
    }

    /// The bus, for requests this type does not make.
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// Torque off on every servo, in one sync write (no reply to wait for).
    fn torque_off(&mut self) -> Result<(), HandError> {
        let data: Vec<(u8, Vec<u8>)> = self.config.ids.iter().map(|&id| (id, vec![0])).collect();
        self.bus.sync_write(addr::TORQUE_ENABLE, &data)
    }

    /// Ends the session on a fault: torque off, and the fault (with any failure of torque off).
    fn fail(&mut self, cause: HandError) -> HandError {
        let torque_off = self.torque_off().err().map(Box::new);
        self.stopped = true;
        HandError::Stopped {
            cause: Box::new(cause),
            torque_off,
        }
    }

    /// After a reply with the alert bit: which hardware error it is.
    fn alert(&mut self, id: u8) -> HandError {
        match self.bus.read(id, addr::HARDWARE_ERROR_STATUS, 1) {
            Ok(r) => HandError::Hardware {
                id,
                errors: HardwareErrors(r.data[0]),
            },
            Err(e) => e,
        }
    }
}

impl<B: Bus> Hand for ServoHand<B> {
    fn joint_names(&self) -> &[String] {
        &self.config.names
    }

    fn read_state(&mut self) -> Result<HandState, HandError> {
        // Present current (126, 2 bytes), velocity (128, 4) and position (132, 4): one sync
        // read of 10 bytes from both servos.
        let replies = match self
            .bus
            .sync_read(&self.config.ids, addr::PRESENT_CURRENT, 10)
        {
            Ok(r) => r,
            Err(e) => return Err(self.fail(e)),
        };
        if let Some(r) = replies.iter().find(|r| r.alert) {
            let e = self.alert(r.id);
            return Err(self.fail(e));
        }
        let n = replies.len();
        let mut s = HandState {
            angles: Vec::with_capacity(n),
            torques: Vec::with_capacity(n),
            raw_positions: Vec::with_capacity(n),
            raw_currents: Vec::with_capacity(n),
        };
        for (r, model) in replies.iter().zip(&self.models) {
            let current = i16::from_le_bytes([r.data[0], r.data[1]]);
            let position = i32::from_le_bytes([r.data[6], r.data[7], r.data[8], r.data[9]]);
            s.angles.push(counts_to_rad(position));
            s.torques.push(model.torque_nm(current));
            s.raw_positions.push(position);
            s.raw_currents.push(current);
        }
        Ok(s)
    }

    fn command_angles(&mut self, angles: &[f64]) -> Result<(), HandError> {
        if angles.len() != self.config.ids.len() {
            return Err(HandError::Invalid(format!(
                "{} angles for {} joints",
                angles.len(),
                self.config.ids.len()
            )));
        }
        if angles.iter().any(|a| !a.is_finite()) {
            return Err(HandError::Invalid(format!(
                "non-finite angle in {angles:?}"
            )));
        }
        let data: Vec<(u8, Vec<u8>)> = self
            .config
            .ids
            .iter()
            .zip(angles)
            .zip(&self.config.angle_limits)
            .map(|((&id, &a), &(lo, hi))| {
                (id, rad_to_counts(a.clamp(lo, hi)).to_le_bytes().to_vec())
            })
            .collect();
        self.bus
            .sync_write(addr::GOAL_POSITION, &data)
            .map_err(|e| self.fail(e))
    }

    fn enable(&mut self) -> Result<(), HandError> {
        // Hold where the fingers are: goal = present position, then torque on.
        let state = self.read_state()?;
        let data: Vec<(u8, Vec<u8>)> = self
            .config
            .ids
            .iter()
            .zip(&state.raw_positions)
            .map(|(&id, p)| (id, p.to_le_bytes().to_vec()))
            .collect();
        self.bus
            .sync_write(addr::GOAL_POSITION, &data)
            .map_err(|e| self.fail(e))?;
        let ids = self.config.ids.clone();
        for id in ids {
            match self.bus.write(id, addr::TORQUE_ENABLE, &[1]) {
                Ok(false) => {}
                Ok(true) => {
                    let e = self.alert(id);
                    return Err(self.fail(e));
                }
                Err(e) => return Err(self.fail(e)),
            }
        }
        self.stopped = false;
        Ok(())
    }

    fn stop(&mut self) -> Result<(), HandError> {
        self.stopped = true;
        self.torque_off()
    }

    fn clock(&self) -> Arc<dyn Clock> {
        self.clock.clone()
    }
}

impl<B: Bus> Drop for ServoHand<B> {
    fn drop(&mut self) {
        if !self.stopped {
            let _ = self.torque_off();
        }
    }
}
