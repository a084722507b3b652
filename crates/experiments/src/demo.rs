//! The whole method in a few minutes, without outside data: simulate a small data set of the
//! paper's eight objects, train a recognizer, evaluate it with the majority vote, and
//! recognize one test episode step by step as the live hand would.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use proprio_data::io::write_parquet;
use proprio_recognition::{evaluate, train, Bundle, Evaluation, PipelineConfig, Source};
use proprio_sim::{ActionPlan, PlanSource, SimConfig, SimOptions};

use proprio_zoo::{trainer, ModelKind, ModelSpec, Runtime};

/// What `demo` does; [`DemoOptions::new`] gives the defaults.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// Folder for train.parquet, test.parquet and model.proprio.
    pub out: PathBuf,
    pub seed: u64,
    /// Simulated training episodes per object (default 50: the simulator's signals carry little
    /// shape, and 20 per object left the vote near chance).
    pub train_episodes: usize,
    /// Simulated test episodes per object (default 10).
    pub test_episodes: usize,
    /// Window length `w` (default 50: 52 windows vote in each 100-step episode).
    pub window: usize,
    /// Classifier (default RF).
    pub model: ModelKind,
    /// The simulated hand (default: `SimConfig::default()`, the fitted one).
    pub sim: SimConfig,
}

impl DemoOptions {
    pub fn new(out: impl Into<PathBuf>) -> Self {
        DemoOptions {
            out: out.into(),
            seed: 0,
            train_episodes: 50,
            test_episodes: 10,
            window: 50,
            model: ModelKind::Rf,
            sim: SimConfig::default(),
        }
    }
}

/// What the demo measured.
#[derive(Debug, Clone)]
pub struct DemoSummary {
    pub evaluation: Evaluation,
    /// The step-by-step episode: its id, true label, and per inference (step, prediction,
    /// certainty).
    pub episode: String,
    pub label: String,
    pub steps: Vec<(usize, String, f64)>,
}

/// Runs the demo, writing what it does to `log` as it goes.
pub fn demo(opts: &DemoOptions, log: &mut dyn Write) -> Result<DemoSummary> {
    anyhow::ensure!(
        opts.train_episodes >= 2 && opts.test_episodes >= 1,
        "the demo needs train_episodes ≥ 2 and test_episodes ≥ 1 per object (got {} and {})",
        opts.train_episodes,
        opts.test_episodes
    );
    anyhow::ensure!(
        (1..=101).contains(&opts.window),
        "window = {}: it must lie in 1..=101 (the states of a 100-step episode)",
        opts.window
    );
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let cfg = opts.sim.clone();
    let objects = proprio_sim::paper_objects();
    // One pre-defined action plan for every episode, as the paper (§IV-A).
    let plans = PlanSource::Plans {
        plans: ActionPlan::fixed_set(&cfg.episode.plan_params(), 1, 100, opts.seed),
        steps: None,
    };
    let mut sim = |name: &str, episodes: usize, seed: u64| -> Result<proprio_data::Dataset> {
        let t0 = std::time::Instant::now();
        let o = SimOptions {
            episodes,
            steps: 100,
            seed,
            sessions: 2,
            plans: plans.clone(),
            ..Default::default()
        };
        let (ds, _) = proprio_sim::simulate(&cfg, &objects, &o, &|| {})?;
        let path = opts.out.join(format!("{name}.parquet"));
        write_parquet(&ds, &path)?;
        writeln!(
            log,
            "simulated {}: {} episodes of {} objects in {:.1} s",
            path.display(),
            ds.len(),
            objects.len(),
            t0.elapsed().as_secs_f64()
        )?;
        Ok(ds)
    };
    let train_set = sim("train", opts.train_episodes, opts.seed)?;
    let test_set = sim(
        "test",
        opts.test_episodes,
        opts.seed.wrapping_add(1_000_000),
    )?;

    // The paper's pipeline (angles and torques, zero-referenced) at the demo's window.
    let pipeline = PipelineConfig {
        window: opts.window,
        seed: opts.seed,
        ..Default::default()
    };
    let spec = ModelSpec::new(opts.model);
    let t0 = std::time::Instant::now();
    let (recognizer, summary) = train(
        &train_set,
        &pipeline,
        trainer(&spec, &pipeline, &Runtime::default())?.as_ref(),
    )?;
    let bundle = Bundle {
        recognizer,
        source: Source::default(),
        summary,
        pipeline: Some(pipeline),
        model: Some(spec.to_json()),
    };
    let model = opts.out.join("model.proprio");
    bundle.save(&model)?;
    writeln!(
        log,
        "trained {} on {} windows (angles and torques, w = {}) in {:.1} s: {}",
        opts.model.label(),
        bundle.summary.windows,
        opts.window,
        t0.elapsed().as_secs_f64(),
        model.display()
    )?;

    let rec = &bundle.recognizer;
    let ev = evaluate(rec, &test_set, None)?;
    writeln!(
        log,
        "test set ({} episodes, chance {:.3}): single window accuracy {:.3}, majority vote accuracy {:.3}",
        ev.episode_count,
        1.0 / ev.classes.len() as f64,
        ev.window_accuracy,
        ev.vote_accuracy
    )?;

    // Step by step: the first test episode whose vote is right, else the first.
    let pick = ev
        .episodes
        .iter()
        .find(|e| e.predicted == e.label)
        .or(ev.episodes.first())
        .context("no test episode is as long as the window")?;
    let ep = test_set
        .episodes
        .iter()
        .find(|e| e.id == pick.id)
        .context("evaluated episode not in the test set")?;
    let map = rec.preprocessor.channel_map(&test_set.channels)?;
    let mut stream = rec.stream();
    let mut steps = Vec::new();
    writeln!(
        log,
        "recognizing {} (true object: {}) step by step:",
        ep.id, ep.label
    )?;
    for t in 0..ep.len() {
        let state: Vec<f64> = map.iter().map(|&i| ep.state(t)[i]).collect();
        if let Some(o) = stream.push(&state)? {
            let name = rec.classes[o.prediction].clone();
            if o.windows == 1 || o.step % 10 == 0 || t + 1 == ep.len() {
                writeln!(
                    log,
                    "  step {:3}: {:<12} certainty {:.2} (vote of {} windows)",
                    o.step, name, o.certainty, o.windows
                )?;
            }
            steps.push((o.step, name, o.certainty));
        }
    }
    Ok(DemoSummary {
        episode: ep.id.clone(),
        label: ep.label.clone(),
        steps,
        evaluation: ev,
    })
}
