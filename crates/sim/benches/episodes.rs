//! Episodes per second: `cargo bench -p proprio-sim`. Simulates 100-step episodes (random
//! plans, each after its own simulated grasp) of the eight paper objects on all cores (rayon)
//! and prints the rate, by wall clock and per CPU second (the machine may be shared: the CPU
//! time of this process is the steadier figure).
//!
//! Environment: `PROPRIO_SIM_BENCH_EPISODES` (per object, default 4), `PROPRIO_SIM_BENCH_REPEATS`
//! (default 3; the median is reported), `PROPRIO_SIM_BENCH_OBJECTS` (default `paper`),
//! `PROPRIO_SIM_BENCH_CONFIG` (TOML overrides of the simulator defaults, `;` for newlines).

use std::time::Instant;

use proprio_sim::{select_objects, simulate, SimConfig, SimOptions};

/// User + system CPU seconds of this process so far (Linux `/proc/self/stat`; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the command name (which is in parentheses and may contain spaces).
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
    // utime and stime are fields 14 and 15 of the whole line, 12 and 13 after the name.
    (ticks(11) + ticks(12)) / 100.0
}

fn env<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let over = std::env::var("PROPRIO_SIM_BENCH_CONFIG").unwrap_or_default();
    let cfg = SimConfig::from_toml_overrides(&over.replace(';', "\n")).expect("bench config");
    let objects =
        select_objects(&std::env::var("PROPRIO_SIM_BENCH_OBJECTS").unwrap_or("paper".into()))
            .expect("objects");
    let per_object: usize = env("PROPRIO_SIM_BENCH_EPISODES", 4);
    let repeats: usize = env("PROPRIO_SIM_BENCH_REPEATS", 3).max(1);
    let mut wall = Vec::new();
    let mut cpu = Vec::new();
    for r in 0..repeats {
        let opts = SimOptions {
            episodes: per_object,
            steps: 100,
            seed: 1 + 1000 * r as u64,
            sessions: 2,
            keep_drops: false,
            ..Default::default()
        };
        let (t0, c0) = (Instant::now(), cpu_seconds());
        let (ds, summary) = simulate(&cfg, &objects, &opts, &|| {}).expect("simulation runs");
        let (s, c) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
        let n = ds.len() as f64;
        println!(
            "run {r}: {} episodes of 100 steps ({} re-run drops, {} failed grasps) in {s:.2} s wall, {c:.2} s CPU on {} threads: {:.1} episodes/s, {:.1} episodes per CPU second",
            ds.len(), summary.drops_rerun, summary.failed_grasps, rayon::current_num_threads(), n / s, n / c.max(1e-9)
        );
        wall.push(n / s);
        cpu.push(n / c.max(1e-9));
    }
    println!(
        "proprio-sim: median of {repeats}: {:.1} episodes/s (wall), {:.1} episodes per CPU second, {} threads",
        median(wall),
        median(cpu),
        rayon::current_num_threads()
    );
}
