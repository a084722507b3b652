//! Fit and predict time of the Random Forest and the SVM on OpenHand windows, against
//! scikit-learn (and the `rafor` crate for the forest) on exactly the same windows.
//!
//! ```text
//! cargo bench -p proprio-models --bench classifiers
//! ```
//!
//! Environment: `PROPRIO_OPENHAND` (path of `train.csv.gz`, default `../shared/data/openhand/`
//! next to the workspace), `PROPRIO_SVM_TRAIN` (SVM training subsample, default about 8000
//! windows: every k-th training window; the kernel SVM's cost grows with the square of the
//! windows), `PROPRIO_SKLEARN=0` to skip scikit-learn, `PROPRIO_BENCH_ONLY=rf|rafor|svm|sklearn`
//! to run one part, `PROPRIO_DUMP_DIR` to keep the dumped windows, `PYTHON` (default
//! `python3`).
//!
//! Times are wall clock and CPU (all threads) of the process: the CPU figure is the fairer
//! one when other work shares the machine.
//!
//! Data preparation (paper §II-C): each episode's first state is subtracted (zero-referencing),
//! channels are standardised with the training episodes' mean and deviation, windows of
//! `w = 100` states of the 4 actuator channels are cut every 10 steps, plans 1-5 train and
//! plans 6-7 test. The windows are dumped (f32 little-endian) to a temporary directory and
//! `bench/sklearn_classifiers.py` fits scikit-learn's models on them.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

mod common;
use common::*;
use proprio_models::{Classifier, RandomForest, Svm, TrainingSet};

const STRIDE: usize = 10;

fn accuracy(pred: &[usize], labels: &[usize]) -> f64 {
    pred.iter().zip(labels).filter(|(p, l)| p == l).count() as f64 / labels.len() as f64
}

fn argmax_rows(p: &[f64], m: usize) -> Vec<usize> {
    p.chunks(m).map(proprio_models::argmax).collect()
}

/// One measured row of the table.
struct Row {
    model: &'static str,
    imp: &'static str,
    n_train: usize,
    n_test: usize,
    fit_s: f64,
    fit_cpu: f64,
    predict_s: f64,
    predict_cpu: f64,
    acc: f64,
}

impl Row {
    fn report(&self) {
        eprintln!(
            "{} {}: fit {:.2} s ({:.1} s CPU), predict_proba {:.3} s ({:.2} s CPU), accuracy {:.4}",
            self.imp,
            self.model,
            self.fit_s,
            self.fit_cpu,
            self.predict_s,
            self.predict_cpu,
            self.acc
        );
    }
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let path = std::env::var_os("PROPRIO_OPENHAND")
        .map(PathBuf::from)
        .or_else(proprio_data::openhand::shared_copy)
        .expect("the OpenHand recordings: set PROPRIO_OPENHAND to train.csv.gz");
    let svm_n: usize = std::env::var("PROPRIO_SVM_TRAIN")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(8000);
    let threads = rayon::current_num_threads();

    let t = Instant::now();
    let (classes, mut episodes) = read_openhand(&path);
    let (train, test) = prepare(&mut episodes, STRIDE, STRIDE);
    let m = classes.len();
    eprintln!(
        "read {} episodes, {} classes in {:.1} s: {} train windows (plans 1-5), {} test (plans 6-7), {} features, {threads} threads",
        episodes.len(),
        m,
        t.elapsed().as_secs_f64(),
        train.len(),
        test.len(),
        train.dim()
    );
    // SVM training subsample: every k-th training window (evenly over episodes and classes).
    let step = train.len().div_ceil(svm_n).max(1);
    let svm_idx: Vec<usize> = (0..train.len()).step_by(step).collect();
    let svm_train = train.select(&svm_idx);

    let mut rows = Vec::new();
    // `PROPRIO_BENCH_ONLY=rf|rafor|svm` runs one model (for profiling).
    let only = std::env::var("PROPRIO_BENCH_ONLY").ok();
    let run = |name: &str| only.as_deref().is_none_or(|o| o == name);

    // Random Forest, ours.
    if run("rf") {
        let data = TrainingSet {
            windows: &train,
            n_classes: m,
            class_weight: None,
            seed: 0,
        };
        let (rf, fit_s, fit_cpu) = timed(|| {
            RandomForest::params()
                .check()
                .unwrap()
                .fit_forest(&data)
                .unwrap()
        });
        let (p, predict_s, predict_cpu) = timed(|| rf.predict_proba(&test));
        eprintln!("proprio rf: {} nodes", rf.n_nodes());
        rows.push(Row {
            model: "rf",
            imp: "proprio",
            n_train: train.len(),
            n_test: test.len(),
            fit_s,
            fit_cpu,
            predict_s,
            predict_cpu,
            acc: accuracy(&argmax_rows(&p, m), &test.labels),
        });
        rows.last().unwrap().report();
    }

    // Random Forest, rafor (same defaults: 100 trees, sqrt features, bootstrap, Gini).
    if run("rafor") {
        use rafor::prelude::*;
        let labels: Vec<i64> = train.labels.iter().map(|&l| l as i64).collect();
        let (rf, fit_s, fit_cpu) = timed(|| {
            rafor::rf::Classifier::<rafor::BlockTree>::trainer()
                .with_trees(100)
                .with_threads(threads)
                .with_seed(0)
                .train(&train.data, &labels)
        });
        let (pred, predict_s, predict_cpu) = timed(|| rf.predict_batch(&test.data, threads));
        let pred: Vec<usize> = pred.iter().map(|&l| l as usize).collect();
        rows.push(Row {
            model: "rf",
            imp: "rafor",
            n_train: train.len(),
            n_test: test.len(),
            fit_s,
            fit_cpu,
            predict_s,
            predict_cpu,
            acc: accuracy(&pred, &test.labels),
        });
        rows.last().unwrap().report();

        // Is rafor's forest the same for the same seed on 1 and on 2+ threads? Its trees are
        // gathered per thread, so their order follows the scheduling.
        let sub: Vec<usize> = (0..train.len()).step_by(10).collect();
        let small = train.select(&sub);
        let small_labels: Vec<i64> = small.labels.iter().map(|&l| l as i64).collect();
        let fit = |t: usize| {
            rafor::rf::Classifier::<rafor::BlockTree>::trainer()
                .with_trees(20)
                .with_threads(t)
                .with_seed(0)
                .train(&small.data, &small_labels)
        };
        let one = postcard::to_stdvec(&fit(1)).unwrap();
        let identical = (0..5).all(|_| postcard::to_stdvec(&fit(threads.max(2))).unwrap() == one);
        eprintln!(
            "rafor: same seed, 1 vs {} threads, 5 tries: serialized forests {}",
            threads.max(2),
            if identical { "identical" } else { "DIFFER" }
        );
    }

    // SVM, ours, on the subsample.
    if run("svm") {
        let data = TrainingSet {
            windows: &svm_train,
            n_classes: m,
            class_weight: None,
            seed: 0,
        };
        let (svm, fit_s, fit_cpu) =
            timed(|| Svm::params().check().unwrap().fit_svm(&data).unwrap());
        let (p, predict_s, predict_cpu) = timed(|| svm.predict_proba(&test));
        eprintln!(
            "proprio svm: {} support vectors, gamma {:.3e}",
            svm.n_support_vectors(),
            svm.gamma().unwrap()
        );
        rows.push(Row {
            model: "svm",
            imp: "proprio",
            n_train: svm_train.len(),
            n_test: test.len(),
            fit_s,
            fit_cpu,
            predict_s,
            predict_cpu,
            acc: accuracy(&argmax_rows(&p, m), &test.labels),
        });
        rows.last().unwrap().report();
    }

    if run("sklearn") && std::env::var("PROPRIO_SKLEARN").as_deref() != Ok("0") {
        let dir = tempfile::tempdir().unwrap();
        // `PROPRIO_DUMP_DIR` keeps the dumped windows (to rerun the script by hand).
        let kept = std::env::var_os("PROPRIO_DUMP_DIR").map(PathBuf::from);
        let d = kept.as_deref().unwrap_or(dir.path());
        std::fs::create_dir_all(d).unwrap();
        write_f32(&d.join("x_train.f32"), &train.data);
        write_i32(&d.join("y_train.i32"), &train.labels);
        write_f32(&d.join("x_test.f32"), &test.data);
        write_i32(&d.join("y_test.i32"), &test.labels);
        write_i32(&d.join("svm_idx.i32"), &svm_idx);
        std::fs::write(
            d.join("shape.json"),
            format!(
                "{{\"n_train\": {}, \"n_test\": {}, \"n_features\": {}, \"n_svm\": {}}}",
                train.len(),
                test.len(),
                train.dim(),
                svm_idx.len()
            ),
        )
        .unwrap();
        let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        let script = root.join("bench/sklearn_classifiers.py");
        eprintln!("running {} {} {}", python, script.display(), d.display());
        let out = Command::new(&python)
            .arg(&script)
            .arg(d)
            .output()
            .expect("run python");
        if !out.status.success() {
            eprintln!(
                "scikit-learn run failed:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        } else {
            // One line per model: `model fit_s fit_cpu predict_s predict_cpu accuracy`.
            for line in String::from_utf8_lossy(&out.stdout).lines() {
                let f: Vec<&str> = line.split_whitespace().collect();
                if f.len() != 6 {
                    continue;
                }
                let model = if f[0] == "rf" { "rf" } else { "svm" };
                rows.push(Row {
                    model,
                    imp: "sklearn",
                    n_train: if model == "rf" {
                        train.len()
                    } else {
                        svm_train.len()
                    },
                    n_test: test.len(),
                    fit_s: f[1].parse().unwrap(),
                    fit_cpu: f[2].parse().unwrap(),
                    predict_s: f[3].parse().unwrap(),
                    predict_cpu: f[4].parse().unwrap(),
                    acc: f[5].parse().unwrap(),
                });
                rows.last().unwrap().report();
            }
        }
    }

    println!();
    println!("| model | implementation | train windows | test windows | fit s (CPU s) | predict_proba s (CPU s) | accuracy | fit vs sklearn (wall / CPU) | predict vs sklearn (wall / CPU) |");
    println!("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for r in &rows {
        let sk = rows
            .iter()
            .find(|s| s.model == r.model && s.imp == "sklearn");
        let ratio = |a: f64, ac: f64, b: Option<(f64, f64)>| {
            b.map_or("-".to_string(), |(b, bc)| {
                format!("{:.2}× / {:.2}×", a / b, ac / bc)
            })
        };
        println!(
            "| {} | {} | {} | {} | {:.2} ({:.1}) | {:.3} ({:.2}) | {:.4} | {} | {} |",
            r.model,
            r.imp,
            r.n_train,
            r.n_test,
            r.fit_s,
            r.fit_cpu,
            r.predict_s,
            r.predict_cpu,
            r.acc,
            ratio(r.fit_s, r.fit_cpu, sk.map(|s| (s.fit_s, s.fit_cpu))),
            ratio(
                r.predict_s,
                r.predict_cpu,
                sk.map(|s| (s.predict_s, s.predict_cpu))
            ),
        );
    }
    println!("\n(ratios: time / scikit-learn's time, wall and CPU, below 1 is faster; {threads} threads; rafor times predict_batch, which computes its probabilities)");
}
