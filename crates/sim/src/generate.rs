//! Many episodes, in parallel (rayon) and deterministic: episode `i` is seeded from
//! `splitmix(seed) + i`, so the same seed gives the identical dataset whatever the thread count,
//! and two seeds give unrelated episodes (a test set simulated with another seed shares no
//! episode with the training set).

use proprio_data::{Channel, Dataset, Episode, Role};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::config::SimConfig;
use crate::episode::{run_episode, EndReason, EpisodeOptions, Session, SimEpisode};
use crate::hand::object_shape;
use crate::objects::ObjectSpec;
use crate::plan::{ActionPlan, PlanSource};
use crate::SimError;

/// The channels of a simulated dataset, in order.
pub fn channels() -> Vec<Channel> {
    let mut c = vec![
        Channel::new("angle_1", Role::Angle),
        Channel::new("angle_2", Role::Angle),
        Channel::new("torque_1", Role::Torque),
        Channel::new("torque_2", Role::Torque),
        Channel::new("action_1", Role::Action),
        Channel::new("action_2", Role::Action),
    ];
    for n in TRUTH_CHANNELS {
        c.push(Channel::new(n, Role::Truth));
    }
    c
}

/// The ground-truth channels stored beside every step (role `truth`, never a feature): the
/// object pose, the joint angles, then the tendon tensions. `render` reads them back by name.
pub const TRUTH_CHANNELS: [&str; 9] = [
    "object_x",
    "object_y",
    "object_yaw",
    "q_proximal_1",
    "q_distal_1",
    "q_proximal_2",
    "q_distal_2",
    "tendon_tension_1",
    "tendon_tension_2",
];

/// What to generate.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// Episodes per object.
    pub episodes: usize,
    /// Actions per episode (random plans; given plans keep their own length, cut to `steps`).
    pub steps: usize,
    pub seed: u64,
    /// Recording sessions K (≥ 1): episode k of an object is in session k mod K.
    pub sessions: usize,
    /// Keep episodes that drop early instead of re-running them.
    pub keep_drops: bool,
    pub plans: PlanSource,
    /// Measurement noise (default on).
    pub noise: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            episodes: 10,
            steps: 100,
            seed: 0,
            sessions: 1,
            keep_drops: false,
            plans: PlanSource::Random,
            noise: true,
        }
    }
}

/// Counts of a generation run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Summary {
    pub episodes: usize,
    /// Episodes re-run because the object dropped before the plan ended.
    pub drops_rerun: usize,
    /// Dropped episodes kept (with `keep_drops`, or when re-runs ran out).
    pub drops_kept: usize,
    pub failed_grasps: usize,
    /// Episodes left out because no grasp succeeded.
    pub no_grasp: usize,
}

/// splitmix64: decorrelates seeds (`seed + i` gives unrelated streams).
pub(crate) fn mix(x: u64) -> u64 {
    // splitmix64
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

struct Job {
    object: usize,
    k: usize,
    index: u64,
}

struct Done {
    ep: SimEpisode,
    reruns: usize,
    failed: usize,
    plan: String,
}

/// Simulates `opts.episodes` episodes of each object. `progress` is called once per finished
/// episode (from worker threads).
pub fn simulate(
    cfg: &SimConfig,
    objects: &[ObjectSpec],
    opts: &SimOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<(Dataset, Summary), SimError> {
    cfg.validate()?;
    if opts.sessions == 0 {
        return Err(SimError::Config("sessions must be ≥ 1".into()));
    }
    if !matches!(opts.plans, PlanSource::Random) && opts.plans.plan(0).is_none() {
        return Err(SimError::Plan("no plans to replay".into()));
    }
    let params = cfg.episode.plan_params();
    let shapes: Vec<_> = objects.iter().map(object_shape).collect();
    let sessions: Vec<Session> = (0..opts.sessions)
        .map(|s| Session::draw(cfg, opts.seed, s))
        .collect();
    let jobs: Vec<Job> = (0..objects.len())
        .flat_map(|o| (0..opts.episodes).map(move |k| (o, k)))
        .enumerate()
        .map(|(i, (object, k))| Job {
            object,
            k,
            index: i as u64,
        })
        .collect();
    let done: Vec<Done> = jobs
        .par_iter()
        .map(|job| {
            let base = mix(opts.seed).wrapping_add(job.index);
            let mut reruns = 0;
            let mut failed = 0;
            loop {
                let seed = mix(base ^ ((reruns as u64) << 48));
                let plan = match opts.plans.plan(job.k) {
                    // Random plans come from the episode's own stream (re-runs draw anew).
                    None => {
                        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed ^ 0x9A4));
                        ActionPlan::random(&params, opts.steps, &mut rng)
                    }
                    Some(p) => ActionPlan {
                        actions: p.actions.into_iter().take(opts.steps).collect(),
                        ..p
                    },
                };
                let eo = EpisodeOptions {
                    plan,
                    session: sessions[job.k % opts.sessions],
                    noise: opts.noise,
                };
                let ep = run_episode(cfg, &shapes[job.object], &eo, seed);
                failed += ep.failed_grasps;
                let rerun = ep.end_reason == EndReason::Dropped
                    && !opts.keep_drops
                    && reruns < cfg.episode.max_reruns;
                if !rerun {
                    progress();
                    return Done {
                        ep,
                        reruns,
                        failed,
                        plan: eo.plan.name,
                    };
                }
                reruns += 1;
            }
        })
        .collect();
    let mut summary = Summary::default();
    let mut episodes = Vec::new();
    for (job, d) in jobs.iter().zip(done) {
        summary.drops_rerun += d.reruns;
        summary.failed_grasps += d.failed;
        if d.ep.end_reason == EndReason::NoGrasp {
            summary.no_grasp += 1;
            continue;
        }
        if d.ep.end_reason == EndReason::Dropped {
            summary.drops_kept += 1;
        }
        let o = &objects[job.object];
        let e = Episode::new(
            format!("{}/{:05}", o.name, job.k),
            o.name.clone(),
            crate::episode::N_CHANNELS,
            d.ep.values,
        )
        .with_meta("category", o.category.clone())
        .with_meta("session", (job.k % opts.sessions).to_string())
        .with_meta("end_reason", d.ep.end_reason.as_str())
        .with_meta("plan", d.plan)
        .with_meta("reruns", d.reruns.to_string())
        .with_meta("failed_grasps", d.failed.to_string())
        .with_meta("source", "proprio-sim");
        episodes.push(e);
    }
    summary.episodes = episodes.len();
    let mut classes: Vec<String> = objects.iter().map(|o| o.name.clone()).collect();
    classes.sort();
    classes.dedup();
    let ds = Dataset::with_classes(channels(), classes, episodes)?;
    Ok((ds, summary))
}
