//! Readers and writers: every format loads into the one [`crate::Dataset`] model, so that the
//! rest of proprio never cares where a recording came from.
//!
//! * CSV, plain or gzip ([`read_csv`], [`read_csv_from`], and [`CsvStateStream`] for live
//!   row-by-row input): one row per step, columns named by [`CsvColumns`].
//! * UEA/UCR `.ts`, plain or gzip ([`read_ts`]): the public time-series classification
//!   benchmarks.
//! * Parquet ([`read_parquet`], [`write_parquet`]): the native, pandas-readable format, which
//!   restores a dataset exactly; Parquet tables from elsewhere are read like CSV.
//! * ROS 2 bags, MCAP storage ([`rosbag::read_bag`], behind the `rosbag` feature):
//!   `sensor_msgs/JointState` or the OpenHand node's `/gripper/pos` and `/gripper/load`.

mod assemble;
mod csv;
mod parquet;
#[cfg(feature = "rosbag")]
pub mod rosbag;
mod ts;

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use crate::{DataError, Dataset};

pub use self::csv::{read_csv, read_csv_from, CsvStateStream};
pub use self::parquet::{read_parquet, write_parquet, FORMAT_VERSION, METADATA_KEY};
#[cfg(feature = "rosbag")]
pub use self::rosbag::{is_bag, read_bag, BagOptions};
pub use self::ts::read_ts;

/// A file format that [`read_dataset`] understands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    Csv,
    Ts,
    Parquet,
}

impl Format {
    pub const ALL: [Format; 3] = [Format::Csv, Format::Ts, Format::Parquet];

    pub fn as_str(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Ts => "ts",
            Format::Parquet => "parquet",
        }
    }

    /// The format a file name implies: `.csv`, `.csv.gz`, `.ts`, `.ts.gz`, `.parquet` or `.pq`
    /// (case-insensitive).
    pub fn from_path(p: &Path) -> Option<Format> {
        let name = p.file_name()?.to_string_lossy().to_ascii_lowercase();
        if name.ends_with(".csv") || name.ends_with(".csv.gz") {
            Some(Format::Csv)
        } else if name.ends_with(".ts") || name.ends_with(".ts.gz") {
            Some(Format::Ts)
        } else if name.ends_with(".parquet") || name.ends_with(".pq") {
            Some(Format::Parquet)
        } else {
            None
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "csv" | "csv.gz" | "gz" => Ok(Format::Csv),
            "ts" => Ok(Format::Ts),
            "parquet" | "pq" => Ok(Format::Parquet),
            other => Err(format!(
                "unknown format `{other}`: expected csv, ts or parquet"
            )),
        }
    }
}

/// Which columns of a table (CSV, or Parquet from elsewhere) hold what. Channel columns become
/// channels in the order angles, torques, actions, signals, truth, each list in the order given.
#[derive(Clone, Debug, Default)]
pub struct CsvColumns {
    /// Episode id column; `None`: the whole file is one episode, named by the file stem.
    pub episode: Option<String>,
    /// Class label column (required to read a dataset); constant within an episode.
    pub label: Option<String>,
    pub angles: Vec<String>,
    pub torques: Vec<String>,
    pub actions: Vec<String>,
    pub signals: Vec<String>,
    /// Ground-truth columns (role `truth`: stored and written, never a feature), e.g. the
    /// commanded targets, object pose and time stamps that `proprio simulate --replay` needs.
    pub truth: Vec<String>,
    /// Columns constant within an episode (e.g. `plan`, `session`), kept in `Episode::meta`.
    pub groups: Vec<String>,
    /// Numeric column to sort steps by within an episode; `None`: file order.
    pub order: Option<String>,
}

/// How [`read_dataset`] reads a file.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// The format; `None`: from the file extension.
    pub format: Option<Format>,
    /// Column names for CSV and for Parquet files without proprio metadata.
    pub columns: CsvColumns,
}

/// Writes `bytes` to `path` through a temporary file in the same directory, renamed into place
/// only when complete, so that an error or a crash never leaves a half-written file under the
/// final name (the one home of this rule for whole-file writes; the Parquet writer streams into
/// its own temporary file).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DataError> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| DataError::io(dir, e))?;
    tmp.write_all(bytes).map_err(|e| DataError::io(path, e))?;
    tmp.as_file()
        .sync_all()
        .map_err(|e| DataError::io(path, e))?;
    tmp.persist(path)
        .map_err(|e| DataError::io(path, e.error))?;
    Ok(())
}

/// Runs a reader built on a third-party parser that panics on some corrupt input (the parquet
/// and mcap crates assert on inconsistent files), turning a panic into an error that names the
/// file and keeps the parser's message. The panic is not printed: a thread-local flag tells
/// the panic hook (installed once, delegating to the one before it otherwise) to stay quiet.
pub(crate) fn guard_panics<T>(
    path: &Path,
    format: &str,
    read: impl FnOnce() -> Result<T, DataError>,
) -> Result<T, DataError> {
    use std::cell::Cell;
    use std::panic::{self, AssertUnwindSafe};
    thread_local!(static GUARDED: Cell<bool> = const { Cell::new(false) });
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !GUARDED.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = GUARDED.with(|g| g.replace(true));
    // Unwind safety: on a panic, everything `read` built is dropped with the error.
    let result = panic::catch_unwind(AssertUnwindSafe(read));
    GUARDED.with(|g| g.set(was));
    result.unwrap_or_else(|payload| {
        let why = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".into());
        Err(DataError::at(
            path,
            None,
            None,
            format!("corrupt {format} file: its reader failed ({why})"),
        ))
    })
}

/// Reads a dataset in any supported format, chosen by `opts.format` or else by extension.
pub fn read_dataset(path: &Path, opts: &ReadOptions) -> Result<Dataset, DataError> {
    let format = match opts.format.or_else(|| Format::from_path(path)) {
        Some(f) => f,
        None => {
            return Err(DataError::at(
                path,
                None,
                None,
                "cannot tell the format from the file name (expected .csv, .csv.gz, .ts, .ts.gz, .parquet or .pq): name the format explicitly",
            ))
        }
    };
    match format {
        Format::Csv => read_csv(path, &opts.columns),
        Format::Ts => read_ts(path),
        Format::Parquet => read_parquet(path, &opts.columns),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_from_names_and_extensions() {
        assert_eq!(
            Format::from_path(Path::new("a/train.csv.gz")),
            Some(Format::Csv)
        );
        assert_eq!(Format::from_path(Path::new("x.CSV")), Some(Format::Csv));
        assert_eq!(Format::from_path(Path::new("B_TRAIN.ts")), Some(Format::Ts));
        assert_eq!(
            Format::from_path(Path::new("B_TRAIN.TS.gz")),
            Some(Format::Ts)
        );
        assert_eq!(
            Format::from_path(Path::new("d.parquet")),
            Some(Format::Parquet)
        );
        assert_eq!(Format::from_path(Path::new("d.pq")), Some(Format::Parquet));
        assert_eq!(Format::from_path(Path::new("d.json")), None);
        for f in Format::ALL {
            assert_eq!(f.to_string().parse::<Format>(), Ok(f));
        }
        assert!("xlsx".parse::<Format>().is_err());
        let e = read_dataset(Path::new("d.json"), &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("d.json"));
    }

    #[test]
    fn a_panicking_parser_is_an_error_naming_the_file() {
        let r: Result<(), DataError> =
            guard_panics(Path::new("d.parquet"), "Parquet", || panic!("bad dict"));
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains("d.parquet") && e.contains("corrupt Parquet file") && e.contains("bad dict"),
            "{e}"
        );
        // Errors and values pass through.
        assert_eq!(guard_panics(Path::new("x"), "MCAP", || Ok(3)).unwrap(), 3);
    }
}
