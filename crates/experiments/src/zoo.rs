//! The model zoo: the paper's five classifiers by name, their trainers with the paper's
//! defaults, and the decoders that read each kind back from a model file.

use std::fmt;
use std::str::FromStr;

use proprio_models::{RandomForest, Svm, Trainer};
use proprio_neural::{Network, NeuralParams};
use proprio_recognition::Decoder;
use serde::{Deserialize, Serialize};

/// The classifiers of the paper (§IV-B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    Rf,
    Svm,
    Fcnn,
    Lstm,
    Tcn,
}

impl ModelKind {
    /// In the column order of the paper's Table I.
    pub const ALL: [ModelKind; 5] = [
        ModelKind::Lstm,
        ModelKind::Tcn,
        ModelKind::Fcnn,
        ModelKind::Rf,
        ModelKind::Svm,
    ];

    /// The command-line name (`rf`, `svm`, `fcnn`, `lstm`, `tcn`).
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Rf => "rf",
            ModelKind::Svm => "svm",
            ModelKind::Fcnn => "fcnn",
            ModelKind::Lstm => "lstm",
            ModelKind::Tcn => "tcn",
        }
    }

    /// The paper's name (`RF`, `SVM`, `FC-NN`, `LSTM`, `TCN`).
    pub fn label(self) -> &'static str {
        match self {
            ModelKind::Rf => "RF",
            ModelKind::Svm => "SVM",
            ModelKind::Fcnn => "FC-NN",
            ModelKind::Lstm => "LSTM",
            ModelKind::Tcn => "TCN",
        }
    }

    /// Sequence models read a window in time order (statistics of a window are no sequence).
    pub fn reads_sequences(self) -> bool {
        matches!(self, ModelKind::Lstm | ModelKind::Tcn)
    }

    /// Networks train by epochs (and benefit from a GPU).
    pub fn is_network(self) -> bool {
        matches!(self, ModelKind::Fcnn | ModelKind::Lstm | ModelKind::Tcn)
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "rf" => Ok(ModelKind::Rf),
            "svm" => Ok(ModelKind::Svm),
            "fcnn" | "fc-nn" => Ok(ModelKind::Fcnn),
            "lstm" => Ok(ModelKind::Lstm),
            "tcn" => Ok(ModelKind::Tcn),
            other => Err(format!(
                "unknown model `{other}`: expected rf, svm, fcnn, lstm or tcn"
            )),
        }
    }
}

/// How long networks may train: the experiments' budget over the paper's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Budget {
    /// Maximum epochs (default: [`NeuralParams`]' 100).
    pub epochs: Option<usize>,
    /// Early-stopping patience (default: 15).
    pub patience: Option<usize>,
}

/// A trainer of `kind` with the paper's hyper-parameters (RF: 100 trees; SVM: RBF, C = 1,
/// gamma `scale`; networks: `NeuralParams::new`) within `budget`.
pub fn trainer(kind: ModelKind, budget: Budget) -> anyhow::Result<Box<dyn Trainer>> {
    Ok(match kind {
        ModelKind::Rf => Box::new(RandomForest::params().check()?),
        ModelKind::Svm => Box::new(Svm::params().check()?),
        ModelKind::Fcnn | ModelKind::Lstm | ModelKind::Tcn => {
            let net = match kind {
                ModelKind::Fcnn => Network::Fcnn,
                ModelKind::Lstm => Network::Lstm,
                _ => Network::Tcn,
            };
            let mut p = NeuralParams::new(net);
            if let Some(e) = budget.epochs {
                p = p.epochs(e);
            }
            if let Some(n) = budget.patience {
                p = p.patience(n);
            }
            Box::new(p.check()?)
        }
    })
}

/// Decoders of every model kind this build can read.
pub fn decoders() -> Vec<Decoder> {
    vec![proprio_models::decode, proprio_neural::decode]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_refused() {
        for k in ModelKind::ALL {
            assert_eq!(k.name().parse::<ModelKind>().unwrap(), k);
        }
        assert_eq!("FC-NN".parse::<ModelKind>().unwrap(), ModelKind::Fcnn);
        assert!("knn"
            .parse::<ModelKind>()
            .unwrap_err()
            .contains("expected rf"));
    }
}
