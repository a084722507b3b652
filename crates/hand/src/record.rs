//! The paper's collection loop (§IV-A): for each episode, grasp the object, run an action plan at
//! 10 Hz recording every state, release, and wait for the reset (the string re-places the object;
//! on the virtual hand it does so by itself), appending labelled episodes to a dataset.
//!
//! Safe to interrupt: after every finished episode the whole dataset is rewritten to the output
//! Parquet file atomically (a temporary file renamed into place), so an interruption, a fault or
//! a crash loses at most the episode in progress. An existing output file is read first and
//! appended to (its channels must be this hand's). A grasp that fails is retried after another
//! reset, up to `grasp_attempts` times per episode.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use proprio_data::io::{read_parquet, write_parquet, CsvColumns};
use proprio_data::plan::PlanSource;
use proprio_data::{Dataset, Episode};

use crate::hand::Hand;
use crate::session::{
    close_to_load, release, run_plan, session_channels, EndReason, Flow, GraspProcedure,
    LoopConfig, SessionError, TimingReport,
};

/// How to record.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    pub label: String,
    pub episodes: usize,
    /// Episode `k` runs `plans.plan(k)`: [`PlanSource::Seeded`] or [`PlanSource::Plans`]
    /// ([`PlanSource::Random`] has no generator here and is refused).
    pub plans: PlanSource,
    pub grasp: GraspProcedure,
    pub control: LoopConfig,
    /// Failed grasps tolerated per episode before giving up.
    pub grasp_attempts: usize,
    pub release_timeout: Duration,
    /// Parquet file the episodes are appended to.
    pub out: PathBuf,
}

/// What the recorder reports as it goes.
#[derive(Debug)]
pub enum RecordEvent<'a> {
    /// Waiting for the reset before episode `index` (attempt `attempt`).
    Reset { index: usize, attempt: usize },
    /// A grasp failed and will be retried.
    GraspFailed {
        index: usize,
        error: &'a SessionError,
    },
    /// A step of the episode being recorded.
    Step { index: usize, step: usize },
    /// An episode was saved: its id, states, why it ended, and the dataset's episode count.
    Saved {
        id: &'a str,
        states: usize,
        end: EndReason,
        total: usize,
        timing: &'a TimingReport,
    },
}

/// What a recording session did.
#[derive(Debug)]
pub struct RecordReport {
    /// Episodes recorded and saved by this session.
    pub recorded: usize,
    /// Episodes in the file now (with those it had before).
    pub total: usize,
    pub failed_grasps: usize,
    pub end: EndReason,
    /// The fault or interruption that ended it early, if any (the hand was released).
    pub error: Option<SessionError>,
    pub release_error: Option<crate::HandError>,
}

/// Reads an existing output file to append to, or starts an empty dataset with these channels.
fn open_dataset(out: &Path, channels: &[proprio_data::Channel]) -> Result<Dataset, SessionError> {
    if !out.exists() {
        return Ok(Dataset::with_classes(
            channels.to_vec(),
            Vec::new(),
            Vec::new(),
        )?);
    }
    let ds = read_parquet(out, &CsvColumns::default())?;
    if ds.channels != channels {
        let names = |c: &[proprio_data::Channel]| {
            c.iter()
                .map(|c| format!("{} ({})", c.name, c.role))
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(SessionError::Invalid(format!(
            "{} holds channels {}, but this hand records {}: write to another file",
            out.display(),
            names(&ds.channels),
            names(channels)
        )));
    }
    Ok(ds)
}

/// Fails early, not after the first episode, if the output's directory cannot be written.
fn check_writable(out: &Path) -> Result<(), SessionError> {
    let dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let probe = dir.join(format!(".proprio-record-{}.probe", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .and_then(|_| std::fs::remove_file(&probe))
        .map_err(|e| SessionError::Invalid(format!("cannot write to {}: {e}", dir.display())))
}

/// An id `label/NNNNN` not yet in the dataset.
fn next_id(ds: &Dataset, label: &str) -> String {
    let mut k = ds.episodes.iter().filter(|e| e.label == label).count();
    loop {
        let id = format!("{label}/{k:05}");
        if !ds.episodes.iter().any(|e| e.id == id) {
            return id;
        }
        k += 1;
    }
}

/// Records `opts.episodes` episodes. `reset` is called before every grasp attempt (the first
/// included) and returns when the object is in place (waits for Enter, or sleeps); it may
/// return `Err(Interrupted)`. The hand is released (open, torque off) after every episode and
/// on every way out.
pub fn record<H: Hand + ?Sized>(
    hand: &mut H,
    opts: &RecordOptions,
    stop: &AtomicBool,
    reset: &mut dyn FnMut(usize) -> Result<(), SessionError>,
    progress: &mut dyn FnMut(RecordEvent),
) -> Result<RecordReport, SessionError> {
    if opts.label.trim().is_empty() {
        return Err(SessionError::Invalid("the object label is empty".into()));
    }
    if opts.episodes > 0 && opts.plans.plan(0).is_none() {
        return Err(SessionError::Invalid(
            "no action plan: give plans, or seeded random plans (PlanSource::Seeded)".into(),
        ));
    }
    let channels = session_channels(hand.joint_names());
    let mut ds = open_dataset(&opts.out, &channels)?;
    check_writable(&opts.out)?;
    let mut report = RecordReport {
        recorded: 0,
        total: ds.len(),
        failed_grasps: 0,
        end: EndReason::PlanEnded,
        error: None,
        release_error: None,
    };
    let finish = |report: &mut RecordReport, end, error, hand: &mut H| {
        report.end = end;
        report.error = error;
        if let Err(e) = release(hand, &[], opts.release_timeout) {
            report.release_error.get_or_insert(e);
        }
    };
    'episodes: for index in 0..opts.episodes {
        let mut attempt = 0;
        let grasp = loop {
            progress(RecordEvent::Reset { index, attempt });
            if let Err(e) = reset(index).and_then(|_| {
                if stop.load(Ordering::SeqCst) {
                    Err(SessionError::Interrupted)
                } else {
                    Ok(())
                }
            }) {
                finish(&mut report, EndReason::Interrupted, Some(e), hand);
                break 'episodes;
            }
            match close_to_load(hand, &opts.grasp, &opts.control.safety, stop) {
                Ok(g) => break g,
                Err(e @ SessionError::NoGrasp { .. }) if attempt + 1 < opts.grasp_attempts => {
                    report.failed_grasps += 1;
                    progress(RecordEvent::GraspFailed { index, error: &e });
                    if let Err(e) = release(hand, &[], opts.release_timeout) {
                        finish(&mut report, EndReason::Fault, Some(e.into()), hand);
                        break 'episodes;
                    }
                    attempt += 1;
                }
                Err(e) => {
                    let end = match e {
                        SessionError::Interrupted => EndReason::Interrupted,
                        SessionError::NoGrasp { .. } => EndReason::NoGrasp,
                        _ => EndReason::Fault,
                    };
                    finish(&mut report, end, Some(e), hand);
                    break 'episodes;
                }
            }
        };
        let plan = opts
            .plans
            .plan(index)
            .expect("checked before the first episode");
        let run = run_plan(
            hand,
            &grasp,
            &plan.actions,
            &opts.control,
            stop,
            &mut |step, _, _| {
                progress(RecordEvent::Step { index, step });
                Flow::Continue
            },
        );
        // After a fault of the hand, only switch the torque off (see `live`).
        let open: &[f64] = if matches!(run.error, Some(SessionError::Hand(_))) {
            &[]
        } else {
            &grasp.open
        };
        let released = release(hand, open, opts.release_timeout);
        // Only whole episodes are kept: the plan ran out or the object dropped.
        if matches!(run.end, EndReason::PlanEnded | EndReason::Dropped) && !run.is_empty() {
            let id = next_id(&ds, &opts.label);
            let states = run.len();
            let ep = Episode::new(id.clone(), opts.label.clone(), run.n_channels, run.rows)
                .with_meta("end_reason", run.end.as_str())
                .with_meta("plan", plan.name.clone())
                .with_meta("failed_grasps", attempt.to_string())
                .with_meta("source", "proprio record");
            let mut next = ds.episodes.clone();
            next.push(ep);
            let mut classes = ds.classes.clone();
            if !classes.contains(&opts.label) {
                classes.push(opts.label.clone());
                classes.sort();
            }
            ds = Dataset::with_classes(ds.channels.clone(), classes, next)?;
            write_parquet(&ds, &opts.out)?;
            report.recorded += 1;
            report.total = ds.len();
            progress(RecordEvent::Saved {
                id: &id,
                states,
                end: run.end,
                total: ds.len(),
                timing: &run.timing,
            });
        }
        if let Err(e) = released {
            finish(&mut report, EndReason::Fault, Some(e.into()), hand);
            break;
        }
        if run.end == EndReason::Interrupted || run.error.is_some() {
            finish(&mut report, run.end, run.error, hand);
            break;
        }
    }
    if report.error.is_none() && stop.load(Ordering::SeqCst) && report.recorded < opts.episodes {
        report.end = EndReason::Interrupted;
        report.error = Some(SessionError::Interrupted);
    }
    Ok(report)
}
