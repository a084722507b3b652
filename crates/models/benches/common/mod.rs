//! What the benches share: the OpenHand recordings read into episodes, zero-referenced and
//! standardised windows (plans 1-5 train, 6-7 test), the files the Python side reads, and CPU
//! time.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

use proprio_data::Windows;

pub const CHANNELS: [&str; 4] = [
    "actuator_pos_1",
    "actuator_pos_2",
    "actuator_load_1",
    "actuator_load_2",
];
pub const W: usize = 100;

pub struct Episode {
    pub label: usize,
    pub plan: u32,
    /// Row-major `[step][channel]`.
    pub values: Vec<f64>,
}

pub fn read_openhand(path: &Path) -> (Vec<String>, Vec<Episode>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut rdr = csv::Reader::from_reader(flate2::read::GzDecoder::new(file));
    let header = rdr.headers().expect("header").clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let (ie, io, ip) = (col("episode"), col("object"), col("plan"));
    let ic: Vec<usize> = CHANNELS.iter().map(|c| col(c)).collect();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut raw: Vec<(String, u32, Vec<f64>)> = Vec::new();
    let mut rec = csv::StringRecord::new();
    while rdr.read_record(&mut rec).expect("csv record") {
        let e = *index.entry(rec[ie].to_string()).or_insert_with(|| {
            raw.push((
                rec[io].to_string(),
                rec[ip].parse().expect("plan"),
                Vec::new(),
            ));
            raw.len() - 1
        });
        raw[e]
            .2
            .extend(ic.iter().map(|&i| rec[i].parse::<f64>().expect("number")));
    }
    let mut classes: Vec<String> = raw.iter().map(|r| r.0.clone()).collect();
    classes.sort();
    classes.dedup();
    let episodes = raw
        .into_iter()
        .map(|(label, plan, values)| Episode {
            label: classes.iter().position(|c| *c == label).unwrap(),
            plan,
            values,
        })
        .collect();
    (classes, episodes)
}

pub fn prepare(
    episodes: &mut [Episode],
    train_stride: usize,
    test_stride: usize,
) -> (Windows, Windows) {
    let c = CHANNELS.len();
    for e in episodes.iter_mut() {
        let first: Vec<f64> = e.values[..c].to_vec();
        for (i, v) in e.values.iter_mut().enumerate() {
            *v -= first[i % c];
        }
    }
    let is_train = |e: &Episode| e.plan <= 5;
    let (mut sum, mut sq, mut n) = (vec![0.0; c], vec![0.0; c], 0.0);
    for e in episodes.iter().filter(|e| is_train(e)) {
        for s in e.values.chunks(c) {
            for k in 0..c {
                sum[k] += s[k];
                sq[k] += s[k] * s[k];
            }
            n += 1.0;
        }
    }
    let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
    let std: Vec<f64> = (0..c)
        .map(|k| (sq[k] / n - mean[k] * mean[k]).sqrt().max(1e-12))
        .collect();
    let (mut train, mut test) = (Windows::new(W, c), Windows::new(W, c));
    let mut buf = vec![0.0f32; W * c];
    for (ei, e) in episodes.iter().enumerate() {
        let steps = e.values.len() / c;
        let (out, stride) = if is_train(e) {
            (&mut train, train_stride)
        } else {
            (&mut test, test_stride)
        };
        for k in 0..Windows::count(steps, W, stride) {
            let start = k * stride;
            for (j, v) in e.values[start * c..(start + W) * c].iter().enumerate() {
                buf[j] = ((v - mean[j % c]) / std[j % c]) as f32;
            }
            out.push(&buf, e.label, ei, start);
        }
    }
    (train, test)
}

pub fn write_f32(path: &Path, x: &[f32]) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for v in x {
        f.write_all(&v.to_le_bytes()).unwrap();
    }
}

pub fn write_i32(path: &Path, x: &[usize]) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for &v in x {
        f.write_all(&(v as i32).to_le_bytes()).unwrap();
    }
}

/// CPU seconds (user + system, all threads) of this process so far.
pub fn cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = f.get(11..13).map_or(0.0, |v| {
        v.iter().filter_map(|x| x.parse::<f64>().ok()).sum()
    });
    ticks / 100.0
}

pub fn timed<T>(f: impl FnOnce() -> T) -> (T, f64, f64) {
    let (t, c) = (Instant::now(), cpu_s());
    let out = f();
    (out, t.elapsed().as_secs_f64(), cpu_s() - c)
}

/// One aeon run: `(fit s, fit CPU s, predict s, predict CPU s, accuracy)`.
#[allow(dead_code)]
pub type AeonRow = (f64, f64, f64, f64, f64);

/// Dumps the windows into `dir` and runs `benches/aeon_classifier.py DIR MODEL` with `PYTHON`
/// (default `python3`): aeon's `model` on the same windows, same threads and seed. `None` (and
/// what went wrong on stderr) when Python or aeon is missing.
#[allow(dead_code)]
pub fn run_aeon(
    dir: &Path,
    model: &str,
    train: &Windows,
    test: &Windows,
    n_features: usize,
    seed: u64,
) -> Option<AeonRow> {
    std::fs::create_dir_all(dir).unwrap();
    write_f32(&dir.join("x_train.f32"), &train.data);
    write_i32(&dir.join("y_train.i32"), &train.labels);
    write_f32(&dir.join("x_test.f32"), &test.data);
    write_i32(&dir.join("y_test.i32"), &test.labels);
    std::fs::write(
        dir.join("shape.json"),
        format!(
            "{{\"n_train\": {}, \"n_test\": {}, \"w\": {}, \"c\": {}, \"n_features\": {n_features}, \"threads\": {}, \"seed\": {seed}}}",
            train.len(),
            test.len(),
            train.w,
            train.c,
            rayon::current_num_threads()
        ),
    )
    .unwrap();
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/aeon_classifier.py");
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(dir)
        .arg(model)
        .output()
        .ok()?;
    eprint!("{}", String::from_utf8_lossy(&out.stderr));
    if !out.status.success() {
        eprintln!("aeon run failed (pip install aeon==1.6.0 torch==2.15.0, or PYTHON=...)");
        return None;
    }
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|line| {
            let f: Vec<&str> = line.split_whitespace().collect();
            (f.len() == 6 && f[0] == "aeon").then(|| {
                let v: Vec<f64> = f[1..].iter().map(|x| x.parse().unwrap()).collect();
                (v[0], v[1], v[2], v[3], v[4])
            })
        })
}
