//! Live recognition on a hand (paper §IV-E, on hardware): grasp, run an action plan at 10 Hz,
//! feed every state to the [`StreamingRecognizer`], stop once the majority vote is certain
//! enough (or the plan ends, the object drops, Ctrl-C, a fault), open the hand, and report the
//! episode, the last prediction and the loop's timing. "Certain" is the model's calibrated
//! certainty when its file has a calibrator, the raw vote share otherwise ([`StopRule`]).
//!
//! [`StreamingRecognizer`]: proprio_recognition::StreamingRecognizer
//!
//! The hand gives angles (rad), torques (N·m) and the applied actions (rad per step); the
//! model's channels are fed from them by name, or else by role and order (see
//! [`map_channels`]): a model trained on simulated episodes (`proprio simulate`) or on episodes
//! recorded from the hand (`proprio record`) has those units. Models trained on other units
//! (the OpenHand CSV recordings' normalised positions and raw loads) would need converting.

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use proprio_data::plan::ActionPlan;
use proprio_data::{Channel, Episode};
use proprio_recognition::{Recognizer, StepOutput, StopRule};

use crate::hand::{Hand, HandState};
use crate::session::{
    close_to_load, map_channels, release, run_plan, session_channels, EndReason, Flow, Grasp,
    GraspProcedure, LoopConfig, SessionError, TimingReport,
};

/// How to run a live session.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    pub grasp: GraspProcedure,
    pub control: LoopConfig,
    /// Stop once the vote's (calibrated) certainty reaches this (`None`: run the whole plan).
    pub threshold: Option<f64>,
    /// ... after at least this many windows voted.
    pub min_windows: usize,
    /// Answer `unknown` when the last certainty is below this.
    pub reject_below: Option<f64>,
    /// Label of the saved episode (the true object, if known; default `unknown`).
    pub label: Option<String>,
    /// How long opening the hand may take before the torque goes off anyway.
    pub release_timeout: Duration,
}

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions {
            grasp: GraspProcedure::default(),
            control: LoopConfig::default(),
            threshold: Some(0.9),
            min_windows: StopRule::DEFAULT_MIN_WINDOWS,
            reject_below: None,
            label: None,
            release_timeout: Duration::from_secs(3),
        }
    }
}

/// One step, as the live view shows it.
#[derive(Debug)]
pub struct LiveStep<'a> {
    pub step: usize,
    pub state: &'a HandState,
    /// The session row: angles, torques, actions.
    pub row: &'a [f64],
    /// The recognizer's output, once a whole window has arrived.
    pub output: Option<&'a StepOutput>,
    /// Per-class certainty of the vote so far (sums of probabilities over windows).
    pub distribution: Vec<f64>,
}

/// What a live session did.
#[derive(Debug)]
pub struct LiveReport {
    /// The recorded episode (channels: [`LiveReport::channels`]); meta `end_reason`, `plan`,
    /// `predicted`, `certainty`, `source`.
    pub episode: Episode,
    pub channels: Vec<Channel>,
    pub grasp: Option<Grasp>,
    /// The recognizer's last output.
    pub last: Option<StepOutput>,
    /// Its answer: the predicted class, or `unknown` below [`LiveOptions::reject_below`].
    pub answer: Option<String>,
    pub end: EndReason,
    /// The fault that ended the session, if one did (the hand was released: torque off).
    pub error: Option<SessionError>,
    /// A failure to open the hand or switch the torque off at the end.
    pub release_error: Option<crate::HandError>,
    pub timing: TimingReport,
    /// Closing actions withheld at the load limit.
    pub clipped: usize,
}

/// Runs one live session. Errors before the hand moves (the model cannot read this hand's
/// channels) are returned as `Err`; everything after the torque went on ends in the report,
/// with the hand released (opened, torque off).
pub fn run_live<H: Hand + ?Sized>(
    hand: &mut H,
    rec: &Recognizer,
    plan: &ActionPlan,
    opts: &LiveOptions,
    stop: &AtomicBool,
    view: &mut dyn FnMut(&LiveStep),
) -> Result<LiveReport, SessionError> {
    let channels = session_channels(hand.joint_names());
    let map = map_channels(&rec.preprocessor.channels, &channels)?;
    let label = opts.label.clone().unwrap_or_else(|| "unknown".into());
    let mut report = LiveReport {
        episode: Episode::new("live", label, channels.len(), Vec::new()),
        channels,
        grasp: None,
        last: None,
        answer: None,
        end: EndReason::NoGrasp,
        error: None,
        release_error: None,
        timing: TimingReport::default(),
        clipped: 0,
    };
    let grasp = match close_to_load(hand, &opts.grasp, &opts.control.safety, stop) {
        Ok(g) => g,
        Err(e) => {
            report.end = match e {
                SessionError::Interrupted => EndReason::Interrupted,
                SessionError::NoGrasp { .. } => EndReason::NoGrasp,
                _ => EndReason::Fault,
            };
            report.error = Some(e);
            report.release_error = release(hand, &[], opts.release_timeout).err();
            return Ok(report);
        }
    };
    let rule = StopRule {
        stop_at: opts.threshold,
        min_windows: opts.min_windows,
        reject_below: opts.reject_below,
    };
    let mut stream = rec.stream();
    let mut last: Option<StepOutput> = None;
    let mut stream_error = None;
    let mut input = vec![0.0; map.len()];
    let run = run_plan(
        hand,
        &grasp,
        &plan.actions,
        &opts.control,
        stop,
        &mut |step, state, row| {
            for (x, &i) in input.iter_mut().zip(&map) {
                *x = row[i];
            }
            let out = match stream.push(&input) {
                Ok(o) => o,
                Err(e) => {
                    stream_error = Some(SessionError::Invalid(e.to_string()));
                    return Flow::Stop(EndReason::Fault);
                }
            };
            view(&LiveStep {
                step,
                state,
                row,
                output: out.as_ref(),
                distribution: stream.vote().distribution(),
            });
            let certain = out
                .as_ref()
                .is_some_and(|o| rule.stops(o.decision_certainty(), o.windows));
            if out.is_some() {
                last = out;
            }
            if certain {
                Flow::Stop(EndReason::Certain)
            } else {
                Flow::Continue
            }
        },
    );
    // After a fault of the hand, only switch the torque off (it already is): moving a hand
    // that lost a servo or reports a hardware error is not safe.
    let open: &[f64] = if matches!(run.error, Some(SessionError::Hand(_))) {
        &[]
    } else {
        &grasp.open
    };
    report.release_error = release(hand, open, opts.release_timeout).err();
    report.end = run.end;
    report.error = run.error.or(stream_error).or_else(|| {
        // Ctrl-C ends the loop without an error of the hand; the caller still needs to know.
        (run.end == EndReason::Interrupted).then_some(SessionError::Interrupted)
    });
    report.timing = run.timing;
    report.clipped = run.clipped;
    let mut ep = Episode::new(
        "live",
        report.episode.label.clone(),
        run.n_channels,
        run.rows,
    )
    .with_meta("end_reason", run.end.as_str())
    .with_meta("plan", plan.name.clone())
    .with_meta("source", "proprio live");
    if let Some(o) = &last {
        ep = ep
            .with_meta("predicted", rec.classes[o.prediction].clone())
            .with_meta("certainty", format!("{:.6}", o.certainty));
        if let Some(c) = o.calibrated {
            ep = ep.with_meta("calibrated", format!("{c:.6}"));
        }
        report.answer = Some(if rule.rejects(o.decision_certainty()) {
            "unknown".into()
        } else {
            rec.classes[o.prediction].clone()
        });
    }
    report.episode = ep;
    report.last = last;
    report.grasp = Some(grasp);
    Ok(report)
}
