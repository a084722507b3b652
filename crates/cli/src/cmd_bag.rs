//! ROS 2 bag input for `convert` (`.mcap`, or a rosbag2 directory: [`read_bag`] when [`is_bag`]
//! says the input is one). The reading is `proprio_data::io::rosbag`'s.

use std::path::Path;

use anyhow::{bail, Context, Result};
use proprio_data::io::rosbag::{self, BagOptions};
use proprio_data::Dataset;

/// How to read a ROS 2 bag.
#[derive(clap::Args, Debug, Clone, Default)]
#[command(next_help_heading = "ROS 2 bags (.mcap files or rosbag2 directories)")]
pub struct BagArgs {
    /// Object label of the bag's episodes (required for a bag)
    #[arg(long, value_name = "NAME")]
    pub label: Option<String>,
    /// sensor_msgs/JointState topic (without it, the OpenHand node's /gripper/pos and
    /// /gripper/load are read)
    #[arg(long, default_value = "/joint_states", value_name = "TOPIC")]
    pub topic: String,
    /// Joints to keep, in order (default: all joints of the first message)
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub joints: Vec<String>,
    /// Start a new episode where the recording pauses longer than S seconds
    #[arg(long, value_name = "S")]
    pub gap_s: Option<f64>,
}

impl BagArgs {
    pub fn options(&self) -> Result<BagOptions> {
        let Some(label) = self.label.clone() else {
            bail!("a ROS bag holds no labels: give the object with --label NAME");
        };
        Ok(BagOptions {
            label,
            topic: self.topic.clone(),
            joints: self.joints.clone(),
            gap_s: self.gap_s,
        })
    }
}

/// Whether `path` is a ROS 2 bag: a `.mcap` file, or a directory with `metadata.yaml`.
pub fn is_bag(path: &Path) -> bool {
    rosbag::is_bag(path)
}

/// Reads a ROS 2 bag into a dataset: one episode, or one per stretch between pauses.
pub fn read_bag(path: &Path, args: &BagArgs) -> Result<Dataset> {
    let opts = args.options()?;
    let ds = rosbag::read_bag(path, &opts)
        .with_context(|| format!("reading the ROS bag {}", path.display()))?;
    Ok(ds)
}
