use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::DataError;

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

/// The channels of a hand's actuators: `{joint}.angle` (angle) for every joint, then
/// `{joint}.torque` (torque). The live hand's states and the ROS bag reader's are named so.
pub fn joint_channels(joints: &[String]) -> Vec<Channel> {
    joints
        .iter()
        .map(|j| Channel::new(format!("{j}.angle"), Role::Angle))
        .chain(
            joints
                .iter()
                .map(|j| Channel::new(format!("{j}.torque"), Role::Torque)),
        )
        .collect()
}

/// Why an episode ended, as its `end_reason` metadata says ([`EndReason::as_str`]): simulated,
/// replayed and recorded episodes alike. The simulator's episodes end by
/// [`PlanEnded`](EndReason::PlanEnded), [`Dropped`](EndReason::Dropped) or
/// [`NoGrasp`](EndReason::NoGrasp); the hand's sessions by any of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EndReason {
    /// The plan ran to its end (`steps`).
    PlanEnded,
    /// The recognizer's certainty passed the threshold (`certain`; live recognition only).
    Certain,
    /// The loads fell away or the object left the fingers: it dropped (`drop`).
    Dropped,
    /// Ctrl-C (`interrupted`; the hand only).
    Interrupted,
    /// A fault, e.g. a servo lost (`fault`; the hand only).
    Fault,
    /// No grasp succeeded (within the attempts allowed); no state was recorded (`no_grasp`).
    NoGrasp,
}

impl EndReason {
    pub const ALL: [EndReason; 6] = [
        EndReason::PlanEnded,
        EndReason::Certain,
        EndReason::Dropped,
        EndReason::Interrupted,
        EndReason::Fault,
        EndReason::NoGrasp,
    ];

    /// The metadata string (datasets on disk hold these).
    pub fn as_str(self) -> &'static str {
        match self {
            EndReason::PlanEnded => "steps",
            EndReason::Certain => "certain",
            EndReason::Dropped => "drop",
            EndReason::Interrupted => "interrupted",
            EndReason::Fault => "fault",
            EndReason::NoGrasp => "no_grasp",
        }
    }
}

impl fmt::Display for EndReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for EndReason {
    type Err = String;
    /// The metadata string, exactly as [`EndReason::as_str`] writes it.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        EndReason::ALL
            .into_iter()
            .find(|r| r.as_str() == s)
            .ok_or_else(|| {
                format!(
                    "unknown end reason `{s}`: expected {}",
                    EndReason::ALL.map(EndReason::as_str).join(", ")
                )
            })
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
    /// An episode of `values.len() / n_channels` states.
    ///
    /// Panics if `n_channels` is 0 or `values` do not hold whole states; see
    /// [`Episode::try_new`].
    pub fn new(
        id: impl Into<String>,
        label: impl Into<String>,
        n_channels: usize,
        values: Vec<f64>,
    ) -> Self {
        Self::try_new(id, label, n_channels, values).unwrap_or_else(|e| panic!("{e}"))
    }

    /// [`Episode::new`], or an error when there is no channel or `values` do not hold whole
    /// states.
    pub fn try_new(
        id: impl Into<String>,
        label: impl Into<String>,
        n_channels: usize,
        values: Vec<f64>,
    ) -> Result<Self, DataError> {
        let ep = Episode {
            id: id.into(),
            label: label.into(),
            meta: BTreeMap::new(),
            n_channels,
            values,
        };
        ep.check()?;
        Ok(ep)
    }

    /// Checks what the public fields must agree on: at least one channel and whole states.
    pub fn check(&self) -> Result<(), DataError> {
        if self.n_channels == 0 {
            return Err(DataError::Invalid(format!(
                "episode `{}` has 0 channels: an episode needs at least one",
                self.id
            )));
        }
        if self.values.len() % self.n_channels != 0 {
            return Err(DataError::Invalid(format!(
                "episode `{}` has {} values, not whole states of {} channels",
                self.id,
                self.values.len(),
                self.n_channels
            )));
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn end_reasons_keep_their_metadata_strings() {
        let strings = EndReason::ALL.map(EndReason::as_str);
        assert_eq!(
            strings,
            [
                "steps",
                "certain",
                "drop",
                "interrupted",
                "fault",
                "no_grasp"
            ]
        );
        for r in EndReason::ALL {
            assert_eq!(r.to_string().parse::<EndReason>(), Ok(r));
        }
        let e = "dropped".parse::<EndReason>().unwrap_err();
        assert!(e.contains("`dropped`") && e.contains("no_grasp"), "{e}");
    }

    #[test]
    fn joint_channels_are_angles_then_torques() {
        let c = joint_channels(&["a".into(), "b".into()]);
        let names: Vec<(&str, Role)> = c.iter().map(|c| (c.name.as_str(), c.role)).collect();
        assert_eq!(
            names,
            [
                ("a.angle", Role::Angle),
                ("b.angle", Role::Angle),
                ("a.torque", Role::Torque),
                ("b.torque", Role::Torque)
            ]
        );
    }
}
