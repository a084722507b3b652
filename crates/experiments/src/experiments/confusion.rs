//! Experiment 2: the main model's confusion matrix over the eight simulated objects.

use std::path::Path;

use anyhow::Result;
use proprio_plot::Heatmap;

use super::{main_unit, record, Experiment};
use crate::protocol::Protocol;
use crate::report::{ExperimentReport, FigureRef, Table};
use crate::run::{Runner, Unit};
use crate::score;

pub fn units(p: &Protocol) -> Vec<Unit> {
    vec![main_unit(p, 100)]
}

pub fn summarize(
    r: &Runner,
    p: &Protocol,
    figures: &Path,
    rep: &mut ExperimentReport,
) -> Result<()> {
    let u = main_unit(p, 100);
    let s = r.scores(&u)?;
    let c = score::confusion(&s.test, &s.classes);
    let file = "confusion.png";
    Heatmap::new(
        format!(
            "{} confusion matrix (single inference, w = 100, test set)",
            p.main_model.label()
        ),
        s.classes.clone(),
        s.classes.clone(),
        c.clone(),
    )
    .save(&figures.join(file))?;
    rep.figures.push(FigureRef {
        file: format!("figures/{file}"),
        caption: format!(
            "Row-normalised confusion matrix of the {} on the simulated test set (rows: true object).",
            p.main_model.label()
        ),
    });
    let mut t = Table::new(
        "Per-object recall (%) of single inference",
        &["object", "recall", "most confused with"],
    );
    for (i, class) in s.classes.iter().enumerate() {
        let (j, v) = c[i]
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .fold((i, 0.0), |a, (j, &v)| if v > a.1 { (j, v) } else { a });
        t.row(vec![
            class.clone(),
            format!("{:.1}", 100.0 * c[i][i]),
            if j == i {
                "—".into()
            } else {
                format!("{} ({:.1} %)", s.classes[j], 100.0 * v)
            },
        ]);
        rep.records.push(record(
            Experiment::Confusion,
            "sim-test",
            &u,
            &format!("recall={class}"),
            c[i][i],
        ));
    }
    rep.tables.push(t);
    rep.notes.push("The paper shows its TCN confusion matrix only as a figure (high recall for all eight objects); no numbers to compare.".into());
    Ok(())
}
