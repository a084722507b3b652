//! The OpenHand recordings (Yale OpenHand Model-O on Dynamixel XM430 servos; README in
//! `shared/data/openhand/`): the names of their columns, and the copy beside this checkout.
//! Readers, the replay and the experiments name these columns through here only.

use std::path::PathBuf;

use crate::io::CsvColumns;

/// Episode id column.
pub const EPISODE: &str = "episode";
/// Object label column.
pub const LABEL: &str = "object";
/// Action plan column (constant within an episode), the group of cross-validation by plan.
pub const PLAN: &str = "plan";
/// Normalised actuator positions.
pub const ANGLES: [&str; 2] = ["actuator_pos_1", "actuator_pos_2"];
/// Present Load (signed counts).
pub const TORQUES: [&str; 2] = ["actuator_load_1", "actuator_load_2"];
/// Commanded change of each actuator at each step.
pub const ACTIONS: [&str; 2] = ["action_1", "action_2"];
/// Goal positions sent to the servos.
pub const TARGETS: [&str; 2] = ["target_pos_1", "target_pos_2"];
/// Object pose from the camera: x, y (m) and yaw (rad).
pub const POSE: [&str; 3] = ["object_x_m", "object_y_m", "object_yaw_rad"];
/// Fingertip force readings.
pub const TIPS: [&str; 2] = ["tip_force_1", "tip_force_2"];
/// Time stamp of each step (s).
pub const TIME: &str = "time_s";

/// The columns of a recognition dataset: episode, label, angles, torques, actions, the plan
/// as metadata, and the targets, time, pose and tip forces as truth channels (never features;
/// a replay on the simulator reads them).
pub fn columns() -> CsvColumns {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    CsvColumns {
        episode: Some(EPISODE.into()),
        label: Some(LABEL.into()),
        angles: s(&ANGLES),
        torques: s(&TORQUES),
        actions: s(&ACTIONS),
        signals: Vec::new(),
        truth: TARGETS
            .iter()
            .chain(&[TIME])
            .chain(&POSE)
            .chain(&TIPS)
            .map(|x| x.to_string())
            .collect(),
        groups: vec![PLAN.into()],
        order: None,
    }
}

/// `train.csv.gz` of the shared data folder beside the checkout this crate was built from
/// (`<checkout>/../shared/data/openhand/`), when it is there. Never a path relative to the
/// working directory.
pub fn shared_copy() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/openhand/train.csv.gz");
    p.is_file().then_some(p)
}
