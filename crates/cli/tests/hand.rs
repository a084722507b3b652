//! `proprio virtual-hand`, `live` and `record` end to end, as a user runs them in two terminals:
//! the virtual hand serves its pseudo-terminal, the client commands talk to it through the
//! link it makes.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use proprio_data::io::read_parquet;
use proprio_hand::servo::addr;
use proprio_hand::PlanSource;
use proprio_hand::{Bus, BusConfig, DxlBus};
use proprio_models::RandomForest;
use proprio_recognition::{train, Bundle, PipelineConfig, Source, WindowFeatures};
use proprio_sim::{select_objects, simulate, SimOptions};

mod common;
use common::{proprio, stderr, stdout};

/// Files shared by the tests: a model trained on simulated episodes of two round objects
/// (11.5 and 50 mm across) under one fixed plan, the plan as CSV, and a simulator override that
/// places the virtual hand's object at the centre of the training poses.
struct Fixture {
    _dir: tempfile::TempDir,
    model: PathBuf,
    plan: PathBuf,
    centred: PathBuf,
}

/// The tests that run a virtual hand take turns: each virtual hand simulates in real time, and
/// several at once on 2 cores fall behind.
fn one_hand_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let plan = PlanSource::Seeded { steps: 60, seed: 3 }.plan(0).unwrap();
        let plan_path = dir.path().join("plan.csv");
        let mut csv = String::from("action_1,action_2\n");
        for a in &plan.actions {
            csv.push_str(&format!("{},{}\n", a[0], a[1]));
        }
        std::fs::write(&plan_path, csv).unwrap();
        let objects = select_objects("circular-32,circular-140").unwrap();
        let opts = SimOptions {
            episodes: 16,
            steps: 60,
            seed: 7,
            plans: proprio_sim::PlanSource::Plans {
                plans: vec![plan],
                steps: None,
            },
            ..SimOptions::default()
        };
        // Trained where the virtual hand of the recognition test places its object (centred),
        // and with the re-tighten that `proprio live` does after the object has shifted, so
        // that the test checks the live loop, not how far the model generalizes. On the hand
        // before its fit to the recordings (`config/unfitted.toml`), as the virtual hand's own
        // live tests: on the fitted hand this small forest told the two discs apart less surely
        // (circular-140 taken for circular-32 at 0.54 with no missed deadline, once in two).
        let centred_toml = format!(
            "{}\n[grasp]\nstart_x = 0.0\nstart_y_jitter = 0.0\nretighten_min_time = 0.3\n",
            proprio_sim::config::UNFITTED_TOML
        );
        let sim_cfg = proprio_sim::SimConfig::from_toml_overrides(&centred_toml).unwrap();
        let (ds, _) = simulate(&sim_cfg, &objects, &opts, &|| {}).unwrap();
        let cfg = PipelineConfig {
            window: 30,
            stride: 2,
            // Statistics of each window, not its raw states: the live loop's timing shifts the
            // states by a step here and there, which a forest on raw windows of the 50 mm disc
            // took for the 11.5 mm one about one run in four; the statistics do not mind.
            window_features: WindowFeatures::Stats,
            ..PipelineConfig::default()
        };
        let rf = RandomForest::params().n_trees(50).check().unwrap();
        let (recognizer, summary) = train(&ds, &cfg, &rf).unwrap();
        let model = dir.path().join("round.proprio");
        Bundle {
            recognizer,
            source: Source::default(),
            summary,
            pipeline: Some(cfg),
            model: None,
        }
        .save(&model)
        .unwrap();
        let centred = dir.path().join("centred.toml");
        std::fs::write(&centred, &centred_toml).unwrap();
        Fixture {
            _dir: dir,
            model,
            plan: plan_path,
            centred,
        }
    })
}

/// A running `proprio virtual-hand`, its stdout lines arriving on a channel; stopped with
/// SIGTERM when dropped.
struct VirtualHandProcess {
    child: Child,
    lines: mpsc::Receiver<String>,
    link: PathBuf,
}

impl VirtualHandProcess {
    fn start(dir: &Path, args: &[&str]) -> Self {
        let link = dir.join("openhand");
        let mut child = proprio()
            .arg("virtual-hand")
            .args(args)
            .arg("--link")
            .arg(&link)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let first = lines
            .recv_timeout(Duration::from_secs(20))
            .expect("the virtual hand prints its port");
        let port = first.strip_prefix("port: ").expect(&first);
        assert!(port.starts_with("/dev/pts/"), "{first}");
        assert_eq!(std::fs::read_link(&link).unwrap(), Path::new(port));
        VirtualHandProcess { child, lines, link }
    }

    fn port(&self) -> &str {
        self.link.to_str().unwrap()
    }

    /// Reads torque enable of both servos over the bus, as a third client.
    fn torques(&self) -> Vec<u8> {
        let mut bus = DxlBus::open(&self.link, 57600, BusConfig::default()).unwrap();
        [1, 2]
            .iter()
            .map(|&id| bus.read(id, addr::TORQUE_ENABLE, 1).unwrap().data[0])
            .collect()
    }

    /// SIGTERM; waits for a clean exit and returns its remaining output.
    fn stop(mut self) -> Vec<String> {
        signal(&self.child, "TERM");
        let status = self.child.wait().unwrap();
        assert!(status.success(), "virtual-hand exited with {status}");
        assert!(!self.link.exists(), "the link is removed on exit");
        let mut rest = Vec::new();
        while let Ok(l) = self.lines.recv_timeout(Duration::from_secs(2)) {
            rest.push(l);
        }
        rest
    }
}

impl Drop for VirtualHandProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(child.id().to_string())
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{sig}");
}

#[test]
fn help_lists_the_hand_commands() {
    let o = proprio().arg("--help").output().unwrap();
    let s = stdout(&o);
    for cmd in ["virtual-hand", "live", "record"] {
        assert!(s.contains(cmd), "{cmd} missing from --help");
    }
    let o = proprio().args(["live", "--help"]).output().unwrap();
    let s = stdout(&o);
    for flag in [
        "--port",
        "--model",
        "--plan",
        "--threshold",
        "--save",
        "--load-limit",
    ] {
        assert!(s.contains(flag), "{flag} missing from live --help");
    }
}

/// The grasp's defaults come from the one grasp procedure (proprio_data::grasp), and a bad
/// value names its flag before any port is opened, leaving no file.
#[test]
fn grasp_flags_show_the_procedure_defaults_and_refuse_bad_values() {
    let o = proprio().args(["record", "--help"]).output().unwrap();
    let s = stdout(&o);
    for default in [
        "--close-speed <RAD_S>",
        "[default: 0.8]",
        "[default: 1.5]",
        "[default: 4]",
    ] {
        assert!(
            s.contains(default),
            "{default} missing from record --help:\n{s}"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.parquet");
    for (flag, value) in [
        ("--close-speed", "-1"),
        ("--load-threshold", "NaN"),
        ("--settle", "-2"),
    ] {
        let o = proprio()
            .args([
                "record",
                "--port",
                "/dev/nonexistent-proprio",
                "--label",
                "a",
            ])
            .args(["--episodes", "1", "--out", out.to_str().unwrap()])
            .arg(format!("{flag}={value}"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        let e = stderr(&o);
        assert!(e.contains(flag), "{flag}: {e}");
        assert!(
            !e.contains("nonexistent"),
            "{flag}: the port was opened first: {e}"
        );
        assert!(!out.exists());
    }
}

#[test]
fn live_recognizes_the_object_in_the_virtual_hand_and_saves_the_episode() {
    let _turn = one_hand_at_a_time();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let hand = VirtualHandProcess::start(
        dir.path(),
        &[
            "--object",
            "circular-140",
            "--seed",
            "1",
            "--config",
            f.centred.to_str().unwrap(),
        ],
    );
    let save = dir.path().join("live.parquet");
    let t0 = Instant::now();
    let o = proprio()
        .args(["live", "--port", hand.port(), "--model"])
        .arg(&f.model)
        .arg("--plan")
        .arg(&f.plan)
        .args([
            "--threshold",
            "0.85",
            "--min-windows",
            "10",
            "--label",
            "circular-140",
        ])
        .arg("--save")
        .arg(&save)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    eprintln!("live took {:.1} s:\n{err}", t0.elapsed().as_secs_f64());
    // Not a terminal: one CSV line per step, the prediction from the first whole window on.
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "step,predicted,certainty,windows,calibrated");
    assert_eq!(lines[1], "0,,,0,");
    assert!(lines[30].starts_with("29,circular"), "{}", lines[30]);
    let last: Vec<&str> = lines.last().unwrap().split(',').collect();
    assert_eq!(last[1], "circular-140", "{out}");
    assert!(err.contains("result: circular-140 with certainty"), "{err}");
    assert!(
        err.contains("timing: ") && err.contains("missed deadlines"),
        "{err}"
    );
    // The episode, saved as Parquet: one per step, angles, torques and actions.
    let ds = read_parquet(&save, &Default::default()).unwrap();
    assert_eq!(ds.len(), 1);
    let ep = &ds.episodes[0];
    assert_eq!(ep.len(), lines.len() - 1);
    assert_eq!(ep.label, "circular-140");
    assert_eq!(ep.get("predicted"), Some("circular-140"));
    assert_eq!(ds.channels.len(), 6);
    // The hand was opened and its torque switched off.
    assert_eq!(hand.torques(), [0, 0]);
    let events = hand.stop();
    assert!(
        events.iter().any(|l| l.starts_with("stopped after")),
        "{events:?}"
    );
}

/// The options that run the control loops at twice their rates, for a virtual hand at
/// `--speed 2`: every step is still 100 ms of simulated time. The reply timeout is generous:
/// on a loaded machine the virtual hand's process may wait tens of ms to be scheduled.
const FAST: [&str; 12] = [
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
];

fn record(port: &str, label: &str, episodes: &str, out: &Path) -> Output {
    proprio()
        .args([
            "record",
            "--port",
            port,
            "--label",
            label,
            "--episodes",
            episodes,
        ])
        .args(["--steps", "20", "--reset-wait", "0.5", "--out"])
        .arg(out)
        .args(FAST)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

#[test]
fn record_writes_episodes_that_train_accepts() {
    let _turn = one_hand_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec.parquet");
    // Two objects, one after the other into the same file, appending.
    for (object, sessions) in [("cyl30", ["2", "1"]), ("sqr", ["2", "0"])] {
        let hd = tempfile::tempdir().unwrap();
        let hand = VirtualHandProcess::start(
            hd.path(),
            &["--object", object, "--speed", "2", "--reset-delay", "0.2"],
        );
        for n in sessions.iter().filter(|n| **n != "0") {
            let o = record(hand.port(), object, n, &out);
            assert!(o.status.success(), "{}", stderr(&o));
            let s = stdout(&o);
            assert!(s.contains(&format!("saved {object}/0000")), "{s}");
            assert!(s.contains("timing: "), "{s}");
        }
        assert_eq!(hand.torques(), [0, 0]);
        if object == "sqr" {
            // A file with other channels is not appended to.
            let other = dir.path().join("other.parquet");
            let bad = proprio_data::Dataset::new(
                vec![proprio_data::Channel::new("x", proprio_data::Role::Signal)],
                vec![proprio_data::Episode::new("e", "a", 1, vec![1.0])],
            )
            .unwrap();
            proprio_data::io::write_parquet(&bad, &other).unwrap();
            let o = record(hand.port(), object, "1", &other);
            assert_eq!(o.status.code(), Some(1));
            let e = stderr(&o);
            assert!(e.contains("holds channels x (signal)"), "{e}");
        }
        hand.stop();
    }
    let ds = read_parquet(&out, &Default::default()).unwrap();
    let ids: Vec<&str> = ds.episodes.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "cyl30/00000",
            "cyl30/00001",
            "cyl30/00002",
            "sqr/00000",
            "sqr/00001"
        ]
    );
    assert_eq!(ds.classes, ["cyl30", "sqr"]);
    // `proprio train` takes the recording as it is (roles and labels are in the file).
    let model = dir.path().join("m.proprio");
    let o = proprio()
        .args(["train", "--data"])
        .arg(&out)
        .args(["--window", "10", "--trees", "10", "--out"])
        .arg(&model)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(model.exists());
}

/// Waits for `n` lines on a child's stdout (collected on a thread).
fn lines_of(child: &mut Child) -> mpsc::Receiver<String> {
    let out = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

#[test]
fn ctrl_c_stops_live_and_record_with_torque_off() {
    let _turn = one_hand_at_a_time();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let hand = VirtualHandProcess::start(dir.path(), &["--object", "cyl30", "--speed", "2"]);
    // live: Ctrl-C in the middle of the plan; `--save` keeps the states so far.
    let save = dir.path().join("interrupted.parquet");
    let mut child = proprio()
        .args(["live", "--port", hand.port(), "--model"])
        .arg(&f.model)
        .args(["--steps", "300", "--threshold", "1", "--save"])
        .arg(&save)
        .args(FAST)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = lines_of(&mut child);
    let mut lines = Vec::new();
    for _ in 0..12 {
        lines.push(
            rx.recv_timeout(Duration::from_secs(20))
                .expect("step lines"),
        );
    }
    signal(&child, "INT");
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted") && err.contains("torque switched off"),
        "{err}"
    );
    assert!(err.contains("timing: "), "{err}");
    assert_eq!(hand.torques(), [0, 0]);
    // Every state the loop printed a line for is saved, and no other (the header aside).
    while let Ok(l) = rx.recv_timeout(Duration::from_secs(2)) {
        lines.push(l);
    }
    let ds = read_parquet(&save, &Default::default()).unwrap();
    let ep = &ds.episodes[0];
    assert_eq!(ep.get("end_reason"), Some("interrupted"));
    assert_eq!(ep.len(), lines.len() - 1, "{lines:?}");
    assert!(ep.len() >= 11 && ep.len() < 300, "{}", ep.len());

    // record: Ctrl-C during the second episode keeps the first.
    let out = dir.path().join("rec.parquet");
    let mut child = proprio()
        .args([
            "record",
            "--port",
            hand.port(),
            "--label",
            "cyl30",
            "--episodes",
            "5",
        ])
        .args(["--steps", "40", "--reset-wait", "0.5", "--out"])
        .arg(&out)
        .args(FAST)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = lines_of(&mut child);
    let t0 = Instant::now();
    loop {
        let l = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("record output");
        if l.starts_with("episode 2/5: grasping") {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(30));
    }
    std::thread::sleep(Duration::from_millis(1500));
    signal(&child, "INT");
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("the 1 episodes recorded are saved"), "{err}");
    assert_eq!(hand.torques(), [0, 0]);
    let ds = read_parquet(&out, &Default::default()).unwrap();
    assert_eq!(ds.len(), 1);
    hand.stop();
}

/// Without `--reset-wait`, `record` prompts before each episode and grasps only once Enter is
/// pressed on its terminal (here a pseudo-terminal as its standard input).
#[test]
fn record_waits_for_enter_before_each_grasp() {
    let _turn = one_hand_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let hand = VirtualHandProcess::start(dir.path(), &["--object", "cyl30", "--speed", "2"]);
    let (terminal, slave) = serial2::SerialPort::pair().unwrap();
    let tty = {
        use std::os::unix::io::AsRawFd;
        std::fs::read_link(format!("/proc/self/fd/{}", slave.as_raw_fd())).unwrap()
    };
    let stdin = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&tty)
        .unwrap();
    let out = dir.path().join("rec.parquet");
    let mut child = proprio()
        .args(["record", "--port", hand.port(), "--label", "cyl30"])
        .args(["--episodes", "2", "--steps", "20", "--out"])
        .arg(&out)
        .args(FAST)
        .stdin(Stdio::from(stdin))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = lines_of(&mut child);
    let wait_for = |what: &str| loop {
        let l = rx
            .recv_timeout(Duration::from_secs(60))
            .unwrap_or_else(|_| panic!("no line with `{what}`"));
        if l.contains(what) {
            break;
        }
    };
    for k in 1..=2 {
        wait_for(&format!(
            "episode {k}/2: put `cyl30` between the fingers and press Enter"
        ));
        // Nothing happens until Enter: no episode saved, the hand's torque still off.
        assert!(
            rx.recv_timeout(Duration::from_millis(1500)).is_err(),
            "record went on without Enter"
        );
        assert_eq!(hand.torques(), [0, 0]);
        terminal.write_all(b"\n").unwrap();
        wait_for("saved ");
    }
    wait_for("recorded 2 episodes");
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read_parquet(&out, &Default::default()).unwrap().len(), 2);
    hand.stop();
}

#[test]
fn a_servo_fault_stops_live_cleanly_with_a_clear_message() {
    let _turn = one_hand_at_a_time();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    // Servo 2 reports overload 4 s (simulated) after the grasp (the fingers took the object
    // from the string): during the plan, whatever the close took (the re-tightening and the
    // settling after the grasp take 3 s at most).
    let hand = VirtualHandProcess::start(
        dir.path(),
        &[
            "--object",
            "cyl30",
            "--speed",
            "2",
            "--faults",
            "overload=2@4",
        ],
    );
    let save = dir.path().join("partial.parquet");
    let o = proprio()
        .args(["live", "--port", hand.port(), "--model"])
        .arg(&f.model)
        .args(["--steps", "300", "--threshold", "1", "--save"])
        .arg(&save)
        .args(FAST)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("servo 2") && err.contains("overload") && err.contains("torque off"),
        "{err}"
    );
    // The states before the fault are saved.
    let ds = read_parquet(&save, &Default::default()).unwrap();
    assert_eq!(ds.episodes[0].get("end_reason"), Some("fault"));
    assert!(ds.episodes[0].len() > 5);
    assert_eq!(hand.torques(), [0, 0]);
    hand.stop();
    // No hand on the port at all: a clear error, no hang.
    let o = proprio()
        .args(["live", "--port", "/dev/nonexistent-tty", "--model"])
        .arg(&f.model)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("cannot open serial port `/dev/nonexistent-tty`"),
        "{}",
        stderr(&o)
    );
}

/// Live equals offline, with actions: `live --save` writes exactly the states and actions the
/// recognizer saw, including the action of the step at which it stopped early (decided, never
/// commanded); `recognize` on the saved file then gives every step's line as `live` printed it
/// and stops at the same step. The model reads the actions, and every action of the plan is
/// non-zero, so that an action saved as 0 would show.
#[test]
fn live_save_replays_offline_step_for_step_with_actions_and_an_early_stop() {
    let _turn = one_hand_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    // A zig-zag plan: +1°, +1°, -1°, -1° on both actuators, never 0.
    let deg = 1f64.to_radians();
    let plan = proprio_data::plan::ActionPlan {
        name: "zigzag".into(),
        actions: (0..40)
            .map(|t| if t % 4 < 2 { [deg, deg] } else { [-deg, -deg] })
            .collect(),
    };
    let plan_path = dir.path().join("zigzag.csv");
    let mut csv = String::from("action_1,action_2\n");
    for a in &plan.actions {
        csv.push_str(&format!("{},{}\n", a[0], a[1]));
    }
    std::fs::write(&plan_path, csv).unwrap();
    let objects = select_objects("circular-32,circular-140").unwrap();
    let opts = SimOptions {
        episodes: 6,
        steps: 40,
        seed: 5,
        plans: proprio_sim::PlanSource::Plans {
            plans: vec![plan.clone()],
            steps: None,
        },
        ..SimOptions::default()
    };
    let (mut ds, _) = simulate(&Default::default(), &objects, &opts, &|| {}).unwrap();
    // In the hand's channel names (`angle_1` -> `motor1.angle`, ...), as if recorded from it:
    // `recognize` maps a file's channels by name only (`live` also by role and order).
    for c in &mut ds.channels {
        for kind in ["angle", "torque", "action"] {
            if let Some(k) = c.name.strip_prefix(&format!("{kind}_")) {
                c.name = format!("motor{k}.{kind}");
            }
        }
    }
    let sim = dir.path().join("sim.parquet");
    proprio_data::io::write_parquet(&ds, &sim).unwrap();
    // No calibrator: the stop compares the raw vote share, which for two classes is at least
    // 0.5 from the first window on, so that `--stop-at 0.5` stops exactly at the window count.
    let model = dir.path().join("actions.proprio");
    let o = proprio()
        .args(["train", "--data"])
        .arg(&sim)
        .args(["--features", "angles,torques,actions", "--window", "10"])
        .args(["--trees", "20", "--calibration-held-out", "0", "--out"])
        .arg(&model)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let hand = VirtualHandProcess::start(
        dir.path(),
        &["--object", "circular-140", "--speed", "2", "--seed", "3"],
    );
    let save = dir.path().join("live.parquet");
    let stop = ["--stop-at", "0.5", "--min-windows", "7"];
    let o = proprio()
        .args(["live", "--port", hand.port(), "--model"])
        .arg(&model)
        .arg("--plan")
        .arg(&plan_path)
        .args(stop)
        .arg("--save")
        .arg(&save)
        .args(FAST)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("ended: certain"), "{err}");
    assert_eq!(hand.torques(), [0, 0]);
    hand.stop();
    // live: `step,predicted,certainty,windows,calibrated`, a line per state from step 0.
    let live = stdout(&o);
    let live: Vec<Vec<&str>> = live
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // The first window is whole at step 9; the 7th window at step 15: the stop.
    assert_eq!(live.len(), 16, "{live:?}");
    // The saved episode: the states the recognizer saw, with the plan's actions, the last
    // one included (it was decided, then the loop stopped).
    let ds = read_parquet(&save, &Default::default()).unwrap();
    let ep = &ds.episodes[0];
    assert_eq!(ep.len(), live.len());
    assert_eq!(ep.get("end_reason"), Some("certain"));
    let actions: Vec<usize> = ds
        .channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.role == proprio_data::Role::Action)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(actions.len(), 2);
    for t in 0..ep.len() {
        let st = ep.state(t);
        for (j, &i) in actions.iter().enumerate() {
            assert_eq!(st[i], plan.actions[t][j], "step {t}, action {}", j + 1);
        }
    }
    // Offline: `recognize` on the saved file, with the same stop rule.
    let o = proprio()
        .args(["recognize", "--model"])
        .arg(&model)
        .arg("--data")
        .arg(&save)
        .args(stop)
        .output()
        .unwrap();
    let rerr = stderr(&o);
    assert!(o.status.success(), "{rerr}");
    let offline = stdout(&o);
    // `episode,step,predicted,certainty,calibrated`, from the first whole window.
    let offline: Vec<Vec<&str>> = offline
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let live_out: Vec<&Vec<&str>> = live.iter().filter(|l| !l[1].is_empty()).collect();
    assert_eq!(offline.len(), live_out.len(), "{offline:?}\n{live_out:?}");
    for (off, on) in offline.iter().zip(&live_out) {
        // step, predicted, certainty (6 decimals), calibrated (empty here)
        assert_eq!(
            [off[1], off[2], off[3], off[4]],
            [on[0], on[1], on[2], on[4]],
            "offline {off:?}, live {on:?}"
        );
    }
    assert!(
        rerr.contains("stopped at step 15 after 7 windows"),
        "{rerr}"
    );
    assert!(err.contains("stopped early at step 15"), "{err}");
}
