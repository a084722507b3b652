//! `proprio live`: recognition on a hand (grasp, run an action plan, stop when certain), with
//! the live view; the loop is `proprio_hand::run_live`.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use anyhow::{bail, Context};
use proprio_data::io::write_parquet;
use proprio_hand::live::LiveStep;
use proprio_hand::{LiveOptions, SessionError};
use proprio_recognition::StopRule;

use crate::args::DeviceArgs;
use crate::cmd_hand::{
    connect, describe, plans, print_timing, stop_flag, ControlArgs, Exit, PortArgs,
    EXIT_INTERRUPTED,
};
use crate::common::load_model;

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
    /// Stop at the first step whose calibrated certainty reaches P (1: run the whole plan;
    /// `--threshold` is its former name). Models without a calibrator use the raw vote share
    #[arg(long, visible_alias = "threshold", default_value_t = LiveOptions::default().threshold.unwrap_or(1.0), value_name = "P")]
    pub stop_at: f64,
    /// ... but not before K windows have voted
    #[arg(long, default_value_t = LiveOptions::default().min_windows, value_name = "K")]
    pub min_windows: usize,
    /// Answer `unknown` when the calibrated certainty at the end is below P
    #[arg(long, value_name = "P")]
    pub reject_below: Option<f64>,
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
    pub device: DeviceArgs,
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
                // the calibrated certainty last (empty without a calibrator)
                Some(o) => writeln!(
                    out,
                    "{},{},{:.6},{},{}",
                    s.step,
                    self.classes[o.prediction],
                    o.certainty,
                    o.windows,
                    o.calibrated.map(|c| format!("{c:.6}")).unwrap_or_default()
                ),
                None => writeln!(out, "{},,,0,", s.step),
            };
            let _ = out.flush();
            return;
        }
        let mut text = String::new();
        let head = match s.output {
            Some(o) => format!(
                "step {:4}/{}  windows {:4}  prediction \x1b[1m{}\x1b[0m  certainty {:.3}{}",
                s.step,
                self.steps,
                o.windows,
                self.classes[o.prediction],
                o.certainty,
                o.calibrated
                    .map(|c| format!(" (calibrated {c:.3})"))
                    .unwrap_or_default()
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

pub fn live(args: &LiveArgs) -> Exit {
    let bundle = load_model(&args.model, &args.device)?;
    let rec = &bundle.recognizer;
    let plan = plans(&args.plan, args.steps, args.seed)?
        .plan(0)
        .context("no action plan")?;
    let rule = StopRule::new(Some(args.stop_at), args.min_windows, args.reject_below)?;
    if let Some(note) = bundle.calibration_note() {
        eprintln!("note: {note}");
    }
    let opts = LiveOptions {
        grasp: args.control.grasp()?,
        control: args.control.control()?,
        threshold: rule.stop_at.filter(|&p| p < 1.0),
        min_windows: rule.min_windows,
        reject_below: rule.reject_below,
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
        println!("step,predicted,certainty,windows,calibrated");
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
    let kind = if rec.calibrator.is_some() {
        "calibrated certainty"
    } else {
        "certainty (raw vote share)"
    };
    match &report.last {
        Some(o) => {
            eprintln!(
                "result: {} with certainty {:.3}{} after {} states ({} windows); ended: {}",
                report.answer.as_deref().unwrap_or("-"),
                o.certainty,
                o.calibrated
                    .map(|c| format!(" (calibrated {c:.3})"))
                    .unwrap_or_default(),
                report.episode.len(),
                o.windows,
                report.end.as_str()
            );
            if report.end == proprio_hand::EndReason::Certain {
                eprintln!(
                    "stopped early at step {}: {kind} {:.3} ≥ --stop-at {} after {} windows (≥ --min-windows {})",
                    o.step,
                    o.decision_certainty(),
                    args.stop_at,
                    o.windows,
                    args.min_windows
                );
            }
            if report.answer.as_deref() == Some("unknown") {
                eprintln!(
                    "unknown object: {kind} {:.3} < --reject-below {} (the vote's best guess: {})",
                    o.decision_certainty(),
                    args.reject_below.unwrap_or(0.0),
                    rec.classes[o.prediction]
                );
            }
        }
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
