//! Where an episode's time goes: simulated seconds and wall time of the grasp (close, re-tighten,
//! settle; failed attempts included) and of a 100-step random plan, one thread, per object.
//!
//! `cargo build --release --workspace --examples && target/release/examples/phases [OBJECTS] [SEEDS] [TOML overrides, ';' for newlines]`
//! (defaults: `paper`, 4 seeds). Also prints the object yaw range (rad) over the plans (`YAW=1`: per
//! episode); `TRACE=object/seed` prints that episode state by state.

use std::time::Instant;

use proprio_sim::episode::{grasp, run_on_hand, EpisodeOptions, Session};
use proprio_sim::hand::{object_shape, Hand};
use proprio_sim::*;
use rand::{Rng, SeedableRng};

mod common;

fn main() {
    let common::ExampleArgs {
        objects,
        n: seeds,
        cfg,
    } = common::example_args("paper", 4);
    let g = &cfg.grasp;
    let (mut gs, mut gw, mut es, mut ew) = (0.0, 0.0, 0.0, 0.0);
    let mut n = 0usize;
    let mut yaw_ranges: Vec<(String, f64)> = Vec::new();
    for o in &objects {
        let shape = object_shape(o);
        for seed in 1..=seeds {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let t0 = Instant::now();
            let mut sim_t = 0.0;
            let mut hand = None;
            for _ in 0..g.max_attempts {
                let mut h = Hand::new(&cfg);
                let pose = [
                    rng.random_range(-g.start_x..=g.start_x),
                    g.start_y + rng.random_range(-g.start_y_jitter..=g.start_y_jitter),
                    rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
                ];
                h.insert_object(shape.clone(), pose);
                let ok = grasp(&mut h);
                sim_t += h.time;
                if ok {
                    hand = Some(h);
                    break;
                }
            }
            gw += t0.elapsed().as_secs_f64();
            gs += sim_t;
            let Some(mut h) = hand else { continue };
            let plan = ActionPlan::random(&cfg.episode.plan_params(), 100, &mut rng);
            let opts = EpisodeOptions {
                plan,
                session: Session::ideal(),
                noise: false,
            };
            let t1 = Instant::now();
            let t_before = h.time;
            let (values, reason) = run_on_hand(&mut h, &opts, 1);
            ew += t1.elapsed().as_secs_f64();
            es += h.time - t_before;
            n += 1;
            let yaw: Vec<f64> = values.chunks(episode::N_CHANNELS).map(|s| s[8]).collect();
            if std::env::var("TRACE").is_ok_and(|t| t == format!("{}/{seed}", o.name)) {
                // state by state: yaw, x, y (mm), actuator angles, true joint angles, tensions
                for s in values.chunks(episode::N_CHANNELS) {
                    println!(
                        "yaw {:7.3} x {:6.2} y {:7.2} θ {:.3} {:.3} q1 {:.3} {:.3} q2 {:.3} {:.3} T {:5.1} {:5.1}",
                        s[8], s[6] * 1e3, s[7] * 1e3, s[0], s[1], s[9], s[10], s[11], s[12], s[13], s[14]
                    );
                }
            }
            // unwrapped yaw range
            let mut acc = 0.0f64;
            let (mut lo, mut hi) = (0.0f64, 0.0f64);
            for w in yaw.windows(2) {
                let d = (w[1] - w[0] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                acc += d;
                lo = lo.min(acc);
                hi = hi.max(acc);
            }
            yaw_ranges.push((
                format!(
                    "{}/{seed}{}",
                    o.name,
                    if reason == EndReason::Dropped {
                        "!"
                    } else {
                        ""
                    }
                ),
                hi - lo,
            ));
        }
    }
    let n = n.max(1) as f64;
    println!(
        "{n} episodes: grasp {:.2} s simulated, {:.1} ms wall ({:.2} µs/step); plan {:.2} s simulated, {:.1} ms wall ({:.2} µs/step); {:.1} episodes per CPU second",
        gs / n,
        gw / n * 1e3,
        gw / gs * cfg.sim.dt * 1e6,
        es / n,
        ew / n * 1e3,
        ew / es * cfg.sim.dt * 1e6,
        n / (gw + ew)
    );
    let mut r: Vec<f64> = yaw_ranges.iter().map(|x| x.1).collect();
    r.sort_by(f64::total_cmp);
    println!(
        "yaw range per 100 steps (rad): median {:.3}, p90 {:.3}, max {:.3}",
        r[r.len() / 2],
        r[(r.len() * 9) / 10],
        r[r.len() - 1]
    );
    if std::env::var_os("YAW").is_some() {
        for (name, y) in &yaw_ranges {
            print!("{name}:{y:.2} ");
        }
        println!();
    }
}
