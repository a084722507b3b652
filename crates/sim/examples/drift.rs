//! Zero-action drift of grasped objects: grasp from several start poses, hold the actuators'
//! goals for 10 s, print how far the object moved.
//!
//! `cargo run --release -p proprio-sim --example drift -- [OBJECTS] [SEEDS] [TOML overrides with ';' for newlines]`
//! (defaults: `openhand`, 4 seeds; `paper` separately: both have an `ellipse`). `TRACE=1` prints the per-second trace.

use proprio_sim::episode::grasped_hand;
use proprio_sim::hand::object_shape;
use rand::SeedableRng;
use rayon::prelude::*;

mod common;

fn main() {
    let common::ExampleArgs {
        objects,
        n: seeds,
        cfg,
    } = common::example_args("openhand", 4);
    let t0 = std::time::Instant::now();
    let jobs: Vec<(usize, u64)> = (0..objects.len())
        .flat_map(|o| (1..=seeds).map(move |s| (o, s)))
        .collect();
    let shapes: Vec<_> = objects.iter().map(object_shape).collect();
    let out: Vec<((String, String), (f64, usize))> = jobs
        .par_iter()
        .map(|&(o, seed)| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (h, f) = grasped_hand(&cfg, &shapes[o], &mut rng);
            let Some(mut h) = h else {
                return (("nograsp".to_string(), String::new()), (f64::INFINITY, f));
            };
            let p0 = h.object_pose().unwrap();
            let mut tr = String::new();
            let mut first_drift = f64::NAN;
            let mut jv = 0.0f64;
            let mut jn = 0usize;
            for _ in 0..10 {
                for _ in 0..((1.0 / cfg.sim.dt) as usize) {
                    h.step();
                    let b = &h.world.bodies[h.object.as_ref().unwrap().body];
                    jv += (b.linvel().length() as f64).powi(2);
                    jn += 1;
                }
                let q = h.object_pose().unwrap();
                if first_drift.is_nan() {
                    first_drift = (q[0] - p0[0]).hypot(q[1] - p0[1]) * 1e3;
                }
                tr += &format!(
                    " ({:.2},{:.2} T{:.1},{:.1} τ{:.3},{:.3})",
                    (q[0] - p0[0]) * 1e3,
                    (q[1] - p0[1]) * 1e3,
                    h.tension[0],
                    h.tension[1],
                    h.actuators[0].torque,
                    h.actuators[1].torque
                );
            }
            let p1 = h.object_pose().unwrap();
            let first = first_drift;
            let touch = h.object_touches(0) && h.object_touches(1);
            let dist = if touch {
                (p1[0] - p0[0]).hypot(p1[1] - p0[1]) * 1e3
            } else {
                f64::INFINITY
            };
            (
                (
                    format!(
                        "{:.2}{}{}{}{}",
                        (p1[0] - p0[0]).hypot(p1[1] - p0[1]) * 1e3,
                        if std::env::var_os("JIT").is_some() {
                            format!("~{:.1}", (jv / jn as f64).sqrt() * 1e3)
                        } else {
                            String::new()
                        },
                        if std::env::var_os("FIRST").is_some() {
                            format!("[{:.2}]", first)
                        } else {
                            String::new()
                        },
                        if touch { "" } else { "!" },
                        if f > 0 {
                            format!("(f{f})")
                        } else {
                            String::new()
                        }
                    ),
                    tr,
                ),
                (dist, f),
            )
        })
        .collect();
    let (res, stats): (Vec<(String, String)>, Vec<(f64, usize)>) = out.into_iter().unzip();
    let bad: Vec<String> = jobs
        .iter()
        .zip(&res)
        .filter(|(_, r)| {
            let num: String =
                r.0.chars()
                    .take_while(|c| c.is_ascii_digit() || *c == '.')
                    .collect();
            num.parse::<f64>().map_or(true, |d| d >= 1.0) || r.0.contains('!')
        })
        .map(|(j, r)| format!("{}/s{}:{}", objects[j.0].name, j.1, r.0))
        .collect();
    println!(
        "{} of {} grasps drift >= 1 mm or drop: {:?}",
        bad.len(),
        jobs.len(),
        bad
    );
    if std::env::var_os("SUMMARY").is_some() {
        return;
    }
    if std::env::var_os("TABLE").is_some() {
        println!(
            "| object | grasps | median drift (mm) | max drift (mm) | failed grasps before them |"
        );
        println!("|---|---|---|---|---|");
        for (o, obj) in objects.iter().enumerate() {
            let mut d: Vec<f64> = Vec::new();
            let mut failed = 0;
            for (j, r) in jobs.iter().zip(&stats) {
                if j.0 == o {
                    d.push(r.0);
                    failed += r.1;
                }
            }
            d.sort_by(f64::total_cmp);
            println!(
                "| {} | {} | {:.3} | {:.3} | {failed} |",
                obj.name,
                d.len(),
                d[d.len() / 2],
                d[d.len() - 1]
            );
        }
        return;
    }
    for (o, obj) in objects.iter().enumerate() {
        let r: Vec<&(String, String)> = jobs
            .iter()
            .zip(&res)
            .filter(|(j, _)| j.0 == o)
            .map(|(_, r)| r)
            .collect();
        println!(
            "{:12} drift mm {:?}",
            obj.name,
            r.iter().map(|x| x.0.as_str()).collect::<Vec<_>>()
        );
        if std::env::var_os("TRACE").is_some() {
            for (s, x) in r.iter().enumerate() {
                println!("   s{}:{}", s + 1, x.1);
            }
        }
    }
    println!("{:?}", t0.elapsed());
}
