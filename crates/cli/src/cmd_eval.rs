//! `proprio eval` (a model scored on labelled episodes) and `proprio cv` (cross-validation with
//! whole groups held out): single windows and the majority vote, the calibration of its
//! certainty and stopping early; `cv --open-set`: objects left out of training.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use proprio_experiments::experiments::realtime::certainty_plots;
use proprio_recognition::certainty::{CalibrationReport, EarlyReport, FIXED_VOTE_WINDOWS};
use proprio_recognition::cv::{cross_validate, open_set, CvReport, OpenSetReport};
use proprio_recognition::{early_curve, evaluate, Evaluation, Recognizer};

use crate::args::{CalibrationArgs, CertaintyReportArgs, DataArgs, DeviceArgs, PipelineArgs};
use crate::common::{load, load_model, model_columns, print_confusion, warn_skipped};
use crate::model_args::ModelArgs;
use crate::progress::{bar, spinner};

pub fn eval(
    model: &Path,
    data: &Path,
    vote_windows: Option<usize>,
    json: bool,
    report: &CertaintyReportArgs,
    device: &DeviceArgs,
    columns: &DataArgs,
) -> Result<()> {
    report.check()?;
    let bundle = load_model(model, device)?;
    if let Some(note) = bundle.calibration_note() {
        eprintln!("note: {note}");
    }
    let ds = load(data, &model_columns(&bundle, columns))?;
    let pb = spinner(format!("evaluating on {} episodes", ds.len()));
    let ev = evaluate(&bundle.recognizer, &ds, vote_windows);
    pb.finish_and_clear();
    let mut ev = ev?;
    ev.early = early_curve(&ev.traces, report.min_windows);
    warn_skipped(ev.skipped_short, bundle.recognizer.window);
    if let Some(dir) = &report.plots {
        write_plots(
            dir,
            &ev.calibration,
            &ev.early,
            &model.display().to_string(),
        )?;
    }
    if json {
        println!("{}", serde_json::to_string(&ev.summary_json())?);
    } else {
        print_evaluation(&bundle.recognizer, &ev, vote_windows);
        print_certainty(&ev.calibration, &ev.early);
    }
    Ok(())
}

/// `reliability.png` and `early.png` in `dir`.
fn write_plots(dir: &Path, c: &CalibrationReport, e: &EarlyReport, what: &str) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (rel, early) = certainty_plots(dir, c, e, what)?;
    eprintln!("wrote {} and {}", rel.display(), early.display());
    Ok(())
}

/// The calibration and accuracy–earliness tables.
fn print_certainty(c: &CalibrationReport, e: &EarlyReport) {
    println!();
    println!("calibration of the vote's certainty (ECE: 10 bins; Brier: multi-class)");
    println!(
        "{:>8} {:>9} {:>9} {:>11} {:>9} {:>11}",
        "windows", "episodes", "ECE raw", "calibrated", "Brier raw", "calibrated"
    );
    for (j, k) in c.windows.iter().enumerate() {
        let cal = |v: &Option<Vec<f64>>| {
            v.as_ref()
                .map(|v| format!("{:.4}", v[j]))
                .unwrap_or_else(|| "-".into())
        };
        println!(
            "{:>8} {:>9} {:>9.4} {:>11} {:>9.4} {:>11}",
            k,
            c.episodes[j],
            c.ece_raw[j],
            cal(&c.ece_calibrated),
            c.brier_raw[j],
            cal(&c.brier_calibrated)
        );
    }
    println!();
    println!(
        "stopping early: at the first window whose {} certainty reaches P, after at least {} windows",
        e.certainty, e.min_windows
    );
    println!(
        "{:>8} {:>9} {:>10} {:>7}",
        "P", "accuracy", "earliness", "HM"
    );
    let best = e.best();
    for q in &e.points {
        println!(
            "{:>8.2} {:>9.4} {:>10.4} {:>7.4}{}",
            q.p,
            q.accuracy,
            q.earliness,
            q.hm,
            if q.p == best.p { "  best" } else { "" }
        );
    }
    let f = e.fixed_vote;
    println!(
        "{:>8} {:>9.4} {:>10.4} {:>7.4}",
        format!("vote {FIXED_VOTE_WINDOWS}"),
        f.accuracy,
        f.earliness,
        f.hm
    );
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

/// `proprio cv`'s own flags.
pub struct CvArgs {
    pub data: PathBuf,
    pub folds: usize,
    pub vote_windows: Option<usize>,
    pub json: bool,
    pub open_set: bool,
    pub reject_below: f64,
    pub report: CertaintyReportArgs,
}

pub fn cv(
    args: &CvArgs,
    model: &ModelArgs,
    pipeline: &PipelineArgs,
    calibration: &CalibrationArgs,
    columns: &DataArgs,
) -> Result<()> {
    let Some(group) = columns.group_cols.first().cloned() else {
        bail!("cv needs --group-col COL: the metadata column whose groups (e.g. plans) are held out whole");
    };
    let (folds, json) = (args.folds, args.json);
    let cfg = pipeline.config();
    let trainer = proprio_zoo::trainer(&model.spec(), &cfg, &model.runtime()?)?;
    cfg.validate()?;
    cfg.check_trainer(trainer.as_ref())?;
    args.report.check()?;
    // The calibrator of each fold holds out plans of its training groups, as the fold does.
    let split = calibration.split(Some(&group));
    split.validate()?;
    proprio_recognition::StopRule::new(None, 1, Some(args.reject_below))?;
    let ds = load(&args.data, columns)?;
    if args.open_set {
        let n = ds.classes.len() * folds;
        let pb = bar(
            n as u64,
            format!(
                "open set: {} objects left out in turn × {folds} folds by {group}",
                ds.classes.len()
            ),
        );
        let report = open_set(
            &ds,
            &group,
            folds,
            &cfg,
            trainer.as_ref(),
            &split,
            args.reject_below,
            |_, _, _| pb.inc(1),
        );
        pb.finish_and_clear();
        let report = report?;
        if json {
            println!("{}", serde_json::to_string(&report)?);
        } else {
            print_open_set(&report);
        }
        return Ok(());
    }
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
        args.vote_windows,
        &split,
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
    let mut report = report?;
    report.early = report.early_with(args.report.min_windows);
    if let Some(dir) = &args.report.plots {
        write_plots(
            dir,
            &report.calibration,
            &report.early,
            &format!(
                "{} by {group}, held-out episodes of {folds} folds",
                trainer.kind()
            ),
        )?;
    }
    if json {
        println!("{}", serde_json::to_string(&report.summary_json())?);
    } else {
        print_cv(&report);
        println!();
        println!("held-out episodes of all folds together:");
        print_certainty(&report.calibration, &report.early);
    }
    Ok(())
}

fn print_open_set(r: &OpenSetReport) {
    println!(
        "open set: each object left out of training in turn, tested on the held-out {}s \
         (AUROC of known against unknown; accuracies at --reject-below {})",
        r.group_key, r.reject_below
    );
    println!(
        "{:<14} {:>6} {:>8} {:>9} {:>11} {:>8} {:>9} {:>10} {:>9} {:>9}",
        "left out",
        "known",
        "unknown",
        "AUROC raw",
        "calibrated",
        "energy",
        "distance",
        "known acc",
        "accepted",
        "rejected"
    );
    for o in &r.objects {
        println!(
            "{:<14} {:>6} {:>8} {:>9.4} {:>11.4} {:>8.4} {:>9.4} {:>10.4} {:>9.4} {:>9.4}",
            o.unknown,
            o.known_episodes,
            o.unknown_episodes,
            o.auroc_raw,
            o.auroc_calibrated,
            o.auroc_energy,
            o.auroc_distance,
            o.known_accuracy,
            o.known_accepted,
            o.unknown_rejected
        );
    }
    let m = &r.mean;
    println!(
        "{:<14} {:>6} {:>8} {:>9.4} {:>11.4} {:>8.4} {:>9.4} {:>10.4} {:>9} {:>9.4}",
        "mean",
        "",
        "",
        m.auroc_raw,
        m.auroc_calibrated,
        m.auroc_energy,
        m.auroc_distance,
        m.known_accuracy,
        "",
        m.unknown_rejected
    );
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
