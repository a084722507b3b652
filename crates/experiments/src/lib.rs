//! # proprio-experiments: the paper's §IV, rerun
//!
//! `proprio reproduce` runs every experiment of the paper on the simulator's data and, where
//! it applies, on the real OpenHand recordings, and writes a report with the paper's figures
//! beside ours.
//!
//! * [`protocol`]: sizes — the paper's, or a quick run — and the models of each experiment,
//!   with the extras beyond the paper ([`Protocol::extras`]).
//! * [`run`]: datasets, units of work (one fit and its scores), the resumable cache.
//! * [`score`]: single-inference and majority-vote success from window distributions.
//! * [`experiments`]: the registry of the experiments (the paper's ten and the simulation against the real hand), one module each (units, tables,
//!   figures, records).
//! * [`paper`]: the paper's published numbers, printed beside ours.
//! * [`report`]: `report.md`, `results.json`, `results.csv`.
//!
//! Models beyond the paper ([`ModelKind::EXTRA`]: MiniRocket and MultiRocket-Hydra) run in
//! Table I (experiment 1) and on the real recordings (experiment 10) as extra columns after
//! the paper's five, headed "… (not in the paper)" ([`report::model_header`]); their records
//! have `model_in_paper = false` and never a paper figure ([`report::Record::paper`] drops
//! one), so no difference to the paper is computed for them. [`Protocol::paper`] runs both,
//! [`Protocol::quick`] MiniRocket only (MultiRocket-Hydra costs minutes there); `proprio
//! reproduce --extras` chooses. Their units share the cache with the paper's models'.
//!
//! ```no_run
//! use proprio_experiments::{reproduce, Experiment, Options, Protocol};
//! let opts = Options {
//!     out: "report".into(),
//!     protocol: Protocol::quick(),
//!     seed: 0,
//!     openhand: proprio_data::openhand::shared_copy(),
//!     sim: proprio_sim::SimConfig::default(),
//!     progress: true,
//! };
//! let summary = reproduce(opts, &Experiment::ALL).unwrap();
//! println!("{}", summary.report.display());
//! ```

pub mod demo;
pub mod experiments;
pub mod paper;
pub mod protocol;
pub mod report;
pub mod run;
pub mod score;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};

pub use demo::{demo, DemoOptions, DemoSummary};
pub use experiments::Experiment;
pub use proprio_zoo::ModelKind;
pub use protocol::Protocol;
pub use report::{ExperimentReport, Provenance};
pub use run::{Options, Runner, Unit};

/// Where the report went.
#[derive(Debug, Clone)]
pub struct Summary {
    pub report: PathBuf,
    pub experiments: Vec<ExperimentReport>,
    pub wall_s: f64,
}

/// Runs `experiments` (in the paper's order) and writes the report into `opts.out`.
/// Units already in the cache are not rerun, so an interrupted run resumes where it stopped.
pub fn reproduce(opts: Options, experiments: &[Experiment]) -> Result<Summary> {
    let started = Instant::now();
    let started_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let mut list = experiments.to_vec();
    list.sort();
    list.dedup();
    // Refuse a bad protocol before anything is written.
    opts.protocol.validate()?;
    let out = opts.out.clone();
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).with_context(|| format!("creating {}", figures.display()))?;
    let runner = Runner::new(opts)?;
    let p = runner.opts.protocol.clone();
    // Every unit once, in the order of first need; the bar counts them all.
    let mut all: Vec<Unit> = Vec::new();
    for e in &list {
        if e.needs_real() && runner.opts.openhand.is_none() {
            continue;
        }
        for u in e.units(&p) {
            if !all.contains(&u) {
                all.push(u);
            }
        }
    }
    runner.bar.set_length(all.len() as u64);
    let data = runner.data()?;
    let mut reports = Vec::new();
    for e in &list {
        let t0 = Instant::now();
        if !(e.needs_real() && data.real.is_none()) {
            runner.run_units(e.id(), &e.units(&p))?;
        }
        let mut rep = e.summarize(&runner, &figures)?;
        rep.wall_s = t0.elapsed().as_secs_f64();
        let line = format!("{:>2}. {} ({:.0} s)", rep.number, rep.title, rep.wall_s);
        if runner.opts.progress {
            runner.bar.println(line);
        } else {
            eprintln!("{line}");
        }
        reports.push(rep);
    }
    runner.bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let prov = Provenance {
        proprio_version: env!("CARGO_PKG_VERSION").into(),
        protocol: p,
        seed: runner.opts.seed,
        train_episodes: data.train.len(),
        test_episodes: data.test.len(),
        generalization_episodes: data.generalization.len(),
        real_episodes: data.real.as_ref().map(|d| d.len()),
        simulation_seconds: data.simulated_seconds,
        cpu: report::cpu_model(),
        threads: rayon::current_num_threads(),
        os: std::env::consts::OS.into(),
        started_unix_s,
        wall_s,
    };
    report::write_report(&out, &prov, &reports)?;
    Ok(Summary {
        report: out.join("report.md"),
        experiments: reports,
        wall_s,
    })
}
