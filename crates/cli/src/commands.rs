//! What each command does: read, call the library, print.

use std::io::{self, BufWriter, Write};
use std::path::Path;

use anyhow::{bail, Context, Result};
use proprio_data::io::{read_dataset, write_parquet, CsvStateStream, Format};
use proprio_data::{Dataset, Role};
use proprio_recognition::cv::{cross_validate, CvReport};
use proprio_recognition::{
    evaluate, train as fit, Bundle, Evaluation, Recognizer, Source, TrainSummary,
};

use crate::args::{DataArgs, PipelineArgs};
use crate::progress::{bar, spinner};
use crate::zoo::ModelArgs;

fn load(path: &Path, data: &DataArgs) -> Result<Dataset> {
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

fn load_model(path: &Path) -> Result<Bundle> {
    Ok(Bundle::load(path, &proprio_zoo::decoders())?)
}

/// Column flags for reading test data with a model: the names it was trained on unless the
/// user overrides them.
fn model_columns(bundle: &Bundle, user: &DataArgs) -> DataArgs {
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

fn warn_skipped(skipped: usize, w: usize) {
    if skipped > 0 {
        eprintln!("warning: {skipped} episodes shorter than the window length {w} were skipped");
    }
}

pub fn convert(
    input: &Path,
    output: &Path,
    data: &DataArgs,
    bag: &crate::cmd_bag::BagArgs,
) -> Result<()> {
    if Format::from_path(output) != Some(Format::Parquet) {
        bail!("{}: the output must be a .parquet file", output.display());
    }
    let ds = if crate::cmd_bag::is_bag(input) {
        crate::cmd_bag::read_bag(input, bag)?
    } else {
        load(input, data)?
    };
    write_parquet(&ds, output)?;
    let steps: usize = ds.episodes.iter().map(|e| e.len()).sum();
    eprintln!(
        "wrote {}: {} episodes, {} steps, {} channels, classes {}",
        output.display(),
        ds.len(),
        steps,
        ds.channels.len(),
        ds.classes.join(", ")
    );
    Ok(())
}

pub fn train(
    data: &Path,
    out: &Path,
    model: &ModelArgs,
    pipeline: &PipelineArgs,
    columns: &DataArgs,
) -> Result<()> {
    let cfg = pipeline.config();
    let spec = model.spec();
    let trainer = proprio_zoo::trainer(&spec, &cfg, &model.runtime()?)?;
    // Refuse bad settings before reading the data.
    cfg.validate()?;
    cfg.check_trainer(trainer.as_ref())?;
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
    let result = fit(&ds, &cfg, trainer.as_ref());
    pb.finish_and_clear();
    let (recognizer, summary) = result?;
    warn_skipped(summary.skipped_short, cfg.window);
    print_filter_search(&summary);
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

fn print_confusion(classes: &[String], m: &[Vec<usize>]) {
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
    let classes = &r.folds[0].evaluation.classes;
    let m = classes.len();
    let mut total = vec![vec![0; m]; m];
    for f in &r.folds {
        for (i, row) in f.evaluation.confusion.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                total[i][j] += v;
            }
        }
    }
    println!();
    println!(
        "confusion of held-out episodes by vote, all folds (rows: true class, columns: predicted)"
    );
    print_confusion(classes, &total);
}

pub fn recognize(
    model: &Path,
    data: &Path,
    episode: Option<&str>,
    columns: &DataArgs,
) -> Result<()> {
    let bundle = load_model(model)?;
    let rec = &bundle.recognizer;
    let out = io::stdout();
    let mut out = BufWriter::new(out.lock());
    writeln!(out, "episode,step,predicted,certainty")?;
    if data.as_os_str() == "-" {
        let names: Vec<String> = rec
            .preprocessor
            .channels
            .iter()
            .map(|c| c.name.clone())
            .collect();
        let stream = CsvStateStream::new(
            io::stdin().lock(),
            "<stdin>",
            &names,
            columns.episode_col.as_deref(),
        )?;
        let mut current: Option<Option<String>> = None;
        let mut s = rec.stream();
        for row in stream {
            let (id, state) = row?;
            if current.as_ref() != Some(&id) {
                // A new episode id starts a new vote and a new reference state.
                s = rec.stream();
                current = Some(id.clone());
            }
            if let Some(o) = s.push(&state)? {
                writeln!(
                    out,
                    "{},{},{},{:.6}",
                    id.as_deref().unwrap_or("-"),
                    o.step,
                    rec.classes[o.prediction],
                    o.certainty
                )?;
                // A live pipe wants each line as it comes.
                out.flush()?;
            }
        }
        return Ok(());
    }
    let ds = load(data, &model_columns(&bundle, columns))?;
    let map = rec.preprocessor.channel_map(&ds.channels)?;
    let episodes: Vec<_> = match episode {
        Some(id) => {
            let Some(e) = ds.episodes.iter().find(|e| e.id == id) else {
                bail!(
                    "{}: no episode `{id}` (the file has {} episodes)",
                    data.display(),
                    ds.len()
                );
            };
            vec![e]
        }
        None => ds.episodes.iter().collect(),
    };
    let mut any = false;
    for ep in episodes {
        let mut s = rec.stream();
        for t in 0..ep.len() {
            let st = ep.state(t);
            let state: Vec<f64> = map.iter().map(|&i| st[i]).collect();
            if let Some(o) = s
                .push(&state)
                .with_context(|| format!("episode `{}`", ep.id))?
            {
                any = true;
                writeln!(
                    out,
                    "{},{},{},{:.6}",
                    ep.id, o.step, rec.classes[o.prediction], o.certainty
                )?;
            }
        }
    }
    out.flush()?;
    if !any {
        bail!(
            "no episode reaches the model's window length {}",
            rec.window
        );
    }
    Ok(())
}
