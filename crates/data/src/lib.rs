//! The data model of proprio: what a kinesthetic recording *is*, independent of where it came from.
//!
//! * [`Episode`]: one grasp-and-manipulate run of the hand on one object: a label, optional
//!   metadata (plan, session, category, why it ended: [`EndReason`]) and a sequence of states.
//! * [`Channel`] and [`Role`]: each column of a state has a role, `angle`, `torque`, `action`,
//!   `signal` (a generic channel, e.g. benchmark data) or `truth` (simulator ground truth, never a
//!   feature).
//! * [`Dataset`]: episodes sharing one channel list, plus the class list.
//! * [`Windows`]: the paper's length-`w` sequences `S_w` (§II-C), the input of every classifier.
//! * [`io`]: readers (CSV/gzip, UEA `.ts`, Parquet; ROS 2 bags behind the `rosbag` feature) and
//!   the native Parquet writer.
//! * [`openhand`]: the columns of the real OpenHand recordings, and where their shared copy is.
//! * [`grasp`]: the grasp procedure (close to a load, re-tighten, settle), one tick at a time;
//!   the simulator and the real hand's session both drive it.
//! * [`plan`]: action plans (random primitives, plans read from CSV or a dataset) and
//!   [`plan::PlanSource`], where each episode's plan comes from (simulator and hand alike).
//!
//! ```
//! use proprio_data::{Channel, Dataset, Episode, Role, Windows};
//! let channels = vec![Channel::new("pos", Role::Angle), Channel::new("load", Role::Torque)];
//! let ep = Episode::new("e0", "circle", 2, vec![0.0, 0.0, 0.1, 5.0, 0.2, 9.0]);
//! let ds = Dataset::new(channels, vec![ep]).unwrap();
//! assert_eq!(ds.classes, vec!["circle".to_string()]);
//! assert_eq!(ds.episodes[0].len(), 3);
//! let w = Windows::from_episode(&ds.episodes[0], 2, 1, 0, 0);
//! assert_eq!(w.len(), 2); // z - w + 1 windows
//! ```

mod dataset;
mod episode;
mod error;
pub mod grasp;
pub mod io;
pub mod openhand;
pub mod plan;
mod window;

pub use dataset::Dataset;
pub use episode::{joint_channels, Channel, EndReason, Episode, Role};
pub use error::DataError;
pub use window::Windows;
