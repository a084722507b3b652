use std::path::PathBuf;

/// An error in input data, carrying where it happened so that the user can fix the file.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A problem at a known place of a file (line and column are 1-based where known).
    #[error("{}{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default(), column.as_ref().map(|c| format!(", column `{c}`")).unwrap_or_default())]
    At {
        path: PathBuf,
        line: Option<u64>,
        column: Option<String>,
        message: String,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A problem with the data as a whole (no file position applies).
    #[error("{0}")]
    Invalid(String),
}

impl DataError {
    pub fn at(
        path: impl Into<PathBuf>,
        line: Option<u64>,
        column: Option<&str>,
        message: impl Into<String>,
    ) -> Self {
        DataError::At {
            path: path.into(),
            line,
            column: column.map(str::to_string),
            message: message.into(),
        }
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DataError::Io {
            path: path.into(),
            source,
        }
    }
}
