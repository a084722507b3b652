use std::fmt;

use proprio_data::DataError;
use proprio_models::ModelError;

/// Why recognition could not go on; every message says what to fix.
#[derive(Debug, thiserror::Error)]
pub enum RecognitionError {
    /// A setting is invalid, or does not fit another. It names the [`PipelineConfig`] field
    /// (or the function argument) in the library's words; the CLI maps fields to its flags.
    ///
    /// [`PipelineConfig`]: crate::PipelineConfig
    #[error("{field} = {value}: {message}{}", Fix::suffix(.fix))]
    Setting {
        field: &'static str,
        value: String,
        message: String,
        /// Another value that would work, when there is one.
        fix: Option<Fix>,
    },
    /// The data do not fit what was asked (no windows, unknown label, missing channel...).
    #[error("{0}")]
    Mismatch(String),
    #[error(transparent)]
    Data(#[from] DataError),
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A model bundle file is unreadable.
    #[error("{path}: {message}")]
    Bundle { path: String, message: String },
}

/// A setting that would lift a [`RecognitionError::Setting`]: `field = value`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fix {
    pub field: &'static str,
    pub value: String,
}

impl Fix {
    pub fn new(field: &'static str, value: impl fmt::Display) -> Self {
        Fix {
            field,
            value: value.to_string(),
        }
    }

    fn suffix(fix: &Option<Fix>) -> String {
        match fix {
            Some(f) => format!("; use {} = {}", f.field, f.value),
            None => String::new(),
        }
    }
}

impl RecognitionError {
    /// An invalid `field = value`.
    pub fn setting(
        field: &'static str,
        value: impl fmt::Display,
        message: impl Into<String>,
    ) -> Self {
        RecognitionError::Setting {
            field,
            value: value.to_string(),
            message: message.into(),
            fix: None,
        }
    }

    /// The same error with a value that would work.
    pub fn with_fix(mut self, f: Fix) -> Self {
        if let RecognitionError::Setting { fix, .. } = &mut self {
            *fix = Some(f);
        }
        self
    }
}
