//! The UEA BasicMotions benchmark loads with the published shape.

use std::path::Path;

use proprio_data::io::{read_dataset, read_ts, ReadOptions};
use proprio_data::Role;

const DIR: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/uea/BasicMotions"
);

#[test]
fn basic_motions_train_and_test() {
    for split in ["TRAIN", "TEST"] {
        let p = format!("{DIR}/BasicMotions_{split}.ts");
        let ds = read_ts(Path::new(&p)).unwrap();
        assert_eq!(ds.len(), 40, "{split}");
        assert_eq!(
            ds.classes,
            vec!["Standing", "Running", "Walking", "Badminton"]
        );
        assert_eq!(ds.class_counts(), vec![10; 4], "{split}");
        assert_eq!(ds.channels.len(), 6);
        assert!(ds
            .channels
            .iter()
            .enumerate()
            .all(|(k, c)| c.name == format!("dim_{k}") && c.role == Role::Signal));
        assert!(ds.episodes.iter().all(|e| e.len() == 100));
        assert_eq!(ds.episodes[0].id, "0");
        assert_eq!(ds.episodes[39].id, "39");
        // First value of the training file, as written in it.
        if split == "TRAIN" {
            assert_eq!(ds.episodes[0].values[0], 0.079106);
        }
        // read_dataset picks the reader from the extension.
        assert_eq!(
            read_dataset(Path::new(&p), &ReadOptions::default()).unwrap(),
            ds
        );
    }
}
