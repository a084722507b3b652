//! `proprio reproduce`: the paper's experiments, as a report.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Result;
use proprio_experiments::{reproduce, Experiment, Options, Protocol};

/// Where the real recordings are, relative to the project root.
const OPENHAND: &str = "../shared/data/openhand/train.csv.gz";

#[derive(clap::Args, Debug, Clone)]
pub struct ReproduceArgs {
    /// Folder of the report (report.md, results.json, results.csv, figures/, cache/)
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Every experiment, small: fewer episodes, repeats and epochs (minutes, not days)
    #[arg(long)]
    pub quick: bool,
    /// Only these experiments: table1, confusion, fraction, window, table2, table3, table4,
    /// realtime, snapshots, real (or their numbers 1-10)
    #[arg(long, value_name = "A,B", value_parser = parse_only)]
    pub only: Option<std::vec::Vec<Experiment>>,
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
    /// The real OpenHand recordings (experiment 10; skipped when the file is missing)
    #[arg(long, value_name = "FILE", default_value = OPENHAND)]
    pub openhand: PathBuf,
}

fn parse_only(s: &str) -> Result<Vec<Experiment>, String> {
    Experiment::parse_list(s)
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
    let openhand = if args.openhand.exists() {
        Some(args.openhand.clone())
    } else {
        eprintln!(
            "note: {} not found: experiment 10 (the real hand) is skipped",
            args.openhand.display()
        );
        None
    };
    let only = args
        .only
        .clone()
        .unwrap_or_else(|| Experiment::ALL.to_vec());
    let opts = Options {
        out: args.out.clone(),
        protocol: p,
        seed: args.seed,
        openhand,
        progress: std::io::stderr().is_terminal(),
    };
    let summary = reproduce(opts, &only)?;
    println!(
        "wrote {} ({} experiments, {:.0} s)",
        summary.report.display(),
        summary.experiments.len(),
        summary.wall_s
    );
    Ok(())
}
