//! # proprio-experiments: the paper's §IV, rerun
//!
//! `proprio reproduce` runs every experiment of the paper on the simulator's data and, where
//! it applies, on the real OpenHand recordings, and writes a report with the paper's figures
//! beside ours.
//!
//! * [`protocol`]: sizes — the paper's, or a quick run — and the models of each experiment,
//!   with the extras beyond the paper ([`Protocol::extras`]).
//! * [`run`]: datasets, units of work (one fit and its scores), the resumable cache.
//! * [`shard`]: the units' expected costs and their partition into the shards of a cluster
//!   run ([`reproduce_shard`]; `proprio reproduce --shard I/N`, scripts/slurm).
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
//! use proprio_experiments::{reproduce, Experiment, Missing, Options, Protocol};
//! let opts = Options {
//!     out: "report".into(),
//!     protocol: Protocol::quick(),
//!     seed: 0,
//!     openhand: proprio_data::openhand::shared_copy(),
//!     sim: proprio_sim::SimConfig::default(),
//!     progress: true,
//!     missing: Missing::Compute,
//! };
//! let summary = reproduce(opts, &Experiment::ALL).unwrap();
//! println!("{}", summary.report.display());
//! ```
//!
//! On a cluster, each of `N` jobs computes its share of the units into the same folder, and a
//! last run writes the report from the cache, refusing if a unit is missing:
//!
//! ```no_run
//! # use proprio_experiments::{reproduce, reproduce_shard, Experiment, Missing, Options, Protocol, Shard};
//! # let opts = Options {
//! #     out: "report".into(),
//! #     protocol: Protocol::quick(),
//! #     seed: 0,
//! #     openhand: None,
//! #     sim: proprio_sim::SimConfig::default(),
//! #     progress: false,
//! #     missing: Missing::Compute,
//! # };
//! for i in 1..=3 {
//!     // One job each, at the same time, on nodes sharing the folder.
//!     reproduce_shard(opts.clone(), &Experiment::ALL, Shard::new(i, 3).unwrap()).unwrap();
//! }
//! reproduce(Options { missing: Missing::Fail, ..opts }, &Experiment::ALL).unwrap();
//! ```

pub mod demo;
pub mod experiments;
pub mod paper;
pub mod protocol;
pub mod report;
pub mod run;
pub mod score;
pub mod shard;

use std::collections::HashSet;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};

pub use demo::{demo, DemoOptions, DemoSummary};
pub use experiments::Experiment;
pub use proprio_zoo::ModelKind;
pub use protocol::Protocol;
pub use report::{ExperimentReport, Provenance};
pub use run::{Missing, Options, Runner, Unit};
pub use shard::Shard;

/// Where the report went.
#[derive(Debug, Clone)]
pub struct Summary {
    pub report: PathBuf,
    pub experiments: Vec<ExperimentReport>,
    pub wall_s: f64,
}

/// `experiments` once each, in the paper's order.
fn in_order(experiments: &[Experiment]) -> Vec<Experiment> {
    let mut list = experiments.to_vec();
    list.sort();
    list.dedup();
    list
}

/// Every unit of `experiments` once, in the order of first need (the paper's order of the
/// experiments); those of the experiments on the real recordings only with `real`. The list
/// every shard partitions ([`Shard::share`]) and the report checks.
pub fn units(experiments: &[Experiment], p: &Protocol, real: bool) -> Vec<Unit> {
    let mut seen = HashSet::new();
    in_order(experiments)
        .into_iter()
        .filter(|e| real || !e.needs_real())
        .flat_map(|e| e.units(p))
        .filter(|u| seen.insert(*u))
        .collect()
}

/// Runs `experiments` (in the paper's order) and writes the report into `opts.out`.
/// Units already in the cache are not rerun, so an interrupted run resumes where it stopped;
/// those missing are computed, or refused with [`Missing::Fail`].
pub fn reproduce(opts: Options, experiments: &[Experiment]) -> Result<Summary> {
    let started = Instant::now();
    let started_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let list = in_order(experiments);
    // Refuse a bad protocol before anything is written.
    opts.protocol.validate()?;
    let out = opts.out.clone();
    let runner = Runner::new(opts)?;
    let p = runner.opts.protocol.clone();
    // Every unit once, in the order of first need; the bar counts them all.
    let all = units(&list, &p, runner.opts.openhand.is_some());
    if runner.opts.missing == Missing::Fail {
        refuse_missing(&runner, &all)?;
    }
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).with_context(|| format!("creating {}", figures.display()))?;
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

/// An error naming every unit of `all` not in the runner's cache, if there is one.
fn refuse_missing(runner: &Runner, all: &[Unit]) -> Result<()> {
    let missing: Vec<&Unit> = all.iter().filter(|u| !runner.is_done(u)).collect();
    if missing.is_empty() {
        return Ok(());
    }
    let mut msg = format!(
        "{} of the {} units are not in the cache {} (--missing fail computes none): run the \
         shards that did not finish again (--shard I/N, with the same flags), or write the \
         report with --missing compute to compute them here",
        missing.len(),
        all.len(),
        runner.cache.display()
    );
    if missing.len() == all.len() {
        // Most likely other flags than the shards': each protocol has its own cache.
        let mut others: Vec<String> = std::fs::read_dir(runner.opts.out.join("cache"))
            .map(|dir| {
                dir.filter_map(|e| e.ok())
                    .map(|e| e.path())
                    .filter(|p| *p != runner.cache)
                    .map(|p| {
                        p.file_name()
                            .unwrap_or_default()
                            .to_string_lossy()
                            .into_owned()
                    })
                    .collect()
            })
            .unwrap_or_default();
        others.sort();
        msg.push_str(&format!(
            "; none of this protocol's units is cached: the report needs the shards' protocol \
             flags, --only and --seed ({} holds {})",
            runner.opts.out.join("cache").display(),
            if others.is_empty() {
                "no other cache".to_string()
            } else {
                others.join(", ")
            }
        ));
    }
    msg.push_str(":\n");
    msg.push_str(
        &missing
            .iter()
            .map(|u| format!("  missing: {}", u.key()))
            .collect::<Vec<_>>()
            .join("\n"),
    );
    bail!(msg)
}

/// What one shard did.
#[derive(Debug, Clone)]
pub struct ShardSummary {
    pub shard: Shard,
    /// This shard's units, and all the run's.
    pub units: usize,
    pub total_units: usize,
    /// Units fitted here (the others were cached).
    pub computed: usize,
    /// Expected seconds of this shard's units and of all of them ([`shard::cost_s`]).
    pub expected_s: f64,
    pub expected_total_s: f64,
    pub cache: PathBuf,
    pub wall_s: f64,
}

/// Computes `shard`'s share of the units of `experiments` into the cache of `opts.out`, and
/// writes no report: one job of a cluster run. The shards of `N`, run with the same options at
/// the same time on a shared folder, take every unit once; then [`reproduce`] (with
/// [`Missing::Fail`]) finds them all cached and writes the report. A shard reads the datasets
/// from the cache, or simulates them itself (written atomically, the same in every shard).
/// Cached units are not rerun, so a shard started again resumes.
pub fn reproduce_shard(
    opts: Options,
    experiments: &[Experiment],
    shard: Shard,
) -> Result<ShardSummary> {
    let started = Instant::now();
    opts.protocol.validate()?;
    let runner = Runner::new(opts)?;
    let p = runner.opts.protocol.clone();
    let all = units(experiments, &p, runner.opts.openhand.is_some());
    let mine = shard.share(&p, &all);
    let cost = |us: &[Unit]| us.iter().map(|u| shard::cost_s(&p, u)).sum::<f64>();
    let log = |line: String| {
        if runner.opts.progress {
            runner.bar.println(line);
        } else {
            eprintln!("{line}");
        }
    };
    let mut computed = 0;
    if !mine.is_empty() {
        runner.bar.set_length(mine.len() as u64);
        runner.bar.set_prefix(format!("shard {shard}"));
        runner.data()?;
        for (i, u) in mine.iter().enumerate() {
            let t0 = Instant::now();
            let ran = runner
                .ensure(u)
                .with_context(|| format!("shard {shard}: {}", u.key()))?;
            runner.bar.inc(1);
            computed += ran as usize;
            log(format!(
                "shard {shard}: {}/{} {} ({})",
                i + 1,
                mine.len(),
                u.key(),
                if ran {
                    format!("{:.1} s", t0.elapsed().as_secs_f64())
                } else {
                    "cached".into()
                }
            ));
        }
    }
    runner.bar.finish_and_clear();
    Ok(ShardSummary {
        shard,
        units: mine.len(),
        total_units: all.len(),
        computed,
        expected_s: cost(&mine),
        expected_total_s: cost(&all),
        cache: runner.cache.clone(),
        wall_s: started.elapsed().as_secs_f64(),
    })
}
