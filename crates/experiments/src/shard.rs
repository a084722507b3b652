//! Shards of a reproduction, for a cluster (`proprio reproduce --shard I/N`, scripts/slurm):
//! every unit's expected cost, and a deterministic partition of the units into `N` shards of
//! about equal cost. Every shard computes the same partition from the same protocol and
//! experiments, so that no two shards take one unit and together they take every one; a report
//! run afterwards finds them all in the cache.

use std::fmt;

use proprio_data::Windows;
use proprio_zoo::ModelKind;

use crate::protocol::Protocol;
use crate::run::{fraction_take, Split, Unit};

/// Share `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Shard `index` of `count`: `1 ≤ index ≤ count`.
    pub fn new(index: usize, count: usize) -> Result<Shard, String> {
        if count == 0 {
            return Err("N must be at least 1".into());
        }
        if index == 0 || index > count {
            return Err(format!(
                "I must lie in 1..={count} (shards are numbered from 1), not {index}"
            ));
        }
        Ok(Shard { index, count })
    }

    /// Parses `I/N`, e.g. `2/8`.
    pub fn parse(s: &str) -> Result<Shard, String> {
        let bad = || format!("`{s}`: expected I/N, shard I of N (1 ≤ I ≤ N), e.g. 2/8");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let i: usize = i.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        Shard::new(i, n)
    }

    /// This shard's units of `units` (all the units of the run, in their order), in that order.
    pub fn share(self, p: &Protocol, units: &[Unit]) -> Vec<Unit> {
        let costs: Vec<u64> = units.iter().map(|u| cost_ms(p, u)).collect();
        partition(&costs, self.count)
            .swap_remove(self.index - 1)
            .into_iter()
            .map(|i| units[i])
            .collect()
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Longest processing time first: the items by falling cost (ties in their given order), each
/// to the shard with the least cost so far (ties: the lowest). Returns each of the `n` shards'
/// item indices, ascending. Integer costs, so that every machine computes the same partition;
/// the costliest shard exceeds the mean by less than the costliest item.
pub fn partition(costs: &[u64], n: usize) -> Vec<Vec<usize>> {
    assert!(n >= 1, "at least one shard");
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[b].cmp(&costs[a]).then(a.cmp(&b)));
    let mut load = vec![0u64; n];
    let mut out = vec![Vec::new(); n];
    for i in order {
        let s = (0..n).min_by_key(|&s| (load[s], s)).expect("n ≥ 1");
        load[s] += costs[i];
        out[s].push(i);
    }
    for v in &mut out {
        v.sort_unstable();
    }
    out
}

/// Seconds of a unit's fit per training window (times the epochs for a network) and per
/// squared training window, on the 2-core dev machine. The only measurements there are:
/// README.md ("Reproducing the paper", `--quick`: 320 training windows, 8 epochs; the real
/// recordings: 7,500 training windows per fold at stride 50) and crates/neural/README.md (the
/// networks' bench). Only their ratios matter to a partition.
fn rate(m: ModelKind) -> (f64, f64) {
    match m {
        // A quick LSTM fit (320 windows × 8 epochs) took 14 s with the step-by-step layer; with
        // the fused one (17 Dec) 0.75 of a quick TCN fit at w = 100 in the same run (the five
        // units of each in docs/reproduce-quick's run on fit 15: 3.8 s against 5.0 s, from
        // their bundles' times), so 0.75 × 7.6 s.
        ModelKind::Lstm => (0.75 * 7.6 / (320.0 * 8.0), 0.0),
        // A quick TCN fit at w = 100: 7.6 s for 320 windows × 8 epochs.
        ModelKind::Tcn => (7.6 / (320.0 * 8.0), 0.0),
        // The bench: 45,722-50,045 training windows a second.
        ModelKind::Fcnn => (1.0 / 48_000.0, 0.0),
        // The real recordings: RF and FC-NN 188 s for their 35 units each of 7,500 windows;
        // FC-NN's share (7,500 × 8 at the rate above) is about 1 s a unit.
        ModelKind::Rf => ((188.0 / 35.0 - 1.25) / 7_500.0, 0.0),
        // Quick Table I: 89 s for its 20 units leave about 0.5 s a fit of 320 windows after the
        // networks and the forest; a kernel machine is quadratic in its training windows.
        ModelKind::Svm => (0.0, 0.5 / (320.0 * 320.0)),
        // 0.25 s a quick unit (320 windows), 160 s one on the real recordings (7,500): the
        // square of the windows fits both.
        ModelKind::MiniRocket => (0.0, 160.0 / (7_500.0 * 7_500.0)),
        // 2.25 s a quick unit, 426 s a real one: a·n + b·n² through (320, 2.25) and (7,500, 426).
        ModelKind::MultiRocketHydra => (4.8e-3, 6.9e-6),
    }
}

/// Seconds of a unit beside its fit: reading the data, scoring, writing the bundle.
const UNIT_OVERHEAD_S: f64 = 0.5;

/// The real recordings (OpenHand, `../shared/data/openhand`) before they are read: 1,450
/// episodes (docs/reproduce-quick's provenance) of a length that gives the 7,500 training
/// windows per fold measured at stride 50 and w = 100 (README.md).
const REAL_EPISODES: f64 = 1_450.0;
const REAL_MEAN_STATES: f64 = 350.0;

/// Training windows of a unit (an estimate on the real recordings).
pub fn train_windows(p: &Protocol, u: &Unit) -> f64 {
    let states = p.steps + 1;
    let train_share = p.real_folds.saturating_sub(1) as f64 / p.real_folds.max(1) as f64;
    let per_sim_episode = |stride| Windows::count(states, u.window, stride) as f64;
    match u.split {
        Split::Sim { fraction_pct, .. } => {
            let take = fraction_take(fraction_pct as f64 / 100.0, p.train_episodes);
            let episodes = take * paper_objects();
            episodes as f64 * per_sim_episode(p.train_stride(states, u.window))
        }
        Split::Real { .. } => {
            let starts = (REAL_MEAN_STATES - u.window as f64).max(0.0);
            REAL_EPISODES * train_share * (starts / p.real_stride as f64 + 1.0)
        }
        // Replays (and the real episodes cut to them) have the simulated episodes' length.
        Split::Replay { .. } | Split::RealReplayed { .. } => {
            REAL_EPISODES * train_share * per_sim_episode(p.real_stride)
        }
        Split::SimToReal => REAL_EPISODES * per_sim_episode(p.real_stride),
    }
}

/// Expected seconds of a unit on the 2-core dev machine ([`rate`]): a network's time grows with
/// its training windows and epochs, the others' with their windows (and their square). The
/// rates were measured at w = 100; a window's own cost is taken to grow with its length.
pub fn cost_s(p: &Protocol, u: &Unit) -> f64 {
    let n = train_windows(p, u);
    let (per_window, per_square) = rate(u.model);
    let epochs = if u.model.is_network() {
        p.budget.spec(u.model).epochs.unwrap_or_else(default_epochs) as f64
    } else {
        1.0
    };
    let length = u.window as f64 / 100.0;
    UNIT_OVERHEAD_S + per_window * length * n * epochs + per_square * n * n
}

/// [`cost_s`] in whole milliseconds (at least 1): what [`partition`] balances.
pub fn cost_ms(p: &Protocol, u: &Unit) -> u64 {
    ((cost_s(p, u) * 1000.0).round() as u64).max(1)
}

/// The number of the paper's objects (built once: [`cost_s`] runs for every unit).
fn paper_objects() -> usize {
    static N: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *N.get_or_init(|| proprio_sim::paper_objects().len())
}

/// The networks' epochs when the budget sets none.
fn default_epochs() -> usize {
    proprio_neural::NeuralParams::new(proprio_neural::Network::Tcn).epochs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::Experiment;

    fn every_unit(p: &Protocol) -> Vec<Unit> {
        crate::units(&Experiment::ALL, p, true)
    }

    #[test]
    fn shards_parse_and_refuse_bad_values() {
        assert_eq!(Shard::parse("2/8").unwrap(), Shard { index: 2, count: 8 });
        assert_eq!(Shard::parse(" 1 / 1 ").unwrap(), Shard::new(1, 1).unwrap());
        assert_eq!(Shard::parse("3/3").unwrap().to_string(), "3/3");
        for (s, expect) in [
            ("0/3", "numbered from 1"),
            ("4/3", "1..=3"),
            ("1/0", "at least 1"),
            ("0/0", "at least 1"),
            ("2", "expected I/N"),
            ("a/3", "expected I/N"),
            ("1/b", "expected I/N"),
            ("-1/3", "expected I/N"),
            ("1/2/3", "expected I/N"),
            ("", "expected I/N"),
        ] {
            let e = Shard::parse(s).unwrap_err();
            assert!(e.contains(expect), "{s}: {e}");
        }
    }

    /// Every unit in exactly one shard, the same partition every time, and no shard's cost
    /// more than the costliest unit above the mean: on the paper's protocol and the quick one.
    #[test]
    fn shards_cover_every_unit_once_deterministically_and_balanced() {
        for p in [Protocol::paper(), Protocol::quick()] {
            let units = every_unit(&p);
            assert!(units.len() > 100, "{}: {} units", p.name, units.len());
            let costs: Vec<u64> = units.iter().map(|u| cost_ms(&p, u)).collect();
            let largest = *costs.iter().max().unwrap();
            let total: u64 = costs.iter().sum();
            for n in [1, 2, 3, 7, 16, 64, units.len() + 5] {
                let parts = partition(&costs, n);
                assert_eq!(
                    parts,
                    partition(&costs, n),
                    "{} {n}: not deterministic",
                    p.name
                );
                assert_eq!(parts.len(), n);
                let mut seen = vec![0; units.len()];
                for part in &parts {
                    for &i in part {
                        seen[i] += 1;
                    }
                }
                assert!(seen.iter().all(|&k| k == 1), "{} {n}: {seen:?}", p.name);
                let mean = total as f64 / n as f64;
                for part in &parts {
                    let load: u64 = part.iter().map(|&i| costs[i]).sum();
                    assert!(
                        load as f64 <= mean + largest as f64,
                        "{} {n}: {load} > {mean} + {largest}",
                        p.name
                    );
                }
                // The shards' own lists are the partition's.
                if n > 16 {
                    continue;
                }
                let shares: Vec<Vec<Unit>> = (1..=n)
                    .map(|i| Shard::new(i, n).unwrap().share(&p, &units))
                    .collect();
                let flat: usize = shares.iter().map(Vec::len).sum();
                assert_eq!(flat, units.len());
                for (share, part) in shares.iter().zip(&parts) {
                    assert_eq!(*share, part.iter().map(|&i| units[i]).collect::<Vec<_>>());
                }
            }
        }
    }

    /// Balanced by cost, not by count: one costly unit is a shard of its own; and on the
    /// paper's protocol as many units in each shard (in order, an eighth each) would leave the
    /// costliest shard far above the cheapest, where the partition's stay within a percent.
    #[test]
    fn shards_balance_cost_not_count() {
        assert_eq!(
            partition(&[1, 1, 10, 1, 1, 1, 1, 1, 1, 1, 1], 2),
            vec![vec![2], vec![0, 1, 3, 4, 5, 6, 7, 8, 9, 10]]
        );
        let p = Protocol::paper();
        let units = every_unit(&p);
        let costs: Vec<u64> = units.iter().map(|u| cost_ms(&p, u)).collect();
        let spread = |parts: &[Vec<usize>]| {
            let loads: Vec<u64> = parts
                .iter()
                .map(|part| part.iter().map(|&i| costs[i]).sum())
                .collect();
            *loads.iter().max().unwrap() as f64 / *loads.iter().min().unwrap() as f64
        };
        let eighth = units.len().div_ceil(8);
        let by_count: Vec<Vec<usize>> = (0..units.len())
            .collect::<Vec<_>>()
            .chunks(eighth)
            .map(<[usize]>::to_vec)
            .collect();
        let ours = spread(&partition(&costs, 8));
        let theirs = spread(&by_count);
        assert!(ours < 1.01 && theirs > 2.0, "{ours} against {theirs}");
    }

    /// The README's estimates, from the cost table (printed with `--nocapture`): the paper's
    /// protocol takes more than a month on the 2-core machine (and so long on N of them); the
    /// quick one what it was measured to take.
    #[test]
    fn the_cost_table_gives_the_quick_runs_time_and_the_paper_more_than_a_month() {
        let p = Protocol::paper();
        let units = every_unit(&p);
        let total: f64 = units.iter().map(|u| cost_s(&p, u)).sum();
        let mut by_model = std::collections::BTreeMap::new();
        for u in &units {
            *by_model.entry(u.model.name()).or_insert(0.0) += cost_s(&p, u) / 86_400.0;
        }
        let largest = units.iter().map(|u| cost_s(&p, u)).fold(0.0, f64::max);
        eprintln!(
            "paper protocol: {} units, {:.0} days on 2 cores (largest unit {:.1} days); by model (days): {by_model:.1?}",
            units.len(),
            total / 86_400.0,
            largest / 86_400.0
        );
        // The costliest shard of N, in days: the run's wall time on N such machines.
        let costs: Vec<u64> = units.iter().map(|u| cost_ms(&p, u)).collect();
        for n in [8, 16, 32, 64, 128, 256] {
            let makespan = partition(&costs, n)
                .iter()
                .map(|part| part.iter().map(|&i| costs[i]).sum::<u64>())
                .max()
                .unwrap();
            eprintln!("  {n} shards: {:.1} days", makespan as f64 / 86_400_000.0);
        }
        assert!(total > 30.0 * 86_400.0, "{total} s");
        // The quick run measured: 567-639 s of experiments (docs/reproduce-quick, README.md).
        let q = Protocol::quick();
        let quick: f64 = every_unit(&q).iter().map(|u| cost_s(&q, u)).sum();
        eprintln!("quick protocol: {quick:.0} s");
        assert!((300.0..1_200.0).contains(&quick), "{quick} s");
    }

    /// The cost table's order: on the same windows a network costs more than a forest, a TCN
    /// more than the fused LSTM; more windows and more epochs cost more.
    #[test]
    fn costs_follow_model_windows_and_epochs() {
        let p = Protocol::quick();
        let u = |m| Unit::sim(m, crate::run::Features::TorquesAngles, 100);
        let c = |p: &Protocol, u: &Unit| cost_s(p, u);
        assert!(c(&p, &u(ModelKind::Tcn)) > c(&p, &u(ModelKind::Lstm)));
        assert!(c(&p, &u(ModelKind::Lstm)) > c(&p, &u(ModelKind::Rf)));
        assert!(c(&p, &u(ModelKind::Rf)) > c(&p, &u(ModelKind::Fcnn)));
        let mut more = p.clone();
        more.train_episodes *= 4;
        assert!(c(&more, &u(ModelKind::Svm)) > 4.0 * c(&p, &u(ModelKind::Svm)));
        let mut longer = p.clone();
        longer.budget.epochs = Some(80);
        assert!(c(&longer, &u(ModelKind::Tcn)) > 5.0 * c(&p, &u(ModelKind::Tcn)));
        assert_eq!(c(&longer, &u(ModelKind::Rf)), c(&p, &u(ModelKind::Rf)));
        let half = Unit {
            split: Split::Sim {
                fraction_pct: 50,
                part: 1,
            },
            ..u(ModelKind::Tcn)
        };
        assert!(c(&p, &half) < c(&p, &u(ModelKind::Tcn)));
        // The paper's budget: 100 epochs unless set.
        let paper = Protocol::paper();
        assert_eq!(paper.budget.epochs, None);
        assert_eq!(default_epochs(), 100);
        let real = Unit {
            split: Split::Real { fold: 0 },
            ..u(ModelKind::Rf)
        };
        // About the measured 7,500 training windows per fold at stride 50.
        let w = train_windows(&p, &real);
        assert!((7_000.0..8_000.0).contains(&w), "{w}");
    }
}
