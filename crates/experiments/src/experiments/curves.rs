//! Experiments 3 and 4: single-inference success against the fraction of training data and
//! against the window length, each point the mean ± std over repeated trainings. Both curves
//! are drawn, tabulated and recorded by [`curve`].

use std::path::Path;

use anyhow::Result;
use proprio_plot::{LineChart, Series};
use proprio_zoo::ModelKind;

use super::{record, single_test, Experiment};
use crate::protocol::Protocol;
use crate::report::{cell_std, ExperimentReport, FigureRef, Table};
use crate::run::{Features, Runner, Split, Unit};
use crate::score::mean_std;

pub fn fraction_units(p: &Protocol) -> Vec<Unit> {
    p.table1_models
        .iter()
        .flat_map(|&m| {
            p.fractions
                .iter()
                .flat_map(move |&f| fraction_point(p, m, f))
        })
        .collect()
}

pub fn window_units(p: &Protocol) -> Vec<Unit> {
    p.models
        .iter()
        .flat_map(|&m| p.windows.iter().flat_map(move |&w| window_point(p, m, w)))
        .collect()
}

/// The trainings of one point of the fraction curve: each on its own part of the data.
fn fraction_point(p: &Protocol, m: ModelKind, f: f64) -> Vec<Unit> {
    (0..p.repeats)
        .map(|part| Unit {
            split: Split::Sim {
                fraction_pct: (f * 100.0).round() as u32,
                part,
            },
            repeat: part,
            ..Unit::sim(m, Features::TorquesAngles, 100)
        })
        .collect()
}

/// The trainings of one point of the window curve.
fn window_point(p: &Protocol, m: ModelKind, w: usize) -> Vec<Unit> {
    (0..p.repeats)
        .map(|repeat| Unit {
            repeat,
            ..Unit::sim(m, Features::TorquesAngles, w)
        })
        .collect()
}

pub fn fraction(
    r: &Runner,
    p: &Protocol,
    figures: &Path,
    rep: &mut ExperimentReport,
) -> Result<()> {
    let chart = LineChart::new(
        "Success rate against the fraction of training data (w = 100)",
        "fraction of the training set",
        "single-inference success rate",
    );
    let xs: Vec<(f64, String)> = p
        .fractions
        .iter()
        .map(|&f| (f, format!("{:.0} %", 100.0 * f)))
        .collect();
    curve(
        r,
        Curve {
            exp: Experiment::Fraction,
            models: &p.table1_models,
            xs: &xs,
            units: &|m, f| fraction_point(p, m, f),
            column: "fraction",
            caption: format!(
                "Success rate (%), mean ± std over {} parts of the training data",
                p.repeats
            ),
            chart,
            file: "fraction.png",
            figure: "Success rate against the fraction of the training set (blocks in recording order, per object), mean ± std over parts.",
        },
        figures,
        rep,
    )?;
    rep.notes.push("The paper reports saturation at about 60 % of its 5,010 episodes, RF ahead with little data and TCN highest at saturation (a figure only).".into());
    Ok(())
}

pub fn window(r: &Runner, p: &Protocol, figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
    let chart = LineChart::new(
        "Success rate against the window length w",
        "window length w (states)",
        "single-inference success rate",
    );
    let xs: Vec<(f64, String)> = p
        .windows
        .iter()
        .map(|&w| (w as f64, w.to_string()))
        .collect();
    curve(
        r,
        Curve {
            exp: Experiment::Window,
            models: &p.models,
            xs: &xs,
            units: &|m, w| window_point(p, m, w as usize),
            column: "w",
            caption: format!("Success rate (%), mean ± std over {} trainings", p.repeats),
            chart,
            file: "window.png",
            figure: "Success rate against the window length, trained and tested at each w.",
        },
        figures,
        rep,
    )?;
    rep.notes
        .push("The paper reports that all models saturate for w > 75 (a figure only).".into());
    Ok(())
}

/// One curve per model of the mean single-inference success over the trainings of each point.
struct Curve<'a> {
    exp: Experiment,
    models: &'a [ModelKind],
    /// Each point's x and its label in the table.
    xs: &'a [(f64, String)],
    units: &'a dyn Fn(ModelKind, f64) -> Vec<Unit>,
    column: &'a str,
    caption: String,
    chart: LineChart,
    file: &'a str,
    figure: &'a str,
}

fn curve(r: &Runner, c: Curve, figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
    let mut chart = c.chart.y_range(0.0, 1.0);
    let mut header = vec![c.column];
    header.extend(c.models.iter().map(|m| m.label()));
    let mut t = Table::new(c.caption, &header);
    let mut rows: Vec<Vec<String>> = c.xs.iter().map(|(_, l)| vec![l.clone()]).collect();
    for &m in c.models {
        let mut pts = Vec::new();
        let mut sd = Vec::new();
        for (i, &(x, _)) in c.xs.iter().enumerate() {
            let units = (c.units)(m, x);
            let scores: Vec<f64> = units
                .iter()
                .map(|u| r.scores(u).map(|s| single_test(&s)))
                .collect::<Result<_>>()?;
            let (mean, std) = mean_std(&scores);
            pts.push((x, mean));
            sd.push(std);
            rows[i].push(cell_std(mean, std));
            rep.records.push(
                record(c.exp, "sim-test", &units[0], "single", mean)
                    .at(x)
                    .std(std),
            );
        }
        chart = chart.series(Series::new(m.label(), pts).spread(sd));
    }
    rows.into_iter().for_each(|row| t.row(row));
    rep.tables.push(t);
    chart.save(&figures.join(c.file))?;
    rep.figures.push(FigureRef {
        file: format!("figures/{}", c.file),
        caption: c.figure.into(),
    });
    Ok(())
}
