//! Action plans: the types and readers live in [`proprio_data::plan`] (the hand shares them,
//! without the simulator) and are re-exported here; what stays is the simulator's calibrated
//! conversion of an OpenHand recording's actions to radians ([`recorded_action_scale`]). The
//! random plans' parameters are the `[episode]` section's
//! ([`EpisodeSection::plan_params`](crate::config::EpisodeSection::plan_params)).

pub use proprio_data::plan::{
    plans_from_csv, plans_from_dataset, read_plans, ActionPlan, PlanParams, PlanSource,
};

use crate::config::SimConfig;

/// Radians of goal change per step per unit of an OpenHand recording's `action_*` value: the
/// recordings' target moves by `recorded_action_gain` × action per step (normalised units), one
/// normalised unit being `normalized_travel` turns.
pub fn recorded_action_scale(cfg: &SimConfig) -> f64 {
    cfg.actuator.recorded_action_gain * cfg.actuator.normalized_travel * std::f64::consts::TAU
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand draws random plans with `PlanParams::default()`: they are the simulator's only
    /// as long as its default `[episode]` section says the same.
    #[test]
    fn default_plan_params_are_the_simulators() {
        assert_eq!(
            SimConfig::default().episode.plan_params(),
            PlanParams::default()
        );
    }

    #[test]
    fn recordings_actions_convert_through_the_travel() {
        let cfg = SimConfig::default();
        let s = recorded_action_scale(&cfg);
        assert!(s > 0.0 && s.is_finite());
    }
}
