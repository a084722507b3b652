//! Experiment 9: the vote's certainty of every class over one test episode of three
//! objects, beside rendered frames of the hand over the same episode.

use std::path::Path;

use anyhow::{Context, Result};
use proprio_plot::{LineChart, Series};

use super::{main_unit, record, Experiment, VOTE_W};
use crate::paper;
use crate::protocol::Protocol;
use crate::report::{ExperimentReport, FigureRef, Table};
use crate::run::{Runner, Unit};
use crate::score;

/// Objects of the paper's snapshot figures (the soda can becomes the circle).
const SNAPSHOT_OBJECTS: [&str; 3] = ["hexagon", "duck", "circle"];

pub fn units(p: &Protocol) -> Vec<Unit> {
    vec![main_unit(p, VOTE_W)]
}

pub fn summarize(
    r: &Runner,
    p: &Protocol,
    figures: &Path,
    rep: &mut ExperimentReport,
) -> Result<()> {
    let u = main_unit(p, VOTE_W);
    let s = r.scores(&u)?;
    let n = s.classes.len();
    let mut t = Table::new(
        format!(
            "Certainty of the true object after 80, 90 and 100 steps ({} vote, w = 75) — ours (paper)",
            p.main_model.label()
        ),
        &["object", "episode", "80", "90", "100", "paper 80 / 90 / 100"],
    );
    for obj in SNAPSHOT_OBJECTS {
        let Some(e) = s.test.iter().find(|e| e.label == obj && e.windows(n) > 0) else {
            rep.notes.push(format!(
                "No test episode of `{obj}` long enough for w = 75."
            ));
            continue;
        };
        let k = s
            .classes
            .iter()
            .position(|c| c == obj)
            .context("object not a class")?;
        let steps = e.windows(n);
        let mut chart = LineChart::new(
            format!(
                "Certainty over episode {} ({} vote, w = 75)",
                e.id,
                p.main_model.label()
            ),
            "step (state index)",
            "vote certainty",
        )
        .y_range(0.0, 1.0);
        for (c, class) in s.classes.iter().enumerate() {
            let pts: Vec<(f64, f64)> = (1..=steps)
                // The tt-th window ends at state tt + w − 2.
                .map(|tt| ((tt + VOTE_W - 2) as f64, score::vote_after(e, n, tt)[c]))
                .collect();
            chart = chart.series(Series::new(class.clone(), pts));
        }
        let file = format!("snapshot_{obj}.png");
        chart.save(&figures.join(&file))?;
        rep.figures.push(FigureRef {
            file: format!("figures/{file}"),
            caption: format!(
                "Class certainties of the vote over the steps of `{}` (true object: {obj}).",
                e.id
            ),
        });
        let at = |step: usize| -> f64 {
            // Windows ending at or before state `step`.
            let tt = (step + 2).saturating_sub(VOTE_W).max(1);
            score::vote_after(e, n, tt)[k]
        };
        // The hand and the object over the same episode (the simulator stores its ground
        // truth beside the signals, so the frames show what the vote was listening to).
        let data = r.data()?;
        if let Some(i) = proprio_sim::render::find_episode(&data.test, &e.id) {
            let view = proprio_sim::render::EpisodeView::from_dataset(
                &data.test,
                i,
                proprio_sim::render::builtin_object(obj),
            )?;
            let frames = proprio_sim::render::frame_steps(view.states.len(), 5);
            let file = format!("snapshot_{obj}_frames.png");
            proprio_sim::render::render_episode(&r.opts.sim, &view, &frames, &figures.join(&file))?;
            rep.figures.push(FigureRef {
                file: format!("figures/{file}"),
                caption: format!(
                    "The hand, its tendons and the object over `{}` at steps {frames:?}.",
                    e.id
                ),
            });
        }
        let pp = paper::snapshot_certainty(obj);
        let mut row = vec![obj.to_string(), e.id.clone()];
        for (i, step) in [80usize, 90, 100].into_iter().enumerate() {
            let v = at(step);
            row.push(format!("{v:.3}"));
            rep.records.push(
                record(
                    Experiment::Snapshots,
                    "sim-test",
                    &u,
                    &format!("certainty={obj}"),
                    v,
                )
                .at(step as f64)
                .paper(pp.map(|x| x[i])),
            );
        }
        row.push(
            pp.map(|x| format!("{:.3} / {:.3} / {:.3}", x[0], x[1], x[2]))
                .unwrap_or_default(),
        );
        t.row(row);
    }
    rep.tables.push(t);
    rep.notes.push("Certainty is the vote's share of the true object, eq. 6 normalised by the number of windows. The paper's third object is a soda can (a household circular object); the simulator's is the trained circle.".into());
    Ok(())
}
