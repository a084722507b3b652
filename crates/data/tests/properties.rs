//! Property tests: every reader gives an error, never a panic, for arbitrary bytes, for
//! text made of the tokens that the formats are built of, and for valid files with a byte
//! flipped or cut short; the `Windows` constructors give an error for any shape.
//! (The ROS 2 bag reader's are in `src/io/rosbag.rs`, beside its bag writer.)

use std::io::Write;
use std::path::Path;

use proprio_data::io::{read_csv, read_csv_from, read_parquet, read_ts, write_parquet};
use proprio_data::io::{CsvColumns, CsvStateStream};
use proprio_data::{Channel, Dataset, Episode, Role, Windows};
use proptest::prelude::*;

fn cols() -> CsvColumns {
    CsvColumns {
        episode: Some("ep".into()),
        label: Some("obj".into()),
        angles: vec!["a".into()],
        torques: vec!["t".into()],
        groups: vec!["plan".into()],
        order: Some("k".into()),
        ..Default::default()
    }
}

/// A dataset a reader returned must be one that `Dataset::with_classes` accepts.
fn check_dataset(ds: &Dataset) -> Result<(), TestCaseError> {
    let again = Dataset::with_classes(ds.channels.clone(), ds.classes.clone(), ds.episodes.clone());
    prop_assert!(
        again.is_ok(),
        "a reader returned an invalid dataset: {:?}",
        again.err()
    );
    Ok(())
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    enc.write_all(bytes).unwrap();
    enc.finish().unwrap()
}

/// Lines of CSV built from tokens that stress the reader: the columns' names, numbers,
/// non-numbers, quotes, empty fields, and both line endings.
fn csv_text() -> impl Strategy<Value = Vec<u8>> {
    let field = prop_oneof![
        Just("ep"),
        Just("obj"),
        Just("a"),
        Just("t"),
        Just("plan"),
        Just("k"),
        Just("e1"),
        Just("e2"),
        Just("1"),
        Just("-2.5e3"),
        Just("NaN"),
        Just("inf"),
        Just(""),
        Just("\""),
        Just("\"x,y\""),
        Just("\u{feff}ep"),
        Just(" 7 "),
        Just("é"),
    ];
    let sep = prop_oneof![4 => Just(","), 1 => Just(";"), 1 => Just("\n"), 1 => Just("\r\n")];
    let line = proptest::collection::vec((field, sep), 0..8)
        .prop_map(|fs| fs.into_iter().flat_map(|(f, s)| [f, s]).collect::<String>());
    let header = Just("ep,obj,plan,t,a,k".to_string());
    let ending = prop_oneof![Just("\n"), Just("\r\n"), Just("\r")];
    (
        prop::option::of(header),
        proptest::collection::vec(line, 0..8),
        ending,
    )
        .prop_map(|(h, lines, end)| {
            let mut all: Vec<String> = h.into_iter().collect();
            all.extend(lines);
            all.join(end).into_bytes()
        })
}

/// Lines of a `.ts` file built from its keywords and values.
fn ts_text() -> impl Strategy<Value = Vec<u8>> {
    let line = prop_oneof![
        Just("@problemName p".to_string()),
        Just("@timeStamps false".to_string()),
        Just("@timeStamps maybe".to_string()),
        Just("@dimensions 2".to_string()),
        Just("@dimensions 0".to_string()),
        Just("@dimensions x".to_string()),
        Just("@classLabel true a b".to_string()),
        Just("@classLabel true".to_string()),
        Just("@classLabel false".to_string()),
        Just("@targetLabel true".to_string()),
        Just("@data".to_string()),
        Just("# comment".to_string()),
        Just(String::new()),
        "[0-9,.:?ab-]{0,20}",
        "[0-9]{1,3}(,[0-9]{1,3}){0,3}:[0-9]{1,3}(,[0-9]{1,3}){0,3}:[ab]",
    ];
    let ending = prop_oneof![Just("\n"), Just("\r\n")];
    (proptest::collection::vec(line, 0..12), ending)
        .prop_map(|(lines, end)| lines.join(end).into_bytes())
}

fn sample() -> Dataset {
    let ch = vec![
        Channel::new("a", Role::Angle),
        Channel::new("t", Role::Torque),
    ];
    let eps = (0..3)
        .map(|i| {
            let vals = (0..2 * (3 + i))
                .map(|k| k as f64 * 0.5 - i as f64)
                .collect();
            Episode::new(format!("e{i}"), ["x", "y"][i % 2], 2, vals).with_meta("plan", "1")
        })
        .collect();
    Dataset::new(ch, eps).unwrap()
}

/// A byte flipped (xor `mask`, never 0) or the file cut at `cut`, per `how`.
fn damage(bytes: &[u8], at: usize, mask: u8, cut: bool) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let i = at % b.len();
    if cut {
        b.truncate(i);
    } else {
        b[i] ^= mask.max(1);
    }
    b
}

/// Reads `bytes` as each reader that takes a path would, from a file of that name.
fn read_file_all_ways(dir: &Path, bytes: &[u8]) -> Result<(), TestCaseError> {
    for name in ["x.csv", "x.ts", "x.parquet"] {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        let read = match name {
            "x.csv" => read_csv(&p, &cols()),
            "x.ts" => read_ts(&p),
            _ => read_parquet(&p, &cols()),
        };
        if let Ok(ds) = read {
            check_dataset(&ds)?;
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_bytes_give_errors(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let dir = tempfile::tempdir().unwrap();
        read_file_all_ways(dir.path(), &bytes)?;
        // The same bytes gzipped, which every text reader decodes first.
        read_file_all_ways(dir.path(), &gzip(&bytes))?;
        // Parquet's magic at both ends, so that its footer parser is reached.
        let mut pq = b"PAR1".to_vec();
        pq.extend_from_slice(&bytes);
        pq.extend_from_slice(b"PAR1");
        read_file_all_ways(dir.path(), &pq)?;
    }

    #[test]
    fn csv_like_text_gives_a_dataset_or_an_error(text in csv_text(), gz in any::<bool>()) {
        let bytes = if gz { gzip(&text) } else { text };
        if let Ok(ds) = read_csv_from(&bytes[..], "x.csv", &cols()) {
            check_dataset(&ds)?;
        }
        let names = vec!["t".to_string(), "a".to_string()];
        if let Ok(stream) = CsvStateStream::new(&bytes[..], "-", &names, Some("ep")) {
            // Rows that are errors are fine; those that are not must be whole and finite.
            for (_, vals) in stream.flatten() {
                prop_assert_eq!(vals.len(), 2);
                prop_assert!(vals.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn ts_like_text_gives_a_dataset_or_an_error(text in ts_text(), gz in any::<bool>()) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.ts");
        std::fs::write(&p, if gz { gzip(&text) } else { text }).unwrap();
        if let Ok(ds) = read_ts(&p) {
            check_dataset(&ds)?;
        }
    }

    #[test]
    fn damaged_parquet_gives_an_error(at in any::<usize>(), mask in any::<u8>(), cut in any::<bool>()) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.parquet");
        write_parquet(&sample(), &p).unwrap();
        let bytes = damage(&std::fs::read(&p).unwrap(), at, mask, cut);
        std::fs::write(&p, &bytes).unwrap();
        if let Ok(ds) = read_parquet(&p, &CsvColumns::default()) {
            check_dataset(&ds)?;
        }
    }

    #[test]
    fn windows_of_any_shape_are_built_or_refused(
        w in 0usize..6,
        c in 0usize..4,
        ep_c in 0usize..4,
        n_values in 0usize..40,
        stride in 0usize..4,
        push_len in 0usize..12,
    ) {
        let ep = Episode {
            id: "e".into(),
            label: "x".into(),
            meta: Default::default(),
            n_channels: ep_c,
            values: (0..n_values).map(|v| v as f64).collect(),
        };
        let whole = ep_c > 0 && n_values % ep_c == 0;
        prop_assert_eq!(ep.check().is_ok(), whole);
        prop_assert_eq!(Windows::try_count(n_values, w, stride).is_ok(), w > 0 && stride > 0);
        match Windows::try_from_episode(&ep, w, stride, 1, 2) {
            Ok(ws) => {
                prop_assert!(whole && w > 0 && stride > 0);
                prop_assert!(ws.validate().is_ok());
                prop_assert_eq!(ws.len(), Windows::count(ep.len(), w, stride));
                for (k, &s) in ws.starts.iter().enumerate() {
                    let want: Vec<f32> = ep.values[s * ep_c..(s + w) * ep_c].iter().map(|&v| v as f32).collect();
                    prop_assert_eq!(ws.get(k), &want[..]);
                }
            }
            Err(_) => prop_assert!(!(whole && w > 0 && stride > 0)),
        }
        let mut ws = Windows::new(w, c);
        let pushed = ws.try_push(&vec![0.5; push_len], 0, 0, 0);
        prop_assert_eq!(pushed.is_ok(), w > 0 && c > 0 && push_len == w * c);
        prop_assert!(ws.validate().is_ok() || w == 0 || c == 0);
        let before = ws.clone();
        if ws.try_push_episode(&ep, stride, 0, 0).is_err() {
            prop_assert_eq!(&ws, &before, "a failed push changed the windows");
        }
        let mut other = Windows::new(w, c);
        other.data.push(1.0);
        prop_assert!(ws.try_append(&other).is_err());
        prop_assert_eq!(&ws.data.len(), &(ws.len() * ws.dim()));
    }
}
