//! What the model and data commands share: reading data and models, the column flags a
//! model implies, and printing a confusion matrix.

use std::path::Path;

use anyhow::{bail, Context, Result};
use proprio_data::io::{read_dataset, Format};
use proprio_data::{Dataset, Role};
use proprio_recognition::Bundle;

use crate::args::{DataArgs, DeviceArgs};
use crate::progress::spinner;

/// Reads a data file with the column flags (CSV needs its channel columns named); an error
/// for a file without episodes.
pub fn load(path: &Path, data: &DataArgs) -> Result<Dataset> {
    let opts = data.read_options();
    let is_table = matches!(
        opts.format.or_else(|| Format::from_path(path)),
        Some(Format::Csv)
    );
    if is_table && !data.has_channels() {
        bail!(
            "{}: say which CSV columns are channels with --angle-cols, --torque-cols, \
             --action-cols or --signal-cols (and --episode-col, --label-col)",
            path.display()
        );
    }
    let pb = spinner(format!("reading {}", path.display()));
    let ds = read_dataset(path, &opts);
    pb.finish_and_clear();
    let ds = ds?;
    if ds.is_empty() {
        bail!("{}: no episodes", path.display());
    }
    Ok(ds)
}

/// Reads a model file with the registry's decoders, its network moved to `--device`.
pub fn load_model(path: &Path, device: &DeviceArgs) -> Result<Bundle> {
    let dev: proprio_neural::Device = device.device.parse()?;
    let mut bundle = Bundle::load(path, &proprio_zoo::decoders())?;
    if dev != proprio_neural::Device::Cpu {
        let r = &mut bundle.recognizer;
        r.classifier = proprio_zoo::on_device(r.classifier.as_ref(), dev)
            .with_context(|| format!("--device {dev} for {}", path.display()))?;
    }
    Ok(bundle)
}

/// Column flags for reading test data with a model: the names it was trained on unless the
/// user overrides them.
pub fn model_columns(bundle: &Bundle, user: &DataArgs) -> DataArgs {
    let mut d = user.clone();
    if !user.has_channels() {
        for ch in &bundle.recognizer.preprocessor.channels {
            let list = match ch.role {
                Role::Angle => &mut d.angle_cols,
                Role::Torque => &mut d.torque_cols,
                Role::Action => &mut d.action_cols,
                Role::Signal | Role::Truth => &mut d.signal_cols,
            };
            list.push(ch.name.clone());
        }
    }
    d.episode_col = user
        .episode_col
        .clone()
        .or_else(|| bundle.source.episode_col.clone());
    d.label_col = user
        .label_col
        .clone()
        .or_else(|| bundle.source.label_col.clone());
    d
}

/// Warns of episodes too short for one window.
pub fn warn_skipped(skipped: usize, w: usize) {
    if skipped > 0 {
        eprintln!("warning: {skipped} episodes shorter than the window length {w} were skipped");
    }
}

/// A confusion matrix, rows and columns labelled by class.
pub fn print_confusion(classes: &[String], m: &[Vec<usize>]) {
    let w = classes.iter().map(|c| c.len()).max().unwrap_or(4).max(5);
    print!("{:<w$}", "");
    for c in classes {
        print!(" {c:>w$}");
    }
    println!();
    for (c, row) in classes.iter().zip(m) {
        print!("{c:<w$}");
        for v in row {
            print!(" {v:>w$}");
        }
        println!();
    }
}
