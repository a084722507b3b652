//! The hand's soak test (issue 18): `record` and `live` against a virtual hand whose servos
//! corrupt 2 % and drop 2 % of their status packets, for 200 episodes in all (100 of each; set
//! `PROPRIO_SOAK_EPISODES` for another total, `PROPRIO_SOAK_FAULTS` for other faults), then
//! `proprio record` killed with SIGKILL while it rewrites its dataset.
//!
//! The sessions run in simulated time: the session's hand and the virtual hand share a
//! `SimulatedClock` (lockstep; see `proprio_virtual::virtual_hand`), so the test goes as fast
//! as the machine simulates and the bus round-trips, with nothing timed on the wall clock but
//! the reply timeouts of the lost packets. Checked: no panic and no session error (every fault
//! injected is a transient one the bus retries), no torque left on (after every session the
//! last write to torque enable, address 64, of each servo is 0, and the servos read off), every
//! finished episode saved and readable. Then: a `kill -9` while the file is being written
//! leaves the previous complete file.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use proprio_data::io::{read_parquet, write_parquet};
use proprio_data::{Dataset, Episode};
use proprio_hand::servo::addr;
use proprio_hand::session::session_channels;
use proprio_hand::{
    record, run_live, BusConfig, Clock, DxlBus, EndReason, HandConfig, LiveOptions, PlanSource,
    RecordEvent, RecordOptions, ServoHand, SessionError, SimulatedClock,
};
use proprio_models::RandomForest;
use proprio_recognition::{train, PipelineConfig, WindowFeatures};
use proprio_sim::{select_objects, simulate, SimOptions};
use proprio_virtual::{FaultPlan, VirtualHand, VirtualHandConfig};

mod common;
use common::proprio;

fn faulty_hand(object: &str, seed: u64) -> (VirtualHand, Arc<SimulatedClock>) {
    let clock = Arc::new(SimulatedClock::new());
    let object = select_objects(object).unwrap().pop();
    let mut cfg = VirtualHandConfig::new(object).lockstep(clock.clone());
    cfg.seed = seed;
    cfg.faults = std::env::var("PROPRIO_SOAK_FAULTS")
        .unwrap_or_else(|_| "corrupt=0.02,drop=0.02".into())
        .parse::<FaultPlan>()
        .unwrap();
    cfg.reset_delay = 0.3;
    (VirtualHand::spawn(cfg).unwrap(), clock)
}

/// The client: a reply timeout that keeps the lost replies cheap (they cost most of the
/// test's time) but is long beside a reply in lockstep (the pty's round trip and the read's
/// catch-up of the physics, at most the 200 steps of a reset wait: about 3 ms on an idle
/// machine; measured: 32,000 steps and their bus traffic in 0.5 s), and 20 retries: a request
/// fails for good only after 21 lost or corrupt replies in a row (0.04^21) or 0.2 s (0.4 s for
/// a sync read) without a reply. With 5 retries, a session once ended so (`servo 1: no reply
/// within 10 ms`) on 2 cores at a load average of 6; a reply late all the same is retried
/// (`dynamixel2` discards what is left in its input before each request).
fn connect(v: &VirtualHand, clock: &Arc<SimulatedClock>) -> ServoHand<DxlBus> {
    let bus = DxlBus::open(
        v.path(),
        57600,
        BusConfig {
            timeout: Duration::from_millis(10),
            retries: 20,
        },
    )
    .unwrap();
    ServoHand::connect(bus, HandConfig::openhand([1, 2]))
        .unwrap()
        .with_clock(clock.clone())
}

/// After a session: every packet handled (a ping is answered after the packets before it),
/// then the last torque-enable write of each servo is 0 and the servos read torque off.
fn torque_is_off(v: &VirtualHand, hand: &mut ServoHand<DxlBus>, what: &str) {
    use proprio_hand::Bus;
    for id in [1, 2] {
        hand.bus_mut().ping(id).unwrap();
    }
    let writes = v.servos().take_writes();
    for id in [1u8, 2] {
        let last = writes
            .iter()
            .filter(|w| w.id == id)
            .filter_map(|w| w.byte_at(addr::TORQUE_ENABLE))
            .next_back();
        assert_eq!(last, Some(0), "{what}: servo {id}'s torque left on");
        assert!(!v.servos().with_servo(id, |s| s.torque_enabled()), "{what}");
    }
}

/// The two tests take turns: the kill test's large write and its two processes beside the soak
/// once kept the soak's responder from answering for 0.4 s (on 2 cores, a load average of 8).
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn total_episodes() -> usize {
    std::env::var("PROPRIO_SOAK_EPISODES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200)
}

/// `record` and `live` side by side, each on a virtual hand and a clock of its own (the two
/// spend most of their time waiting out lost replies, not computing).
#[test]
fn record_and_live_survive_corrupt_and_dropped_replies() {
    let _turn = one_at_a_time();
    let n = total_episodes();
    let (n_record, n_live) = (n / 2, n - n / 2);
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let (r, l) = std::thread::scope(|sc| {
        let r = sc.spawn(|| soak_record(n_record, dir.path()));
        let l = sc.spawn(|| soak_live(n_live, dir.path()));
        (r.join(), l.join())
    });
    let (r, l) = (r.unwrap(), l.unwrap());
    eprintln!(
        "soak, 2 % of the replies corrupt and 2 % lost: {r}; {l}; {:.1} s in all",
        t0.elapsed().as_secs_f64()
    );
}

/// Sessions of 10 episodes appending to one file.
fn soak_record(n_record: usize, dir: &Path) -> String {
    let t0 = Instant::now();
    let out = dir.join("soak.parquet");
    let (v, clock) = faulty_hand("cyl30", 1);
    let mut hand = connect(&v, &clock);
    let mut recorded = 0;
    let mut session = 0;
    while recorded < n_record {
        let episodes = (n_record - recorded).min(10);
        let opts = RecordOptions {
            label: "cyl30".into(),
            episodes,
            plans: PlanSource::Seeded {
                steps: 20,
                seed: session,
            },
            grasp: Default::default(),
            control: Default::default(),
            grasp_attempts: 3,
            release_timeout: Duration::from_secs(3),
            out: out.clone(),
        };
        let stop = AtomicBool::new(false);
        let mut reset = |_: usize| -> Result<(), SessionError> {
            clock.sleep(Duration::from_millis(400));
            Ok(())
        };
        let mut saved = Vec::new();
        let r = record(&mut hand, &opts, &stop, &mut reset, &mut |e| {
            if let RecordEvent::Saved { id, states, .. } = e {
                saved.push((id.to_string(), states));
            }
        })
        .unwrap();
        assert!(r.error.is_none(), "record session {session}: {:?}", r.error);
        assert!(r.release_error.is_none(), "{:?}", r.release_error);
        assert_eq!(r.recorded, episodes);
        torque_is_off(&v, &mut hand, &format!("record session {session}"));
        // Every finished episode is in the file, whole.
        let ds = read_parquet(&out, &Default::default()).unwrap();
        assert_eq!(ds.len(), recorded + episodes);
        for (id, states) in &saved {
            let ep = ds.episodes.iter().find(|e| &e.id == id).expect(id);
            assert_eq!(ep.len(), *states, "{id}");
            assert!(
                [EndReason::PlanEnded, EndReason::Dropped]
                    .iter()
                    .any(|r| ep.get("end_reason") == Some(r.as_str())),
                "{id}: {:?}",
                ep.get("end_reason")
            );
        }
        recorded += episodes;
        session += 1;
    }
    format!(
        "{n_record} episodes recorded in {:.1} s ({:.0} s simulated)",
        t0.elapsed().as_secs_f64(),
        clock.elapsed().as_secs_f64()
    )
}

/// One live episode after another on one hand, with a small forest on simulated episodes.
fn soak_live(n_live: usize, dir: &Path) -> String {
    let t0 = Instant::now();
    let objects = select_objects("circular-32,circular-140").unwrap();
    let plan = PlanSource::Seeded { steps: 30, seed: 3 }.plan(0).unwrap();
    let sim_opts = SimOptions {
        episodes: 6,
        steps: 30,
        seed: 7,
        plans: proprio_sim::PlanSource::Plans {
            plans: vec![plan.clone()],
            steps: None,
        },
        ..SimOptions::default()
    };
    let (ds, _) = simulate(&Default::default(), &objects, &sim_opts, &|| {}).unwrap();
    let cfg = PipelineConfig {
        window: 20,
        stride: 2,
        window_features: WindowFeatures::Stats,
        ..PipelineConfig::default()
    };
    let rf = RandomForest::params().n_trees(20).check().unwrap();
    let rec = train(&ds, &cfg, &rf).unwrap().0;
    let (v, clock) = faulty_hand("circular-140", 2);
    let mut hand = connect(&v, &clock);
    let opts = LiveOptions {
        threshold: Some(0.9),
        min_windows: 5,
        ..LiveOptions::default()
    };
    let mut ends = std::collections::BTreeMap::<&str, usize>::new();
    let mut saved = Vec::new();
    for k in 0..n_live {
        let stop = AtomicBool::new(false);
        let report = run_live(&mut hand, &rec, &plan, &opts, &stop, &mut |_| {}).unwrap();
        assert!(report.error.is_none(), "live {k}: {:?}", report.error);
        assert!(report.release_error.is_none(), "{:?}", report.release_error);
        assert!(
            matches!(
                report.end,
                EndReason::Certain | EndReason::PlanEnded | EndReason::Dropped
            ),
            "live {k}: {:?}",
            report.end
        );
        assert!(report.last.is_some(), "live {k}: no prediction");
        torque_is_off(&v, &mut hand, &format!("live {k}"));
        *ends.entry(report.end.as_str()).or_default() += 1;
        let mut ep = report.episode;
        ep.id = format!("live/{k:05}");
        saved.push(ep);
        clock.sleep(Duration::from_millis(400));
    }
    // The episodes as `live --save` writes them, read back whole.
    let live_out = dir.join("live.parquet");
    let ds = Dataset::new(session_channels(&["motor1".into(), "motor2".into()]), saved).unwrap();
    write_parquet(&ds, &live_out).unwrap();
    let back = read_parquet(&live_out, &Default::default()).unwrap();
    assert_eq!(back.len(), n_live);
    assert_eq!(back.episodes, ds.episodes);
    format!(
        "{n_live} live episodes in {:.1} s ({:.0} s simulated; ended {ends:?})",
        t0.elapsed().as_secs_f64(),
        clock.elapsed().as_secs_f64()
    )
}

/// `kill -9` while `proprio record` rewrites its dataset (a large one, so that the write takes
/// a while): the file on disk is still the previous complete one, byte for byte. The moment is
/// caught by watching for the temporary file the atomic write makes beside the output.
#[test]
fn kill_9_during_a_write_leaves_the_previous_complete_file() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("big.parquet");
    // 3000 episodes of 100 states of noise (incompressible): about 14 MB.
    let channels = session_channels(&["motor1".into(), "motor2".into()]);
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let episodes: Vec<Episode> = (0..3000)
        .map(|k| {
            let values = (0..600)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x >> 11) as f64 / (1u64 << 53) as f64
                })
                .collect();
            Episode::new(format!("cyl30/{k:05}"), "cyl30", 6, values)
        })
        .collect();
    write_parquet(&Dataset::new(channels, episodes).unwrap(), &out).unwrap();
    let before = std::fs::read(&out).unwrap();

    let hand_dir = tempfile::tempdir().unwrap();
    let link = hand_dir.path().join("openhand");
    let mut hand = proprio()
        .args([
            "virtual-hand",
            "--object",
            "cyl30",
            "--speed",
            "2",
            "--link",
        ])
        .arg(&link)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !link.exists() {
        assert!(t0.elapsed() < Duration::from_secs(20), "no virtual hand");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut rec = proprio()
        .args(["record", "--port"])
        .arg(&link)
        .args(["--label", "cyl30", "--episodes", "1", "--steps", "5"])
        .args(["--reset-wait", "0", "--out"])
        .arg(&out)
        .args([
            "--rate",
            "20",
            "--close-speed",
            "1.6",
            "--close-timeout",
            "2",
            "--retighten",
            "0.75",
            "--settle",
            "0.75",
            "--timeout-ms",
            "100",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let writing = |d: &Path| {
        std::fs::read_dir(d)
            .unwrap()
            .filter_map(Result::ok)
            .any(|e| e.file_name().to_string_lossy().starts_with(".tmp"))
    };
    let t0 = Instant::now();
    let caught = loop {
        if writing(dir.path()) {
            break true;
        }
        if rec.try_wait().unwrap().is_some() || t0.elapsed() > Duration::from_secs(60) {
            break false;
        }
        std::thread::sleep(Duration::from_micros(200));
    };
    let _ = Command::new("kill")
        .arg("-KILL")
        .arg(rec.id().to_string())
        .status();
    let status = rec.wait().unwrap();
    let _ = hand.kill();
    let _ = hand.wait();
    assert!(
        caught,
        "record ended ({status}) before its write was seen: {}",
        {
            let mut s = String::new();
            use std::io::Read;
            rec.stderr.take().unwrap().read_to_string(&mut s).unwrap();
            s
        }
    );
    assert!(!status.success(), "record was not killed: {status}");
    let after = std::fs::read(&out).unwrap();
    assert!(after == before, "the file changed under a kill -9");
    assert_eq!(read_parquet(&out, &Default::default()).unwrap().len(), 3000);
}
