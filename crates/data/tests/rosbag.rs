//! Bags written by independent tooling (Python `rosbags`, via tests/make_bags.py) read back.
//! Skipped with a note when rosbags is not importable, unless `CI` is set: then it fails.

use std::path::Path;
use std::process::Command;

use proprio_data::io::rosbag::{is_bag, read_bag, BagOptions};
use proprio_data::Role;
use serde_json::Value;

/// Runs make_bags.py into `out`; `None` (after a note) when rosbags is missing outside CI.
fn make_bags(out: &Path) -> Option<Value> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/make_bags.py");
    let run = Command::new(&python).arg(&script).arg(out).output();
    let ci = std::env::var_os("CI").is_some_and(|v| !v.is_empty());
    let skip = |why: String| {
        if ci {
            panic!("CI is set, so the rosbags test must run: {why} (pip install rosbags)");
        }
        eprintln!("note: skipping the rosbags bag test: {why} (pip install rosbags to run it)");
        None
    };
    match run {
        Err(e) => skip(format!("cannot run `{python}`: {e}")),
        Ok(o) if o.status.code() == Some(3) => {
            skip(String::from_utf8_lossy(&o.stderr).trim().to_string())
        }
        Ok(o) if !o.status.success() => panic!(
            "make_bags.py failed ({}): {}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        ),
        Ok(_) => {
            let text = std::fs::read_to_string(out.join("expected.json")).unwrap();
            Some(serde_json::from_str(&text).unwrap())
        }
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// Equal up to JSON's decimal round trip (serde_json parses without exact rounding).
fn close(got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= 1e-12 * w.abs().max(1.0),
            "{got:?} != {want:?}"
        );
    }
}

#[test]
fn bags_written_by_rosbags() {
    let dir = tempfile::tempdir().unwrap();
    let Some(expected) = make_bags(dir.path()) else {
        return;
    };

    // JointState, selected joints, split at the 5 s pause.
    let joints = dir.path().join("joints");
    assert!(is_bag(&joints));
    let mut o = BagOptions::new("sphere");
    o.joints = vec!["finger_1".into(), "finger_2".into()];
    o.gap_s = Some(1.0);
    let d = read_bag(&joints, &o).unwrap();
    assert_eq!(d.classes, vec!["sphere"]);
    let names: Vec<&str> = d.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "finger_1.angle",
            "finger_2.angle",
            "finger_1.torque",
            "finger_2.torque"
        ]
    );
    let roles: Vec<Role> = d.channels.iter().map(|c| c.role).collect();
    assert_eq!(
        roles,
        [Role::Angle, Role::Angle, Role::Torque, Role::Torque]
    );
    assert_eq!(d.len(), 2);
    assert_eq!((d.episodes[0].len(), d.episodes[1].len()), (20, 10));
    assert_eq!(d.episodes[0].id, "joints-0");
    assert_eq!(d.episodes[0].get("bag"), Some("joints"));
    let rows = expected["joints"].as_array().unwrap();
    let all: Vec<&[f64]> = d
        .episodes
        .iter()
        .flat_map(|e| (0..e.len()).map(move |t| e.state(t)))
        .collect();
    assert_eq!(all.len(), rows.len());
    for (s, r) in all.iter().zip(rows) {
        let want = [
            f(&r["position"]["finger_1"]),
            f(&r["position"]["finger_2"]),
            f(&r["effort"]["finger_1"]),
            f(&r["effort"]["finger_2"]),
        ];
        close(s, &want);
    }
    assert_eq!(
        d.episodes[1].get("start_ns"),
        Some(rows[20]["t"].to_string().as_str())
    );
    // One file of the bag, all joints (in the first message's order), no split.
    let file = joints.join("joints.mcap");
    let d = read_bag(&file, &BagOptions::new("sphere")).unwrap();
    assert_eq!(d.len(), 1);
    assert_eq!(d.channels[0].name, "wrist.angle");
    assert_eq!(d.episodes[0].len(), 30);
    close(
        &d.episodes[0].state(1)[..1],
        &[f(&rows[1]["position"]["wrist"])],
    );

    // The OpenHand node's topics, zstd-compressed: each position with the latest load.
    let d = read_bag(&dir.path().join("gripper"), &BagOptions::new("cylinder")).unwrap();
    let names: Vec<&str> = d.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "motor0.angle",
            "motor1.angle",
            "motor0.torque",
            "motor1.torque"
        ]
    );
    let pos = expected["gripper"]["pos"].as_array().unwrap();
    let load = expected["gripper"]["load"].as_array().unwrap();
    let e = &d.episodes[0];
    assert_eq!(e.len(), pos.len());
    for (t, p) in pos.iter().enumerate() {
        let l = load
            .iter()
            .rfind(|l| l["t"].as_u64() <= p["t"].as_u64())
            .unwrap();
        let want = [
            f(&p["data"][0]),
            f(&p["data"][1]),
            f(&l["data"][0]),
            f(&l["data"][1]),
        ];
        close(e.state(t), &want);
    }
    // Joint names for the arrays, and a clear error for a wrong count.
    let mut o = BagOptions::new("cylinder");
    o.joints = vec!["left".into(), "right".into()];
    let d = read_bag(&dir.path().join("gripper"), &o).unwrap();
    assert_eq!(d.channels[0].name, "left.angle");
    o.joints = vec!["only".into()];
    let err = read_bag(&dir.path().join("gripper"), &o)
        .unwrap_err()
        .to_string();
    assert!(err.contains("2 values for 1 joints"), "{err}");
}
