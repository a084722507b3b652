//! # proprio-virtual: the OpenHand without hardware
//!
//! The device side of the servos, for testing `proprio-hand` (and any Protocol 2.0 client, e.g.
//! ROBOTIS's Dynamixel SDK) end to end over a serial port:
//!
//! * [`virtual_servo`]: servos answering on a pseudo-terminal from their control tables, with
//!   fault injection (corrupt CRC, dropped replies, missing servo, hardware error bits); their
//!   packets are [`proprio_hand::packet`]'s, their registers [`proprio_hand::servo`]'s.
//! * [`virtual_hand`]: the same responder with the physics simulator (`proprio-sim`) moving
//!   the two servos and an object between the fingers, re-placed after every drop: in real
//!   time (`proprio virtual-hand`), or in lockstep with a client on a simulated clock
//!   ([`proprio_hand::SimulatedClock`], for tests in simulated time). Every register write
//!   the servos receive is logged ([`VirtualServos::take_writes`]), for safety tests on the
//!   wire.
//!
//! ```no_run
//! use proprio_hand::{BusConfig, DxlBus, HandConfig, ServoHand};
//! use proprio_virtual::{VirtualHand, VirtualHandConfig};
//! let object = proprio_sim::select_objects("cyl30")?.pop();
//! let virt = VirtualHand::spawn(VirtualHandConfig::new(object))?;
//! let bus = DxlBus::open(virt.path(), 57600, BusConfig::default())?;
//! let hand = ServoHand::connect(bus, HandConfig::openhand([1, 2]))?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! In simulated time, the session's hand and the virtual hand share one clock:
//!
//! ```no_run
//! use std::sync::Arc;
//! use proprio_hand::{BusConfig, DxlBus, HandConfig, ServoHand, SimulatedClock};
//! use proprio_virtual::{VirtualHand, VirtualHandConfig};
//! let clock = Arc::new(SimulatedClock::new());
//! let object = proprio_sim::select_objects("cyl30")?.pop();
//! let virt = VirtualHand::spawn(VirtualHandConfig::new(object).lockstep(clock.clone()))?;
//! let bus = DxlBus::open(virt.path(), 57600, BusConfig::default())?;
//! let hand = ServoHand::connect(bus, HandConfig::openhand([1, 2]))?.with_clock(clock);
//! // proprio_hand::session's loops on `hand` now sleep on the simulated clock
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod virtual_hand;
pub mod virtual_servo;

pub use virtual_hand::{FaultPlan, VirtualHand, VirtualHandConfig};
pub use virtual_servo::VirtualServos;
