//! `proprio simulate`: kinesthetic episodes from the physics simulator (proprio-sim).

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use proprio_data::io::write_parquet;
use proprio_sim::plan::{plans_from_csv, recorded_action_scale};
use proprio_sim::{select_objects, simulate as run_simulation, PlanSource, SimConfig, SimOptions};

/// Simulate episodes of the two-finger OpenHand Model-O grasping and manipulating objects
#[derive(clap::Args, Debug, Clone)]
pub struct SimulateArgs {
    /// Objects: `paper`, `generalization`, `openhand`, `all`, object names, or a JSON outline
    /// file (comma-separated, e.g. `paper,cyl30,mine.json`)
    #[arg(long, default_value = "paper", value_name = "LIST")]
    pub objects: String,
    /// Episodes per object
    #[arg(long, default_value_t = 10, value_name = "N")]
    pub episodes: usize,
    /// Actions per episode (10 Hz)
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub steps: usize,
    /// Random seed (same seed, same dataset)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Recording sessions with their own sensor offsets and gains
    #[arg(long, default_value_t = 1, value_name = "K")]
    pub sessions: usize,
    /// Keep episodes whose object drops early (default: re-run them)
    #[arg(long)]
    pub keep_drops: bool,
    /// Replay action plans from a CSV file (action_1, action_2 in rad per step, optional
    /// `episode` column; an OpenHand recording's actions are converted to radians)
    #[arg(long, value_name = "FILE")]
    pub actions: Option<PathBuf>,
    /// Simulator parameters (TOML) overriding the documented defaults
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Output dataset (.parquet)
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

pub fn simulate(args: &SimulateArgs) -> anyhow::Result<()> {
    let cfg = match &args.config {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig::default(),
    };
    let objects = select_objects(&args.objects)?;
    let plans = match &args.actions {
        Some(p) => PlanSource::Replay(plans_from_csv(p, recorded_action_scale(&cfg))?),
        None => PlanSource::Random,
    };
    let opts = SimOptions {
        episodes: args.episodes,
        steps: args.steps,
        seed: args.seed,
        sessions: args.sessions,
        keep_drops: args.keep_drops,
        plans,
        noise: true,
    };
    let total = (objects.len() * args.episodes) as u64;
    let pb = ProgressBar::new(total);
    if std::io::stderr().is_terminal() {
        pb.set_style(
            ProgressStyle::with_template(
                "simulating [{bar:30}] {pos}/{len} episodes [{elapsed}<{eta}]",
            )
            .expect("template")
            .progress_chars("=> "),
        );
    } else {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    }
    let (ds, summary) = run_simulation(&cfg, &objects, &opts, &|| pb.inc(1))?;
    pb.finish_and_clear();
    write_parquet(&ds, &args.out).with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "wrote {}: {} episodes of {} objects ({} states); drops re-run: {}; drops kept: {}; failed grasps: {}; no grasp: {}",
        args.out.display(),
        summary.episodes,
        objects.len(),
        ds.episodes.iter().map(|e| e.len()).sum::<usize>(),
        summary.drops_rerun,
        summary.drops_kept,
        summary.failed_grasps,
        summary.no_grasp,
    );
    Ok(())
}
