//! Reading the aeon fixtures (`fixtures/make_*_fixture.py`), shared by the tests that check
//! MiniRocket and MultiRocket-Hydra against aeon.

use proprio_data::Windows;
use serde_json::Value;

/// The committed fixture `fixtures/{file}`, or the one the environment variable `var` names
/// (CI writes fresh ones with aeon).
pub fn fixture(var: &str, file: &str) -> Value {
    let path = std::env::var(var)
        .unwrap_or_else(|_| format!("{}/tests/fixtures/{file}", env!("CARGO_MANIFEST_DIR")));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!("{path}: {e} (run the make_*_fixture.py script that writes {file})")
    });
    serde_json::from_str(&text).expect("fixture JSON")
}

pub fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

pub fn ints(v: &Value) -> Vec<usize> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_u64().expect("integer") as usize)
        .collect()
}

/// `[case][channel][time]` (aeon's layout) as windows `[step][channel]`, case `i` labelled
/// `label(i)`.
pub fn windows(v: &Value, label: impl Fn(usize) -> usize) -> Windows {
    let cases = v.as_array().unwrap();
    let c = cases[0].as_array().unwrap().len();
    let w = cases[0][0].as_array().unwrap().len();
    let mut out = Windows::new(w, c);
    for (i, case) in cases.iter().enumerate() {
        let chans: Vec<Vec<f64>> = case.as_array().unwrap().iter().map(floats).collect();
        let mut x = vec![0.0f32; w * c];
        for t in 0..w {
            for ch in 0..c {
                x[t * c + ch] = chans[ch][t] as f32;
            }
        }
        out.push(&x, label(i), i, 0);
    }
    out
}
