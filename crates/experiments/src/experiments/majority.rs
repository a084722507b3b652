//! Experiments 5 and 6, Tables II and III: single inference at w = 75 and 100 and the
//! majority vote of 25 inferences at w = 75, on the test set (the object) and on the
//! generalization set (its shape category).

use std::path::Path;

use anyhow::Result;

use super::{by_category, by_class, categories, record, Experiment, VOTE_T, VOTE_W};
use crate::paper;
use crate::protocol::Protocol;
use crate::report::{cell, ExperimentReport, Table};
use crate::run::{Features, Runner, Unit};
use crate::score;

pub fn units(p: &Protocol) -> Vec<Unit> {
    p.models
        .iter()
        .flat_map(|&m| [VOTE_W, 100].map(|w| Unit::sim(m, Features::TorquesAngles, w)))
        .collect()
}

pub fn table2(r: &Runner, p: &Protocol, _figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
    majority(r, p, false, rep)
}

pub fn table3(r: &Runner, p: &Protocol, _figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
    majority(r, p, true, rep)
}

fn majority(
    r: &Runner,
    p: &Protocol,
    generalization: bool,
    rep: &mut ExperimentReport,
) -> Result<()> {
    let cats = categories();
    let exp = if generalization {
        Experiment::Table3
    } else {
        Experiment::Table2
    };
    let dataset = if generalization {
        "sim-generalization"
    } else {
        "sim-test"
    };
    let mut header = vec!["", "w"];
    header.extend(p.models.iter().map(|m| m.label()));
    let mut t = Table::new(
        if generalization {
            "Table III, simulated hand: shape-category success rate (%) on the generalization set — ours (paper, difference)"
        } else {
            "Table II, simulated hand: success rate (%) on the test set — ours (paper, difference)"
        },
        &header,
    );
    let settings: [(&str, usize, Option<usize>, &str); 3] = [
        ("Single inference", VOTE_W, None, "single"),
        ("Single inference", 100, None, "single"),
        (
            "Majority vote (25 inferences)",
            VOTE_W,
            Some(VOTE_T),
            "vote25",
        ),
    ];
    for (row_i, (name, w, vote, metric)) in settings.iter().enumerate() {
        let mut row = vec![name.to_string(), format!("w = {w}")];
        for &m in &p.models {
            let u = Unit::sim(m, Features::TorquesAngles, *w);
            let s = r.scores(&u)?;
            let n = s.classes.len();
            let eps = if generalization {
                &s.generalization
            } else {
                &s.test
            };
            let v = if generalization {
                let ok = by_category(&s.classes, &cats);
                match vote {
                    None => score::single(eps, n, &ok),
                    Some(k) => score::vote(eps, n, Some(*k), &ok),
                }
            } else {
                let ok = by_class(&s.classes);
                match vote {
                    None => score::single(eps, n, &ok),
                    Some(k) => score::vote(eps, n, Some(*k), &ok),
                }
            };
            let pp = paper::majority_table(generalization, row_i, m).map(|x| x / 100.0);
            row.push(cell(v, pp));
            rep.records
                .push(record(exp, dataset, &u, metric, v).paper(pp));
        }
        t.row(row);
    }
    rep.tables.push(t);
    if generalization {
        rep.notes.push("Success: the predicted training object has the test object's shape category (circular → circle, semi-circular → half-circle, square → square, elliptical → ellipse); the other four training objects count as failures.".into());
    }
    Ok(())
}
