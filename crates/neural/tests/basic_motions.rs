//! Acceptance on UEA BasicMotions (window 100 = the whole series, 6 channels, 4 classes,
//! 40 train / 40 test, channels standardised with the training statistics) with each
//! network's default hyper-parameters, asserting the targets: TCN ≥ 0.95, LSTM ≥ 0.90,
//! FC-NN ≥ 0.90 test accuracy. Ignored by default (about 1–2 min in release on 2 idle cores,
//! most of it the TCN):
//!
//! `cargo test --release -p proprio-neural --test basic_motions -- --ignored --nocapture`
//!
//! With the defaults all three pass (seeds 0–2; see the crate README, "BasicMotions"); the
//! FC-NN and the TCN owe it to their default delay augmentation (`PROPRIO_BM_AUGMENT=none`
//! gives about 0.8). It prints each network's accuracy, best epoch and test confusion matrix.
//! `PROPRIO_BM_NETS=tcn,lstm` restricts the networks, `PROPRIO_BM_SEED` sets the seed (0);
//! `PROPRIO_BM_EPOCHS`, `PROPRIO_BM_BATCH`, `PROPRIO_BM_PATIENCE`, `PROPRIO_BM_VAL`,
//! `PROPRIO_BM_LR` (start rate), `PROPRIO_BM_L1`, `PROPRIO_BM_L1_SCOPE` (`all|head`),
//! `PROPRIO_BM_DROPOUT`, `PROPRIO_BM_INIT` (`glorot_uniform|he_normal`) and
//! `PROPRIO_BM_AUGMENT` (`delay|none`) override the
//! defaults, and `PROPRIO_BM_LOG=DIR` writes each fit's CSV log there.

use std::path::{Path, PathBuf};

use proprio_data::Windows;
use proprio_models::{Classifier, TrainingSet};
use proprio_neural::{Network, NeuralParams};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/uea/BasicMotions")
}

/// Minimal `.ts` reader: after `@data`, one case per line, dimensions separated by `:`, values
/// by `,`, the class label last. Returns `[case][step][channel]` windows.
fn read_ts(path: &Path, classes: &mut Vec<String>) -> Windows {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut in_data = false;
    let mut out: Option<Windows> = None;
    let mut case = 0;
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if !in_data {
            if line.eq_ignore_ascii_case("@data") {
                in_data = true;
            } else if let Some(rest) = line.strip_prefix("@classLabel true") {
                if classes.is_empty() {
                    classes.extend(rest.split_whitespace().map(String::from));
                }
            }
            continue;
        }
        let mut parts: Vec<&str> = line.split(':').collect();
        let label = parts.pop().unwrap().trim();
        let dims: Vec<Vec<f32>> = parts
            .iter()
            .map(|d| {
                d.split(',')
                    .map(|v| v.trim().parse::<f32>().unwrap())
                    .collect()
            })
            .collect();
        let (c, w) = (dims.len(), dims[0].len());
        let ws = out.get_or_insert_with(|| Windows::new(w, c));
        let mut v = Vec::with_capacity(w * c);
        for t in 0..w {
            for d in &dims {
                v.push(d[t]);
            }
        }
        let k = classes
            .iter()
            .position(|s| s == label)
            .expect("known label");
        ws.push(&v, k, case, 0);
        case += 1;
    }
    out.expect("cases")
}

/// Standardises every channel with the training mean and deviation (what the pipeline does).
fn standardise(train: &mut Windows, test: &mut Windows) {
    let c = train.c;
    let n = (train.data.len() / c) as f64;
    for ch in 0..c {
        let vals = train.data.iter().skip(ch).step_by(c).map(|&v| v as f64);
        let mean = vals.clone().sum::<f64>() / n;
        let sd = (vals.map(|v| (v - mean).powi(2)).sum::<f64>() / n)
            .sqrt()
            .max(1e-12);
        for w in [&mut *train, &mut *test] {
            for v in w.data.iter_mut().skip(ch).step_by(c) {
                *v = ((*v as f64 - mean) / sd) as f32;
            }
        }
    }
}

#[test]
#[ignore = "BasicMotions acceptance: minutes on 2 cores"]
fn basic_motions_defaults_reach_the_targets() {
    let mut classes = Vec::new();
    let mut train = read_ts(&dir().join("BasicMotions_TRAIN.ts"), &mut classes);
    let mut test = read_ts(&dir().join("BasicMotions_TEST.ts"), &mut classes);
    assert_eq!((train.w, train.c, classes.len()), (100, 6, 4));
    assert_eq!((train.len(), test.len()), (40, 40));
    standardise(&mut train, &mut test);
    let seed: u64 = std::env::var("PROPRIO_BM_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let nets: Vec<Network> = match std::env::var("PROPRIO_BM_NETS") {
        Ok(s) => s.split(',').map(|n| n.parse().unwrap()).collect(),
        Err(_) => Network::ALL.to_vec(),
    };
    let mut failures = Vec::new();
    for net in nets {
        let target = if net == Network::Tcn { 0.95 } else { 0.90 };
        let t0 = std::time::Instant::now();
        let data = TrainingSet {
            windows: &train,
            n_classes: 4,
            class_weight: None,
            seed,
        };
        let mut p = NeuralParams::new(net);
        let env = |k: &str| std::env::var(k).ok().and_then(|s| s.parse::<usize>().ok());
        if let Some(e) = env("PROPRIO_BM_EPOCHS") {
            p = p.epochs(e);
        }
        if let Some(b) = env("PROPRIO_BM_BATCH") {
            p = p.batch_size(b);
        }
        if let Some(k) = env("PROPRIO_BM_PATIENCE") {
            p = p.patience(k);
        }
        if let Some(v) = std::env::var("PROPRIO_BM_VAL")
            .ok()
            .and_then(|s| s.parse().ok())
        {
            p = p.val_fraction(v);
        }
        let envf = |k: &str| std::env::var(k).ok().and_then(|s| s.parse::<f64>().ok());
        if let Some(lr) = envf("PROPRIO_BM_LR") {
            let end = p.lr_end.min(lr);
            p = p.learning_rate(lr, end);
        }
        if let Some(l1) = envf("PROPRIO_BM_L1") {
            p = p.l1(l1);
        }
        if let Some(d) = envf("PROPRIO_BM_DROPOUT") {
            p = p.dropout(d);
        }
        if let Ok(scope) = std::env::var("PROPRIO_BM_L1_SCOPE") {
            p = p.l1_scope(scope.parse().unwrap());
        }
        if let Ok(init) = std::env::var("PROPRIO_BM_INIT") {
            p = p.hidden_init(init.parse().unwrap());
        }
        if let Ok(a) = std::env::var("PROPRIO_BM_AUGMENT") {
            p = p.augment(a.parse().unwrap());
        }
        if let Ok(dir) = std::env::var("PROPRIO_BM_LOG") {
            p = p.log(Some(PathBuf::from(dir).join(format!("{net}.csv"))));
        }
        let model = p.check().unwrap().fit_neural(&data).unwrap();
        let acc = model.score(&test);
        let (best, run) = model.best_epoch();
        // Confusion matrix, rows true class, columns predicted.
        let mut confusion = vec![[0usize; 4]; 4];
        for (row, &l) in model.predict_proba(&test).chunks(4).zip(&test.labels) {
            let k = (0..4).fold(0, |b, k| if row[k] > row[b] { k } else { b });
            confusion[l][k] += 1;
        }
        println!("  confusion ({}): {confusion:?}", classes.join(", "));
        println!(
            "BasicMotions {net}: test accuracy {acc:.3} (target {target}), best epoch {best}/{run}, {:.1?}",
            t0.elapsed()
        );
        if acc < target {
            failures.push(format!("{net} {acc:.3} < {target}"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
