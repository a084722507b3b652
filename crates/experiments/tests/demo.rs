//! The demo: simulated data, a model file, the vote's evaluation, and a step-by-step
//! recognition that ends where the offline vote ends.

use proprio_experiments::{demo, DemoOptions};

#[test]
fn demo_simulates_trains_evaluates_and_streams() {
    let dir = tempfile::tempdir().unwrap();
    let mut o = DemoOptions::new(dir.path());
    o.train_episodes = 4;
    o.test_episodes = 1;
    let mut log = Vec::new();
    let s = demo(&o, &mut log).unwrap();
    let log = String::from_utf8(log).unwrap();
    for f in ["train.parquet", "test.parquet", "model.proprio"] {
        assert!(dir.path().join(f).exists(), "{f} missing:\n{log}");
    }
    assert_eq!(s.evaluation.episode_count, 8, "{log}");
    // 101 states, w = 50: 52 inferences, the last at step 100.
    assert_eq!(s.steps.len(), 52);
    assert_eq!(s.steps[0].0, 49);
    assert_eq!(s.steps.last().unwrap().0, 100);
    assert!(s.steps.iter().all(|(_, _, c)| (0.0..=1.0).contains(c)));
    // The stream's last vote is the offline vote of the same episode.
    let ev = &s.evaluation;
    let e = ev.episodes.iter().find(|e| e.id == s.episode).unwrap();
    assert_eq!(ev.classes[e.predicted], s.steps.last().unwrap().1);
    assert!((e.certainty - s.steps.last().unwrap().2).abs() < 1e-12);
    assert!(
        log.contains("majority vote accuracy") && log.contains("step 100"),
        "{log}"
    );
}
