//! The ten experiments of §IV and the simulation against the real hand, one module each. Every module lists the units it needs
//! (`units`; units shared between experiments run once) and turns their cached scores into
//! tables, figures and records (`summarize`). [`REGISTRY`] is the one list of them.
//!
//! | # | experiment | module |
//! | --- | --- | --- |
//! | 1 | Table I: feature combinations × models | [`table1`] |
//! | 2 | confusion matrix of the main model | [`confusion`] |
//! | 3, 4 | success against the training fraction and the window length | [`curves`] |
//! | 5, 6 | Tables II and III: single inference and the majority vote | [`majority`] |
//! | 7 | Table IV: size ranges of generalization | [`table4`] |
//! | 8 | real-time curves of the vote | [`realtime`] |
//! | 9 | snapshots of certainty over one episode | [`snapshots`] |
//! | 10 | the real hand, cross-validated by plan | [`real`] |
//! | 11 | the simulation against the real hand: replays and sim-to-real | [`simreal`] |

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Result;
use proprio_recognition::EpisodeScores;
use proprio_zoo::ModelKind;

use crate::protocol::Protocol;
use crate::report::{ExperimentReport, Record};
use crate::run::{Runner, Unit, UnitScores};
use crate::score;

pub mod confusion;
pub mod curves;
pub mod majority;
pub mod real;
pub mod realtime;
pub mod simreal;
pub mod snapshots;
pub mod table1;
pub mod table4;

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
    SimReal,
}

/// Majority vote of Tables II and III: windows of `w = 75` over 25 inferences.
pub(crate) const VOTE_W: usize = 75;
pub(crate) const VOTE_T: usize = 25;

type Summarize = fn(&Runner, &Protocol, &Path, &mut ExperimentReport) -> Result<()>;

/// An experiment: its name for `--only`, its title, its units and its summary.
pub struct Spec {
    pub experiment: Experiment,
    pub id: &'static str,
    pub title: &'static str,
    pub units: fn(&Protocol) -> Vec<Unit>,
    pub summarize: Summarize,
    /// Runs on the real recordings only (skipped without them).
    pub needs_real: bool,
}

/// Every experiment, in the order of [`Experiment::ALL`].
pub const REGISTRY: [Spec; 11] = [
    Spec {
        experiment: Experiment::Table1,
        id: "table1",
        title: "Table I: feature combinations × models (single inference, w = 100)",
        units: table1::units,
        summarize: table1::summarize,
        needs_real: false,
    },
    Spec {
        experiment: Experiment::Confusion,
        id: "confusion",
        title: "Confusion matrix of the TCN over the eight objects",
        units: confusion::units,
        summarize: confusion::summarize,
        needs_real: false,
    },
    Spec {
        experiment: Experiment::Fraction,
        id: "fraction",
        title: "Success rate against the fraction of training data",
        units: curves::fraction_units,
        summarize: curves::fraction,
        needs_real: false,
    },
    Spec {
        experiment: Experiment::Window,
        id: "window",
        title: "Success rate against the window length w",
        units: curves::window_units,
        summarize: curves::window,
        needs_real: false,
    },
    Spec {
        experiment: Experiment::Table2,
        id: "table2",
        title: "Table II: single inference and majority vote",
        units: majority::units,
        summarize: majority::table2,
        needs_real: false,
    },
    Spec {
        experiment: Experiment::Table3,
        id: "table3",
        title: "Table III: generalization to new objects by shape category",
        units: majority::units,
        summarize: majority::table3,
        needs_real: false,
    },
    Spec {
        experiment: Experiment::Table4,
        id: "table4",
        title: "Table IV: size ranges of successful generalization",
        units: table4::units,
        summarize: table4::summarize,
        needs_real: false,
    },
    Spec {
        experiment: Experiment::Realtime,
        id: "realtime",
        title: "Real-time recognition: success rate as the vote accumulates",
        units: realtime::units,
        summarize: realtime::summarize,
        needs_real: false,
    },
    Spec {
        experiment: Experiment::Snapshots,
        id: "snapshots",
        title: "Snapshots: certainty over one episode",
        units: snapshots::units,
        summarize: snapshots::summarize,
        needs_real: false,
    },
    Spec {
        experiment: Experiment::Real,
        id: "real",
        title: "The real hand: OpenHand recordings, cross-validated by plan",
        units: real::units,
        summarize: real::summarize,
        needs_real: true,
    },
    Spec {
        experiment: Experiment::SimReal,
        id: "simreal",
        title: "The simulation against the real hand: the same forest on replays and recordings, and sim-to-real",
        units: simreal::units,
        summarize: simreal::summarize,
        needs_real: true,
    },
];

impl Experiment {
    pub const ALL: [Experiment; 11] = [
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
        Experiment::SimReal,
    ];

    fn spec(self) -> &'static Spec {
        &REGISTRY[self as usize]
    }

    /// The name `--only` takes.
    pub fn id(self) -> &'static str {
        self.spec().id
    }

    pub fn number(self) -> usize {
        self as usize + 1
    }

    pub fn title(self) -> &'static str {
        self.spec().title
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
                            "unknown experiment `{x}`: expected one of {} (or 1-{})",
                            Experiment::ALL.map(|e| e.id()).join(", "),
                            Experiment::ALL.len()
                        )
                    })
            })
            .collect()
    }

    /// Whether it runs on the real recordings only.
    pub fn needs_real(self) -> bool {
        self.spec().needs_real
    }

    /// The units this experiment needs.
    pub fn units(self, p: &Protocol) -> Vec<Unit> {
        (self.spec().units)(p)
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
        (self.spec().summarize)(r, &r.opts.protocol, figures, &mut rep)?;
        Ok(rep)
    }
}

/// A record of `exp` for unit `u`: its model (and whether the paper has it), features and
/// window; `.at(x)`, `.std(s)` and `.paper(p)` add the rest.
pub(crate) fn record(exp: Experiment, dataset: &str, u: &Unit, metric: &str, value: f64) -> Record {
    Record {
        experiment: exp.id().into(),
        dataset: dataset.into(),
        model: u.model.name().into(),
        features: u.features.name().into(),
        window: u.window,
        metric: metric.into(),
        x: None,
        value,
        std: None,
        paper: None,
        model_in_paper: u.model.in_paper(),
    }
}

/// The note under a table with extra columns: what they are and that nothing compares them.
pub(crate) fn extras_note(extras: &[ModelKind], flag: &str) -> String {
    let names: Vec<&str> = extras.iter().map(|m| m.label()).collect();
    let (them, columns) = if extras.len() == 1 {
        ("it", "its cells are")
    } else {
        ("them", "their cells are")
    };
    format!(
        "{} ({}) ran on the same windows as the paper's models, in the last columns; the paper has no figure for {them}, so {columns} ours alone and no difference is computed (`{flag} none` leaves {them} out).",
        names.join(" and "),
        crate::report::NOT_IN_PAPER
    )
}

/// Success of predicting class `k` of `classes`: the episode's own label.
pub(crate) fn by_class(classes: &[String]) -> impl Fn(&EpisodeScores, usize) -> bool + '_ {
    move |e, k| classes[k] == e.label
}

/// Shape category of every simulated object (training and generalization sets).
pub(crate) fn categories() -> BTreeMap<String, String> {
    proprio_sim::paper_objects()
        .into_iter()
        .chain(proprio_sim::generalization_objects())
        .map(|o| (o.name, o.category))
        .collect()
}

/// Success of predicting training class `k` for a generalization episode: same category.
pub(crate) fn by_category<'a>(
    classes: &'a [String],
    cats: &'a BTreeMap<String, String>,
) -> impl Fn(&EpisodeScores, usize) -> bool + 'a {
    move |e, k| match (cats.get(&classes[k]), cats.get(&e.label)) {
        (Some(a), Some(b)) => a == b,
        _ => false,
    }
}

/// The main model (paper: TCN) on torques and angles at window `w`, trained on the whole
/// simulated training set: the unit of experiments 2, 7, 8 and 9.
pub(crate) fn main_unit(p: &Protocol, w: usize) -> Unit {
    Unit::sim(p.main_model, crate::run::Features::TorquesAngles, w)
}

/// Single-inference success on the simulated test set.
pub(crate) fn single_test(s: &UnitScores) -> f64 {
    let ok = by_class(&s.classes);
    score::single(&s.test, s.classes.len(), &ok)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_registry_follows_the_paper_order_and_ids_parse() {
        for (i, e) in Experiment::ALL.iter().enumerate() {
            assert_eq!(REGISTRY[i].experiment, *e);
            assert_eq!(e.number(), i + 1);
            assert_eq!(Experiment::parse_list(e.id()).unwrap(), vec![*e]);
        }
        assert_eq!(
            Experiment::parse_list("table1, 10").unwrap(),
            vec![Experiment::Table1, Experiment::Real]
        );
        assert!(Experiment::parse_list("table9")
            .unwrap_err()
            .contains("table1, confusion"));
    }

    #[test]
    fn records_carry_their_unit() {
        let u = Unit::sim(
            proprio_zoo::ModelKind::Tcn,
            crate::run::Features::TorquesAngles,
            75,
        );
        let r = record(Experiment::Table2, "sim-test", &u, "vote25", 0.5)
            .at(3.0)
            .std(0.1)
            .paper(Some(0.9));
        assert_eq!(
            (
                r.experiment.as_str(),
                r.model.as_str(),
                r.window,
                r.metric.as_str()
            ),
            ("table2", "tcn", 75, "vote25")
        );
        assert_eq!(
            (r.x, r.value, r.std, r.paper, r.model_in_paper),
            (Some(3.0), 0.5, Some(0.1), Some(0.9), true)
        );
        // An extra's record never carries a paper figure, even one handed to it.
        for m in proprio_zoo::ModelKind::EXTRA {
            let x = record(
                Experiment::Table1,
                "sim-test",
                &Unit { model: m, ..u },
                "single",
                0.5,
            )
            .paper(Some(0.9));
            assert_eq!((x.paper, x.model_in_paper), (None, false), "{m}");
        }
    }
}
