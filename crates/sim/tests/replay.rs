//! Replay, fidelity and calibration against the real OpenHand recordings
//! (`shared/data/openhand/`, read only).

use std::path::Path;

use proprio_data::io::{read_dataset, write_parquet, CsvColumns, ReadOptions};
use proprio_data::{Channel, Dataset, Episode, Role};
use proprio_sim::calibrate::{
    calibrate, select_episodes, Calibration, CalibrationOptions, PARAMETERS,
};
use proprio_sim::fidelity::{fidelity, gain, nrmse};
use proprio_sim::replay::{replay, ReplayColumns, ReplayOptions};
use proprio_sim::{openhand_objects, paper_objects, SimConfig};

const FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/openhand/train.csv.gz"
);

fn columns(cols: &ReplayColumns) -> CsvColumns {
    CsvColumns {
        episode: Some("episode".into()),
        label: Some("object".into()),
        angles: cols.angles.to_vec(),
        torques: cols.torques.to_vec(),
        actions: cols.actions.clone(),
        truth: cols.truth(),
        groups: vec!["plan".into()],
        ..Default::default()
    }
}

/// One episode of each object of plan 7 (the recording is read once per test binary).
fn recording() -> &'static Dataset {
    static DS: std::sync::OnceLock<Dataset> = std::sync::OnceLock::new();
    DS.get_or_init(|| {
        let cols = ReplayColumns::openhand();
        let opts = ReadOptions {
            format: None,
            columns: columns(&cols),
        };
        let all = read_dataset(Path::new(FILE), &opts).expect("the shared recordings load");
        select_episodes(&all, "plan", &["7".into()], Some(1)).unwrap()
    })
}

#[test]
fn replay_round_trip_keeps_ids_labels_units_and_channels() {
    let real = recording();
    assert_eq!(real.len(), 6);
    let cols = ReplayColumns::openhand();
    let opts = ReplayOptions {
        steps: 30,
        seed: 3,
        noise: true,
    };
    let run = || {
        replay(
            &SimConfig::default(),
            real,
            &cols,
            &openhand_objects(),
            &opts,
            &|| {},
        )
        .unwrap()
    };
    let (sim, summary) = run();
    assert_eq!(summary.episodes + summary.no_grasp.len(), real.len());
    assert!(summary.episodes >= 5, "{summary:?}");
    // same channel names, roles and order as the recording's columns
    let names: Vec<&str> = sim.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "actuator_pos_1",
            "actuator_pos_2",
            "actuator_load_1",
            "actuator_load_2",
            "action_1",
            "action_2",
            "target_pos_1",
            "target_pos_2",
            "time_s",
            "object_x_m",
            "object_y_m",
            "object_yaw_rad",
            "tip_force_1",
            "tip_force_2"
        ]
    );
    assert_eq!(sim.channels[0].role, Role::Angle);
    assert_eq!(sim.channels[2].role, Role::Torque);
    assert_eq!(sim.channels[4].role, Role::Action);
    assert!(sim.channels[6..].iter().all(|c| c.role == Role::Truth));
    assert_eq!(sim.classes, real.classes);
    for e in &sim.episodes {
        let r = real.episodes.iter().find(|x| x.id == e.id).unwrap();
        assert_eq!(e.label, r.label);
        assert_eq!(e.get("plan"), Some("7"));
        assert!(e.len() <= 31 && e.len() <= r.len());
        let ri = |n: &str| real.channel_index(n).unwrap();
        let si = |n: &str| sim.channel_index(n).unwrap();
        // units: the first position is the recorded one (same zero), loads are counts with the
        // recording's sign, targets and time stamps are the recorded ones
        for k in 1..=2 {
            let p = format!("actuator_pos_{k}");
            assert!((e.state(0)[si(&p)] - r.state(0)[ri(&p)]).abs() < 0.002);
            let l = format!("actuator_load_{k}");
            let (sl, rl) = (e.state(0)[si(&l)], r.state(0)[ri(&l)]);
            assert!(
                sl.signum() == rl.signum() && sl.abs() < 400.0,
                "{l}: {sl} vs {rl}"
            );
            assert_eq!(sl, sl.round(), "loads are whole counts");
        }
        for t in 0..e.len() {
            for n in ["target_pos_1", "time_s"] {
                assert_eq!(e.state(t)[si(n)], r.state(t)[ri(n)]);
            }
        }
        // the pose is in the recorder's frame (y about 0.12-0.14 m from the base marker, where
        // the palm frame's is negative)
        let y = e.state(0)[si("object_y_m")];
        assert!((0.02..0.25).contains(&y), "{}: y {y}", e.id);
        assert_eq!(e.get("source"), Some("proprio-sim replay"));
    }
    // the Parquet file reads back as it was written
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("replay.parquet");
    write_parquet(&sim, &path).unwrap();
    assert_eq!(read_dataset(&path, &ReadOptions::default()).unwrap(), sim);
    // and the same seed gives the same replay
    assert_eq!(run().0, sim);
}

#[test]
fn replay_errors_name_the_missing_column_and_the_unknown_object() {
    let real = recording();
    let mut cols = ReplayColumns::openhand();
    cols.targets[1] = "goal_2".into();
    let e = replay(
        &SimConfig::default(),
        real,
        &cols,
        &openhand_objects(),
        &ReplayOptions::default(),
        &|| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`goal_2`") && e.contains("target"), "{e}");
    let e = replay(
        &SimConfig::default(),
        real,
        &ReplayColumns::openhand(),
        &paper_objects(),
        &ReplayOptions::default(),
        &|| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("does not know") && e.contains("square") && e.contains("duck"),
        "{e}"
    );
}

/// A two-episode recording and its "replay", with values chosen so that the NRMSE can be
/// computed by hand.
fn tiny_pair() -> (Dataset, Dataset, ReplayColumns) {
    let cols = ReplayColumns {
        tips: None,
        actions: vec![],
        ..ReplayColumns::openhand()
    };
    let channels = cols.channels();
    let n = channels.len();
    // channels: pos1 pos2 load1 load2 tgt1 tgt2 time x y yaw
    let state = |pos: f64, load: f64, tgt: f64, t: f64, x: f64, yaw: f64| {
        vec![pos, pos, load, load, tgt, tgt, t, x, 0.1, yaw]
    };
    let mk = |id: &str, rows: Vec<Vec<f64>>| {
        Episode::new(id, "cyl30", n, rows.concat()).with_meta("plan", "7")
    };
    // real load 0, 10, 20, 30 (zero-referenced: 0, 10, 20, 30; RMS² = 350)
    // sim  load 5, 15, 35, 35 (zero-referenced: 0, 10, 30, 30; error² mean = 25)
    let real = Dataset::new(
        channels.clone(),
        vec![mk(
            "a",
            (0..4)
                .map(|t| {
                    let t = t as f64;
                    state(
                        0.2,
                        10.0 * t,
                        0.2 + 0.01 * t,
                        0.1 * t,
                        0.001 * t,
                        3.1 + 0.02 * t,
                    )
                })
                .collect(),
        )],
    )
    .unwrap();
    let sim_load = [5.0, 15.0, 35.0, 35.0];
    let sim = Dataset::new(
        channels,
        vec![mk(
            "a",
            (0..4)
                .map(|t| {
                    let tf = t as f64;
                    // yaw wraps through ±π: unwrapped it moves +0.02 per step, as the real one
                    let yaw = (3.1 + 0.02 * tf + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    state(0.2, sim_load[t], 0.2 + 0.01 * tf, 0.1 * tf, 0.0, yaw)
                })
                .collect(),
        )],
    )
    .unwrap();
    (real, sim, cols)
}

#[test]
fn fidelity_of_a_tiny_pair_matches_numbers_computed_by_hand() {
    let (real, sim, cols) = tiny_pair();
    // three steps: the four states are the whole window, so neither side ended early
    let r = fidelity(&real, &sim, &cols, 3).unwrap();
    assert_eq!(r.pairs.len(), 1);
    let p = &r.pairs[0];
    assert_eq!(p.states, 4);
    let v = |c: usize| p.nrmse[c].unwrap();
    // load: sqrt(25 / 350)
    assert!((v(2) - (25.0f64 / 350.0).sqrt()).abs() < 1e-12, "{}", v(2));
    // lag = target − position: identical series → 0
    assert!(v(0).abs() < 1e-12);
    // x: the simulated object stands still → no better than predicting no motion: 1
    assert!((v(4) - 1.0).abs() < 1e-12);
    // y never moves in the recording → undefined
    assert_eq!(p.nrmse[5], None);
    // yaw wraps through ±π in the replay but is the same motion
    assert!(v(6) < 1e-9, "{}", v(6));
    assert!((p.start_offset - 0.0).abs() < 1e-12);
    // ranges of the zero-referenced signals, real and simulated: load 0..30 on both sides,
    // x 0..3 mm in the recording and still in the replay
    assert_eq!(p.ranges[2], [30.0, 30.0]);
    assert!((p.ranges[4][0] - 0.003).abs() < 1e-12 && p.ranges[4][1] == 0.0);
    assert!(!p.real_dropped && !p.sim_dropped);
    assert_eq!(r.overall.pairs, 1);
    assert_eq!(r.per_object["cyl30"].nrmse[2].unwrap().median, v(2));
    assert_eq!(nrmse(&[0.0, 1.0, 2.0], &[0.0, 1.0, 2.0]), Some(0.0));
    assert_eq!(nrmse(&[0.0, 0.0, 0.0], &[0.0, 1.0, 2.0]), None);
    // gains, Σ real·sim / Σ real²: load (0·0 + 10·10 + 20·30 + 30·30) / (100 + 400 + 900) = 8/7;
    // x still in the replay: 0; yaw the same motion: 1; y never moves: undefined
    let g = |c: usize| p.gain[c].unwrap();
    assert!((g(2) - 8.0 / 7.0).abs() < 1e-12, "{}", g(2));
    assert_eq!(g(4), 0.0);
    assert!((g(6) - 1.0).abs() < 1e-9, "{}", g(6));
    assert_eq!(p.gain[5], None);
    assert_eq!(r.overall.gain[2].unwrap().median, g(2));
    assert_eq!(gain(&[0.0, 1.0, 2.0], &[0.0, 2.0, 4.0]), Some(2.0));
    assert_eq!(gain(&[0.0, 0.0, 0.0], &[0.0, 1.0, 2.0]), None);
    assert!(
        r.gain_markdown().contains("| cyl30 | 1.00 [1.00–1.00] |"),
        "{}",
        r.gain_markdown()
    );
    // a replay of another recording pairs with nothing
    let mut other = sim.clone();
    other.episodes[0].id = "b".into();
    assert!(fidelity(&real, &other, &cols, 3).is_err());
}

/// A calibration small enough for a test: 25 steps without sensor noise, a wide first step.
/// A calibration of the six OpenHand objects' replays with no progress callback.
fn quietly(
    base: &SimConfig,
    fit: &Dataset,
    opts: &CalibrationOptions,
) -> Result<Calibration, proprio_sim::SimError> {
    calibrate(
        base,
        fit,
        &ReplayColumns::openhand(),
        &openhand_objects(),
        opts,
        &mut |_, _| {},
    )
}

fn tiny_calibration(generations: usize, population: usize) -> CalibrationOptions {
    CalibrationOptions {
        generations,
        population: Some(population),
        sigma: 0.3,
        replay: ReplayOptions {
            steps: 25,
            seed: 0,
            noise: false,
        },
        ..Default::default()
    }
}

#[test]
fn a_held_parameter_stays_at_the_start_and_an_unknown_one_is_refused() {
    let real = recording();
    let fit = real.subset(&[0, 3]);
    let base = SimConfig::from_toml_overrides(
        // the routing dragging, so that the searched parameters have somewhere better to go; on
        // one Coulomb friction (on the default's breakaway friction this soft hand starts at
        // 2.84 and a tiny budget finds no better point)
        "[tendon]\nstiffness = 3500.0\nrouting_friction = 1.4\n[finger]\njoint_friction_per_tension = 0.003\n[actuator]\ngear_static_ratio = 1.0\n",
    )
    .unwrap();
    let mut opts = CalibrationOptions {
        hold: vec![
            "tendon.stiffness".into(),
            "finger.joint_friction_per_tension".into(),
        ],
        seed: 1,
        ..tiny_calibration(3, 6)
    };
    assert_eq!(opts.searched().unwrap().len(), PARAMETERS.len() - 2);
    let cal = quietly(&base, &fit, &opts).unwrap();
    let fitted = cal.config(&base).unwrap();
    assert_eq!(fitted.tendon.stiffness, 3500.0);
    assert_eq!(fitted.finger.joint_friction_per_tension, 0.003);
    // the held ones were not searched, the others were, and the best of them moved
    assert_eq!(cal.parameters.len(), PARAMETERS.len() - 2);
    assert!(cal
        .parameters
        .iter()
        .all(|p| !opts.hold.iter().any(|k| k == p.key)));
    assert!(
        cal.loss_fitted < cal.loss_initial,
        "{} -> {}",
        cal.loss_initial,
        cal.loss_fitted
    );
    assert_ne!(cal.fitted, cal.initial);
    opts.hold = vec!["tendon.length".into()];
    let e = quietly(&base, &fit, &opts).unwrap_err().to_string();
    assert!(
        e.contains("cannot hold `tendon.length`") && e.contains("tendon.stiffness"),
        "{e}"
    );
}

#[test]
fn calibration_on_a_tiny_budget_lowers_the_error_and_resumes_from_its_cache() {
    let real = recording();
    let fit = real.subset(&[0, 3]);
    let cols = ReplayColumns::openhand();
    // start from a hand whose tendons are far too soft and drag through their routing, on fit
    // 24's gearbox (on the default's, which loses nothing backdriven, this soft hand's loss
    // starts at 2.996, next to the cap, and a tiny budget finds no better point)
    let base = SimConfig::from_toml_overrides(
        "[tendon]\nstiffness = 3500.0\nrouting_friction = 1.4\n[actuator]\ngear_backdrive_ratio = 1.0\n",
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let opts = CalibrationOptions {
        seed: 1,
        cache: Some(dir.path().join("evals.jsonl")),
        ..tiny_calibration(3, 6)
    };
    let mut generations = 0;
    let cal = calibrate(
        &base,
        &fit,
        &cols,
        &openhand_objects(),
        &opts,
        &mut |_, _| generations += 1,
    )
    .unwrap();
    assert_eq!(generations, cal.generations);
    assert!(
        cal.loss_fitted < cal.loss_initial,
        "{} -> {}",
        cal.loss_initial,
        cal.loss_fitted
    );
    assert_eq!(cal.cached, 0);
    // run again: every point comes from the cache and the result is the same
    let again = quietly(&base, &fit, &opts).unwrap();
    assert_eq!(again.cached, again.evaluations);
    assert_eq!(again.fitted, cal.fitted);
    assert_eq!(again.loss_fitted, cal.loss_fitted);
    // the same cache for other fit episodes is refused instead of handing back their losses
    let other = real.subset(&[1, 4]);
    let e = quietly(&base, &other, &opts).unwrap_err().to_string();
    assert!(e.contains("other settings"), "{e}");
}

#[test]
fn replay_channels_are_the_recordings_columns() {
    let c = ReplayColumns::openhand().channels();
    assert_eq!(c[0], Channel::new("actuator_pos_1", Role::Angle));
    assert_eq!(c.len(), 14);
}

#[test]
fn the_servo_gain_is_identified_from_the_lag_per_load() {
    use proprio_sim::calibrate::{servo_lag_per_torque, servo_p_gain};
    use proprio_sim::{Actuator, Registers};
    let cols = ReplayColumns {
        tips: None,
        actions: vec![],
        ..ReplayColumns::openhand()
    };
    let cfg = SimConfig::default();
    let regs = Registers::from_config(&cfg.actuator);
    // lag (rad) = 0.03 rad/N·m × load (N·m) exactly, loads of 10-109 counts
    let per = 0.03;
    let n = cols.channels().len();
    let mut values = Vec::new();
    let mut target = 0.2;
    for t in 0..40 {
        let counts = 10.0 + ((t * 37) % 100) as f64;
        let tau = counts * regs.current_per_count * regs.torque_constant;
        let pos = target - regs.rad_to_normalized(per * tau);
        values.extend([
            pos,
            pos,
            -counts,
            counts,
            0.0,
            0.0,
            0.1 * t as f64,
            0.0,
            0.1,
            0.0,
        ]);
        // this state's target is in force at the next state
        values[t * n + 4] = target;
        values[t * n + 5] = target;
        let next = target + 0.001;
        // the position of state t was computed from the target in force: that of t − 1
        target = next;
    }
    // rebuild positions from the previous state's target
    for t in 1..40 {
        let counts = values[t * n + 3];
        let tau = counts * regs.current_per_count * regs.torque_constant;
        let prev = values[(t - 1) * n + 4];
        let pos = prev - regs.rad_to_normalized(per * tau);
        values[t * n] = pos;
        values[t * n + 1] = pos;
    }
    let ds = Dataset::new(cols.channels(), vec![Episode::new("e", "cyl30", n, values)]).unwrap();
    let lag = servo_lag_per_torque(&ds, &cols, &cfg, 100).unwrap();
    assert!((lag - per).abs() < 1e-9, "{lag}");
    let mut fitted = cfg.clone();
    fitted.actuator.position_p_gain = servo_p_gain(&cfg, lag);
    let a = Actuator::new(&fitted.actuator);
    let sim = 1.0 / (fitted.actuator.stall_torque * a.kp());
    assert!((sim - per).abs() < 1e-9, "{sim}");
    // `measure` sets the same gain, with the sensor noise of the recording
    let (measured_cfg, m) = proprio_sim::calibrate::measure(&cfg, &ds, &cols, 100).unwrap();
    assert!((m.lag_per_torque - per).abs() < 1e-9, "{m:?}");
    assert_eq!(m.position_p_gain, fitted.actuator.position_p_gain);
    assert_eq!(
        measured_cfg.actuator.position_p_gain,
        fitted.actuator.position_p_gain
    );
    assert_eq!(
        (
            measured_cfg.sensor.current_noise_counts,
            measured_cfg.sensor.position_noise_counts
        ),
        (m.noise.current_counts, m.noise.position_counts)
    );
}

#[test]
fn the_travel_of_a_position_unit_is_read_from_the_positions_quantum() {
    use proprio_sim::calibrate::normalized_travel_from_quantum;
    let cols = ReplayColumns {
        tips: None,
        actions: vec![],
        ..ReplayColumns::openhand()
    };
    let n = cols.channels().len();
    // positions that walk by 0-3 counts per step, a count being 1/(4096 · travel) of a unit,
    // written with six digits as the recordings' CSV has them
    let walk = |travel: f64, quantised: bool| {
        let mut values = Vec::new();
        let mut c = [1000i64, 1100];
        for t in 0..200 {
            let mut row = vec![0.0; n];
            for (i, ci) in c.iter_mut().enumerate() {
                *ci += ((t * 7 + i * 3) % 4) as i64;
                let x = *ci as f64 / (4096.0 * travel);
                let x = if quantised {
                    (x * 1e6).round() / 1e6
                } else {
                    x + 1e-4 * ((t * 13 + i) % 11) as f64
                };
                row[cols
                    .channels()
                    .iter()
                    .position(|ch| ch.name == cols.angles[i])
                    .unwrap()] = x;
            }
            values.extend(row);
        }
        Dataset::new(cols.channels(), vec![Episode::new("e", "cyl30", n, values)]).unwrap()
    };
    for travel in [0.7, 0.75, 0.9] {
        let got = normalized_travel_from_quantum(&walk(travel, true), &cols, 4096, 200).unwrap();
        assert_eq!(got, Some(travel), "travel {travel}");
    }
    assert_eq!(
        normalized_travel_from_quantum(&walk(0.75, false), &cols, 4096, 200).unwrap(),
        None
    );
    // the shared recordings were made with 3,072 counts per unit: 0.75 turn (not the 0.7 of
    // the OpenHand node's Model O class, the default's; fit 14 has the measured one)
    let real = recording();
    let got = normalized_travel_from_quantum(real, &ReplayColumns::openhand(), 4096, 100).unwrap();
    assert_eq!(got, Some(0.75));
    // the default carries the measured travel since fit 15 (fit 10 had the Model O's 0.7)
    assert_eq!(SimConfig::default().actuator.normalized_travel, 0.75);
    let fit10 =
        SimConfig::from_toml_overrides(include_str!("../config/fitted-openhand-fit10.toml"))
            .unwrap();
    assert_eq!(fit10.actuator.normalized_travel, 0.7);
}

#[test]
fn the_pose_weight_scales_the_pose_channels_in_the_loss() {
    use proprio_sim::calibrate::{
        gain_error, loss, loss_weighted, systematic_error, GAIN_WEIGHT, NRMSE_CAP, POSE_CHANNELS,
        SYSTEMATIC_WEIGHT,
    };
    let (real, sim, cols) = tiny_pair();
    let r = fidelity(&real, &sim, &cols, 100).unwrap();
    assert_eq!(
        loss(&r),
        loss_weighted(&r, 1.0)
            + SYSTEMATIC_WEIGHT * systematic_error(&r)
            + GAIN_WEIGHT * gain_error(&r)
    );
    // per pair, the loss's mean NRMSE becomes the weighted mean; the other terms stay
    let means = |w: f64| {
        r.pairs
            .iter()
            .map(|p| {
                let (mut s, mut n) = (0.0, 0.0);
                for (c, x) in r.channels.iter().zip(&p.nrmse) {
                    let wc = if POSE_CHANNELS.contains(&c.as_str()) {
                        w
                    } else {
                        1.0
                    };
                    if let Some(x) = x {
                        s += wc * x.min(NRMSE_CAP);
                        n += wc;
                    }
                }
                s / n
            })
            .sum::<f64>()
            / r.pairs.len() as f64
    };
    for w in [0.0, 0.25, 2.0] {
        let expect = loss_weighted(&r, 1.0) - means(1.0) + means(w);
        assert!((loss_weighted(&r, w) - expect).abs() < 1e-12, "w {w}");
    }
    // the tiny pair's pose channels differ from its actuator channels, so the weight matters
    assert_ne!(loss_weighted(&r, 0.0), loss_weighted(&r, 1.0));
    // the systematic error, by hand: per object and actuator channel the mean bias over its
    // pairs
    let objects: std::collections::BTreeSet<&str> =
        r.pairs.iter().map(|p| p.object.as_str()).collect();
    let mut per_object = Vec::new();
    for o in &objects {
        let pairs: Vec<_> = r.pairs.iter().filter(|p| p.object == *o).collect();
        let mut chans = Vec::new();
        for c in 0..r.channels.len() {
            if POSE_CHANNELS.contains(&r.channels[c].as_str()) {
                continue;
            }
            let b: Vec<f64> = pairs.iter().filter_map(|p| p.bias[c]).collect();
            if !b.is_empty() {
                chans.push(
                    (b.iter().sum::<f64>() / b.len() as f64)
                        .abs()
                        .min(NRMSE_CAP),
                );
            }
        }
        per_object.push(chans.iter().sum::<f64>() / chans.len() as f64);
    }
    let expect = per_object.iter().sum::<f64>() / per_object.len() as f64;
    assert!((systematic_error(&r) - expect).abs() < 1e-12);
    assert!(expect > 0.0);
    // the pose gain error, by hand: per object and pose channel |1 − the median gain of its
    // pairs| (numpy's median: the mean of the middle two of an even count)
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            (v[n / 2 - 1] + v[n / 2]) / 2.0
        }
    };
    let mut per_object = Vec::new();
    for o in &objects {
        let pairs: Vec<_> = r.pairs.iter().filter(|p| p.object == *o).collect();
        let mut chans = Vec::new();
        for c in 0..r.channels.len() {
            if !POSE_CHANNELS.contains(&r.channels[c].as_str()) {
                continue;
            }
            let g: Vec<f64> = pairs.iter().filter_map(|p| p.gain[c]).collect();
            if !g.is_empty() {
                chans.push((1.0 - median(g)).abs().min(NRMSE_CAP));
            }
        }
        per_object.push(chans.iter().sum::<f64>() / chans.len() as f64);
    }
    let expect = per_object.iter().sum::<f64>() / per_object.len() as f64;
    assert!((gain_error(&r) - expect).abs() < 1e-12);
    assert!(
        expect > 0.0,
        "the tiny pair's replayed pose does not move as the real one"
    );
}

#[test]
fn the_bias_is_the_mean_error_over_the_real_motion() {
    use proprio_sim::fidelity::bias;
    // real moves 0, 1, 2, 3 (RMS √3.5), the replay is 0.5 above it everywhere
    let real = [0.0, 1.0, 2.0, 3.0];
    let sim = [0.5, 1.5, 2.5, 3.5];
    assert!((bias(&real, &sim).unwrap() - 0.5 / 3.5f64.sqrt()).abs() < 1e-12);
    assert!((bias(&real, &real).unwrap()).abs() < 1e-12);
    assert_eq!(bias(&[0.0; 5], &[1.0; 5]), None);
}

#[test]
fn the_sensor_noise_is_read_where_the_servo_holds() {
    use proprio_sim::calibrate::{sensor_noise, HELD_STEPS};
    use rand::{Rng, SeedableRng};
    let cols = ReplayColumns {
        tips: None,
        actions: vec![],
        ..ReplayColumns::openhand()
    };
    let chans = cols.channels();
    let n = chans.len();
    let at = |name: &str| chans.iter().position(|c| c.name == name).unwrap();
    let counts = 3072.0; // position counts per normalised unit
    let (sigma_current, sigma_position) = (1.5, 0.3);
    // Episodes of 20 steps closing (the target up a few counts a step, the position and the
    // current following with their own motion, far from white noise) then 20 holding (target,
    // position and current constant but for white sensor noise of the sigmas above).
    let episode = |seed: u64, holds: bool| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut normal = || {
            let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-12), rng.random());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let mut values = vec![0.0; 200 * n];
        let (mut target, mut pos, mut load) = (1000.0, 990.0, 40.0);
        for t in 0..200 {
            let closing = !holds || (t / 20) % 2 == 0;
            if closing {
                target += 1.0 + (t % 4) as f64;
                pos = target - 8.0 - 4.0 * ((t % 5) as f64);
                load = 40.0 + 30.0 * ((t * 7 % 11) as f64 / 10.0);
            }
            let row = &mut values[t * n..(t + 1) * n];
            for i in 0..2 {
                row[at(&cols.targets[i])] = target / counts;
                row[at(&cols.angles[i])] = (pos + sigma_position * normal()) / counts;
                row[at(&cols.torques[i])] = load + sigma_current * normal();
            }
        }
        Episode::new(format!("e{seed}"), "cyl30", n, values)
    };
    let data = |holds: bool| {
        Dataset::new(chans.clone(), (0..8).map(|s| episode(s, holds)).collect()).unwrap()
    };
    let noise = sensor_noise(&data(true), &cols, counts, 200).unwrap();
    // 5 holds of 20 states per episode (the target last moved at the state before each), a
    // window ending at each of their states 3-19 (its first reading 2 steps into the hold),
    // × 2 actuators × 8 episodes
    assert_eq!(noise.held_windows, 5 * 17 * 2 * 8);
    assert!(noise.from_holds());
    assert_eq!(noise.source(), "where the servos hold, 1360 windows");
    let (current, position) = (noise.current_counts, noise.position_counts);
    assert!(
        (current - sigma_current).abs() < 0.25 * sigma_current,
        "current σ {current}, sensor {sigma_current} (held windows from {HELD_STEPS} steps)"
    );
    assert!(
        (position - sigma_position).abs() < 0.25 * sigma_position,
        "position σ {position}, sensor {sigma_position}"
    );
    // With no holds the motion itself is read (the estimator of every step), far above the sensor.
    let noise = sensor_noise(&data(false), &cols, counts, 200).unwrap();
    assert_eq!(noise.held_windows, 0);
    assert!(!noise.from_holds());
    assert!(
        noise.source().starts_with("over every step"),
        "{}",
        noise.source()
    );
    let (current, position) = (noise.current_counts, noise.position_counts);
    assert!(
        current > 3.0 * sigma_current,
        "no holds: current σ {current}"
    );
    assert!(
        position > 3.0 * sigma_position,
        "no holds: position σ {position}"
    );
}
