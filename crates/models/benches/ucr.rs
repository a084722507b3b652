//! Test accuracy (and fit + predict time) of MiniRocket and MultiRocket-Hydra on UCR/UEA data
//! sets of `.ts` files, on their default train/test split, beside aeon's `MiniRocketClassifier`
//! and `MultiRocketHydraClassifier` on the same series with the same seeds
//! (`aeon_classifier.py`).
//!
//! ```text
//! scripts/ucr_accuracy.sh      # extracts GunPoint, ArrowHead, ItalyPowerDemand from the aeon wheel, runs this
//! PROPRIO_UCR_DIR=DIR PYTHON=python-with-aeon cargo bench -p proprio-models --bench ucr
//! ```
//!
//! `PROPRIO_UCR_DIR` holds one folder per data set, `NAME/NAME_TRAIN.ts` and `NAME/NAME_TEST.ts`
//! (every such folder is read, in name order). `PROPRIO_UCR_SEEDS` (default `0,1,2,3,4`) are
//! the seeds of both sides; `PROPRIO_AEON=0` skips aeon. A window is a whole series.

use std::path::{Path, PathBuf};

// The OpenHand helpers are the other benches'; this one reads `.ts` files.
#[allow(dead_code)]
mod common;
use common::*;
use proprio_data::Windows;
use proprio_models::{Classifier, MiniRocket, MultiRocketHydra, TrainingSet};

/// A `.ts` file as windows of the whole series, with the class names of the first file read.
fn read(path: &Path, classes: &mut Vec<String>) -> Windows {
    let ds = proprio_data::io::read_ts(path).unwrap_or_else(|e| panic!("{e}"));
    if classes.is_empty() {
        classes.extend(ds.classes.iter().cloned());
    }
    let w = ds.episodes[0].len();
    let mut out = Windows::new(w, ds.episodes[0].n_channels);
    for (i, ep) in ds.episodes.iter().enumerate() {
        let label = classes
            .iter()
            .position(|c| *c == ep.label)
            .unwrap_or_else(|| panic!("{}: class {} not in training", path.display(), ep.label));
        out.push_episode(ep, w, label, i);
    }
    out
}

fn accuracy(model: &dyn Classifier, test: &Windows) -> f64 {
    model.score(test)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn main() {
    let dir = PathBuf::from(
        std::env::var_os("PROPRIO_UCR_DIR")
            .expect("PROPRIO_UCR_DIR: a folder of NAME/NAME_TRAIN.ts, NAME_TEST.ts (scripts/ucr_accuracy.sh makes one)"),
    );
    let seeds: Vec<u64> = std::env::var("PROPRIO_UCR_SEEDS")
        .unwrap_or_else(|_| "0,1,2,3,4".into())
        .split(',')
        .map(|s| {
            s.trim()
                .parse()
                .expect("PROPRIO_UCR_SEEDS: comma list of integers")
        })
        .collect();
    let with_aeon = std::env::var("PROPRIO_AEON").as_deref() != Ok("0");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.path()
                .join(format!("{}_TRAIN.ts", e.file_name().to_string_lossy()))
                .exists()
        })
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let threads = rayon::current_num_threads();
    let mut table = Vec::new();
    for name in &names {
        let mut classes = Vec::new();
        let train = read(
            &dir.join(name).join(format!("{name}_TRAIN.ts")),
            &mut classes,
        );
        let test = read(
            &dir.join(name).join(format!("{name}_TEST.ts")),
            &mut classes,
        );
        eprintln!(
            "{name}: {} train, {} test series of {} x {}, {} classes",
            train.len(),
            test.len(),
            train.w,
            train.c,
            classes.len()
        );
        for kind in ["minirocket", "multirocket-hydra"] {
            let (mut ours, mut theirs, mut t_ours, mut t_theirs) = (vec![], vec![], vec![], vec![]);
            for &seed in &seeds {
                let data = TrainingSet {
                    windows: &train,
                    n_classes: classes.len(),
                    class_weight: None,
                    seed,
                };
                let ((acc, fit_s), total, _) = timed(|| {
                    let (model, fit_s, _) = timed(|| -> Box<dyn Classifier> {
                        if kind == "minirocket" {
                            Box::new(
                                MiniRocket::params()
                                    .check()
                                    .unwrap()
                                    .fit_minirocket(&data)
                                    .unwrap(),
                            )
                        } else {
                            Box::new(
                                MultiRocketHydra::params()
                                    .check()
                                    .unwrap()
                                    .fit_multirocket_hydra(&data)
                                    .unwrap(),
                            )
                        }
                    });
                    (accuracy(model.as_ref(), &test), fit_s)
                });
                eprintln!("  proprio {kind}, seed {seed}: accuracy {acc:.4} (fit {fit_s:.2} s, fit + predict {total:.2} s)");
                ours.push(acc);
                t_ours.push(total);
                if with_aeon {
                    let tmp = tempfile::tempdir().unwrap();
                    if let Some(r) = run_aeon(tmp.path(), kind, &train, &test, 10_000, seed) {
                        eprintln!(
                            "  aeon {kind}, seed {seed}: accuracy {:.4} (fit + predict {:.2} s)",
                            r.4,
                            r.0 + r.2
                        );
                        theirs.push(r.4);
                        t_theirs.push(r.0 + r.2);
                    }
                }
            }
            table.push((
                name.clone(),
                kind,
                ours,
                theirs,
                mean(&t_ours),
                mean(&t_theirs),
            ));
        }
    }
    println!();
    println!("| data | model | proprio accuracy, mean (min-max) | aeon accuracy, mean (min-max) | proprio fit + predict s | aeon fit + predict s |");
    println!("| --- | --- | ---: | ---: | ---: | ---: |");
    let range = |v: &[f64]| {
        if v.is_empty() {
            return "-".to_string();
        }
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        format!("{:.3} ({lo:.3}-{hi:.3})", mean(v))
    };
    for (name, kind, ours, theirs, t_ours, t_theirs) in &table {
        println!(
            "| {name} | {kind} | {} | {} | {t_ours:.2} | {} |",
            range(ours),
            range(theirs),
            if theirs.is_empty() {
                "-".into()
            } else {
                format!("{t_theirs:.2}")
            }
        );
    }
    println!("\n(seeds {seeds:?}, {threads} threads, default train/test splits)");
}
