//! Model bundles: one file holding the classifier, class names, input channels with their
//! roles, preprocessing, window length, the pipeline configuration and the classifier's
//! hyper-parameters that made it, and the format version.
//!
//! Layout (little-endian): magic `PROPRIO\x1a`, format version `u32`, CRC-32 of everything
//! after it `u32`, header length `u64`, header (JSON, readable with any tool), classifier
//! length `u64`, classifier bytes (their layout belongs to the model kind).

use std::path::Path;

use proprio_models::{Classifier, ModelError};
use serde::{Deserialize, Serialize};

use crate::calibration::VoteCalibrator;
use crate::pipeline::{PipelineConfig, Recognizer, TrainSummary};
use crate::preprocess::Preprocessor;
use crate::RecognitionError;

const MAGIC: &[u8; 8] = b"PROPRIO\x1a";
/// The bundle format this version of proprio writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Decodes the classifier bytes of one model kind; `None` when the kind is not its own.
pub type Decoder = fn(&str, &[u8]) -> Option<Result<Box<dyn Classifier>, ModelError>>;

/// Where the training data came from, so that evaluation can re-read files the same way.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Source {
    /// CSV episode column.
    pub episode_col: Option<String>,
    /// CSV label column.
    pub label_col: Option<String>,
    /// Free-form provenance (`reproduce` writes its unit here). Files of proprio before the
    /// pipeline was stored ([`Bundle::pipeline`]) kept their flags here as text.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub settings: Vec<(String, String)>,
}

#[derive(Serialize, Deserialize)]
struct Header {
    proprio_version: String,
    kind: String,
    classes: Vec<String>,
    window: usize,
    preprocessor: Preprocessor,
    source: Source,
    summary: TrainSummary,
    // Absent from files written before they were stored.
    #[serde(default)]
    pipeline: Option<PipelineConfig>,
    #[serde(default)]
    model: Option<serde_json::Value>,
    // Absent from files written before votes were calibrated, and when none was fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    calibrator: Option<VoteCalibrator>,
}

/// A recognizer with its provenance, as stored in a model file.
pub struct Bundle {
    pub recognizer: Recognizer,
    pub source: Source,
    pub summary: TrainSummary,
    /// The configuration the recognizer was trained with (`None` in files of older versions).
    pub pipeline: Option<PipelineConfig>,
    /// The classifier's hyper-parameters as its registry (`proprio-zoo`) serializes them.
    pub model: Option<serde_json::Value>,
}

impl Bundle {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let r = &self.recognizer;
        let header = Header {
            proprio_version: env!("CARGO_PKG_VERSION").to_string(),
            kind: r.classifier.kind().to_string(),
            classes: r.classes.clone(),
            window: r.window,
            preprocessor: r.preprocessor.clone(),
            source: self.source.clone(),
            summary: self.summary.clone(),
            pipeline: self.pipeline.clone(),
            model: self.model.clone(),
            calibrator: r.calibrator.clone(),
        };
        let header = serde_json::to_vec_pretty(&header).expect("header serializes");
        let payload = r.classifier.to_bytes();
        let mut body = Vec::with_capacity(16 + header.len() + payload.len());
        body.extend_from_slice(&(header.len() as u64).to_le_bytes());
        body.extend_from_slice(&header);
        body.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        body.extend_from_slice(&payload);
        let mut out = Vec::with_capacity(16 + body.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
        out.extend_from_slice(&body);
        out
    }

    /// Writes the bundle atomically: a temporary file beside `path`, renamed when complete.
    pub fn save(&self, path: &Path) -> Result<(), RecognitionError> {
        write_atomic(path, &self.to_bytes())
    }

    /// Reads a bundle; `decoders` turn classifier bytes into models, by kind.
    pub fn load(path: &Path, decoders: &[Decoder]) -> Result<Bundle, RecognitionError> {
        let bytes = std::fs::read(path).map_err(|e| RecognitionError::Bundle {
            path: path.display().to_string(),
            message: format!("cannot read model file: {e}"),
        })?;
        Self::from_bytes(&bytes, decoders).map_err(|message| RecognitionError::Bundle {
            path: path.display().to_string(),
            message,
        })
    }

    pub fn from_bytes(bytes: &[u8], decoders: &[Decoder]) -> Result<Bundle, String> {
        if bytes.len() < 16 || &bytes[..8] != MAGIC {
            return Err(
                "not a proprio model file (train one with `proprio train ... --out FILE`)".into(),
            );
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version != FORMAT_VERSION {
            return Err(format!(
                "model file format version {version}, but this proprio {} reads version {FORMAT_VERSION}: \
                 retrain the model with this version",
                env!("CARGO_PKG_VERSION")
            ));
        }
        let crc = u32::from_le_bytes(bytes[12..16].try_into().unwrap());
        let body = &bytes[16..];
        if crc32fast::hash(body) != crc {
            return Err(
                "the model file is corrupt (checksum mismatch): it was truncated or altered".into(),
            );
        }
        let mut rest = body;
        let header = take_block(&mut rest).ok_or("the model file is corrupt (header)")?;
        let payload = take_block(&mut rest).ok_or("the model file is corrupt (classifier)")?;
        let header: Header = serde_json::from_slice(header)
            .map_err(|e| format!("the model header is invalid: {e}"))?;
        let classifier = decoders
            .iter()
            .find_map(|d| d(&header.kind, payload))
            .ok_or_else(|| {
                format!(
                    "unknown model kind `{}` (this build of proprio cannot read it)",
                    header.kind
                )
            })?
            .map_err(|e| e.to_string())?;
        if classifier.n_classes() != header.classes.len() {
            return Err(
                "the model file is inconsistent: class count differs from the classifier's".into(),
            );
        }
        // The windows the preprocessing will make must be those the classifier was fitted on.
        let expected = (
            header.preprocessor.rows(header.window),
            header.preprocessor.n_channels(),
        );
        if classifier.input_shape() != expected {
            return Err(format!(
                "the model file is inconsistent: its preprocessing makes windows of {} × {} \
                 (rows × channels), but the classifier was fitted on {} × {}",
                expected.0,
                expected.1,
                classifier.input_shape().0,
                classifier.input_shape().1
            ));
        }
        Ok(Bundle {
            recognizer: Recognizer {
                classes: header.classes,
                preprocessor: header.preprocessor,
                window: header.window,
                classifier,
                calibrator: header.calibrator,
            },
            source: header.source,
            summary: header.summary,
            pipeline: header.pipeline,
            model: header.model,
        })
    }
}

impl Bundle {
    /// What to tell the user when the model has no calibrator: its certainties are the raw
    /// vote shares (eq. 6), which no stop or reject threshold should be read as a probability.
    pub fn calibration_note(&self) -> Option<String> {
        self.recognizer.calibrator.is_none().then(|| {
            "this model file has no calibrator (written before proprio calibrated its votes, \
             or trained without held-out episodes): certainties are the raw vote shares; \
             retrain it to calibrate them"
                .to_string()
        })
    }
}

fn take_block<'a>(rest: &mut &'a [u8]) -> Option<&'a [u8]> {
    if rest.len() < 8 {
        return None;
    }
    let n = u64::from_le_bytes(rest[..8].try_into().unwrap()) as usize;
    let block = rest.get(8..8usize.checked_add(n)?)?;
    *rest = &rest[8 + n..];
    Some(block)
}

/// Writes `bytes` to `path` through a temporary file in the same directory, so that a crash
/// or an error never leaves a half-written file under the final name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RecognitionError> {
    proprio_data::io::write_atomic(path, bytes).map_err(|e| RecognitionError::Bundle {
        path: path.display().to_string(),
        message: format!("cannot write: {e}"),
    })
}
