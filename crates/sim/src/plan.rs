//! Action plans: per step, the angle change of each actuator (rad), `{−1°, 0, +1°}` each in the
//! paper. Random plans are primitives held for random durations; plans can also be replayed from
//! a CSV file (columns `action_1`, `action_2` in rad per step, optionally `episode` to hold many
//! plans), including the OpenHand recordings themselves (their normalised actions are converted
//! to radians through the node's travel: 1 unit = 0.7 turn).

use std::io::Read;
use std::path::Path;

use rand::Rng;

use crate::config::SimConfig;
use crate::SimError;

/// A sequence of actions, rad per control step for actuators 1 and 2.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionPlan {
    pub name: String,
    pub actions: Vec<[f64; 2]>,
}

/// Where an episode's plan comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanSource {
    /// Random primitives (see [`ActionPlan::random`]).
    Random,
    /// Replayed plans; episode `k` of an object uses plan `k mod len`.
    Replay(Vec<ActionPlan>),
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
    pub fn random(cfg: &SimConfig, steps: usize, rng: &mut impl Rng) -> ActionPlan {
        let e = &cfg.episode;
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
    /// with another simulation seed) shares when replayed with [`PlanSource::Replay`].
    pub fn fixed_set(cfg: &SimConfig, count: usize, steps: usize, seed: u64) -> Vec<ActionPlan> {
        use rand::SeedableRng;
        (0..count)
            .map(|k| {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
                    seed ^ 0x91a7_5e7_0000_0000 ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                );
                ActionPlan {
                    name: format!("plan-{k:03}"),
                    ..ActionPlan::random(cfg, steps, &mut rng)
                }
            })
            .collect()
    }
}

fn open_text(path: &Path) -> Result<String, SimError> {
    let err = |e: std::io::Error| SimError::Plan(format!("{}: {e}", path.display()));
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
/// multiplied by `rad_per_action` (see [`recorded_action_scale`]). With an `episode` column, each episode is one
/// plan (named `<plan column or episode>`), in file order; without, the file is one plan.
pub fn plans_from_csv(path: &Path, rad_per_action: f64) -> Result<Vec<ActionPlan>, SimError> {
    let text = open_text(path)?;
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let headers = rd
        .headers()
        .map_err(|e| SimError::Plan(e.to_string()))?
        .clone();
    let col = |n: &str| headers.iter().position(|h| h == n);
    let (c1, c2) = match (col("action_1"), col("action_2")) {
        (Some(a), Some(b)) => (a, b),
        _ => {
            return Err(SimError::Plan(format!(
                "{}: needs columns action_1, action_2",
                path.display()
            )))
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
        let rec = rec.map_err(|e| SimError::Plan(e.to_string()))?;
        let parse = |c: usize| -> Result<f64, SimError> {
            rec.get(c).unwrap_or("").trim().parse::<f64>().map_err(|e| {
                SimError::Plan(format!("row {:?}: {e}", rec.position().map(|p| p.line())))
            })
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
        return Err(SimError::Plan(format!("{}: no actions", path.display())));
    }
    Ok(plans)
}

/// Radians of goal change per step per unit of an OpenHand recording's `action_*` value: the
/// recordings' target moves by `recorded_action_gain` × action per step (normalised units), one
/// normalised unit being `normalized_travel` turns.
pub fn recorded_action_scale(cfg: &SimConfig) -> f64 {
    cfg.actuator.recorded_action_gain * cfg.actuator.normalized_travel * std::f64::consts::TAU
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn random_plans_use_unit_steps_and_stay_bounded() {
        let cfg = SimConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let p = ActionPlan::random(&cfg, 500, &mut rng);
        assert_eq!(p.actions.len(), 500);
        let step = cfg.episode.action_step;
        let mut off = [0.0f64; 2];
        for a in &p.actions {
            for i in 0..2 {
                assert!([0.0, step, -step].contains(&a[i]));
                off[i] += a[i];
                assert!(off[i].abs() <= cfg.episode.max_excursion + 1e-9);
            }
        }
    }

    #[test]
    fn fixed_plan_sets_depend_on_their_seed_only() {
        let cfg = SimConfig::default();
        let a = ActionPlan::fixed_set(&cfg, 3, 50, 7);
        assert_eq!(a, ActionPlan::fixed_set(&cfg, 3, 50, 7));
        assert_eq!(a[2].name, "plan-002");
        assert!(a.iter().all(|p| p.actions.len() == 50));
        assert_ne!(a[0].actions, a[1].actions);
        assert_ne!(
            a[0].actions,
            ActionPlan::fixed_set(&cfg, 1, 50, 8)[0].actions
        );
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
}
