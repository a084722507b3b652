use std::collections::{BTreeMap, HashSet};

use serde::{Deserialize, Serialize};

use crate::{Channel, DataError, Episode, Role};

/// A set of episodes sharing one channel list, with the class list `{O_1, ..., O_m}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    pub channels: Vec<Channel>,
    /// Class names; a label's index in this list is its class index.
    pub classes: Vec<String>,
    pub episodes: Vec<Episode>,
}

impl Dataset {
    /// Builds a dataset whose classes are the sorted distinct labels of `episodes`.
    pub fn new(channels: Vec<Channel>, episodes: Vec<Episode>) -> Result<Self, DataError> {
        let mut classes: Vec<String> = episodes.iter().map(|e| e.label.clone()).collect();
        classes.sort();
        classes.dedup();
        Self::with_classes(channels, classes, episodes)
    }

    /// Builds a dataset with an explicit class list (e.g. a `.ts` file's `@classLabel` order).
    pub fn with_classes(
        channels: Vec<Channel>,
        classes: Vec<String>,
        episodes: Vec<Episode>,
    ) -> Result<Self, DataError> {
        if channels.is_empty() {
            return Err(DataError::Invalid(
                "a dataset needs at least one channel".into(),
            ));
        }
        let mut seen = HashSet::new();
        for c in &channels {
            if !seen.insert(c.name.as_str()) {
                return Err(DataError::Invalid(format!(
                    "channel `{}` appears twice",
                    c.name
                )));
            }
        }
        let known: HashSet<&str> = classes.iter().map(String::as_str).collect();
        if known.len() != classes.len() {
            return Err(DataError::Invalid("the class list has duplicates".into()));
        }
        let mut ids = HashSet::new();
        for e in &episodes {
            // Episodes may come deserialized, so `Episode::new`'s rules are checked again.
            e.check()?;
            if e.n_channels != channels.len() {
                return Err(DataError::Invalid(format!(
                    "episode `{}` has {} channels, the dataset {}",
                    e.id,
                    e.n_channels,
                    channels.len()
                )));
            }
            if !known.contains(e.label.as_str()) {
                return Err(DataError::Invalid(format!(
                    "episode `{}` has label `{}`, which is not in the class list {:?}",
                    e.id, e.label, classes
                )));
            }
            if !ids.insert(e.id.as_str()) {
                return Err(DataError::Invalid(format!(
                    "episode id `{}` appears twice",
                    e.id
                )));
            }
        }
        Ok(Dataset {
            channels,
            classes,
            episodes,
        })
    }

    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// Index of a class name.
    pub fn class_index(&self, label: &str) -> Option<usize> {
        self.classes.iter().position(|c| c == label)
    }

    /// Class index of every episode, in order.
    pub fn labels(&self) -> Vec<usize> {
        self.episodes
            .iter()
            .map(|e| {
                self.class_index(&e.label)
                    .expect("validated at construction")
            })
            .collect()
    }

    /// Index of a channel by name.
    pub fn channel_index(&self, name: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.name == name)
    }

    /// Indices of the channels whose role is in `roles`, in channel order.
    pub fn channels_with_roles(&self, roles: &[Role]) -> Vec<usize> {
        (0..self.channels.len())
            .filter(|&i| roles.contains(&self.channels[i].role))
            .collect()
    }

    /// Number of episodes per class, in class order.
    pub fn class_counts(&self) -> Vec<usize> {
        let mut counts = vec![0; self.classes.len()];
        for l in self.labels() {
            counts[l] += 1;
        }
        counts
    }

    /// Episodes grouped by a metadata key (e.g. `plan`), groups in sorted order of their value.
    /// Errors if an episode lacks the key.
    pub fn groups(&self, key: &str) -> Result<BTreeMap<String, Vec<usize>>, DataError> {
        let mut groups: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (i, e) in self.episodes.iter().enumerate() {
            let g = e.get(key).ok_or_else(|| {
                DataError::Invalid(format!(
                    "episode `{}` has no group value `{key}` (metadata it has: {:?})",
                    e.id,
                    e.meta.keys().collect::<Vec<_>>()
                ))
            })?;
            groups.entry(g.to_string()).or_default().push(i);
        }
        Ok(groups)
    }

    /// A dataset of the episodes at `indices`, with the same channels and classes.
    pub fn subset(&self, indices: &[usize]) -> Dataset {
        Dataset {
            channels: self.channels.clone(),
            classes: self.classes.clone(),
            episodes: indices.iter().map(|&i| self.episodes[i].clone()).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ds() -> Dataset {
        let ch = vec![
            Channel::new("a", Role::Angle),
            Channel::new("t", Role::Torque),
        ];
        let eps = vec![
            Episode::new("1", "sqr", 2, vec![0.0; 6]).with_meta("plan", "1"),
            Episode::new("2", "cyl", 2, vec![0.0; 4]).with_meta("plan", "2"),
            Episode::new("3", "sqr", 2, vec![0.0; 4]).with_meta("plan", "2"),
        ];
        Dataset::new(ch, eps).unwrap()
    }

    #[test]
    fn classes_are_sorted_labels() {
        let d = ds();
        assert_eq!(d.classes, vec!["cyl", "sqr"]);
        assert_eq!(d.labels(), vec![1, 0, 1]);
        assert_eq!(d.class_counts(), vec![1, 2]);
    }

    #[test]
    fn groups_by_meta() {
        let g = ds().groups("plan").unwrap();
        assert_eq!(g["1"], vec![0]);
        assert_eq!(g["2"], vec![1, 2]);
        assert!(ds().groups("session").is_err());
    }

    #[test]
    fn rejects_duplicate_ids_and_unknown_labels() {
        let ch = vec![Channel::new("a", Role::Angle)];
        let eps = vec![
            Episode::new("1", "x", 1, vec![0.0]),
            Episode::new("1", "x", 1, vec![0.0]),
        ];
        assert!(Dataset::new(ch.clone(), eps).is_err());
        let eps = vec![Episode::new("1", "x", 1, vec![0.0])];
        assert!(Dataset::with_classes(ch, vec!["y".into()], eps).is_err());
    }
}
