//! What the hand's commands share: the port and control flags, connecting to the servos, the
//! action plans, Ctrl-C handling and exit codes. The commands: `virtual-hand`
//! ([`crate::cmd_virtual`]), `live` ([`crate::cmd_live`]), `record` ([`crate::cmd_record`]);
//! ROS 2 bags for `convert` are [`crate::cmd_bag`]'s. The work is in `proprio-hand` and
//! `proprio-virtual`; these files parse arguments and print.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use proprio_hand::session::DropDetect;
use proprio_hand::{
    BusConfig, DxlBus, GraspProcedure, HandConfig, LoopConfig, PlanSource, Safety, ServoHand,
    ServoModel, SessionError,
};
use proprio_sim::plan::recorded_action_scale;
use proprio_sim::SimConfig;

/// Exit code of a session ended by Ctrl-C (128 + SIGINT), after the hand was released.
pub const EXIT_INTERRUPTED: u8 = 130;

/// A command's outcome: `Ok(code)` is the process exit code.
pub type Exit = Result<u8>;

/// A flag set by Ctrl-C (SIGINT), SIGTERM or SIGHUP: the loops poll it, release the hand and
/// return, so that the torque goes off before the process exits.
pub fn stop_flag() -> Result<Arc<AtomicBool>> {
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
    #[arg(long, default_value_t = BusConfig::DEFAULT.timeout.as_millis() as u64, value_name = "MS")]
    pub timeout_ms: u64,
    /// Retries of a lost or corrupt reply
    #[arg(long, default_value_t = BusConfig::DEFAULT.retries, value_name = "N")]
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
    #[arg(long, default_value_t = GraspProcedure::DEFAULT.load_threshold, value_name = "NM")]
    pub load_threshold: f64,
    /// Never pull an actuator further while its torque is above this (N·m)
    #[arg(long, default_value_t = Safety::DEFAULT.load_limit, value_name = "NM")]
    pub load_limit: f64,
    /// Closing speed of the goals (rad/s)
    #[arg(long, default_value_t = GraspProcedure::DEFAULT.close_speed, value_name = "RAD_S")]
    pub close_speed: f64,
    /// Give up a grasp after this (s)
    #[arg(long, default_value_t = GraspProcedure::DEFAULT.close_timeout, value_name = "S")]
    pub close_timeout: f64,
    /// After the grasp, re-tighten for this long (s)
    #[arg(long, default_value_t = GraspProcedure::DEFAULT.retighten_time, value_name = "S")]
    pub retighten: f64,
    /// Then let the grasp settle for this long before the plan (s)
    #[arg(long, default_value_t = GraspProcedure::DEFAULT.settle_time, value_name = "S")]
    pub settle: f64,
    /// Control rate (Hz; the paper's 10)
    #[arg(long, default_value_t = 1.0 / LoopConfig::DEFAULT.period.as_secs_f64(), value_name = "HZ")]
    pub rate: f64,
    /// Run the whole plan even when the loads fall away (default: a drop ends the episode)
    #[arg(long)]
    pub no_drop_detect: bool,
}

pub fn secs(s: f64, flag: &str) -> Result<Duration> {
    if !(s.is_finite() && s >= 0.0) {
        bail!("{flag} {s}: a number of seconds ≥ 0");
    }
    Ok(Duration::from_secs_f64(s))
}

impl ControlArgs {
    pub fn grasp(&self) -> Result<GraspProcedure> {
        let retighten = secs(self.retighten, "--retighten")?.as_secs_f64();
        let procedure = GraspProcedure {
            load_threshold: self.load_threshold,
            close_speed: self.close_speed,
            close_timeout: secs(self.close_timeout, "--close-timeout")?.as_secs_f64(),
            // the hand re-tightens for the whole time: when the object shifts is not known
            retighten_time: retighten,
            retighten_min_time: retighten,
            settle_time: secs(self.settle, "--settle")?.as_secs_f64(),
            ..GraspProcedure::DEFAULT
        };
        procedure.check().map_err(|e| {
            // the library names the procedure's fields; say which flag set it
            let mut msg = e.to_string();
            for (field, flag) in [
                ("grasp load_threshold =", "--load-threshold"),
                ("grasp close_speed =", "--close-speed"),
            ] {
                msg = msg.replace(field, flag);
            }
            anyhow::anyhow!(msg)
        })?;
        Ok(procedure)
    }

    pub fn control(&self) -> Result<LoopConfig> {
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
    if name.eq_ignore_ascii_case("any") {
        return Ok(None);
    }
    match ServoModel::from_name(name) {
        Some(m) => Ok(Some(m)),
        None => {
            let other = name.to_ascii_lowercase();
            bail!("--servo {other}: expected xm430-w350, xm430-w210, mx64, mx106 or any")
        }
    }
}

/// Opens the port and finds the servos (torque off until the session enables it).
pub fn connect(p: &PortArgs) -> Result<ServoHand<DxlBus>> {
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

/// `--plan FILE` (CSV or Parquet; an OpenHand recording's actions converted to radians as the
/// simulator's calibration says), else seeded random plans.
pub fn plans(plan: &Option<PathBuf>, steps: Option<usize>, seed: u64) -> Result<PlanSource> {
    Ok(match plan {
        Some(p) => {
            let rad_per_action = recorded_action_scale(&SimConfig::default());
            PlanSource::read(p, steps, rad_per_action)
                .map_err(|e| anyhow::anyhow!("action plan: {e}"))?
        }
        None => PlanSource::Seeded {
            steps: steps.unwrap_or(100),
            seed,
        },
    })
}

/// The error that ended a session, in words, with the hint the user needs.
pub fn describe(e: &SessionError) -> String {
    match e {
        SessionError::Interrupted => "interrupted (Ctrl-C)".into(),
        e => e.to_string(),
    }
}

/// Prints a loop's timing report (stderr).
pub fn print_timing(t: &proprio_hand::TimingReport) {
    eprintln!("timing: {t}");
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
