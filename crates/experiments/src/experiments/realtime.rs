//! Experiment 8, §IV-E: success of the majority vote as windows accumulate, for several
//! window lengths, on the test set and on the generalization set.

use std::path::Path;

use anyhow::Result;
use proprio_plot::{LineChart, Series};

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
    rep.notes.push(format!(
        "The paper: w ≤ 20 declines; w ≈ 75 starts at {:.0} % and saturates at {:.0} % (shape recognition).",
        paper::REALTIME_W75.0,
        paper::REALTIME_W75.1
    ));
    Ok(())
}
