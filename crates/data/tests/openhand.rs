//! The real OpenHand recordings load as documented in `shared/data/openhand/README.md`.

use std::path::Path;
use std::time::Instant;

use proprio_data::io::{read_dataset, CsvColumns, ReadOptions};
use proprio_data::Role;

const FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/openhand/train.csv.gz"
);

pub fn openhand_columns() -> CsvColumns {
    let v = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    CsvColumns {
        episode: Some("episode".into()),
        label: Some("object".into()),
        angles: v(&["actuator_pos_1", "actuator_pos_2"]),
        torques: v(&["actuator_load_1", "actuator_load_2"]),
        actions: v(&["action_1", "action_2"]),
        groups: v(&["plan"]),
        ..Default::default()
    }
}

#[test]
fn openhand_loads_as_documented() {
    let opts = ReadOptions {
        format: None,
        columns: openhand_columns(),
    };
    let t = Instant::now();
    let ds = read_dataset(Path::new(FILE), &opts).unwrap();
    eprintln!("OpenHand train.csv.gz loaded in {:.2?}", t.elapsed());

    assert_eq!(ds.len(), 1450);
    assert_eq!(
        ds.classes,
        vec!["crescent", "cyl20", "cyl30", "ellipse", "obj", "sqr"]
    );
    assert_eq!(ds.class_counts(), vec![145, 116, 743, 159, 135, 152]);
    let roles: Vec<Role> = ds.channels.iter().map(|c| c.role).collect();
    use Role::*;
    assert_eq!(roles, vec![Angle, Angle, Torque, Torque, Action, Action]);
    assert_eq!(ds.channels[2].name, "actuator_load_1");
    let rows: usize = ds.episodes.iter().map(|e| e.len()).sum();
    assert_eq!(rows, 549_754);
    assert!(ds.episodes.iter().all(|e| e.get("plan").is_some()));
    let plans = ds.groups("plan").unwrap();
    assert_eq!(
        plans.len(),
        7,
        "plans 1-7: {:?}",
        plans.keys().collect::<Vec<_>>()
    );
}
