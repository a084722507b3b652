//! Experiment 10: Table I and the vote on the real OpenHand recordings, cross-validated by
//! plan, with balanced class weights: the paper's models, then the extras
//! ([`Protocol::real_extras`]) as columns marked "not in the paper".

use std::path::Path;

use anyhow::Result;
use proprio_zoo::ModelKind;

use super::{by_class, record, Experiment, VOTE_T, VOTE_W};
use crate::protocol::Protocol;
use crate::report::{model_header, ExperimentReport, Table};
use crate::run::{Features, Runner, Split, Unit, UnitScores};
use crate::score::{self, mean_std};

pub fn units(p: &Protocol) -> Vec<Unit> {
    let mut u = Vec::new();
    for fold in 0..p.real_folds {
        for m in p.real_columns() {
            let real = |f, w| Unit {
                split: Split::Real { fold },
                ..Unit::sim(m, f, w)
            };
            u.extend(Features::TABLE1.map(|f| real(f, 100)));
            u.push(real(Features::TorquesAngles, VOTE_W));
        }
    }
    u
}

pub fn summarize(
    r: &Runner,
    p: &Protocol,
    _figures: &Path,
    rep: &mut ExperimentReport,
) -> Result<()> {
    if r.data()?.real.is_none() {
        rep.notes
            .push("Skipped: the real recordings were not found (give --openhand FILE).".into());
        return Ok(());
    }
    let mean_over_folds = |m: ModelKind,
                           f: Features,
                           w: usize,
                           metric: &dyn Fn(&UnitScores) -> f64|
     -> Result<(f64, f64)> {
        let v: Vec<f64> = (0..p.real_folds)
            .map(|fold| {
                r.scores(&Unit {
                    split: Split::Real { fold },
                    ..Unit::sim(m, f, w)
                })
                .map(|s| metric(&s))
            })
            .collect::<Result<_>>()?;
        Ok(mean_std(&v))
    };
    let single = |s: &UnitScores| score::single(&s.test, s.classes.len(), &by_class(&s.classes));
    let vote_all =
        |s: &UnitScores| score::vote(&s.test, s.classes.len(), None, &by_class(&s.classes));
    let vote_bal = |s: &UnitScores| {
        score::vote_balanced(&s.test, s.classes.len(), None, &by_class(&s.classes))
    };
    let columns = p.real_columns();
    let mut header = vec!["Feature combination (n)".to_string()];
    header.extend(columns.iter().map(|&m| model_header(m)));
    let mut t = Table::new(
        format!(
            "Table I, real hand (OpenHand, six objects, {} folds by plan, w = 100): single inference / vote over the episode / vote balanced (%, mean over folds)",
            p.real_folds
        ),
        &header,
    );
    for f in Features::TABLE1 {
        let mut row = vec![f.label().to_string()];
        for &m in &columns {
            let (a, _) = mean_over_folds(m, f, 100, &single)?;
            let (b, _) = mean_over_folds(m, f, 100, &vote_all)?;
            let (c, c_sd) = mean_over_folds(m, f, 100, &vote_bal)?;
            row.push(format!(
                "{:.1} / {:.1} / {:.1}",
                100.0 * a,
                100.0 * b,
                100.0 * c
            ));
            let u = Unit::sim(m, f, 100);
            rep.records
                .push(record(Experiment::Real, "openhand", &u, "single", a));
            rep.records
                .push(record(Experiment::Real, "openhand", &u, "vote", b));
            rep.records
                .push(record(Experiment::Real, "openhand", &u, "vote_balanced", c).std(c_sd));
        }
        t.row(row);
    }
    rep.tables.push(t);
    let mut t2 = Table::new(
        "Single inference and majority vote on the real hand (torques and angles; %, mean over folds; balanced in brackets)",
        &{
            let mut h = vec![String::new(), "w".to_string()];
            h.extend(columns.iter().map(|&m| model_header(m)));
            h
        },
    );
    let settings: [(&str, usize, Option<usize>); 4] = [
        ("Single inference", VOTE_W, None),
        ("Single inference", 100, None),
        ("Majority vote (25 inferences)", VOTE_W, Some(VOTE_T)),
        ("Majority vote (whole episode)", VOTE_W, Some(usize::MAX)),
    ];
    for (name, w, vote) in settings {
        let mut row = vec![name.to_string(), format!("w = {w}")];
        for &m in &columns {
            let (v, b) = match vote {
                None => (
                    mean_over_folds(m, Features::TorquesAngles, w, &single)?.0,
                    f64::NAN,
                ),
                Some(k) => (
                    mean_over_folds(m, Features::TorquesAngles, w, &|s: &UnitScores| {
                        score::vote(&s.test, s.classes.len(), Some(k), &by_class(&s.classes))
                    })?
                    .0,
                    mean_over_folds(m, Features::TorquesAngles, w, &|s: &UnitScores| {
                        score::vote_balanced(
                            &s.test,
                            s.classes.len(),
                            Some(k),
                            &by_class(&s.classes),
                        )
                    })?
                    .0,
                ),
            };
            row.push(if b.is_nan() {
                format!("{:.1}", 100.0 * v)
            } else {
                format!("{:.1} ({:.1})", 100.0 * v, 100.0 * b)
            });
            let metric = match vote {
                None => "single".to_string(),
                Some(usize::MAX) => "vote".to_string(),
                Some(k) => format!("vote{k}"),
            };
            rep.records.push(record(
                Experiment::Real,
                "openhand",
                &Unit::sim(m, Features::TorquesAngles, w),
                &metric,
                v,
            ));
        }
        t2.row(row);
    }
    rep.tables.push(t2);
    rep.notes.push(format!(
        "The real recordings are not the paper's data: six other objects, episodes of varying length with plans 1–7, and one class (cyl30) half of all episodes, so the balanced score is the fairer one. Models are trained with balanced class weights on windows at stride {}, each fold holding out whole plans; the paper's numbers are not comparable cell by cell.",
        p.real_stride
    ));
    if !p.real_extras.is_empty() {
        rep.notes
            .push(super::extras_note(&p.real_extras, "--real-extras"));
    }
    Ok(())
}
