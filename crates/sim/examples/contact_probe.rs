//! Where a grasped cylinder's turn comes from (crates/sim/CALIBRATION.md, "Where the simulated
//! object's turn comes from"): grasps cyl20 and cyl30, runs 25 steps of +1° on actuator 1 and
//! −1° on actuator 2 (plan a) and the mirrored plan (b), and sums over every physics step, for
//! each pad in contact, the tangential slip between object and pad and the pad's own motion at
//! the contact point; then compares the object's turn with the turn the pads' motion gives
//! without slip.
//!
//! ```sh
//! cargo run --release -p proprio-sim --example contact_probe [OVERRIDES.toml]
//! ```
use proprio_sim::episode::grasped_hand;
use proprio_sim::hand::object_shape;
use proprio_sim::{select_objects, SimConfig};
use rand::SeedableRng;

fn main() {
    let cfg = match std::env::args().nth(1) {
        Some(f) => SimConfig::from_toml_overrides(&std::fs::read_to_string(f).unwrap()).unwrap(),
        None => SimConfig::default(),
    };
    for (name, radius) in [("cyl20", 0.010), ("cyl30", 0.015)] {
        let spec = select_objects(name).unwrap().remove(0);
        let shape = object_shape(&spec);
        for (plan, sgn) in [("a", 1.0), ("b", -1.0)] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
            let (hand, _) = grasped_hand(&cfg, &shape, &mut rng);
            let mut hand = hand.unwrap();
            let o = hand.object.clone().unwrap();
            let p0 = hand.object_pose().unwrap();
            let sub = cfg.substeps();
            let dt = cfg.sim.dt;
            // tangential slip (m) summed per finger collider, its absolute value, and contact-steps
            let mut slip = std::collections::BTreeMap::<String, (f64, f64, usize)>::new();
            let mut padt = [0f64; 2];
            let mut padn = [0f64; 2];
            let mut tip = [[0f64; 2]; 2];
            let tip0 = [hand.finger_state(0).tip, hand.finger_state(1).tip];
            let d = 1f64.to_radians();
            for _t in 0..25 {
                hand.actuators[0].goal += sgn * d;
                hand.actuators[1].goal -= sgn * d;
                for _ in 0..sub {
                    hand.step();
                    let ob = &hand.world.bodies[o.body];
                    for (fi, f) in hand.fingers.iter().enumerate() {
                        for (ci, &c) in f.colliders.iter().enumerate() {
                            let Some(pair) = hand.world.narrow_phase.contact_pair(o.collider, c)
                            else {
                                continue;
                            };
                            let other = hand.world.colliders[c].parent().unwrap();
                            let ab = &hand.world.bodies[other];
                            for m in pair.manifolds() {
                                for tc in &m.points {
                                    if tc.dist > 0.0 {
                                        continue;
                                    }
                                    let c1 = &hand.world.colliders[pair.collider1];
                                    let p = c1.position() * tc.local_p1;
                                    let n = m.data.normal;
                                    let t = rapier2d::math::Vector::new(-n.y, n.x);
                                    let vo = ob.velocity_at_point(p);
                                    let va = ab.velocity_at_point(p);
                                    let rel = vo - va;
                                    let e = slip
                                        .entry(format!("f{}c{}", fi + 1, ci))
                                        .or_insert((0.0, 0.0, 0));
                                    e.0 += (rel.dot(t) as f64) * dt;
                                    e.1 += (rel.dot(t) as f64).abs() * dt;
                                    e.2 += 1;
                                    // the pad's own velocity at the contact: downward (world −y) and along x
                                    padt[fi] += -(va.y as f64) * dt / m.points.len() as f64;
                                    padn[fi] += (va.x as f64) * dt / m.points.len() as f64;
                                }
                            }
                        }
                    }
                }
            }
            let p1 = hand.object_pose().unwrap();
            for i in 0..2 {
                let t = hand.finger_state(i).tip;
                tip[i] = [t[0] - tip0[i][0], t[1] - tip0[i][1]];
            }
            println!(
                "{name} plan {plan}: dx {:.4} dy {:.4} dyaw {:.3} (m, rad)",
                p1[0] - p0[0],
                p1[1] - p0[1],
                p1[2] - p0[2]
            );
            let fs = [hand.finger_state(0), hand.finger_state(1)];
            println!(
                "   joints at the end (proximal, distal): finger 1 {:?}, finger 2 {:?}",
                fs[0].q, fs[1].q
            );
            println!("   pads at the contact moved down {:.4} {:.4} m and along x {:.4} {:.4} m; tips moved {:?}; turn without slip (down 1 - down 2)/2r {:.3} rad", padt[0], padt[1], padn[0], padn[1], tip, (padt[0]-padt[1]) / (2.0 * radius));
            for (k, (s, a, n)) in &slip {
                println!(
                    "   {k}: net tangential slip {:.5} m, |slip| {:.5} m, {n} contact-steps",
                    s, a
                );
            }
        }
    }
}
