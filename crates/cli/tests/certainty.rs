//! The vote's certainty through the binary: the calibrator in the model file, `eval`'s
//! calibration and accuracy–earliness reports, `recognize --stop-at / --reject-below`,
//! `cv --open-set`, old model files, and bad thresholds.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::*;

/// [`write_objects_csv`] with a wobble of each episode's rate, 40 steps each; plans 0, 1, 2.
fn write_csv(dir: &Path, name: &str, objects: &[(&str, f64)], n: usize, seed: u64) -> PathBuf {
    write_objects_csv(dir, name, objects, n, 40, Some(seed))
}

const TWO: [(&str, f64); 2] = [("wide", 2.0), ("narrow", 1.0)];

const SMALL: [&str; 6] = ["--window", "20", "--stride", "5", "--trees", "20"];

fn train(dir: &Path) -> (PathBuf, PathBuf) {
    let data = write_csv(dir, "train.csv", &TWO, 24, 1);
    let model = dir.join("m.proprio");
    let mut args = vec![
        "train",
        "--data",
        data.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
    ];
    args.extend(COLS);
    args.extend(SMALL);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("calibrated the vote's certainty on 16 episodes (held out: plan "),
        "{}",
        stderr(&o)
    );
    (model, write_csv(dir, "test.csv", &TWO, 6, 2))
}

fn recognize(model: &Path, data: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "recognize",
        "--model",
        model.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
    ];
    args.extend(extra);
    run(&args)
}

/// Lines per episode of `recognize`'s output.
fn lines_per_episode(out: &str) -> Vec<(String, usize)> {
    let mut v: Vec<(String, usize)> = Vec::new();
    for l in out.lines().skip(1) {
        let ep = l.split(',').next().unwrap().to_string();
        match v.last_mut() {
            Some((e, n)) if *e == ep => *n += 1,
            _ => v.push((ep, 1)),
        }
    }
    v
}

#[test]
fn stop_at_one_never_stops_early_and_zero_stops_at_the_first_window() {
    let dir = tempfile::tempdir().unwrap();
    let (model, test) = train(dir.path());
    let all = recognize(&model, &test, &[]);
    assert!(all.status.success(), "{}", stderr(&all));
    let full = stdout(&all);
    assert_eq!(
        full.lines().next(),
        Some("episode,step,predicted,certainty,calibrated")
    );
    let per = lines_per_episode(&full);
    assert_eq!(per.len(), 12);
    assert!(per.iter().all(|(_, n)| *n == 21), "{per:?}");
    // Every line has a calibrated certainty strictly inside (0, 1).
    for l in full.lines().skip(1) {
        let c: f64 = l.split(',').nth(4).unwrap().parse().unwrap();
        assert!(c > 0.0 && c < 1.0, "{l}");
    }

    let never = recognize(&model, &test, &["--stop-at", "1.0"]);
    assert!(never.status.success(), "{}", stderr(&never));
    assert_eq!(stdout(&never), full);
    assert!(!stderr(&never).contains("stopped"), "{}", stderr(&never));

    let first = recognize(&model, &test, &["--stop-at", "0"]);
    assert!(first.status.success(), "{}", stderr(&first));
    let per = lines_per_episode(&stdout(&first));
    assert_eq!(per.len(), 12);
    assert!(per.iter().all(|(_, n)| *n == 1), "{per:?}");
    assert!(stdout(&first)
        .lines()
        .skip(1)
        .all(|l| l.split(',').nth(1) == Some("19")));
    let err = stderr(&first);
    assert_eq!(
        err.matches("stopped at step 19 after 1 windows").count(),
        12,
        "{err}"
    );
    assert!(err.contains("calibrated certainty"), "{err}");

    // --min-windows 3 makes --stop-at 0 stop at the third window.
    let third = recognize(&model, &test, &["--stop-at", "0", "--min-windows", "3"]);
    assert!(lines_per_episode(&stdout(&third))
        .iter()
        .all(|(_, n)| *n == 3));

    // A certainty of 1 is never reached once calibrated: everything is unknown.
    let unknown = recognize(&model, &test, &["--reject-below", "1"]);
    assert!(unknown.status.success(), "{}", stderr(&unknown));
    assert!(stdout(&unknown)
        .lines()
        .skip(1)
        .all(|l| l.split(',').nth(2) == Some("unknown")));
    let none = recognize(&model, &test, &["--reject-below", "0"]);
    assert_eq!(stdout(&none), full);
}

#[test]
fn eval_reports_calibration_and_the_accuracy_earliness_curve() {
    let dir = tempfile::tempdir().unwrap();
    let (model, test) = train(dir.path());
    let plots = dir.path().join("plots");
    let o = run(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--data",
        test.to_str().unwrap(),
        "--json",
        "--plots",
        plots.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    let c = &j["calibration"];
    assert_eq!(c["windows"], serde_json::json!([1, 5, 10, 25]));
    for key in ["ece_raw", "ece_calibrated", "brier_raw", "brier_calibrated"] {
        let v = c[key].as_array().unwrap_or_else(|| panic!("{key}: {c}"));
        assert_eq!(v.len(), 4, "{key}");
        assert!(v.iter().all(|x| x.as_f64().unwrap() >= 0.0), "{key}");
    }
    // 21 windows per episode: none reaches 25.
    assert_eq!(c["episodes"], serde_json::json!([12, 12, 12, 0]));
    let early = j["early"].as_array().unwrap();
    assert_eq!(early[0]["p"], 0.0);
    assert_eq!(early.last().unwrap()["p"], 1.0);
    // P = 1 never stops: the whole episode; P = 0: the first window, 20 of 40 states.
    assert_eq!(early.last().unwrap()["earliness"], 1.0);
    assert_eq!(early[0]["earliness"], 0.5);
    for p in early {
        let (a, e, hm) = (
            p["accuracy"].as_f64().unwrap(),
            p["earliness"].as_f64().unwrap(),
            p["hm"].as_f64().unwrap(),
        );
        assert!((hm - 2.0 * a * (1.0 - e) / (a + 1.0 - e)).abs() < 1e-9 || a + 1.0 - e == 0.0);
    }
    assert!(j["fixed_vote_hm"].as_f64().is_some());
    for f in ["reliability.png", "early.png"] {
        let b = std::fs::read(plots.join(f)).unwrap();
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{f}");
    }
    // The table form names both.
    let o = run(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--data",
        test.to_str().unwrap(),
    ]);
    let s = stdout(&o);
    assert!(
        s.contains("ECE raw") && s.contains("vote 25") && s.contains("best"),
        "{s}"
    );
}

/// CRC-32 (IEEE, as crc32fast computes it), bit by bit: a test needs no speed.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 == 1 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Rewrites the model file's JSON header (layout: recognition's bundle.rs) with `f`.
fn rewrite_header(model: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let b = std::fs::read(model).unwrap();
    let n = u64::from_le_bytes(b[16..24].try_into().unwrap()) as usize;
    let mut h: serde_json::Value = serde_json::from_slice(&b[24..24 + n]).unwrap();
    f(&mut h);
    let header = serde_json::to_vec(&h).unwrap();
    let mut body = (header.len() as u64).to_le_bytes().to_vec();
    body.extend_from_slice(&header);
    body.extend_from_slice(&b[24 + n..]);
    let mut out = b[..12].to_vec();
    out.extend_from_slice(&crc32(&body).to_le_bytes());
    out.extend_from_slice(&body);
    std::fs::write(model, out).unwrap();
}

#[test]
fn a_model_file_from_before_calibration_loads_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let (model, test) = train(dir.path());
    rewrite_header(&model, |h| {
        assert!(h.as_object_mut().unwrap().remove("calibrator").is_some());
    });
    let o = run(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--data",
        test.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("no calibrator"), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    assert!(j["calibration"]["ece_calibrated"].is_null(), "{j}");
    assert_eq!(j["early_certainty"], "raw");
    let o = recognize(&model, &test, &["--stop-at", "0.5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("no calibrator"));
    // No calibrated column; stops compare the raw share.
    let line = stdout(&o).lines().nth(1).unwrap().to_string();
    assert!(line.ends_with(','), "{line}");
    assert!(stderr(&o).contains("raw certainty"), "{}", stderr(&o));
}

#[test]
fn bad_thresholds_and_window_counts_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (model, test) = train(dir.path());
    let m = model.to_str().unwrap();
    let t = test.to_str().unwrap();
    for (args, expect) in [
        (
            vec!["recognize", "--model", m, "--data", t, "--stop-at", "1.5"],
            "--stop-at 1.5",
        ),
        (
            vec!["recognize", "--model", m, "--data", t, "--stop-at=-0.1"],
            "--stop-at -0.1",
        ),
        (
            vec!["recognize", "--model", m, "--data", t, "--min-windows", "0"],
            "--min-windows 0",
        ),
        (
            vec![
                "recognize",
                "--model",
                m,
                "--data",
                t,
                "--reject-below",
                "2",
            ],
            "--reject-below 2",
        ),
        (
            vec!["eval", "--model", m, "--data", t, "--min-windows", "0"],
            "--min-windows 0",
        ),
        (
            vec![
                "live",
                "--port",
                "/nonexistent",
                "--model",
                m,
                "--stop-at",
                "7",
            ],
            "--stop-at 7",
        ),
        (
            vec![
                "live",
                "--port",
                "/nonexistent",
                "--model",
                m,
                "--min-windows",
                "0",
            ],
            "--min-windows 0",
        ),
    ] {
        let o = run(&args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let e = stderr(&o);
        assert!(e.contains(expect), "{args:?}: {e}");
        assert!(
            e.contains("[0, 1]") || e.contains("at least 1 window"),
            "{args:?}: {e}"
        );
    }
    let data = write_csv(dir.path(), "d.csv", &TWO, 6, 3);
    let mut args = vec![
        "train",
        "--data",
        data.to_str().unwrap(),
        "--out",
        "never.proprio",
        "--calibration-held-out",
        "1",
    ];
    args.extend(COLS);
    let o = run(&args);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--calibration-held-out 1"),
        "{}",
        stderr(&o)
    );
    let mut args = vec![
        "cv",
        "--data",
        data.to_str().unwrap(),
        "--folds",
        "3",
        "--open-set",
        "--reject-below",
        "1.2",
    ];
    args.extend(COLS);
    let o = run(&args);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--reject-below 1.2"), "{}", stderr(&o));
}

#[test]
fn cv_open_set_leaves_each_object_out_and_reports_auroc() {
    let dir = tempfile::tempdir().unwrap();
    let data = write_csv(
        dir.path(),
        "d.csv",
        &[("wide", 2.0), ("narrow", 1.0), ("mid", 1.5)],
        9,
        4,
    );
    let mut args = vec![
        "cv",
        "--data",
        data.to_str().unwrap(),
        "--folds",
        "3",
        "--open-set",
        "--json",
    ];
    args.extend(COLS);
    args.extend(SMALL);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    let objects = j["objects"].as_array().unwrap();
    let names: Vec<&str> = objects
        .iter()
        .map(|o| o["unknown"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["mid", "narrow", "wide"]);
    for o in objects {
        assert_eq!(o["known_episodes"], 18);
        assert_eq!(o["unknown_episodes"], 9);
        for k in [
            "auroc_raw",
            "auroc_calibrated",
            "auroc_energy",
            "auroc_distance",
        ] {
            let a = o[k].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&a), "{k} {o}");
        }
    }
    assert_eq!(j["reject_below"], 0.5);
    assert!(j["mean"]["auroc_energy"].as_f64().is_some());
}
