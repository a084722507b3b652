//! The report: tables (Markdown), long-format results (JSON and CSV, one row per measured
//! number), figures, provenance.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use proprio_zoo::ModelKind;
use serde::{Deserialize, Serialize};

use crate::run::{write_atomic, write_json};

/// A table of the report, cells already formatted.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Table {
    pub caption: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn new<S: AsRef<str>>(caption: impl Into<String>, header: &[S]) -> Table {
        Table {
            caption: caption.into(),
            header: header.iter().map(|s| s.as_ref().to_string()).collect(),
            rows: Vec::new(),
        }
    }

    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    /// GitHub-flavoured Markdown, numbers right-aligned.
    pub fn markdown(&self) -> String {
        let mut s = format!("**{}**\n\n", self.caption);
        let _ = writeln!(s, "| {} |", self.header.join(" | "));
        let align: Vec<&str> = (0..self.header.len())
            .map(|i| if i == 0 { "---" } else { "---:" })
            .collect();
        let _ = writeln!(s, "| {} |", align.join(" | "));
        for r in &self.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s
    }
}

/// One measured number: what it is, ours, and the paper's where it has one.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Record {
    pub experiment: String,
    /// `sim-test`, `sim-generalization`, `openhand`.
    pub dataset: String,
    pub model: String,
    pub features: String,
    pub window: usize,
    /// e.g. `single`, `vote25`, `vote`, `fraction`, `category=circular`.
    pub metric: String,
    /// The x of a curve (fraction, window, step), if any.
    pub x: Option<f64>,
    /// Success rate in [0, 1] (mean over repeats where `std` is set).
    pub value: f64,
    pub std: Option<f64>,
    /// The paper's figure in [0, 1], if it reports one (never for a model not in the paper).
    pub paper: Option<f64>,
    /// Whether the model is one of the paper's; `false` for the extras (MiniRocket,
    /// MultiRocket-Hydra), whose rows are "not in the paper".
    #[serde(default = "in_paper_by_default")]
    pub model_in_paper: bool,
}

fn in_paper_by_default() -> bool {
    true
}

/// How the report marks what the paper does not have (a model's column, its rows).
pub const NOT_IN_PAPER: &str = "not in the paper";

/// A model's column header: its label, marked "(not in the paper)" for the extras.
pub fn model_header(m: ModelKind) -> String {
    if m.in_paper() {
        m.label().to_string()
    } else {
        format!("{} ({NOT_IN_PAPER})", m.label())
    }
}

impl Record {
    /// The x of a curve.
    pub fn at(mut self, x: f64) -> Self {
        self.x = Some(x);
        self
    }

    /// The standard deviation over repeats.
    pub fn std(mut self, std: f64) -> Self {
        self.std = Some(std);
        self
    }

    /// The paper's figure, where it has one; none for a model not in the paper, whatever is
    /// given, so that an extra is never compared with a figure of another model.
    pub fn paper(mut self, paper: Option<f64>) -> Self {
        self.paper = paper.filter(|_| self.model_in_paper);
        self
    }
}

/// A figure file of the report.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FigureRef {
    pub file: String,
    pub caption: String,
}

/// What one experiment produced.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ExperimentReport {
    pub id: String,
    pub number: usize,
    pub title: String,
    pub tables: Vec<Table>,
    pub figures: Vec<FigureRef>,
    /// Plain statements: what differs from the paper, and why where known.
    pub notes: Vec<String>,
    pub records: Vec<Record>,
    /// Seconds this experiment took in this run (fits included; 0 when all were cached).
    pub wall_s: f64,
}

/// Where the numbers came from.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Provenance {
    pub proprio_version: String,
    pub protocol: crate::protocol::Protocol,
    pub seed: u64,
    pub train_episodes: usize,
    pub test_episodes: usize,
    pub generalization_episodes: usize,
    pub real_episodes: Option<usize>,
    pub simulation_seconds: f64,
    pub cpu: String,
    pub threads: usize,
    pub os: String,
    pub started_unix_s: u64,
    pub wall_s: f64,
}

/// A cell "ours (paper, Δ)" in percent.
pub fn cell(ours: f64, paper: Option<f64>) -> String {
    match paper {
        Some(p) => format!(
            "{:.1} ({:.1}, {:+.1})",
            100.0 * ours,
            100.0 * p,
            100.0 * (ours - p)
        ),
        None => format!("{:.1}", 100.0 * ours),
    }
}

/// A cell "mean ± std" in percent.
pub fn cell_std(mean: f64, std: f64) -> String {
    format!("{:.1} ± {:.1}", 100.0 * mean, 100.0 * std)
}

/// The machine's CPU model, from `/proc/cpuinfo` where there is one.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// Writes `report.md`, `results.json` and `results.csv` into `dir`.
/// What is known, by measurement, about why the simulated numbers fall short of the paper's.
const WHY_WE_DIFFER: &str = "**Why our numbers differ from the paper's.** The paper's \
tables come from 5,010 episodes recorded on its real hand; ours come from the simulator \
(`crates/sim`), whose physics is fitted to another hand's recordings (the OpenHand Model-O of \
`../shared/data/openhand`, episode by episode: `crates/sim/CALIBRATION.md`, whose fit \
`crates/sim/config/default.toml` names) and never tuned toward the paper. Its measured limits \
are in `crates/sim/README.md` (\"Does shape reach the signals?\"): with one pre-defined plan \
and 50 training episodes per object a Random Forest on angles and torques reaches a fraction \
of the paper's 94 %. Replayed from the recordings, the simulated lag and load follow the real \
ones better than predicting no motion on the held-out plan (`crates/sim/CALIBRATION.md`); \
experiment 11 measures how a forest trained on replays does on the real hand, beside one \
trained on the recordings. The \
`quick` protocol trains on far less (see the provenance): fewer episodes, one training \
window per episode, few epochs, so the networks are undertrained and the curves are noisy. \
The real recordings (experiment 10) are another hand's data with six other objects, long \
episodes of seven plans held out by plan, one class half of the episodes: harder than the \
paper's split, and not comparable cell by cell.\n";

pub fn write_report(dir: &Path, prov: &Provenance, exps: &[ExperimentReport]) -> Result<()> {
    let mut md = String::new();
    let _ = writeln!(md, "# proprio reproduce: the paper's experiments\n");
    let _ = writeln!(
        md,
        "Protocol `{}`, seed {}, proprio {}. Simulated data: {} training, {} test and {} \
         generalization episodes{}. Every number below is measured by this run; a cell reads \
         **ours (paper, difference)** in percent where the paper reports the figure.\n",
        prov.protocol.name,
        prov.seed,
        prov.proprio_version,
        prov.train_episodes,
        prov.test_episodes,
        prov.generalization_episodes,
        prov.real_episodes
            .map(|n| format!("; real OpenHand recordings: {n} episodes"))
            .unwrap_or_default()
    );
    let _ = writeln!(md, "| experiment | wall time (s) |\n| --- | ---: |");
    for e in exps {
        let _ = writeln!(md, "| {}. {} | {:.0} |", e.number, e.title, e.wall_s);
    }
    let _ = writeln!(md, "| total | {:.0} |\n", prov.wall_s);
    let _ = writeln!(md, "{}", WHY_WE_DIFFER);
    for e in exps {
        let _ = writeln!(md, "## {}. {}\n", e.number, e.title);
        for t in &e.tables {
            let _ = writeln!(md, "{}", t.markdown());
        }
        for f in &e.figures {
            let _ = writeln!(md, "![{}]({})\n\n*{}*\n", f.caption, f.file, f.caption);
        }
        for n in &e.notes {
            let _ = writeln!(md, "- {n}");
        }
        if !e.notes.is_empty() {
            md.push('\n');
        }
    }
    let _ = writeln!(md, "## Provenance\n");
    let _ = writeln!(md, "```json\n{}\n```", serde_json::to_string_pretty(prov)?);
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    write_json(
        &dir.join("results.json"),
        &serde_json::json!({ "provenance": prov, "experiments": exps }),
    )?;
    let mut w = csv::Writer::from_writer(Vec::new());
    for e in exps {
        for r in &e.records {
            w.serialize(r)?;
        }
    }
    write_atomic(&dir.join("results.csv"), &w.into_inner()?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_and_tables_render() {
        assert_eq!(cell(0.9, Some(0.9486)), "90.0 (94.9, -4.9)");
        assert_eq!(cell(0.5, None), "50.0");
        let mut t = Table::new("Table I", &["features", "RF"]);
        t.row(vec!["torques".into(), cell(0.6, Some(0.6242))]);
        let md = t.markdown();
        assert!(
            md.contains("| features | RF |\n| --- | ---: |\n| torques | 60.0 (62.4, -2.4) |"),
            "{md}"
        );
        assert_eq!(model_header(ModelKind::Rf), "RF");
        assert_eq!(
            model_header(ModelKind::MultiRocketHydra),
            "MultiRocket-Hydra (not in the paper)"
        );
    }
}
