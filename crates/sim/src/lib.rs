//! # proprio-sim: kinesthetic episodes without hardware
//!
//! A planar rigid-body simulator (rapier2d) of a two-finger underactuated tendon hand, the Yale
//! OpenHand Model-O of the paper, with two Dynamixel XM430-W350 actuators. The grasped object's
//! shape reaches the actuator signals only through contact, finger compliance and the tendons:
//! nothing writes class-dependent signals.
//!
//! * [`config`]: every parameter, with its source, in one TOML file (embedded defaults).
//! * [`actuator`]: XM430 position-mode dynamics and register conversions.
//! * [`hand`]: the fingers, springs, tendons and the rapier world.
//! * [`objects`]: object outlines and catalogues (paper, generalization, OpenHand, JSON).
//! * [`plan`]: action plans, re-exported from [`proprio_data::plan`], and the conversion of a
//!   recording's actions to radians.
//! * [`episode`]: grasp, manipulate, detect drops, record one episode.
//! * [`generate`]: many episodes in parallel into a [`proprio_data::Dataset`].
//! * [`replay`]: recorded episodes run again on the simulated hand, in the recording's units.
//! * [`fidelity`]: how far a replay is from its recording, step by step (NRMSE per channel).
//! * [`calibrate`]: fitting the `[CAL]` parameters to the recordings (CMA-ES).
//! * [`render`]: pictures of episodes (the hand, its tendons and the object over chosen steps).

pub mod actuator;
pub mod calibrate;
pub mod config;
pub mod episode;
pub mod fidelity;
pub mod generate;
pub mod hand;
pub mod objects;
pub mod plan;
pub mod render;
pub mod replay;

pub use actuator::{Actuator, Registers};
pub use config::{FingerJoints, SimConfig};
pub use episode::{run_episode, EndReason, EpisodeOptions, SimEpisode};
pub use generate::{channels, simulate, SimOptions, Summary};
pub use hand::Hand;
pub use objects::{
    generalization_objects, objects_from_json, openhand_objects, paper_objects, select_objects,
    ObjectSpec,
};
pub use plan::{ActionPlan, PlanParams, PlanSource};

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("configuration: {0}")]
    Config(String),
    #[error("object: {0}")]
    Object(String),
    #[error("action plan: {0}")]
    Plan(String),
    #[error("replay: {0}")]
    Replay(String),
    #[error("fidelity: {0}")]
    Fidelity(String),
    #[error("calibration: {0}")]
    Calibration(String),
    #[error("render: {0}")]
    Render(String),
    #[error("data: {0}")]
    Data(#[from] proprio_data::DataError),
}
