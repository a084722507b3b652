//! Native Parquet files round-trip exactly and open in pandas.

use std::path::Path;
use std::process::Command;

use proprio_data::io::{read_dataset, read_ts, write_parquet, ReadOptions};
use proprio_data::{Channel, Dataset, Episode, Role};

const SCRIPT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../scripts/check_parquet.py"
);
const BASIC: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/uea/BasicMotions/BasicMotions_TRAIN.ts"
);

fn sample() -> Dataset {
    let ch = vec![
        Channel::new("pos_1", Role::Angle),
        Channel::new("load_1", Role::Torque),
        Channel::new("act_1", Role::Action),
    ];
    let eps = (0..5)
        .map(|i| {
            let n = 3 + i;
            let vals = (0..n * 3).map(|k| (k as f64) * 0.1 - i as f64).collect();
            let e = Episode::new(format!("ep{i}"), ["sqr", "cyl"][i % 2], 3, vals)
                .with_meta("plan", (i % 3).to_string());
            if i == 2 {
                e.with_meta("session", "2021-11-09")
            } else {
                e
            }
        })
        .collect();
    Dataset::new(ch, eps).unwrap()
}

/// Runs the pandas check; returns false (after a note) when pandas/pyarrow are unavailable
/// outside CI.
fn pandas_check(path: &Path, rows: usize) -> bool {
    let out = Command::new("python3")
        .arg(SCRIPT)
        .arg(path)
        .arg(rows.to_string())
        .output();
    let out = match out {
        Ok(o) => o,
        Err(e) => return unavailable(&format!("cannot run python3: {e}")),
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(3) {
        return unavailable(&stderr);
    }
    assert!(
        out.status.success(),
        "check_parquet.py failed: {stderr}{}",
        String::from_utf8_lossy(&out.stdout)
    );
    true
}

fn unavailable(why: &str) -> bool {
    if std::env::var_os("CI").is_some() {
        panic!("pandas/pyarrow needed in CI: {why}");
    }
    eprintln!("note: skipping the pandas check ({why})");
    false
}

#[test]
fn round_trip_and_pandas() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("sample.parquet");
    let ds = sample();
    write_parquet(&ds, &p).unwrap();
    assert_eq!(read_dataset(&p, &ReadOptions::default()).unwrap(), ds);
    let rows: usize = ds.episodes.iter().map(|e| e.len()).sum();
    pandas_check(&p, rows);

    // A real benchmark: exact f64 values and the @classLabel order survive.
    let bm = read_ts(Path::new(BASIC)).unwrap();
    let p = dir.path().join("bm.pq");
    write_parquet(&bm, &p).unwrap();
    assert_eq!(read_dataset(&p, &ReadOptions::default()).unwrap(), bm);
    pandas_check(&p, 40 * 100);
}
