//! Training throughput (windows/s) and single-window inference latency (batch 1, one thread)
//! of the three networks with the paper's architectures on windows of 100 × 4 channels,
//! side by side with the same networks in PyTorch (`bench/pytorch_networks.py`) when a Python
//! with torch is available (`PROPRIO_PYTHON`, default `python3`; `PROPRIO_BENCH_PYTORCH=0`
//! skips it).
//!
//! `cargo bench -p proprio-neural --bench networks`
//! Environment: `PROPRIO_BENCH_WINDOWS` (training windows, default 256),
//! `PROPRIO_BENCH_EPOCHS` (timed epochs, default 2), `PROPRIO_BENCH_REPS` (latency runs, 200),
//! `PROPRIO_BENCH_NETS` (e.g. `tcn,lstm`; default all three), `PROPRIO_BENCH_DEVICE` (`cpu`,
//! the default, or `vulkan[:N]` with `--features vulkan`: training and latency on that device;
//! `PROPRIO_BENCH_TORCH_DEVICE`, e.g. `cuda`, is PyTorch's, default `cpu`). `bench/gpu.sh` runs
//! both on a GPU.

use std::collections::HashMap;
use std::process::Command;
use std::time::Instant;

use proprio_data::Windows;
use proprio_models::{Classifier, TrainingSet};
use proprio_neural::{Device, Network, NeuralParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const W: usize = 100;
const C: usize = 4;
const M: usize = 8;
const BATCH: usize = 32;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn data(n: usize) -> Windows {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut w = Windows::new(W, C);
    for i in 0..n {
        let v: Vec<f32> = (0..W * C)
            .map(|_| rng.random::<f32>() * 2.0 - 1.0)
            .collect();
        w.push(&v, i % M, i, 0);
    }
    w
}

struct Row {
    train_wps: f64,
    latency_ms: f64,
    /// Fastest single run: close to the latency on an idle machine when the median is not.
    latency_min_ms: f64,
}

fn bench(network: Network, windows: &Windows, epochs: usize, reps: usize, device: Device) -> Row {
    let p = NeuralParams::new(network)
        .device(device)
        .batch_size(BATCH)
        .val_fraction(0.0)
        .patience(1000)
        .progress(false);
    let data = TrainingSet {
        windows,
        n_classes: M,
        class_weight: None,
        seed: 1,
    };
    // Warm-up epoch (allocations, thread pool), then the timed fit.
    let _ = p
        .clone()
        .epochs(1)
        .check()
        .unwrap()
        .fit_neural(&data)
        .unwrap();
    let t0 = Instant::now();
    let model = p.epochs(epochs).check().unwrap().fit_neural(&data).unwrap();
    let secs = t0.elapsed().as_secs_f64();
    let train_wps = (epochs * windows.len()) as f64 / secs;

    let one = windows.select(&[0]);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (latency_ms, latency_min_ms) = pool.install(|| {
        for _ in 0..10 {
            std::hint::black_box(model.predict_proba(&one));
        }
        let mut t: Vec<f64> = (0..reps)
            .map(|_| {
                let t0 = Instant::now();
                std::hint::black_box(model.predict_proba(&one));
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        t.sort_by(f64::total_cmp);
        (t[t.len() / 2], t[0])
    });
    Row {
        train_wps,
        latency_ms,
        latency_min_ms,
    }
}

/// `network -> (train windows/s, latency ms)` from the PyTorch script, if it runs.
fn pytorch(n: usize, epochs: usize, reps: usize) -> Option<HashMap<String, (f64, f64)>> {
    if std::env::var("PROPRIO_BENCH_PYTORCH").as_deref() == Ok("0") {
        return None;
    }
    let python = std::env::var("PROPRIO_PYTHON").unwrap_or_else(|_| "python3".into());
    // a binary built on another machine finds the script through PROPRIO_BENCH_TORCH_SCRIPT
    let script = std::env::var("PROPRIO_BENCH_TORCH_SCRIPT").unwrap_or_else(|_| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../bench/pytorch_networks.py"
        )
        .into()
    });
    let out = Command::new(&python)
        .args([
            script.as_str(),
            "--json",
            "--windows",
            &n.to_string(),
            "--epochs",
            &epochs.to_string(),
        ])
        .args(["--reps", &reps.to_string(), "--batch", &BATCH.to_string()])
        .args([
            "--device",
            &std::env::var("PROPRIO_BENCH_TORCH_DEVICE").unwrap_or_else(|_| "cpu".into()),
        ])
        .output()
        .ok()?;
    if !out.status.success() {
        eprintln!(
            "PyTorch side skipped: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
        return None;
    }
    let mut map = HashMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        // {"network": "tcn", "train_wps": 123.4, "latency_ms": 1.23}
        let get = |key: &str| -> Option<&str> {
            let i = line.find(&format!("\"{key}\":"))? + key.len() + 3;
            Some(
                line[i..]
                    .trim_start()
                    .split([',', '}'])
                    .next()?
                    .trim()
                    .trim_matches('"'),
            )
        };
        if let (Some(n), Some(t), Some(l)) = (get("network"), get("train_wps"), get("latency_ms")) {
            map.insert(n.to_string(), (t.parse().ok()?, l.parse().ok()?));
        }
    }
    Some(map)
}

fn main() {
    // `cargo bench` passes `--bench`; ignore arguments.
    let n = env("PROPRIO_BENCH_WINDOWS", 256);
    let epochs = env("PROPRIO_BENCH_EPOCHS", 2);
    let reps = env("PROPRIO_BENCH_REPS", 200);
    let windows = data(n);
    let threads = rayon::current_num_threads();
    let device: Device = std::env::var("PROPRIO_BENCH_DEVICE")
        .unwrap_or_else(|_| "cpu".into())
        .parse()
        .expect("PROPRIO_BENCH_DEVICE: cpu, vulkan or vulkan:N");
    println!(
        "windows {W}x{C}, {M} classes, batch {BATCH}, {n} training windows x {epochs} epochs, \
         {threads} training threads, device {device}; latency: batch 1, 1 thread, median of {reps}"
    );
    let nets: Vec<Network> = match std::env::var("PROPRIO_BENCH_NETS") {
        Ok(s) => s
            .split(',')
            .map(|n| n.parse().expect("PROPRIO_BENCH_NETS: fcnn, lstm, tcn"))
            .collect(),
        Err(_) => Network::ALL.to_vec(),
    };
    let rows: Vec<(Network, Row)> = nets
        .into_iter()
        .map(|net| (net, bench(net, &windows, epochs, reps, device)))
        .collect();
    let torch = pytorch(n, epochs, reps);
    println!(
        "| network | burn train (windows/s) | PyTorch train | ratio | burn latency (ms) | PyTorch latency | ratio |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for (net, r) in &rows {
        let (pt, pl) = torch
            .as_ref()
            .and_then(|m| m.get(net.kind()).copied())
            .unwrap_or((f64::NAN, f64::NAN));
        println!(
            "| {} | {:.0} | {:.0} | {:.2}x | {:.3} | {:.3} | {:.2}x |",
            net.kind(),
            r.train_wps,
            pt,
            r.train_wps / pt,
            r.latency_ms,
            pl,
            pl / r.latency_ms
        );
    }
    println!("(ratios > 1: burn faster)");
    for (net, r) in &rows {
        println!(
            "{} latency: median {:.3} ms, fastest of {reps} {:.3} ms",
            net.kind(),
            r.latency_ms,
            r.latency_min_ms
        );
    }
}
