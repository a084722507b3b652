//! MultiRocket-Hydra's fit (both transforms fitted and applied to the training windows,
//! scalers, ridge, temperature) and prediction (`predict_proba` of the test windows) on
//! OpenHand-shaped windows, against aeon's `MultiRocketHydraClassifier` on exactly the same
//! windows (`aeon_classifier.py` beside this file), as ratios of times.
//!
//! ```text
//! PYTHON=/path/to/python-with-aeon-and-torch cargo bench -p proprio-models --bench multirocket_hydra
//! ```
//!
//! Environment: `PROPRIO_OPENHAND` (path of `train.csv.gz`, default the shared copy),
//! `PROPRIO_MRH_STRIDE` (training stride, default 100: 3,327 windows), `PROPRIO_MRH_TEST_STRIDE`
//! (default 10), `PROPRIO_MRH_SEED` (default 0, both sides), `PROPRIO_AEON=0` to skip aeon,
//! `PYTHON` (default `python3`), `PROPRIO_DUMP_DIR` to keep the windows.
//!
//! Data preparation is the MiniRocket bench's: zero-referenced episodes, channels standardised
//! with the training episodes' statistics, windows of `w = 100` states of the 4 actuator
//! channels, plans 1-5 train, plans 6-7 test. Times are wall clock and CPU (all threads) of
//! the work itself, data in memory; aeon's numba compile and torch import are done before.

use std::path::PathBuf;
use std::time::Instant;

mod common;
use common::*;
use proprio_models::{Classifier, MultiRocketHydra, TrainingSet};

fn env_usize(key: &str, default: usize) -> usize {
    std::env::var(key)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let path = std::env::var_os("PROPRIO_OPENHAND")
        .map(PathBuf::from)
        .or_else(proprio_data::openhand::shared_copy)
        .expect("the OpenHand recordings: set PROPRIO_OPENHAND to train.csv.gz");
    let train_stride = env_usize("PROPRIO_MRH_STRIDE", 100);
    let test_stride = env_usize("PROPRIO_MRH_TEST_STRIDE", 10);
    let seed = env_usize("PROPRIO_MRH_SEED", 0) as u64;
    let threads = rayon::current_num_threads();
    let (classes, mut episodes) = read_openhand(&path);
    let (train, test) = prepare(&mut episodes, train_stride, test_stride);
    let m = classes.len();
    eprintln!(
        "{} episodes, {m} classes: {} train windows (plans 1-5, stride {train_stride}), {} test (plans 6-7, stride {test_stride}), {W} x {} each, {threads} threads",
        episodes.len(),
        train.len(),
        test.len(),
        CHANNELS.len()
    );
    let data = TrainingSet {
        windows: &train,
        n_classes: m,
        class_weight: None,
        seed,
    };
    let trainer = MultiRocketHydra::params().check().unwrap();
    let (model, fit_s, fit_cpu) = timed(|| trainer.fit_multirocket_hydra(&data).unwrap());
    let (p, pred_s, pred_cpu) = timed(|| model.predict_proba(&test));
    let pred: Vec<usize> = p.chunks(m).map(proprio_models::argmax).collect();
    let acc = pred
        .iter()
        .zip(&test.labels)
        .filter(|(a, b)| a == b)
        .count() as f64
        / test.len() as f64;
    // One-window latency: what the live recognizer pays per step.
    let one = test.select(&[0]);
    let reps = 50;
    let t = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(model.predict_proba(&one));
    }
    let latency_ms = t.elapsed().as_secs_f64() * 1e3 / reps as f64;
    eprintln!(
        "proprio: fit {fit_s:.2} s ({fit_cpu:.1} s CPU), predict_proba {pred_s:.2} s ({pred_cpu:.1} s CPU), accuracy {acc:.4}, \
         alpha {:.3}, beta {:.2}, {} + {} features, one-window latency {latency_ms:.2} ms",
        model.alpha(),
        model.inverse_temperature(),
        model.hydra().n_features(),
        model.multirocket().n_features()
    );
    let mut rows = vec![("proprio", (fit_s, fit_cpu, pred_s, pred_cpu, acc))];
    if std::env::var("PROPRIO_AEON").as_deref() != Ok("0") {
        let dir = tempfile::tempdir().unwrap();
        let kept = std::env::var_os("PROPRIO_DUMP_DIR").map(PathBuf::from);
        let d = kept.as_deref().unwrap_or(dir.path());
        if let Some(r) = run_aeon(d, "multirocket-hydra", &train, &test, 0, seed) {
            rows.push(("aeon `MultiRocketHydraClassifier`", r));
        }
    }
    println!();
    println!("| implementation | train windows | test windows | fit s (CPU s) | predict s (CPU s) | fit + predict s | test accuracy | aeon's time / ours (fit, predict, both) |");
    println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    let ours = rows[0].1;
    for (name, r) in &rows {
        let speedup = if name.starts_with("aeon") {
            format!(
                "{:.2}×, {:.2}×, {:.2}×",
                r.0 / ours.0,
                r.2 / ours.2,
                (r.0 + r.2) / (ours.0 + ours.2)
            )
        } else {
            "-".into()
        };
        println!(
            "| {name} | {} | {} | {:.2} ({:.1}) | {:.2} ({:.1}) | {:.2} | {:.4} | {speedup} |",
            train.len(),
            test.len(),
            r.0,
            r.1,
            r.2,
            r.3,
            r.0 + r.2,
            r.4,
        );
    }
    println!(
        "\n({threads} threads; above 1× we are faster; one-window latency {latency_ms:.2} ms)"
    );
}
