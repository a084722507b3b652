//! Streaming recognition (paper §IV-E): states arrive one at a time; once `w` have arrived,
//! every new state gives a window, an inference and an updated majority vote.

use std::collections::VecDeque;

use proprio_data::Windows;
use proprio_models::argmax;

use crate::pipeline::Recognizer;
use crate::vote::MajorityVote;
use crate::RecognitionError;

/// The recognizer's output at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutput {
    /// Step index of the newest state (0 is the first state).
    pub step: usize,
    /// `Γ(S_w^(t))` of the newest window.
    pub probabilities: Vec<f64>,
    /// Majority-vote prediction over all windows so far.
    pub prediction: usize,
    /// Its certainty: top vote sum divided by the number of windows.
    pub certainty: f64,
    /// The certainty calibrated (with the model's calibrator).
    pub calibrated: Option<f64>,
    /// Number of windows voted so far.
    pub windows: usize,
}

impl StepOutput {
    /// The certainty a stop or a reject compares: calibrated when the model can.
    pub fn decision_certainty(&self) -> f64 {
        self.calibrated.unwrap_or(self.certainty)
    }
}

/// Feeds raw states (the model's channels, in its order) through the recognizer.
pub struct StreamingRecognizer<'a> {
    rec: &'a Recognizer,
    first: Option<Vec<f64>>,
    /// Prepared (referenced, standardized) states of the current window, oldest first.
    buffer: VecDeque<f64>,
    vote: MajorityVote,
    step: usize,
    max_windows: Option<usize>,
}

impl<'a> StreamingRecognizer<'a> {
    pub fn new(rec: &'a Recognizer) -> Self {
        StreamingRecognizer {
            rec,
            first: None,
            buffer: VecDeque::with_capacity(rec.window * rec.preprocessor.n_channels()),
            vote: MajorityVote::new(rec.n_classes()),
            step: 0,
            max_windows: None,
        }
    }

    /// Stops adding windows to the vote after `k` (the vote then stays fixed).
    pub fn vote_windows(mut self, k: Option<usize>) -> Self {
        self.max_windows = k;
        self
    }

    /// Takes the next state; returns the inference once a whole window has arrived.
    pub fn push(&mut self, state: &[f64]) -> Result<Option<StepOutput>, RecognitionError> {
        let pre = &self.rec.preprocessor;
        let c = pre.n_channels();
        if state.len() != c {
            return Err(RecognitionError::Mismatch(format!(
                "a state has {} values, the model reads {c} channels",
                state.len()
            )));
        }
        if let Some(bad) = state.iter().find(|v| !v.is_finite()) {
            return Err(RecognitionError::Mismatch(format!(
                "state {} has a non-finite value {bad}",
                self.step
            )));
        }
        let mut x = state.to_vec();
        let first = self.first.get_or_insert_with(|| state.to_vec());
        pre.reference_state(&mut x, first);
        pre.standardize(&mut x);
        let w = self.rec.window;
        if self.buffer.len() == w * c {
            self.buffer.drain(..c);
        }
        self.buffer.extend(x);
        let step = self.step;
        self.step += 1;
        if self.buffer.len() < w * c {
            return Ok(None);
        }
        let mut win = Windows::new(pre.rows(w), c);
        pre.window(self.buffer.make_contiguous(), &mut win.data);
        win.labels.push(0);
        win.episodes.push(0);
        win.starts.push(step + 1 - w);
        let p = self.rec.predict_proba(&win)?;
        if self.max_windows.is_none_or(|k| self.vote.count() < k) {
            self.vote.add(&p)?;
        }
        Ok(Some(StepOutput {
            step,
            prediction: self.vote.prediction().unwrap_or_else(|| argmax(&p)),
            certainty: self.vote.certainty(),
            calibrated: self.rec.calibrated(&self.vote),
            windows: self.vote.count(),
            probabilities: p,
        }))
    }

    pub fn vote(&self) -> &MajorityVote {
        &self.vote
    }
}
