//! `proprio reproduce`: the paper's experiments, as a report.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Result;
use proprio_experiments::{
    reproduce, reproduce_shard, DemoOptions, Experiment, Missing, Options, Protocol, Shard,
};

#[derive(clap::Args, Debug, Clone)]
pub struct ReproduceArgs {
    /// Folder of the report (report.md, results.json, results.csv, figures/, cache/)
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Every experiment, small: fewer episodes, repeats and epochs (minutes, not days)
    #[arg(long)]
    pub quick: bool,
    /// Only these experiments: table1, confusion, fraction, window, table2, table3, table4,
    /// realtime, snapshots, real, simreal (or their numbers 1-11)
    #[arg(long, value_name = "A,B", value_parser = parse_only)]
    pub only: Option<std::vec::Vec<Experiment>>,
    /// Models beyond the paper run after its five in Table I, as extra columns marked "not in
    /// the paper" (no paper figure beside them): minirocket, multirocket-hydra, or none
    /// (default, --quick too: both; seconds on the quick data)
    #[arg(long, value_name = "M,N|none", value_parser = parse_extras)]
    pub extras: Option<std::vec::Vec<proprio_zoo::ModelKind>>,
    /// Models beyond the paper run on the real recordings (experiment 10), marked as in
    /// Table I: minirocket, multirocket-hydra, or none (default: both; --quick: none, as they
    /// would add hours to it: 3 minutes a MiniRocket unit, 10 a MultiRocket-Hydra one, 35 units
    /// each)
    #[arg(long, value_name = "M,N|none", value_parser = parse_extras)]
    pub real_extras: Option<std::vec::Vec<proprio_zoo::ModelKind>>,
    /// Retrainings per point of the fraction and window-length curves (paper: 20)
    #[arg(long, value_name = "N")]
    pub repeats: Option<usize>,
    /// Seed of the simulated data and of every fit
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Maximum epochs of the networks (default: 100, --quick: 8)
    #[arg(long, value_name = "N")]
    pub epochs: Option<usize>,
    /// Simulated training episodes per object (paper: 626, --quick: 40)
    #[arg(long, value_name = "N")]
    pub train_episodes: Option<usize>,
    /// Simulated test episodes per object (paper: 108, --quick: 12)
    #[arg(long, value_name = "N")]
    pub test_episodes: Option<usize>,
    /// Pre-defined action plans shared by all objects (default 1, the paper's one pre-defined sequence);
    /// 0: a new random plan for every episode
    #[arg(long, value_name = "K")]
    pub plans: Option<usize>,
    /// The real OpenHand recordings of experiments 10 and 11 (default: the shared copy beside the
    /// checkout, `../shared/data/openhand/train.csv.gz`; without one, the experiment is skipped)
    #[arg(long, value_name = "FILE")]
    pub openhand: Option<PathBuf>,
    /// Training window stride on the real recordings and their replays (paper protocol: 10,
    /// --quick: 50)
    #[arg(long, value_name = "S")]
    pub real_stride: Option<usize>,
    /// The simulated hand: a TOML file over the simulator's defaults, e.g. a fit of `proprio
    /// calibrate` such as crates/sim/config/fitted-openhand.toml (default: the defaults)
    #[arg(long, value_name = "FILE")]
    pub sim_config: Option<PathBuf>,
    /// Compute only shard I of N of the units (balanced by expected cost) into DIR's cache and
    /// write no report: one task of a job array (scripts/slurm). Every shard and the report
    /// need the same other flags
    #[arg(long, value_name = "I/N", value_parser = Shard::parse)]
    pub shard: Option<Shard>,
    /// Units not in the cache: compute them here, or fail naming each (the report after a
    /// sharded run)
    #[arg(long, value_name = "compute|fail", default_value = "compute", value_parser = Missing::parse, conflicts_with = "shard")]
    pub missing: Missing,
}

fn parse_only(s: &str) -> Result<Vec<Experiment>, String> {
    Experiment::parse_list(s)
}

fn parse_extras(s: &str) -> Result<Vec<proprio_zoo::ModelKind>, String> {
    Protocol::parse_extras(s)
}

pub fn run(args: &ReproduceArgs) -> Result<()> {
    let mut p = if args.quick {
        Protocol::quick()
    } else {
        Protocol::paper()
    };
    if let Some(n) = args.repeats {
        p.repeats = n;
    }
    if let Some(e) = args.epochs {
        p.budget.epochs = Some(e);
    }
    if let Some(n) = args.train_episodes {
        p.train_episodes = n;
    }
    if let Some(n) = args.test_episodes {
        p.test_episodes = n;
    }
    if let Some(s) = args.real_stride {
        p.real_stride = s;
    }
    if let Some(x) = &args.extras {
        p.extras = x.clone();
    }
    if let Some(x) = &args.real_extras {
        p.real_extras = x.clone();
    }
    if let Some(k) = args.plans {
        p.plans = (k > 0).then_some(k);
    }
    let openhand = match &args.openhand {
        Some(path) => {
            anyhow::ensure!(
                path.is_file(),
                "--openhand {}: no such file",
                path.display()
            );
            Some(path.clone())
        }
        None => {
            let shared = proprio_data::openhand::shared_copy();
            if shared.is_none() {
                eprintln!(
                    "note: no shared copy of the OpenHand recordings beside the checkout: \
                     experiments 10 and 11 (the real hand) are skipped; give --openhand FILE to run them"
                );
            }
            shared
        }
    };
    let only = args
        .only
        .clone()
        .unwrap_or_else(|| Experiment::ALL.to_vec());
    let sim = match &args.sim_config {
        Some(path) => proprio_sim::SimConfig::from_file(path)?,
        None => proprio_sim::SimConfig::default(),
    };
    let opts = Options {
        out: args.out.clone(),
        protocol: p,
        seed: args.seed,
        openhand,
        sim,
        progress: std::io::stderr().is_terminal(),
        missing: args.missing,
    };
    if let Some(shard) = args.shard {
        let s = reproduce_shard(opts, &only, shard)?;
        println!(
            "shard {}: {} of {} units ({} computed, {} cached; expected {:.0} of {:.0} s on 2 cores) in {} ({:.0} s)",
            s.shard,
            s.units,
            s.total_units,
            s.computed,
            s.units - s.computed,
            s.expected_s,
            s.expected_total_s,
            s.cache.display(),
            s.wall_s
        );
        return Ok(());
    }
    let summary = reproduce(opts, &only)?;
    println!(
        "wrote {} ({} experiments, {:.0} s)",
        summary.report.display(),
        summary.experiments.len(),
        summary.wall_s
    );
    Ok(())
}

/// The method end to end on simulated data (no outside data needed)
#[derive(clap::Args, Debug, Clone)]
pub struct DemoArgs {
    /// Folder for the simulated data and the model file
    #[arg(long, default_value = "proprio-demo", value_name = "DIR")]
    pub out: PathBuf,
    /// Seed of the simulation and of the fit
    #[arg(long, default_value_t = DemoOptions::new("").seed, value_name = "S")]
    pub seed: u64,
    /// Simulated training episodes per object
    #[arg(long, default_value_t = DemoOptions::new("").train_episodes, value_name = "N")]
    pub train_episodes: usize,
    /// Simulated test episodes per object
    #[arg(long, default_value_t = DemoOptions::new("").test_episodes, value_name = "N")]
    pub test_episodes: usize,
    /// Window length w
    #[arg(long, default_value_t = DemoOptions::new("").window, value_name = "W")]
    pub window: usize,
    /// Classifier
    #[arg(long, value_enum, ignore_case = true, default_value = "rf")]
    pub model: proprio_zoo::ModelKind,
    /// Simulator parameters (TOML merged over the defaults, e.g. an earlier fit in
    /// crates/sim/config/) instead of the default hand
    #[arg(long, value_name = "FILE")]
    pub sim_config: Option<PathBuf>,
}

pub fn demo(args: &DemoArgs) -> Result<()> {
    let mut o = DemoOptions::new(&args.out);
    o.sim = crate::cmd_replay::load_config(args.sim_config.as_deref())?;
    o.seed = args.seed;
    o.train_episodes = args.train_episodes;
    o.test_episodes = args.test_episodes;
    o.window = args.window;
    o.model = args.model;
    proprio_experiments::demo(&o, &mut std::io::stdout())?;
    Ok(())
}
