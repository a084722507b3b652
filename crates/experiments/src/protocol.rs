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
    /// Models beyond the paper (of [`ModelKind::EXTRA`]) run after the paper's in Table I, as
    /// extra columns marked "not in the paper" with no paper figure beside them
    /// ([`Protocol::table1_columns`]). Left out of the cache's tag, as `real_extras`: their
    /// units are keyed by model like every other, so a run with other extras reuses every
    /// cached unit of the paper's models (and an empty list serializes as nothing, keeping the
    /// tags of caches made before the field).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extras: Vec<ModelKind>,
    /// Models beyond the paper run after `real_models` on the real recordings, marked as in
    /// Table I ([`Protocol::real_columns`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub real_extras: Vec<ModelKind>,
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
    /// The paper's protocol: 5,010 training and 860 test episodes, 20 repeats, 100 epochs;
    /// and both extras beside the paper's models in Table I and on the real recordings.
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
            extras: ModelKind::EXTRA.to_vec(),
            real_extras: ModelKind::EXTRA.to_vec(),
            real_folds: 7,
            real_stride: 10,
            plans: PLANS,
        }
    }

    /// Every experiment, in minutes on two cores: 40 training and 12 test episodes per object,
    /// 2 repeats, a few points per curve, one training window per episode, networks for at
    /// most 8 epochs; both extras in Table I, none on the real recordings.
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
            // Both extras in Table I (seconds on the quick data), none on the real recordings:
            // there a unit of MiniRocket took 3 minutes and one of MultiRocket-Hydra 10 (7,500
            // windows per fold at stride 50; 35 units each), where RF's and FC-NN's 70 took 3
            // minutes together (README.md, "Reproducing the paper"). `--real-extras` adds them.
            extras: ModelKind::EXTRA.to_vec(),
            real_extras: vec![],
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

    /// Table I's columns: the paper's models, then the extras.
    pub fn table1_columns(&self) -> Vec<ModelKind> {
        self.table1_models
            .iter()
            .chain(&self.extras)
            .copied()
            .collect()
    }

    /// The columns of the real recordings' tables: the paper's models, then the extras.
    pub fn real_columns(&self) -> Vec<ModelKind> {
        self.real_models
            .iter()
            .chain(&self.real_extras)
            .copied()
            .collect()
    }

    /// Parses `--extras` and `--real-extras`: `none`, or models of [`ModelKind::EXTRA`]
    /// separated by commas.
    pub fn parse_extras(s: &str) -> Result<Vec<ModelKind>, String> {
        let expected = || format!("{} or none", ModelKind::EXTRA.map(|m| m.name()).join(", "));
        if s.trim().eq_ignore_ascii_case("none") {
            return Ok(Vec::new());
        }
        let mut out: Vec<ModelKind> = Vec::new();
        for x in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
            let m: ModelKind = x
                .parse()
                .map_err(|_| format!("unknown extra model `{x}`: expected {}", expected()))?;
            if m.in_paper() {
                return Err(format!(
                    "`{x}` is one of the paper's models, always run: the extras are {}",
                    expected()
                ));
            }
            if !out.contains(&m) {
                out.push(m);
            }
        }
        if out.is_empty() {
            return Err(format!("no extra model given: expected {}", expected()));
        }
        Ok(out)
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
        for (name, list) in [("extras", &self.extras), ("real_extras", &self.real_extras)] {
            for (i, m) in list.iter().enumerate() {
                anyhow::ensure!(
                    !m.in_paper(),
                    "{name}: {} is one of the paper's models (the extras are {})",
                    m.name(),
                    ModelKind::EXTRA.map(|m| m.name()).join(", ")
                );
                anyhow::ensure!(!list[..i].contains(m), "{name}: {} given twice", m.name());
            }
        }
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

    #[test]
    fn extras_come_after_the_papers_models_and_parse() {
        let p = Protocol::paper();
        assert_eq!(p.extras, ModelKind::EXTRA);
        for cols in [p.table1_columns(), p.real_columns()] {
            assert_eq!(cols[..5], ModelKind::ALL);
            assert_eq!(cols[5..], ModelKind::EXTRA);
        }
        let q = Protocol::quick();
        assert_eq!(q.table1_columns()[5..], ModelKind::EXTRA);
        assert_eq!(q.real_columns(), vec![ModelKind::Rf, ModelKind::Fcnn]);
        let mut r = q.clone();
        r.real_extras = vec![ModelKind::MultiRocketHydra];
        assert_eq!(
            r.real_columns(),
            vec![ModelKind::Rf, ModelKind::Fcnn, ModelKind::MultiRocketHydra]
        );
        assert_eq!(Protocol::parse_extras("none").unwrap(), vec![]);
        assert_eq!(
            Protocol::parse_extras("multirocket-hydra, MiniRocket,minirocket").unwrap(),
            vec![ModelKind::MultiRocketHydra, ModelKind::MiniRocket]
        );
        let e = Protocol::parse_extras("rf").unwrap_err();
        assert!(
            e.contains("paper") && e.contains("multirocket-hydra"),
            "{e}"
        );
        let e = Protocol::parse_extras("rocket").unwrap_err();
        assert!(e.contains("`rocket`") && e.contains("none"), "{e}");
        assert!(Protocol::parse_extras(",").is_err());
        let mut bad = Protocol::quick();
        bad.extras = vec![ModelKind::Tcn];
        assert!(bad.validate().unwrap_err().to_string().contains("tcn"));
        bad.extras = vec![ModelKind::MiniRocket, ModelKind::MiniRocket];
        assert!(bad.validate().unwrap_err().to_string().contains("twice"));
        bad.extras = vec![];
        bad.real_extras = vec![ModelKind::Rf];
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("real_extras") && e.contains("rf"), "{e}");
    }

    /// An empty list of extras serializes as nothing: the cache tags of protocols from before
    /// the field stay the same.
    #[test]
    fn no_extras_serialize_as_before() {
        let mut p = Protocol::paper();
        p.extras.clear();
        p.real_extras.clear();
        let v = serde_json::to_value(&p).unwrap();
        assert!(
            v.get("extras").is_none() && v.get("real_extras").is_none(),
            "{v}"
        );
        let back: Protocol = serde_json::from_value(v).unwrap();
        assert_eq!(back, p);
        assert!(serde_json::to_value(Protocol::quick())
            .unwrap()
            .get("extras")
            .is_some());
    }
}
