use proprio_data::Windows;

/// Why a model could not be built, fitted or loaded.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A hyper-parameter is out of range; the message names it and the valid range.
    #[error("invalid hyper-parameter: {0}")]
    InvalidParams(String),
    /// The training data cannot be used (empty, one class, wrong shape...).
    #[error("cannot train: {0}")]
    Data(String),
    /// Serialized model bytes are unreadable.
    #[error("corrupt model: {0}")]
    Corrupt(String),
    /// Windows that the model cannot predict (shape, inconsistent batch, NaN...).
    #[error("cannot predict: {0}")]
    Input(String),
    #[error("{0}")]
    Other(String),
}

/// Checks that `windows` are a consistent batch ([`Windows::validate`]) of the `(w, c)` shape
/// a `kind` model was fitted on: the one home of the rule that every `predict_proba` asserts
/// and [`Classifier::try_predict_proba`] returns as an error.
pub fn check_input_shape(
    kind: &str,
    shape: (usize, usize),
    windows: &Windows,
) -> Result<(), ModelError> {
    if (windows.w, windows.c) != shape {
        return Err(ModelError::Input(format!(
            "windows of {} × {} (states × channels), but the {kind} model was fitted on {} × {}",
            windows.w, windows.c, shape.0, shape.1
        )));
    }
    windows
        .validate()
        .map_err(|e| ModelError::Input(e.to_string()))
}

/// [`check_input_shape`] for `predict_proba`, which returns no `Result`: panics with its
/// message.
pub fn assert_input_shape(kind: &str, shape: (usize, usize), windows: &Windows) {
    if let Err(e) = check_input_shape(kind, shape, windows) {
        panic!("{e}");
    }
}

/// Labelled windows to fit on.
#[derive(Debug, Clone, Copy)]
pub struct TrainingSet<'a> {
    /// The windows; `windows.labels` are class indices in `0..n_classes`.
    pub windows: &'a Windows,
    /// Number of classes `m` (some may have no window in a fold).
    pub n_classes: usize,
    /// Optional weight of each class (`--class-weight balanced`), length `n_classes`.
    pub class_weight: Option<&'a [f64]>,
    /// Seed of every random choice of the fit.
    pub seed: u64,
}

impl TrainingSet<'_> {
    /// Checks what every classifier needs of its training data.
    pub fn validate(&self) -> Result<(), ModelError> {
        let w = self.windows;
        if w.is_empty() {
            return Err(ModelError::Data("no training windows".into()));
        }
        w.validate().map_err(|e| ModelError::Data(e.to_string()))?;
        if let Some(&bad) = w.labels.iter().find(|&&l| l >= self.n_classes) {
            return Err(ModelError::Data(format!(
                "label {bad} out of range for {} classes",
                self.n_classes
            )));
        }
        if let Some(cw) = self.class_weight {
            if cw.len() != self.n_classes || cw.iter().any(|&x| !(x.is_finite() && x >= 0.0)) {
                return Err(ModelError::Data(
                    "class weights must be one finite, non-negative value per class".into(),
                ));
            }
        }
        w.check_finite().map_err(|e| {
            ModelError::Data(format!("{e}: clean or drop those steps before training"))
        })?;
        Ok(())
    }

    /// Weight of one window (its class weight, 1 without class weights).
    pub fn weight_of(&self, i: usize) -> f64 {
        self.class_weight
            .map_or(1.0, |cw| cw[self.windows.labels[i]])
    }
}

/// A fitted classifier `Γ_ψ: S_w → [0,1]^m`.
pub trait Classifier: Send + Sync {
    /// Short name of the model kind (`rf`, `svm`, `tcn`, ...), stored in model bundles.
    fn kind(&self) -> &'static str;

    /// Number of classes `m`.
    fn n_classes(&self) -> usize;

    /// The `(w, c)` window shape the model was fitted on.
    fn input_shape(&self) -> (usize, usize);

    /// Probability distribution of each window: `windows.len() * n_classes` values, row-major;
    /// each row sums to 1.
    ///
    /// Panics if the windows are not of [`Classifier::input_shape`] or are an inconsistent
    /// batch ([`assert_input_shape`]); see [`Classifier::try_predict_proba`] for user data.
    fn predict_proba(&self, windows: &Windows) -> Vec<f64>;

    /// Checks windows before [`Classifier::predict_proba`]: a consistent batch of
    /// [`Classifier::input_shape`] ([`check_input_shape`]) whose values are all finite (a NaN
    /// or infinite value would give a meaningless distribution, not an error). No windows at
    /// all pass: their prediction is empty, and whether that is an error is the caller's to
    /// say (it knows why there were none, e.g. episodes shorter than the window).
    fn check_input(&self, windows: &Windows) -> Result<(), ModelError> {
        check_input_shape(self.kind(), self.input_shape(), windows)?;
        windows
            .check_finite()
            .map_err(|e| ModelError::Input(format!("{e}: only finite values can be predicted")))?;
        Ok(())
    }

    /// [`Classifier::predict_proba`] after [`Classifier::check_input`]: an error, never a
    /// panic, for windows the model cannot predict; `Ok` of an empty vector for no windows.
    fn try_predict_proba(&self, windows: &Windows) -> Result<Vec<f64>, ModelError> {
        self.check_input(windows)?;
        Ok(self.predict_proba(windows))
    }

    /// Predicted class of each window (eq. 4).
    fn predict(&self, windows: &Windows) -> Vec<usize> {
        let m = self.n_classes();
        self.predict_proba(windows).chunks(m).map(argmax).collect()
    }

    /// Fraction of windows whose predicted class is their label.
    fn score(&self, windows: &Windows) -> f64 {
        if windows.is_empty() {
            return 0.0;
        }
        let hits = self
            .predict(windows)
            .iter()
            .zip(&windows.labels)
            .filter(|(p, l)| p == l)
            .count();
        hits as f64 / windows.len() as f64
    }

    /// The fitted parameters as bytes, read back by the kind's decoder.
    fn to_bytes(&self) -> Vec<u8>;
}

/// Something that fits a [`Classifier`] from checked hyper-parameters.
pub trait Trainer: Send + Sync {
    /// The model kind this trainer produces.
    fn kind(&self) -> &'static str;
    fn fit(&self, data: &TrainingSet<'_>) -> Result<Box<dyn Classifier>, ModelError>;
    /// Whether the trainer needs the rows of a window to be time steps (a sequence model, or
    /// an augmentation that shifts windows in time), and why. Windows of statistics have no
    /// time steps: the recognition pipeline refuses the pair before fitting.
    fn needs_time_steps(&self) -> Option<TimeSteps> {
        None
    }
}

/// Why a [`Trainer`] needs windows of time steps, and which of its own settings would lift
/// the need (`None` when nothing but windows of states will do).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TimeSteps {
    pub reason: String,
    /// `(hyper-parameter, value)` that makes the trainer accept statistics.
    pub unless: Option<(&'static str, &'static str)>,
}

/// Index of the largest value; the first on ties.
pub fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// scikit-learn's `class_weight="balanced"`: `n_samples / (n_classes * count(class))`;
/// classes without samples get weight 0.
pub fn balanced_class_weights(labels: &[usize], n_classes: usize) -> Vec<f64> {
    let mut counts = vec![0usize; n_classes];
    for &l in labels {
        counts[l] += 1;
    }
    let present = counts.iter().filter(|&&c| c > 0).count().max(1);
    counts
        .iter()
        .map(|&c| {
            if c == 0 {
                0.0
            } else {
                labels.len() as f64 / (present as f64 * c as f64)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn argmax_takes_first_of_ties() {
        assert_eq!(argmax(&[0.1, 0.5, 0.5]), 1);
        assert_eq!(argmax(&[0.9, 0.05, 0.05]), 0);
    }

    #[test]
    fn balanced_weights_match_sklearn() {
        // sklearn: compute_class_weight("balanced", classes=[0,1], y=[0,0,0,1]) = [0.6667, 2.0]
        let w = balanced_class_weights(&[0, 0, 0, 1], 2);
        assert!((w[0] - 4.0 / 6.0).abs() < 1e-12);
        assert!((w[1] - 2.0).abs() < 1e-12);
    }
}
