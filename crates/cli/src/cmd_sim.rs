//! `proprio simulate`: kinesthetic episodes from the physics simulator (proprio-sim);
//! `proprio render`: pictures of a simulated episode.

use std::path::PathBuf;

use anyhow::Context;
use proprio_data::io::{read_dataset, write_parquet};
use proprio_sim::plan::{plans_from_csv, recorded_action_scale};
use proprio_sim::render::{find_episode, frame_steps, no_episode, render_episode, EpisodeView};
use proprio_sim::{
    select_objects, simulate as run_simulation, ActionPlan, PlanSource, SimConfig, SimError,
    SimOptions,
};

/// Simulate episodes of the two-finger OpenHand Model-O grasping and manipulating objects
#[derive(clap::Args, Debug, Clone)]
pub struct SimulateArgs {
    /// Objects: `paper`, `generalization`, `openhand`, `all`, object names, or a JSON outline
    /// file (comma-separated, e.g. `paper,cyl30,mine.json`) [default: paper; with --replay:
    /// all, so that the recording's own objects are found]
    #[arg(long, value_name = "LIST")]
    pub objects: Option<String>,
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
    #[arg(long, value_name = "FILE", conflicts_with = "plans")]
    pub actions: Option<PathBuf>,
    /// Use K pre-defined random plans shared by all objects (episode k of an object runs plan
    /// k mod K), as the paper's pre-defined action sequences; default: a new random plan per
    /// episode
    #[arg(long, value_name = "K")]
    pub plans: Option<usize>,
    /// Seed of the pre-defined plans of --plans (independent of --seed, so that a test set
    /// simulated with another --seed shares them)
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub plan_seed: u64,
    /// Simulator parameters (TOML) overriding the documented defaults
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Output dataset (.parquet)
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Replay every episode of this recording from its own start instead (the object pose,
    /// first-state loads, target positions and time stamps as recorded); the output has the
    /// recording's ids, labels, channel names and units. Needs the column flags below, e.g.
    /// for the OpenHand recordings: --episode-col episode --label-col object --group-col plan
    /// --angle-cols actuator_pos_1,actuator_pos_2 --torque-cols actuator_load_1,actuator_load_2
    /// --action-cols action_1,action_2 --target-cols target_pos_1,target_pos_2 --pose-cols
    /// object_x_m,object_y_m,object_yaw_rad --tip-cols tip_force_1,tip_force_2 --time-col time_s
    #[arg(long, value_name = "REC", conflicts_with_all = ["actions", "plans"])]
    pub replay: Option<PathBuf>,
    #[command(flatten)]
    pub data: crate::args::DataArgs,
    #[command(flatten)]
    pub replay_cols: crate::cmd_replay::ReplayColArgs,
}

pub fn simulate(args: &SimulateArgs) -> anyhow::Result<()> {
    if let Some(rec) = &args.replay {
        // a replay simulates the recording's own objects unless --objects names others
        let objects = args.objects.as_deref().unwrap_or("all");
        return crate::cmd_replay::simulate_replay(
            rec,
            &args.data,
            &args.replay_cols,
            objects,
            args.steps,
            args.seed,
            args.config.as_deref(),
            &args.out,
        );
    }
    let cfg = match &args.config {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig::default(),
    };
    let objects = select_objects(args.objects.as_deref().unwrap_or("paper"))?;
    let plans = match (&args.actions, args.plans) {
        (Some(p), _) => PlanSource::Plans {
            plans: plans_from_csv(p, recorded_action_scale(&cfg))
                .map_err(|e| SimError::Plan(e.to_string()))?,
            steps: None,
        },
        (None, Some(0)) => anyhow::bail!("--plans must be at least 1"),
        (None, Some(k)) => PlanSource::Plans {
            plans: ActionPlan::fixed_set(&cfg.episode.plan_params(), k, args.steps, args.plan_seed),
            steps: None,
        },
        (None, None) => PlanSource::Random,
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
    let pb = crate::progress::bar_with(
        total,
        "simulating [{bar:30}] {pos}/{len} episodes [{elapsed}<{eta}]",
    );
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

/// Draw a simulated episode: the hand, its tendons and the object at evenly spaced steps
#[derive(clap::Args, Debug, Clone)]
pub struct RenderArgs {
    /// Simulated dataset (written by `proprio simulate`; it stores the ground truth drawn)
    #[arg(long, value_name = "FILE")]
    pub data: PathBuf,
    /// Episode id (e.g. `duck/00003`) or index in the file
    #[arg(long, value_name = "ID")]
    pub episode: String,
    /// Picture to write (.png or .svg)
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Number of frames, evenly spaced from the first state to the last
    #[arg(long, default_value_t = 6, value_name = "N")]
    pub frames: usize,
    /// Objects the episodes' labels name, when not built in (a JSON outline file, or a list as
    /// for `simulate`)
    #[arg(long, value_name = "LIST")]
    pub objects: Option<String>,
    /// Simulator parameters (TOML) the data was simulated with, for the hand's geometry
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

pub fn render(args: &RenderArgs) -> anyhow::Result<()> {
    if args.frames == 0 {
        anyhow::bail!("--frames must be at least 1");
    }
    let cfg = match &args.config {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig::default(),
    };
    let ds = read_dataset(&args.data, &Default::default())
        .with_context(|| format!("reading {}", args.data.display()))?;
    let index = find_episode(&ds, &args.episode).with_context(|| {
        format!(
            "{}: {}",
            args.data.display(),
            no_episode(&ds, &args.episode)
        )
    })?;
    let label = &ds.episodes[index].label;
    let object = match &args.objects {
        Some(sel) => Some(
            select_objects(sel)?
                .into_iter()
                .find(|o| &o.name == label)
                .with_context(|| format!("--objects {sel} has no object named `{label}`"))?,
        ),
        None => None,
    };
    let view = EpisodeView::from_dataset(&ds, index, object)?;
    if view.object.is_none() {
        eprintln!(
            "warning: `{label}` is not a built-in object: drawn as a marker (give its outline with --objects FILE.json)"
        );
    }
    let steps = frame_steps(view.states.len(), args.frames);
    render_episode(&cfg, &view, &steps, &args.out)?;
    println!(
        "wrote {}: episode {} ({}), {} frames at steps {:?}",
        args.out.display(),
        view.id,
        view.label,
        steps.len(),
        steps
    );
    Ok(())
}
