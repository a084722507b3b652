//! The virtual hand against ROBOTIS's official Python Dynamixel SDK (tests/sdk_client.py), an
//! independent implementation of Protocol 2.0: if it talks to the virtual hand, so will any
//! user's script written for real XM430 servos. Skipped with a note when `dynamixel_sdk` is not
//! importable, unless `CI` is set: then it fails (`.ci/run` installs `dynamixel-sdk`).

use std::path::Path;
use std::process::Command;

use proprio_sim::select_objects;
use proprio_virtual::{VirtualHand, VirtualHandConfig};
use serde_json::Value;

#[test]
fn the_dynamixel_sdk_drives_the_virtual_hand() {
    let mut cfg = VirtualHandConfig::new(Some(select_objects("cyl30").unwrap().remove(0)));
    cfg.noise = false;
    let hand = VirtualHand::spawn(cfg).unwrap();
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/sdk_client.py");
    let run = Command::new(&python).arg(&script).arg(hand.path()).output();
    let ci = std::env::var_os("CI").is_some_and(|v| !v.is_empty());
    let skip = |why: String| {
        if ci {
            panic!(
                "CI is set, so the Dynamixel SDK test must run: {why} (pip install dynamixel-sdk)"
            );
        }
        eprintln!(
            "note: skipping the Dynamixel SDK test: {why} (pip install dynamixel-sdk to run it)"
        );
    };
    let o = match run {
        Err(e) => return skip(format!("cannot run `{python}`: {e}")),
        Ok(o) if o.status.code() == Some(3) => {
            return skip(String::from_utf8_lossy(&o.stderr).trim().to_string())
        }
        Ok(o) => o,
    };
    assert!(
        o.status.success(),
        "sdk_client.py failed ({}): {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let j: Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    let int = |k: &str| j[k].as_i64().unwrap_or_else(|| panic!("{k} in {j}"));
    for i in [1, 2] {
        assert_eq!(int(&format!("ping_{i}")), 1020, "{j}");
        assert_eq!(int(&format!("model_{i}")), 1020, "{j}");
        assert_eq!(int(&format!("hardware_{i}")), 0, "{j}");
        assert_eq!(int(&format!("torque_{i}")), 1, "{j}");
        // The fingers followed the goal (200 counts closed), before touching the object: the
        // present position lags it a little, and the current (the springs and the gearbox's
        // friction, 63 counts on the fitted hand) stays below the 80 counts at which a grasp
        // stops closing, which the object's contact would exceed.
        let goal = j["goal"][i - 1].as_i64().unwrap();
        let pos = int(&format!("position_{i}"));
        assert!(
            (goal - pos).abs() <= 10,
            "servo {i}: goal {goal}, position {pos}"
        );
        let cur = int(&format!("current_{i}"));
        assert!(cur.abs() < 80, "servo {i}: current {cur}");
        assert_eq!(int(&format!("current_off_{i}")), 0, "{j}");
        assert!(
            (j["bulk_position"][i - 1].as_i64().unwrap() - pos).abs() <= 3,
            "{j}"
        );
        if let Some(fast) = j.get("fast_position") {
            assert!((fast[i - 1].as_i64().unwrap() - pos).abs() <= 3, "{j}");
        }
    }
    // Both fingers start at the hand's open pose (not the 2048 centre: the spools are wound
    // back to open), and the sync write moved each 200 counts from there. The hand runs in
    // real time here, and the two reads are a few ms apart: on a loaded machine the spools may
    // still be settling from the spawn (2026 and 2023 once in 10 runs beside a second build,
    // scripts/stress_hand_tests.sh), so the two agree within 8 counts (0.7°), not exactly.
    let start: Vec<i64> = (0..2).map(|i| j["start"][i].as_i64().unwrap()).collect();
    assert!((start[0] - start[1]).abs() <= 8, "{j}");
    assert!((1024..=3072).contains(&start[0]), "{j}");
    for i in 0..2 {
        assert_eq!(j["goal"][i].as_i64().unwrap(), start[i] + 200, "{j}");
    }
    assert_eq!(j["broadcast"], serde_json::json!([1, 2]));
    assert_eq!(j["ping_3_timeout"], Value::Bool(true));
    // Access errors (7): a read-only field, and EEPROM with torque on.
    assert_eq!(int("read_only_error"), 7);
    assert_eq!(int("eeprom_error"), 7);
    // The virtual servos saw the SDK's packets with good CRCs only.
    assert_eq!(hand.servos().bad_crc_count(), 0);
}
