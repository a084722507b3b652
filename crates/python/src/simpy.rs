//! The simulator beyond `simulate`: the replay of recordings (`proprio_sim::replay`) and the
//! pictures of episodes (`proprio_sim::render`).

use std::path::PathBuf;

use proprio_sim::render::{find_episode, frame_steps, no_episode, render_episode, EpisodeView};
use proprio_sim::replay::{replay as sim_replay, ReplayColumns, ReplayOptions};
use proprio_sim::{select_objects, SimConfig};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{interruptible, sim_err, PyDataset};

fn two(v: Vec<String>, what: &str) -> PyResult<[String; 2]> {
    match <[String; 2]>::try_from(v) {
        Ok(a) => Ok(a),
        Err(v) => Err(PyValueError::new_err(format!(
            "{what}: expected two columns (actuator 1, then 2), got {}",
            v.len()
        ))),
    }
}

fn sim_config(path: Option<PathBuf>) -> PyResult<SimConfig> {
    match path {
        Some(p) => SimConfig::from_file(&p).map_err(sim_err),
        None => Ok(SimConfig::default()),
    }
}

/// Replays every episode of the recording `dataset` on the simulated hand
/// (`proprio_sim::replay::replay`, as `proprio simulate --replay`): the columns name the
/// recording's channels (targets, pose, tips and time read as truth channels). Returns the
/// replayed dataset and a summary.
#[pyfunction]
#[pyo3(signature = (dataset, *, angles, torques, actions, targets, pose, tips, time,
    objects="all", steps=100, seed=0, noise=true, config=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn replay<'py>(
    py: Python<'py>,
    dataset: &PyDataset,
    angles: Vec<String>,
    torques: Vec<String>,
    actions: Vec<String>,
    targets: Vec<String>,
    pose: Vec<String>,
    tips: Option<Vec<String>>,
    time: String,
    objects: &str,
    steps: usize,
    seed: u64,
    noise: bool,
    config: Option<PathBuf>,
) -> PyResult<(PyDataset, Bound<'py, PyDict>)> {
    let cols = ReplayColumns {
        angles: two(angles, "angles")?,
        torques: two(torques, "torques")?,
        actions,
        targets: two(targets, "targets")?,
        pose: <[String; 3]>::try_from(pose).map_err(|v| {
            PyValueError::new_err(format!(
                "pose: expected three columns (x, y, yaw), got {}",
                v.len()
            ))
        })?,
        tips: tips.map(|t| two(t, "tips")).transpose()?,
        time,
    };
    let ds = dataset.inner.clone();
    let objects = objects.to_string();
    let (inner, summary) = interruptible(py, move || {
        let cfg = sim_config(config)?;
        let objects = select_objects(&objects).map_err(sim_err)?;
        let opts = ReplayOptions { steps, seed, noise };
        sim_replay(&cfg, &ds, &cols, &objects, &opts, &|| {}).map_err(sim_err)
    })?;
    let d = PyDict::new(py);
    d.set_item("episodes", summary.episodes)?;
    d.set_item("drops", summary.drops)?;
    d.set_item("no_grasp", summary.no_grasp)?;
    Ok((PyDataset { inner }, d))
}

/// The channels of the OpenHand recordings that the replay reads, by field.
#[pyfunction]
pub(crate) fn openhand_replay_columns(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let c = ReplayColumns::openhand();
    let d = PyDict::new(py);
    d.set_item("angles", c.angles.to_vec())?;
    d.set_item("torques", c.torques.to_vec())?;
    d.set_item("actions", c.actions)?;
    d.set_item("targets", c.targets.to_vec())?;
    d.set_item("pose", c.pose.to_vec())?;
    d.set_item("tips", c.tips.map(|t| t.to_vec()))?;
    d.set_item("time", c.time)?;
    d.set_item("episode", proprio_data::openhand::EPISODE)?;
    d.set_item("label", proprio_data::openhand::LABEL)?;
    d.set_item("groups", vec![proprio_data::openhand::PLAN])?;
    Ok(d)
}

/// Draws episode `episode` (an id, or an index in the dataset) of a simulated dataset as a
/// strip of `frames` evenly spaced frames (`proprio_sim::render::render_episode`, as
/// `proprio render`) to `path` (`.png` or `.svg`). Returns the steps drawn.
#[pyfunction]
#[pyo3(signature = (dataset, episode, path, *, frames=6, objects=None, config=None))]
pub(crate) fn render(
    py: Python<'_>,
    dataset: &PyDataset,
    episode: String,
    path: PathBuf,
    frames: usize,
    objects: Option<String>,
    config: Option<PathBuf>,
) -> PyResult<Vec<usize>> {
    if frames == 0 {
        return Err(PyValueError::new_err("frames must be at least 1"));
    }
    let ds = &dataset.inner;
    crate::detached(py, || {
        let cfg = sim_config(config)?;
        let index = find_episode(ds, &episode)
            .ok_or_else(|| PyValueError::new_err(no_episode(ds, &episode)))?;
        let label = &ds.episodes[index].label;
        let object = match &objects {
            Some(sel) => Some(
                select_objects(sel)
                    .map_err(sim_err)?
                    .into_iter()
                    .find(|o| &o.name == label)
                    .ok_or_else(|| {
                        PyValueError::new_err(format!(
                            "objects {sel} has no object named `{label}`"
                        ))
                    })?,
            ),
            None => None,
        };
        let view = EpisodeView::from_dataset(ds, index, object).map_err(sim_err)?;
        let steps = frame_steps(view.states.len(), frames);
        render_episode(&cfg, &view, &steps, &path).map_err(sim_err)?;
        Ok(steps)
    })
}
