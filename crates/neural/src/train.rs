//! The training loop shared by the three networks: episode-wise validation split, Adam with a
//! reduce-on-plateau schedule, class-weighted cross-entropy plus L1, early stopping with the
//! best weights restored, progress bar and CSV log.

use std::io::{IsTerminal, Write};
use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Tensor, TensorData};
use indicatif::{ProgressBar, ProgressStyle};
use proprio_data::Windows;
use proprio_models::{ModelError, TrainingSet};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::nets::{export_weights, Dropper, Net};
use crate::params::{Augment, NeuralParams};

/// Separate random streams of one fit.
pub(crate) const STREAM_INIT: u64 = 1;
const STREAM_SPLIT: u64 = 2;
const STREAM_SHUFFLE: u64 = 3;
const STREAM_DROPOUT: u64 = 4;
const STREAM_AUGMENT: u64 = 5;

pub(crate) fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// Figures of one epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochStats {
    pub epoch: usize,
    pub train_loss: f64,
    pub train_acc: f64,
    /// NaN without a validation set.
    pub val_loss: f64,
    pub val_acc: f64,
    /// The loss early stopping and the schedule watched: `val_loss`, or without a validation
    /// split the training set's loss in inference mode after the epoch.
    pub monitored: f64,
    pub lr: f64,
    pub seconds: f64,
}

/// What a fit did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrainReport {
    pub history: Vec<EpochStats>,
    /// Epoch (1-based) whose weights were kept.
    pub best_epoch: usize,
    pub train_windows: usize,
    pub val_windows: usize,
}

/// Splits window indices into (train, validation) by whole episodes: per class, a
/// `fraction` of its episodes (at least one when the class has two or more, none when it has
/// one) go to validation. No split (everything trains) when some class with two or more
/// episodes would hold fewer than `min_per_class` validation episodes: on such small data
/// the validation loss is too noisy to steer early stopping and the learning rate, and the
/// held-out episodes are missed more in training.
pub(crate) fn split_episodes(
    windows: &Windows,
    n_classes: usize,
    fraction: f64,
    min_per_class: usize,
    seed: u64,
) -> (Vec<usize>, Vec<usize>) {
    let all: Vec<usize> = (0..windows.len()).collect();
    if fraction <= 0.0 {
        return (all, Vec::new());
    }
    // Episodes of each class, in first-seen order.
    let mut per_class: Vec<Vec<usize>> = vec![Vec::new(); n_classes];
    let mut seen = std::collections::HashSet::new();
    for i in 0..windows.len() {
        let (ep, l) = (windows.episodes[i], windows.labels[i]);
        if seen.insert((ep, l)) {
            per_class[l].push(ep);
        }
    }
    let n_val = |n: usize| ((n as f64 * fraction).round() as usize).clamp(1, n - 1);
    if per_class
        .iter()
        .any(|eps| eps.len() >= 2 && n_val(eps.len()) < min_per_class)
    {
        return (all, Vec::new());
    }
    let mut r = rng(seed, STREAM_SPLIT);
    let mut val_eps = std::collections::HashSet::new();
    for eps in &mut per_class {
        if eps.len() < 2 {
            continue;
        }
        eps.sort_unstable();
        eps.shuffle(&mut r);
        let k = n_val(eps.len());
        for &e in &eps[..k] {
            val_eps.insert(e);
        }
    }
    all.into_iter()
        .partition(|&i| !val_eps.contains(&windows.episodes[i]))
}

/// `[n, w, c]` tensor of the windows at `idx`.
pub(crate) fn batch_tensor(windows: &Windows, idx: &[usize], dev: &Device) -> Tensor<3> {
    let mut v = Vec::with_capacity(idx.len() * windows.dim());
    for &i in idx {
        v.extend_from_slice(windows.get(i));
    }
    Tensor::from_data(TensorData::new(v, [idx.len(), windows.w, windows.c]), dev)
}

/// `[n, w, c]` tensor of the training windows at `idx`, each delayed by a random number of
/// steps in `0..=w/2` when `delay` is given ([`Augment::Delay`]).
fn train_batch(
    windows: &Windows,
    idx: &[usize],
    delay: Option<&mut ChaCha8Rng>,
    dev: &Device,
) -> Tensor<3> {
    let Some(r) = delay else {
        return batch_tensor(windows, idx, dev);
    };
    let (w, c) = (windows.w, windows.c);
    let mut v = Vec::with_capacity(idx.len() * windows.dim());
    for &i in idx {
        let x = windows.get(i);
        let k = r.random_range(0..=w / 2);
        for _ in 0..k {
            v.extend_from_slice(&x[..c]);
        }
        v.extend_from_slice(&x[..(w - k) * c]);
    }
    Tensor::from_data(TensorData::new(v, [idx.len(), w, c]), dev)
}

/// One-hot targets scaled by each window's weight, `[n, m]`, and the sum of the weights.
fn targets(data: &TrainingSet<'_>, idx: &[usize], dev: &Device) -> (Tensor<2>, f64) {
    let m = data.n_classes;
    let mut v = vec![0f32; idx.len() * m];
    let mut total = 0.0;
    for (r, &i) in idx.iter().enumerate() {
        let w = data.weight_of(i);
        v[r * m + data.windows.labels[i]] = w as f32;
        total += w;
    }
    (
        Tensor::from_data(TensorData::new(v, [idx.len(), m]), dev),
        total,
    )
}

fn correct(logits: &[f32], labels: impl Iterator<Item = usize>, m: usize) -> usize {
    logits
        .chunks(m)
        .zip(labels)
        .filter(|(row, l)| {
            let mut best = 0;
            for (k, &x) in row.iter().enumerate() {
                if x > row[best] {
                    best = k;
                }
            }
            best == *l
        })
        .count()
}

/// Mean weighted cross-entropy and accuracy of `model` (inference mode) on `idx`.
fn evaluate<M: Net>(
    model: &M,
    data: &TrainingSet<'_>,
    idx: &[usize],
    batch: usize,
    dev: &Device,
) -> (f64, f64) {
    let (mut loss, mut wsum, mut hits) = (0.0, 0.0, 0usize);
    for chunk in idx.chunks(batch.max(256)) {
        let x = batch_tensor(data.windows, chunk, dev);
        let (t, w) = targets(data, chunk, dev);
        let logits = model.forward(x, None);
        let l: f32 = (log_softmax(logits.clone(), 1) * t).sum().into_scalar();
        loss -= l as f64;
        wsum += w;
        let lv = logits
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32 logits");
        hits += correct(
            &lv,
            chunk.iter().map(|&i| data.windows.labels[i]),
            data.n_classes,
        );
    }
    (
        loss / wsum.max(f64::MIN_POSITIVE),
        hits as f64 / idx.len().max(1) as f64,
    )
}

struct Log {
    file: Option<std::fs::File>,
}

impl Log {
    fn open(p: &NeuralParams) -> Result<Log, ModelError> {
        let file = match &p.log {
            None => None,
            Some(path) => {
                let mut f = std::fs::File::create(path).map_err(|e| {
                    ModelError::Other(format!("cannot write log {}: {e}", path.display()))
                })?;
                writeln!(f, "epoch,train_loss,train_acc,val_loss,val_acc,lr,seconds")
                    .map_err(|e| ModelError::Other(format!("log: {e}")))?;
                Some(f)
            }
        };
        Ok(Log { file })
    }
    fn row(&mut self, s: &EpochStats) {
        if let Some(f) = &mut self.file {
            let _ = writeln!(
                f,
                "{},{:.6},{:.6},{:.6},{:.6},{:e},{:.3}",
                s.epoch, s.train_loss, s.train_acc, s.val_loss, s.val_acc, s.lr, s.seconds
            );
            let _ = f.flush();
        }
    }
}

/// Trains `model` (already on the autodiff `dev`) and returns the best weights.
pub(crate) fn fit<M: Net>(
    mut model: M,
    p: &NeuralParams,
    data: &TrainingSet<'_>,
    dev: &Device,
) -> Result<(Vec<Vec<f32>>, TrainReport), ModelError> {
    let (train_idx, val_idx) = split_episodes(
        data.windows,
        data.n_classes,
        p.val_fraction,
        p.min_val_episodes,
        data.seed,
    );
    if train_idx.is_empty() {
        return Err(ModelError::Data(
            "no training windows left after the validation split".into(),
        ));
    }
    let eval_dev = dev.clone().inner();
    let mut optim = AdamConfig::new().with_epsilon(1e-7).init();
    let mut shuffle = rng(data.seed, STREAM_SHUFFLE);
    let mut dropper = Dropper {
        rng: rng(data.seed, STREAM_DROPOUT),
        p: p.dropout,
    };
    let mut augment = (p.augment == Augment::Delay).then(|| rng(data.seed, STREAM_AUGMENT));
    let mut log = Log::open(p)?;
    let bar = if p.progress && std::io::stderr().is_terminal() {
        let b = ProgressBar::new(p.epochs as u64);
        b.set_style(
            ProgressStyle::with_template("{prefix} [{bar:25}] {pos}/{len} {msg} ({elapsed})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b.set_prefix(p.network.kind());
        b
    } else {
        ProgressBar::hidden()
    };

    let mut report = TrainReport {
        train_windows: train_idx.len(),
        val_windows: val_idx.len(),
        ..Default::default()
    };
    let mut lr = p.lr_start;
    let mut best_loss = f64::INFINITY;
    let mut best_weights = export_weights(&model);
    let (mut stale, mut lr_stale) = (0usize, 0usize);
    let mut order = train_idx.clone();
    let l1 = p.l1;
    for epoch in 1..=p.epochs {
        let t0 = Instant::now();
        order.shuffle(&mut shuffle);
        let (mut tl, mut tw, mut th) = (0.0f64, 0.0f64, 0usize);
        for chunk in order.chunks(p.batch_size) {
            let x = train_batch(data.windows, chunk, augment.as_mut(), dev);
            let (t, wsum) = targets(data, chunk, dev);
            let logits = model.forward(x, Some(&mut dropper));
            let ce_sum = (log_softmax(logits.clone(), 1) * t).sum().neg();
            let mut loss = ce_sum.clone().div_scalar(wsum.max(f64::MIN_POSITIVE));
            if l1 > 0.0 {
                loss = loss + model.l1(p.l1_scope).mul_scalar(l1);
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(lr, model, grads);
            tl += ce_sum.into_scalar::<f32>() as f64;
            tw += wsum;
            let lv = logits
                .into_data()
                .try_into_vec::<f32>()
                .expect("f32 logits");
            th += correct(
                &lv,
                chunk.iter().map(|&i| data.windows.labels[i]),
                data.n_classes,
            );
        }
        let train_loss = tl / tw.max(f64::MIN_POSITIVE);
        let train_acc = th as f64 / order.len() as f64;
        let (val_loss, val_acc) = if val_idx.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            let valid = model.valid();
            evaluate(&valid, data, &val_idx, p.batch_size, &eval_dev)
        };
        // Without a validation split, the monitor is the whole training set's loss in
        // inference mode after the epoch, not the running mean of the batch losses under
        // dropout (which moves with the masks and with the weights changing mid-epoch).
        let monitored = if val_idx.is_empty() {
            let valid = model.valid();
            evaluate(&valid, data, &train_idx, p.batch_size, &eval_dev).0
        } else {
            val_loss
        };
        let stats = EpochStats {
            epoch,
            train_loss,
            train_acc,
            val_loss,
            val_acc,
            monitored,
            lr,
            seconds: t0.elapsed().as_secs_f64(),
        };
        log.row(&stats);
        bar.set_message(format!(
            "loss {train_loss:.4} acc {train_acc:.3} | val loss {val_loss:.4} acc {val_acc:.3} | lr {lr:.1e}"
        ));
        bar.inc(1);
        report.history.push(stats);
        if !monitored.is_finite() {
            break;
        }
        if monitored < best_loss {
            best_loss = monitored;
            best_weights = export_weights(&model);
            report.best_epoch = epoch;
            stale = 0;
            lr_stale = 0;
        } else {
            stale += 1;
            lr_stale += 1;
            if stale >= p.patience {
                break;
            }
            if lr_stale >= p.lr_patience {
                lr = (lr * p.lr_factor).max(p.lr_end);
                lr_stale = 0;
            }
        }
    }
    bar.finish_and_clear();
    if report.best_epoch == 0 {
        return Err(ModelError::Other(format!(
            "{} training diverged (non-finite loss in the first epoch)",
            p.network.kind()
        )));
    }
    Ok((best_weights, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Delay augmentation shifts each window later by its own random number of steps in
    /// `0..=w/2` (whole steps: the channels of a step stay together), holding its first
    /// state before it, and the same stream gives the same delays.
    #[test]
    fn delay_shifts_each_window_later() {
        let dev = Device::flex();
        let (w, c, n) = (9, 2, 60);
        let mut windows = Windows::new(w, c);
        for i in 0..n {
            let v: Vec<f32> = (0..w * c).map(|j| (i * 100 + j) as f32).collect();
            windows.push(&v, i % 3, i, 0);
        }
        let idx: Vec<usize> = (0..n).collect();
        let rows = |seed: u64| {
            let mut r = rng(seed, STREAM_AUGMENT);
            train_batch(&windows, &idx, Some(&mut r), &dev)
                .into_data()
                .try_into_vec::<f32>()
                .unwrap()
        };
        let delayed = rows(3);
        let mut delays = std::collections::HashSet::new();
        for (i, row) in delayed.chunks(w * c).enumerate() {
            let x = windows.get(i);
            let k = (0..=w / 2)
                .find(|&k| {
                    (0..w).all(|t| row[t * c..(t + 1) * c] == x[t.saturating_sub(k) * c..][..c])
                })
                .unwrap_or_else(|| panic!("window {i} is no delay of at most w/2 steps"));
            delays.insert(k);
        }
        assert_eq!(delays.len(), w / 2 + 1, "delays drawn: {delays:?}");
        assert_eq!(rows(3), delayed);
        assert_ne!(rows(4), delayed);
        let plain = train_batch(&windows, &idx, None, &dev)
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        assert_eq!(plain, windows.data[..n * w * c].to_vec());
    }
}
