//! Action plans: per step, the angle change of each actuator (rad), `{−1°, 0, +1°}` each in the
//! paper. Random plans are primitives held for random durations ([`ActionPlan::random`], with
//! the [`PlanParams`] of the simulator's `[episode]` section); plans can also be read from a CSV
//! file ([`plans_from_csv`]: columns `action_1`, `action_2` in rad per step, optionally
//! `episode` to hold many plans), including the OpenHand recordings themselves (their
//! normalised actions are converted to radians by the caller's `rad_per_action`), or from the
//! actions of a Parquet dataset's episodes ([`plans_from_dataset`]).
//!
//! [`PlanSource`] says where the plan of each episode comes from; the simulator
//! (`proprio simulate`) and the hand (`proprio live`, `proprio record`) share it.
//!
//! ```
//! use proprio_data::plan::{ActionPlan, PlanParams, PlanSource};
//! let fixed = ActionPlan::fixed_set(&PlanParams::default(), 2, 50, 7);
//! assert_eq!(fixed[1].name, "plan-001");
//! let seeded = PlanSource::Seeded { steps: 30, seed: 4 };
//! assert_eq!(seeded.plan(0).unwrap().actions.len(), 30);
//! assert!(PlanSource::Random.plan(0).is_none()); // drawn from the caller's generator
//! ```

use std::io::Read;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{DataError, Role};

/// A sequence of actions, rad per control step for actuators 1 and 2.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionPlan {
    pub name: String,
    pub actions: Vec<[f64; 2]>,
}

/// The parameters of random plans: those of the simulator's `[episode]` section
/// (`proprio_sim::config::EpisodeSection::plan_params`; the defaults are the paper's, and a test
/// of the simulator checks that its default configuration gives these).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanParams {
    /// Rad per step of a primitive's non-zero component (paper §IV-A: 1°).
    pub action_step: f64,
    /// A random plan keeps each goal within this of the grasp goal (rad).
    pub max_excursion: f64,
    /// Each primitive is held `primitive_min_steps..=primitive_max_steps` steps.
    pub primitive_min_steps: usize,
    pub primitive_max_steps: usize,
}

impl Default for PlanParams {
    fn default() -> Self {
        PlanParams {
            action_step: 1f64.to_radians(),
            max_excursion: 0.30,
            primitive_min_steps: 3,
            primitive_max_steps: 12,
        }
    }
}

/// Where the plan of each episode comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanSource {
    /// Random primitives drawn from the caller's generator (the simulator draws each episode's
    /// plan from that episode's own random stream): [`PlanSource::plan`] gives `None`.
    Random,
    /// Random primitives of `steps` actions with the default [`PlanParams`]; episode `k` uses a
    /// generator seeded with `seed + k`, and its plan is named `random<seed + k>`.
    Seeded { steps: usize, seed: u64 },
    /// Given plans (read from a file, or [`ActionPlan::fixed_set`]); episode `k` uses plan
    /// `k mod count`, cut to `steps` if given.
    Plans {
        plans: Vec<ActionPlan>,
        steps: Option<usize>,
    },
}

impl PlanSource {
    /// Plans read from `path` (see [`read_plans`]: CSV, or the actions of a Parquet dataset's
    /// episodes), cut to `steps` if given. `rad_per_action` converts an OpenHand recording's
    /// actions to radians (`proprio_sim::plan::recorded_action_scale`).
    pub fn read(
        path: &Path,
        steps: Option<usize>,
        rad_per_action: f64,
    ) -> Result<PlanSource, DataError> {
        Ok(PlanSource::Plans {
            plans: read_plans(path, rad_per_action)?,
            steps,
        })
    }

    /// The plan of episode `k`, where the source fixes it; `None` for [`PlanSource::Random`]
    /// (whose plans come from the caller's generator) and for an empty list of plans.
    pub fn plan(&self, k: usize) -> Option<ActionPlan> {
        match self {
            PlanSource::Random => None,
            PlanSource::Seeded { steps, seed } => {
                let seed = seed.wrapping_add(k as u64);
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let p = ActionPlan::random(&PlanParams::default(), *steps, &mut rng);
                Some(ActionPlan {
                    name: format!("random{seed}"),
                    ..p
                })
            }
            PlanSource::Plans { plans, steps } => {
                let p = plans.get(k % plans.len().max(1))?;
                Some(ActionPlan {
                    name: p.name.clone(),
                    actions: p
                        .actions
                        .iter()
                        .take(steps.unwrap_or(usize::MAX))
                        .copied()
                        .collect(),
                })
            }
        }
    }
}

/// The primitives of random plans (in units of one action step) and their weights: move the
/// object towards either finger (one actuator pulls, the other releases), squeeze, relax, stall,
/// or move one finger.
const PRIMITIVES: [([i8; 2], f64); 9] = [
    ([1, -1], 0.22),
    ([-1, 1], 0.22),
    ([1, 1], 0.08),
    ([-1, -1], 0.08),
    ([0, 0], 0.12),
    ([1, 0], 0.07),
    ([0, 1], 0.07),
    ([-1, 0], 0.07),
    ([0, -1], 0.07),
];

impl ActionPlan {
    /// A random plan of `steps` actions: primitives held for `primitive_min_steps..=max` steps;
    /// a component that would take its actuator's goal further than `max_excursion` from the
    /// grasp goal is replaced by 0 (so a plan neither crushes nor opens the grasp without bound).
    pub fn random(params: &PlanParams, steps: usize, rng: &mut impl Rng) -> ActionPlan {
        let e = params;
        let total: f64 = PRIMITIVES.iter().map(|p| p.1).sum();
        let mut actions = Vec::with_capacity(steps);
        let mut offset = [0i64; 2];
        let lim = (e.max_excursion / e.action_step).floor() as i64;
        while actions.len() < steps {
            let mut u = rng.random::<f64>() * total;
            let mut prim = PRIMITIVES[0].0;
            for (p, w) in PRIMITIVES {
                if u < w {
                    prim = p;
                    break;
                }
                u -= w;
            }
            let hold = rng.random_range(e.primitive_min_steps..=e.primitive_max_steps);
            for _ in 0..hold {
                if actions.len() == steps {
                    break;
                }
                let mut a = [0.0; 2];
                for i in 0..2 {
                    let d = prim[i] as i64;
                    if (offset[i] + d).abs() <= lim {
                        offset[i] += d;
                        a[i] = d as f64 * e.action_step;
                    }
                }
                actions.push(a);
            }
        }
        ActionPlan {
            name: "random".into(),
            actions,
        }
    }

    /// `count` random plans of `steps` actions drawn from `seed` alone, named `plan-000`, ...:
    /// the paper's pre-defined action sequences, which every object (and a test set simulated
    /// with another simulation seed) shares when replayed with [`PlanSource::Plans`].
    pub fn fixed_set(
        params: &PlanParams,
        count: usize,
        steps: usize,
        seed: u64,
    ) -> Vec<ActionPlan> {
        (0..count)
            .map(|k| {
                let mut rng = ChaCha8Rng::seed_from_u64(
                    seed ^ 0x91a7_5e7_0000_0000 ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                );
                ActionPlan {
                    name: format!("plan-{k:03}"),
                    ..ActionPlan::random(params, steps, &mut rng)
                }
            })
            .collect()
    }
}

/// Reads plans from a file: a Parquet dataset (`.parquet`, see [`plans_from_dataset`]) or CSV
/// (plain or `.gz`, see [`plans_from_csv`]).
pub fn read_plans(path: &Path, rad_per_action: f64) -> Result<Vec<ActionPlan>, DataError> {
    if path.extension().and_then(|e| e.to_str()) == Some("parquet") {
        plans_from_dataset(path)
    } else {
        plans_from_csv(path, rad_per_action)
    }
}

fn open_text(path: &Path) -> Result<String, DataError> {
    let err = |e: std::io::Error| DataError::io(path, e);
    let mut f = std::fs::File::open(path).map_err(err)?;
    let mut text = String::new();
    if path.to_string_lossy().ends_with(".gz") {
        flate2::read::GzDecoder::new(f)
            .read_to_string(&mut text)
            .map_err(err)?;
    } else {
        f.read_to_string(&mut text).map_err(err)?;
    }
    Ok(text)
}

/// Reads plans from a CSV file (plain or `.gz`). Columns `action_1`, `action_2` are rad per step,
/// except in an OpenHand recording (recognised by its `actuator_pos_1` column), whose actions are
/// multiplied by `rad_per_action` (`proprio_sim::plan::recorded_action_scale`). With an
/// `episode` column, each episode is one plan (named `<plan column or episode>`), in file order;
/// without, the file is one plan.
pub fn plans_from_csv(path: &Path, rad_per_action: f64) -> Result<Vec<ActionPlan>, DataError> {
    let text = open_text(path)?;
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let headers = rd
        .headers()
        .map_err(|e| DataError::at(path, Some(1), None, e.to_string()))?
        .clone();
    let col = |n: &str| headers.iter().position(|h| h == n);
    let (c1, c2) = match (col("action_1"), col("action_2")) {
        (Some(a), Some(b)) => (a, b),
        _ => {
            return Err(DataError::at(
                path,
                None,
                None,
                "needs columns action_1, action_2",
            ))
        }
    };
    let scale = if col("actuator_pos_1").is_some() {
        rad_per_action
    } else {
        1.0
    };
    let (ce, cp) = (col("episode"), col("plan"));
    let mut plans: Vec<ActionPlan> = Vec::new();
    let mut current: Option<String> = None;
    for rec in rd.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line());
            DataError::at(path, line, None, e.to_string())
        })?;
        let line = rec.position().map(|p| p.line());
        let parse = |c: usize| -> Result<f64, DataError> {
            let v = rec.get(c).unwrap_or("").trim();
            v.parse::<f64>()
                .map_err(|e| DataError::at(path, line, Some(&headers[c]), format!("`{v}`: {e}")))
        };
        let a = [parse(c1)? * scale, parse(c2)? * scale];
        let ep = ce.map(|c| rec.get(c).unwrap_or("").to_string());
        if plans.is_empty() || ep != current {
            let name = match (cp, &ep) {
                (Some(c), _) => format!("plan{}", rec.get(c).unwrap_or("?")),
                (None, Some(e)) => e.clone(),
                (None, None) => "file".into(),
            };
            plans.push(ActionPlan {
                name,
                actions: Vec::new(),
            });
            current = ep;
        }
        plans.last_mut().unwrap().actions.push(a);
    }
    if plans.is_empty() {
        return Err(DataError::at(path, None, None, "no actions"));
    }
    Ok(plans)
}

/// The action plans of a Parquet dataset's episodes (e.g. of `proprio simulate --plans K` or
/// `proprio record`): the two action channels of every state but the last (which carries no
/// action), in rad per step; one plan per distinct `plan` metadata value (else per episode), in
/// file order.
pub fn plans_from_dataset(path: &Path) -> Result<Vec<ActionPlan>, DataError> {
    let ds = crate::io::read_parquet(path, &Default::default())?;
    let cols: Vec<usize> = ds
        .channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.role == Role::Action)
        .map(|(i, _)| i)
        .collect();
    if cols.len() != 2 {
        return Err(DataError::at(
            path,
            None,
            None,
            format!(
                "a plan needs two action channels; the dataset has {}",
                cols.len()
            ),
        ));
    }
    let mut plans: Vec<ActionPlan> = Vec::new();
    for ep in &ds.episodes {
        let name = ep.get("plan").unwrap_or(&ep.id).to_string();
        if ep.len() < 2 || plans.iter().any(|p| p.name == name) {
            continue;
        }
        let actions = (0..ep.len() - 1)
            .map(|t| {
                let s = ep.state(t);
                [s[cols[0]], s[cols[1]]]
            })
            .collect();
        plans.push(ActionPlan { name, actions });
    }
    if plans.is_empty() {
        return Err(DataError::at(
            path,
            None,
            None,
            "no episode of two states or more to take a plan from",
        ));
    }
    Ok(plans)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Channel, Dataset, Episode};

    #[test]
    fn random_plans_use_unit_steps_and_stay_bounded() {
        let params = PlanParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let p = ActionPlan::random(&params, 500, &mut rng);
        assert_eq!(p.actions.len(), 500);
        let step = params.action_step;
        let mut off = [0.0f64; 2];
        for a in &p.actions {
            for i in 0..2 {
                assert!([0.0, step, -step].contains(&a[i]));
                off[i] += a[i];
                assert!(off[i].abs() <= params.max_excursion + 1e-9);
            }
        }
    }

    #[test]
    fn fixed_plan_sets_depend_on_their_seed_only() {
        let params = PlanParams::default();
        let a = ActionPlan::fixed_set(&params, 3, 50, 7);
        assert_eq!(a, ActionPlan::fixed_set(&params, 3, 50, 7));
        assert_eq!(a[2].name, "plan-002");
        assert!(a.iter().all(|p| p.actions.len() == 50));
        assert_ne!(a[0].actions, a[1].actions);
        assert_ne!(
            a[0].actions,
            ActionPlan::fixed_set(&params, 1, 50, 8)[0].actions
        );
    }

    /// The generator's output is pinned: simulated datasets and the README's figures depend on
    /// these exact plans.
    #[test]
    fn random_plans_are_pinned() {
        let a = &ActionPlan::fixed_set(&PlanParams::default(), 1, 40, 0)[0];
        let s: String = a
            .actions
            .iter()
            .map(|a| {
                let c = |v: f64| match v.partial_cmp(&0.0) {
                    Some(std::cmp::Ordering::Greater) => '+',
                    Some(std::cmp::Ordering::Less) => '-',
                    _ => '0',
                };
                format!("{}{}", c(a[0]), c(a[1]))
            })
            .collect::<Vec<_>>()
            .join(" ");
        assert_eq!(s, PINNED_FIXED_SET_0, "{s}");
    }

    const PINNED_FIXED_SET_0: &str = "+- +- +- +- +- +- +- +- -+ -+ -+ -+ -+ -+ -+ -+ -+ -+ +- +- +- +- +- +- +- 0- 0- 0- 0- 0- -+ -+ -+ -+ -+ -+ -+ -+ -+ -+";

    #[test]
    fn seeded_plans_are_seeded_per_episode() {
        let p = PlanSource::Seeded { steps: 30, seed: 4 };
        assert_eq!(p.plan(0), p.plan(0));
        assert_ne!(p.plan(0).unwrap().actions, p.plan(1).unwrap().actions);
        assert_eq!(p.plan(2).unwrap().actions.len(), 30);
        assert_eq!(p.plan(2).unwrap().name, "random6");
        assert_eq!(PlanSource::Random.plan(0), None);
        let none = PlanSource::Plans {
            plans: Vec::new(),
            steps: None,
        };
        assert_eq!(none.plan(3), None);
    }

    #[test]
    fn csv_plans_split_by_episode() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        std::fs::write(
            &p,
            "episode,action_1,action_2\na,0.01,0\na,0,-0.01\nb,0,0\n",
        )
        .unwrap();
        let plans = plans_from_csv(&p, 4.4).unwrap();
        assert_eq!(plans.len(), 2);
        assert_eq!(plans[0].actions, vec![[0.01, 0.0], [0.0, -0.01]]);
    }

    #[test]
    fn csv_errors_name_the_file_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.csv");
        std::fs::write(&p, "action_1,action_2\n0.01,0\n0,zero\n").unwrap();
        let e = plans_from_csv(&p, 1.0).unwrap_err().to_string();
        assert!(
            e.contains("bad.csv:3") && e.contains("action_2") && e.contains("zero"),
            "{e}"
        );
        std::fs::write(&p, "a,b\n1,2\n").unwrap();
        let e = plans_from_csv(&p, 1.0).unwrap_err().to_string();
        assert!(e.contains("bad.csv") && e.contains("action_1"), "{e}");
        let e = PlanSource::read(&dir.path().join("none.csv"), None, 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.csv"), "{e}");
    }

    #[test]
    fn plans_come_from_a_datasets_actions() {
        let channels = vec![
            Channel::new("j1.angle", Role::Angle),
            Channel::new("j2.angle", Role::Angle),
            Channel::new("j1.torque", Role::Torque),
            Channel::new("j2.torque", Role::Torque),
            Channel::new("j1.action", Role::Action),
            Channel::new("j2.action", Role::Action),
        ];
        // Two episodes of plan `a` (one plan), one of plan `b`; rows: angles, torques, actions.
        let row = |a: f64, b: f64| vec![0.1, 0.2, 0.3, 0.4, a, b];
        let ep = |id: &str, plan: &str, k: f64| {
            let rows = [row(k, -k), row(2.0 * k, 0.0), row(0.0, 0.0)].concat();
            Episode::new(id, "x", 6, rows).with_meta("plan", plan)
        };
        let ds = Dataset::new(
            channels,
            vec![ep("e0", "a", 0.01), ep("e1", "a", 0.5), ep("e2", "b", 0.02)],
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.parquet");
        crate::io::write_parquet(&ds, &path).unwrap();
        let src = PlanSource::read(&path, None, 1.0).unwrap();
        let a = src.plan(0).unwrap();
        assert_eq!(a.name, "a");
        assert_eq!(a.actions, vec![[0.01, -0.01], [0.02, 0.0]]);
        assert_eq!(src.plan(1).unwrap().name, "b");
        assert_eq!(src.plan(2).unwrap(), a);
        let cut = PlanSource::read(&path, Some(1), 1.0).unwrap();
        assert_eq!(cut.plan(1).unwrap().actions, vec![[0.02, -0.02]]);
    }
}
