//! The hand side of proprio: talking to a Yale OpenHand's Dynamixel servos and running the
//! paper's sessions on it (its ROS 2 recordings are read by `proprio_data::io::rosbag`). No
//! simulator here: the virtual servos and the simulator-driven virtual hand that test all this
//! without hardware are `proprio-virtual`'s.
//!
//! * [`servo`]: control table addresses (X series / MX(2.0), Protocol 2.0), servo models and
//!   the conversion of counts to radians and of current to N·m.
//! * [`bus`]: the [`Bus`] trait (ping, read, write, sync read, sync write by servo ID) and
//!   [`DxlBus`], on a serial port through the `dynamixel2` crate, with timeouts and retries.
//! * [`hand`]: the [`Hand`] trait (read angles and torques, command angles, enable, stop) and
//!   [`ServoHand`] on any [`Bus`]: a servo lost or a hardware error (overload) stops the hand,
//!   torque off, with a clear [`HandError`].
//! * [`packet`]: Protocol 2.0 packets (CRC-16, byte stuffing, parsing), written from the
//!   e-manual, independently of `dynamixel2`; `proprio-virtual` answers with it as the servos'
//!   device side.
//! * [`clock`]: the [`Clock`] the loops take their time from: [`RealTime`] (the default, the
//!   CLI's) or a [`SimulatedClock`] for tests in simulated time (a hand gives its clock:
//!   [`Hand::clock`], [`ServoHand::with_clock`]).
//! * [`session`]: grasp to a load threshold, a fixed-rate action plan loop with safety limits
//!   and timing statistics, release; [`live`]: that loop feeding a streaming recognizer;
//!   [`record`]: the collection loop appending episodes to a Parquet dataset. Their action
//!   plans ([`ActionPlan`], [`PlanSource`]) are [`proprio_data::plan`]'s, and so is how an
//!   episode ends ([`EndReason`], its `end_reason` metadata).
//!
//! ```no_run
//! use proprio_hand::{BusConfig, DxlBus, Hand, HandConfig, ServoHand};
//! let bus = DxlBus::open("/dev/ttyUSB0", 57600, BusConfig::default())?;
//! let mut hand = ServoHand::connect(bus, HandConfig::openhand([1, 2]))?;
//! hand.enable()?;
//! let s = hand.read_state()?;
//! println!("angles {:?} rad, torques {:?} N·m", s.angles, s.torques);
//! hand.command_angles(&[0.5, 0.5])?;
//! hand.stop()?;
//! # Ok::<(), proprio_hand::HandError>(())
//! ```

pub mod bus;
pub mod clock;
mod error;
pub mod hand;
pub mod live;
pub mod packet;
pub mod record;
pub mod servo;
pub mod session;

pub use bus::{Bus, BusConfig, DxlBus, PingInfo, Reply};
pub use clock::{Clock, RealTime, SimulatedClock};
pub use error::HandError;
pub use hand::{Hand, HandConfig, HandState, ServoHand};
pub use live::{run_live, LiveOptions, LiveReport, LiveStep};
pub use proprio_data::plan::{ActionPlan, PlanSource};
pub use proprio_data::EndReason;
pub use record::{record, RecordEvent, RecordOptions, RecordReport};
pub use servo::{HardwareErrors, OperatingMode, ServoModel};
pub use session::{GraspProcedure, LoopConfig, Safety, SessionError, TimingReport};
