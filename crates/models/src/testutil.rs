//! Synthetic windows for the tests.

use proprio_data::Windows;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Approximately normal noise (sum of uniforms), enough for test data.
fn noise(rng: &mut ChaCha8Rng) -> f32 {
    (0..6).map(|_| rng.random::<f32>()).sum::<f32>() - 3.0
}

/// `per_class` windows of each of `k` classes (w = 5, c = 2): class `j` is a noisy constant
/// offset of `2j` on channel 0 and `-j` on channel 1, well separated.
pub fn blobs(k: usize, per_class: usize, seed: u64) -> Windows {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Windows::new(5, 2);
    let mut x = vec![0.0f32; 10];
    for i in 0..per_class {
        for j in 0..k {
            for t in 0..5 {
                x[2 * t] = 2.0 * j as f32 + 0.3 * noise(&mut rng);
                x[2 * t + 1] = -(j as f32) + 0.3 * noise(&mut rng);
            }
            out.push(&x, j, i * k + j, 0);
        }
    }
    out
}

/// An imbalanced, overlapping two-class task (train 360:40, test 100:100): classes differ by a
/// shift of 0.8 noise units, so the majority class wins most of the overlap unless weighted.
pub fn imbalanced(seed: u64) -> (Windows, Windows) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut make = |n0: usize, n1: usize| {
        let mut out = Windows::new(2, 1);
        for (class, n) in [(0usize, n0), (1, n1)] {
            for i in 0..n {
                let x = [
                    0.8 * class as f32 + noise(&mut rng),
                    0.8 * class as f32 + noise(&mut rng),
                ];
                out.push(&x, class, i, 0);
            }
        }
        out
    };
    let train = make(360, 40);
    let test = make(100, 100);
    (train, test)
}
