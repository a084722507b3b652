//! The simulator against the real hand: `proprio simulate --replay` (in cmd_sim),
//! `proprio fidelity` and `proprio calibrate`. The work is proprio-sim's `replay`, `fidelity`
//! and `calibrate`; this module maps flags to their fields.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;
use proprio_data::io::{read_dataset, write_parquet};
use proprio_data::Dataset;
use proprio_sim::calibrate::{
    calibrate as run_calibration, evaluate, overrides_toml, parse_plans, select_episodes,
    sensor_noise, servo_lag_per_torque, servo_p_gain, write_atomic, CalibrationOptions,
};
use proprio_sim::fidelity::{fidelity as run_fidelity, plots, FidelityReport};
use proprio_sim::replay::{replay, ReplayColumns, ReplayOptions};
use proprio_sim::{select_objects, Registers, SimConfig};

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

fn load_config(path: Option<&Path>) -> anyhow::Result<SimConfig> {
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

fn print_report(r: &FidelityReport) {
    println!(
        "NRMSE over the first {} steps, zero-referenced (1.0 = no better than predicting no motion); median [q1–q3]:",
        r.steps
    );
    print!("{}", r.markdown());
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

/// Fit the simulator's parameters to a recording by replaying it (CMA-ES)
#[derive(Args, Debug, Clone)]
pub struct CalibrateArgs {
    /// The recording (read with the column flags below)
    #[arg(long, value_name = "FILE")]
    pub real: PathBuf,
    /// Plans whose episodes the parameters are fitted to (e.g. `1-6`)
    #[arg(long, value_name = "LIST")]
    pub fit_plans: String,
    /// Plans held out to check the fit (e.g. `7`)
    #[arg(long, value_name = "LIST")]
    pub check_plans: String,
    /// Metadata column holding each episode's plan
    #[arg(long, default_value = "plan", value_name = "COL")]
    pub plan_col: String,
    /// Fitted parameters (TOML, with provenance), to pass as `--config` or to merge into the defaults
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Fit episodes per object in each loss evaluation (spread over the fit plans)
    #[arg(long, default_value_t = 6, value_name = "N")]
    pub fit_episodes: usize,
    /// Check episodes per object (default: all of the check plans)
    #[arg(long, value_name = "N")]
    pub check_episodes: Option<usize>,
    /// CMA-ES generations
    #[arg(long, default_value_t = 30, value_name = "N")]
    pub generations: usize,
    /// CMA-ES population (default: 4 + 3 ln of the number of parameters)
    #[arg(long, value_name = "N")]
    pub population: Option<usize>,
    /// Steps replayed from each episode's start
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub steps: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Start from these parameters (TOML) instead of the defaults
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Objects the labels name (as for `simulate`)
    #[arg(long, default_value = "openhand", value_name = "LIST")]
    pub objects: String,
    #[command(flatten)]
    pub data: DataArgs,
    #[command(flatten)]
    pub replay: ReplayColArgs,
}

pub fn calibrate(args: &CalibrateArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let base = load_config(args.config.as_deref())?;
    let fit_plans = parse_plans(&args.fit_plans).context("--fit-plans")?;
    let check_plans = parse_plans(&args.check_plans).context("--check-plans")?;
    let (real, cols) = read_recording(&args.real, &args.data, &args.replay, &[&args.plan_col])?;
    let objects = select_objects(&args.objects)?;
    let fit = select_episodes(&real, &args.plan_col, &fit_plans, Some(args.fit_episodes))
        .context("--fit-plans")?;
    let check = select_episodes(&real, &args.plan_col, &check_plans, args.check_episodes)
        .context("--check-plans")?;
    let replay_opts = ReplayOptions {
        steps: args.steps,
        seed: args.seed,
        noise: true,
    };
    let regs = Registers::from_config(&base.actuator);
    let counts_per_normalized = regs.normalized_travel * regs.counts_per_turn as f64;
    let (current_noise, position_noise) =
        sensor_noise(&fit, &cols, counts_per_normalized, args.steps)?;
    let mut base = base;
    base.sensor.current_noise_counts = current_noise;
    base.sensor.position_noise_counts = position_noise;
    let lag = servo_lag_per_torque(&fit, &cols, &base, args.steps)?;
    base.actuator.position_p_gain = servo_p_gain(&base, lag);
    eprintln!(
        "fit: {} episodes of plans {}; check: {} episodes of plans {}; from the recordings: current noise σ {current_noise:.2} counts, position noise σ {position_noise:.2} counts, servo lag {lag:.4} rad/N·m (Position P Gain {:.0})",
        fit.len(),
        fit_plans.join(","),
        check.len(),
        check_plans.join(","),
        base.actuator.position_p_gain
    );
    let before = evaluate(&base, &check, &cols, &objects, &replay_opts)?;
    let cache = {
        let mut p = args.out.clone().into_os_string();
        p.push(".evals.jsonl");
        PathBuf::from(p)
    };
    let opts = CalibrationOptions {
        generations: args.generations,
        population: args.population,
        seed: args.seed,
        replay: replay_opts.clone(),
        cache: Some(cache.clone()),
        ..Default::default()
    };
    let pb = crate::progress::bar_with(
        args.generations as u64,
        "calibrating [{bar:30}] {pos}/{len} generations, best loss {msg} [{elapsed}<{eta}]",
    );
    let cal = run_calibration(&base, &fit, &cols, &objects, &opts, &mut |_, best| {
        pb.inc(1);
        pb.set_message(format!("{best:.4}"));
    })?;
    pb.finish_and_clear();
    let mut fitted_cfg = proprio_sim::calibrate::with_values(&base, &cal.parameters, &cal.fitted)?;
    fitted_cfg.replay.camera_mirror_x = cal.camera_mirror_x;
    let after = evaluate(&fitted_cfg, &check, &cols, &objects, &replay_opts)?;
    let med = |r: &FidelityReport| {
        r.channels
            .iter()
            .zip(r.medians())
            .map(|(c, m)| format!("{c} {m:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let command: Vec<String> = std::env::args().collect();
    let header = format!(
        "# proprio-sim parameters fitted by `proprio calibrate` (merge over config/default.toml).\n\
         # command: {}\n\
         # data: {} ({} fit episodes of plans {}, {} per object; check: {} episodes of plans {})\n\
         # CMA-ES: {} generations, {} evaluations ({} from the cache), seed {}\n\
         # loss on the fit episodes (mean capped NRMSE + drops): {:.4} -> {:.4}\n\
         # camera_mirror_x: loss {:.4} unmirrored, {:.4} mirrored -> {}\n\
         # check plans, median NRMSE before: {}\n\
         # check plans, median NRMSE after:  {}\n\
         # sensor noise from the recordings' second differences; servo P gain from their lag per load\n",
        command.join(" "),
        args.real.display(),
        fit.len(),
        fit_plans.join(","),
        args.fit_episodes,
        check.len(),
        check_plans.join(","),
        cal.generations,
        cal.evaluations,
        cal.cached,
        args.seed,
        cal.loss_initial,
        cal.loss_fitted,
        cal.mirror_losses[0],
        cal.mirror_losses[1],
        cal.camera_mirror_x,
        med(&before),
        med(&after),
    );
    let body = overrides_toml(
        &cal.parameters,
        &cal.fitted,
        &[
            ("replay.camera_mirror_x", cal.camera_mirror_x.to_string()),
            ("sensor.current_noise_counts", format!("{current_noise:.4}")),
            (
                "sensor.position_noise_counts",
                format!("{position_noise:.4}"),
            ),
            (
                "actuator.position_p_gain",
                format!("{:.1}", base.actuator.position_p_gain),
            ),
        ],
    );
    // the file must load as a configuration before it is written
    SimConfig::from_toml_overrides(&body).context("the fitted parameters do not load")?;
    write_atomic(&args.out, &format!("{header}\n{body}"))?;
    println!("Check plans before calibration:");
    print_report(&before);
    println!("\nCheck plans after calibration:");
    print_report(&after);
    println!(
        "\nwrote {} (loss {:.4} -> {:.4} on the fit episodes; {} evaluations, cache {}) in {:.0} s",
        args.out.display(),
        cal.loss_initial,
        cal.loss_fitted,
        cal.evaluations,
        cache.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
