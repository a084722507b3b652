//! Experiment 1, Table I: single-inference success of every model on every feature
//! combination, w = 100, on the simulated test set. The paper's models come first, each cell
//! beside the paper's figure; the extras ([`Protocol::extras`]) follow as columns marked "not
//! in the paper", ours alone.

use std::path::Path;

use anyhow::Result;
use proprio_zoo::ModelKind;

use super::{extras_note, record, single_test, Experiment};
use crate::paper;
use crate::protocol::Protocol;
use crate::report::{cell, model_header, ExperimentReport, Table};
use crate::run::{Features, Runner, Unit};

pub fn units(p: &Protocol) -> Vec<Unit> {
    Features::TABLE1
        .into_iter()
        .flat_map(|f| {
            p.table1_columns()
                .into_iter()
                .map(move |m| Unit::sim(m, f, 100))
        })
        .collect()
}

pub fn summarize(
    r: &Runner,
    p: &Protocol,
    _figures: &Path,
    rep: &mut ExperimentReport,
) -> Result<()> {
    let columns = p.table1_columns();
    let mut header = vec!["Feature combination (n)".to_string()];
    header.extend(columns.iter().map(|&m| model_header(m)));
    let mut t = Table::new(
        "Table I, simulated hand: single-inference success rate (%) on the test set, w = 100 — ours (paper, difference)",
        &header,
    );
    let mut best: Vec<(ModelKind, &str, f64)> = Vec::new();
    for f in Features::TABLE1 {
        let mut row = vec![f.label().to_string()];
        for &m in &columns {
            let u = Unit::sim(m, f, 100);
            let v = single_test(&r.scores(&u)?);
            // None for the extras: the paper has no column of theirs.
            let pp = paper::table1(f.name(), m).map(|x| x / 100.0);
            row.push(cell(v, pp));
            rep.records
                .push(record(Experiment::Table1, "sim-test", &u, "single", v).paper(pp));
            match best.iter_mut().find(|b| b.0 == m) {
                Some(b) if b.2 < v => *b = (m, f.name(), v),
                Some(_) => {}
                None => best.push((m, f.name(), v)),
            }
        }
        t.row(row);
    }
    rep.tables.push(t);
    let wins: Vec<String> = best
        .iter()
        .map(|(m, f, v)| format!("{} {} ({:.1} %)", model_header(*m), f, 100.0 * v))
        .collect();
    rep.notes.push(format!(
        "Best feature combination per model here: {}. In the paper torques and angles are best for every one of its models.",
        wins.join("; ")
    ));
    if !p.extras.is_empty() {
        rep.notes.push(extras_note(&p.extras, "--extras"));
    }
    Ok(())
}
