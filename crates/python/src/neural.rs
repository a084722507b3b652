//! The paper's networks (FC-NN, LSTM, TCN) of `proprio-neural`, on burn's CPU backend.

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use proprio_neural::{Augment, Network, NeuralParams};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::{fit_with, model_err, Model};

/// Fits a network (`NeuralParams::new(network)` with these values, then `check()`); `None`
/// keeps the paper's value of the network. No progress bar; the CPU backend.
#[pyfunction]
#[pyo3(signature = (x, w, c, y, n_classes, *, network, epochs=None, batch_size=None,
    patience=None, learning_rate=None, dropout=None, l1=None, augment=None, layers=None,
    class_weight=None, seed=0))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_network(
    py: Python<'_>,
    x: PyReadonlyArray2<'_, f32>,
    w: usize,
    c: usize,
    y: PyReadonlyArray1<'_, i64>,
    n_classes: usize,
    network: &str,
    epochs: Option<usize>,
    batch_size: Option<usize>,
    patience: Option<usize>,
    learning_rate: Option<(f64, f64)>,
    dropout: Option<f64>,
    l1: Option<f64>,
    augment: Option<&str>,
    layers: Option<Vec<usize>>,
    class_weight: Option<&Bound<'_, PyAny>>,
    seed: u64,
) -> PyResult<Model> {
    let network: Network = network.parse().map_err(model_err)?;
    let mut p = NeuralParams::new(network).progress(false);
    if let Some(e) = epochs {
        p = p.epochs(e);
    }
    if let Some(b) = batch_size {
        p = p.batch_size(b);
    }
    if let Some(n) = patience {
        p = p.patience(n);
    }
    if let Some((start, end)) = learning_rate {
        p = p.learning_rate(start, end);
    }
    if let Some(d) = dropout {
        p = p.dropout(d);
    }
    if let Some(l) = l1 {
        p = p.l1(l);
    }
    if let Some(a) = augment {
        p = p.augment(a.parse::<Augment>().map_err(model_err)?);
    }
    if let Some(l) = layers {
        if l.is_empty() {
            return Err(PyValueError::new_err("layers: give at least one layer"));
        }
        p = p.layers(l);
    }
    let trainer = p.check().map_err(model_err)?;
    fit_with(
        py,
        Box::new(trainer),
        x,
        w,
        c,
        y,
        n_classes,
        class_weight,
        seed,
    )
}
