use proprio_data::DataError;
use proprio_models::ModelError;

/// Why recognition could not go on; every message says what to fix.
#[derive(Debug, thiserror::Error)]
pub enum RecognitionError {
    /// An option or configuration value is invalid.
    #[error("{0}")]
    Config(String),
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
