//! The calibrated vote, stopping early and unknown objects, on a synthetic over-confident
//! model whose errors come from each episode's own bias (as a plan or a session would).

use proprio_data::{Channel, Dataset, Episode, Role, Windows};
use proprio_models::{Classifier, ModelError, Trainer, TrainingSet};
use proprio_recognition::cv::{open_set, open_set_splits};
use proprio_recognition::{
    evaluate, train_calibrated, Bundle, CalibrationSplit, PipelineConfig, Reference, Source,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::{header, with_header};

/// Class 1 when the window's mean is above 0, with probability 0.99: sure, often wrong.
struct Sharp {
    w: usize,
    c: usize,
    m: usize,
}

impl Classifier for Sharp {
    fn kind(&self) -> &'static str {
        "sharp"
    }
    fn n_classes(&self) -> usize {
        self.m
    }
    fn input_shape(&self) -> (usize, usize) {
        (self.w, self.c)
    }
    fn predict_proba(&self, x: &Windows) -> Vec<f64> {
        let mut out = Vec::new();
        for i in 0..x.len() {
            let v = x.get(i);
            let mean = v.iter().map(|&a| a as f64).sum::<f64>() / v.len() as f64;
            // The top class by the mean's position among m equal bins of [-1, 1].
            let k = (((mean + 1.0) / 2.0 * self.m as f64).floor() as isize)
                .clamp(0, self.m as isize - 1) as usize;
            let rest = 0.01 / (self.m - 1) as f64;
            out.extend((0..self.m).map(|j| if j == k { 0.99 } else { rest }));
        }
        out
    }
    fn to_bytes(&self) -> Vec<u8> {
        vec![self.w as u8, self.c as u8, self.m as u8]
    }
}

fn decode(kind: &str, b: &[u8]) -> Option<Result<Box<dyn Classifier>, ModelError>> {
    (kind == "sharp").then(|| {
        Ok(Box::new(Sharp {
            w: b[0] as usize,
            c: b[1] as usize,
            m: b[2] as usize,
        }) as Box<dyn Classifier>)
    })
}

/// Fits nothing; with `expect_classes`, checks how many classes it is given.
struct SharpTrainer {
    expect_classes: Option<usize>,
}

impl Trainer for SharpTrainer {
    fn kind(&self) -> &'static str {
        "sharp"
    }
    fn fit(&self, d: &TrainingSet<'_>) -> Result<Box<dyn Classifier>, ModelError> {
        d.validate()?;
        if let Some(m) = self.expect_classes {
            assert_eq!(
                d.n_classes, m,
                "the trainer saw the left-out object's class"
            );
        }
        assert!(d.windows.labels.iter().all(|&l| l < d.n_classes));
        Ok(Box::new(Sharp {
            w: d.windows.w,
            c: d.windows.c,
            m: d.n_classes,
        }))
    }
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

/// `n` episodes per class of `labels` (class `i` centred on its bin of [-1, 1]), 30 states,
/// one angle channel; each episode has its own bias, so that a third of them lie in another
/// class's bin for their whole length. Groups `plan` 0, 1, 2.
fn dataset(labels: &[&str], n: usize, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let m = labels.len() as f64;
    let mut eps = Vec::new();
    for (i, l) in labels.iter().enumerate() {
        let centre = -1.0 + (2 * i + 1) as f64 / m;
        for k in 0..n {
            let bias = 1.2 / m * normal(&mut rng);
            let v: Vec<f64> = (0..30)
                .map(|_| centre + bias + 0.1 / m * normal(&mut rng))
                .collect();
            eps.push(
                Episode::new(format!("{l}{k}"), *l, 1, v).with_meta("plan", (k % 3).to_string()),
            );
        }
    }
    Dataset::new(vec![Channel::new("x", Role::Angle)], eps).unwrap()
}

/// Raw values: no zero-referencing (the class is in the level); 5-state windows.
fn config() -> PipelineConfig {
    PipelineConfig {
        reference: Reference::None,
        window: 5,
        ..Default::default()
    }
}

#[test]
fn calibration_lowers_the_ece_of_an_over_confident_model() {
    let trainer = SharpTrainer {
        expect_classes: None,
    };
    let (rec, _, summary) = train_calibrated(
        &dataset(&["a", "b"], 150, 1),
        &config(),
        &trainer,
        &CalibrationSplit::default(),
    )
    .unwrap();
    assert!(summary.skipped.is_none(), "{:?}", summary.skipped);
    let cal = rec.calibrator.as_ref().expect("a calibrator");
    assert_eq!(
        cal.held_out_episodes, 60,
        "20 % of 150 episodes of each class"
    );
    let ev = evaluate(&rec, &dataset(&["a", "b"], 150, 2), None).unwrap();
    let c = &ev.calibration;
    assert_eq!(c.windows, [1, 5, 10, 25]);
    let ece_cal = c.ece_calibrated.as_ref().unwrap();
    let brier_cal = c.brier_calibrated.as_ref().unwrap();
    for j in 0..4 {
        // Sure at 0.99, right about 80 % of the time: the raw ECE is near 0.2.
        assert!(c.ece_raw[j] > 0.1, "{c:?}");
        assert!(ece_cal[j] < c.ece_raw[j] / 2.0, "{c:?}");
        assert!(brier_cal[j] < c.brier_raw[j], "{c:?}");
    }
    let j = ev.summary_json();
    assert_eq!(
        j["calibration"]["windows"],
        serde_json::json!([1, 5, 10, 25])
    );
    assert_eq!(j["calibration"]["ece_calibrated"][0], ece_cal[0]);
    assert_eq!(j["early_certainty"], "calibrated");
    let early = j["early"].as_array().unwrap();
    assert_eq!(early[0]["p"], 0.0);
    assert!(j["fixed_vote_hm"].as_f64().unwrap() > 0.0);
}

#[test]
fn the_calibrator_is_stored_and_bundles_from_before_load_without_one_and_say_so() {
    let trainer = SharpTrainer {
        expect_classes: None,
    };
    let ds = dataset(&["a", "b"], 30, 3);
    let (rec, summary, _) =
        train_calibrated(&ds, &config(), &trainer, &CalibrationSplit::default()).unwrap();
    let cal = rec.calibrator.clone().unwrap();
    let bundle = Bundle {
        recognizer: rec,
        source: Source::default(),
        summary,
        pipeline: Some(config()),
        model: None,
    };
    let bytes = bundle.to_bytes();
    let back = Bundle::from_bytes(&bytes, &[decode]).unwrap();
    // The same calibrator (JSON keeps its numbers to the last digits printed).
    let got = back.recognizer.calibrator.as_ref().unwrap();
    assert_eq!(
        (got.bands.len(), got.held_out_episodes),
        (cal.bands.len(), 12)
    );
    for (a, b) in got.bands.iter().zip(&cal.bands) {
        assert_eq!((a.min_windows, a.x.len()), (b.min_windows, b.x.len()));
        for (u, v) in a.x.iter().chain(&a.y).zip(b.x.iter().chain(&b.y)) {
            assert!((u - v).abs() < 1e-12);
        }
    }
    assert!(back.calibration_note().is_none());
    // A file written before calibration: no `calibrator` in its header.
    let mut h = header(&bytes);
    assert!(h.as_object_mut().unwrap().remove("calibrator").is_some());
    let old = Bundle::from_bytes(&with_header(&bytes, &h), &[decode]).unwrap();
    assert!(old.recognizer.calibrator.is_none());
    let note = old.calibration_note().unwrap();
    assert!(
        note.contains("no calibrator") && note.contains("raw"),
        "{note}"
    );
    // It still evaluates: raw figures, no calibrated ones.
    let ev = evaluate(&old.recognizer, &ds, None).unwrap();
    assert!(ev.calibration.ece_calibrated.is_none());
    assert_eq!(ev.early.certainty, "raw");
    assert!(ev.summary_json()["calibration"]["ece_calibrated"].is_null());
}

#[test]
fn the_calibration_split_is_by_episode_or_group_and_seeded() {
    let trainer = SharpTrainer {
        expect_classes: None,
    };
    let ds = dataset(&["a", "b"], 30, 4);
    let fit = |split: &CalibrationSplit, seed: u64| {
        let cfg = PipelineConfig { seed, ..config() };
        train_calibrated(&ds, &cfg, &trainer, split)
            .unwrap()
            .0
            .calibrator
    };
    let by_plan = CalibrationSplit {
        group: Some("plan".into()),
        ..Default::default()
    };
    let c = fit(&by_plan, 0).unwrap();
    // One of the three plans: 20 of the 60 episodes.
    assert_eq!(c.held_out_episodes, 20);
    assert!(
        c.held_out_by.starts_with("held out: plan "),
        "{}",
        c.held_out_by
    );
    assert_eq!(fit(&by_plan, 0), Some(c));
    // Cross-fitted: every episode held out once, by plan or by episode.
    for group in [Some("plan".to_string()), None] {
        let c = fit(
            &CalibrationSplit {
                group,
                folds: 3,
                ..Default::default()
            },
            0,
        )
        .unwrap();
        assert_eq!(c.held_out_episodes, 60, "{}", c.held_out_by);
    }
    assert!(c_is_error(&ds, &trainer));
    let none = CalibrationSplit {
        fraction: 0.0,
        ..Default::default()
    };
    assert!(fit(&none, 0).is_none());
    let e = train_calibrated(
        &ds,
        &config(),
        &trainer,
        &CalibrationSplit {
            fraction: 1.0,
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("calibration_held_out = 1"), "{e}");
}

/// `folds = 0` is refused by name.
fn c_is_error(ds: &Dataset, trainer: &SharpTrainer) -> bool {
    let split = CalibrationSplit {
        folds: 0,
        ..Default::default()
    };
    train_calibrated(ds, &config(), trainer, &split)
        .unwrap_err()
        .to_string()
        .starts_with("calibration_folds = 0")
}

#[test]
fn the_open_set_split_never_trains_on_the_held_out_object() {
    let ds = dataset(&["a", "b", "c"], 9, 5);
    let labels = ds.labels();
    let splits = open_set_splits(&ds, "plan", 3).unwrap();
    assert_eq!(splits.len(), 3 * 3);
    for s in &splits {
        let o = ds.class_index(&s.unknown).unwrap();
        assert!(s.train.iter().all(|&i| labels[i] != o), "{}", s.unknown);
        assert!(s.known_test.iter().all(|&i| labels[i] != o));
        assert!(!s.unknown_test.is_empty() && s.unknown_test.iter().all(|&i| labels[i] == o));
        for i in s.known_test.iter().chain(&s.unknown_test) {
            assert!(!s.train.contains(i), "a test episode in training");
            assert!(s
                .held_out
                .contains(&ds.episodes[*i].get("plan").unwrap().to_string()));
        }
        // Everything else is in training: the other plans' known objects.
        assert_eq!(
            s.train.len() + s.known_test.len() + s.unknown_test.len(),
            27 - 6
        );
    }
    // The trainer is given two classes, never the left-out one.
    let trainer = SharpTrainer {
        expect_classes: Some(2),
    };
    let no_cal = CalibrationSplit {
        fraction: 0.0,
        ..Default::default()
    };
    let mut seen = 0;
    let r = open_set(
        &ds,
        "plan",
        3,
        &config(),
        &trainer,
        &no_cal,
        0.5,
        |_, n, _| {
            seen += 1;
            assert_eq!(n, 9);
        },
    )
    .unwrap();
    assert_eq!(seen, 9);
    assert_eq!(r.objects.len(), 3);
    for o in &r.objects {
        assert_eq!((o.known_episodes, o.unknown_episodes), (18, 9));
        for a in [
            o.auroc_raw,
            o.auroc_calibrated,
            o.auroc_energy,
            o.auroc_distance,
        ] {
            assert!((0.0..=1.0).contains(&a), "{o:?}");
        }
    }
    assert!(open_set_splits(&dataset(&["a", "b"], 3, 0), "plan", 3).is_err());
}
