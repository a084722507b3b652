//! The simulator-driven virtual hand on a pseudo-terminal, driven by the real client
//! (`DxlBus`, `ServoHand`): its servos, live recognition with a model trained on simulated
//! episodes, recording, faults and safety limits.
//!
//! Every test but one runs in simulated time: the session's hand and the virtual hand share a
//! `SimulatedClock` of the test's own (lockstep: the world moves only when the clock has, see
//! `proprio_virtual::virtual_hand`), so that the tests assert on simulated time only, give the
//! same result on a loaded machine as on an idle one, and need no lock between them. The one
//! test of real-time pacing (`the_real_time_loop_keeps_its_period`) runs on the wall clock, with
//! generous bounds.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use proprio_data::io::{read_parquet, write_parquet};
use proprio_data::Role;
use proprio_hand::servo::addr;
use proprio_hand::session::{close_to_load, release, run_plan, DropDetect, Flow, Grasp};
use proprio_hand::{
    record, run_live, ActionPlan, Bus, BusConfig, Clock, DxlBus, EndReason, GraspProcedure, Hand,
    HandConfig, HandError, LiveOptions, LoopConfig, PlanSource, RecordOptions, Safety, ServoHand,
    SessionError, SimulatedClock,
};
use proprio_models::RandomForest;
use proprio_recognition::{train, PipelineConfig, Recognizer, WindowFeatures};
use proprio_sim::{select_objects, simulate, SimOptions};
use proprio_virtual::{FaultPlan, VirtualHand, VirtualHandConfig};

/// A virtual hand in lockstep with a clock of its own, and that clock.
fn virtual_hand(object: &str, seed: u64, faults: FaultPlan) -> (VirtualHand, Arc<SimulatedClock>) {
    virtual_hand_cfg(object, seed, faults, proprio_sim::SimConfig::default())
}

/// The same on the hand before its fit (`SimConfig::unfitted`), for tests of the session logic
/// whose premises (no drop, no load without an object) the fitted hand's frictions change.
fn unfitted_virtual_hand(object: &str, seed: u64) -> (VirtualHand, Arc<SimulatedClock>) {
    let sim = proprio_sim::SimConfig::unfitted("").unwrap();
    virtual_hand_cfg(object, seed, FaultPlan::default(), sim)
}

fn virtual_hand_cfg(
    object: &str,
    seed: u64,
    faults: FaultPlan,
    sim: proprio_sim::SimConfig,
) -> (VirtualHand, Arc<SimulatedClock>) {
    let object = (object != "none").then(|| select_objects(object).unwrap().remove(0));
    let clock = Arc::new(SimulatedClock::new());
    let mut cfg = VirtualHandConfig::new(object).lockstep(clock.clone());
    cfg.sim = sim;
    cfg.seed = seed;
    cfg.faults = faults;
    cfg.reset_delay = 0.3;
    (VirtualHand::spawn(cfg).unwrap(), clock)
}

/// The client on the test's clock. Replies on a pty come within a millisecond, but a read in
/// lockstep first steps the physics over the time since the last one (a reset wait is
/// hundreds of steps): the timeout is generous, so that no reply counts as lost on a loaded
/// machine. (Lost replies are injected only with the shorter timeout of the faults test.)
fn connect(v: &VirtualHand, clock: &Arc<SimulatedClock>) -> ServoHand<DxlBus> {
    connect_with(v, clock, Duration::from_secs(1), 2)
}

fn connect_with(
    v: &VirtualHand,
    clock: &Arc<SimulatedClock>,
    timeout: Duration,
    retries: u32,
) -> ServoHand<DxlBus> {
    let bus = DxlBus::open(v.path(), 57600, BusConfig { timeout, retries }).unwrap();
    ServoHand::connect(bus, HandConfig::openhand([1, 2]))
        .unwrap()
        .with_clock(clock.clone())
}

/// Waits until the responder has handled every packet sent so far: a ping is answered after
/// the packets before it (a sync write, such as torque off, has no reply of its own). A
/// servo that left the bus does not answer; the other one does.
fn barrier(hand: &mut ServoHand<DxlBus>) {
    for id in [1, 2] {
        let _ = hand.bus_mut().ping(id);
    }
}

/// Whether every servo still on the bus has its torque off, read in place (see [`barrier`]).
fn all_off(v: &VirtualHand, hand: &mut ServoHand<DxlBus>) -> bool {
    barrier(hand);
    [1u8, 2].iter().all(|&id| {
        v.servos()
            .try_with_servo(id, |s| !s.torque_enabled())
            .unwrap_or(true)
    })
}

/// The value of the last torque-enable write (address 64) that servo `id` received and made,
/// and how many it made in all: torque on the wire.
fn last_torque_write(v: &VirtualHand, id: u8) -> (Option<u8>, usize) {
    let writes: Vec<u8> = v
        .servos()
        .writes()
        .iter()
        .filter(|w| w.id == id)
        .filter_map(|w| w.byte_at(addr::TORQUE_ENABLE))
        .collect();
    (writes.last().copied(), writes.len())
}

fn torque_on(v: &VirtualHand, id: u8) -> bool {
    v.servos().with_servo(id, |s| s.torque_enabled())
}

#[test]
fn servos_follow_the_simulated_fingers() {
    let (v, clock) = virtual_hand("cyl30", 1, FaultPlan::default());
    let mut hand = connect(&v, &clock);
    let s = hand.read_state().unwrap();
    // At rest: spools at the open position (count 2048 = 0 rad), no current with torque off.
    assert!(s.angles.iter().all(|a| a.abs() < 0.01), "{s:?}");
    assert_eq!(s.raw_currents, vec![0, 0]);
    hand.enable().unwrap();
    assert!(torque_on(&v, 1) && torque_on(&v, 2));
    // A goal write moves the simulated actuators in simulated time: read at once, the spools
    // have not moved; 600 ms later they are there (profile velocity 2 rad/s).
    hand.command_angles(&[0.3, 0.3]).unwrap();
    let early = hand.read_state().unwrap();
    assert!(early.angles[0] < 0.05, "{early:?}");
    clock.sleep(Duration::from_millis(600));
    let s = hand.read_state().unwrap();
    let st = v.status();
    assert!((st.sim_time - 0.6).abs() < 0.01, "{st:?}");
    // The reading is the simulated actuator's, quantised (counts and current units).
    for i in 0..2 {
        assert!((s.angles[i] - 0.3).abs() < 0.02, "{s:?}");
        assert!((s.angles[i] - st.angles[i]).abs() < 0.01, "{s:?} vs {st:?}");
    }
    assert_eq!(st.phase.as_str(), "placed");
    // The grasp: the fingers close on the object until the loads reach the threshold; the
    // string lets go once both fingers press on it.
    let stop = AtomicBool::new(false);
    let g = close_to_load(
        &mut hand,
        &GraspProcedure::DEFAULT,
        &Safety::default(),
        &stop,
    )
    .unwrap();
    let st = v.status();
    assert!(st.touches[0] && st.touches[1], "{st:?}");
    assert_eq!(st.phase.as_str(), "held");
    assert!(g.loads.iter().all(|&t| t > 0.1), "{g:?}");
    // closed well past the open position (fit 17: 0.096 and 0.112 rad on the cyl30; fit 15 more
    // than 0.1), not stopped at the first touch
    assert!(
        g.goals.iter().zip(&g.open).all(|(&a, &o)| a > o + 0.05),
        "{g:?}"
    );
    // The grasp's duration is simulated time: the clock's.
    assert!(
        (st.sim_time - 0.6 - g.duration.as_secs_f64()).abs() < 0.01,
        "{st:?} {g:?}"
    );
    // Torque off: no current, and the springs open the fingers; the object drops and the
    // string re-places it once the hand is open.
    hand.stop().unwrap();
    clock.sleep(Duration::from_millis(3000));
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

/// In lockstep the world moves with the clock only: a clock that does not move leaves it
/// where it is however long the wall clock runs, and the same session on the same seed gives
/// the same states, bit for bit.
#[test]
fn lockstep_sessions_are_reproducible_bit_for_bit() {
    let session = || {
        let (v, clock) = virtual_hand("cyl30", 8, FaultPlan::default());
        let mut hand = connect(&v, &clock);
        let stop = AtomicBool::new(false);
        let g = close_to_load(
            &mut hand,
            &GraspProcedure::DEFAULT,
            &Safety::default(),
            &stop,
        )
        .unwrap();
        let before = v.status();
        std::thread::sleep(Duration::from_millis(30));
        v.catch_up();
        assert_eq!(v.status(), before, "the world moved without the clock");
        let plan = PlanSource::Seeded { steps: 20, seed: 4 }.plan(0).unwrap();
        let run = run_plan(
            &mut hand,
            &g,
            &plan.actions,
            &LoopConfig::default(),
            &stop,
            &mut |_, _, _| Flow::Continue,
        );
        assert!(run.error.is_none(), "{:?}", run.error);
        // Every deadline met exactly: 100 ms of simulated time between states.
        let t = &run.timing;
        assert_eq!((t.steps, t.missed), (21, 0), "{t}");
        assert!(
            (t.period_mean_ms - 100.0).abs() < 1e-6 && t.late_max_ms == 0.0,
            "{t}"
        );
        release(&mut hand, &g.open, Duration::from_secs(2)).unwrap();
        (g.goals, g.duration, run.rows)
    };
    let a = session();
    let b = session();
    assert_eq!(a, b);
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
    let t0 = Instant::now();
    // Two round objects (yaw does not matter): 11.5 mm and 50 mm across.
    let objects = ["circular-32", "circular-140"];
    let rec = small_model(&objects.join(","));
    eprintln!(
        "simulated and trained in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    for (k, object) in objects.into_iter().enumerate() {
        let (v, clock) = virtual_hand_cfg(object, 10 + k as u64, FaultPlan::default(), centred());
        let mut hand = connect(&v, &clock);
        let opts = LiveOptions {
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
        assert!(all_off(&v, &mut hand), "{object}: torque left on");
        assert_eq!(report.episode.get("predicted"), Some(object));
        // The paper's 10 Hz, exactly, in simulated time.
        let t = &report.timing;
        assert_eq!(t.steps, report.episode.len());
        assert!((t.period_mean_ms - 100.0).abs() < 1e-6, "{t}");
        assert_eq!(t.missed, 0, "{t}");
    }
}

#[test]
fn record_appends_episodes_and_an_interruption_keeps_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec.parquet");
    // On the unfitted hand, as the live-loop tests: a test of the recorder, whose 40-step
    // episode must not drop (fit 24 drops this cyl30 one state before the plan's end).
    let (v, clock) = unfitted_virtual_hand("cyl30", 2);
    let mut hand = connect(&v, &clock);
    let mut opts = RecordOptions {
        label: "cyl30".into(),
        episodes: 2,
        plans: PlanSource::Seeded { steps: 12, seed: 0 },
        grasp: GraspProcedure::DEFAULT,
        control: LoopConfig::default(),
        grasp_attempts: 3,
        release_timeout: Duration::from_secs(4),
        out: out.clone(),
    };
    let stop = AtomicBool::new(false);
    let mut resets = 0;
    // The virtual hand re-places the object by itself: the reset is a short wait.
    let mut reset = |_: usize| -> Result<(), SessionError> {
        resets += 1;
        clock.sleep(Duration::from_millis(1600));
        Ok(())
    };
    let r = record(&mut hand, &opts, &stop, &mut reset, &mut |_| {}).unwrap();
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!((r.recorded, r.total), (2, 2));
    assert!(all_off(&v, &mut hand));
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
    // A second session appends; Ctrl-C during its second episode (the stop flag set at its
    // 10th step) stops it cleanly: torque off on the wire, the episodes recorded so far kept.
    opts.episodes = 3;
    opts.plans = PlanSource::Seeded { steps: 40, seed: 1 };
    let stop = AtomicBool::new(false);
    let mut saved = 0;
    let r = record(&mut hand, &opts, &stop, &mut reset, &mut |e| {
        if let proprio_hand::RecordEvent::Saved { .. } = e {
            saved += 1;
        }
        if let proprio_hand::RecordEvent::Step { index: 1, step: 10 } = e {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert!(
        matches!(r.error, Some(SessionError::Interrupted)),
        "{:?}",
        r.error
    );
    assert_eq!(r.end, EndReason::Interrupted);
    assert_eq!((r.recorded, r.total, saved), (1, 3, 1));
    assert!(all_off(&v, &mut hand));
    for id in [1, 2] {
        let (last, n) = last_torque_write(&v, id);
        assert_eq!(last, Some(0), "servo {id}: torque left on");
        // on and off for each of the five grasps (with the setup's off first)
        assert!(n >= 10, "servo {id}: {n} torque writes");
    }
    let ds = read_parquet(&out, &Default::default()).unwrap();
    let ids: Vec<&str> = ds.episodes.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["cyl30/00000", "cyl30/00001", "cyl30/00002"]);
    assert_eq!(ds.episodes[2].len(), 41);
    assert!(resets >= 4);
}

/// Ctrl-C during a live plan: the torque goes off (the last write to torque enable, address
/// 64, of each servo is 0, after the session had switched it on), and the episode holds the
/// states so far, exactly those the recognizer saw, as `live --save` writes them.
#[test]
fn ctrl_c_during_live_leaves_the_torque_off_on_the_wire_and_keeps_the_states() {
    let rec = small_model("circular-32,circular-140");
    let (v, clock) = virtual_hand_cfg("circular-140", 12, FaultPlan::default(), centred());
    let mut hand = connect(&v, &clock);
    let opts = LiveOptions {
        threshold: None,
        ..LiveOptions::default()
    };
    let stop = AtomicBool::new(false);
    let mut seen: Vec<f64> = Vec::new();
    let report = run_live(&mut hand, &rec, &test_plan(), &opts, &stop, &mut |s| {
        seen.extend_from_slice(s.row);
        if s.step == 40 {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert_eq!(report.end, EndReason::Interrupted);
    assert!(matches!(report.error, Some(SessionError::Interrupted)));
    assert!(report.release_error.is_none(), "{:?}", report.release_error);
    barrier(&mut hand);
    for id in [1, 2] {
        let (last, n) = last_torque_write(&v, id);
        assert_eq!(last, Some(0), "servo {id}: torque left on");
        assert!(n >= 3, "servo {id}: {n} torque writes (off, on, off)");
        assert!(!torque_on(&v, id));
    }
    // The states so far: 41 (steps 0 to 40), saved and read back as they were seen.
    assert_eq!(report.episode.len(), 41);
    assert_eq!(report.episode.values, seen);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.parquet");
    let ds = proprio_data::Dataset::new(report.channels.clone(), vec![report.episode]).unwrap();
    write_parquet(&ds, &path).unwrap();
    let back = read_parquet(&path, &Default::default()).unwrap();
    assert_eq!(back.episodes[0].values, seen);
    assert_eq!(back.episodes[0].get("end_reason"), Some("interrupted"));
}

/// Ends once the hand reports a fault; returns the error, whether both torques are off, and
/// the simulated time at which the plan started.
fn plan_until_fault(
    v: &VirtualHand,
    hand: &mut ServoHand<DxlBus>,
    clock: &SimulatedClock,
) -> (SessionError, bool, f64) {
    let stop = AtomicBool::new(false);
    // The fault comes after the grasp, never during it: the grasp succeeds.
    let g = close_to_load(hand, &GraspProcedure::DEFAULT, &Safety::default(), &stop).unwrap();
    let plan_start = clock.elapsed().as_secs_f64();
    let plan = vec![[0.0, 0.0]; 200];
    let run = run_plan(
        hand,
        &g,
        &plan,
        &LoopConfig::default(),
        &stop,
        &mut |_, _, _| Flow::Continue,
    );
    assert_eq!(run.end, EndReason::Fault);
    let e = run.error.unwrap();
    let _ = release(hand, &g.open, Duration::from_secs(1));
    (e, all_off(v, hand), plan_start)
}

/// The simulated times of the first event starting with `grasped` and of the first containing
/// `fault`.
fn grasp_and_fault_times(v: &VirtualHand) -> (f64, f64) {
    let events = v.take_events();
    let at = |what: &dyn Fn(&str) -> bool| {
        events
            .iter()
            .find(|e| what(&e.message))
            .unwrap_or_else(|| panic!("{events:?}"))
            .time
    };
    (
        at(&|m| m.starts_with("grasped")),
        at(&|m| m.contains("(injected)")),
    )
}

#[test]
fn faults_are_retried_or_stop_the_hand_with_torque_off() {
    // Lost and corrupt replies (2 % each) are retried (5 times: a sync read fails for good
    // once in 10^7): a whole episode completes. A short reply timeout keeps the retries quick.
    let (v, clock) = virtual_hand("cyl30", 3, "corrupt=0.02,drop=0.02".parse().unwrap());
    let mut hand = connect_with(&v, &clock, Duration::from_millis(100), 5);
    let stop = AtomicBool::new(false);
    let g = close_to_load(
        &mut hand,
        &GraspProcedure::DEFAULT,
        &Safety::default(),
        &stop,
    )
    .unwrap();
    let plan = PlanSource::Seeded { steps: 30, seed: 2 }.plan(0).unwrap();
    let run = run_plan(
        &mut hand,
        &g,
        &plan.actions,
        &LoopConfig::default(),
        &stop,
        &mut |_, _, _| Flow::Continue,
    );
    assert!(run.error.is_none(), "{:?}", run.error);
    assert_eq!(run.len(), 31);
    release(&mut hand, &g.open, Duration::from_secs(3)).unwrap();
    assert!(all_off(&v, &mut hand));
    drop((hand, v));

    // Overload of servo 2, 6 s (simulated) after the grasp: the fingers took the object from
    // the string at `grasped`, the session's grasp ended (re-tightened, settled) within 3 s of
    // it, and the fault comes 6 s after it, in the plan. The hand stops, both torques off (on
    // the wire too), and the message names the servo and the fault.
    let (v, clock) = virtual_hand("cyl30", 4, "overload=2@6".parse().unwrap());
    let mut hand = connect(&v, &clock);
    let (e, off, plan_start) = plan_until_fault(&v, &mut hand, &clock);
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
    for id in [1, 2] {
        assert_eq!(last_torque_write(&v, id).0, Some(0), "servo {id}");
    }
    let dt = proprio_sim::SimConfig::default().sim.dt;
    let (grasped, fault) = grasp_and_fault_times(&v);
    assert!(
        (6.0..6.0 + dt + 1e-9).contains(&(fault - grasped)),
        "grasped at {grasped} s, fault at {fault} s"
    );
    assert!(
        fault > plan_start,
        "the fault came before the plan ({plan_start} s)"
    );
    drop((hand, v));

    // Servo 1 unplugged 6 s after the grasp: no reply after the retries, the hand stops,
    // servo 2 off (on the wire too).
    let (v, clock) = virtual_hand("cyl30", 5, "unplug=1@6".parse().unwrap());
    let mut hand = connect(&v, &clock);
    let (e, off, plan_start) = plan_until_fault(&v, &mut hand, &clock);
    let msg = e.to_string();
    assert!(msg.contains("servo 1: no reply"), "{msg}");
    assert!(off);
    assert_eq!(last_torque_write(&v, 2).0, Some(0));
    let (grasped, fault) = grasp_and_fault_times(&v);
    assert!(
        (6.0..6.0 + dt + 1e-9).contains(&(fault - grasped)),
        "grasped at {grasped} s, fault at {fault} s"
    );
    assert!(
        fault > plan_start,
        "the fault came before the plan ({plan_start} s)"
    );
}

#[test]
fn a_load_above_the_limit_stops_pulling() {
    let (v, clock) = virtual_hand("cyl30", 6, FaultPlan::default());
    let mut hand = connect(&v, &clock);
    let stop = AtomicBool::new(false);
    let g = close_to_load(
        &mut hand,
        &GraspProcedure::DEFAULT,
        &Safety::default(),
        &stop,
    )
    .unwrap();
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
        ..LoopConfig::default()
    };
    let mut max_load: f64 = 0.0;
    let run = run_plan(&mut hand, &g, &plan.actions, &cfg, &stop, &mut |_, s, _| {
        max_load = max_load.max(s.torques[0]).max(s.torques[1]);
        Flow::Continue
    });
    release(&mut hand, &g.open, Duration::from_secs(3)).unwrap();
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
    // An empty hand: the fingers close (they load up only once fully flexed, later than this).
    // On the unfitted hand, without the gearbox's and the routing's friction: on fit 24 those
    // load the empty fingers' actuators up to the grasp's load as they close.
    let (v, clock) = unfitted_virtual_hand("none", 0);
    let mut hand = connect(&v, &clock);
    let stop = AtomicBool::new(false);
    let cfg = GraspProcedure {
        close_timeout: 0.6,
        ..GraspProcedure::DEFAULT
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
    // The close gave up after its timeout of simulated time (ticks of 20 ms).
    let t = clock.elapsed().as_secs_f64();
    assert!((0.6..0.7).contains(&t), "gave up at {t} s");
    release(&mut hand, &[], Duration::from_secs(1)).unwrap();
    assert!(all_off(&v, &mut hand));
}

/// The one test on the wall clock: the CLI's loops pace themselves in real time, and the
/// virtual hand's world keeps up with it. Generous bounds: the loop never runs ahead of its
/// schedule (a lower bound, which load cannot break), and on a loaded machine it may run late,
/// but not by a factor of three.
#[test]
fn the_real_time_loop_keeps_its_period() {
    let mut cfg = VirtualHandConfig::new(None);
    cfg.speed = 1.0;
    let v = VirtualHand::spawn(cfg).unwrap();
    let bus = DxlBus::open(
        v.path(),
        57600,
        BusConfig {
            timeout: Duration::from_millis(200),
            retries: 2,
        },
    )
    .unwrap();
    let mut hand = ServoHand::connect(bus, HandConfig::openhand([1, 2])).unwrap();
    assert!(hand.clock().now() <= Instant::now(), "not the wall clock");
    hand.enable().unwrap();
    let s = hand.read_state().unwrap();
    let grasp = Grasp {
        open: s.angles.clone(),
        goals: s.angles.clone(),
        loads: s.torques.clone(),
        duration: Duration::ZERO,
    };
    let period = Duration::from_millis(50);
    let cfg = LoopConfig {
        period,
        drop: None,
        ..LoopConfig::default()
    };
    let steps = 20;
    let stop = AtomicBool::new(false);
    let sim0 = v.status().sim_time;
    let t0 = Instant::now();
    let run = run_plan(
        &mut hand,
        &grasp,
        &vec![[0.0, 0.0]; steps],
        &cfg,
        &stop,
        &mut |_, _, _| Flow::Continue,
    );
    let wall = t0.elapsed();
    let sim = v.status().sim_time - sim0;
    release(&mut hand, &[], Duration::from_secs(1)).unwrap();
    assert!(run.error.is_none(), "{:?}", run.error);
    assert_eq!(run.len(), steps + 1);
    let nominal = period * steps as u32;
    assert!(wall >= nominal, "{wall:?}: ran ahead of {nominal:?}");
    assert!(wall < nominal * 3, "{wall:?}: far behind {nominal:?}");
    let t = &run.timing;
    assert!(t.period_mean_ms >= 49.9 && t.period_mean_ms < 150.0, "{t}");
    // The world moved with the wall clock (in real time, on its own thread): at least half of
    // the elapsed time was simulated.
    assert!(
        sim > 0.5 * wall.as_secs_f64() && sim < wall.as_secs_f64() + 0.1,
        "simulated {sim} s in {wall:?}"
    );
}
