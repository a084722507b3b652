//! Experiment 7, Table IV: the size range of each shape category where the main model's
//! vote recognizes the category of generalization objects.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use proprio_plot::{LineChart, Series};
use proprio_recognition::EpisodeScores;

use super::{by_category, categories, main_unit, record, Experiment, VOTE_T, VOTE_W};
use crate::paper;
use crate::protocol::Protocol;
use crate::report::{ExperimentReport, FigureRef, Table};
use crate::run::{Runner, Unit};
use crate::score;

pub fn units(p: &Protocol) -> Vec<Unit> {
    vec![main_unit(p, VOTE_W)]
}

/// The size (percent of the training object) in a generalization object's name, e.g. `circular-32`.
fn size_pct(name: &str) -> Option<f64> {
    name.rsplit('-').next()?.parse().ok()
}

pub fn summarize(
    r: &Runner,
    p: &Protocol,
    figures: &Path,
    rep: &mut ExperimentReport,
) -> Result<()> {
    let cats = categories();
    let u = main_unit(p, VOTE_W);
    let s = r.scores(&u)?;
    let n = s.classes.len();
    let ok = by_category(&s.classes, &cats);
    // Success per generalization object.
    let mut per: BTreeMap<String, Vec<(f64, f64, usize)>> = BTreeMap::new();
    let mut names: Vec<&str> = s.generalization.iter().map(|e| e.label.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    for name in names {
        let eps: Vec<EpisodeScores> = s
            .generalization
            .iter()
            .filter(|e| e.label == name)
            .cloned()
            .collect();
        let v = score::vote(&eps, n, Some(VOTE_T), &ok);
        let cat = cats.get(name).cloned().unwrap_or_default();
        let size =
            size_pct(name).with_context(|| format!("no size in the object name `{name}`"))?;
        per.entry(cat).or_default().push((size, v, eps.len()));
    }
    let mut t = Table::new(
        format!(
            "Table IV, simulated hand: size range (% of the training object) where the {} vote (w = 75, 25 inferences) succeeds above 75 %, and the success rate there — ours (paper)",
            p.main_model.label()
        ),
        &["Shape category", "Size range (%)", "Success rate (%)", "paper range (%)", "paper success (%)"],
    );
    let mut chart = LineChart::new(
        format!(
            "Shape-category success against size ({} vote, w = 75)",
            p.main_model.label()
        ),
        "size (% of the training object)",
        "success rate",
    )
    .y_range(0.0, 1.0);
    for (cat, mut objs) in per {
        objs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let good: Vec<&(f64, f64, usize)> = objs.iter().filter(|o| o.1 > 0.75).collect();
        let (range, rate) = if good.is_empty() {
            ("none".to_string(), f64::NAN)
        } else {
            let lo = good.first().map(|o| o.0).unwrap_or(0.0);
            let hi = good.last().map(|o| o.0).unwrap_or(0.0);
            let inside: Vec<&(f64, f64, usize)> =
                objs.iter().filter(|o| o.0 >= lo && o.0 <= hi).collect();
            let eps: usize = inside.iter().map(|o| o.2).sum();
            let rate = inside.iter().map(|o| o.1 * o.2 as f64).sum::<f64>() / eps.max(1) as f64;
            (format!("{lo:.0}–{hi:.0}"), rate)
        };
        let pp = paper::table4(&cat);
        t.row(vec![
            cat.clone(),
            range,
            if rate.is_nan() {
                "—".into()
            } else {
                format!("{:.1}", 100.0 * rate)
            },
            pp.map(|x| format!("{:.1}–{:.1}", x.0, x.1))
                .unwrap_or_default(),
            pp.map(|x| format!("{:.1}", x.2)).unwrap_or_default(),
        ]);
        for o in &objs {
            rep.records.push(
                record(
                    Experiment::Table4,
                    "sim-generalization",
                    &u,
                    &format!("category={cat}"),
                    o.1,
                )
                .at(o.0),
            );
        }
        chart = chart.series(Series::new(
            cat.clone(),
            objs.iter().map(|o| (o.0, o.1)).collect(),
        ));
    }
    rep.tables.push(t);
    let file = "table4_sizes.png";
    chart.save(&figures.join(file))?;
    rep.figures.push(FigureRef {
        file: format!("figures/{file}"),
        caption: "Shape-category success of the majority vote for each generalization object against its size.".into(),
    });
    rep.notes.push("The range spans the smallest to the largest object above 75 %; the success rate is over all objects within it (episode-weighted).".into());
    Ok(())
}
