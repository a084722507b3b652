//! The small task the network tests share (tests/networks.rs, tests/vulkan.rs).

use proprio_data::Windows;
use proprio_models::TrainingSet;
use proprio_neural::{NeuralClassifier, NeuralParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Window length, channels and classes of [`task`].
pub const W: usize = 24;
pub const C: usize = 2;
pub const M: usize = 3;

/// Class k: a sinusoid of k+1 periods per window on channel 0 (random phase and amplitude),
/// its quadrature on channel 1, plus noise. One episode per window.
pub fn task(n_per_class: usize, seed: u64) -> Windows {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Windows::new(W, C);
    let mut ep = 0;
    for _ in 0..n_per_class {
        for k in 0..M {
            let phase = rng.random::<f32>() * std::f32::consts::TAU;
            let amp = 0.7 + 0.6 * rng.random::<f32>();
            let f = (k + 1) as f32 * std::f32::consts::TAU / W as f32;
            let mut v = Vec::with_capacity(W * C);
            for t in 0..W {
                let a = f * t as f32 + phase;
                v.push(amp * a.sin() + 0.15 * (rng.random::<f32>() - 0.5));
                v.push(amp * a.cos() + 0.15 * (rng.random::<f32>() - 0.5));
            }
            out.push(&v, k, ep, 0);
            ep += 1;
        }
    }
    out
}

/// Checks `p` and fits it on `windows` (the task's `M` classes, no class weights).
pub fn fit(p: NeuralParams, windows: &Windows, seed: u64) -> NeuralClassifier {
    let data = TrainingSet {
        windows,
        n_classes: M,
        class_weight: None,
        seed,
    };
    p.check().unwrap().fit_neural(&data).unwrap()
}
