use proprio_sim::episode::grasped_hand;
use proprio_sim::hand::object_shape;
use proprio_sim::*;
use rand::SeedableRng;
fn main() {
    let over = std::env::args().nth(1).unwrap_or_default();
    let cfg = SimConfig::from_toml_overrides(&over.replace(';', "\n")).unwrap();
    let t0 = std::time::Instant::now();
    for o in openhand_objects() {
        let shape = object_shape(&o);
        let mut out = Vec::new();
        for seed in 1..=4 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (h, _f) = grasped_hand(&cfg, &shape, &mut rng);
            let Some(mut h) = h else {
                out.push("nograsp".to_string());
                continue;
            };
            let p0 = h.object_pose().unwrap();
            let mut tr = String::new();
            for _ in 0..10 {
                h.run((1.0 / cfg.sim.dt) as usize);
                let q = h.object_pose().unwrap();
                tr += &format!(
                    " ({:.1},{:.1} T{:.0},{:.0})",
                    (q[0] - p0[0]) * 1e3,
                    (q[1] - p0[1]) * 1e3,
                    h.tension[0],
                    h.tension[1]
                );
            }
            if std::env::var_os("TRACE").is_some() {
                println!("{} s{seed}:{tr}", o.name);
            }
            let p1 = h.object_pose().unwrap();
            out.push(format!("{:.2}", (p1[0] - p0[0]).hypot(p1[1] - p0[1]) * 1e3));
        }
        println!("{:9} drift mm {:?}", o.name, out);
    }
    println!("{:?}", t0.elapsed());
}
