//! Training data shared by the ROCKET-family tests (`minirocket.rs`, `multirocket_hydra.rs`):
//! UEA BasicMotions from `../shared` and synthetic sine waves.

use std::path::{Path, PathBuf};

use proprio_data::Windows;

pub fn basic_motions() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/uea/BasicMotions")
}

/// A `.ts` file as windows of the whole series (one per series, its index as episode), with
/// the class names of the first file read.
pub fn read(path: &Path, classes: &mut Vec<String>) -> Windows {
    let ds = proprio_data::io::read_ts(path).unwrap_or_else(|e| panic!("{e}"));
    if classes.is_empty() {
        classes.extend(ds.classes.iter().cloned());
    }
    assert_eq!(&ds.classes, classes);
    let w = ds.episodes[0].len();
    let mut out = Windows::new(w, ds.episodes[0].n_channels);
    for (i, ep) in ds.episodes.iter().enumerate() {
        let label = classes.iter().position(|c| *c == ep.label).unwrap();
        out.push_episode(ep, w, label, i);
    }
    out
}

/// Windows of `k` classes: noisy sine waves of class-dependent frequency, over `c` channels,
/// several windows per episode.
pub fn waves(k: usize, episodes_per_class: usize, w: usize, c: usize, seed: u64) -> Windows {
    let mut out = Windows::new(w, c);
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut noise = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) as f64 / (1u64 << 31) as f64 - 0.5) as f32
    };
    for e in 0..k * episodes_per_class {
        let class = e % k;
        for start in [0, 3, 6] {
            let mut x = vec![0.0f32; w * c];
            for t in 0..w {
                for ch in 0..c {
                    let phase = (t + start) as f32 * (class + 1) as f32 * 0.3 + ch as f32;
                    x[t * c + ch] = phase.sin() + 0.3 * noise();
                }
            }
            out.push(&x, class, e, start);
        }
    }
    out
}
