//! MiniRocket's fit (transform fit, transform of the training windows, ridge, temperature) and
//! prediction (transform and ridge on the test windows) on OpenHand-shaped windows, against
//! aeon's `MiniRocketClassifier` on exactly the same windows (`aeon_minirocket.py` beside this
//! file).
//!
//! ```text
//! cargo bench -p proprio-models --bench minirocket
//! PYTHON=/path/to/python-with-aeon cargo bench -p proprio-models --bench minirocket
//! ```
//!
//! Environment: `PROPRIO_OPENHAND` (path of `train.csv.gz`, default the shared copy),
//! `PROPRIO_MR_STRIDE` (training stride, default 100: about 2,900 windows; the ridge's cost
//! grows with the cube of the smaller of windows and features), `PROPRIO_MR_TEST_STRIDE`
//! (default 10), `PROPRIO_MR_FEATURES` (default 10,000), `PROPRIO_MR_SEED` (default 0, both
//! sides), `PROPRIO_AEON=0` to skip aeon,
//! `PYTHON` (default `python3`; it needs `aeon`), `PROPRIO_DUMP_DIR` to keep the windows.
//!
//! Times are wall clock and CPU (all threads) of the work itself, data in memory. aeon's
//! numba functions are compiled (or loaded from numba's cache) by a warm-up fit on a few
//! windows before timing; its one-time compile is printed separately.
//!
//! Data preparation is the classifiers bench's (paper §II-C): zero-referenced episodes,
//! channels standardised with the training episodes' statistics, windows of `w = 100` states
//! of the 4 actuator channels, plans 1-5 train, plans 6-7 test.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

mod common;
use common::*;
use proprio_models::{Classifier, MiniRocket, TrainingSet};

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
    let train_stride = env_usize("PROPRIO_MR_STRIDE", 100);
    let test_stride = env_usize("PROPRIO_MR_TEST_STRIDE", 10);
    let n_features = env_usize("PROPRIO_MR_FEATURES", 10_000);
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
        seed: env_usize("PROPRIO_MR_SEED", 0) as u64,
    };
    let trainer = MiniRocket::params().n_features(n_features).check().unwrap();
    let (model, fit_s, fit_cpu) = timed(|| trainer.fit_minirocket(&data).unwrap());
    let (features, tr_s, tr_cpu) = timed(|| model.transform().transform(&test).unwrap());
    drop(features);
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
    let reps = 200;
    let t = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(model.predict_proba(&one));
    }
    let latency_ms = t.elapsed().as_secs_f64() * 1e3 / reps as f64;
    let mut rows = vec![("proprio".to_string(), fit_s, fit_cpu, pred_s, pred_cpu, acc)];
    eprintln!(
        "proprio: fit {fit_s:.2} s ({fit_cpu:.1} s CPU), test transform {tr_s:.2} s ({tr_cpu:.1} s CPU), predict_proba {pred_s:.2} s ({pred_cpu:.1} s CPU), \
         accuracy {acc:.4}, alpha {:.3}, beta {:.2}, {} features, one-window latency {latency_ms:.3} ms",
        model.alpha(),
        model.inverse_temperature(),
        model.transform().n_features()
    );

    if std::env::var("PROPRIO_AEON").as_deref() != Ok("0") {
        let dir = tempfile::tempdir().unwrap();
        let kept = std::env::var_os("PROPRIO_DUMP_DIR").map(PathBuf::from);
        let d = kept.as_deref().unwrap_or(dir.path());
        std::fs::create_dir_all(d).unwrap();
        write_f32(&d.join("x_train.f32"), &train.data);
        write_i32(&d.join("y_train.i32"), &train.labels);
        write_f32(&d.join("x_test.f32"), &test.data);
        write_i32(&d.join("y_test.i32"), &test.labels);
        std::fs::write(
            d.join("shape.json"),
            format!(
                "{{\"n_train\": {}, \"n_test\": {}, \"w\": {W}, \"c\": {}, \"n_features\": {n_features}, \"threads\": {threads}, \"seed\": {}}}",
                train.len(),
                test.len(),
                CHANNELS.len(),
                data.seed
            ),
        )
        .unwrap();
        let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/aeon_minirocket.py");
        eprintln!("running {python} {} {}", script.display(), d.display());
        let out = Command::new(&python)
            .arg(&script)
            .arg(d)
            .output()
            .expect("run python");
        eprint!("{}", String::from_utf8_lossy(&out.stderr));
        if !out.status.success() {
            eprintln!("aeon run failed (pip install aeon, or PYTHON=...)");
        }
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() == 6 && f[0] == "aeon" {
                let v: Vec<f64> = f[1..].iter().map(|x| x.parse().unwrap()).collect();
                rows.push(("aeon".into(), v[0], v[1], v[2], v[3], v[4]));
            }
        }
    }
    println!();
    println!("| implementation | train windows | test windows | fit s (CPU s) | predict s (CPU s) | test accuracy | fit vs aeon (wall / CPU) | predict vs aeon (wall / CPU) |");
    println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    let aeon = rows.iter().find(|r| r.0 == "aeon").cloned();
    for r in &rows {
        let ratio = |a: f64, ac: f64, b: Option<(f64, f64)>| {
            b.map_or("-".to_string(), |(b, bc)| {
                format!("{:.2}× / {:.2}×", a / b, ac / bc)
            })
        };
        println!(
            "| {} | {} | {} | {:.2} ({:.1}) | {:.2} ({:.1}) | {:.4} | {} | {} |",
            r.0,
            train.len(),
            test.len(),
            r.1,
            r.2,
            r.3,
            r.4,
            r.5,
            ratio(r.1, r.2, aeon.as_ref().map(|a| (a.1, a.2))),
            ratio(r.3, r.4, aeon.as_ref().map(|a| (a.3, a.4))),
        );
    }
    println!("\n(ratios: time / aeon's time, below 1 is faster; {threads} threads; one-window latency {latency_ms:.3} ms)");
}
