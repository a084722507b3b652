//! Diagnostic: contact state of a grasp (penetration, normal impulse) over a zero-action hold.
use proprio_sim::episode::grasped_hand;
use proprio_sim::hand::{object_shape, Hand};
use rand::SeedableRng;

mod common;

fn report(h: &Hand) {
    let o = h.object.as_ref().unwrap();
    for i in 0..2 {
        for (k, &c) in h.fingers[i].colliders.iter().enumerate() {
            if let Some(p) = h.world.narrow_phase.contact_pair(o.collider, c) {
                for m in p.manifolds() {
                    let pts: Vec<String> = m
                        .points
                        .iter()
                        .map(|pt| format!("d{:.3}mm i{:.4}", pt.dist * 1e3, pt.data.impulse))
                        .collect();
                    let sc: Vec<String> = m
                        .data
                        .solver_contacts
                        .iter()
                        .map(|s| format!("sd{:.3}", s.dist * 1e3))
                        .collect();
                    println!(
                        "  f{i} c{k} n=({:.2},{:.2}) {:?} {:?}",
                        m.data.normal.x, m.data.normal.y, pts, sc
                    );
                }
            }
        }
    }
    let b = &h.world.bodies[o.body];
    println!(
        "  v=({:.4},{:.4}) w={:.4} pose={:?} T={:?} mass={:.4}",
        b.linvel().x,
        b.linvel().y,
        b.angvel(),
        h.object_pose().unwrap(),
        h.tension,
        b.mass()
    );
}

fn main() {
    let common::ExampleArgs {
        objects: o,
        n: seed,
        cfg,
    } = common::example_args("sqr", 4);
    let shape = object_shape(&o[0]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (h, _) = grasped_hand(&cfg, &shape, &mut rng);
    let mut h = h.unwrap();
    println!("after grasp");
    report(&h);
    let fine: Option<(usize, usize)> = std::env::var("FINE").ok().map(|v| {
        let mut it = v.split(',');
        (
            it.next().unwrap().parse().unwrap(),
            it.next().unwrap().parse().unwrap(),
        )
    });
    if let Some((a, b)) = fine {
        h.run(a);
        let mut last = h.object_pose().unwrap();
        for k in 0..(b - a) / 5 {
            h.run(5);
            let p = h.object_pose().unwrap();
            if (p[1] - last[1]).abs() > 2e-6 || (p[0] - last[0]).abs() > 2e-6 {
                println!("t={} dy {:.4}mm", a + 5 * (k + 1), (p[1] - last[1]) * 1e3);
                report(&h);
            }
            last = p;
        }
        return;
    }
    for s in 0..5 {
        h.run(1000);
        println!("t={}", s + 1);
        report(&h);
    }
}
