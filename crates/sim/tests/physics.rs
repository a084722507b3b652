//! Physics checks of the simulator against analytic results.

use proprio_sim::episode::{grasped_hand, run_on_hand, EndReason, EpisodeOptions, Session};
use proprio_sim::hand::{object_shape, Hand};
use proprio_sim::*;
use rand::SeedableRng;

/// The hand these identities are checked on (`config/unfitted.toml`): the analytic results
/// leave out the gearbox's and the routing's friction (each moves the equilibrium anywhere
/// within its band), and the checks are of the model's equations, so they pin its numbers
/// rather than follow the fitted defaults.
fn unfitted(extra: &str) -> SimConfig {
    SimConfig::unfitted(extra).unwrap()
}

/// Static equilibrium of a free finger (no gravity, no contact): with spool angle θ = g − r_s·T /
/// (τ_stall·Kp) (position loop lag), tendon stretch T/k = r_s·θ − r₁·Δq₁ − r₂·Δq₂, and each joint
/// off its stop balancing spring and tendon: k_j·(Δq_j + preload) = r_j·T. Solved for T, with a
/// joint whose Δq would be negative kept on its stop.
fn analytic(cfg: &SimConfig, g: f64) -> (f64, [f64; 2]) {
    let t = &cfg.tendon;
    let f = &cfg.finger;
    let a = Actuator::new(&cfg.actuator);
    let lag = t.spool_radius.powi(2) / (cfg.actuator.stall_torque * a.kp());
    let r = [t.pulley_radius_proximal, t.pulley_radius_distal];
    let k = [f.spring_stiffness_proximal, f.spring_stiffness_distal];
    let p = f.spring_preload;
    let mut moving = [true, true];
    loop {
        let mut den = 1.0 / t.stiffness + lag;
        let mut num = t.spool_radius * g - t.slack;
        for j in 0..2 {
            if moving[j] {
                den += r[j] * r[j] / k[j];
                num += r[j] * p;
            }
        }
        let tension = num / den;
        let dq = [0, 1].map(|j| {
            if moving[j] {
                r[j] * tension / k[j] - p
            } else {
                0.0
            }
        });
        if dq[0] >= 0.0 && dq[1] >= 0.0 {
            return (tension, dq);
        }
        for j in 0..2 {
            if dq[j] < 0.0 {
                moving[j] = false;
            }
        }
    }
}

#[test]
fn free_finger_settles_at_the_tendon_spring_equilibrium() {
    // no gravity, fingers far apart so that finger 1 touches nothing
    // (a softer distal spring so that at the second goal both joints leave their stops before the
    // finger reaches the palm; no joint friction, which the analytic equilibrium leaves out: with
    // it the finger stops anywhere within ±friction/stiffness of this point)
    // Both joint models: the multibody one carries the joint damping in rapier's implicit
    // damping, which must replace rapier's default (0.1 N·m·s/rad, with which this finger has
    // not settled after 12 s).
    for joints in ["impulse", "multibody"] {
        let cfg = unfitted(&format!(
        "[sim]\ngravity = 0.0\nfinger_joints = \"{joints}\"\n[hand]\nbase_separation = 0.4\npalm_width = 0.5\n[finger]\nspring_stiffness_distal = 0.04\njoint_friction = 0.0\n",
    ));
        for g in [0.4, 1.2] {
            let mut h = Hand::new(&cfg);
            h.actuators[0].goal = g;
            h.run(6000);
            let (tension, dq) = analytic(&cfg, g);
            let st = h.finger_state(0);
            let sim_dq = [
                st.q[0] - cfg.finger.rest_angle_proximal,
                st.q[1] - cfg.finger.rest_angle_distal,
            ];
            eprintln!(
                "{joints}, goal {g}: T sim {:.4} analytic {:.4}; dq sim {:?} analytic {:?}",
                h.tension[0], tension, sim_dq, dq
            );
            assert!(
                (h.tension[0] - tension).abs() < 0.02 * tension,
                "tension {} vs {tension}",
                h.tension[0]
            );
            for j in 0..2 {
                if dq[j] > 0.0 {
                    assert!(
                        (sim_dq[j] - dq[j]).abs() < 0.02 * dq[j],
                        "joint {j}: {} vs {}",
                        sim_dq[j],
                        dq[j]
                    );
                } else {
                    assert!(
                        sim_dq[j].abs() < 0.01,
                        "joint {j} should rest on its stop: {}",
                        sim_dq[j]
                    );
                }
            }
        }
    }
}

/// Both fingers closing (goals 1.5 rad) on a held, immovable 48 mm disc, after `steps` steps.
fn squeezing_a_held_disc(cfg: &SimConfig, steps: usize) -> Hand {
    let mut h = Hand::new(cfg);
    let block = openhand_objects()[0].scaled("block", 1.6);
    h.insert_object(object_shape(&block), [0.0, -0.09, 0.0]);
    h.actuators[0].goal = 1.5;
    h.actuators[1].goal = 1.5;
    h.run(steps);
    h
}

#[test]
fn blocked_finger_actuator_torque_is_spool_radius_times_tension() {
    let cfg = unfitted("");
    let h = squeezing_a_held_disc(&cfg, 4000);
    for i in 0..2 {
        let expect = cfg.tendon.spool_radius * h.tension[i];
        let tau = h.actuators[i].torque;
        eprintln!(
            "finger {i}: actuator torque {tau:.4} N·m, r_s·T {expect:.4} N·m (T {:.2} N)",
            h.tension[i]
        );
        assert!(h.object_touches(i));
        assert!(expect > 0.05, "the finger should be loaded: {expect}");
        assert!((tau - expect).abs() < 0.02 * expect, "{tau} vs {expect}");
    }
}

/// Routing friction (`tendon.routing_friction` = μφ): a finger squeezing the held disc, whose
/// actuator then winds back a little, unloads the actuator while the finger still presses (the
/// tendon sticks in its routing): the spool-side tension falls to about e^−μφ of the finger's
/// and the finger's stays. Without routing friction both fall together.
#[test]
fn routing_friction_unloads_the_actuator_while_the_finger_still_presses() {
    for mu in [0.0f64, 0.5] {
        let cfg = unfitted(&format!("[tendon]\nrouting_friction = {mu}\n"));
        let mut h = squeezing_a_held_disc(&cfg, 4000);
        let (tf0, ts0) = (h.tension[0], h.spool_tension[0]);
        // closing: the spool pulls through the routing, T_s = e^μφ·T_f
        assert!(
            (ts0 - mu.exp() * tf0).abs() < 0.02 * ts0,
            "μφ {mu}: closing {ts0} vs e^μφ·{tf0}"
        );
        // wind back by 40 % of the tendon's stretch seen from the spool
        let back = 0.4 * ts0 / (2.0 * cfg.tendon.stiffness) / cfg.tendon.spool_radius;
        h.actuators[0].goal = h.actuators[0].theta - back;
        h.run(2000);
        let (tf1, ts1) = (h.tension[0], h.spool_tension[0]);
        eprintln!("μφ {mu}: finger {tf0:.2} -> {tf1:.2} N, spool {ts0:.2} -> {ts1:.2} N");
        assert!(h.object_touches(0));
        if mu == 0.0 {
            assert_eq!(tf1, ts1);
            assert!(tf1 < 0.9 * tf0, "without friction the finger unloads too");
        } else {
            assert!(tf1 > 0.97 * tf0, "the finger still presses: {tf0} -> {tf1}");
            assert!(ts1 < 0.85 * ts0, "the actuator unloads: {ts0} -> {ts1}");
            assert!(ts1 >= (-mu).exp() * tf1 - 1e-6, "within the friction band");
        }
    }
}

/// Routing creep (`tendon.routing_creep_rate` = 1/τ): the same wind-back inside the friction
/// band, but the tendon creeps through the routing with time constant τ: right after the wind-back the
/// finger still presses, and some τ later both sides carry the same tension again and the
/// finger has unloaded with the actuator.
#[test]
fn routing_creep_lets_the_finger_follow_the_actuator_within_some_time_constants() {
    let tau = 5.0;
    let cfg = unfitted(&format!(
        "[tendon]\nrouting_friction = 0.5\nrouting_creep_rate = {}\n",
        1.0 / tau
    ));
    let mut h = squeezing_a_held_disc(&cfg, 4000);
    let (tf0, ts0) = (h.tension[0], h.spool_tension[0]);
    // closing, the spool side pulls harder, within the band; a wind-back by 30 % of its
    // stretch stays inside it (e^−0.5 = 0.61)
    assert!(
        ts0 > tf0 && ts0 <= 0.5f64.exp() * tf0 + 1e-9,
        "closed: {tf0} vs {ts0}"
    );
    let back = 0.3 * ts0 / (2.0 * cfg.tendon.stiffness) / cfg.tendon.spool_radius;
    h.actuators[0].goal = h.actuators[0].theta - back;
    let steps = |t: f64| (t / cfg.sim.dt).round() as usize;
    // the servo takes most of a second to wind back
    h.run(steps(0.2 * tau));
    let (tf1, ts1) = (h.tension[0], h.spool_tension[0]);
    h.run(steps(6.0 * tau));
    let (tf2, ts2) = (h.tension[0], h.spool_tension[0]);
    eprintln!("creep {tau} s: finger {tf0:.2} -> {tf1:.2} -> {tf2:.2} N, spool {ts0:.2} -> {ts1:.2} -> {ts2:.2} N");
    assert!(
        tf1 > 0.9 * tf0,
        "at first the finger still presses: {tf0} -> {tf1}"
    );
    assert!(ts1 < 0.85 * ts0, "and the actuator unloads: {ts0} -> {ts1}");
    assert!(
        (tf2 - ts2).abs() < 0.02 * tf2,
        "then both sides agree: {tf2} vs {ts2}"
    );
    assert!(
        tf2 < 0.9 * tf1,
        "and the finger has unloaded: {tf0} -> {tf1} -> {tf2}"
    );
    assert!(h.object_touches(0));
}

/// Every paper object (two start poses each) and every OpenHand object (four): once grasped,
/// under zero action the object moves < 1 mm in 10 s, both fingers still touch it, and it is at
/// rest (RMS speed over the last second < 1 mm/s: no jitter, which is what made grasps creep).
#[test]
fn grasped_object_at_zero_action_stays_put() {
    use rayon::prelude::*;
    let cfg = SimConfig::default();
    let mut jobs: Vec<(ObjectSpec, u64)> = Vec::new();
    for o in paper_objects() {
        jobs.push((o.clone(), 1));
        jobs.push((o, 2));
    }
    for o in openhand_objects() {
        for seed in 3..=6 {
            jobs.push((o.clone(), seed));
        }
    }
    let second = (1.0 / cfg.sim.dt).round() as usize;
    let drifts: Vec<(String, u64, f64, bool, f64)> = jobs
        .par_iter()
        .map(|(o, seed)| {
            let shape = object_shape(o);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(*seed);
            let (hand, _) = grasped_hand(&cfg, &shape, &mut rng);
            let mut hand = hand.unwrap_or_else(|| panic!("{} is grasped", o.name));
            let p0 = hand.object_pose().unwrap();
            hand.run(9 * second);
            let body = hand.object.as_ref().unwrap().body;
            let mut v2 = 0.0;
            for _ in 0..second {
                hand.step();
                v2 += (hand.world.bodies[body].linvel().length() as f64).powi(2);
            }
            let rms = (v2 / second as f64).sqrt();
            let p1 = hand.object_pose().unwrap();
            let drift = (p1[0] - p0[0]).hypot(p1[1] - p0[1]);
            let touch = hand.object_touches(0) && hand.object_touches(1);
            (o.name.clone(), *seed, drift, touch, rms)
        })
        .collect();
    for (name, seed, drift, touch, rms) in &drifts {
        eprintln!(
            "{name} (seed {seed}): drift over 10 s {:.4} mm, touching {touch}, RMS speed {:.4} mm/s",
            drift * 1e3,
            rms * 1e3
        );
    }
    for (name, seed, drift, touch, rms) in drifts {
        assert!(drift < 1e-3, "{name} (seed {seed}): drift {drift} m");
        assert!(touch, "{name} (seed {seed}): a finger lost the object");
        assert!(rms < 1e-3, "{name} (seed {seed}): RMS speed {rms} m/s");
    }
}

#[test]
fn opening_the_fingers_drops_the_object() {
    let cfg = SimConfig::default();
    let objects = [openhand_objects()[0].clone(), paper_objects()[0].clone()];
    for (k, object) in objects.iter().enumerate() {
        let shape = object_shape(object);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5 + k as u64);
        let (hand, _) = grasped_hand(&cfg, &shape, &mut rng);
        let mut hand = hand.unwrap_or_else(|| panic!("{} is grasped", object.name));
        let step = cfg.episode.action_step;
        let plan = ActionPlan {
            name: "open".into(),
            actions: vec![[-step, -step]; 80],
        };
        let opts = EpisodeOptions {
            plan,
            session: Session::ideal(),
            noise: false,
        };
        let (values, reason) = run_on_hand(&mut hand, &opts, 1);
        let n = values.len() / proprio_sim::episode::N_CHANNELS;
        eprintln!(
            "{}: dropped after {n} states; pose {:?} theta {:?}",
            object.name,
            hand.object_pose(),
            [hand.actuators[0].theta, hand.actuators[1].theta]
        );
        assert_eq!(reason, EndReason::Dropped, "{}", object.name);
        assert_eq!(reason.as_str(), "drop");
        assert!(n < 81, "{}", object.name);
        // The drop state carries no action.
        let last = &values[values.len() - proprio_sim::episode::N_CHANNELS..];
        assert_eq!((last[4], last[5]), (0.0, 0.0));
    }
}

#[test]
fn same_seed_gives_the_identical_dataset() {
    let cfg = SimConfig::default();
    let objects = select_objects("cyl30,sqr").unwrap();
    let opts = SimOptions {
        episodes: 2,
        steps: 15,
        seed: 42,
        sessions: 2,
        ..Default::default()
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (a, sa) = one
        .install(|| simulate(&cfg, &objects, &opts, &|| {}))
        .unwrap();
    let (b, sb) = simulate(&cfg, &objects, &opts, &|| {}).unwrap();
    assert_eq!(a, b);
    assert_eq!(sa, sb);
    assert_eq!(a.len(), 4);
    assert_eq!(a.channels.len(), 15);
    let e = &a.episodes[0];
    assert!(
        e.get("session").is_some() && e.get("end_reason").is_some() && e.get("category").is_some()
    );
    // Truth channels are stored with their role, and the dataset survives Parquet.
    assert_eq!(a.channels[6].role, proprio_data::Role::Truth);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("sim.parquet");
    proprio_data::io::write_parquet(&a, &p).unwrap();
    assert_eq!(
        proprio_data::io::read_parquet(&p, &Default::default()).unwrap(),
        a
    );
    let other = SimOptions { seed: 43, ..opts };
    let (c, _) = simulate(&cfg, &objects, &other, &|| {}).unwrap();
    assert_ne!(a, c);
}

/// Multibody finger joints keep the links connected under load: with both fingers squeezing a
/// held disc, each distal link's joint sits where the proximal link's end is (within 10 µm),
/// where rapier's impulse joints open by tenths of a millimetre at one substep of 2 ms.
#[test]
fn multibody_finger_links_stay_connected_under_load() {
    let gap = |joints: &str| -> f64 {
        let cfg = SimConfig::from_toml_overrides(&format!(
            "[sim]\nfinger_joints = \"{joints}\"\nsolver_iterations = 1\n"
        ))
        .unwrap();
        let h = squeezing_a_held_disc(&cfg, 2000);
        let mut worst = 0.0f64;
        for f in &h.fingers {
            let p = &h.world.bodies[f.proximal];
            let d = &h.world.bodies[f.distal];
            let a = p.rotation().angle() as f64;
            let l = cfg.finger.proximal_length;
            let end = [
                p.translation().x as f64 + l * a.sin(),
                p.translation().y as f64 - l * a.cos(),
            ];
            let o = d.translation();
            worst = worst.max((o.x as f64 - end[0]).hypot(o.y as f64 - end[1]));
        }
        assert!(
            h.tension[0] > 50.0,
            "the finger should be loaded: {} N",
            h.tension[0]
        );
        worst
    };
    let (multibody, impulse) = (gap("multibody"), gap("impulse"));
    eprintln!(
        "distal joint gap under load: multibody {:.6} mm, impulse {:.4} mm",
        multibody * 1e3,
        impulse * 1e3
    );
    assert!(multibody < 1e-5, "multibody joint gap {multibody} m");
    assert!(
        impulse > multibody,
        "impulse {impulse} vs multibody {multibody}"
    );
}

#[test]
fn tension_dependent_joint_friction_holds_a_loaded_finger() {
    // A free finger (no gravity, nothing to touch) winds its tendon to the same goal twice.
    // Without the load-dependent part its distal joint leaves its stop; with a friction per newton
    // of tension above the distal pulley's radius (0.006 m here), the tendon's torque r·T there
    // never exceeds the friction c·T it causes, and the joint stays on its stop. (The proximal
    // joint is not asserted: with rapier's one internal PGS iteration its friction row is solved
    // before the distal's, which undoes it; CALIBRATION.md, "Joint friction under one PGS
    // iteration".) Every step sets each joint's friction to joint_friction + c·T of its finger.
    let run = |per_tension: f64| {
        let cfg = unfitted(&format!(
            "[sim]\ngravity = 0.0\n[hand]\nbase_separation = 0.4\npalm_width = 0.5\n[finger]\nspring_stiffness_distal = 0.04\njoint_friction = 0.00001\njoint_friction_per_tension = {per_tension}\n"
        ));
        let mut h = Hand::new(&cfg);
        h.actuators[0].goal = 1.2;
        h.run(3000);
        let distal = h.finger_state(0).q[1] - cfg.finger.rest_angle_distal;
        let link = *h
            .world
            .multibody_joints
            .rigid_body_link(h.fingers[0].distal)
            .unwrap();
        let mb = h
            .world
            .multibody_joints
            .get_multibody(link.multibody)
            .unwrap();
        let friction = mb.frictions()[mb.link(link.id).unwrap().assembly_id()] as f64;
        (distal, friction, h.tension[0])
    };
    let (free, free_friction, _) = run(0.0);
    let (held, held_friction, tension) = run(0.012);
    eprintln!("distal flexion: free {free:.3}, held {held:.4} at {tension:.2} N, friction {held_friction:.5}");
    assert!(free > 0.1, "the free finger's distal joint flexes: {free}");
    assert!(held.abs() < 0.01, "held on its stop: {held}");
    assert!((free_friction - 0.00001).abs() < 1e-9, "{free_friction}");
    // the friction of the last step follows the tension of the step before it (f32 in rapier)
    assert!(tension > 1.0, "the tendon pulls: {tension} N");
    assert!(
        (held_friction - (0.00001 + 0.012 * tension)).abs() < 1e-3 * held_friction,
        "{held_friction} vs {}",
        0.00001 + 0.012 * tension
    );
}
