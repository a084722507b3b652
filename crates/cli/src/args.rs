//! Command-line arguments shared by several commands.

use clap::Args;
use proprio_data::io::{CsvColumns, Format, ReadOptions};
use proprio_recognition::{
    ClassWeight, FeatureSet, FilterChoice, PipelineConfig, Reference, WindowFeatures,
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
