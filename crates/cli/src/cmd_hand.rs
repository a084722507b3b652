//! The hand's commands: `virtual-hand` (simulated servos on a pseudo-terminal), `live`
//! (recognition on a hand), `record` (collecting labelled episodes), and ROS 2 bag input for
//! `convert` (`.mcap`, or a rosbag2 directory: [`read_bag`] when [`is_bag`] says the input is
//! one). The work is in `proprio-hand`; this file parses arguments and prints.

use std::path::Path;

use anyhow::{bail, Context, Result};
use proprio_data::Dataset;
use proprio_hand::rosbag::{self, BagOptions};
use std::io::{BufRead, IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use proprio_data::io::write_parquet;
use proprio_hand::live::LiveStep;
use proprio_hand::session::{sleep_until, DropDetect};
use proprio_hand::virtual_hand::Status;
use proprio_hand::{
    BusConfig, DxlBus, EndReason, FaultPlan, GraspConfig, HandConfig, LiveOptions, LoopConfig,
    PlanSource, RecordEvent, RecordOptions, Safety, ServoHand, ServoModel, SessionError,
    VirtualHand, VirtualHandConfig,
};
use proprio_recognition::Bundle;
use proprio_sim::{select_objects, SimConfig};

/// How to read a ROS 2 bag.
#[derive(clap::Args, Debug, Clone, Default)]
#[command(next_help_heading = "ROS 2 bags (.mcap files or rosbag2 directories)")]
pub struct BagArgs {
    /// Object label of the bag's episodes (required for a bag)
    #[arg(long, value_name = "NAME")]
    pub label: Option<String>,
    /// sensor_msgs/JointState topic (without it, the OpenHand node's /gripper/pos and
    /// /gripper/load are read)
    #[arg(long, default_value = "/joint_states", value_name = "TOPIC")]
    pub topic: String,
    /// Joints to keep, in order (default: all joints of the first message)
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub joints: Vec<String>,
    /// Start a new episode where the recording pauses longer than S seconds
    #[arg(long, value_name = "S")]
    pub gap_s: Option<f64>,
}

impl BagArgs {
    pub fn options(&self) -> Result<BagOptions> {
        let Some(label) = self.label.clone() else {
            bail!("a ROS bag holds no labels: give the object with --label NAME");
        };
        Ok(BagOptions {
            label,
            topic: self.topic.clone(),
            joints: self.joints.clone(),
            gap_s: self.gap_s,
        })
    }
}

/// Whether `path` is a ROS 2 bag: a `.mcap` file, or a directory with `metadata.yaml`.
pub fn is_bag(path: &Path) -> bool {
    rosbag::is_bag(path)
}

/// Reads a ROS 2 bag into a dataset: one episode, or one per stretch between pauses.
pub fn read_bag(path: &Path, args: &BagArgs) -> Result<Dataset> {
    let opts = args.options()?;
    let ds = rosbag::read_bag(path, &opts)
        .with_context(|| format!("reading the ROS bag {}", path.display()))?;
    Ok(ds)
}

// ---------------------------------------------------------------------------------------------
// The hand itself: `virtual-hand`, `live`, `record`.

/// Exit code of a session ended by Ctrl-C (128 + SIGINT), after the hand was released.
pub const EXIT_INTERRUPTED: u8 = 130;

/// A command's outcome: `Ok(code)` is the process exit code.
pub type Exit = Result<u8>;

/// A flag set by Ctrl-C (SIGINT), SIGTERM or SIGHUP: the loops poll it, release the hand and
/// return, so that the torque goes off before the process exits.
fn stop_flag() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGHUP,
    ] {
        signal_hook::flag::register(sig, flag.clone()).context("installing the Ctrl-C handler")?;
    }
    Ok(flag)
}

/// Emulate the OpenHand's two XM430 servos on a pseudo-terminal, moved by the physics simulator
#[derive(clap::Args, Debug, Clone)]
pub struct VirtualHandArgs {
    /// Object between the fingers (a name of `proprio simulate --objects`, e.g. cyl30, sqr,
    /// circle, or a JSON outline file); `none` for an empty hand
    #[arg(long, value_name = "NAME")]
    pub object: String,
    /// Also make this symlink to the pty (removed on exit), e.g. /tmp/openhand
    #[arg(long, value_name = "PATH")]
    pub link: Option<PathBuf>,
    /// Seed of the object's start poses, sensor noise and fault draws
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Faults to inject: corrupt=P,drop=P (per status packet), overload=ID@T, unplug=ID@T
    /// (T seconds after torque first goes on)
    #[arg(long, value_name = "SPEC", default_value = "")]
    pub faults: String,
    /// Servo IDs of finger 1 and finger 2
    #[arg(long, value_name = "A,B", value_delimiter = ',', default_value = "1,2")]
    pub ids: Vec<u8>,
    /// Simulated seconds per wall-clock second
    #[arg(long, default_value_t = 1.0, value_name = "X")]
    pub speed: f64,
    /// Seconds from a drop (with the hand open) to the object's re-placement
    #[arg(long, default_value_t = 0.5, value_name = "S")]
    pub reset_delay: f64,
    /// Exact readings (no sensor noise)
    #[arg(long)]
    pub no_noise: bool,
    /// Simulator parameters (TOML) overriding the documented defaults
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

fn make_link(link: &Path, target: &Path) -> Result<()> {
    match std::fs::symlink_metadata(link) {
        Ok(m) if m.file_type().is_symlink() => std::fs::remove_file(link)
            .with_context(|| format!("replacing the old link {}", link.display()))?,
        Ok(_) => bail!(
            "--link {}: a file that is not a symlink is in the way",
            link.display()
        ),
        Err(_) => {}
    }
    std::os::unix::fs::symlink(target, link)
        .with_context(|| format!("creating the link {}", link.display()))
}

fn status_line(s: &Status) -> String {
    format!(
        "t {:7.1} s  object {:7}  spools {:+.3} {:+.3} rad  torques {:+.3} {:+.3} N·m  torque {}{}",
        s.sim_time,
        s.phase.as_str(),
        s.angles[0],
        s.angles[1],
        s.torques[0],
        s.torques[1],
        match s.torque_on {
            [true, true] => "on",
            [false, false] => "off",
            _ => "partly on",
        },
        if s.lag_s > 0.05 {
            format!("  (behind real time by {:.2} s)", s.lag_s)
        } else {
            String::new()
        }
    )
}

pub fn virtual_hand(args: &VirtualHandArgs) -> Exit {
    let sim = match &args.config {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig::default(),
    };
    let object = if args.object == "none" {
        None
    } else {
        let mut found = select_objects(&args.object)?;
        if found.len() != 1 {
            bail!(
                "--object {}: names {} objects; give exactly one",
                args.object,
                found.len()
            );
        }
        found.pop()
    };
    let [a, b] = args.ids[..] else {
        bail!("--ids: two servo IDs, e.g. 1,2");
    };
    let faults: FaultPlan = args
        .faults
        .parse()
        .map_err(|e: String| anyhow::anyhow!("--faults: {e}"))?;
    let stop = stop_flag()?;
    let name = object.as_ref().map(|o| o.name.clone());
    let mut cfg = VirtualHandConfig::new(object);
    cfg.ids = [a, b];
    cfg.sim = sim;
    cfg.seed = args.seed;
    cfg.faults = faults;
    cfg.speed = args.speed;
    cfg.noise = !args.no_noise;
    cfg.reset_delay = args.reset_delay;
    let model = cfg.model.name;
    let hand = VirtualHand::spawn(cfg).context("starting the virtual hand")?;
    let path = hand.path().to_path_buf();
    if let Some(link) = &args.link {
        make_link(link, &path)?;
    }
    let mut out = std::io::stdout();
    let tty = out.is_terminal();
    // Writes to a closed pipe are ignored: the hand keeps serving.
    let _ = writeln!(out, "port: {}", path.display());
    if let Some(link) = &args.link {
        let _ = writeln!(out, "link: {} -> {}", link.display(), path.display());
    }
    let _ = writeln!(
        out,
        "virtual hand: 2 × {model}, IDs {a} and {b}, any baud rate, {}; simulated at {}× real time; Ctrl-C stops",
        match &name {
            Some(n) => format!("object `{n}` between the fingers"),
            None => "no object".into(),
        },
        args.speed
    );
    let _ = out.flush();
    let mut last_status = Instant::now();
    while !stop.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50));
        let events = hand.take_events();
        if tty && !events.is_empty() {
            let _ = write!(out, "\r\x1b[2K");
        }
        for e in events {
            let _ = writeln!(out, "[{:8.2} s] {}", e.time, e.message);
        }
        if tty && last_status.elapsed() >= Duration::from_millis(200) {
            let _ = write!(out, "\r\x1b[2K{}", status_line(&hand.status()));
            last_status = Instant::now();
        }
        let _ = out.flush();
    }
    if tty {
        let _ = writeln!(out);
    }
    let s = hand.status();
    drop(hand);
    if let Some(link) = &args.link {
        let _ = std::fs::remove_file(link);
    }
    let _ = writeln!(
        out,
        "stopped after {:.1} s simulated; object re-placed {} times",
        s.sim_time, s.resets
    );
    Ok(0)
}

/// The serial port and the servos on it
#[derive(clap::Args, Debug, Clone)]
#[command(next_help_heading = "Hand (serial port and servos)")]
pub struct PortArgs {
    /// Serial port of the servos (U2D2: /dev/ttyUSB0; the virtual hand prints its /dev/pts/N)
    #[arg(long, value_name = "DEV")]
    pub port: PathBuf,
    /// Baud rate (the servos' factory setting is 57600)
    #[arg(long, default_value_t = 57600)]
    pub baud: u32,
    /// Servo IDs of finger 1 and finger 2
    #[arg(long, value_name = "A,B", value_delimiter = ',', default_value = "1,2")]
    pub ids: Vec<u8>,
    /// Servo model expected: xm430-w350, xm430-w210, mx64, mx106, or any (as found by ping)
    #[arg(long, default_value = "xm430-w350", value_name = "MODEL")]
    pub servo: String,
    /// Reply timeout per status packet (ms)
    #[arg(long, default_value_t = 50, value_name = "MS")]
    pub timeout_ms: u64,
    /// Retries of a lost or corrupt reply
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub retries: u32,
    /// Current limit written to the servos (address 38, in the model's units; default: keep)
    #[arg(long, value_name = "UNITS")]
    pub current_limit: Option<u16>,
}

/// How the hand grasps and moves
#[derive(clap::Args, Debug, Clone)]
#[command(next_help_heading = "Grasp and control loop")]
pub struct ControlArgs {
    /// Close each finger until its torque reaches this (N·m; 0.383 = 80 XM430 current counts,
    /// the real recordings' threshold)
    #[arg(long, default_value_t = 0.215 * 4.1 / 2.3, value_name = "NM")]
    pub load_threshold: f64,
    /// Never pull an actuator further while its torque is above this (N·m)
    #[arg(long, default_value_t = 1.2, value_name = "NM")]
    pub load_limit: f64,
    /// Closing speed of the goals (rad/s)
    #[arg(long, default_value_t = 0.8, value_name = "RAD_S")]
    pub close_speed: f64,
    /// Give up a grasp after this (s)
    #[arg(long, default_value_t = 4.0, value_name = "S")]
    pub close_timeout: f64,
    /// After the grasp, re-tighten for this long (s)
    #[arg(long, default_value_t = 1.5, value_name = "S")]
    pub retighten: f64,
    /// Then let the grasp settle for this long before the plan (s)
    #[arg(long, default_value_t = 1.5, value_name = "S")]
    pub settle: f64,
    /// Control rate (Hz; the paper's 10)
    #[arg(long, default_value_t = 10.0, value_name = "HZ")]
    pub rate: f64,
    /// Run the whole plan even when the loads fall away (default: a drop ends the episode)
    #[arg(long)]
    pub no_drop_detect: bool,
}

fn secs(s: f64, flag: &str) -> Result<Duration> {
    if !(s.is_finite() && s >= 0.0) {
        bail!("{flag} {s}: a number of seconds ≥ 0");
    }
    Ok(Duration::from_secs_f64(s))
}

impl ControlArgs {
    fn grasp(&self) -> Result<GraspConfig> {
        Ok(GraspConfig {
            load_threshold: self.load_threshold,
            close_speed: self.close_speed,
            timeout: secs(self.close_timeout, "--close-timeout")?,
            retighten: secs(self.retighten, "--retighten")?,
            settle: secs(self.settle, "--settle")?,
            ..GraspConfig::default()
        })
    }

    fn control(&self) -> Result<LoopConfig> {
        if !(self.rate.is_finite() && self.rate > 0.0 && self.rate <= 1000.0) {
            bail!("--rate {}: a rate in Hz, up to 1000", self.rate);
        }
        Ok(LoopConfig {
            period: Duration::from_secs_f64(1.0 / self.rate),
            safety: Safety {
                load_limit: self.load_limit,
                ..Safety::default()
            },
            drop: (!self.no_drop_detect).then(DropDetect::default),
        })
    }
}

fn servo_model(name: &str) -> Result<Option<ServoModel>> {
    Ok(Some(match name.to_ascii_lowercase().as_str() {
        "xm430-w350" | "xm430" => ServoModel::XM430_W350,
        "xm430-w210" => ServoModel::XM430_W210,
        "mx64" | "mx-64" => ServoModel::MX64_2,
        "mx106" | "mx-106" => ServoModel::MX106_2,
        "any" => return Ok(None),
        other => bail!("--servo {other}: expected xm430-w350, xm430-w210, mx64, mx106 or any"),
    }))
}

/// Opens the port and finds the servos (torque off until the session enables it).
fn connect(p: &PortArgs) -> Result<ServoHand<DxlBus>> {
    let [a, b] = p.ids[..] else {
        bail!("--ids: two servo IDs, e.g. 1,2");
    };
    let bus = DxlBus::open(
        &p.port,
        p.baud,
        BusConfig {
            timeout: Duration::from_millis(p.timeout_ms),
            retries: p.retries,
        },
    )?;
    let mut cfg = HandConfig::openhand([a, b]);
    cfg.model = servo_model(&p.servo)?;
    cfg.current_limit = p.current_limit;
    ServoHand::connect(bus, cfg)
        .with_context(|| format!("connecting to the hand on {}", p.port.display()))
}

fn plans(plan: &Option<PathBuf>, steps: Option<usize>, seed: u64) -> Result<PlanSource> {
    Ok(match plan {
        Some(p) => PlanSource::from_csv(p, steps)?,
        None => PlanSource::Random {
            steps: steps.unwrap_or(100),
            seed,
        },
    })
}

/// The error that ended a session, in words, with the hint the user needs.
fn describe(e: &SessionError) -> String {
    match e {
        SessionError::Interrupted => "interrupted (Ctrl-C)".into(),
        e => e.to_string(),
    }
}

/// Recognize the object in a hand live: grasp, run an action plan, stop when certain
#[derive(clap::Args, Debug, Clone)]
pub struct LiveArgs {
    #[command(flatten)]
    pub port: PortArgs,
    /// Model file (`proprio train`), trained on data in the hand's units (rad, N·m): simulated
    /// episodes or episodes from `proprio record`
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// Action plan: a CSV file (action_1, action_2 in rad per step) or a Parquet dataset (the
    /// actions of its episodes, e.g. `proprio simulate --plans 1`); the file's first plan.
    /// Default: random primitives of ±1° per step
    #[arg(long, value_name = "FILE")]
    pub plan: Option<PathBuf>,
    /// Stop once the vote's certainty reaches P (1 or more: run the whole plan)
    #[arg(long, default_value_t = 0.9, value_name = "P")]
    pub threshold: f64,
    /// ... but not before K windows have voted
    #[arg(long, default_value_t = 5, value_name = "K")]
    pub min_windows: usize,
    /// Actions of a random plan, or the most of a file's plan
    #[arg(long, value_name = "N")]
    pub steps: Option<usize>,
    /// Seed of the random plan
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Save the episode (Parquet, written atomically)
    #[arg(long, value_name = "FILE")]
    pub save: Option<PathBuf>,
    /// Label of the saved episode (the object really held, if known)
    #[arg(long, value_name = "NAME")]
    pub label: Option<String>,
    #[command(flatten)]
    pub control: ControlArgs,
}

/// Draws the live view: one block redrawn in place on a terminal.
struct LiveView {
    tty: bool,
    classes: Vec<String>,
    lines: usize,
    steps: usize,
    window: usize,
}

impl LiveView {
    fn show(&mut self, s: &LiveStep) {
        let mut out = std::io::stdout().lock();
        if !self.tty {
            let _ = match s.output {
                Some(o) => writeln!(
                    out,
                    "{},{},{:.6},{}",
                    s.step, self.classes[o.prediction], o.certainty, o.windows
                ),
                None => writeln!(out, "{},,,0", s.step),
            };
            let _ = out.flush();
            return;
        }
        let mut text = String::new();
        let head = match s.output {
            Some(o) => format!(
                "step {:4}/{}  windows {:4}  prediction \x1b[1m{}\x1b[0m  certainty {:.3}",
                s.step, self.steps, o.windows, self.classes[o.prediction], o.certainty
            ),
            None => format!(
                "step {:4}/{}  collecting the first window: {}/{} states",
                s.step,
                self.steps,
                s.step + 1,
                self.window
            ),
        };
        text.push_str(&head);
        text.push('\n');
        let n = s.state.angles.len();
        let deg = |v: f64| format!("{:+.0}°", v.to_degrees());
        text.push_str(&format!(
            "  angles {} rad   torques {} N·m   action {}\n",
            s.state
                .angles
                .iter()
                .map(|a| format!("{a:+.3}"))
                .collect::<Vec<_>>()
                .join(" "),
            s.state
                .torques
                .iter()
                .map(|a| format!("{a:+.3}"))
                .collect::<Vec<_>>()
                .join(" "),
            s.row[2 * n..]
                .iter()
                .map(|&a| deg(a))
                .collect::<Vec<_>>()
                .join(" ")
        ));
        let width = self.classes.iter().map(|c| c.len()).max().unwrap_or(4);
        let best = s.output.map(|o| o.prediction);
        for (k, c) in self.classes.iter().enumerate() {
            let p = s.distribution.get(k).copied().unwrap_or(0.0);
            let filled = (p * 30.0).round() as usize;
            let bar = "█".repeat(filled.min(30)) + &"░".repeat(30 - filled.min(30));
            let mark = if best == Some(k) { "\x1b[1m" } else { "" };
            text.push_str(&format!("  {mark}{c:width$}\x1b[0m {bar} {p:.3}\n"));
        }
        if self.lines > 0 {
            let _ = write!(out, "\x1b[{}F", self.lines);
        }
        for line in text.lines() {
            let _ = writeln!(out, "\x1b[2K{line}");
        }
        self.lines = text.lines().count();
        let _ = out.flush();
    }
}

fn print_timing(t: &proprio_hand::TimingReport) {
    eprintln!("timing: {t}");
}

pub fn live(args: &LiveArgs) -> Exit {
    let bundle = Bundle::load(&args.model, &proprio_zoo::decoders())?;
    let rec = &bundle.recognizer;
    let plan = plans(&args.plan, args.steps, args.seed)?.plan(0);
    let opts = LiveOptions {
        grasp: args.control.grasp()?,
        control: args.control.control()?,
        threshold: (args.threshold < 1.0).then_some(args.threshold),
        min_windows: args.min_windows.max(1),
        label: args.label.clone(),
        ..LiveOptions::default()
    };
    if let Some(p) = &args.save {
        if p.extension().and_then(|e| e.to_str()) != Some("parquet") {
            bail!(
                "--save {}: the episode is saved as Parquet: name it .parquet",
                p.display()
            );
        }
    }
    let stop = stop_flag()?;
    let mut hand = connect(&args.port)?;
    let tty = std::io::stdout().is_terminal();
    eprintln!(
        "hand on {}: servos {:?} ({}); model: {} classes ({}), window {}; plan `{}` of {} steps at {} Hz",
        args.port.port.display(),
        args.port.ids,
        hand.models().iter().map(|m| m.name).collect::<Vec<_>>().join(", "),
        rec.classes.len(),
        rec.classes.join(", "),
        rec.window,
        plan.name,
        plan.actions.len(),
        args.control.rate
    );
    if plan.actions.len() + 1 < rec.window {
        eprintln!(
            "warning: the plan gives {} states, fewer than the model's window of {}: no prediction will come",
            plan.actions.len() + 1,
            rec.window
        );
    }
    eprintln!(
        "closing the hand to {:.3} N·m ...",
        opts.grasp.load_threshold
    );
    if !tty {
        println!("step,predicted,certainty,windows");
    }
    let mut view = LiveView {
        tty,
        classes: rec.classes.clone(),
        lines: 0,
        steps: plan.actions.len(),
        window: rec.window,
    };
    let mut first = true;
    let report = proprio_hand::run_live(&mut hand, rec, &plan, &opts, &stop, &mut |s| {
        if first {
            first = false;
            eprintln!("grasped; running the plan");
        }
        view.show(s)
    })?;
    if let Some(g) = &report.grasp {
        eprintln!(
            "grasp: {:.1} s, loads {} N·m",
            g.duration.as_secs_f64(),
            g.loads
                .iter()
                .map(|l| format!("{l:.3}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    match &report.last {
        Some(o) => eprintln!(
            "result: {} with certainty {:.3} after {} states ({} windows); ended: {}",
            rec.classes[o.prediction],
            o.certainty,
            report.episode.len(),
            o.windows,
            report.end.as_str()
        ),
        None => eprintln!(
            "result: no prediction ({} states, the window needs {}); ended: {}",
            report.episode.len(),
            rec.window,
            report.end.as_str()
        ),
    }
    if report.clipped > 0 {
        eprintln!(
            "safety: {} closing actions withheld at the load limit {} N·m",
            report.clipped, args.control.load_limit
        );
    }
    if report.timing.steps > 0 {
        print_timing(&report.timing);
    }
    if let Some(path) = &args.save {
        if report.episode.is_empty() {
            eprintln!("nothing to save: no state was recorded");
        } else {
            let ds = proprio_data::Dataset::new(report.channels.clone(), vec![report.episode])?;
            write_parquet(&ds, path).with_context(|| format!("saving {}", path.display()))?;
            eprintln!("saved the episode to {}", path.display());
        }
    }
    if let Some(e) = &report.release_error {
        eprintln!("error: opening the hand at the end failed: {e}");
    }
    match &report.error {
        None if report.release_error.is_none() => Ok(0),
        None => Ok(1),
        Some(SessionError::Interrupted) => {
            eprintln!("interrupted: the hand was opened and its torque switched off");
            Ok(EXIT_INTERRUPTED)
        }
        Some(e) => {
            eprintln!("error: {}", describe(e));
            eprintln!("the hand was released (torque off)");
            Ok(1)
        }
    }
}

/// Record labelled episodes: grasp, run a plan, release, wait for the reset; repeat
#[derive(clap::Args, Debug, Clone)]
pub struct RecordArgs {
    #[command(flatten)]
    pub port: PortArgs,
    /// The object in the hand (the episodes' label)
    #[arg(long, value_name = "NAME")]
    pub label: String,
    /// Episodes to record
    #[arg(long, value_name = "N")]
    pub episodes: usize,
    /// Dataset to append to (Parquet; created if missing, rewritten atomically after each episode)
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Action plans: CSV, or a Parquet dataset's episodes (episode k runs plan k mod count);
    /// default: random primitives
    #[arg(long, value_name = "FILE")]
    pub plan: Option<PathBuf>,
    /// Actions per episode (random plans; a file's plans are cut to it)
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub steps: usize,
    /// Seed of the random plans (episode k uses seed + k)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Wait this long for the reset before each grasp (s) instead of waiting for Enter
    /// (the virtual hand re-places the object by itself within about a second)
    #[arg(long, value_name = "S")]
    pub reset_wait: Option<f64>,
    /// Failed grasps tolerated per episode
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub grasp_attempts: usize,
    #[command(flatten)]
    pub control: ControlArgs,
}

pub fn record(args: &RecordArgs) -> Exit {
    if args.out.extension().and_then(|e| e.to_str()) != Some("parquet") {
        bail!(
            "--out {}: episodes are stored as Parquet: name it .parquet",
            args.out.display()
        );
    }
    let opts = RecordOptions {
        label: args.label.clone(),
        episodes: args.episodes,
        plans: plans(&args.plan, Some(args.steps), args.seed)?,
        grasp: args.control.grasp()?,
        control: args.control.control()?,
        grasp_attempts: args.grasp_attempts.max(1),
        release_timeout: Duration::from_secs(3),
        out: args.out.clone(),
    };
    let wait = args
        .reset_wait
        .map(|s| secs(s, "--reset-wait"))
        .transpose()?;
    if wait.is_none() && !std::io::stdin().is_terminal() {
        bail!("no terminal to press Enter on between episodes: give --reset-wait S");
    }
    let stop = stop_flag()?;
    let mut hand = connect(&args.port)?;
    // Enter is read on its own thread, so that Ctrl-C is noticed while waiting for it.
    let lines = wait.is_none().then(|| {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::stdin().lock().lines() {
                if tx.send(line.is_ok()).is_err() {
                    break;
                }
            }
        });
        rx
    });
    let n = args.episodes;
    let mut reset = |k: usize| -> Result<(), SessionError> {
        match (&wait, &lines) {
            (Some(d), _) => {
                if sleep_until(Instant::now() + *d, &stop) {
                    Ok(())
                } else {
                    Err(SessionError::Interrupted)
                }
            }
            (None, Some(rx)) => {
                println!(
                    "episode {}/{n}: put `{}` between the fingers and press Enter (Ctrl-C ends)",
                    k + 1,
                    args.label
                );
                loop {
                    if stop.load(Ordering::SeqCst) {
                        return Err(SessionError::Interrupted);
                    }
                    match rx.recv_timeout(Duration::from_millis(50)) {
                        Ok(_) => return Ok(()),
                        Err(mpsc::RecvTimeoutError::Timeout) => {}
                        Err(mpsc::RecvTimeoutError::Disconnected) => {
                            return Err(SessionError::Invalid(
                                "standard input closed while waiting for Enter".into(),
                            ))
                        }
                    }
                }
            }
            (None, None) => Ok(()),
        }
    };
    println!(
        "recording {n} episodes of `{}` into {} ({} steps each at {} Hz)",
        args.label,
        args.out.display(),
        args.steps,
        args.control.rate
    );
    let report = proprio_hand::record(&mut hand, &opts, &stop, &mut reset, &mut |e| match e {
        RecordEvent::Reset { index, attempt } => {
            if attempt == 0 {
                println!("episode {}/{n}: grasping", index + 1);
            } else {
                println!(
                    "episode {}/{n}: grasping again (attempt {})",
                    index + 1,
                    attempt + 1
                );
            }
        }
        RecordEvent::GraspFailed { index, error } => {
            println!("episode {}/{n}: {}", index + 1, describe(error));
        }
        RecordEvent::Step { .. } => {}
        RecordEvent::Saved {
            id,
            states,
            end,
            total,
            timing,
        } => {
            println!(
                "saved {id}: {states} states, ended: {}; the file has {total} episodes",
                end.as_str()
            );
            println!("  timing: {timing}");
        }
    })?;
    println!(
        "recorded {} episodes ({} failed grasps); {} holds {} episodes",
        report.recorded,
        report.failed_grasps,
        args.out.display(),
        report.total
    );
    if let Some(e) = &report.release_error {
        eprintln!("error: opening the hand failed: {e}");
    }
    Ok(match &report.error {
        None if report.release_error.is_none() => 0,
        None => 1,
        Some(SessionError::Interrupted) => {
            eprintln!(
                "interrupted: the hand was opened and its torque switched off; the {} episodes recorded are saved",
                report.recorded
            );
            EXIT_INTERRUPTED
        }
        Some(e) => {
            eprintln!("error: {}", describe(e));
            eprintln!(
                "the hand was released (torque off); the {} episodes recorded are saved",
                report.recorded
            );
            if report.end == EndReason::NoGrasp {
                2
            } else {
                1
            }
        }
    })
}

/// Ends a hand command: `Ok(0)` returns normally, another code exits with it (the hand is
/// released and dropped by then).
pub fn finish(r: Exit) -> Result<()> {
    match r? {
        0 => Ok(()),
        code => {
            let _ = std::io::stdout().flush();
            std::process::exit(code as i32)
        }
    }
}
