//! `proprio record`: labelled episodes collected on a hand into a Parquet dataset; the loop is
//! `proprio_hand::record`, this file waits for the resets and prints.

use std::io::{BufRead, IsTerminal};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::bail;
use proprio_hand::session::sleep_until;
use proprio_hand::{EndReason, RecordEvent, RecordOptions, SessionError};

use crate::cmd_hand::{
    connect, describe, plans, secs, stop_flag, ControlArgs, Exit, PortArgs, EXIT_INTERRUPTED,
};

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
