//! `proprio eval` (a model scored on labelled episodes) and `proprio cv` (cross-validation with
//! whole groups held out): single windows and the majority vote.

use std::path::Path;

use anyhow::{bail, Result};
use proprio_recognition::cv::{cross_validate, CvReport};
use proprio_recognition::{evaluate, Evaluation, Recognizer};

use crate::args::{DataArgs, PipelineArgs};
use crate::common::{load, load_model, model_columns, print_confusion, warn_skipped};
use crate::model_args::ModelArgs;
use crate::progress::{bar, spinner};

pub fn eval(
    model: &Path,
    data: &Path,
    vote_windows: Option<usize>,
    json: bool,
    columns: &DataArgs,
) -> Result<()> {
    let bundle = load_model(model)?;
    let ds = load(data, &model_columns(&bundle, columns))?;
    let pb = spinner(format!("evaluating on {} episodes", ds.len()));
    let ev = evaluate(&bundle.recognizer, &ds, vote_windows);
    pb.finish_and_clear();
    let ev = ev?;
    warn_skipped(ev.skipped_short, bundle.recognizer.window);
    if json {
        println!("{}", serde_json::to_string(&ev.summary_json())?);
    } else {
        print_evaluation(&bundle.recognizer, &ev, vote_windows);
    }
    Ok(())
}

fn print_evaluation(rec: &Recognizer, ev: &Evaluation, vote_windows: Option<usize>) {
    println!(
        "model: {} | window {} | channels {}",
        rec.classifier.kind(),
        rec.window,
        rec.preprocessor
            .channels
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!();
    println!(
        "{:<28} {:>8} {:>10} {:>10}",
        "", "count", "accuracy", "balanced"
    );
    println!(
        "{:<28} {:>8} {:>10.4} {:>10.4}",
        "windows (single inference)",
        ev.window_count,
        ev.window_accuracy,
        ev.window_balanced_accuracy
    );
    let vote = match vote_windows {
        Some(k) => format!("episodes (vote of {k})"),
        None => "episodes (vote of all)".to_string(),
    };
    println!(
        "{:<28} {:>8} {:>10.4} {:>10.4}",
        vote, ev.episode_count, ev.vote_accuracy, ev.vote_balanced_accuracy
    );
    println!();
    println!("confusion of episodes by vote (rows: true class, columns: predicted)");
    print_confusion(&ev.classes, &ev.confusion);
}

pub fn cv(
    data: &Path,
    folds: usize,
    vote_windows: Option<usize>,
    json: bool,
    model: &ModelArgs,
    pipeline: &PipelineArgs,
    columns: &DataArgs,
) -> Result<()> {
    let Some(group) = columns.group_cols.first().cloned() else {
        bail!("cv needs --group-col COL: the metadata column whose groups (e.g. plans) are held out whole");
    };
    let cfg = pipeline.config();
    let trainer = proprio_zoo::trainer(&model.spec(), &cfg, &model.runtime()?)?;
    cfg.validate()?;
    cfg.check_trainer(trainer.as_ref())?;
    let ds = load(data, columns)?;
    let pb = bar(
        folds as u64,
        format!("cross-validating {} by {group}", trainer.kind()),
    );
    let report = cross_validate(
        &ds,
        &group,
        folds,
        &cfg,
        trainer.as_ref(),
        vote_windows,
        |_, f| {
            pb.inc(1);
            if !json {
                pb.suspend(|| {
                println!(
                    "fold held out {:<12} train {:>5} test {:>5} episodes | windows acc {:.4} bal {:.4} | vote acc {:.4} bal {:.4}",
                    f.held_out.join(","),
                    f.train_episodes,
                    f.test_episodes,
                    f.evaluation.window_accuracy,
                    f.evaluation.window_balanced_accuracy,
                    f.evaluation.vote_accuracy,
                    f.evaluation.vote_balanced_accuracy
                )
            });
            }
        },
    );
    pb.finish_and_clear();
    let report = report?;
    if json {
        println!("{}", serde_json::to_string(&report.summary_json())?);
    } else {
        print_cv(&report);
    }
    Ok(())
}

fn print_cv(r: &CvReport) {
    println!(
        "mean of {} folds{:<8} | windows acc {:.4} bal {:.4} | vote acc {:.4} bal {:.4}",
        r.folds.len(),
        "",
        r.mean_window_accuracy,
        r.mean_window_balanced_accuracy,
        r.mean_vote_accuracy,
        r.mean_vote_balanced_accuracy
    );
    println!();
    println!(
        "confusion of held-out episodes by vote, all folds (rows: true class, columns: predicted)"
    );
    print_confusion(r.classes(), &r.confusion());
}
