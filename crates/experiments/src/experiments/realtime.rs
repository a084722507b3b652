//! Experiment 8, §IV-E: success of the majority vote as windows accumulate, for several
//! window lengths, on the test set and on the generalization set; and, not in the paper, the
//! accuracy–earliness trade-off of stopping as soon as the vote is sure enough (the figures of
//! early classification: accuracy, earliness, their harmonic mean). The charts of the vote's
//! certainty (this curve, the reliability diagram) are built here for `proprio eval` too.

use std::path::Path;

use anyhow::Result;
use proprio_plot::{LineChart, Panels, Series};
use proprio_recognition::certainty::{CalibrationReport, EarlyReport, FIXED_VOTE_WINDOWS};
use proprio_recognition::{early_curve, EpisodeScores, StopRule, VoteTrace};

use super::{by_category, by_class, categories, main_unit, record, Experiment};
use crate::paper;
use crate::protocol::Protocol;
use crate::report::{ExperimentReport, FigureRef, Table};
use crate::run::{Runner, Unit};
use crate::score;

pub fn units(p: &Protocol) -> Vec<Unit> {
    p.realtime_windows
        .iter()
        .map(|&w| main_unit(p, w))
        .collect()
}

pub fn summarize(
    r: &Runner,
    p: &Protocol,
    figures: &Path,
    rep: &mut ExperimentReport,
) -> Result<()> {
    let cats = categories();
    for generalization in [true, false] {
        let dataset = if generalization {
            "sim-generalization"
        } else {
            "sim-test"
        };
        let mut chart = LineChart::new(
            format!(
                "Real-time {} recognition ({}): vote success against time",
                if generalization { "shape" } else { "object" },
                p.main_model.label()
            ),
            "step (state index; 10 Hz)",
            "majority-vote success rate",
        )
        .y_range(0.0, 1.0);
        let mut t = Table::new(
            format!(
                "Real-time vote on the {}: success (%) at the first inference and at the end of the episode",
                if generalization { "generalization set (shape category)" } else { "test set (object)" }
            ),
            &["w", "first inference at step", "first inference", "end of episode", "best"],
        );
        for &w in &p.realtime_windows {
            let u = main_unit(p, w);
            let s = r.scores(&u)?;
            let n = s.classes.len();
            let curve = if generalization {
                score::vote_curve(&s.generalization, n, &by_category(&s.classes, &cats))
            } else {
                score::vote_curve(&s.test, n, &by_class(&s.classes))
            };
            let pts: Vec<(f64, f64)> = curve
                .iter()
                .enumerate()
                .map(|(t, v)| ((t + w - 1) as f64, *v))
                .collect();
            for &(x, v) in &pts {
                rep.records
                    .push(record(Experiment::Realtime, dataset, &u, "vote", v).at(x));
            }
            let best = curve.iter().copied().fold(f64::NAN, f64::max);
            t.row(vec![
                w.to_string(),
                (w - 1).to_string(),
                format!("{:.1}", 100.0 * curve.first().copied().unwrap_or(f64::NAN)),
                format!("{:.1}", 100.0 * curve.last().copied().unwrap_or(f64::NAN)),
                format!("{:.1}", 100.0 * best),
            ]);
            chart = chart.series(Series::new(format!("w = {w}"), pts));
        }
        rep.tables.push(t);
        let file = if generalization {
            "realtime_generalization.png"
        } else {
            "realtime_test.png"
        };
        chart.save(&figures.join(file))?;
        rep.figures.push(FigureRef {
            file: format!("figures/{file}"),
            caption: format!(
                "Success of the majority vote as windows accumulate, on the {}.",
                if generalization {
                    "generalization set (shape category, as the paper's figure)"
                } else {
                    "test set"
                }
            ),
        });
    }
    early_stopping(r, p, figures, rep)?;
    rep.notes.push(format!(
        "The paper: w ≤ 20 declines; w ≈ 75 starts at {:.0} % and saturates at {:.0} % (shape recognition).",
        paper::REALTIME_W75.0,
        paper::REALTIME_W75.1
    ));
    Ok(())
}

/// Vote traces of scored episodes (no calibrator: `reproduce` trains without one, so the
/// stops compare the raw vote share with `P`).
fn traces(scores: &[EpisodeScores], classes: &[String], w: usize) -> Vec<VoteTrace> {
    let m = classes.len();
    scores
        .iter()
        .filter(|e| e.windows(m) > 0)
        .map(|e| {
            let label = classes.iter().position(|c| *c == e.label);
            // z − w + 1 windows at stride 1.
            VoteTrace::new(&e.probabilities, m, label, e.windows(m) + w - 1, w, None)
        })
        .collect()
}

/// The accuracy–earliness table and curve of stopping at each `P`, per window length, on
/// the simulated test set.
fn early_stopping(
    r: &Runner,
    p: &Protocol,
    figures: &Path,
    rep: &mut ExperimentReport,
) -> Result<()> {
    let mut t = Table::new(
        format!("Stopping early on the test set (not in the paper): stop at the first window whose vote share reaches P; accuracy, earliness (fraction of the episode's states used) and their harmonic mean HM, the best P against the fixed vote of {FIXED_VOTE_WINDOWS} windows"),
        &["w", "best P", "accuracy", "earliness", "HM", "fixed vote: accuracy", "earliness", "HM"],
    );
    let mut chart = early_chart("Stopping early on the simulated test set", &[]);
    for (i, &w) in p.realtime_windows.iter().enumerate() {
        let u = main_unit(p, w);
        let s = r.scores(&u)?;
        let e = early_curve(
            &traces(&s.test, &s.classes, w),
            StopRule::DEFAULT_MIN_WINDOWS,
        );
        for q in &e.points {
            for (metric, v) in [
                ("early_accuracy", q.accuracy),
                ("early_earliness", q.earliness),
                ("early_hm", q.hm),
            ] {
                rep.records
                    .push(record(Experiment::Realtime, "sim-test", &u, metric, v).at(q.p));
            }
        }
        rep.records.push(record(
            Experiment::Realtime,
            "sim-test",
            &u,
            "fixed_vote_hm",
            e.fixed_vote.hm,
        ));
        let b = e.best();
        let f = e.fixed_vote;
        t.row(vec![
            w.to_string(),
            format!("{:.2}", b.p),
            format!("{:.3}", b.accuracy),
            format!("{:.3}", b.earliness),
            format!("{:.3}", b.hm),
            format!("{:.3}", f.accuracy),
            format!("{:.3}", f.earliness),
            format!("{:.3}", f.hm),
        ]);
        chart = add_early_series(chart, &format!("w = {w}"), &e, i);
    }
    rep.tables.push(t);
    let file = "realtime_early.png";
    chart.save(&figures.join(file))?;
    rep.figures.push(FigureRef {
        file: format!("figures/{file}"),
        caption: format!("Accuracy against earliness when the vote stops at the first window whose share reaches P (one line per window length, one point per P; the lone point: the fixed vote of {FIXED_VOTE_WINDOWS} windows)."),
    });
    Ok(())
}

/// An accuracy–earliness chart with `reports` drawn (name, report).
pub fn early_chart(title: &str, reports: &[(&str, &EarlyReport)]) -> LineChart {
    let chart = LineChart::new(
        title,
        "earliness (fraction of the episode's states used)",
        "accuracy",
    )
    .y_range(0.0, 1.0);
    reports
        .iter()
        .enumerate()
        .fold(chart, |c, (i, (name, e))| add_early_series(c, name, e, i))
}

fn add_early_series(chart: LineChart, name: &str, e: &EarlyReport, color: usize) -> LineChart {
    let pts = e.points.iter().map(|q| (q.earliness, q.accuracy)).collect();
    let fixed = vec![(e.fixed_vote.earliness, e.fixed_vote.accuracy)];
    let name = if name.is_empty() {
        String::new()
    } else {
        format!("{name}: ")
    };
    chart
        .series(
            Series::new(format!("{name}stop at P ({} certainty)", e.certainty), pts).color(color),
        )
        .series(
            Series::new(
                format!("{name}fixed vote of {FIXED_VOTE_WINDOWS} windows"),
                fixed,
            )
            .color(color)
            .points_only(),
        )
}

/// Reliability diagrams of the vote after each reported number of windows: accuracy against
/// certainty per bin, raw and calibrated, beside the diagonal of a perfect calibration.
pub fn reliability_panels(title: &str, c: &CalibrationReport) -> Panels {
    let charts = c
        .windows
        .iter()
        .zip(&c.reliability)
        .enumerate()
        .map(|(j, (k, (raw, cal)))| {
            let pts = |b: &[proprio_recognition::metrics::ReliabilityBin]| {
                b.iter().map(|b| (b.confidence, b.accuracy)).collect()
            };
            let mut chart = LineChart::new(
                format!(
                    "vote of {k} window{} ({} episodes): ECE raw {:.3}{}",
                    if *k == 1 { "" } else { "s" },
                    c.episodes[j],
                    c.ece_raw[j],
                    c.ece_calibrated
                        .as_ref()
                        .map(|e| format!(", calibrated {:.3}", e[j]))
                        .unwrap_or_default()
                ),
                "certainty (mean of its bin)",
                "accuracy of the bin",
            )
            .y_range(0.0, 1.0)
            .series(
                Series::new("perfect calibration", vec![(0.0, 0.0), (1.0, 1.0)])
                    .dashed()
                    .color(7),
            )
            .series(Series::new("raw vote share", pts(raw)).color(0));
            if let Some(cal) = cal {
                chart = chart.series(Series::new("calibrated", pts(cal)).color(1));
            }
            chart
        })
        .collect();
    Panels::new(charts, 2).title(title)
}

/// Writes `reliability.png` and `early.png` of a model's votes into `dir` (`proprio eval
/// --plots`, `cv --plots`); returns their paths.
pub fn certainty_plots(
    dir: &Path,
    c: &CalibrationReport,
    e: &EarlyReport,
    what: &str,
) -> Result<(std::path::PathBuf, std::path::PathBuf)> {
    let rel = dir.join("reliability.png");
    proprio_plot::save(
        &reliability_panels(&format!("Reliability of the vote: {what}"), c),
        &rel,
    )?;
    let early = dir.join("early.png");
    early_chart(
        &format!(
            "Stopping early (at least {} windows): {what}",
            e.min_windows
        ),
        &[("", e)],
    )
    .save(&early)?;
    Ok((rel, early))
}
