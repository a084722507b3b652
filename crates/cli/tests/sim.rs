//! `proprio simulate`, `proprio render`, and the shape reaching the signals: a Random Forest
//! trained on simulated episodes of the paper's eight objects recognizes a separately simulated
//! test set well above chance.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn proprio() -> Command {
    Command::new(env!("CARGO_BIN_EXE_proprio"))
}

fn run(args: &[&str]) -> Output {
    let o = proprio().args(args).output().expect("runs");
    assert!(
        o.status.success(),
        "proprio {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn simulate(dir: &Path, name: &str, episodes: usize, seed: u64) -> PathBuf {
    let out = dir.join(name);
    run(&[
        "simulate",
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
    // (binomial), so 0.2 is well above chance, not a tuned figure. The simulator gives 0.22-0.30
    // at 50/10 episodes per object over four seed pairs (crates/sim/README.md, "Does shape
    // reach the signals?"), 0.281 here; smaller test sets scatter too much for a test (at 24/8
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
