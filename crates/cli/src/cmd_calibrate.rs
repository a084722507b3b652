//! `proprio calibrate`: the simulator's parameters fitted to a recording by replaying it
//! (CMA-ES). The work is proprio-sim's `calibrate`; this module maps flags to its fields and
//! writes the fit, with its provenance, as TOML.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use proprio_sim::calibrate::{
    calibrate as run_calibration, evaluate, measure, parse_plans, select_episodes, write_atomic,
    CalibrationOptions,
};
use proprio_sim::fidelity::FidelityReport;
use proprio_sim::replay::ReplayOptions;
use proprio_sim::select_objects;

use crate::args::DataArgs;
use crate::cmd_replay::{load_config, print_report, read_recording, ReplayColArgs};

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
    /// Weight of the object's pose channels (x, y, yaw) in the loss against the actuator
    /// channels (lag, load), which are what the models see (1: all alike)
    #[arg(long, default_value_t = 1.0, value_name = "W", value_parser = weight)]
    pub pose_weight: f64,
    /// Weight of the systematic error (per object and actuator channel, the replays' mean error over
    /// the object's episodes) in the loss; 0 gives the per-episode loss of fits 1-13
    #[arg(long, default_value_t = proprio_sim::calibrate::SYSTEMATIC_WEIGHT, value_name = "W", value_parser = weight)]
    pub systematic_weight: f64,
    /// Weight of the pose gain error (per object and pose channel, how far the median replay's
    /// object moves from as far as the real one) in the loss; 0 gives the loss of fit 14
    #[arg(long, default_value_t = proprio_sim::calibrate::GAIN_WEIGHT, value_name = "W", value_parser = weight)]
    pub gain_weight: f64,
    /// Calibrated parameters to hold at the start's value instead of searching them (e.g.
    /// `finger.joint_friction_per_tension`), comma-separated
    #[arg(long, value_name = "KEYS", value_delimiter = ',')]
    pub hold: Vec<String>,
    /// Steps replayed from each fit episode's start (the recordings run for hundreds of steps;
    /// their later steps hold reversals and held fingers that the first 100 rarely do)
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub steps: usize,
    /// Steps compared on the check plans (default: `--steps`; 100 is the fidelity protocol)
    #[arg(long, value_name = "N")]
    pub check_steps: Option<usize>,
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
    let check_steps = args.check_steps.unwrap_or(args.steps);
    for (flag, n) in [("--steps", args.steps), ("--check-steps", check_steps)] {
        anyhow::ensure!(n >= 2, "{flag}: at least 2 steps are compared, got {n}");
    }
    // a held key that is not a parameter is refused before the recording is read
    CalibrationOptions {
        hold: args.hold.clone(),
        ..Default::default()
    }
    .searched()
    .context("--hold")?;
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
    let check_opts = ReplayOptions {
        steps: check_steps,
        ..replay_opts.clone()
    };
    let (base, measured) = measure(&base, &fit, &cols, args.steps)?;
    eprintln!(
        "fit: {} episodes of plans {}; check: {} episodes of plans {}; from the recordings: current noise σ {:.2} counts, position noise σ {:.2} counts ({}), servo lag {:.4} rad/N·m (Position P Gain {:.0}), travel {}",
        fit.len(),
        fit_plans.join(","),
        check.len(),
        check_plans.join(","),
        measured.noise.current_counts,
        measured.noise.position_counts,
        measured.noise.source(),
        measured.lag_per_torque,
        measured.position_p_gain,
        measured.normalized_travel.map_or_else(
            || format!("{} turn per unit (the configuration's: the positions are not quantised)", base.actuator.normalized_travel),
            |t| format!("{t} turn per unit (from the positions' quantum)")
        )
    );
    let before = evaluate(&base, &check, &cols, &objects, &check_opts)?;
    let cache = {
        let mut p = args.out.clone().into_os_string();
        p.push(".evals.jsonl");
        PathBuf::from(p)
    };
    let opts = CalibrationOptions {
        generations: args.generations,
        population: args.population,
        pose_weight: args.pose_weight,
        systematic_weight: args.systematic_weight,
        gain_weight: args.gain_weight,
        hold: args.hold.clone(),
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
    let fitted_cfg = cal.config(&base)?;
    let after = evaluate(&fitted_cfg, &check, &cols, &objects, &check_opts)?;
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
         # data: {} ({} fit episodes of plans {}, {} per object, first {} steps; check: {} episodes of plans {}, first {} steps)\n\
         # CMA-ES: {} generations, {} evaluations ({} from the cache), seed {}\n\
         # loss on the fit episodes (mean capped NRMSE + drops; pose channels weighted {}, systematic error {}, pose gain error {}): {:.4} -> {:.4}\n\
         # camera_mirror_x: loss {:.4} unmirrored, {:.4} mirrored -> {}\n\
         # check plans, median NRMSE before: {}\n\
         # check plans, median NRMSE after:  {}\n\
         # sensor noise from the recordings' second differences ({}); servo P gain from their lag per load\n",
        command.join(" "),
        args.real.display(),
        fit.len(),
        fit_plans.join(","),
        args.fit_episodes,
        args.steps,
        check.len(),
        check_plans.join(","),
        check_opts.steps,
        cal.generations,
        cal.evaluations,
        cal.cached,
        args.seed,
        args.pose_weight,
        args.systematic_weight,
        args.gain_weight,
        cal.loss_initial,
        cal.loss_fitted,
        cal.mirror_losses[0],
        cal.mirror_losses[1],
        cal.camera_mirror_x,
        med(&before),
        med(&after),
        measured.noise.source(),
    );
    // the file must load as a configuration before it is written
    let body = cal
        .overrides(&base, &measured)
        .context("the fitted parameters do not load")?;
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

fn weight(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(w) if w.is_finite() && w >= 0.0 => Ok(w),
        _ => Err(format!("`{s}`: expected a weight ≥ 0")),
    }
}
