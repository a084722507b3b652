//! The sharded reproduction on a real Slurm: `scripts/slurm/local_cluster.sh` starts munged,
//! slurmctld and slurmd on this machine from a generated slurm.conf, `scripts/slurm/submit.sh`
//! submits a tiny protocol as a job array of 3 shards and the report job after it, and the
//! report's `results.csv` must be byte for byte a single process's. Skipped, with the reason
//! printed, where Slurm is not installed (or the test does not run as root, which the local
//! cluster's daemons need), except when `CI` is set: there that is a failure (`.ci/run`
//! installs `slurm-wlm` and `munge`). Also the flags' refusals, which need no Slurm.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{run, stderr, stdout};

/// The smallest protocol the CLI can ask for: Table I of `--quick` (5 models × 4 feature sets,
/// no extras) on 5 training and 2 test episodes per object, networks for one epoch.
const TINY: [&str; 11] = [
    "--quick",
    "--only",
    "table1",
    "--extras",
    "none",
    "--train-episodes",
    "5",
    "--test-episodes",
    "2",
    "--epochs",
    "1",
];
const UNITS: usize = 20;

fn scripts() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/slurm")
}

/// Why Slurm cannot run here, if it cannot.
fn no_slurm() -> Option<String> {
    let found = |b: &str| {
        std::env::var_os("PATH")
            .map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
            .unwrap_or_default()
            .into_iter()
            .chain([PathBuf::from("/usr/sbin"), PathBuf::from("/usr/bin")])
            .any(|d| d.join(b).is_file())
    };
    let missing: Vec<&str> = [
        "munged",
        "slurmctld",
        "slurmd",
        "sbatch",
        "squeue",
        "scontrol",
        "sinfo",
    ]
    .into_iter()
    .filter(|b| !found(b))
    .collect();
    if !missing.is_empty() {
        return Some(format!(
            "no {} (apt-get install -y slurm-wlm munge)",
            missing.join(", ")
        ));
    }
    let uid = Command::new("id").arg("-u").output().ok()?;
    if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
        return Some("not root: the local cluster's daemons run as root".into());
    }
    None
}

#[test]
fn a_job_array_of_three_shards_gives_the_results_of_a_single_run() {
    if let Some(why) = no_slurm() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set and Slurm cannot run: {why}"
        );
        eprintln!("skipping the Slurm test: {why}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let single = dir.path().join("single");
    let mut args = vec!["reproduce", "--out", single.to_str().unwrap()];
    args.extend(TINY);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));

    // The cluster's jobs write their logs in the submitting folder.
    let logs = dir.path().join("logs");
    std::fs::create_dir(&logs).unwrap();
    let sharded = dir.path().join("sharded");
    let o = Command::new("timeout")
        // TERM at the limit: local_cluster.sh stops its daemons on it.
        .arg("900")
        .arg(scripts().join("local_cluster.sh"))
        .arg(scripts().join("submit.sh"))
        .args(["--wait", "3", "--", "--out", sharded.to_str().unwrap()])
        .args(TINY)
        .env("PROPRIO", env!("CARGO_BIN_EXE_proprio"))
        .current_dir(&logs)
        .output()
        .unwrap();
    let mut shown = format!("{}\n{}", stdout(&o), stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(&logs)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for n in &names {
        shown.push_str(&format!(
            "\n---- {n}\n{}",
            std::fs::read_to_string(logs.join(n)).unwrap_or_default()
        ));
    }
    assert!(o.status.success(), "the cluster run failed:\n{shown}");
    assert!(stdout(&o).contains("report: completed"), "{shown}");

    // Three tasks, each its own shard; between them every unit, each computed once.
    let shard_logs: Vec<&String> = names
        .iter()
        .filter(|n| n.starts_with("proprio-shard-"))
        .collect();
    assert_eq!(shard_logs.len(), 3, "{shown}");
    let mut units = 0;
    for i in 1..=3 {
        let text: Vec<String> = shard_logs
            .iter()
            .map(|n| std::fs::read_to_string(logs.join(n)).unwrap())
            .filter(|t| t.contains(&format!("shard {i}/3 of job")))
            .collect();
        assert_eq!(text.len(), 1, "shard {i}/3:\n{shown}");
        let summary = text[0]
            .lines()
            .find(|l| l.starts_with(&format!("shard {i}/3: ")) && l.contains(" units ("))
            .unwrap_or_else(|| panic!("no summary of shard {i}:\n{shown}"));
        // "shard I/3: K of 20 units (K computed, 0 cached; ...".
        let k: usize = summary.split(' ').nth(2).unwrap().parse().unwrap();
        assert!(
            summary.contains(&format!("{k} of {UNITS} units ({k} computed, 0 cached")),
            "{summary}"
        );
        units += k;
    }
    assert_eq!(units, UNITS, "{shown}");
    let report = names
        .iter()
        .find(|n| n.starts_with("proprio-report-"))
        .unwrap_or_else(|| panic!("no report log:\n{shown}"));
    let report = std::fs::read_to_string(logs.join(report)).unwrap();
    assert!(report.contains("wrote "), "{report}");

    assert_eq!(
        std::fs::read_to_string(sharded.join("results.csv")).unwrap(),
        std::fs::read_to_string(single.join("results.csv")).unwrap(),
        "results.csv of the cluster run differs from the single run's"
    );
}

#[test]
fn a_bad_shard_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    for (shard, expect) in [
        ("0/3", "1..=3"),
        ("4/3", "1..=3"),
        ("1/0", "N must be at least 1"),
        ("3", "expected I/N"),
        ("a/b", "expected I/N"),
    ] {
        let mut args = vec![
            "reproduce",
            "--out",
            out.to_str().unwrap(),
            "--shard",
            shard,
        ];
        args.extend(TINY);
        let o = run(&args);
        assert!(!o.status.success(), "{shard}");
        let e = stderr(&o);
        assert!(e.contains("--shard") && e.contains(expect), "{shard}: {e}");
    }
    let o = run(&[
        "reproduce",
        "--out",
        out.to_str().unwrap(),
        "--shard",
        "1/2",
        "--missing",
        "fail",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
    let o = run(&[
        "reproduce",
        "--out",
        out.to_str().unwrap(),
        "--missing",
        "skip",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("compute or fail"), "{}", stderr(&o));
    assert!(!out.exists(), "nothing written");
}

/// The report of a sharded run that found no shard's work: every unit named, nothing
/// simulated or fitted, no report.
#[test]
fn the_report_with_missing_fail_names_every_missing_unit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let mut args = vec![
        "reproduce",
        "--out",
        out.to_str().unwrap(),
        "--missing",
        "fail",
    ];
    args.extend(TINY);
    let o = run(&args);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains(&format!("{UNITS} of the {UNITS} units")), "{e}");
    assert_eq!(e.matches("missing: ").count(), UNITS, "{e}");
    for unit in ["lstm_t_w100_sim-f100-p0_r0", "svm_all_w100_sim-f100-p0_r0"] {
        assert!(e.contains(&format!("missing: {unit}")), "{e}");
    }
    assert!(e.contains("same flags"), "{e}");
    assert!(!out.join("report.md").exists());
    let cache = std::fs::read_dir(out.join("cache"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    for sub in ["data", "models", "scores"] {
        assert_eq!(
            std::fs::read_dir(cache.join(sub)).unwrap().count(),
            0,
            "{sub} written"
        );
    }
}
