//! `proprio virtual-hand`: the OpenHand's two servos on a pseudo-terminal, moved by the physics
//! simulator (`proprio_virtual::VirtualHand`); this file parses arguments and prints.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use proprio_sim::{select_objects, SimConfig};
use proprio_virtual::virtual_hand::Status;
use proprio_virtual::{FaultPlan, VirtualHand, VirtualHandConfig};

use crate::cmd_hand::{stop_flag, Exit};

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
    /// (T simulated seconds after the first grasp, when the fingers took the object from the
    /// string: a fault never lands during the close; the client's re-tighten and settle take
    /// up to 3 s more, so T ≥ 3 lands in the plan)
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
