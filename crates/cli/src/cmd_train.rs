//! `proprio train`: a recognizer trained on a data file, saved as one model file.

use std::path::Path;

use anyhow::Result;
use proprio_recognition::{train_calibrated, Bundle, Source, TrainSummary};

use crate::args::{CalibrationArgs, DataArgs, PipelineArgs};
use crate::common::{load, warn_skipped};
use crate::model_args::ModelArgs;
use crate::progress::spinner;

pub fn train(
    data: &Path,
    out: &Path,
    model: &ModelArgs,
    pipeline: &PipelineArgs,
    calibration: &CalibrationArgs,
    columns: &DataArgs,
) -> Result<()> {
    let cfg = pipeline.config();
    // Held-out plans calibrate for plans the model never saw, as `cv --group-col` tests.
    let split = calibration.split(columns.group_cols.first().map(String::as_str));
    let spec = model.spec();
    let trainer = proprio_zoo::trainer(&spec, &cfg, &model.runtime()?)?;
    // Refuse bad settings before reading the data.
    cfg.validate()?;
    cfg.check_trainer(trainer.as_ref())?;
    split.validate()?;
    let ds = load(data, columns)?;
    // Networks draw their own per-epoch bar.
    let pb = if spec.kind.is_network() {
        indicatif::ProgressBar::hidden()
    } else {
        spinner(format!(
            "training {} on {} episodes (window {}, stride {})",
            trainer.kind(),
            ds.len(),
            cfg.window,
            cfg.stride
        ))
    };
    let result = train_calibrated(&ds, &cfg, trainer.as_ref(), &split);
    pb.finish_and_clear();
    let (recognizer, summary, calibration) = result?;
    warn_skipped(summary.skipped_short, cfg.window);
    print_filter_search(&summary);
    match (&recognizer.calibrator, &calibration.skipped) {
        (Some(c), _) => eprintln!(
            "calibrated the vote's certainty on {} episodes ({}; isotonic, {} bands of windows)",
            c.held_out_episodes,
            c.held_out_by,
            c.bands.len()
        ),
        (None, Some(why)) => eprintln!("warning: no calibrator: {why}"),
        (None, None) => {}
    }
    let bundle = Bundle {
        recognizer,
        source: Source {
            episode_col: columns.episode_col.clone(),
            label_col: columns.label_col.clone(),
            settings: Vec::new(),
        },
        summary,
        pipeline: Some(cfg),
        model: Some(spec.to_json()),
    };
    bundle.save(out)?;
    let r = &bundle.recognizer;
    eprintln!(
        "wrote {}: {} on {} windows of {} episodes; channels {}; classes {}",
        out.display(),
        r.classifier.kind(),
        bundle.summary.windows,
        bundle.summary.episodes - bundle.summary.skipped_short,
        r.preprocessor
            .channels
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        r.classes.join(", ")
    );
    Ok(())
}

fn print_filter_search(summary: &TrainSummary) {
    if summary.filter_search.is_empty() {
        return;
    }
    eprintln!("filter search (validation accuracy of single windows):");
    for t in &summary.filter_search {
        let name = match &t.filter {
            None => "none".to_string(),
            Some(f) => format!("{:.2} Hz, order {}", f.cutoff_hz, f.order),
        };
        eprintln!("  {name:<22} {:.4}", t.accuracy);
    }
}
