//! Command-line arguments shared by several commands.

use clap::Args;
use proprio_data::io::{CsvColumns, Format, ReadOptions};
use proprio_recognition::calibration::CALIBRATION_HELD_OUT;
use proprio_recognition::{
    CalibrationSplit, ClassWeight, FeatureSet, FilterChoice, PipelineConfig, Reference, StopRule,
    WindowFeatures,
};

/// How to read a data file. The reader is chosen by extension (.csv, .csv.gz, .ts, .parquet).
#[derive(Args, Debug, Clone, Default)]
#[command(next_help_heading = "Data columns (CSV, and Parquet without proprio metadata)")]
pub struct DataArgs {
    /// Reader to use instead of the one the extension implies
    #[arg(long, value_name = "csv|ts|parquet")]
    pub format: Option<Format>,
    /// Column holding the episode id (rows of one episode share it)
    #[arg(long, value_name = "COL")]
    pub episode_col: Option<String>,
    /// Column holding the object label
    #[arg(long, value_name = "COL")]
    pub label_col: Option<String>,
    /// Actuator angle (position) columns
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub angle_cols: Vec<String>,
    /// Actuator torque (load, current) columns
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub torque_cols: Vec<String>,
    /// Action columns (commanded change at each step)
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub action_cols: Vec<String>,
    /// Generic signal columns
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub signal_cols: Vec<String>,
    /// Column constant within an episode to keep as metadata, e.g. `plan` (repeatable)
    #[arg(long = "group-col", value_name = "COL")]
    pub group_cols: Vec<String>,
    /// Numeric column ordering the steps of an episode (default: file order)
    #[arg(long, value_name = "COL")]
    pub order_col: Option<String>,
}

impl DataArgs {
    pub fn columns(&self) -> CsvColumns {
        CsvColumns {
            episode: self.episode_col.clone(),
            label: self.label_col.clone(),
            angles: self.angle_cols.clone(),
            torques: self.torque_cols.clone(),
            actions: self.action_cols.clone(),
            signals: self.signal_cols.clone(),
            truth: Vec::new(),
            groups: self.group_cols.clone(),
            order: self.order_col.clone(),
        }
    }

    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            format: self.format,
            columns: self.columns(),
        }
    }

    /// Whether any channel column flag was given.
    pub fn has_channels(&self) -> bool {
        !(self.angle_cols.is_empty()
            && self.torque_cols.is_empty()
            && self.action_cols.is_empty()
            && self.signal_cols.is_empty())
    }
}

/// Preprocessing and windows (paper §II-B, §II-C).
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Preprocessing and windows")]
pub struct PipelineArgs {
    /// Feature channels by role: a comma list of angles, torques, actions, signal; or `all`
    #[arg(long, default_value_t = PipelineConfig::default().features, value_name = "ROLES")]
    pub features: FeatureSet,
    /// Zero-referencing: subtract each episode's first state (`first`) or not (`none`)
    #[arg(long, default_value_t = PipelineConfig::default().reference, value_name = "first|none")]
    pub reference: Reference,
    /// Zero-phase Butterworth low-pass: `none`, `auto` (chosen by validation) or a cutoff in Hz
    #[arg(long, default_value_t = PipelineConfig::default().filter, value_name = "none|auto|HZ")]
    pub filter: FilterChoice,
    /// Order of a fixed-cutoff filter
    #[arg(long, default_value_t = PipelineConfig::default().filter_order, value_name = "N")]
    pub filter_order: usize,
    /// Sample rate of the recordings in Hz
    #[arg(long, default_value_t = PipelineConfig::default().rate_hz, value_name = "HZ")]
    pub rate: f64,
    /// Window length w (states per window)
    #[arg(long, default_value_t = PipelineConfig::default().window, value_name = "W")]
    pub window: usize,
    /// Step between training windows
    #[arg(long, default_value_t = PipelineConfig::default().stride, value_name = "S")]
    pub stride: usize,
    /// What a classifier sees of a window: the states (`raw`, the paper's), 13 statistics of
    /// each channel and of its first difference (`stats`), or both (`raw+stats`)
    #[arg(long, default_value_t = PipelineConfig::default().window_features, value_name = "raw|stats|raw+stats")]
    pub window_features: WindowFeatures,
    /// Class weights for imbalanced data
    #[arg(long, default_value_t = PipelineConfig::default().class_weight, value_name = "none|balanced")]
    pub class_weight: ClassWeight,
    /// Seed of every random choice (same seed and data: same model)
    #[arg(long, default_value_t = PipelineConfig::default().seed)]
    pub seed: u64,
}

impl PipelineArgs {
    /// The pipeline's configuration of these flags.
    pub fn config(&self) -> PipelineConfig {
        PipelineConfig {
            features: self.features.clone(),
            reference: self.reference,
            filter: self.filter,
            filter_order: self.filter_order,
            rate_hz: self.rate,
            window: self.window,
            stride: self.stride,
            class_weight: self.class_weight,
            window_features: self.window_features,
            seed: self.seed,
        }
    }
}

/// The vote's calibrator (fitted while training).
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Certainty")]
pub struct CalibrationArgs {
    /// Fraction of the training episodes (of the groups, with --group-col) held out to
    /// calibrate the vote's certainty; the model is then trained on all of them. 0: none
    #[arg(long, default_value_t = CALIBRATION_HELD_OUT, value_name = "F")]
    pub calibration_held_out: f64,
    /// K ≥ 2: hold out each of K parts of the training episodes (groups) in turn instead,
    /// so that every one calibrates (K more fits)
    #[arg(long, default_value_t = CalibrationSplit::default().folds, value_name = "K")]
    pub calibration_folds: usize,
}

impl CalibrationArgs {
    /// The split, holding out whole groups of `group` when given.
    pub fn split(&self, group: Option<&str>) -> CalibrationSplit {
        CalibrationSplit {
            fraction: self.calibration_held_out,
            group: group.map(str::to_string),
            folds: self.calibration_folds,
        }
    }
}

/// Where a network trains (`train`, `cv`) or a loaded one runs (`eval`, `recognize`, `live`).
#[derive(Args, Debug, Clone)]
pub struct DeviceArgs {
    /// Networks: device to train or run on: cpu, vulkan, vulkan:N (a build with the `vulkan`
    /// or `wgpu` feature); other models run on the cpu
    #[arg(long, default_value = "cpu", value_name = "DEV")]
    pub device: String,
}

/// Stopping early and answering `unknown`, on the (calibrated) certainty of the vote.
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Certainty")]
pub struct StopArgs {
    /// Stop an episode at the first step whose calibrated certainty reaches P (1: never)
    #[arg(long, value_name = "P")]
    pub stop_at: Option<f64>,
    /// ... but not before K windows have voted
    #[arg(long, default_value_t = StopRule::DEFAULT_MIN_WINDOWS, value_name = "K")]
    pub min_windows: usize,
    /// Answer `unknown` while the calibrated certainty is below P
    #[arg(long, value_name = "P")]
    pub reject_below: Option<f64>,
}

impl StopArgs {
    pub fn rule(&self) -> Result<StopRule, proprio_recognition::RecognitionError> {
        StopRule::new(self.stop_at, self.min_windows, self.reject_below)
    }
}

/// How `eval` and `cv` report the vote's certainty.
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Certainty")]
pub struct CertaintyReportArgs {
    /// The accuracy–earliness curve stops no episode before K windows
    #[arg(long, default_value_t = StopRule::DEFAULT_MIN_WINDOWS, value_name = "K")]
    pub min_windows: usize,
    /// Write the reliability diagram (reliability.png) and the accuracy–earliness curve
    /// (early.png) into DIR
    #[arg(long, value_name = "DIR")]
    pub plots: Option<std::path::PathBuf>,
}

impl CertaintyReportArgs {
    /// Checks `--min-windows` as a stop would.
    pub fn check(&self) -> Result<(), proprio_recognition::RecognitionError> {
        StopRule::new(None, self.min_windows, None).map(|_| ())
    }
}

/// The flag of a library setting (a [`PipelineConfig`] field, a model hyper-parameter or an
/// argument such as `vote_windows`), for messages.
pub fn flag(field: &str) -> String {
    match field {
        "rate_hz" => "--rate".into(),
        "learning_rate" => "--lr".into(),
        f => format!("--{}", f.replace('_', "-")),
    }
}

/// An error as `{:#}` prints it, with the library's settings named by their flags:
/// `window_features = stats: ...; use augment = none` reads
/// `--window-features stats: ...; use --augment none`.
pub fn render_error(e: &anyhow::Error) -> String {
    use proprio_recognition::RecognitionError;
    let parts: Vec<String> = e
        .chain()
        .map(|c| match c.downcast_ref::<RecognitionError>() {
            Some(RecognitionError::Setting {
                field,
                value,
                message,
                fix,
            }) => {
                let fix = fix
                    .as_ref()
                    .map(|f| format!("; use {} {}", flag(f.field), f.value))
                    .unwrap_or_default();
                format!("{} {value}: {message}{fix}", flag(field))
            }
            _ => c.to_string(),
        })
        .collect();
    parts.join(": ")
}
