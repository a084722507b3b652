//! Calibration check against the real OpenHand recordings: replays the recorded action plans on
//! the simulated hand with the six OpenHand objects and compares the ranges of the actuator
//! signals in the recordings' own units (normalised position, Present Current counts).
//!
//! `cargo run --release -p proprio-sim --example calibrate -- [train.csv.gz [episodes per object]]`
//! (default: the shared copy beside the checkout).

use std::collections::BTreeMap;
use std::io::Read;

use proprio_sim::episode::{run_episode, EpisodeOptions, Session};
use proprio_sim::hand::object_shape;
use proprio_sim::*;

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .map(std::path::PathBuf::from)
        .or_else(proprio_data::openhand::shared_copy)
        .expect("give the path of the OpenHand recordings (train.csv.gz)");
    let per_object: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(6);
    // CFG: a TOML file over the defaults; or OVERRIDES: TOML text, ';' for newlines
    let cfg = match (std::env::var("CFG"), std::env::var("OVERRIDES")) {
        (Ok(p), _) => SimConfig::from_file(std::path::Path::new(&p)).unwrap(),
        (_, Ok(o)) => SimConfig::from_toml_overrides(&o.replace(';', "\n")).unwrap(),
        _ => SimConfig::default(),
    };
    let regs = Registers::from_config(&cfg.actuator);
    let scale = proprio_sim::plan::recorded_action_scale(&cfg);
    let mut text = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap())
        .read_to_string(&mut text)
        .unwrap();
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let h = rd.headers().unwrap().clone();
    let c = |n: &str| h.iter().position(|x| x == n).unwrap();
    let cyaw = c("object_yaw_rad");
    let (ce, co, cv, cp1, cp2, cl1, cl2, ca1, ca2, cs) = (
        c("episode"),
        c("object"),
        c("variant"),
        c("actuator_pos_1"),
        c("actuator_pos_2"),
        c("actuator_load_1"),
        c("actuator_load_2"),
        c("action_1"),
        c("action_2"),
        c("step"),
    );
    // real: per object, values of the first 100 steps of every episode; plans: first `per_object` episodes
    let mut real: BTreeMap<String, [Vec<f64>; 4]> = BTreeMap::new();
    let mut real_first: BTreeMap<String, [Vec<f64>; 4]> = BTreeMap::new();
    let mut plans: BTreeMap<String, Vec<ActionPlan>> = BTreeMap::new();
    let mut last_ep = String::new();
    // real yaw per episode (first 100 steps), per object
    let mut real_yaw: BTreeMap<String, BTreeMap<String, Vec<f64>>> = BTreeMap::new();
    for r in rd.records() {
        let r = r.unwrap();
        if r.get(cv).unwrap() != r.get(co).unwrap() {
            continue;
        } // the later cyl30 set-ups
        let step: usize = r.get(cs).unwrap().parse().unwrap();
        if step > 100 {
            continue;
        }
        let o = r.get(co).unwrap().to_string();
        let f = |i: usize| r.get(i).unwrap().parse::<f64>().unwrap();
        if step == 0 {
            let e = real_first.entry(o.clone()).or_default();
            e[0].push(f(cp1));
            e[1].push(f(cp2));
            e[2].push(f(cl1).abs());
            e[3].push(f(cl2).abs());
        }
        if let Ok(y) = r.get(cyaw).unwrap().parse::<f64>() {
            real_yaw
                .entry(o.clone())
                .or_default()
                .entry(r.get(ce).unwrap().to_string())
                .or_default()
                .push(y);
        }
        let e = real.entry(o.clone()).or_default();
        e[0].push(f(cp1));
        e[1].push(f(cp2));
        e[2].push(f(cl1).abs());
        e[3].push(f(cl2).abs());
        let ps = plans.entry(o.clone()).or_default();
        if r.get(ce).unwrap() != last_ep {
            last_ep = r.get(ce).unwrap().to_string();
            if ps.len() < per_object {
                ps.push(ActionPlan {
                    name: last_ep.clone(),
                    actions: Vec::new(),
                });
            } else {
                last_ep = String::new();
                continue;
            }
        }
        if let Some(p) = ps.last_mut() {
            if p.name == last_ep {
                p.actions.push([f(ca1) * scale, f(ca2) * scale]);
            }
        }
    }
    let mut yaw_rows = Vec::new();
    // Quantile curves of position and load, real (solid) against simulated (dashed), one
    // colour per object: the figures of CALIBRATION.md.
    let quantiles: Vec<f64> = (0..=49).map(|i| 0.01 + 0.02 * i as f64).collect();
    let curve = |v: &mut Vec<f64>| -> Vec<(f64, f64)> {
        quantiles.iter().map(|&q| (q, pct(v, q))).collect()
    };
    let mut charts = [
        proprio_plot::LineChart::new(
            "Actuator 1 position: real (solid) vs simulated (dashed), recorded plans replayed",
            "quantile",
            "normalised position",
        ),
        proprio_plot::LineChart::new(
            "Actuator 1 |load|: real (solid) vs simulated (dashed), recorded plans replayed",
            "quantile",
            "|Present Current| (counts of 2.69 mA)",
        ),
    ];
    println!("| object | signal | real p1 / p50 / p99 | sim p1 / p50 / p99 | real first state (median) | sim first state (median) | sim drops |");
    println!("|---|---|---|---|---|---|---|");
    for o in openhand_objects() {
        let shape = object_shape(&o);
        let mut sim: [Vec<f64>; 4] = Default::default();
        let mut first: [Vec<f64>; 4] = Default::default();
        let mut drops = 0;
        let mut sim_yaw = Vec::new();
        let ps = &plans[&o.name];
        for (k, p) in ps.iter().enumerate() {
            let opts = EpisodeOptions {
                plan: p.clone(),
                session: Session::ideal(),
                noise: true,
            };
            let ep = run_episode(&cfg, &shape, &opts, 1000 + k as u64);
            if ep.end_reason == EndReason::Dropped {
                drops += 1;
            }
            sim_yaw.push(yaw_range(
                &(0..ep.len()).map(|t| ep.state(t)[8]).collect::<Vec<_>>(),
            ));
            for t in 0..ep.len() {
                let s = ep.state(t);
                let v = [
                    regs.rad_to_normalized(s[0]),
                    regs.rad_to_normalized(s[1]),
                    (s[2] / regs.torque_constant / regs.current_per_count).abs(),
                    (s[3] / regs.torque_constant / regs.current_per_count).abs(),
                ];
                for j in 0..4 {
                    sim[j].push(v[j]);
                    if t == 0 {
                        first[j].push(v[j]);
                    }
                }
            }
        }
        let mut ry: Vec<f64> = real_yaw[&o.name].values().map(|v| yaw_range(v)).collect();
        yaw_rows.push(format!(
            "| {} | {:.3} / {:.3} / {:.3} ({}) | {:.3} / {:.3} / {:.3} ({}) |",
            o.name,
            pct(&mut ry, 0.25),
            pct(&mut ry, 0.5),
            pct(&mut ry, 0.9),
            ry.len(),
            pct(&mut sim_yaw, 0.25),
            pct(&mut sim_yaw, 0.5),
            pct(&mut sim_yaw, 0.9),
            sim_yaw.len()
        ));
        let re = real.get_mut(&o.name).unwrap();
        let re_first = real_first.get_mut(&o.name).unwrap();
        let oi = yaw_rows.len() - 1;
        for (chart, j) in charts.iter_mut().zip([0, 2]) {
            let c = std::mem::replace(chart, proprio_plot::LineChart::new("", "", ""));
            *chart = c
                .series(
                    proprio_plot::Series::new(format!("{} real", o.name), curve(&mut re[j]))
                        .color(oi),
                )
                .series(
                    proprio_plot::Series::new(format!("{} sim", o.name), curve(&mut sim[j]))
                        .color(oi)
                        .dashed(),
                );
        }
        for (j, name) in [
            "pos_1 (norm.)",
            "pos_2 (norm.)",
            "|load_1| (counts)",
            "|load_2| (counts)",
        ]
        .iter()
        .enumerate()
        {
            let (a, b, cc) = (
                pct(&mut re[j], 0.01),
                pct(&mut re[j], 0.5),
                pct(&mut re[j], 0.99),
            );
            let (d, e, f) = (
                pct(&mut sim[j], 0.01),
                pct(&mut sim[j], 0.5),
                pct(&mut sim[j], 0.99),
            );
            let sf = pct(&mut first[j], 0.5);
            let rf = pct(&mut re_first[j], 0.5);
            println!("| {} | {name} | {a:.3} / {b:.3} / {cc:.3} | {d:.3} / {e:.3} / {f:.3} | {rf:.3} | {sf:.3} | {drops}/{} |", o.name, ps.len());
        }
    }
    println!();
    println!("| object | real yaw range per episode, p25 / p50 / p90 rad (episodes) | sim, replayed plans |");
    println!("|---|---|---|");
    for r in yaw_rows {
        println!("{r}");
    }
    // FIGURES=DIR writes calibration_position.png and calibration_load.png there.
    if let Ok(dir) = std::env::var("FIGURES") {
        let dir = std::path::Path::new(&dir);
        std::fs::create_dir_all(dir).unwrap();
        for (chart, name) in charts
            .iter()
            .zip(["calibration_position.png", "calibration_load.png"])
        {
            chart.clone().size(1100, 700).save(&dir.join(name)).unwrap();
            println!("wrote {}", dir.join(name).display());
        }
    }
}

/// Range (max − min) of an angle series over its first 101 states, unwrapped.
fn yaw_range(yaw: &[f64]) -> f64 {
    let (mut acc, mut lo, mut hi) = (0.0f64, 0.0f64, 0.0f64);
    for w in yaw.iter().take(101).collect::<Vec<_>>().windows(2) {
        if w[0].is_nan() || w[1].is_nan() {
            continue;
        }
        let d = (w[1] - w[0] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        acc += d;
        lo = lo.min(acc);
        hi = hi.max(acc);
    }
    hi - lo
}
