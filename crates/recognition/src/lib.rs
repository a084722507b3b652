//! The recognition pipeline of the paper, on top of `proprio-data` and `proprio-models`.
//!
//! | paper | here |
//! | --- | --- |
//! | §II-B zero-referencing, optimized low-pass filter | [`preprocess`], [`filter`] |
//! | §II-C windows `S_w`, training set `P` | [`pipeline::train`], [`Recognizer::windows`] |
//! | eq. 6 majority vote | [`MajorityVote`] |
//! | §IV-E real-time recognition | [`StreamingRecognizer`] |
//! | success rates, confusion matrix | [`evaluate`](evaluate::evaluate), [`metrics`] |
//! | cross-validation by plan | [`cv`] |
//! | the trained model as one file | [`Bundle`] |
//! | not in the paper: a calibrated certainty, stopping early, unknown objects | [`calibration`], [`certainty`], [`cv::open_set`] |

pub mod bundle;
pub mod calibration;
pub mod certainty;
pub mod cv;
pub mod distance;
mod error;
pub mod evaluate;
pub mod filter;
pub mod metrics;
pub mod pipeline;
pub mod preprocess;
mod stream;
mod vote;

pub use bundle::{Bundle, Decoder, Source};
pub use calibration::{train_calibrated, CalibrationSplit, VoteCalibrator};
pub use certainty::{early_curve, CalibrationReport, EarlyReport, StopRule, VoteTrace};
pub use error::{Fix, RecognitionError};
pub use evaluate::{episode_scores, evaluate, EpisodeScores, Evaluation};
pub use filter::LowPass;
pub use pipeline::{train, ClassWeight, PipelineConfig, Recognizer, TrainSummary};
pub use preprocess::{FeatureSet, FilterChoice, Preprocessor, Reference, WindowFeatures};
pub use stream::{StepOutput, StreamingRecognizer};
pub use vote::MajorityVote;
