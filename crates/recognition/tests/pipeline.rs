//! End-to-end checks of the pipeline with a small nearest-centroid classifier, so that
//! they exercise preprocessing, windows, the vote, streaming and bundles, not a model.

use proprio_data::{Channel, Dataset, Episode, Role, Windows};
use proprio_models::{Classifier, ModelError, TimeSteps, Trainer, TrainingSet};
use proprio_recognition::{
    episode_scores, evaluate, train, Bundle, FeatureSet, FilterChoice, PipelineConfig,
    RecognitionError, Reference, Source, WindowFeatures,
};

mod common;
use common::{header, with_header};

/// Softmax over negative squared distances to the class means.
struct Centroid {
    w: usize,
    c: usize,
    means: Vec<Vec<f64>>,
}

impl Classifier for Centroid {
    fn kind(&self) -> &'static str {
        "centroid"
    }
    fn n_classes(&self) -> usize {
        self.means.len()
    }
    fn input_shape(&self) -> (usize, usize) {
        (self.w, self.c)
    }
    fn predict_proba(&self, x: &Windows) -> Vec<f64> {
        let mut out = Vec::new();
        for i in 0..x.len() {
            let v = x.get(i);
            let d: Vec<f64> = self
                .means
                .iter()
                .map(|m| {
                    -m.iter()
                        .zip(v)
                        .map(|(a, &b)| (a - b as f64).powi(2))
                        .sum::<f64>()
                        / v.len() as f64
                })
                .collect();
            let mx = d.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let e: Vec<f64> = d.iter().map(|x| (x - mx).exp()).collect();
            let s: f64 = e.iter().sum();
            out.extend(e.iter().map(|x| x / s));
        }
        out
    }
    fn to_bytes(&self) -> Vec<u8> {
        let mut b = vec![self.w as u8, self.c as u8, self.means.len() as u8];
        for m in &self.means {
            for x in m {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        b
    }
}

fn decode(kind: &str, b: &[u8]) -> Option<Result<Box<dyn Classifier>, ModelError>> {
    if kind != "centroid" {
        return None;
    }
    let (w, c, m) = (b[0] as usize, b[1] as usize, b[2] as usize);
    let vals: Vec<f64> = b[3..]
        .chunks(8)
        .map(|x| f64::from_le_bytes(x.try_into().unwrap()))
        .collect();
    if vals.len() != w * c * m {
        return Some(Err(ModelError::Corrupt("size".into())));
    }
    Some(Ok(Box::new(Centroid {
        w,
        c,
        means: vals.chunks(w * c).map(<[f64]>::to_vec).collect(),
    })))
}

struct CentroidTrainer;
impl Trainer for CentroidTrainer {
    fn kind(&self) -> &'static str {
        "centroid"
    }
    fn fit(&self, d: &TrainingSet<'_>) -> Result<Box<dyn Classifier>, ModelError> {
        d.validate()?;
        let x = d.windows;
        let mut means = vec![vec![0.0; x.dim()]; d.n_classes];
        let mut n = vec![0.0f64; d.n_classes];
        for i in 0..x.len() {
            let l = x.labels[i];
            n[l] += 1.0;
            for (m, &v) in means[l].iter_mut().zip(x.get(i)) {
                *m += v as f64;
            }
        }
        for (m, k) in means.iter_mut().zip(&n) {
            m.iter_mut().for_each(|v| *v /= k.max(1.0));
        }
        Ok(Box::new(Centroid {
            w: x.w,
            c: x.c,
            means,
        }))
    }
}

/// The centroid trainer declaring that it reads windows as sequences, optionally unless one
/// of its settings changes.
struct SequenceTrainer(Option<(&'static str, &'static str)>);
impl Trainer for SequenceTrainer {
    fn kind(&self) -> &'static str {
        "centroid"
    }
    fn fit(&self, d: &TrainingSet<'_>) -> Result<Box<dyn Classifier>, ModelError> {
        CentroidTrainer.fit(d)
    }
    fn needs_time_steps(&self) -> Option<TimeSteps> {
        Some(TimeSteps {
            reason: "it reads sequences".into(),
            unless: self.0,
        })
    }
}

/// Two objects: the torque of "big" grows twice as fast as that of "small" under the same
/// motion; each episode has its own offset (a session bias that zero-referencing removes).
fn dataset(n_per_class: usize, len: usize) -> Dataset {
    let ch = vec![
        Channel::new("pos", Role::Angle),
        Channel::new("load", Role::Torque),
        Channel::new("act", Role::Action),
        Channel::new("pose", Role::Truth),
    ];
    let mut eps = Vec::new();
    for (label, slope) in [("big", 2.0), ("small", 1.0)] {
        for k in 0..n_per_class {
            let offset = 50.0 * k as f64;
            let mut v = Vec::new();
            for t in 0..len {
                let t = t as f64;
                let noise = ((t * 7.3 + k as f64 * 1.7).sin()) * 0.2;
                v.extend([
                    offset + 0.1 * t,
                    offset + slope * 0.1 * t + noise,
                    1.0,
                    slope,
                ]);
            }
            eps.push(
                Episode::new(format!("{label}-{k}"), label, 4, v)
                    .with_meta("plan", (k % 3).to_string()),
            );
        }
    }
    Dataset::new(ch, eps).unwrap()
}

fn config() -> PipelineConfig {
    PipelineConfig {
        window: 10,
        stride: 2,
        filter: FilterChoice::Cutoff(2.0),
        ..Default::default()
    }
}

#[test]
fn recognizes_and_votes() {
    let (rec, summary) = train(&dataset(6, 40), &config(), &CentroidTrainer).unwrap();
    assert_eq!(summary.windows, 12 * 16);
    let names: Vec<&str> = rec
        .preprocessor
        .channels
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(
        names,
        ["pos", "load"],
        "default features are angles and torques, never truth"
    );
    let ev = evaluate(&rec, &dataset(4, 40), None).unwrap();
    assert_eq!(ev.episode_count, 8);
    assert_eq!(ev.window_count, 8 * 31);
    assert!(ev.vote_accuracy > 0.99, "{}", ev.vote_accuracy);
    let j = ev.summary_json();
    assert_eq!(j["episodes"]["count"], 8);
    assert_eq!(j["confusion"][0][0], 4);
}

#[test]
fn cross_validation_sums_the_folds_confusions() {
    let ds = dataset(6, 40);
    let r = proprio_recognition::cv::cross_validate(
        &ds,
        "plan",
        3,
        &config(),
        &CentroidTrainer,
        None,
        &proprio_recognition::CalibrationSplit::default(),
        |_, _| {},
    )
    .unwrap();
    assert_eq!(r.folds.len(), 3);
    assert_eq!(r.classes(), ["big", "small"]);
    let total = r.confusion();
    for (i, row) in total.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            let sum: usize = r.folds.iter().map(|f| f.evaluation.confusion[i][j]).sum();
            assert_eq!(*v, sum);
        }
    }
    // every episode is held out once
    assert_eq!(total.iter().flatten().sum::<usize>(), ds.len());
}

#[test]
fn without_reference_the_session_offset_confuses() {
    let cfg = PipelineConfig {
        reference: Reference::None,
        ..config()
    };
    let (rec, _) = train(&dataset(6, 40), &cfg, &CentroidTrainer).unwrap();
    let with = evaluate(
        &train(&dataset(6, 40), &config(), &CentroidTrainer)
            .unwrap()
            .0,
        &dataset(4, 40),
        None,
    )
    .unwrap();
    let without = evaluate(&rec, &dataset(4, 40), None).unwrap();
    assert!(without.window_accuracy < with.window_accuracy);
}

#[test]
fn streaming_gives_the_same_probabilities_as_offline_windows() {
    let (rec, _) = train(&dataset(6, 40), &config(), &CentroidTrainer).unwrap();
    let test = dataset(1, 30);
    let ep = &test.episodes[0];
    let offline = rec.windows(&test.subset(&[0]), 1).unwrap().windows;
    let probs = rec.predict_proba(&offline).unwrap();
    let map = rec.preprocessor.channel_map(&test.channels).unwrap();
    let mut stream = rec.stream();
    let mut outputs = Vec::new();
    for t in 0..ep.len() {
        let state: Vec<f64> = map.iter().map(|&i| ep.state(t)[i]).collect();
        if let Some(o) = stream.push(&state).unwrap() {
            outputs.push(o);
        }
    }
    assert_eq!(outputs.len(), 21);
    assert_eq!(outputs[0].step, 9, "first inference once w states arrived");
    for (k, o) in outputs.iter().enumerate() {
        assert_eq!(
            o.probabilities,
            probs[k * 2..k * 2 + 2].to_vec(),
            "window {k}"
        );
        assert_eq!(o.windows, k + 1);
    }
    let ev = evaluate(&rec, &test.subset(&[0]), None).unwrap();
    let last = outputs.last().unwrap();
    assert_eq!(ev.episodes[0].predicted, last.prediction);
    assert!((ev.episodes[0].certainty - last.certainty).abs() < 1e-12);
}

/// Every window of every episode, scored as the live hand would score it, even for episodes
/// whose label the model never saw (the generalization objects); too short episodes get none.
#[test]
fn episode_scores_are_the_streaming_probabilities_for_any_label() {
    let (rec, _) = train(&dataset(6, 40), &config(), &CentroidTrainer).unwrap();
    let mut test = dataset(1, 30);
    test.episodes[1].label = "duck".into();
    test.episodes[0].values.truncate(4 * 5);
    let scores = episode_scores(&rec, &test).unwrap();
    assert_eq!(scores.len(), 2);
    assert_eq!(scores[0].windows(2), 0, "5 states, window 10");
    let s = &scores[1];
    assert_eq!((s.label.as_str(), s.windows(2)), ("duck", 21));
    let ep = &test.episodes[1];
    let map = rec.preprocessor.channel_map(&test.channels).unwrap();
    let mut stream = rec.stream();
    let mut k = 0;
    for t in 0..ep.len() {
        let state: Vec<f64> = map.iter().map(|&i| ep.state(t)[i]).collect();
        if let Some(o) = stream.push(&state).unwrap() {
            assert_eq!(o.probabilities, s.window(k, 2), "window {k}");
            k += 1;
        }
    }
    assert_eq!(k, 21);
}

#[test]
fn short_episodes_are_skipped_and_counted() {
    let mut ds = dataset(3, 40);
    ds.episodes[0].values.truncate(4 * 5);
    let (_, summary) = train(&ds, &config(), &CentroidTrainer).unwrap();
    assert_eq!(summary.skipped_short, 1);
    let err = train(&dataset(2, 5), &config(), &CentroidTrainer)
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("window = 10") && err.contains("shorter than the window length"),
        "{err}"
    );
}

#[test]
fn unknown_label_and_missing_channel_are_clear_errors() {
    let (rec, _) = train(&dataset(3, 40), &config(), &CentroidTrainer).unwrap();
    let mut other = dataset(1, 40);
    other.episodes[0].label = "duck".into();
    other.classes = vec!["big".into(), "duck".into(), "small".into()];
    let e = evaluate(&rec, &other, None).unwrap_err().to_string();
    assert!(e.contains("`duck`") && e.contains("not a class"), "{e}");
    let mut renamed = dataset(1, 40);
    renamed.channels[1].name = "current".into();
    let e = evaluate(&rec, &renamed, None).unwrap_err().to_string();
    assert!(e.contains("`load`") && e.contains("current"), "{e}");
}

#[test]
fn auto_filter_searches_and_reports() {
    let cfg = PipelineConfig {
        filter: FilterChoice::Auto,
        ..config()
    };
    let (rec, summary) = train(&dataset(6, 40), &cfg, &CentroidTrainer).unwrap();
    assert!(summary.filter_search.len() >= 6);
    assert!(
        summary.filter_search[0].filter.is_none(),
        "no filter is a candidate"
    );
    let best = summary
        .filter_search
        .iter()
        .map(|t| t.accuracy)
        .fold(0.0, f64::max);
    let chosen = rec.preprocessor.filter.as_ref().map(|f| f.spec());
    let chosen_acc = summary
        .filter_search
        .iter()
        .find(|t| t.filter == chosen)
        .unwrap()
        .accuracy;
    assert_eq!(chosen_acc, best);
}

#[test]
fn bundle_round_trip_and_corruption() {
    let cfg = PipelineConfig {
        features: "all".parse::<FeatureSet>().unwrap(),
        ..config()
    };
    let (rec, summary) = train(&dataset(3, 40), &cfg, &CentroidTrainer).unwrap();
    let test = dataset(2, 40);
    let before = rec
        .predict_proba(&rec.windows(&test, 1).unwrap().windows)
        .unwrap();
    let bundle = Bundle {
        recognizer: rec,
        source: Source::default(),
        summary,
        pipeline: Some(cfg.clone()),
        model: Some(serde_json::json!({"kind": "centroid", "k": 3})),
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.proprio");
    bundle.save(&path).unwrap();
    let back = Bundle::load(&path, &[decode]).unwrap();
    let after = back
        .recognizer
        .predict_proba(&back.recognizer.windows(&test, 1).unwrap().windows)
        .unwrap();
    assert_eq!(before, after);
    assert_eq!(back.recognizer.preprocessor.channels.len(), 3);
    assert_eq!(back.pipeline.as_ref(), Some(&cfg));
    assert_eq!(back.model, bundle.model);
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary file left"
    );

    let mut bytes = std::fs::read(&path).unwrap();
    let n = bytes.len();
    bytes[n - 3] ^= 0xff;
    let e = Bundle::from_bytes(&bytes, &[decode]).err().unwrap();
    assert!(e.contains("corrupt"), "{e}");
    let e = Bundle::from_bytes(&bytes[..n / 2], &[decode])
        .err()
        .unwrap();
    assert!(e.contains("corrupt"), "{e}");
    // A header whose window disagrees with the classifier's input (CRC made valid again).
    let mut h = header(&std::fs::read(&path).unwrap());
    h["window"] = serde_json::json!(12);
    let e = Bundle::from_bytes(&with_header(&std::fs::read(&path).unwrap(), &h), &[decode])
        .err()
        .unwrap();
    assert!(e.contains("inconsistent") && e.contains("12 × 3"), "{e}");
    // Files of another format version than this proprio's (1) are refused by name (README).
    for version in [0u8, 2] {
        let mut old = std::fs::read(&path).unwrap();
        old[8] = version;
        let e = Bundle::from_bytes(&old, &[decode]).err().unwrap();
        assert!(e.contains(&format!("version {version}")), "{e}");
    }
    let e = Bundle::from_bytes(b"hello world, not a model", &[decode])
        .err()
        .unwrap();
    assert!(e.contains("not a proprio model"), "{e}");
    let e = Bundle::load(&dir.path().join("missing"), &[decode])
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("missing") && e.contains("cannot read"), "{e}");
}

/// A file of an older proprio: no pipeline nor hyper-parameters in its header, the flags as
/// text in `source.settings`.
#[test]
fn bundles_without_a_stored_pipeline_still_load() {
    let (rec, summary) = train(&dataset(3, 40), &config(), &CentroidTrainer).unwrap();
    let test = dataset(1, 40);
    let before = rec
        .predict_proba(&rec.windows(&test, 1).unwrap().windows)
        .unwrap();
    let bytes = Bundle {
        recognizer: rec,
        source: Source::default(),
        summary,
        pipeline: Some(config()),
        model: None,
    }
    .to_bytes();
    // Rewrite the header as an older version wrote it.
    let mut header = header(&bytes);
    let h = header.as_object_mut().unwrap();
    assert!(h.remove("pipeline").is_some() && h.remove("model").is_some());
    h["source"]["settings"] = serde_json::json!([["window", "10"], ["model", "centroid"]]);
    let old = with_header(&bytes, &header);
    let back = Bundle::from_bytes(&old, &[decode]).unwrap();
    assert!(back.pipeline.is_none() && back.model.is_none());
    assert_eq!(back.source.settings[0], ("window".into(), "10".into()));
    let after = back
        .recognizer
        .predict_proba(&back.recognizer.windows(&test, 1).unwrap().windows)
        .unwrap();
    assert_eq!(before, after);
}

#[test]
fn a_trainer_that_needs_time_steps_refuses_statistics_naming_the_field() {
    let stats = PipelineConfig {
        window_features: WindowFeatures::Stats,
        ..config()
    };
    let ds = dataset(3, 40);
    assert!(train(&ds, &stats, &CentroidTrainer).is_ok());
    assert!(train(&ds, &config(), &SequenceTrainer(None)).is_ok());
    match train(&ds, &stats, &SequenceTrainer(None)).unwrap_err() {
        RecognitionError::Setting {
            field, value, fix, ..
        } => {
            assert_eq!((field, value.as_str()), ("window_features", "stats"));
            let fix = fix.unwrap();
            assert_eq!((fix.field, fix.value.as_str()), ("window_features", "raw"));
        }
        e => panic!("{e}"),
    }
    let e = train(&ds, &stats, &SequenceTrainer(Some(("augment", "none"))))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("window_features = stats") && e.contains("use augment = none"),
        "{e}"
    );
}

#[test]
fn settings_errors_name_the_field() {
    let ds = dataset(2, 40);
    for (cfg, field) in [
        (
            PipelineConfig {
                stride: 0,
                ..config()
            },
            "stride = 0",
        ),
        (
            PipelineConfig {
                window: 0,
                ..config()
            },
            "window = 0",
        ),
        (
            PipelineConfig {
                window: 41,
                ..config()
            },
            "window = 41",
        ),
        (
            PipelineConfig {
                filter: FilterChoice::Cutoff(9.0),
                ..config()
            },
            "filter = 9",
        ),
        (
            PipelineConfig {
                filter_order: 9,
                ..config()
            },
            "filter_order = 9",
        ),
    ] {
        let e = train(&ds, &cfg, &CentroidTrainer).unwrap_err().to_string();
        assert!(e.starts_with(field), "{field}: {e}");
    }
    let json = r#"{"window": 12, "windw": 3}"#;
    let e = serde_json::from_str::<PipelineConfig>(json)
        .unwrap_err()
        .to_string();
    assert!(e.contains("windw"), "{e}");
    let cfg: PipelineConfig = serde_json::from_str(r#"{"window": 12, "filter": "2.5"}"#).unwrap();
    assert_eq!(
        (cfg.window, cfg.filter, cfg.stride),
        (12, FilterChoice::Cutoff(2.5), 1)
    );
}
