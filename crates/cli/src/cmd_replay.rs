//! The simulator against the real hand: `proprio simulate --replay` (in cmd_sim) and
//! `proprio fidelity`, and what `proprio calibrate` (cmd_calibrate) shares with them: the
//! recording's columns and reading it. The work is proprio-sim's `replay` and `fidelity`; this
//! module maps flags to their fields.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;
use proprio_data::io::{read_dataset, write_parquet};
use proprio_data::Dataset;
use proprio_sim::fidelity::{fidelity as run_fidelity, plots, FidelityReport};
use proprio_sim::replay::{replay, ReplayColumns, ReplayOptions};
use proprio_sim::{select_objects, SimConfig};

use crate::args::DataArgs;

/// Columns a replay needs beside the channels of `train`'s column flags.
#[derive(Args, Debug, Clone, Default)]
#[command(next_help_heading = "Recording columns for the replay")]
pub struct ReplayColArgs {
    /// Commanded target position columns (normalised), actuator 1 then 2
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub target_cols: Vec<String>,
    /// Object pose columns x, y (m) and yaw (rad) in the recorder's frame
    #[arg(long, value_name = "X,Y,YAW", value_delimiter = ',')]
    pub pose_cols: Vec<String>,
    /// Fingertip force columns, simulated too when given
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub tip_cols: Vec<String>,
    /// Time stamp column (s)
    #[arg(long, value_name = "COL")]
    pub time_col: Option<String>,
}

fn pair(v: &[String], flag: &str, what: &str) -> anyhow::Result<[String; 2]> {
    match v {
        [a, b] => Ok([a.clone(), b.clone()]),
        [] => bail!("{flag}: give the two {what} columns (actuator 1, then 2)"),
        _ => bail!("{flag}: expected two {what} columns, got {}", v.len()),
    }
}

impl ReplayColArgs {
    /// The replay's columns from these flags and the channel flags of `data`.
    pub fn columns(&self, data: &DataArgs) -> anyhow::Result<ReplayColumns> {
        // checked in the order of the help: channels, targets, pose, tips, time
        let angles = pair(&data.angle_cols, "--angle-cols", "actuator position")?;
        let torques = pair(&data.torque_cols, "--torque-cols", "actuator load")?;
        let targets = pair(&self.target_cols, "--target-cols", "target position")?;
        let pose = match self.pose_cols.as_slice() {
            [x, y, yaw] => [x.clone(), y.clone(), yaw.clone()],
            [] => bail!("--pose-cols: give the object pose columns x, y and yaw"),
            v => bail!(
                "--pose-cols: expected three columns (x, y, yaw), got {}",
                v.len()
            ),
        };
        if !(data.action_cols.is_empty() || data.action_cols.len() == 2) {
            bail!(
                "--action-cols: expected none or two columns, got {}",
                data.action_cols.len()
            );
        }
        Ok(ReplayColumns {
            angles,
            torques,
            actions: data.action_cols.clone(),
            targets,
            pose,
            tips: if self.tip_cols.is_empty() {
                None
            } else {
                Some(pair(&self.tip_cols, "--tip-cols", "tip force")?)
            },
            time: self
                .time_col
                .clone()
                .context("--time-col: give the column of each step's time stamp (s)")?,
        })
    }
}

/// Reads a recording with the channels the replay needs (targets, pose, tips and time as
/// ground truth), keeping `extra_groups` (e.g. `plan`) as metadata.
pub fn read_recording(
    path: &Path,
    data: &DataArgs,
    rc: &ReplayColArgs,
    extra_groups: &[&str],
) -> anyhow::Result<(Dataset, ReplayColumns)> {
    let cols = rc.columns(data)?;
    let mut opts = data.read_options();
    opts.columns.truth = cols.truth();
    for g in extra_groups {
        if !opts.columns.groups.iter().any(|x| x == g) {
            opts.columns.groups.push(g.to_string());
        }
    }
    let ds = read_dataset(path, &opts).with_context(|| format!("reading {}", path.display()))?;
    Ok((ds, cols))
}

pub fn load_config(path: Option<&Path>) -> anyhow::Result<SimConfig> {
    Ok(match path {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig::default(),
    })
}

/// `simulate --replay`: replays every episode of the recording, writes the replays.
pub fn simulate_replay(
    rec: &Path,
    data: &DataArgs,
    rc: &ReplayColArgs,
    objects: &str,
    steps: usize,
    seed: u64,
    config: Option<&Path>,
    out: &Path,
) -> anyhow::Result<()> {
    let cfg = load_config(config)?;
    let (ds, cols) = read_recording(rec, data, rc, &[])?;
    let objects = select_objects(objects)?;
    let opts = ReplayOptions {
        steps,
        seed,
        noise: true,
    };
    let pb = crate::progress::bar_with(
        ds.len() as u64,
        "replaying [{bar:30}] {pos}/{len} episodes [{elapsed}<{eta}]",
    );
    let t = std::time::Instant::now();
    let (sim, summary) = replay(&cfg, &ds, &cols, &objects, &opts, &|| pb.inc(1))?;
    pb.finish_and_clear();
    write_parquet(&sim, out).with_context(|| format!("writing {}", out.display()))?;
    println!(
        "wrote {}: {} replayed episodes of {} recorded ({} states) in {:.1} s; drops: {}; no grasp: {}{}",
        out.display(),
        summary.episodes,
        ds.len(),
        sim.episodes.iter().map(|e| e.len()).sum::<usize>(),
        t.elapsed().as_secs_f64(),
        summary.drops,
        summary.no_grasp.len(),
        if summary.no_grasp.is_empty() {
            String::new()
        } else {
            format!(" ({})", summary.no_grasp.join(", "))
        }
    );
    Ok(())
}

/// Compare replayed episodes with their recordings, step by step (NRMSE per channel)
#[derive(Args, Debug, Clone)]
pub struct FidelityArgs {
    /// The recording (read with the column flags below)
    #[arg(long, value_name = "FILE")]
    pub real: PathBuf,
    /// Its replay (written by `proprio simulate --replay`)
    #[arg(long, value_name = "FILE")]
    pub sim: PathBuf,
    /// Steps compared from each episode's start
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub steps: usize,
    /// Print the whole report as JSON (per pair, per object, overall)
    #[arg(long)]
    pub json: bool,
    /// Write overlays of real against simulated signals and per-episode scatter plots here
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// Overlays per object
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub overlays: usize,
    #[command(flatten)]
    pub data: DataArgs,
    #[command(flatten)]
    pub replay: ReplayColArgs,
}

/// A fidelity report as text: the NRMSE table and the recordings without a replay.
pub fn print_report(r: &FidelityReport) {
    println!(
        "NRMSE over the first {} steps, zero-referenced (1.0 = no better than predicting no motion); median [q1–q3]:",
        r.steps
    );
    print!("{}", r.markdown());
    println!(
        "Gain of the replay on the recording (least squares, Σ real·sim / Σ real²; 1.0 = the same amplitude), median [q1–q3]:"
    );
    print!("{}", r.gain_markdown());
    if !r.unmatched_real.is_empty() {
        println!(
            "{} recorded episodes have no replay (e.g. no grasp)",
            r.unmatched_real.len()
        );
    }
}

pub fn fidelity(args: &FidelityArgs) -> anyhow::Result<()> {
    let (real, cols) = read_recording(&args.real, &args.data, &args.replay, &[])?;
    let sim = read_dataset(&args.sim, &Default::default())
        .with_context(|| format!("reading {}", args.sim.display()))?;
    let report = run_fidelity(&real, &sim, &cols, args.steps)?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_report(&report);
    }
    if let Some(dir) = &args.plots {
        let files = plots(&report, &real, &sim, &cols, dir, args.overlays)?;
        eprintln!("wrote {} figures to {}", files.len(), dir.display());
    }
    Ok(())
}
