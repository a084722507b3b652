//! How big each experiment is: the paper's protocol, and a quick one for a laptop.

use serde::{Deserialize, Serialize};

use proprio_zoo::{ModelKind, ModelSpec};

/// How long networks may train: the experiments' budget over the paper's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Budget {
    /// Maximum epochs (default: the paper's 100).
    pub epochs: Option<usize>,
    /// Early-stopping patience (default: 15).
    pub patience: Option<usize>,
}

impl Budget {
    /// `kind` with the paper's hyper-parameters, within this budget.
    pub fn spec(self, kind: ModelKind) -> ModelSpec {
        ModelSpec {
            epochs: self.epochs,
            patience: self.patience,
            ..ModelSpec::new(kind)
        }
    }
}

/// Every size and list the experiments use. [`Protocol::paper`] is the paper's §IV;
/// [`Protocol::quick`] keeps every experiment but shrinks data, repeats and epochs so that
/// the whole report takes minutes on two cores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    pub name: String,
    /// Simulated training episodes per object (paper: 5,010 over 8 objects, ≈ 626).
    pub train_episodes: usize,
    /// Simulated test episodes per object (paper: 860 over 8 objects, ≈ 108).
    pub test_episodes: usize,
    /// Simulated episodes per generalization object (paper: not stated).
    pub generalization_episodes: usize,
    /// Actions per episode (paper: 100 at 10 Hz, so 101 states).
    pub steps: usize,
    /// Pre-defined action plans shared by every object and by the test sets (paper §IV-A:
    /// "a set of pre-defined actions"; episode `k` of an object runs plan `k mod K`). `None`:
    /// a fresh random plan for every episode.
    pub plans: Option<usize>,
    /// Recording sessions of the simulated data (offsets and gains the reference removes).
    pub sessions: usize,
    /// Retrainings per point of the fraction and window-length curves (paper: 20).
    pub repeats: usize,
    /// Training-data fractions (paper: 10 % … 100 %).
    pub fractions: Vec<f64>,
    /// Window lengths of the window-length curve (paper: 10 … 100).
    pub windows: Vec<usize>,
    /// Window lengths of the real-time curves (paper: w ≤ 20 … w ≈ 75); trained as in the
    /// window-length experiment.
    pub realtime_windows: Vec<usize>,
    /// At most this many training windows per episode (evenly spaced); `None`: every window
    /// (stride 1), as the paper.
    pub train_windows_per_episode: Option<usize>,
    /// Network training budget.
    pub budget: Budget,
    /// Models of Table I and the fraction curve.
    pub table1_models: Vec<ModelKind>,
    /// Models of the window-length curve and Tables II and III (the paper drops SVM).
    pub models: Vec<ModelKind>,
    /// Model of the confusion matrix, Table IV, real-time curves and snapshots (paper: TCN).
    pub main_model: ModelKind,
    /// Models run on the real OpenHand recordings.
    pub real_models: Vec<ModelKind>,
    /// Cross-validation folds by plan on the real recordings.
    pub real_folds: usize,
    /// Training window stride on the real recordings (their episodes are long).
    pub real_stride: usize,
}

/// Number of pre-defined action plans: one, the paper's "set of pre-defined actions" (§IV-A)
/// run in every episode. With a new random plan per episode the simulator's signals carry no
/// shape a forest can learn from this little data (crates/sim/README.md measures it).
const PLANS: Option<usize> = Some(1);

impl Protocol {
    /// The paper's protocol: 5,010 training and 860 test episodes, 20 repeats, 100 epochs.
    pub fn paper() -> Protocol {
        Protocol {
            name: "paper".into(),
            train_episodes: 626,
            test_episodes: 108,
            generalization_episodes: 40,
            steps: 100,
            sessions: 8,
            repeats: 20,
            fractions: (1..=10).map(|i| i as f64 / 10.0).collect(),
            windows: vec![10, 20, 30, 40, 50, 60, 70, 75, 80, 90, 100],
            realtime_windows: vec![10, 20, 50, 75, 90],
            train_windows_per_episode: None,
            budget: Budget::default(),
            table1_models: ModelKind::ALL.to_vec(),
            models: vec![
                ModelKind::Lstm,
                ModelKind::Tcn,
                ModelKind::Rf,
                ModelKind::Fcnn,
            ],
            main_model: ModelKind::Tcn,
            real_models: ModelKind::ALL.to_vec(),
            real_folds: 7,
            real_stride: 10,
            plans: PLANS,
        }
    }

    /// Every experiment, in minutes on two cores: 40 training and 12 test episodes per object,
    /// 2 repeats, a few points per curve, one training window per episode, networks for at
    /// most 8 epochs.
    pub fn quick() -> Protocol {
        Protocol {
            name: "quick".into(),
            train_episodes: 40,
            test_episodes: 12,
            generalization_episodes: 6,
            steps: 100,
            sessions: 4,
            repeats: 2,
            fractions: vec![0.25, 0.5, 1.0],
            windows: vec![10, 20, 50, 75, 100],
            realtime_windows: vec![10, 20, 50, 75],
            train_windows_per_episode: Some(1),
            budget: Budget {
                epochs: Some(8),
                patience: Some(4),
            },
            table1_models: ModelKind::ALL.to_vec(),
            models: vec![
                ModelKind::Lstm,
                ModelKind::Tcn,
                ModelKind::Rf,
                ModelKind::Fcnn,
            ],
            main_model: ModelKind::Tcn,
            real_models: vec![ModelKind::Rf, ModelKind::Fcnn],
            real_folds: 7,
            real_stride: 50,
            plans: PLANS,
        }
    }

    /// Stride between training windows of an episode of `states` states for window `w`.
    pub fn train_stride(&self, states: usize, w: usize) -> usize {
        match self.train_windows_per_episode {
            None => 1,
            Some(k) => {
                let n = states.saturating_sub(w) + 1;
                n.div_ceil(k.max(1)).max(1)
            }
        }
    }

    /// Checks the lists are usable.
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.train_episodes >= 2,
            "need at least 2 training episodes per object"
        );
        anyhow::ensure!(
            self.test_episodes >= 1,
            "need at least 1 test episode per object"
        );
        anyhow::ensure!(self.repeats >= 1, "--repeats must be at least 1");
        anyhow::ensure!(
            self.fractions.iter().all(|f| *f > 0.0 && *f <= 1.0),
            "fractions must lie in (0, 1]"
        );
        anyhow::ensure!(
            self.windows
                .iter()
                .chain(&self.realtime_windows)
                .all(|w| *w >= 1 && *w <= self.steps + 1),
            "window lengths must lie in 1..={} (the states of an episode)",
            self.steps + 1
        );
        anyhow::ensure!(self.plans != Some(0), "need at least 1 action plan");
        anyhow::ensure!(
            self.real_folds >= 2,
            "need at least 2 folds on the real recordings"
        );
        anyhow::ensure!(
            self.real_stride >= 1,
            "real_stride = 0: the training stride on the real recordings must be at least 1"
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strides_cap_windows_per_episode() {
        let q = Protocol::quick();
        // 101 states, w = 100: two windows, one kept.
        assert_eq!(
            proprio_data::Windows::count(101, 100, q.train_stride(101, 100)),
            1
        );
        // w = 10: 92 windows, one kept.
        assert_eq!(q.train_stride(101, 10), 92);
        assert_eq!(proprio_data::Windows::count(101, 10, 92), 1);
        let mut two = q.clone();
        two.train_windows_per_episode = Some(2);
        assert_eq!(two.train_stride(101, 10), 46);
        assert_eq!(proprio_data::Windows::count(101, 10, 46), 2);
        assert_eq!(Protocol::paper().train_stride(101, 10), 1);
        q.validate().unwrap();
        Protocol::paper().validate().unwrap();
    }
}
