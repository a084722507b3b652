//! The ten experiments of §IV. Each lists the units it needs ([`Experiment::units`]; units
//! shared between experiments run once) and turns their cached scores into tables, figures
//! and records ([`Experiment::summarize`]).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use proprio_plot::{Heatmap, LineChart, Series};
use proprio_recognition::EpisodeScores;

use crate::paper;
use crate::protocol::Protocol;
use crate::report::{cell, cell_std, ExperimentReport, FigureRef, Record, Table};
use crate::run::{Features, Runner, Split, Unit, UnitScores};
use crate::score::{self, mean_std};
use proprio_zoo::ModelKind;

/// The experiments, in the paper's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Experiment {
    Table1,
    Confusion,
    Fraction,
    Window,
    Table2,
    Table3,
    Table4,
    Realtime,
    Snapshots,
    Real,
}

/// Majority vote of Tables II and III: windows of `w = 75` over 25 inferences.
const VOTE_W: usize = 75;
const VOTE_T: usize = 25;
/// Objects of the paper's snapshot figures (the soda can becomes the circle).
const SNAPSHOT_OBJECTS: [&str; 3] = ["hexagon", "duck", "circle"];

impl Experiment {
    pub const ALL: [Experiment; 10] = [
        Experiment::Table1,
        Experiment::Confusion,
        Experiment::Fraction,
        Experiment::Window,
        Experiment::Table2,
        Experiment::Table3,
        Experiment::Table4,
        Experiment::Realtime,
        Experiment::Snapshots,
        Experiment::Real,
    ];

    /// The name `--only` takes.
    pub fn id(self) -> &'static str {
        match self {
            Experiment::Table1 => "table1",
            Experiment::Confusion => "confusion",
            Experiment::Fraction => "fraction",
            Experiment::Window => "window",
            Experiment::Table2 => "table2",
            Experiment::Table3 => "table3",
            Experiment::Table4 => "table4",
            Experiment::Realtime => "realtime",
            Experiment::Snapshots => "snapshots",
            Experiment::Real => "real",
        }
    }

    pub fn number(self) -> usize {
        Experiment::ALL.iter().position(|e| *e == self).unwrap_or(0) + 1
    }

    pub fn title(self) -> &'static str {
        match self {
            Experiment::Table1 => {
                "Table I: feature combinations × models (single inference, w = 100)"
            }
            Experiment::Confusion => "Confusion matrix of the TCN over the eight objects",
            Experiment::Fraction => "Success rate against the fraction of training data",
            Experiment::Window => "Success rate against the window length w",
            Experiment::Table2 => "Table II: single inference and majority vote",
            Experiment::Table3 => "Table III: generalization to new objects by shape category",
            Experiment::Table4 => "Table IV: size ranges of successful generalization",
            Experiment::Realtime => "Real-time recognition: success rate as the vote accumulates",
            Experiment::Snapshots => "Snapshots: certainty over one episode",
            Experiment::Real => "The real hand: OpenHand recordings, cross-validated by plan",
        }
    }

    /// Parses `--only` values.
    pub fn parse_list(s: &str) -> Result<Vec<Experiment>, String> {
        s.split(',')
            .filter(|x| !x.trim().is_empty())
            .map(|x| {
                let x = x.trim();
                Experiment::ALL
                    .iter()
                    .find(|e| e.id() == x || e.number().to_string() == x)
                    .copied()
                    .ok_or_else(|| {
                        format!(
                            "unknown experiment `{x}`: expected one of {} (or 1-10)",
                            Experiment::ALL.map(|e| e.id()).join(", ")
                        )
                    })
            })
            .collect()
    }

    /// The units this experiment needs.
    pub fn units(self, p: &Protocol) -> Vec<Unit> {
        let ta = Features::TorquesAngles;
        let mut u = Vec::new();
        match self {
            Experiment::Table1 => {
                for f in Features::TABLE1 {
                    for &m in &p.table1_models {
                        u.push(Unit::sim(m, f, 100));
                    }
                }
            }
            Experiment::Confusion => u.push(Unit::sim(p.main_model, ta, 100)),
            Experiment::Fraction => {
                for &m in &p.table1_models {
                    for &f in &p.fractions {
                        for part in 0..p.repeats {
                            u.push(Unit {
                                split: Split::Sim {
                                    fraction_pct: (f * 100.0).round() as u32,
                                    part,
                                },
                                repeat: part,
                                ..Unit::sim(m, ta, 100)
                            });
                        }
                    }
                }
            }
            Experiment::Window => {
                for &m in &p.models {
                    for &w in &p.windows {
                        for r in 0..p.repeats {
                            u.push(Unit {
                                repeat: r,
                                ..Unit::sim(m, ta, w)
                            });
                        }
                    }
                }
            }
            Experiment::Table2 | Experiment::Table3 => {
                for &m in &p.models {
                    u.push(Unit::sim(m, ta, VOTE_W));
                    u.push(Unit::sim(m, ta, 100));
                }
            }
            Experiment::Table4 | Experiment::Snapshots => {
                u.push(Unit::sim(p.main_model, ta, VOTE_W))
            }
            Experiment::Realtime => {
                for &w in &p.realtime_windows {
                    u.push(Unit::sim(p.main_model, ta, w));
                }
            }
            Experiment::Real => {
                for fold in 0..p.real_folds {
                    for &m in &p.real_models {
                        for f in Features::TABLE1 {
                            u.push(Unit {
                                split: Split::Real { fold },
                                ..Unit::sim(m, f, 100)
                            });
                        }
                        u.push(Unit {
                            split: Split::Real { fold },
                            ..Unit::sim(m, ta, VOTE_W)
                        });
                    }
                }
            }
        }
        u
    }

    /// Tables, figures and records from the cached scores (`figures` is the figure folder).
    pub fn summarize(self, r: &Runner, figures: &Path) -> Result<ExperimentReport> {
        let mut rep = ExperimentReport {
            id: self.id().into(),
            number: self.number(),
            title: self.title().into(),
            tables: vec![],
            figures: vec![],
            notes: vec![],
            records: vec![],
            wall_s: 0.0,
        };
        let p = &r.opts.protocol;
        match self {
            Experiment::Table1 => table1(r, p, &mut rep)?,
            Experiment::Confusion => confusion(r, p, figures, &mut rep)?,
            Experiment::Fraction => fraction(r, p, figures, &mut rep)?,
            Experiment::Window => window(r, p, figures, &mut rep)?,
            Experiment::Table2 => majority(r, p, false, &mut rep)?,
            Experiment::Table3 => majority(r, p, true, &mut rep)?,
            Experiment::Table4 => table4(r, p, figures, &mut rep)?,
            Experiment::Realtime => realtime(r, p, figures, &mut rep)?,
            Experiment::Snapshots => snapshots(r, p, figures, &mut rep)?,
            Experiment::Real => real(r, p, &mut rep)?,
        }
        Ok(rep)
    }
}

/// Success of predicting class `k` of `classes`: the episode's own label.
fn by_class(classes: &[String]) -> impl Fn(&EpisodeScores, usize) -> bool + '_ {
    move |e, k| classes[k] == e.label
}

/// Shape category of every simulated object (training and generalization sets).
fn categories() -> BTreeMap<String, String> {
    proprio_sim::paper_objects()
        .into_iter()
        .chain(proprio_sim::generalization_objects())
        .map(|o| (o.name, o.category))
        .collect()
}

/// Success of predicting training class `k` for a generalization episode: same category.
fn by_category<'a>(
    classes: &'a [String],
    cats: &'a BTreeMap<String, String>,
) -> impl Fn(&EpisodeScores, usize) -> bool + 'a {
    move |e, k| match (cats.get(&classes[k]), cats.get(&e.label)) {
        (Some(a), Some(b)) => a == b,
        _ => false,
    }
}

fn rec(
    exp: Experiment,
    dataset: &str,
    u: &Unit,
    metric: &str,
    x: Option<f64>,
    value: f64,
    std: Option<f64>,
    paper: Option<f64>,
) -> Record {
    Record {
        experiment: exp.id().into(),
        dataset: dataset.into(),
        model: u.model.name().into(),
        features: u.features.name().into(),
        window: u.window,
        metric: metric.into(),
        x,
        value,
        std,
        paper,
    }
}

fn single_test(s: &UnitScores) -> f64 {
    let ok = by_class(&s.classes);
    score::single(&s.test, s.classes.len(), &ok)
}

fn table1(r: &Runner, p: &Protocol, rep: &mut ExperimentReport) -> Result<()> {
    let mut header = vec!["Feature combination (n)"];
    header.extend(p.table1_models.iter().map(|m| m.label()));
    let mut t = Table::new(
        "Table I, simulated hand: single-inference success rate (%) on the test set, w = 100 — ours (paper, difference)",
        &header,
    );
    let mut best: Vec<(ModelKind, &str, f64)> = Vec::new();
    for f in Features::TABLE1 {
        let mut row = vec![f.label().to_string()];
        for &m in &p.table1_models {
            let u = Unit::sim(m, f, 100);
            let v = single_test(&r.scores(&u)?);
            let pp = paper::table1(f.name(), m).map(|x| x / 100.0);
            row.push(cell(v, pp));
            rep.records.push(rec(
                Experiment::Table1,
                "sim-test",
                &u,
                "single",
                None,
                v,
                None,
                pp,
            ));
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
        .map(|(m, f, v)| format!("{} {} ({:.1} %)", m.label(), f, 100.0 * v))
        .collect();
    rep.notes.push(format!(
        "Best feature combination per model here: {}. In the paper torques and angles are best for every model.",
        wins.join("; ")
    ));
    Ok(())
}

fn confusion(r: &Runner, p: &Protocol, figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
    let u = Unit::sim(p.main_model, Features::TorquesAngles, 100);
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
        rep.records.push(rec(
            Experiment::Confusion,
            "sim-test",
            &u,
            &format!("recall={class}"),
            None,
            c[i][i],
            None,
            None,
        ));
    }
    rep.tables.push(t);
    rep.notes.push("The paper shows its TCN confusion matrix only as a figure (high recall for all eight objects); no numbers to compare.".into());
    Ok(())
}

fn fraction(r: &Runner, p: &Protocol, figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
    let mut chart = LineChart::new(
        "Success rate against the fraction of training data (w = 100)",
        "fraction of the training set",
        "single-inference success rate",
    )
    .y_range(0.0, 1.0);
    let mut header = vec!["fraction"];
    header.extend(p.table1_models.iter().map(|m| m.label()));
    let mut t = Table::new(
        format!(
            "Success rate (%), mean ± std over {} parts of the training data",
            p.repeats
        ),
        &header,
    );
    let mut rows: Vec<Vec<String>> = p
        .fractions
        .iter()
        .map(|f| vec![format!("{:.0} %", 100.0 * f)])
        .collect();
    for &m in &p.table1_models {
        let mut pts = Vec::new();
        let mut sd = Vec::new();
        for (i, &f) in p.fractions.iter().enumerate() {
            let units: Vec<Unit> = (0..p.repeats)
                .map(|part| Unit {
                    split: Split::Sim {
                        fraction_pct: (f * 100.0).round() as u32,
                        part,
                    },
                    repeat: part,
                    ..Unit::sim(m, Features::TorquesAngles, 100)
                })
                .collect();
            let scores: Vec<f64> = units
                .iter()
                .map(|u| r.scores(u).map(|s| single_test(&s)))
                .collect::<Result<_>>()?;
            let (mean, std) = mean_std(&scores);
            pts.push((f, mean));
            sd.push(std);
            rows[i].push(cell_std(mean, std));
            rep.records.push(rec(
                Experiment::Fraction,
                "sim-test",
                &units[0],
                "single",
                Some(f),
                mean,
                Some(std),
                None,
            ));
        }
        chart = chart.series(Series::new(m.label(), pts).spread(sd));
    }
    rows.into_iter().for_each(|row| t.row(row));
    rep.tables.push(t);
    let file = "fraction.png";
    chart.save(&figures.join(file))?;
    rep.figures.push(FigureRef {
        file: format!("figures/{file}"),
        caption: "Success rate against the fraction of the training set (blocks in recording order, per object), mean ± std over parts.".into(),
    });
    rep.notes.push("The paper reports saturation at about 60 % of its 5,010 episodes, RF ahead with little data and TCN highest at saturation (a figure only).".into());
    Ok(())
}

fn window(r: &Runner, p: &Protocol, figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
    let mut chart = LineChart::new(
        "Success rate against the window length w",
        "window length w (states)",
        "single-inference success rate",
    )
    .y_range(0.0, 1.0);
    let mut header = vec!["w"];
    header.extend(p.models.iter().map(|m| m.label()));
    let mut t = Table::new(
        format!("Success rate (%), mean ± std over {} trainings", p.repeats),
        &header,
    );
    let mut rows: Vec<Vec<String>> = p.windows.iter().map(|w| vec![w.to_string()]).collect();
    for &m in &p.models {
        let mut pts = Vec::new();
        let mut sd = Vec::new();
        for (i, &w) in p.windows.iter().enumerate() {
            let units: Vec<Unit> = (0..p.repeats)
                .map(|rr| Unit {
                    repeat: rr,
                    ..Unit::sim(m, Features::TorquesAngles, w)
                })
                .collect();
            let scores: Vec<f64> = units
                .iter()
                .map(|u| r.scores(u).map(|s| single_test(&s)))
                .collect::<Result<_>>()?;
            let (mean, std) = mean_std(&scores);
            pts.push((w as f64, mean));
            sd.push(std);
            rows[i].push(cell_std(mean, std));
            rep.records.push(rec(
                Experiment::Window,
                "sim-test",
                &units[0],
                "single",
                Some(w as f64),
                mean,
                Some(std),
                None,
            ));
        }
        chart = chart.series(Series::new(m.label(), pts).spread(sd));
    }
    rows.into_iter().for_each(|row| t.row(row));
    rep.tables.push(t);
    let file = "window.png";
    chart.save(&figures.join(file))?;
    rep.figures.push(FigureRef {
        file: format!("figures/{file}"),
        caption: "Success rate against the window length, trained and tested at each w.".into(),
    });
    rep.notes
        .push("The paper reports that all models saturate for w > 75 (a figure only).".into());
    Ok(())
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
                .push(rec(exp, dataset, &u, metric, None, v, None, pp));
        }
        t.row(row);
    }
    rep.tables.push(t);
    if generalization {
        rep.notes.push("Success: the predicted training object has the test object's shape category (circular → circle, semi-circular → half-circle, square → square, elliptical → ellipse); the other four training objects count as failures.".into());
    }
    Ok(())
}

/// The size (percent of the training object) in a generalization object's name, e.g. `circular-32`.
fn size_pct(name: &str) -> Option<f64> {
    name.rsplit('-').next()?.parse().ok()
}

fn table4(r: &Runner, p: &Protocol, figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
    let cats = categories();
    let u = Unit::sim(p.main_model, Features::TorquesAngles, VOTE_W);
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
            rep.records.push(rec(
                Experiment::Table4,
                "sim-generalization",
                &u,
                &format!("category={cat}"),
                Some(o.0),
                o.1,
                None,
                None,
            ));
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

fn realtime(r: &Runner, p: &Protocol, figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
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
            let u = Unit::sim(p.main_model, Features::TorquesAngles, w);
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
                rep.records.push(rec(
                    Experiment::Realtime,
                    dataset,
                    &u,
                    "vote",
                    Some(x),
                    v,
                    None,
                    None,
                ));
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

fn snapshots(r: &Runner, p: &Protocol, figures: &Path, rep: &mut ExperimentReport) -> Result<()> {
    let u = Unit::sim(p.main_model, Features::TorquesAngles, VOTE_W);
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
            proprio_sim::render::render_episode(
                &proprio_sim::SimConfig::default(),
                &view,
                &frames,
                &figures.join(&file),
            )?;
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
            rep.records.push(rec(
                Experiment::Snapshots,
                "sim-test",
                &u,
                &format!("certainty={obj}"),
                Some(step as f64),
                v,
                None,
                pp.map(|x| x[i]),
            ));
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

fn real(r: &Runner, p: &Protocol, rep: &mut ExperimentReport) -> Result<()> {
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
    let mut header = vec!["Feature combination (n)"];
    header.extend(p.real_models.iter().map(|m| m.label()));
    let mut t = Table::new(
        format!(
            "Table I, real hand (OpenHand, six objects, {} folds by plan, w = 100): single inference / vote over the episode / vote balanced (%, mean over folds)",
            p.real_folds
        ),
        &header,
    );
    for f in Features::TABLE1 {
        let mut row = vec![f.label().to_string()];
        for &m in &p.real_models {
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
            rep.records.push(rec(
                Experiment::Real,
                "openhand",
                &u,
                "single",
                None,
                a,
                None,
                None,
            ));
            rep.records.push(rec(
                Experiment::Real,
                "openhand",
                &u,
                "vote",
                None,
                b,
                None,
                None,
            ));
            rep.records.push(rec(
                Experiment::Real,
                "openhand",
                &u,
                "vote_balanced",
                None,
                c,
                Some(c_sd),
                None,
            ));
        }
        t.row(row);
    }
    rep.tables.push(t);
    let mut t2 = Table::new(
        "Single inference and majority vote on the real hand (torques and angles; %, mean over folds; balanced in brackets)",
        &{
            let mut h = vec!["", "w"];
            h.extend(p.real_models.iter().map(|m| m.label()));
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
        for &m in &p.real_models {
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
            rep.records.push(rec(
                Experiment::Real,
                "openhand",
                &Unit::sim(m, Features::TorquesAngles, w),
                &metric,
                None,
                v,
                None,
                None,
            ));
        }
        t2.row(row);
    }
    rep.tables.push(t2);
    rep.notes.push(format!(
        "The real recordings are not the paper's data: six other objects, episodes of varying length with plans 1–7, and one class (cyl30) half of all episodes, so the balanced score is the fairer one. Models are trained with balanced class weights on windows at stride {}, each fold holding out whole plans; the paper's numbers are not comparable cell by cell.",
        p.real_stride
    ));
    Ok(())
}
