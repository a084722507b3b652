//! Episodes per second: `cargo bench -p proprio-sim`. Simulates 100-step episodes of the six
//! OpenHand objects on all cores (rayon) and prints the rate.

use std::time::Instant;

use proprio_sim::{openhand_objects, simulate, SimConfig, SimOptions};

fn main() {
    let cfg = SimConfig::default();
    let objects = openhand_objects();
    let per_object: usize = std::env::var("PROPRIO_SIM_BENCH_EPISODES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(4);
    let opts = SimOptions {
        episodes: per_object,
        steps: 100,
        seed: 1,
        sessions: 2,
        keep_drops: true,
        ..Default::default()
    };
    let t0 = Instant::now();
    let (ds, summary) = simulate(&cfg, &objects, &opts, &|| {}).expect("simulation runs");
    let s = t0.elapsed().as_secs_f64();
    let steps: usize = ds.episodes.iter().map(|e| e.len()).sum();
    println!(
        "proprio-sim: {} episodes of ≤100 steps ({} states, {} failed grasps, {} drops kept) in {:.2} s on {} threads: {:.1} episodes/s, {:.0} states/s",
        ds.len(), steps, summary.failed_grasps, summary.drops_kept, s, rayon::current_num_threads(), ds.len() as f64 / s, steps as f64 / s
    );
}
