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

pub mod bundle;
pub mod cv;
mod error;
pub mod evaluate;
pub mod filter;
pub mod metrics;
pub mod pipeline;
pub mod preprocess;
mod stream;
mod vote;

pub use bundle::{Bundle, Decoder, Source};
pub use error::{Fix, RecognitionError};
pub use evaluate::{episode_scores, evaluate, EpisodeScores, Evaluation};
pub use filter::LowPass;
pub use pipeline::{train, ClassWeight, PipelineConfig, Recognizer, TrainSummary};
pub use preprocess::{FeatureSet, FilterChoice, Preprocessor, Reference, WindowFeatures};
pub use stream::{StepOutput, StreamingRecognizer};
pub use vote::MajorityVote;
