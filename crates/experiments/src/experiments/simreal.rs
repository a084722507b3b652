//! Experiment 11: does the simulator carry the real hand's shape? The same forest (angles and
//! torques, w = 100, zero-referenced, balanced class weights, the real experiment's stride) is
//! cross-validated by plan on the real recordings replayed on the simulator and on the same
//! real episodes cut to their replay's length; and a forest trained on every replay is scored
//! on the real episodes (sim-to-real). Each replay starts from its recording's first pose and
//! loads and follows its recorded targets (`proprio_sim::replay`), on the run's simulated hand
//! (`reproduce --sim-config`; default: the simulator's default configuration).

use std::path::Path;

use anyhow::Result;
use proprio_zoo::ModelKind;

use super::{by_class, record, Experiment};
use crate::protocol::Protocol;
use crate::report::{ExperimentReport, Table};
use crate::run::{Features, Runner, Split, Unit, UnitScores};
use crate::score::{self, mean_std};

/// The forest of the comparison at w = 100.
fn unit(split: Split) -> Unit {
    Unit {
        split,
        ..Unit::sim(ModelKind::Rf, Features::TorquesAngles, 100)
    }
}

pub fn units(p: &Protocol) -> Vec<Unit> {
    let mut u = Vec::new();
    for fold in 0..p.real_folds {
        u.push(unit(Split::RealReplayed { fold }));
        u.push(unit(Split::Replay { fold }));
    }
    u.push(unit(Split::SimToReal));
    u
}

/// Single-window accuracy, vote accuracy and vote balanced accuracy.
fn metrics(s: &UnitScores) -> [f64; 3] {
    let (m, ok) = (s.classes.len(), by_class(&s.classes));
    [
        score::single(&s.test, m, &ok),
        score::vote(&s.test, m, None, &ok),
        score::vote_balanced(&s.test, m, None, &ok),
    ]
}

pub fn summarize(
    r: &Runner,
    p: &Protocol,
    _figures: &Path,
    rep: &mut ExperimentReport,
) -> Result<()> {
    let Some(replayed) = r.replayed()? else {
        rep.notes
            .push("Skipped: the real recordings were not found (give --openhand FILE).".into());
        return Ok(());
    };
    let mut t = Table::new(
        format!(
            "RF on angles and torques (w = 100, stride {}, balanced class weights): real and replayed episodes, {} folds by plan, and sim-to-real (%, mean ± std over folds)",
            p.real_stride, p.real_folds
        ),
        &["trained on → tested on", "single window", "vote", "vote balanced"],
    );
    let rows: [(&str, &str, &dyn Fn(usize) -> Split); 2] = [
        ("real → real (other plans)", "openhand-replayed", &|fold| {
            Split::RealReplayed { fold }
        }),
        ("replays → replays (other plans)", "replay", &|fold| {
            Split::Replay { fold }
        }),
    ];
    let mut balanced = Vec::new();
    for (name, dataset, split) in rows {
        let per_fold: Vec<[f64; 3]> = (0..p.real_folds)
            .map(|fold| r.scores(&unit(split(fold))).map(|s| metrics(&s)))
            .collect::<Result<_>>()?;
        let mut row = vec![name.to_string()];
        for (k, metric) in ["single", "vote", "vote_balanced"].into_iter().enumerate() {
            let v: Vec<f64> = per_fold.iter().map(|m| m[k]).collect();
            let (mean, std) = mean_std(&v);
            row.push(format!("{:.1} ± {:.1}", 100.0 * mean, 100.0 * std));
            rep.records
                .push(record(Experiment::SimReal, dataset, &unit(split(0)), metric, mean).std(std));
            if k == 2 {
                balanced.push(mean);
            }
        }
        t.row(row);
    }
    let u = unit(Split::SimToReal);
    let m = metrics(&r.scores(&u)?);
    let mut row = vec!["replays → real (all plans)".to_string()];
    for (k, metric) in ["single", "vote", "vote_balanced"].into_iter().enumerate() {
        row.push(format!("{:.1}", 100.0 * m[k]));
        rep.records
            .push(record(Experiment::SimReal, "sim-to-real", &u, metric, m[k]));
    }
    t.row(row);
    rep.tables.push(t);
    let classes = replayed.real.classes.len();
    rep.notes.push(format!(
        "{} recorded episodes replayed ({} left out: no simulated grasp held; {} replays dropped the object early); the real side has the same episodes, cut to their replay's length. Shape parity: the replays' vote balanced accuracy is {:.1} points from the real one's (issue target: within 10). Sim-to-real vote balanced accuracy {:.1} % (target 30 %; chance {:.1} %).",
        replayed.replay.len(),
        replayed.no_grasp,
        replayed.drops,
        100.0 * (balanced[1] - balanced[0]).abs(),
        100.0 * m[2],
        100.0 / classes.max(1) as f64
    ));
    Ok(())
}
