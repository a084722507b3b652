//! The `proprio` binary end to end: commands, their outputs and their errors.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

mod common;
use common::*;

/// Two objects on a little hand: "wide" loads twice as fast as "narrow" under the same motion.
fn write_csv(dir: &Path, name: &str, n_per_class: usize, len: usize) -> PathBuf {
    write_objects_csv(
        dir,
        name,
        &[("wide", 2.0), ("narrow", 1.0)],
        n_per_class,
        len,
        None,
    )
}

fn train_small(dir: &Path) -> PathBuf {
    let data = write_csv(dir, "train.csv", 6, 40);
    let model = dir.join("m.proprio");
    let mut args = vec![
        "train",
        "--data",
        data.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
    ];
    args.extend(COLS);
    args.extend(["--window", "20", "--stride", "5", "--trees", "20"]);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    model
}

#[test]
fn help_lists_only_real_commands() {
    let o = run(&["--help"]);
    assert!(o.status.success());
    let s = stdout(&o);
    for cmd in ["convert", "train", "eval", "cv", "recognize"] {
        assert!(s.contains(cmd), "{cmd} missing from --help");
    }
}

#[test]
fn the_model_file_stores_the_pipeline_and_the_hyper_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let h = bundle_header(&train_small(dir.path()));
    assert_eq!(h["pipeline"]["window"], 20);
    assert_eq!(h["pipeline"]["stride"], 5);
    assert_eq!(h["pipeline"]["filter"], "none");
    assert_eq!(h["model"]["kind"], "rf");
    assert_eq!(h["model"]["trees"], 20);
    assert!(h["model"].get("epochs").is_none(), "{}", h["model"]);
}

#[test]
fn train_eval_json_and_recognize() {
    let dir = tempfile::tempdir().unwrap();
    let model = train_small(dir.path());
    let test = write_csv(dir.path(), "test.csv", 3, 40);
    // The model remembers its columns: no column flags needed to evaluate.
    let o = run(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--data",
        test.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value =
        serde_json::from_str(stdout(&o).trim()).expect("exactly one JSON object");
    assert_eq!(j["classes"], serde_json::json!(["narrow", "wide"]));
    assert_eq!(j["episodes"]["count"], 6);
    assert_eq!(j["windows"]["count"], 6 * 21);
    assert!(
        j["episodes"]["vote_accuracy"].as_f64().unwrap() > 0.8,
        "{j}"
    );
    let conf: Vec<Vec<u64>> = serde_json::from_value(j["confusion"].clone()).unwrap();
    assert_eq!(conf.iter().flatten().sum::<u64>(), 6);

    // `--vote-windows K` votes over each episode's first K windows: K = 21 (all of them) is the
    // default vote, and K = 1 is each episode's first window, as `recognize` gives it.
    let eval_k = |k: &str| -> serde_json::Value {
        let o = run(&[
            "eval",
            "--model",
            model.to_str().unwrap(),
            "--data",
            test.to_str().unwrap(),
            "--json",
            "--vote-windows",
            k,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str(stdout(&o).trim()).unwrap()
    };
    assert_eq!(eval_k("21")["episodes"], j["episodes"]);
    // `recognize` of the model on the test file, with more flags; `recognize` must succeed
    let recognize_run = |extra: &[&str]| {
        let mut args = vec![
            "recognize",
            "--model",
            model.to_str().unwrap(),
            "--data",
            test.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        run(&args)
    };
    let recognize = |extra: &[&str]| {
        let o = recognize_run(extra);
        assert!(o.status.success(), "{}", stderr(&o));
        o
    };
    let o = recognize(&[]);
    let firsts: Vec<(String, String)> = stdout(&o)
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("19"))
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].to_string(), f[2].to_string())
        })
        .collect();
    assert_eq!(firsts.len(), 6, "{firsts:?}");
    let right = firsts
        .iter()
        .filter(|(ep, predicted)| ep.starts_with(predicted.as_str()))
        .count();
    let one = eval_k("1");
    assert_eq!(
        one["episodes"]["vote_accuracy"].as_f64().unwrap(),
        right as f64 / 6.0,
        "{one} {firsts:?}"
    );

    let o = recognize(&["--episode", "wide1"]);
    let lines: Vec<String> = stdout(&o).lines().map(str::to_string).collect();
    assert_eq!(lines[0], "episode,step,predicted,certainty,calibrated");
    assert_eq!(lines.len(), 1 + 21, "one line per step from step w-1 on");
    assert!(lines[1].starts_with("wide1,19,"));

    // --probabilities: the same lines with one column per class, the window's probabilities
    let o = recognize(&["--episode", "wide1", "--probabilities"]);
    let with: Vec<String> = stdout(&o).lines().map(str::to_string).collect();
    assert!(
        with[0].starts_with("episode,step,predicted,certainty,calibrated,p_"),
        "{}",
        with[0]
    );
    let classes = with[0].split(',').count() - 5;
    assert!(classes >= 2, "{}", with[0]);
    assert_eq!(with.len(), lines.len());
    for (a, b) in with[1..].iter().zip(&lines[1..]) {
        let f: Vec<&str> = a.split(',').collect();
        assert_eq!(f[..5].join(","), *b, "the first five columns are unchanged");
        let p: Vec<f64> = f[5..].iter().map(|v| v.parse().unwrap()).collect();
        assert_eq!(p.len(), classes);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-6, "{a}");
    }

    // --device: the cpu is the default; a GPU is refused, with why: this build has no Vulkan
    // (the default), or, in a build with it, a forest runs on the cpu only (the registry's
    // `on_device` test).
    let o = recognize(&["--episode", "wide1", "--device", "cpu"]);
    assert_eq!(stdout(&o).lines().collect::<Vec<_>>(), lines);
    let o = recognize_run(&["--device", "vulkan"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("built without its `vulkan` or `wgpu` feature")
            || (err.contains("only the networks (lstm, tcn, fcnn) run on vulkan:0")
                && err.contains("`rf`")),
        "{err}"
    );

    // The same rows on standard input give the same lines.
    let csv = std::fs::read_to_string(&test).unwrap();
    let rows: Vec<&str> = csv
        .lines()
        .filter(|l| l.starts_with("wide1,") || l.starts_with("ep,"))
        .collect();
    let mut child = proprio()
        .args([
            "recognize",
            "--model",
            model.to_str().unwrap(),
            "--data",
            "-",
            "--episode-col",
            "ep",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all((rows.join("\n") + "\n").as_bytes())
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().collect::<Vec<_>>(), lines);
}

#[test]
fn cv_holds_out_groups() {
    let dir = tempfile::tempdir().unwrap();
    let data = write_csv(dir.path(), "d.csv", 6, 30);
    let mut args = vec![
        "cv",
        "--data",
        data.to_str().unwrap(),
        "--folds",
        "3",
        "--json",
    ];
    args.extend(COLS);
    args.extend(["--window", "20", "--stride", "5", "--trees", "10"]);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    let folds = j["folds"].as_array().unwrap();
    assert_eq!(folds.len(), 3);
    assert_eq!(folds[0]["held_out"], serde_json::json!(["0"]));
    let total: u64 = folds
        .iter()
        .map(|f| f["episodes"]["count"].as_u64().unwrap())
        .sum();
    assert_eq!(total, 12, "every episode is tested exactly once");
    assert!(j["mean"]["vote_balanced_accuracy"].as_f64().is_some());
}

#[test]
fn convert_to_parquet_then_train_on_it() {
    let dir = tempfile::tempdir().unwrap();
    let data = write_csv(dir.path(), "d.csv", 4, 30);
    let pq = dir.path().join("d.parquet");
    let mut args = vec!["convert", data.to_str().unwrap(), pq.to_str().unwrap()];
    args.extend(COLS);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("8 episodes"), "{}", stderr(&o));
    let model = dir.path().join("m.proprio");
    let o = run(&[
        "train",
        "--data",
        pq.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "--window",
        "10",
        "--trees",
        "5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--data",
        pq.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_input_names_file_line_and_column_and_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(
        &bad,
        "ep,obj,plan,pos1,pos2,load1,load2\na,x,1,0,0,0,0\na,x,1,0,zero,0,0\n",
    )
    .unwrap();
    let out = dir.path().join("never.proprio");
    let mut args = vec![
        "train",
        "--data",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(COLS);
    let o = run(&args);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("bad.csv") && e.contains(":3") && e.contains("pos2") && e.contains("zero"),
        "{e}"
    );
    assert!(!out.exists(), "no model file after a failed run");

    let mut args = vec![
        "train",
        "--data",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend([
        "--episode-col",
        "ep",
        "--label-col",
        "obj",
        "--angle-cols",
        "pos1,angle9",
    ]);
    let e = stderr(&run(&args));
    assert!(
        e.contains("angle9") && e.contains("pos1"),
        "missing column lists the header: {e}"
    );

    let o = run(&[
        "train",
        "--data",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--angle-cols"), "{}", stderr(&o));
}

#[test]
fn model_errors_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let model = train_small(dir.path());
    // Unknown label at evaluation.
    let other = dir.path().join("other.csv");
    let plain = write_csv(dir.path(), "t.csv", 1, 30);
    let text = std::fs::read_to_string(&plain)
        .unwrap()
        .replace("wide", "duck");
    std::fs::write(&other, text).unwrap();
    let o = run(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--data",
        other.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("`duck`"), "{}", stderr(&o));
    // Data lacking a column the model needs.
    let o = run(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--data",
        plain.to_str().unwrap(),
        "--angle-cols",
        "pos1",
        "--torque-cols",
        "load1,load2",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("pos2"), "{}", stderr(&o));
    // A time delay asked for on windows of statistics.
    let out = dir.path().join("stats.proprio");
    let o = run(&[
        "train",
        "--data",
        plain.to_str().unwrap(),
        "--model",
        "fcnn",
        "--window-features",
        "stats",
        "--augment",
        "delay",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--augment none"), "{}", stderr(&o));
    assert!(!out.exists());
    // Corrupt and foreign model files.
    let mut bytes = std::fs::read(&model).unwrap();
    let n = bytes.len();
    bytes[n - 1] ^= 1;
    let corrupt = dir.path().join("corrupt.proprio");
    std::fs::write(&corrupt, &bytes).unwrap();
    let o = run(&[
        "eval",
        "--model",
        corrupt.to_str().unwrap(),
        "--data",
        other.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("corrupt"), "{}", stderr(&o));
    let o = run(&[
        "eval",
        "--model",
        other.to_str().unwrap(),
        "--data",
        other.to_str().unwrap(),
    ]);
    assert!(stderr(&o).contains("not a proprio model"), "{}", stderr(&o));
}

#[test]
fn same_seed_same_model_file() {
    let dir = tempfile::tempdir().unwrap();
    let data = write_csv(dir.path(), "d.csv", 4, 30);
    let mut files = Vec::new();
    for (i, seed) in ["7", "7", "8"].iter().enumerate() {
        let out = dir.path().join(format!("m{i}.proprio"));
        let mut args = vec![
            "train",
            "--data",
            data.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--seed",
            seed,
        ];
        args.extend(COLS);
        args.extend(["--window", "10", "--trees", "10"]);
        assert!(run(&args).status.success());
        files.push(std::fs::read(out).unwrap());
    }
    assert_eq!(files[0], files[1]);
    assert_ne!(files[0], files[2]);
}

/// The README's BasicMotions figures, through the binary (train, then eval on TEST): the RF on
/// raw windows and their statistics, the FC-NN on statistics with its defaults, LSTM and TCN on
/// raw windows at reduced epochs (15 and 50 of 100: measured 1.000 each in release, 8 s and
/// 10 s), all at least 0.95.
#[test]
fn basic_motions_models_reach_095_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let train = shared("uea/BasicMotions/BasicMotions_TRAIN.ts");
    let test = shared("uea/BasicMotions/BasicMotions_TEST.ts");
    for (net, features, epochs) in [
        ("rf", "raw+stats", None),
        ("fcnn", "stats", None),
        ("lstm", "raw", Some("15")),
        ("tcn", "raw", Some("50")),
    ] {
        let model = dir.path().join(format!("bm-{net}.proprio"));
        let mut args = vec![
            "train",
            "--data",
            train.to_str().unwrap(),
            "--out",
            model.to_str().unwrap(),
            "--features",
            "signal",
            "--reference",
            "none",
            "--window",
            "100",
            "--window-features",
            features,
            "--model",
            net,
        ];
        if let Some(e) = epochs {
            args.extend(["--epochs", e]);
        }
        let o = run(&args);
        assert!(o.status.success(), "{net}: {}", stderr(&o));
        let o = run(&[
            "eval",
            "--model",
            model.to_str().unwrap(),
            "--data",
            test.to_str().unwrap(),
            "--json",
        ]);
        assert!(o.status.success(), "{net}: {}", stderr(&o));
        let j: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
        let acc = j["windows"]["accuracy"].as_f64().unwrap();
        assert!(acc >= 0.95, "BasicMotions {net} test accuracy {acc}");
    }
}

/// A ROS 2 bag written by independent tooling (Python `rosbags`) converts to Parquet.
#[test]
fn convert_ros2_bag() {
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/tests/make_bags.py");
    let made = Command::new("python3")
        .arg(&script)
        .arg(dir.path())
        .output()
        .expect("python3 runs");
    if made.status.code() == Some(3) && std::env::var_os("CI").is_none() {
        eprintln!("note: rosbags is not importable; skipping (pip install rosbags)");
        return;
    }
    assert!(
        made.status.success(),
        "make_bags.py: {}",
        String::from_utf8_lossy(&made.stderr)
    );
    let out = dir.path().join("joints.parquet");
    let bag = dir.path().join("joints");
    let o = run(&[
        "convert",
        bag.to_str().unwrap(),
        out.to_str().unwrap(),
        "--gap-s",
        "1",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--label"), "{}", stderr(&o));
    let o = run(&[
        "convert",
        bag.to_str().unwrap(),
        out.to_str().unwrap(),
        "--label",
        "cube",
        "--gap-s",
        "1",
        "--joints",
        "finger_1,finger_2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // 30 messages with a 5 s pause after the 20th: two episodes.
    assert!(
        stderr(&o).contains("2 episodes, 30 steps"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("classes cube"), "{}", stderr(&o));
}

#[test]
fn networks_train_save_and_load_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let data = write_csv(dir.path(), "d.csv", 6, 30);
    for model in ["fcnn", "lstm", "tcn"] {
        let out = dir.path().join(format!("{model}.proprio"));
        let log = dir.path().join(format!("{model}.csv"));
        let mut args = vec![
            "train",
            "--data",
            data.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--model",
            model,
            "--epochs",
            "3",
            "--log",
            log.to_str().unwrap(),
        ];
        args.extend(COLS);
        args.extend(["--window", "10", "--stride", "5"]);
        let o = run(&args);
        assert!(o.status.success(), "{model}: {}", stderr(&o));
        let lines = std::fs::read_to_string(&log).unwrap().lines().count();
        assert!(
            (2..=4).contains(&lines),
            "{model}: header and at most 3 epochs, got {lines} lines"
        );
        let o = run(&[
            "eval",
            "--model",
            out.to_str().unwrap(),
            "--data",
            data.to_str().unwrap(),
            "--json",
        ]);
        assert!(o.status.success(), "{model}: {}", stderr(&o));
    }
    let mut args = vec![
        "train",
        "--data",
        data.to_str().unwrap(),
        "--out",
        "x.proprio",
        "--model",
        "tcn",
        "--window-features",
        "stats",
    ];
    args.extend(COLS);
    let o = run(&args);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--window-features raw"),
        "{}",
        stderr(&o)
    );
}

/// `reproduce --quick --only ONLY EXTRA... --out DIR` (DIR inside `dir`) fails, its message
/// holds every one of `expect`, and DIR was never created.
fn reproduce_is_refused(dir: &Path, only: &str, extra: &[&str], expect: &[&str]) {
    let out = dir.join("r");
    let mut args = vec!["reproduce", "--quick", "--only", only];
    args.extend_from_slice(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    let o = run(&args);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(expect.iter().all(|x| e.contains(x)), "{expect:?} in {e}");
    assert!(!out.exists(), "nothing written");
}

#[test]
fn reproduce_names_a_missing_openhand_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nowhere.csv.gz");
    reproduce_is_refused(
        dir.path(),
        "real",
        &["--openhand", missing.to_str().unwrap()],
        &["--openhand", "nowhere.csv.gz"],
    );
}

#[test]
fn reproduce_names_a_bad_sim_config() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("hand.toml");
    std::fs::write(&bad, "[tendon]\nno_such_parameter = 1\n").unwrap();
    reproduce_is_refused(
        dir.path(),
        "table1",
        &["--sim-config", bad.to_str().unwrap()],
        &["hand.toml", "no_such_parameter"],
    );
}

#[test]
fn reproduce_refuses_a_bad_protocol_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    reproduce_is_refused(
        dir.path(),
        "table1",
        &["--real-stride", "0"],
        &["real_stride"],
    );
}
