//! Groups tabular rows (one row per step) into episodes.
//!
//! CSV and foreign Parquet files share the same shape, so they share this code: rows are pushed
//! one at a time with their position in the file, episodes are kept in order of first appearance
//! (rows of one episode may be scattered), and per-episode constants (label, group columns) are
//! checked as rows arrive so that an error can name the offending line.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

use crate::{Channel, DataError, Dataset, Episode};

/// One episode being accumulated.
struct Acc {
    id: String,
    label: String,
    /// Line (or row) where the episode was first seen, to point at in errors.
    first_line: u64,
    /// Group values, parallel to `Table::group_names`; `None` when empty/null.
    groups: Vec<Option<String>>,
    values: Vec<f64>,
    /// Sort key per row, when an order column is used.
    order: Vec<f64>,
}

/// Accumulates rows into episodes.
pub(crate) struct Table {
    path: PathBuf,
    /// What a position means in messages: "line" for text files, "row" for Parquet.
    unit: &'static str,
    n_channels: usize,
    label_col: String,
    group_names: Vec<String>,
    has_order: bool,
    index: HashMap<Vec<u8>, u32>,
    /// Last episode seen: rows usually come in runs, so this skips most hash lookups.
    last: Option<u32>,
    eps: Vec<Acc>,
}

impl Table {
    pub(crate) fn new(
        path: PathBuf,
        unit: &'static str,
        n_channels: usize,
        label_col: &str,
        group_names: Vec<String>,
        has_order: bool,
    ) -> Self {
        Table {
            path,
            unit,
            n_channels,
            label_col: label_col.to_string(),
            group_names,
            has_order,
            index: HashMap::new(),
            last: None,
            eps: Vec::new(),
        }
    }

    fn err(&self, line: u64, column: &str, message: String) -> DataError {
        DataError::at(&self.path, Some(line), Some(column), message)
    }

    /// Adds one row. `values` holds `n_channels` values, or is `None` for a row that only
    /// declares an (empty) episode; `groups` is parallel to the group names.
    pub(crate) fn push(
        &mut self,
        line: u64,
        episode: &[u8],
        label: &[u8],
        groups: &[Option<&[u8]>],
        order: Option<f64>,
        values: Option<&[f64]>,
    ) -> Result<(), DataError> {
        debug_assert_eq!(groups.len(), self.group_names.len());
        let k = match self.last {
            Some(k) if self.index_key_is(k, episode) => k as usize,
            _ => match self.index.get(episode) {
                Some(&k) => k as usize,
                None => self.start_episode(line, episode, label, groups)?,
            },
        };
        self.last = Some(k as u32);
        let acc = &self.eps[k];
        if acc.label.as_bytes() != label {
            return Err(self.err(
                line,
                &self.label_col.clone(),
                format!(
                    "label `{}` differs from `{}` given to episode `{}` at {} {}: the label must be constant within an episode",
                    String::from_utf8_lossy(label),
                    acc.label,
                    acc.id,
                    self.unit,
                    acc.first_line
                ),
            ));
        }
        for (g, v) in groups.iter().enumerate() {
            let stored = acc.groups[g].as_deref().map(str::as_bytes);
            if stored != *v {
                let show = |x: Option<&[u8]>| {
                    x.map(|b| format!("`{}`", String::from_utf8_lossy(b)))
                        .unwrap_or_else(|| "an empty value".into())
                };
                return Err(self.err(
                    line,
                    &self.group_names[g].clone(),
                    format!(
                        "{} differs from {} given to episode `{}` at {} {}: group columns must be constant within an episode",
                        show(*v),
                        show(stored),
                        acc.id,
                        self.unit,
                        acc.first_line
                    ),
                ));
            }
        }
        if let Some(vals) = values {
            debug_assert_eq!(vals.len(), self.n_channels);
            let acc = &mut self.eps[k];
            acc.values.extend_from_slice(vals);
            if self.has_order {
                acc.order
                    .push(order.expect("order value given when an order column is used"));
            }
        }
        Ok(())
    }

    fn index_key_is(&self, k: u32, episode: &[u8]) -> bool {
        self.eps[k as usize].id.as_bytes() == episode
    }

    fn start_episode(
        &mut self,
        line: u64,
        episode: &[u8],
        label: &[u8],
        groups: &[Option<&[u8]>],
    ) -> Result<usize, DataError> {
        let id = self.text(line, "episode id", episode)?;
        let label_s = self.text(line, "label", label)?;
        if label_s.trim().is_empty() {
            return Err(self.err(line, &self.label_col.clone(), "empty label".into()));
        }
        let mut gs = Vec::with_capacity(groups.len());
        for g in groups {
            gs.push(match g {
                Some(b) => Some(self.text(line, "group value", b)?),
                None => None,
            });
        }
        let k = self.eps.len();
        self.index.insert(episode.to_vec(), k as u32);
        self.eps.push(Acc {
            id,
            label: label_s,
            first_line: line,
            groups: gs,
            values: Vec::new(),
            order: Vec::new(),
        });
        Ok(k)
    }

    fn text(&self, line: u64, what: &str, b: &[u8]) -> Result<String, DataError> {
        String::from_utf8(b.to_vec()).map_err(|_| {
            DataError::at(
                &self.path,
                Some(line),
                None,
                format!("{what} is not valid UTF-8"),
            )
        })
    }

    /// Sorts each episode by its order key (stable, so ties keep file order) and builds episodes.
    pub(crate) fn into_episodes(self) -> Vec<Episode> {
        let n = self.n_channels;
        let names = self.group_names;
        self.eps
            .into_iter()
            .map(|acc| {
                let values = if self.has_order && !acc.order.windows(2).all(|w| w[0] <= w[1]) {
                    let mut idx: Vec<usize> = (0..acc.order.len()).collect();
                    idx.sort_by(|&a, &b| acc.order[a].total_cmp(&acc.order[b]));
                    let mut v = Vec::with_capacity(acc.values.len());
                    for i in idx {
                        v.extend_from_slice(&acc.values[i * n..(i + 1) * n]);
                    }
                    v
                } else {
                    acc.values
                };
                let mut ep = Episode::new(acc.id, acc.label, n, values);
                ep.meta = names
                    .iter()
                    .zip(acc.groups)
                    .filter_map(|(k, v)| v.map(|v| (k.clone(), v)))
                    .collect::<BTreeMap<_, _>>();
                ep
            })
            .collect()
    }

    /// Builds the dataset with classes as the sorted distinct labels.
    pub(crate) fn into_dataset(self, channels: Vec<Channel>) -> Result<Dataset, DataError> {
        Dataset::new(channels, self.into_episodes())
    }
}
