//! What the binary's test files share: running it, reading its output, the shared data, and a
//! small two-object "hand" written as CSV.
#![allow(dead_code)] // each test file uses its own part

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn proprio() -> Command {
    Command::new(env!("CARGO_BIN_EXE_proprio"))
}

pub fn run(args: &[&str]) -> Output {
    proprio().args(args).output().expect("runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A file of `../shared/data` (beside the checkout).
pub fn shared(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel)
}

/// The column flags of [`write_objects_csv`]'s files.
pub const COLS: [&str; 10] = [
    "--episode-col",
    "ep",
    "--label-col",
    "obj",
    "--angle-cols",
    "pos1,pos2",
    "--torque-cols",
    "load1,load2",
    "--group-col",
    "plan",
];

/// Objects on a little hand whose loads grow at their own rate (`slope`) under the same motion,
/// `n` episodes each of `len` steps, each episode with its own offset (a session bias) and plan
/// `k % 3`. With `wobble = Some(seed)` each episode's rate is also off by a deterministic
/// amount, so that some episodes are hard.
pub fn write_objects_csv(
    dir: &Path,
    name: &str,
    objects: &[(&str, f64)],
    n: usize,
    len: usize,
    wobble: Option<u64>,
) -> PathBuf {
    let p = dir.join(name);
    let mut f = std::fs::File::create(&p).unwrap();
    writeln!(f, "ep,obj,plan,pos1,pos2,load1,load2").unwrap();
    for (obj, slope) in objects {
        for k in 0..n {
            let off = 10.0 * k as f64;
            let r = wobble.map_or(0.0, |seed| {
                ((k as f64 + 1.0) * (seed as f64 + 1.7) * 12.9898).sin() * 0.6
            });
            for t in 0..len {
                let t = t as f64;
                let wiggle = (t * 0.7 + k as f64).sin() * 0.05;
                writeln!(
                    f,
                    "{obj}{k},{obj},{},{},{},{},{}",
                    k % 3,
                    off + 0.01 * t,
                    off - 0.01 * t,
                    off + (slope + r) * 0.02 * t + wiggle,
                    off + (slope + r) * 0.03 * t - wiggle
                )
                .unwrap();
            }
        }
    }
    p
}

/// The model file's JSON header (layout: recognition's bundle.rs).
pub fn bundle_header(model: &Path) -> serde_json::Value {
    let b = std::fs::read(model).unwrap();
    let n = u64::from_le_bytes(b[16..24].try_into().unwrap()) as usize;
    serde_json::from_slice(&b[24..24 + n]).unwrap()
}
