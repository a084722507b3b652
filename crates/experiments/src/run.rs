//! The run: datasets (simulated once, cached), units of work (one fit and its scores),
//! the cache under `DIR/cache/<protocol hash>/` that lets an interrupted run resume, and the
//! progress view.
//!
//! Every file of the cache is written to a temporary file beside it and renamed into place
//! (`write_parquet`, `Bundle::save`, [`write_json`]), so that the shards of a run on a shared
//! file system ([`crate::reproduce_shard`]) never read a half-written one. The datasets depend
//! on the protocol and the seed alone: shards that simulate one at the same time write the
//! same data, and whichever rename comes last leaves a complete file.

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use proprio_data::io::{read_dataset, write_parquet, ReadOptions};
use proprio_data::{Dataset, EndReason, Role};
use proprio_recognition::cv::group_folds;
use proprio_recognition::{
    episode_scores, train, Bundle, ClassWeight, EpisodeScores, FeatureSet, PipelineConfig, Source,
};
use serde::{Deserialize, Serialize};

use crate::protocol::Protocol;
use proprio_zoo::{ModelKind, Runtime};

/// The feature combinations of Table I.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Features {
    Torques,
    TorquesActions,
    TorquesAngles,
    All,
}

impl Features {
    pub const TABLE1: [Features; 4] = [
        Features::Torques,
        Features::TorquesActions,
        Features::TorquesAngles,
        Features::All,
    ];

    /// Short name, also the key of [`crate::paper::table1`].
    pub fn name(self) -> &'static str {
        match self {
            Features::Torques => "torques",
            Features::TorquesActions => "torques,actions",
            Features::TorquesAngles => "torques,angles",
            Features::All => "all",
        }
    }

    /// The paper's row label.
    pub fn label(self) -> &'static str {
        match self {
            Features::Torques => "Torques (2)",
            Features::TorquesActions => "Torques and actions (4)",
            Features::TorquesAngles => "Torques and angles (4)",
            Features::All => "Torq., ang. and act. (6)",
        }
    }

    fn key(self) -> &'static str {
        match self {
            Features::Torques => "t",
            Features::TorquesActions => "ta",
            Features::TorquesAngles => "tq",
            Features::All => "all",
        }
    }

    /// The recognition core's feature set: angles, torques and actions only (never truth).
    pub fn set(self) -> FeatureSet {
        FeatureSet::Roles(match self {
            Features::Torques => vec![Role::Torque],
            Features::TorquesActions => vec![Role::Torque, Role::Action],
            Features::TorquesAngles => vec![Role::Angle, Role::Torque],
            Features::All => vec![Role::Angle, Role::Torque, Role::Action],
        })
    }
}

/// Which data a unit trains and tests on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Split {
    /// Trained on the simulated training set (a fraction of it, one of `repeats` parts), tested
    /// on the simulated test set and on the generalization set.
    Sim { fraction_pct: u32, part: usize },
    /// The real recordings: trained on all plans but the fold's, tested on the fold's.
    Real { fold: usize },
    /// The real recordings replayed on the simulator ([`Replayed`]), cross-validated by plan
    /// as `Real`.
    Replay { fold: usize },
    /// The real episodes that were replayed, cut to their replay's length, cross-validated by
    /// plan as `Real`: the real side of the comparison with `Replay`.
    RealReplayed { fold: usize },
    /// Trained on every replay, tested on the real episodes that were replayed.
    SimToReal,
}

/// One fit and what it is scored on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Unit {
    pub model: ModelKind,
    pub features: Features,
    pub window: usize,
    pub split: Split,
    /// Seed of the fit (repeats of the window-length curve differ by it).
    pub repeat: usize,
}

impl Unit {
    /// A fit on the whole simulated training set.
    pub fn sim(model: ModelKind, features: Features, window: usize) -> Unit {
        Unit {
            model,
            features,
            window,
            split: Split::Sim {
                fraction_pct: 100,
                part: 0,
            },
            repeat: 0,
        }
    }

    /// A file-name key, unique per unit.
    pub fn key(&self) -> String {
        let split = match self.split {
            Split::Sim { fraction_pct, part } => format!("sim-f{fraction_pct}-p{part}"),
            Split::Real { fold } => format!("real-fold{fold}"),
            Split::Replay { fold } => format!("replay-fold{fold}"),
            Split::RealReplayed { fold } => format!("realcut-fold{fold}"),
            Split::SimToReal => "sim2real".into(),
        };
        format!(
            "{}_{}_w{}_{}_r{}",
            self.model.name(),
            self.features.key(),
            self.window,
            split,
            self.repeat
        )
    }
}

/// Scores of a unit: on the simulated test and generalization sets, or on a real fold.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct UnitScores {
    pub classes: Vec<String>,
    pub train_windows: usize,
    pub fit_seconds: f64,
    pub test: Vec<EpisodeScores>,
    pub generalization: Vec<EpisodeScores>,
}

/// What `reproduce` was asked to do.
#[derive(Debug, Clone)]
pub struct Options {
    pub out: PathBuf,
    pub protocol: Protocol,
    pub seed: u64,
    /// The real recordings (e.g. [`proprio_data::openhand::shared_copy`]); `None` skips
    /// experiment 10.
    pub openhand: Option<PathBuf>,
    /// The simulated hand of every simulated episode and of the replays (default: the
    /// simulator's default configuration; e.g. a fitted one of `proprio calibrate`).
    pub sim: proprio_sim::SimConfig,
    /// Draw a progress bar (on a terminal).
    pub progress: bool,
    /// What the report does with units not in the cache.
    pub missing: Missing,
}

/// What the report does with a unit that is not in the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Missing {
    /// Compute it here: an interrupted run resumes.
    #[default]
    Compute,
    /// Compute nothing and fail, naming every missing unit: the report of a sharded run
    /// ([`crate::reproduce_shard`]), which must find all of its shards' units.
    Fail,
}

impl Missing {
    pub const ALL: [Missing; 2] = [Missing::Compute, Missing::Fail];

    /// The name `--missing` takes.
    pub fn name(self) -> &'static str {
        match self {
            Missing::Compute => "compute",
            Missing::Fail => "fail",
        }
    }

    /// Parses `--missing`.
    pub fn parse(s: &str) -> Result<Missing, String> {
        Missing::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| {
                format!(
                    "`{s}`: expected {}",
                    Missing::ALL.map(|m| m.name()).join(" or ")
                )
            })
    }
}

/// The three simulated datasets and the real one.
pub struct Data {
    pub train: Dataset,
    pub test: Dataset,
    pub generalization: Dataset,
    pub real: Option<Dataset>,
    /// Size of each simulated set, and the seconds spent simulating (0 when cached).
    pub simulated_seconds: f64,
}

/// The real recordings replayed on the run's simulated hand ([`Options::sim`]), each from
/// its own recorded start with its recorded targets (`proprio_sim::replay`), and the same real
/// episodes cut to their replay's length, so that both sides have the same episodes and steps.
pub struct Replayed {
    pub replay: Dataset,
    pub real: Dataset,
    /// Recorded episodes left out because no simulated grasp held.
    pub no_grasp: usize,
    /// Replays that dropped the object before their recording ended.
    pub drops: usize,
}

/// A run in progress: options, cache and progress.
pub struct Runner {
    pub opts: Options,
    pub cache: PathBuf,
    pub bar: ProgressBar,
    data: OnceLock<Data>,
    replayed: OnceLock<Replayed>,
    started: Instant,
}

fn hash_of(v: &impl Serialize) -> String {
    let mut h = DefaultHasher::new();
    serde_json::to_string(v).expect("serializes").hash(&mut h);
    format!("{:016x}", h.finish())
}

/// Part of the cache's name: bump it whenever a change to the simulator, the pipeline or a
/// classifier's training changes what a unit computes, so that a rerun in an old folder starts
/// afresh instead of mixing old results with new. 2: the simulator without friction in the
/// position pass and the networks' delay augmentation (Dec 2026). 3: multibody finger joints.
/// 4: the simulator's configuration always in the tag (a new default hand, fit 15, gets its
/// own cache without a bump).
const CACHE_GENERATION: u32 = 4;

impl Runner {
    pub fn new(opts: Options) -> Result<Runner> {
        opts.protocol.validate()?;
        // Everything a cached result depends on names its folder: a rerun with other sizes or
        // another seed never reads stale results.
        // The real recordings by path and size, so another file gets its own cache.
        let openhand = opts.openhand.as_ref().map(|p| {
            let len = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
            (p.display().to_string(), len)
        });
        // The extras only add units, each keyed by its model (`Unit::key`): left out, so that a
        // run with other extras shares the cache and its units of the paper's models.
        let tagged = Protocol {
            extras: Vec::new(),
            real_extras: Vec::new(),
            ..opts.protocol.clone()
        };
        let tag = hash_of(&(
            &tagged,
            opts.seed,
            env!("CARGO_PKG_VERSION"),
            CACHE_GENERATION,
            openhand,
            // The hand simulated, default or not: a change of the default is a new cache.
            hash_of(&opts.sim),
        ));
        let cache = opts
            .out
            .join("cache")
            .join(format!("{}-{}", opts.protocol.name, tag));
        for sub in ["data", "models", "scores"] {
            std::fs::create_dir_all(cache.join(sub))
                .with_context(|| format!("creating {}", cache.join(sub).display()))?;
        }
        let bar = if opts.progress {
            ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr())
        } else {
            ProgressBar::hidden()
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} fits, eta {eta} | {prefix} {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        Ok(Runner {
            opts,
            cache,
            bar,
            data: OnceLock::new(),
            replayed: OnceLock::new(),
            started: Instant::now(),
        })
    }

    /// Seconds since the run started.
    pub fn elapsed(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The datasets, simulated (or read from the cache) on first use.
    pub fn data(&self) -> Result<&Data> {
        if let Some(d) = self.data.get() {
            return Ok(d);
        }
        let d = self.load_data()?;
        Ok(self.data.get_or_init(|| d))
    }

    /// The replays of the real recordings (`None` without them), replayed on first use or
    /// read from the cache.
    pub fn replayed(&self) -> Result<Option<&Replayed>> {
        if let Some(r) = self.replayed.get() {
            return Ok(Some(r));
        }
        let Some(real) = &self.data()?.real else {
            return Ok(None);
        };
        let path = self.cache.join("data").join("replay.parquet");
        let (replay, no_grasp) = if path.exists() {
            let replay = read_dataset(&path, &ReadOptions::default())
                .with_context(|| format!("reading the cached replay {}", path.display()))?;
            let n = real.len() - replay.len();
            (replay, n)
        } else {
            self.bar
                .set_message("replaying the real recordings on the simulator");
            let (replay, summary) = proprio_sim::replay::replay(
                &self.opts.sim,
                real,
                &proprio_sim::replay::ReplayColumns::openhand(),
                &proprio_sim::openhand_objects(),
                &proprio_sim::replay::ReplayOptions {
                    steps: self.opts.protocol.steps,
                    seed: self.opts.seed,
                    noise: true,
                },
                &|| {},
            )?;
            write_parquet(&replay, &path)?;
            (replay, summary.no_grasp.len())
        };
        let drops = replay
            .episodes
            .iter()
            .filter(|e| e.get("end_reason") == Some(EndReason::Dropped.as_str()))
            .count();
        // The real side: the replayed episodes, cut to the replay's length.
        let by_id: std::collections::HashMap<&str, usize> = real
            .episodes
            .iter()
            .enumerate()
            .map(|(i, e)| (e.id.as_str(), i))
            .collect();
        let mut cut = Vec::with_capacity(replay.len());
        for e in &replay.episodes {
            let r = &real.episodes[*by_id
                .get(e.id.as_str())
                .with_context(|| format!("replayed episode `{}` is not recorded", e.id))?];
            let mut r = r.clone();
            r.values.truncate(e.len() * r.n_channels);
            cut.push(r);
        }
        let real_cut = Dataset::with_classes(real.channels.clone(), real.classes.clone(), cut)?;
        let out = Replayed {
            replay,
            real: real_cut,
            no_grasp,
            drops,
        };
        Ok(Some(self.replayed.get_or_init(|| out)))
    }

    fn load_data(&self) -> Result<Data> {
        let p = &self.opts.protocol;
        let cfg = self.opts.sim.clone();
        let t0 = Instant::now();
        let s0 = self.opts.seed;
        let mut simulated = false;
        let mut sim = |name: &str,
                       objects: Vec<proprio_sim::ObjectSpec>,
                       episodes: usize,
                       seed: u64|
         -> Result<Dataset> {
            let path = self.cache.join("data").join(format!("{name}.parquet"));
            if path.exists() {
                return read_dataset(&path, &ReadOptions::default())
                    .with_context(|| format!("reading the cached {}", path.display()));
            }
            simulated = true;
            self.bar.set_prefix("simulating");
            self.bar.set_message(format!(
                "{name}: {} objects × {episodes} episodes",
                objects.len()
            ));
            // The plans depend on the run's seed only: the test sets replay the training
            // set's plans, as on the real rig.
            let plans = match p.plans {
                Some(k) => proprio_sim::PlanSource::Plans {
                    plans: proprio_sim::ActionPlan::fixed_set(
                        &cfg.episode.plan_params(),
                        k,
                        p.steps,
                        s0,
                    ),
                    steps: None,
                },
                None => proprio_sim::PlanSource::Random,
            };
            let opts = proprio_sim::SimOptions {
                episodes,
                steps: p.steps,
                seed,
                sessions: p.sessions,
                plans,
                ..Default::default()
            };
            let (ds, _) = proprio_sim::simulate(&cfg, &objects, &opts, &|| {})
                .with_context(|| format!("simulating the {name} set"))?;
            write_parquet(&ds, &path).with_context(|| format!("writing {}", path.display()))?;
            Ok(ds)
        };
        let s = self.opts.seed;
        let train = sim("train", proprio_sim::paper_objects(), p.train_episodes, s)?;
        let test = sim(
            "test",
            proprio_sim::paper_objects(),
            p.test_episodes,
            s.wrapping_add(1_000_000),
        )?;
        let generalization = sim(
            "generalization",
            proprio_sim::generalization_objects(),
            p.generalization_episodes,
            s.wrapping_add(2_000_000),
        )?;
        let simulated_seconds = if simulated {
            t0.elapsed().as_secs_f64()
        } else {
            0.0
        };
        let real = match &self.opts.openhand {
            None => None,
            Some(path) => Some(read_openhand(path)?),
        };
        Ok(Data {
            train,
            test,
            generalization,
            real,
            simulated_seconds,
        })
    }

    fn scores_path(&self, u: &Unit) -> PathBuf {
        self.cache.join("scores").join(format!("{}.json", u.key()))
    }

    /// Whether a unit's scores are cached.
    pub fn is_done(&self, u: &Unit) -> bool {
        self.scores_path(u).exists()
    }

    /// Runs `units` that are not cached yet, in order, advancing the bar.
    pub fn run_units(&self, experiment: &str, units: &[Unit]) -> Result<()> {
        self.bar.set_prefix(experiment.to_string());
        for u in units {
            self.ensure(u)
                .with_context(|| format!("{experiment}: {}", u.key()))?;
            self.bar.inc(1);
        }
        Ok(())
    }

    /// Runs a unit unless it is cached; whether it ran.
    pub fn ensure(&self, u: &Unit) -> Result<bool> {
        if self.is_done(u) {
            return Ok(false);
        }
        self.bar.set_message(u.key());
        self.run_unit(u)?;
        Ok(true)
    }

    /// The cached scores of a unit (it must have run).
    pub fn scores(&self, u: &Unit) -> Result<UnitScores> {
        let path = self.scores_path(u);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {} (has the unit run?)", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
    }

    fn run_unit(&self, u: &Unit) -> Result<()> {
        let data = self.data()?;
        let p = &self.opts.protocol;
        // Training data, test data, training stride, class weights.
        let (train_ds, real_test, stride, class_weight) = match u.split {
            Split::Sim { fraction_pct, part } => {
                let idx = fraction_part(&data.train, fraction_pct as f64 / 100.0, part, p.repeats);
                let stride = p.train_stride(p.steps + 1, u.window);
                (data.train.subset(&idx), None, stride, ClassWeight::None)
            }
            Split::Real { fold } | Split::Replay { fold } | Split::RealReplayed { fold } => {
                let ds = match u.split {
                    Split::Real { .. } => data.real.as_ref(),
                    Split::Replay { .. } => self.replayed()?.map(|r| &r.replay),
                    _ => self.replayed()?.map(|r| &r.real),
                };
                let Some(ds) = ds else {
                    bail!("the real recordings were not given");
                };
                let (train_idx, test_idx) = real_fold(ds, p.real_folds, fold)?;
                // The real classes are imbalanced (cyl30 is half the episodes).
                (
                    ds.subset(&train_idx),
                    Some(ds.subset(&test_idx)),
                    p.real_stride,
                    ClassWeight::Balanced,
                )
            }
            Split::SimToReal => {
                let Some(r) = self.replayed()? else {
                    bail!("the real recordings were not given");
                };
                (
                    r.replay.clone(),
                    Some(r.real.clone()),
                    p.real_stride,
                    ClassWeight::Balanced,
                )
            }
        };
        let cfg = PipelineConfig {
            features: u.features.set(),
            window: u.window,
            stride,
            class_weight,
            seed: self
                .opts
                .seed
                .wrapping_mul(1_000_003)
                .wrapping_add(u.repeat as u64 * 7919 + u.window as u64),
            ..Default::default()
        };
        let spec = p.budget.spec(u.model);
        let trainer = proprio_zoo::trainer(&spec, &cfg, &Runtime::default())?;
        let t0 = Instant::now();
        let (rec, summary) = train(&train_ds, &cfg, trainer.as_ref())?;
        let fit_seconds = t0.elapsed().as_secs_f64();
        let bundle = Bundle {
            recognizer: rec,
            source: Source {
                episode_col: None,
                label_col: None,
                settings: vec![("reproduce".into(), u.key())],
            },
            summary,
            pipeline: Some(cfg),
            model: Some(spec.to_json()),
        };
        bundle.save(&self.cache.join("models").join(format!("{}.model", u.key())))?;
        let rec = &bundle.recognizer;
        let (test, generalization) = match &real_test {
            None => (
                episode_scores(rec, &data.test)?,
                episode_scores(rec, &data.generalization)?,
            ),
            Some(t) => (episode_scores(rec, t)?, Vec::new()),
        };
        let out = UnitScores {
            classes: rec.classes.clone(),
            train_windows: bundle.summary.windows,
            fit_seconds,
            test,
            generalization,
        };
        write_json(&self.scores_path(u), &out)
    }
}

/// Per object, a contiguous block of `fraction` of its episodes in recording order, starting
/// at part `part` of `parts` (wrapping): the paper's "picked without shuffling", retrained on
/// different parts.
pub fn fraction_part(ds: &Dataset, fraction: f64, part: usize, parts: usize) -> Vec<usize> {
    let mut out = Vec::new();
    for class in &ds.classes {
        let idx: Vec<usize> = (0..ds.len())
            .filter(|&i| ds.episodes[i].label == *class)
            .collect();
        let n = idx.len();
        if n == 0 {
            continue;
        }
        let take = fraction_take(fraction, n);
        let start = if take == n {
            0
        } else {
            part * n / parts.max(1)
        };
        out.extend((0..take).map(|k| idx[(start + k) % n]));
    }
    out.sort_unstable();
    out
}

/// Episodes of an object of `n` that [`fraction_part`] takes for `fraction` (at least one).
pub(crate) fn fraction_take(fraction: f64, n: usize) -> usize {
    ((fraction * n as f64).round() as usize).clamp(1, n.max(1))
}

/// Training and test episode indices of fold `fold` of the real recordings, by plan.
pub fn real_fold(ds: &Dataset, folds: usize, fold: usize) -> Result<(Vec<usize>, Vec<usize>)> {
    let groups = ds.groups("plan")?;
    let f = group_folds(&groups, folds)?;
    let test = f[fold].1.clone();
    let train = (0..ds.len())
        .filter(|j| test.binary_search(j).is_err())
        .collect();
    Ok((train, test))
}

/// Reads the OpenHand recordings with the columns of its README.
pub fn read_openhand(path: &Path) -> Result<Dataset> {
    let opts = ReadOptions {
        format: None,
        columns: proprio_data::openhand::columns(),
    };
    read_dataset(path, &opts)
        .with_context(|| format!("reading the real recordings {}", path.display()))
}

/// Writes JSON atomically (a temporary file, then a rename).
pub fn write_json(path: &Path, v: &impl Serialize) -> Result<()> {
    let bytes = serde_json::to_vec(v)?;
    write_atomic(path, &bytes)
}

/// Writes bytes atomically (a temporary file beside `path`, then a rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    proprio_recognition::bundle::write_atomic(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}
