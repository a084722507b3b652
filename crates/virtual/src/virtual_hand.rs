//! A virtual OpenHand: two XM430 servos on a pseudo-terminal whose motion comes from the physics
//! simulator (`proprio-sim`), with an object between the fingers.
//!
//! The bus side is the responder of [`crate::virtual_servo`]: it answers Protocol 2.0 from the
//! servos' control tables (ping, read, write, sync and fast sync read, bulk read and write,
//! reg write and action, reboot; status packets with the alert bit; CRC; byte stuffing; status
//! return level), so that any client (proprio's [`proprio_hand::DxlBus`], ROBOTIS's Dynamixel SDK)
//! talks to it as to real servos. A second thread (in lockstep: the responder, before each read)
//! plays the servos' firmware and the world:
//!
//! * **Time**, in one of two ways ([`VirtualHandConfig::clock`]):
//!   - **Real time** (the default, `proprio virtual-hand`): the simulation is advanced by
//!     **wall-clock time** on its own thread (physics steps caught up about every millisecond,
//!     `speed` simulated seconds per second), not in lockstep with the client: the fingers keep
//!     moving between the client's reads as real ones do, so a client's control rate and timing
//!     jitter matter as they would on the hand. If the machine cannot keep up, simulated time
//!     falls behind (reported as [`Status::lag_s`]) rather than jumping.
//!   - **Lockstep** with a [`Clock`] shared with the client (a [`SimulatedClock`] that the
//!     session's [`ServoHand::with_clock`](proprio_hand::ServoHand::with_clock) sleeps on): no
//!     thread; the world moves only when the clock has, and only when a read is answered. The
//!     responder handles packets in the order they arrive, and before each instruction that
//!     reads (ping, read, sync/fast sync/bulk read) it steps the physics, one step at a time,
//!     up to the clock's time now. Writes only change the control tables. So a sync write
//!     (which gets no reply, and which the client may follow with a sleep at once) is always in
//!     the tables before the physics covers the time after it: the client sleeps after
//!     commanding and reads after sleeping, and the read is handled after the write. The
//!     client's work between a read and its write takes no simulated time, as on a
//!     simulated clock it does not. A test on this clock asserts on simulated time only, and
//!     runs as fast as the machine goes.
//! * **Servos**: goal position (116) writes set the simulated actuator's goal (counts, 2048 = 0
//!   rad = the open position where the tendon is just taut; closing is positive on both servos),
//!   clamped to the position limits (48, 52); torque enable (64) switches the actuator's
//!   position loop on (its profile starts from the present position) or off (the spool is
//!   back-driven freely by the finger springs: the fingers open). The current limit (38) and, in
//!   current-based position mode (11 = 5), the goal current (102) bound the motor torque; the
//!   current limit starts at the simulator's (1.2 A, as the OpenHand node sets it). Present
//!   position (132), velocity (128) and current (126) are the simulated actuator's, quantised,
//!   with the simulator's sensor noise; present current is 0 with torque off. Input voltage
//!   (144) reads 12.0 V, temperature (146) 30 °C, moving (122) whether the spool turns.
//! * **Overload**: a servo held at its current limit for 2 s sets its overload bit (address 70)
//!   and shuts down (torque off, alert bit in every status packet), as the firmware does.
//! * **The object and its reset**: the object hangs on the reset string (held still, as in the
//!   paper's set-up) at a random pose between the open fingers until both fingers hold it: both
//!   touching, both actuators pressing with ≥ 30 % of the simulator's grasp load threshold
//!   (0.383 N·m), and both goals still for 0.1 s, i.e. the client stopped closing (or after 3 s
//!   of pressing). Then the string goes slack and the fingers alone hold the object, as after
//!   the simulator's own grasp. When it drops (no
//!   contact for 0.3 s, or 2 cm below the fingertips) and both fingers are open again (spools
//!   within 0.1 rad of open), the string re-places it at a new random pose after `reset_delay`.
//! * **Faults** ([`FaultPlan`]): corrupt or dropped status packets with a probability, and a
//!   servo that reports overload or leaves the bus at a time counted from the end of the first
//!   grasp: the moment the fingers took the object from the string (the `grasped` event), so
//!   that a timed fault lands while the object is held, never during the close. (The session's
//!   grasp then re-tightens and settles for at most `--retighten` + `--settle`, 3 s by default:
//!   a fault at 3 s or later lands in the plan.) An empty hand counts from the first torque on.

use std::f64::consts::TAU;
use std::path::Path;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use proprio_hand::{Clock, SimulatedClock};
use proprio_sim::actuator::{Actuator, Registers};
use proprio_sim::hand::{object_shape, Hand as SimHand};
use proprio_sim::{ObjectSpec, SimConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::SharedShape;

use crate::virtual_servo::{State, SyncHook, VirtualServos};
use proprio_hand::servo::{addr, HardwareErrors, ServoModel, CENTRE_COUNT};

/// How long a servo may sit at its current limit before it reports overload (s).
pub const OVERLOAD_AFTER_S: f64 = 2.0;
/// The string lets go when both fingers touch the object, both actuators press with at least
/// this fraction of the grasp threshold, and both goals have stayed put for
/// [`RELEASE_STEADY_S`]: the client has stopped closing (as the simulator's own grasp releases
/// the object once both actuators hold at the threshold).
const RELEASE_FRACTION: f64 = 0.3;
const RELEASE_STEADY_S: f64 = 0.1;
/// ... or after pressing so for this long, whatever the goals do.
const RELEASE_HOLD_S: f64 = 3.0;
/// Spools within this of open (rad) count as an open hand, for the reset.
const OPEN_TOLERANCE: f64 = 0.1;
/// The most simulated time caught up in one pass (s): beyond it, simulated time falls behind.
const MAX_CATCH_UP_S: f64 = 0.1;

/// Faults to inject, parsed from `corrupt=P,drop=P,overload=ID@T,unplug=ID@T` (any subset;
/// `overload` and `unplug` may repeat; T in simulated seconds after the end of the first grasp,
/// when the fingers took the object from the string; with no object, after torque first on).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultPlan {
    /// Probability of a corrupt CRC in each status packet.
    pub corrupt: f64,
    /// Probability of each status packet being lost.
    pub drop: f64,
    /// Servo ID and time (s after the grasp) at which it reports overload (and shuts down).
    pub overload: Vec<(u8, f64)>,
    /// Servo ID and time (s after the grasp) at which it leaves the bus (unplugged: unpowered,
    /// torque off).
    pub unplug: Vec<(u8, f64)>,
}

impl FromStr for FaultPlan {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let mut f = FaultPlan::default();
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let (key, value) = item.split_once('=').ok_or_else(|| {
                format!("fault `{item}`: expected KEY=VALUE (corrupt=P, drop=P, overload=ID@T, unplug=ID@T)")
            })?;
            let prob = |v: &str| -> Result<f64, String> {
                match v.parse::<f64>() {
                    Ok(p) if (0.0..=1.0).contains(&p) => Ok(p),
                    _ => Err(format!("fault `{item}`: a probability in 0..1")),
                }
            };
            let at = |v: &str| -> Result<(u8, f64), String> {
                let (id, t) = v
                    .split_once('@')
                    .ok_or_else(|| format!("fault `{item}`: expected ID@SECONDS, e.g. 2@3.5"))?;
                let id = id
                    .parse::<u8>()
                    .map_err(|_| format!("fault `{item}`: servo ID `{id}` is not 0..=252"))?;
                let t = t
                    .trim_end_matches('s')
                    .parse::<f64>()
                    .ok()
                    .filter(|t| t.is_finite() && *t >= 0.0)
                    .ok_or_else(|| {
                        format!("fault `{item}`: time `{t}` is not a number of seconds")
                    })?;
                Ok((id, t))
            };
            match key.trim() {
                "corrupt" => f.corrupt = prob(value)?,
                "drop" => f.drop = prob(value)?,
                "overload" => f.overload.push(at(value)?),
                "unplug" => f.unplug.push(at(value)?),
                other => {
                    return Err(format!(
                        "unknown fault `{other}`: expected corrupt, drop, overload or unplug"
                    ))
                }
            }
        }
        Ok(f)
    }
}

/// What to simulate.
#[derive(Debug, Clone)]
pub struct VirtualHandConfig {
    /// The object between the fingers (`None`: an empty hand).
    pub object: Option<ObjectSpec>,
    /// Servo IDs of finger 1 and finger 2.
    pub ids: [u8; 2],
    /// The model the servos report (and whose units their registers use).
    pub model: ServoModel,
    pub sim: SimConfig,
    /// Seeds the object's start poses, the sensor noise and the fault draws.
    pub seed: u64,
    pub faults: FaultPlan,
    /// Simulated seconds per second of the clock (1 = real time).
    pub speed: f64,
    /// `None`: real time, the world on its own thread. `Some(clock)`: lockstep with the client
    /// on this clock (a [`SimulatedClock`] shared with the session's hand; see the
    /// [module documentation](self)).
    pub clock: Option<Arc<dyn Clock>>,
    /// Sensor noise on the present position and current (the simulator's `[sensor]` section).
    pub noise: bool,
    /// Seconds between a drop (with the hand open) and the object's re-placement.
    pub reset_delay: f64,
}

impl VirtualHandConfig {
    /// Servos 1 and 2 (XM430-W350) around `object`, real time, default simulator parameters.
    pub fn new(object: Option<ObjectSpec>) -> Self {
        VirtualHandConfig {
            object,
            ids: [1, 2],
            model: ServoModel::XM430_W350,
            sim: SimConfig::default(),
            seed: 0,
            faults: FaultPlan::default(),
            speed: 1.0,
            noise: true,
            reset_delay: 0.5,
            clock: None,
        }
    }

    /// The same in lockstep with `clock` (see [`VirtualHandConfig::clock`]).
    pub fn lockstep(mut self, clock: Arc<SimulatedClock>) -> Self {
        self.clock = Some(clock);
        self
    }
}

/// Where the object is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No object in this hand.
    Empty,
    /// Hanging on the reset string between the fingers, waiting for a grasp.
    Placed,
    /// Held by the fingers alone.
    Held,
    /// Fallen; re-placed once the hand is open.
    Dropped,
}

impl Phase {
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::Empty => "empty",
            Phase::Placed => "placed",
            Phase::Held => "held",
            Phase::Dropped => "dropped",
        }
    }
}

/// A snapshot of the virtual hand.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// Simulated time (s).
    pub sim_time: f64,
    /// How far simulated time is behind `speed` × wall-clock time (s): the machine's lag (0 in
    /// lockstep).
    pub lag_s: f64,
    pub phase: Phase,
    /// Object pose (x, y m, yaw rad) in the palm frame.
    pub object_pose: Option<[f64; 3]>,
    /// Whether the object touches finger 1, finger 2.
    pub touches: [bool; 2],
    /// Spool angles (rad, 0 = open) and motor torques (N·m).
    pub angles: [f64; 2],
    pub torques: [f64; 2],
    pub torque_on: [bool; 2],
    /// Times the object was re-placed.
    pub resets: usize,
}

/// Something that happened in the simulated world, with its simulated time.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub time: f64,
    pub message: String,
}

struct Shared {
    status: Mutex<Status>,
    events: Mutex<Vec<Event>>,
}

/// The virtual hand: servos on a pseudo-terminal and the simulator thread, until dropped.
pub struct VirtualHand {
    servos: VirtualServos,
    shared: Arc<Shared>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for VirtualHand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VirtualHand")
            .field("path", &self.path())
            .field("status", &self.status())
            .finish()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl VirtualHand {
    /// Starts the servos and the simulation.
    pub fn spawn(cfg: VirtualHandConfig) -> std::io::Result<VirtualHand> {
        let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
        cfg.sim.validate().map_err(|e| bad(e.to_string()))?;
        if cfg.ids[0] == cfg.ids[1] {
            return Err(bad(format!(
                "the two servos need different IDs, not {:?}",
                cfg.ids
            )));
        }
        if !(cfg.speed.is_finite() && cfg.speed > 0.0) {
            return Err(bad(format!("speed {} must be positive", cfg.speed)));
        }
        let mut state = State::new(&cfg.ids, cfg.model, false, cfg.seed);
        state.faults.corrupt_probability = cfg.faults.corrupt;
        state.faults.drop_probability = cfg.faults.drop;
        let regs = Registers::from_config(&cfg.sim.actuator);
        let limit_units = (cfg.sim.actuator.current_limit / regs.current_per_count).round() as u16;
        for t in state.servos.values_mut() {
            t.set(addr::CURRENT_LIMIT, &limit_units.to_le_bytes());
            t.set(addr::GOAL_CURRENT, &(limit_units as i16).to_le_bytes());
            t.set(PRESENT_INPUT_VOLTAGE, &120u16.to_le_bytes());
            t.set(PRESENT_TEMPERATURE, &[30]);
        }
        let lockstep = cfg.clock.clone();
        let mut world = World::new(cfg);
        let shared = Arc::new(Shared {
            status: Mutex::new(world.status(0.0)),
            events: Mutex::new(Vec::new()),
        });
        if let Some(pose) = world.hand.object_pose() {
            world.event(format!(
                "object `{}` placed at x {:+.1} mm, y {:+.1} mm, yaw {:+.0}°",
                world.object_name(),
                pose[0] * 1e3,
                pose[1] * 1e3,
                pose[2].to_degrees()
            ));
        }
        let stop = Arc::new(AtomicBool::new(false));
        if let Some(clock) = lockstep {
            let hook_shared = shared.clone();
            let start = clock.now();
            let sim0 = world.hand.time;
            let speed = world.cfg.speed;
            state.sync = Some(SyncHook(Box::new(move |bus: &mut State| {
                let target = sim0 + (clock.now() - start).as_secs_f64() * speed;
                world.advance_to(bus, target, &hook_shared);
            })));
            let servos = VirtualServos::spawn_state(state)?;
            return Ok(VirtualHand {
                servos,
                shared,
                stop,
                thread: None,
            });
        }
        let servos = VirtualServos::spawn_state(state)?;
        let thread = {
            let (bus, shared, stop) = (servos.shared(), shared.clone(), stop.clone());
            std::thread::Builder::new()
                .name("virtual-hand-sim".into())
                .spawn(move || world.run(&bus, &shared, &stop))?
        };
        Ok(VirtualHand {
            servos,
            shared,
            stop,
            thread: Some(thread),
        })
    }

    /// The client side's device path (`/dev/pts/N`).
    pub fn path(&self) -> &Path {
        self.servos.path()
    }

    /// The servos' bus, for fault switches and inspecting control tables.
    pub fn servos(&self) -> &VirtualServos {
        &self.servos
    }

    /// The world now. (In lockstep, as of the last read answered: [`VirtualHand::catch_up`]
    /// first to see it at the clock's time.)
    pub fn status(&self) -> Status {
        lock(&self.shared.status).clone()
    }

    /// In lockstep, steps the world to the clock's time now (as every read does); in real time,
    /// nothing.
    pub fn catch_up(&self) {
        self.servos.catch_up()
    }

    /// Events since the last call (object placed, grasped, dropped, faults injected).
    pub fn take_events(&self) -> Vec<Event> {
        std::mem::take(&mut lock(&self.shared.events))
    }
}

impl Drop for VirtualHand {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Present Input Voltage (2 bytes, 0.1 V) and Present Temperature (1 byte, °C).
const PRESENT_INPUT_VOLTAGE: u16 = 144;
const PRESENT_TEMPERATURE: u16 = 146;
/// Moving (1 byte).
const MOVING: u16 = 122;

/// What the firmware reads from one servo's control table each pass.
#[derive(Debug, Clone, Copy)]
struct Command {
    present: bool,
    torque: bool,
    goal: i32,
    min_pos: i32,
    max_pos: i32,
    limit_units: u16,
}

/// The simulated world and the servos' firmware state.
struct World {
    cfg: VirtualHandConfig,
    regs: Registers,
    hand: SimHand,
    shape: Option<SharedShape>,
    rng: ChaCha8Rng,
    noise: ChaCha8Rng,
    phase: Phase,
    /// Seconds without contact while held; seconds of slow-release pressing while placed.
    no_contact: f64,
    pressing: f64,
    /// Seconds since either goal last changed, and the goals then.
    steady: f64,
    last_goals: [i32; 2],
    dropped_at: f64,
    resets: usize,
    torque_on: [bool; 2],
    limit_units: [u16; 2],
    at_limit: [f64; 2],
    /// When the timed faults' clock started: the first grasp (the first torque on for an empty
    /// hand).
    faults_from: Option<f64>,
    overloads: Vec<(u8, f64)>,
    unplugs: Vec<(u8, f64)>,
    events: Vec<Event>,
}

fn normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

impl World {
    fn new(cfg: VirtualHandConfig) -> World {
        let regs = Registers::from_config(&cfg.sim.actuator);
        let limit = (cfg.sim.actuator.current_limit / regs.current_per_count).round() as u16;
        let mut w = World {
            regs,
            hand: SimHand::new(&cfg.sim),
            shape: cfg.object.as_ref().map(object_shape),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            noise: ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x6e6f_6973_6500),
            phase: Phase::Empty,
            no_contact: 0.0,
            pressing: 0.0,
            steady: 0.0,
            last_goals: [CENTRE_COUNT; 2],
            dropped_at: 0.0,
            resets: 0,
            torque_on: [false; 2],
            limit_units: [limit; 2],
            at_limit: [0.0; 2],
            faults_from: None,
            overloads: cfg.faults.overload.clone(),
            unplugs: cfg.faults.unplug.clone(),
            events: Vec::new(),
            cfg,
        };
        w.place_object();
        w
    }

    fn object_name(&self) -> &str {
        self.cfg.object.as_ref().map_or("", |o| o.name.as_str())
    }

    fn event(&mut self, message: String) {
        self.events.push(Event {
            time: self.hand.time,
            message,
        });
    }

    /// A fresh world with the object on the string at a random pose; the actuators keep their
    /// state (the hand is open when this runs).
    fn place_object(&mut self) {
        let Some(shape) = self.shape.clone() else {
            self.phase = Phase::Empty;
            return;
        };
        let g = &self.cfg.sim.grasp;
        let pose = [
            self.rng.random_range(-g.start_x..=g.start_x),
            g.start_y + self.rng.random_range(-g.start_y_jitter..=g.start_y_jitter),
            self.rng
                .random_range(-std::f64::consts::PI..std::f64::consts::PI),
        ];
        let mut hand = SimHand::new(&self.cfg.sim);
        hand.actuators = self.hand.actuators.clone();
        hand.time = self.hand.time;
        hand.insert_object(shape, pose);
        self.hand = hand;
        self.phase = Phase::Placed;
        self.no_contact = 0.0;
        self.pressing = 0.0;
        self.steady = 0.0;
    }

    fn status(&self, lag: f64) -> Status {
        Status {
            sim_time: self.hand.time,
            lag_s: lag,
            phase: self.phase,
            object_pose: self.hand.object_pose(),
            touches: [self.hand.object_touches(0), self.hand.object_touches(1)],
            angles: [self.hand.actuators[0].theta, self.hand.actuators[1].theta],
            torques: [self.hand.actuators[0].torque, self.hand.actuators[1].torque],
            torque_on: self.torque_on,
            resets: self.resets,
        }
    }

    /// The firmware's view of the control tables; applies the timed faults.
    fn read_tables(&mut self, bus: &mut State) -> [Command; 2] {
        let now = self.hand.time;
        if let Some(t0) = self.faults_from {
            let due = |list: &mut Vec<(u8, f64)>| -> Vec<u8> {
                let (now_due, later): (Vec<_>, Vec<_>) =
                    list.drain(..).partition(|&(_, t)| now - t0 >= t);
                *list = later;
                now_due.into_iter().map(|(id, _)| id).collect()
            };
            for id in due(&mut self.overloads) {
                if let Some(t) = bus.servos.get_mut(&id) {
                    t.set_hardware_errors(t.hardware_errors().0 | HardwareErrors::OVERLOAD);
                    self.event(format!("fault: servo {id} reports overload (injected)"));
                }
            }
            for id in due(&mut self.unplugs) {
                if bus.servos.remove(&id).is_some() {
                    self.event(format!("fault: servo {id} unplugged (injected)"));
                }
            }
        }
        self.cfg.ids.map(|id| match bus.servos.get(&id) {
            Some(t) => {
                let mode = t.memory[addr::OPERATING_MODE as usize];
                let limit = t.u16_at(addr::CURRENT_LIMIT);
                let goal_current = (t.u16_at(addr::GOAL_CURRENT) as i16).unsigned_abs();
                Command {
                    present: true,
                    torque: t.torque_enabled(),
                    goal: t.goal_position(),
                    min_pos: t.i32_at(addr::MIN_POSITION_LIMIT),
                    max_pos: t.i32_at(addr::MAX_POSITION_LIMIT),
                    limit_units: if mode == 5 {
                        limit.min(goal_current)
                    } else {
                        limit
                    },
                }
            }
            None => Command {
                present: false,
                torque: false,
                goal: 0,
                min_pos: 0,
                max_pos: 0,
                limit_units: self.limit_units[0],
            },
        })
    }

    /// Applies the commands to the simulated actuators.
    fn apply(&mut self, cmds: &[Command; 2]) {
        let goals = [cmds[0].goal, cmds[1].goal];
        if goals != self.last_goals {
            self.last_goals = goals;
            self.steady = 0.0;
        }
        for (i, c) in cmds.iter().enumerate() {
            let on = c.present && c.torque;
            if on && !self.torque_on[i] {
                let a = &mut self.hand.actuators[i];
                a.profile = a.theta;
                if self.phase == Phase::Empty {
                    self.faults_from.get_or_insert(self.hand.time);
                }
            }
            self.torque_on[i] = on;
            if c.present && c.limit_units != self.limit_units[i] {
                self.limit_units[i] = c.limit_units;
                let mut section = self.cfg.sim.actuator.clone();
                section.current_limit = c.limit_units as f64 * self.regs.current_per_count;
                let old = &self.hand.actuators[i];
                let mut a = Actuator::new(&section);
                (a.theta, a.omega, a.goal, a.profile, a.torque) =
                    (old.theta, old.omega, old.goal, old.profile, old.torque);
                self.hand.actuators[i] = a;
            }
            if on {
                let goal = c
                    .goal
                    .clamp(c.min_pos.min(c.max_pos), c.max_pos.max(c.min_pos));
                self.hand.actuators[i].goal = self.regs.counts_to_rad((goal - CENTRE_COUNT) as i64);
            }
        }
    }

    /// One physics step; an actuator with torque off is back-driven freely (its spool pays out
    /// whatever the tendon pulls, so the finger springs open the finger).
    fn step(&mut self) {
        let rs = self.cfg.sim.tendon.spool_radius;
        for i in 0..2 {
            if !self.torque_on[i] {
                let (e, _) = self.hand.tendon_stretch(i);
                let a = &mut self.hand.actuators[i];
                if e > 0.0 {
                    a.theta -= e / rs;
                }
                a.omega = 0.0;
                a.goal = a.theta;
                a.profile = a.theta;
            }
        }
        self.hand.step();
        for i in 0..2 {
            if !self.torque_on[i] {
                self.hand.actuators[i].torque = 0.0;
            }
        }
    }

    /// The object's life: the string lets go on a grasp, a drop is noticed, the string re-places
    /// it once the hand is open.
    fn update_phase(&mut self, dt: f64) {
        self.steady += dt;
        let threshold = self.cfg.sim.grasp.load_threshold * self.regs.torque_constant;
        let touches = [self.hand.object_touches(0), self.hand.object_touches(1)];
        let torques = [self.hand.actuators[0].torque, self.hand.actuators[1].torque];
        match self.phase {
            Phase::Empty => {}
            Phase::Placed => {
                let pressing = touches[0]
                    && touches[1]
                    && torques.iter().all(|&t| t >= RELEASE_FRACTION * threshold);
                if pressing {
                    self.pressing += dt;
                } else {
                    self.pressing = 0.0;
                }
                if pressing && self.steady >= RELEASE_STEADY_S || self.pressing >= RELEASE_HOLD_S {
                    self.hand.release_object();
                    self.phase = Phase::Held;
                    self.faults_from.get_or_insert(self.hand.time);
                    self.no_contact = 0.0;
                    self.event(format!(
                        "grasped: the string lets go (loads {:.2}, {:.2} N·m)",
                        torques[0], torques[1]
                    ));
                }
            }
            Phase::Held => {
                if touches[0] || touches[1] {
                    self.no_contact = 0.0;
                } else {
                    self.no_contact += dt;
                }
                let e = &self.cfg.sim.episode;
                let below = self
                    .hand
                    .object_pose()
                    .is_some_and(|p| p[1] < self.hand.lowest_tip() - e.drop_below_tips);
                if self.no_contact >= e.drop_no_contact_time || below {
                    self.phase = Phase::Dropped;
                    self.dropped_at = self.hand.time;
                    self.event("dropped: the object fell from the fingers".into());
                }
            }
            Phase::Dropped => {
                let open = self.hand.actuators.iter().all(|a| a.theta < OPEN_TOLERANCE);
                if open && self.hand.time - self.dropped_at >= self.cfg.reset_delay {
                    self.resets += 1;
                    self.place_object();
                    let pose = self.hand.object_pose().unwrap_or([0.0; 3]);
                    self.event(format!(
                        "reset: object `{}` re-placed at x {:+.1} mm, y {:+.1} mm, yaw {:+.0}°",
                        self.object_name(),
                        pose[0] * 1e3,
                        pose[1] * 1e3,
                        pose[2].to_degrees()
                    ));
                }
            }
        }
    }

    /// Writes the present values into the control tables; the firmware's overload detection.
    fn write_tables(&mut self, bus: &mut State, dt: f64) {
        let s = &self.cfg.sim.sensor;
        let regs = self.regs;
        for i in 0..2 {
            let Some(t) = bus.servos.get_mut(&self.cfg.ids[i]) else {
                continue;
            };
            let a = &self.hand.actuators[i];
            let (pn, cn) = if self.cfg.noise {
                (
                    s.position_noise_counts * normal(&mut self.noise),
                    s.current_noise_counts * normal(&mut self.noise),
                )
            } else {
                (0.0, 0.0)
            };
            let pos =
                CENTRE_COUNT as i64 + (regs.rad_to_counts(a.theta) as f64 + pn).round() as i64;
            t.set_present_position(pos.clamp(i32::MIN as i64, i32::MAX as i64) as i32);
            let limit = self.limit_units[i] as f64;
            let current = if self.torque_on[i] {
                (a.torque / regs.torque_constant / regs.current_per_count + cn)
                    .round()
                    .clamp(-limit, limit) as i16
            } else {
                0
            };
            t.set(addr::PRESENT_CURRENT, &current.to_le_bytes());
            let velocity = (a.omega * 60.0 / TAU / 0.229).round() as i32;
            t.set(addr::PRESENT_VELOCITY, &velocity.to_le_bytes());
            t.set(MOVING, &[(a.omega.abs() > 0.05) as u8]);
            // Overload: held at the current limit (the motor torque saturated) for too long.
            let saturated =
                a.torque.abs() >= 0.999 * limit * regs.current_per_count * regs.torque_constant;
            if self.torque_on[i] && saturated {
                self.at_limit[i] += dt;
            } else {
                self.at_limit[i] = 0.0;
            }
            if self.at_limit[i] >= OVERLOAD_AFTER_S && !t.hardware_errors().overload() {
                t.set_hardware_errors(t.hardware_errors().0 | HardwareErrors::OVERLOAD);
                let id = self.cfg.ids[i];
                self.events.push(Event {
                    time: self.hand.time,
                    message: format!(
                        "servo {id}: overload (at its current limit for {OVERLOAD_AFTER_S} s): shut down"
                    ),
                });
            }
        }
    }

    /// Lockstep: physics steps, each with the firmware's pass (read commands, step, the object's
    /// life, write readings), up to simulated time `target`; then the status.
    fn advance_to(&mut self, bus: &mut State, target: f64, shared: &Shared) {
        let dt = self.cfg.sim.sim.dt;
        let mut moved = false;
        // (a hair of slack: the clock's time is a sum of periods, the simulator's of steps)
        while self.hand.time + dt <= target + 1e-9 {
            let cmds = self.read_tables(bus);
            self.apply(&cmds);
            self.step();
            self.update_phase(dt);
            self.write_tables(bus, dt);
            moved = true;
        }
        if moved {
            *lock(&shared.status) = self.status(0.0);
            if !self.events.is_empty() {
                lock(&shared.events).append(&mut self.events);
            }
        }
    }

    /// The firmware loop in real time: read commands, catch the physics up with the clock,
    /// write readings.
    fn run(mut self, bus: &Arc<Mutex<State>>, shared: &Shared, stop: &AtomicBool) {
        let dt = self.cfg.sim.sim.dt;
        let start = Instant::now();
        let sim0 = self.hand.time;
        let mut behind = 0.0; // simulated time given up when the machine could not keep up
        while !stop.load(Ordering::SeqCst) {
            let cmds = {
                let mut b = lock(bus);
                self.read_tables(&mut b)
            };
            self.apply(&cmds);
            let target = sim0 + start.elapsed().as_secs_f64() * self.cfg.speed - behind;
            let mut elapsed = 0.0;
            while self.hand.time + dt <= target {
                if elapsed >= MAX_CATCH_UP_S {
                    behind += target - self.hand.time;
                    break;
                }
                self.step();
                elapsed += dt;
            }
            if elapsed > 0.0 {
                self.update_phase(elapsed);
                {
                    let mut b = lock(bus);
                    self.write_tables(&mut b, elapsed);
                }
                *lock(&shared.status) = self.status(behind);
                if !self.events.is_empty() {
                    lock(&shared.events).append(&mut self.events);
                }
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_plans_parse() {
        let f: FaultPlan = "corrupt=0.05, drop=0.1,overload=2@3.5,unplug=1@4s"
            .parse()
            .unwrap();
        assert_eq!(
            f,
            FaultPlan {
                corrupt: 0.05,
                drop: 0.1,
                overload: vec![(2, 3.5)],
                unplug: vec![(1, 4.0)],
            }
        );
        assert_eq!("".parse::<FaultPlan>().unwrap(), FaultPlan::default());
        for bad in ["corrupt=2", "overload=2", "unplug=x@1", "smoke=1", "drop"] {
            assert!(bad.parse::<FaultPlan>().is_err(), "{bad}");
        }
    }
}
