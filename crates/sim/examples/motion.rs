//! Diagnostic: how far objects move in hand over random 100-step plans (truth channels).
use proprio_sim::*;
fn main() {
    let cfg = SimConfig::default();
    let objects = select_objects(&std::env::args().nth(1).unwrap_or("paper".into())).unwrap();
    let opts = SimOptions {
        episodes: 4,
        steps: 100,
        seed: 7,
        sessions: 1,
        keep_drops: false,
        ..Default::default()
    };
    let (ds, sum) = simulate(&cfg, &objects, &opts, &|| {}).unwrap();
    println!("{sum:?}");
    for e in &ds.episodes {
        let n = e.len();
        let col = |c: usize| (0..n).map(|t| e.values[t * 15 + c]).collect::<Vec<f64>>();
        let range = |v: &[f64]| {
            v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
        };
        let (x, y, yaw, a1, a2, t1, t2) = (col(6), col(7), col(8), col(0), col(1), col(2), col(3));
        println!("{:16} n={n} obj range x {:.1} mm y {:.1} mm yaw {:.1} deg; angle range {:.2} {:.2} rad; torque range {:.3} {:.3}", e.id, range(&x)*1e3, range(&y)*1e3, range(&yaw).to_degrees(), range(&a1), range(&a2), range(&t1), range(&t2));
    }
}
