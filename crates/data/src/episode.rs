use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// What a channel of the hand's state measures (paper §II-B: angles, torques, actions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Actuator angle (position).
    Angle,
    /// Actuator torque (load, current).
    Torque,
    /// The commanded action at this step.
    Action,
    /// A generic channel (benchmark data, other sensors).
    Signal,
    /// Ground truth (e.g. the simulator's object pose): stored, never usable as a feature.
    Truth,
}

impl Role {
    pub const ALL: [Role; 5] = [
        Role::Angle,
        Role::Torque,
        Role::Action,
        Role::Signal,
        Role::Truth,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Role::Angle => "angle",
            Role::Torque => "torque",
            Role::Action => "action",
            Role::Signal => "signal",
            Role::Truth => "truth",
        }
    }

    /// Whether a classifier may read this channel.
    pub fn is_feature(self) -> bool {
        self != Role::Truth
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Role {
    type Err = String;
    /// Accepts the singular and the plural (`angle`, `angles`), as the `--features` flag does.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().trim_end_matches('s') {
            "angle" => Ok(Role::Angle),
            "torque" => Ok(Role::Torque),
            "action" => Ok(Role::Action),
            "signal" => Ok(Role::Signal),
            "truth" => Ok(Role::Truth),
            other => Err(format!(
                "unknown channel role `{other}`: expected angle, torque, action, signal or truth"
            )),
        }
    }
}

/// One column of the hand's state.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Channel {
    pub name: String,
    pub role: Role,
}

impl Channel {
    pub fn new(name: impl Into<String>, role: Role) -> Self {
        Channel {
            name: name.into(),
            role,
        }
    }
}

/// One episode `E_i = {x_0, ..., x_z}` with its label `y_i` (paper §II-B).
///
/// States are stored row-major: `values[t * n_channels + c]` is channel `c` at step `t`; the
/// channel list belongs to the [`crate::Dataset`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// Unique id within its dataset.
    pub id: String,
    /// The object's class name.
    pub label: String,
    /// Optional metadata: group columns (plan, session), category, end reason, ...
    pub meta: BTreeMap<String, String>,
    /// Number of channels per state.
    pub n_channels: usize,
    /// `len() * n_channels` values, row-major.
    pub values: Vec<f64>,
}

impl Episode {
    pub fn new(
        id: impl Into<String>,
        label: impl Into<String>,
        n_channels: usize,
        values: Vec<f64>,
    ) -> Self {
        assert!(n_channels > 0, "an episode needs at least one channel");
        assert_eq!(
            values.len() % n_channels,
            0,
            "values must hold whole states"
        );
        Episode {
            id: id.into(),
            label: label.into(),
            meta: BTreeMap::new(),
            n_channels,
            values,
        }
    }

    pub fn with_meta(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.meta.insert(key.into(), value.into());
        self
    }

    /// Number of states `z + 1`.
    pub fn len(&self) -> usize {
        self.values.len() / self.n_channels
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The state at step `t`.
    pub fn state(&self, t: usize) -> &[f64] {
        &self.values[t * self.n_channels..(t + 1) * self.n_channels]
    }

    /// The time series of one channel.
    pub fn channel(&self, c: usize) -> impl Iterator<Item = f64> + '_ {
        self.values.iter().skip(c).step_by(self.n_channels).copied()
    }

    /// A metadata value, e.g. `episode.get("plan")`.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.meta.get(key).map(String::as_str)
    }
}
