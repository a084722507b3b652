//! The simulator-driven virtual hand on a pseudo-terminal, driven by the real client
//! (`DxlBus`, `ServoHand`): its servos, live recognition with a model trained on simulated
//! episodes, recording, faults and safety limits.
//!
//! The virtual hand runs at 2× real time and the loops at 2× their rates, so that each control
//! step is the paper's 100 ms of simulated time while the tests take half as long.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use proprio_data::io::read_parquet;
use proprio_data::Role;
use proprio_hand::session::{close_to_load, release, run_plan, DropDetect, Flow};
use proprio_hand::{
    record, run_live, ActionPlan, BusConfig, DxlBus, EndReason, GraspProcedure, Hand, HandConfig,
    HandError, LiveOptions, LoopConfig, PlanSource, RecordOptions, Safety, ServoHand, SessionError,
};
use proprio_models::RandomForest;
use proprio_recognition::{train, PipelineConfig, Recognizer, WindowFeatures};
use proprio_sim::{select_objects, simulate, SimOptions};
use proprio_virtual::{FaultPlan, VirtualHand, VirtualHandConfig};

const SPEED: f64 = 2.0;

/// One virtual hand at a time: each simulates at twice real time, and the tests of this file,
/// run in parallel on 2 cores, fell behind (a slow live episode was taken for the other object
/// about one run in five). The CLI's hand tests take the same kind of lock.
fn one_hand_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn scaled(d: Duration) -> Duration {
    d.div_f64(SPEED)
}

fn grasp_cfg() -> GraspProcedure {
    let d = GraspProcedure::DEFAULT;
    GraspProcedure {
        close_speed: d.close_speed * SPEED,
        close_timeout: d.close_timeout / SPEED,
        retighten_time: d.retighten_time / SPEED,
        retighten_min_time: d.retighten_min_time / SPEED,
        settle_time: d.settle_time / SPEED,
        tick: d.tick / SPEED,
        ..d
    }
}

fn loop_cfg() -> LoopConfig {
    LoopConfig {
        period: scaled(Duration::from_millis(100)),
        ..LoopConfig::default()
    }
}

fn virtual_hand(object: &str, seed: u64, faults: FaultPlan) -> VirtualHand {
    virtual_hand_cfg(object, seed, faults, proprio_sim::SimConfig::default())
}

fn virtual_hand_cfg(
    object: &str,
    seed: u64,
    faults: FaultPlan,
    sim: proprio_sim::SimConfig,
) -> VirtualHand {
    let object = (object != "none").then(|| select_objects(object).unwrap().remove(0));
    let mut cfg = VirtualHandConfig::new(object);
    cfg.sim = sim;
    cfg.seed = seed;
    cfg.speed = SPEED;
    cfg.faults = faults;
    cfg.reset_delay = 0.3;
    VirtualHand::spawn(cfg).unwrap()
}

fn connect(v: &VirtualHand) -> ServoHand<DxlBus> {
    connect_retrying(v, 2)
}

fn connect_retrying(v: &VirtualHand, retries: u32) -> ServoHand<DxlBus> {
    let bus = DxlBus::open(
        v.path(),
        57600,
        BusConfig {
            // Replies on a pty come within a millisecond: a short timeout keeps retries quick.
            timeout: Duration::from_millis(20),
            retries,
        },
    )
    .unwrap();
    ServoHand::connect(bus, HandConfig::openhand([1, 2])).unwrap()
}

fn torque_on(v: &VirtualHand, id: u8) -> bool {
    v.servos().with_servo(id, |s| s.torque_enabled())
}

/// Whether every servo still on the bus has its torque off, within 5 s (torque off is a sync
/// write, which has no reply: the responder handles it a moment after the client returns).
/// The servos are read in place: this check once took each servo off the bus and put it back
/// to read it, and a torque-off write that arrived in between was lost ("torque left on" in
/// about one run in ten).
fn all_off(v: &VirtualHand) -> bool {
    let t0 = Instant::now();
    loop {
        let off = [1u8, 2].iter().all(|&id| {
            v.servos()
                .try_with_servo(id, |s| !s.torque_enabled())
                .unwrap_or(true)
        });
        if off || t0.elapsed() > Duration::from_secs(5) {
            return off;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn servos_follow_the_simulated_fingers() {
    let _one = one_hand_at_a_time();
    let v = virtual_hand("cyl30", 1, FaultPlan::default());
    let mut hand = connect(&v);
    let s = hand.read_state().unwrap();
    // At rest: spools at the open position (count 2048 = 0 rad), no current with torque off.
    assert!(s.angles.iter().all(|a| a.abs() < 0.01), "{s:?}");
    assert_eq!(s.raw_currents, vec![0, 0]);
    hand.enable().unwrap();
    assert!(torque_on(&v, 1) && torque_on(&v, 2));
    // A goal write moves the simulated actuators in (simulated) real time: the spool takes
    // time to get there (profile velocity 2 rad/s).
    hand.command_angles(&[0.3, 0.3]).unwrap();
    let early = hand.read_state().unwrap();
    assert!(early.angles[0] < 0.15, "{early:?}");
    std::thread::sleep(scaled(Duration::from_millis(600)));
    let s = hand.read_state().unwrap();
    let st = v.status();
    // The reading is the simulated actuator's, quantised (counts and current units).
    for i in 0..2 {
        assert!((s.angles[i] - 0.3).abs() < 0.02, "{s:?}");
        assert!((s.angles[i] - st.angles[i]).abs() < 0.01, "{s:?} vs {st:?}");
    }
    assert_eq!(st.phase.as_str(), "placed");
    // The grasp: the fingers close on the object until the loads reach the threshold; the
    // string lets go once both fingers press on it.
    let stop = AtomicBool::new(false);
    let g = close_to_load(&mut hand, &grasp_cfg(), &Safety::default(), &stop).unwrap();
    let st = v.status();
    assert!(st.touches[0] && st.touches[1], "{st:?}");
    assert_eq!(st.phase.as_str(), "held");
    assert!(g.loads.iter().all(|&t| t > 0.1), "{g:?}");
    assert!(
        g.goals.iter().zip(&g.open).all(|(&a, &o)| a > o + 0.1),
        "{g:?}"
    );
    // Torque off: no current, and the springs open the fingers; the object drops and the
    // string re-places it once the hand is open.
    hand.stop().unwrap();
    std::thread::sleep(scaled(Duration::from_millis(1500)));
    let s = hand.read_state().unwrap();
    assert_eq!(s.raw_currents, vec![0, 0]);
    assert!(s.angles.iter().all(|&a| a < 0.15), "{s:?}");
    let st = v.status();
    assert_eq!(st.resets, 1, "{st:?} {:?}", v.take_events());
    assert_eq!(st.phase.as_str(), "placed");
    let events: Vec<String> = v.take_events().into_iter().map(|e| e.message).collect();
    assert!(
        events.iter().any(|e| e.starts_with("grasped")),
        "{events:?}"
    );
    assert!(
        events.iter().any(|e| e.starts_with("dropped")),
        "{events:?}"
    );
    assert!(events.iter().any(|e| e.starts_with("reset")), "{events:?}");
}

/// The action plan of the recognition tests: one fixed plan of 60 random primitives, as the
/// paper's episodes replay pre-defined action sequences.
fn test_plan() -> ActionPlan {
    PlanSource::Seeded { steps: 60, seed: 3 }.plan(0).unwrap()
}

/// A small Random Forest on simulated episodes of `objects` (16 each, the test plan), quick to
/// train: window 30, the paper's raw zero-referenced angles and torques. Trained where the
/// virtual hand places its object ([`centred`]), as the CLI's hand tests do, so that the tests
/// check the live loop, not how far the model generalizes over start poses (with the
/// simulator's random start poses one live episode of circular-140 was taken for circular-32
/// about one run in four under `cargo test`).
fn small_model(objects: &str) -> Recognizer {
    let objects = select_objects(objects).unwrap();
    let opts = SimOptions {
        episodes: 16,
        steps: 60,
        seed: 7,
        plans: proprio_sim::PlanSource::Plans {
            plans: vec![test_plan()],
            steps: None,
        },
        ..SimOptions::default()
    };
    let (ds, _) = simulate(&centred(), &objects, &opts, &|| {}).unwrap();
    let cfg = PipelineConfig {
        window: 30,
        stride: 2,
        // Statistics of each window: robust to the live loop's timing shifting the states a step
        // (as in crates/cli/tests/hand.rs).
        window_features: WindowFeatures::Stats,
        ..PipelineConfig::default()
    };
    let rf = RandomForest::params().n_trees(50).check().unwrap();
    train(&ds, &cfg, &rf).unwrap().0
}

/// The virtual hand places the object at the centre of the start region, and the models of
/// these tests are trained there too, with the re-tighten that the live grasp does once the
/// object has shifted (without it the simulated grasps close less than the live ones, and the
/// CLI's live test took the 50 mm disc for the 11.5 mm one about one run in three).
///
/// On the hand before its fit to the recordings (`SimConfig::unfitted`): on the fitted hand this
/// small forest (16 episodes of each disc, one 60-step plan) tells the two discs apart less
/// surely (measured once: circular-140 taken for circular-32, certainty 0.52, with no missed
/// deadline), and these tests are of the live loop, not of the simulator's shape.
fn centred() -> proprio_sim::SimConfig {
    proprio_sim::SimConfig::unfitted(
        "[grasp]\nstart_x = 0.0\nstart_y_jitter = 0.0\nretighten_min_time = 0.3\n",
    )
    .unwrap()
}

#[test]
fn live_recognizes_the_object_in_the_virtual_hand() {
    let _one = one_hand_at_a_time();
    let t0 = Instant::now();
    // Two round objects (yaw does not matter): 11.5 mm and 50 mm across.
    let objects = ["circular-32", "circular-140"];
    let rec = Arc::new(small_model(&objects.join(",")));
    eprintln!(
        "simulated and trained in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let runs: Vec<_> = objects
        .into_iter()
        .enumerate()
        .map(|(k, object)| {
            let rec = rec.clone();
            std::thread::spawn(move || {
                let v = virtual_hand_cfg(object, 10 + k as u64, FaultPlan::default(), centred());
                let mut hand = connect(&v);
                let opts = LiveOptions {
                    grasp: grasp_cfg(),
                    control: loop_cfg(),
                    threshold: Some(0.85),
                    min_windows: 10,
                    label: Some(object.into()),
                    ..LiveOptions::default()
                };
                let stop = AtomicBool::new(false);
                let mut steps = 0;
                let report = run_live(&mut hand, &rec, &test_plan(), &opts, &stop, &mut |s| {
                    steps += 1;
                    assert_eq!(s.distribution.len(), 2);
                    assert_eq!(s.output.is_some(), s.step + 1 >= 30);
                })
                .unwrap();
                let off = all_off(&v);
                (object, report, steps, off)
            })
            // One live episode at a time: the virtual hand simulates at twice real time, and
            // two of them at once beside the other tests fell behind on 2 cores, so that the
            // states read at each step were not those the model was trained on.
            .join()
            .unwrap()
        })
        .collect();
    for r in runs {
        let (object, report, steps, off) = r;
        assert!(report.error.is_none(), "{object}: {:?}", report.error);
        let last = report.last.as_ref().expect("a prediction");
        eprintln!(
            "{object}: predicted {} certainty {:.3} after {} states, end {:?}; {}",
            rec.classes[last.prediction],
            last.certainty,
            report.episode.len(),
            report.end,
            report.timing
        );
        assert_eq!(rec.classes[last.prediction], object);
        assert!(matches!(
            report.end,
            EndReason::Certain | EndReason::PlanEnded
        ));
        assert_eq!(steps, report.episode.len());
        assert_eq!(report.episode.n_channels, 6);
        assert!(off, "{object}: torque left on");
        assert_eq!(report.episode.get("predicted"), Some(object));
        let t = &report.timing;
        assert_eq!(t.steps, report.episode.len());
        assert!((t.period_mean_ms - 50.0).abs() < 5.0, "{t}");
    }
}

#[test]
fn record_appends_episodes_and_an_interruption_keeps_them() {
    let _one = one_hand_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec.parquet");
    let v = virtual_hand("cyl30", 2, FaultPlan::default());
    let mut hand = connect(&v);
    let mut opts = RecordOptions {
        label: "cyl30".into(),
        episodes: 2,
        plans: PlanSource::Seeded { steps: 12, seed: 0 },
        grasp: grasp_cfg(),
        control: loop_cfg(),
        grasp_attempts: 3,
        release_timeout: Duration::from_secs(2),
        out: out.clone(),
    };
    let stop = AtomicBool::new(false);
    let mut resets = 0;
    // The virtual hand re-places the object by itself: the reset is a short wait.
    let mut reset = |_: usize| -> Result<(), SessionError> {
        resets += 1;
        std::thread::sleep(scaled(Duration::from_millis(800)));
        Ok(())
    };
    let r = record(&mut hand, &opts, &stop, &mut reset, &mut |_| {}).unwrap();
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!((r.recorded, r.total), (2, 2));
    assert!(all_off(&v));
    let ds = read_parquet(&out, &Default::default()).unwrap();
    assert_eq!(ds.len(), 2);
    assert_eq!(ds.classes, vec!["cyl30"]);
    let roles: Vec<Role> = ds.channels.iter().map(|c| c.role).collect();
    assert_eq!(
        roles,
        [
            Role::Angle,
            Role::Angle,
            Role::Torque,
            Role::Torque,
            Role::Action,
            Role::Action
        ]
    );
    assert_eq!(ds.episodes[0].id, "cyl30/00000");
    assert_eq!(ds.episodes[1].len(), 13);
    assert_eq!(ds.episodes[1].get("end_reason"), Some("steps"));
    // The last state carries no action; the others the plan's ±1° steps or 0.
    let last = ds.episodes[0].state(12);
    assert_eq!(&last[4..], &[0.0, 0.0]);
    let step = 1f64.to_radians();
    for t in 0..12 {
        for a in &ds.episodes[0].state(t)[4..] {
            assert!(
                [0.0, step, -step].iter().any(|s| (a - s).abs() < 1e-12),
                "{a}"
            );
        }
    }
    // A second session appends; Ctrl-C during its second episode stops it cleanly: torque off,
    // the episodes recorded so far kept.
    opts.episodes = 3;
    opts.plans = PlanSource::Seeded { steps: 40, seed: 1 };
    let stop = Arc::new(AtomicBool::new(false));
    let saved = std::cell::Cell::new(0);
    let r = std::thread::scope(|sc| {
        let stop2 = stop.clone();
        let r = record(&mut hand, &opts, &stop, &mut reset, &mut |e| {
            if let proprio_hand::RecordEvent::Saved { .. } = e {
                saved.set(saved.get() + 1);
            }
            if let proprio_hand::RecordEvent::Step { index: 1, step: 10 } = e {
                let stop3 = stop2.clone();
                sc.spawn(move || stop3.store(true, Ordering::SeqCst));
            }
        });
        r.unwrap()
    });
    assert!(
        matches!(r.error, Some(SessionError::Interrupted)),
        "{:?}",
        r.error
    );
    assert_eq!(r.end, EndReason::Interrupted);
    assert_eq!((r.recorded, r.total, saved.get()), (1, 3, 1));
    assert!(all_off(&v));
    let ds = read_parquet(&out, &Default::default()).unwrap();
    let ids: Vec<&str> = ds.episodes.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["cyl30/00000", "cyl30/00001", "cyl30/00002"]);
    assert_eq!(ds.episodes[2].len(), 41);
    assert!(resets >= 4);
}

/// Ends once the hand reports a fault; returns the error and whether both torques are off.
fn plan_until_fault(v: &VirtualHand, hand: &mut ServoHand<DxlBus>) -> (SessionError, bool) {
    let stop = AtomicBool::new(false);
    let g = close_to_load(hand, &grasp_cfg(), &Safety::default(), &stop).unwrap();
    let plan = vec![[0.0, 0.0]; 200];
    let run = run_plan(hand, &g, &plan, &loop_cfg(), &stop, &mut |_, _, _| {
        Flow::Continue
    });
    assert_eq!(run.end, EndReason::Fault);
    let e = run.error.unwrap();
    let _ = release(hand, &g.open, Duration::from_secs(1));
    (e, all_off(v))
}

#[test]
fn faults_are_retried_or_stop_the_hand_with_torque_off() {
    let _one = one_hand_at_a_time();
    // Lost and corrupt replies (2 % each) are retried (5 times: a sync read fails for good
    // once in 10^7): a whole episode completes.
    let v = virtual_hand("cyl30", 3, "corrupt=0.02,drop=0.02".parse().unwrap());
    let mut hand = connect_retrying(&v, 5);
    let stop = AtomicBool::new(false);
    let g = close_to_load(&mut hand, &grasp_cfg(), &Safety::default(), &stop).unwrap();
    let plan = PlanSource::Seeded { steps: 30, seed: 2 }.plan(0).unwrap();
    let run = run_plan(
        &mut hand,
        &g,
        &plan.actions,
        &loop_cfg(),
        &stop,
        &mut |_, _, _| Flow::Continue,
    );
    assert!(run.error.is_none(), "{:?}", run.error);
    assert_eq!(run.len(), 31);
    release(&mut hand, &g.open, Duration::from_secs(2)).unwrap();
    assert!(all_off(&v));
    drop((hand, v));

    // Overload of servo 2, 6 s (simulated) after torque on: the hand stops, both torques off,
    // and the message names the servo and the fault.
    let v = virtual_hand("cyl30", 4, "overload=2@6".parse().unwrap());
    let mut hand = connect(&v);
    let (e, off) = plan_until_fault(&v, &mut hand);
    let msg = e.to_string();
    assert!(
        msg.contains("servo 2") && msg.contains("overload") && msg.contains("torque off"),
        "{msg}"
    );
    assert!(matches!(
        e,
        SessionError::Hand(HandError::Stopped {
            torque_off: None,
            ..
        })
    ));
    assert!(off);
    drop((hand, v));

    // Servo 1 unplugged mid-episode: no reply after the retries, the hand stops, servo 2 off.
    let v = virtual_hand("cyl30", 5, "unplug=1@6".parse().unwrap());
    let mut hand = connect(&v);
    let (e, off) = plan_until_fault(&v, &mut hand);
    let msg = e.to_string();
    assert!(msg.contains("servo 1: no reply"), "{msg}");
    assert!(off);
}

#[test]
fn a_load_above_the_limit_stops_pulling() {
    let _one = one_hand_at_a_time();
    let v = virtual_hand("cyl30", 6, FaultPlan::default());
    let mut hand = connect(&v);
    let stop = AtomicBool::new(false);
    let g = close_to_load(&mut hand, &grasp_cfg(), &Safety::default(), &stop).unwrap();
    // A plan that only squeezes: +1° per step on both actuators, 45° in all (within the
    // excursion limit of 1 rad).
    let step = 1f64.to_radians();
    let plan = ActionPlan {
        name: "squeeze".into(),
        actions: vec![[step, step]; 45],
    };
    // Above the grasp's closing load (about 0.38 N·m), below what the squeeze reaches: the
    // compliant fingers load up slowly (about 0.42 N·m after 30°).
    let limit = 0.40;
    let cfg = LoopConfig {
        safety: Safety {
            load_limit: limit,
            max_excursion: 1.0,
        },
        drop: Some(DropDetect::default()),
        ..loop_cfg()
    };
    let mut max_load: f64 = 0.0;
    let run = run_plan(&mut hand, &g, &plan.actions, &cfg, &stop, &mut |_, s, _| {
        max_load = max_load.max(s.torques[0]).max(s.torques[1]);
        Flow::Continue
    });
    release(&mut hand, &g.open, Duration::from_secs(2)).unwrap();
    assert!(run.error.is_none(), "{:?}", run.error);
    assert!(
        run.clipped > 0,
        "never reached the limit: max load {max_load}"
    );
    // Every state above the limit was followed by no pull on that actuator.
    for t in 0..run.len() {
        let row = &run.rows[t * 6..(t + 1) * 6];
        for j in 0..2 {
            if row[2 + j] > limit {
                assert_eq!(row[4 + j], 0.0, "state {t}: {row:?}");
            }
        }
    }
    assert!(max_load < limit + 0.35, "load ran away to {max_load}");
}

#[test]
fn a_grasp_that_never_reaches_the_load_is_no_grasp() {
    let _one = one_hand_at_a_time();
    // An empty hand: the fingers close (they load up only once fully flexed, later than this).
    let v = virtual_hand("none", 0, FaultPlan::default());
    let mut hand = connect(&v);
    let stop = AtomicBool::new(false);
    let cfg = GraspProcedure {
        close_timeout: 0.3,
        ..grasp_cfg()
    };
    match close_to_load(&mut hand, &cfg, &Safety::default(), &stop) {
        Err(e @ SessionError::NoGrasp { .. }) => {
            assert!(
                e.to_string().contains("is an object between the fingers"),
                "{e}"
            )
        }
        other => panic!("{other:?}"),
    }
    release(&mut hand, &[], Duration::from_secs(1)).unwrap();
    assert!(all_off(&v));
}
