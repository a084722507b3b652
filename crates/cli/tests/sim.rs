//! `proprio simulate`, `proprio render`, and the shape reaching the signals: a Random Forest
//! trained on simulated episodes of the paper's eight objects recognizes a separately simulated
//! test set well above chance, on a hand known to carry shape (fit 17).

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::proprio;

fn run(args: &[&str]) -> Output {
    let o = proprio().args(args).output().expect("runs");
    assert!(
        o.status.success(),
        "proprio {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The hand of the shape test: fit 17, whose paper objects a forest tells apart at 0.35-0.37 of
/// windows (crates/sim/README.md). The default hand is chosen on the recordings alone and its
/// paper objects' shape is measured and reported there, not asserted: on fit 29 (the default
/// since 2026-12-24) this test's seeds give 0.188 of windows, 0.169 of votes.
const SHAPE_HAND: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../sim/config/fitted-openhand-fit17.toml"
);

fn simulate(dir: &Path, name: &str, episodes: usize, seed: u64) -> PathBuf {
    let out = dir.join(name);
    run(&[
        "simulate",
        "--config",
        SHAPE_HAND,
        "--objects",
        "paper",
        "--episodes",
        &episodes.to_string(),
        "--steps",
        "100",
        "--seed",
        &seed.to_string(),
        "--sessions",
        "2",
        // The paper's protocol (§IV-A): every episode runs the same pre-defined action sequence
        // (`--plans 1`, plan seed 0 for both sets), not a fresh random plan per episode.
        "--plans",
        "1",
        "--plan-seed",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    out
}

#[test]
fn rf_on_simulated_paper_objects_is_well_above_chance_and_episodes_render() {
    let dir = tempfile::tempdir().unwrap();
    let train = simulate(dir.path(), "train.parquet", 50, 11);
    let test = simulate(dir.path(), "test.parquet", 20, 12);
    let model = dir.path().join("rf.proprio");
    run(&[
        "train",
        "--data",
        train.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "--model",
        "rf",
        "--features",
        "angles,torques",
        "--window",
        "100",
    ]);
    let o = run(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--data",
        test.to_str().unwrap(),
        "--json",
    ]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let vote = j["episodes"]["vote_accuracy"].as_f64().unwrap();
    let windows = j["windows"]["accuracy"].as_f64().unwrap();
    eprintln!("RF on 8 simulated objects (50 training episodes each): windows {windows:.3}, vote {vote:.3}");
    assert_eq!(j["episodes"]["count"].as_u64(), Some(160));
    // Chance is 1/8: 32 or more of 160 episodes right by chance has probability < 0.005
    // (binomial), so 0.2 is well above chance, not a tuned figure. Fit 17 gives 0.35-0.37 of
    // windows at 50/10 episodes per object over four seed pairs (crates/sim/README.md, "Does
    // shape reach the signals?"); smaller test sets scatter too much for a test (at 24/8
    // episodes per object it fell to chance for one seed pair).
    assert!(vote >= 0.2, "vote accuracy {vote}");
    assert!(windows >= 0.18, "window accuracy {windows}");

    // The picture of a test episode: a PNG with the requested frames.
    let png = dir.path().join("episode.png");
    let o = run(&[
        "render",
        "--data",
        test.to_str().unwrap(),
        "--episode",
        "duck/00001",
        "--out",
        png.to_str().unwrap(),
        "--frames",
        "4",
    ]);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("4 frames"), "{said}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(
        bytes.len() > 20_000,
        "a drawn strip, not a blank: {} bytes",
        bytes.len()
    );
    // Width: 4 frames of 250 px.
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    assert_eq!(width, 1000);

    // An unknown episode is an error that names the file's ids.
    let o = proprio()
        .args([
            "render",
            "--data",
            test.to_str().unwrap(),
            "--episode",
            "nope",
            "--out",
            png.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no episode `nope`"), "{err}");
}

const OPENHAND: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/openhand/train.csv.gz"
);

/// The column flags of the OpenHand recordings for a replay.
const REPLAY_COLS: [&str; 20] = [
    "--episode-col",
    "episode",
    "--label-col",
    "object",
    "--group-col",
    "plan",
    "--angle-cols",
    "actuator_pos_1,actuator_pos_2",
    "--torque-cols",
    "actuator_load_1,actuator_load_2",
    "--action-cols",
    "action_1,action_2",
    "--target-cols",
    "target_pos_1,target_pos_2",
    "--pose-cols",
    "object_x_m,object_y_m,object_yaw_rad",
    "--tip-cols",
    "tip_force_1,tip_force_2",
    "--time-col",
    "time_s",
];

/// A small recording cut from the shared one: the first `per_object` episodes of each object
/// in plans 6 and 7, their first 41 rows.
fn small_recording(dir: &Path, per_object: usize) -> PathBuf {
    use std::io::{BufRead, Write};
    let gz = flate2::read::GzDecoder::new(std::fs::File::open(OPENHAND).unwrap());
    let mut lines = std::io::BufReader::new(gz).lines();
    let header = lines.next().unwrap().unwrap();
    let h: Vec<&str> = header.split(',').collect();
    let col = |n: &str| h.iter().position(|c| *c == n).unwrap();
    let (ce, co, cp, cs) = (col("episode"), col("object"), col("plan"), col("step"));
    let out = dir.join("small.csv");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&out).unwrap());
    writeln!(w, "{header}").unwrap();
    let mut taken: std::collections::BTreeMap<(String, String), Vec<String>> = Default::default();
    for line in lines {
        let line = line.unwrap();
        let f: Vec<&str> = line.split(',').collect();
        if !(f[cp] == "6" || f[cp] == "7") || f[cs].parse::<usize>().unwrap() > 40 {
            continue;
        }
        let eps = taken.entry((f[co].into(), f[cp].into())).or_default();
        if !eps.iter().any(|e| e == f[ce]) {
            if eps.len() == per_object {
                continue;
            }
            eps.push(f[ce].into());
        }
        writeln!(w, "{line}").unwrap();
    }
    out
}

fn fails(args: &[&str]) -> String {
    let o = proprio().args(args).output().unwrap();
    assert!(!o.status.success(), "proprio {args:?} should fail");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn replayed_and_real_recordings_are_read_by_the_same_models_and_compared() {
    let dir = tempfile::tempdir().unwrap();
    let rec = small_recording(dir.path(), 2);
    let rec_s = rec.to_str().unwrap();
    let replay = dir.path().join("replay.parquet");
    let mut args = vec![
        "simulate",
        "--replay",
        rec_s,
        "--steps",
        "40",
        "--out",
        replay.to_str().unwrap(),
    ];
    args.extend(REPLAY_COLS);
    let o = run(&args);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("of 24 recorded"), "{said}");

    // a model trained on the replay reads the recording, and the other way round
    let data_cols = &REPLAY_COLS[..12];
    for (train, test) in [
        (replay.to_str().unwrap(), rec_s),
        (rec_s, replay.to_str().unwrap()),
    ] {
        let model = dir.path().join("m.proprio");
        let mut a = vec![
            "train",
            "--data",
            train,
            "--out",
            model.to_str().unwrap(),
            "--window",
            "20",
            "--stride",
            "5",
            "--trees",
            "20",
        ];
        a.extend(data_cols);
        run(&a);
        let mut a = vec![
            "eval",
            "--model",
            model.to_str().unwrap(),
            "--data",
            test,
            "--json",
        ];
        a.extend(data_cols);
        let o = run(&a);
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        // episodes shorter than the window are skipped (real drops, replay drops)
        assert!(j["episodes"]["count"].as_u64().unwrap() >= 12, "{j}");
    }

    // fidelity: a table, JSON, and figures
    let plots = dir.path().join("plots");
    let mut a = vec![
        "fidelity",
        "--real",
        rec_s,
        "--sim",
        replay.to_str().unwrap(),
        "--json",
        "--plots",
        plots.to_str().unwrap(),
        "--overlays",
        "1",
    ];
    a.extend(REPLAY_COLS);
    let o = run(&a);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["channels"].as_array().unwrap().len(), 7);
    // with the default parameters the load-matching grasp loses some objects (CALIBRATION.md)
    assert!(
        j["overall"]["pairs"].as_u64().unwrap() >= 12,
        "{}",
        j["overall"]
    );
    let load = j["overall"]["nrmse"][2]["median"].as_f64().unwrap();
    assert!(load.is_finite() && load > 0.0, "{load}");
    assert!(plots.join("scatter_load.png").exists());
    assert!(plots.join("overlay_sqr_0.png").exists());

    // bad input: each error says what to fix
    let mut a = vec!["simulate", "--replay", rec_s, "--out", "x.parquet"];
    a.extend(&REPLAY_COLS[..12]);
    let e = fails(&a);
    assert!(e.contains("--target-cols"), "{e}");
    let mut a = vec!["simulate", "--replay", rec_s, "--out", "x.parquet"];
    a.extend(&REPLAY_COLS[..18]);
    a.extend(["--time-col", "stamp"]);
    let e = fails(&a);
    assert!(e.contains("stamp"), "{e}");
    let mut a = vec![
        "simulate",
        "--replay",
        rec_s,
        "--objects",
        "cyl30,sqr",
        "--out",
        "x.parquet",
    ];
    a.extend(REPLAY_COLS);
    let e = fails(&a);
    assert!(
        e.contains("does not know") && e.contains("known objects: cyl30, sqr"),
        "{e}"
    );
    let mut a = vec![
        "calibrate",
        "--real",
        rec_s,
        "--fit-plans",
        "6-2",
        "--check-plans",
        "7",
        "--out",
        "h.toml",
    ];
    a.extend(REPLAY_COLS);
    let e = fails(&a);
    assert!(e.contains("--fit-plans") && e.contains("empty"), "{e}");
    a[4] = "1-6";
    a.extend(["--hold", "finger.joint_friction,tendon.length"]);
    let e = fails(&a);
    assert!(
        e.contains("--hold") && e.contains("cannot hold `tendon.length`"),
        "{e}"
    );
    a.truncate(a.len() - 2);
    a.extend(["--steps", "200", "--check-steps", "1"]);
    let e = fails(&a);
    assert!(e.contains("--check-steps: at least 2 steps"), "{e}");
    // the demo on another hand: a file that is not there is named, and nothing is written
    let e = fails(&["demo", "--sim-config", "no-such-hand.toml", "--out", "d"]);
    assert!(e.contains("no-such-hand.toml"), "{e}");
    assert!(!Path::new("d").exists());
    assert!(!Path::new("x.parquet").exists() && !Path::new("h.toml").exists());
}
