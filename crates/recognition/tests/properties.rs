//! Property tests through the public API: the majority vote refuses exactly the
//! distributions it cannot add and is then left as it was; the bundle reader gives an error,
//! never a panic, for arbitrary bytes and for a valid bundle flipped or cut short.

use std::sync::OnceLock;

use proprio_data::{Channel, Dataset, Episode, Role};
use proprio_models::{decode, RandomForest};
use proprio_recognition::{train, Bundle, MajorityVote, PipelineConfig, Source};
use proptest::prelude::*;

/// Any f64, weighted towards the values a vote must refuse.
fn prob() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => 0.0f64..1.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => any::<f64>(),
    ]
}

/// The bytes of a small valid bundle: a Random Forest on two classes of ramps.
fn bundle_bytes() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let channels = vec![
            Channel::new("a", Role::Angle),
            Channel::new("t", Role::Torque),
        ];
        let episodes = (0..8)
            .map(|i| {
                let slope = if i % 2 == 0 { 1.0 } else { -1.0 };
                let values = (0..2 * 24)
                    .map(|k| slope * (k / 2) as f64 + (k % 2) as f64 + 0.01 * i as f64)
                    .collect();
                Episode::new(format!("e{i}"), ["down", "up"][i % 2], 2, values)
            })
            .collect();
        let ds = Dataset::new(channels, episodes).unwrap();
        let cfg = PipelineConfig {
            window: 8,
            stride: 4,
            ..Default::default()
        };
        let trainer = RandomForest::params().n_trees(4).check().unwrap();
        let (recognizer, summary) = train(&ds, &cfg, &trainer).unwrap();
        Bundle {
            recognizer,
            source: Source::default(),
            summary,
            pipeline: Some(cfg),
            model: None,
        }
        .to_bytes()
    })
}

/// Bytes 12..16 of a bundle hold the CRC-32 of what follows: recomputing it lets damage reach
/// the header and classifier parsers behind the checksum.
fn with_crc(mut bytes: Vec<u8>) -> Vec<u8> {
    if bytes.len() >= 16 {
        let crc = crc32fast::hash(&bytes[16..]);
        bytes[12..16].copy_from_slice(&crc.to_le_bytes());
    }
    bytes
}

/// A loaded bundle must be usable: its classifier predicts windows of the shape its
/// preprocessing makes.
fn check_loaded(b: &Bundle) -> Result<(), TestCaseError> {
    let r = &b.recognizer;
    let (w, c) = r.classifier.input_shape();
    prop_assert_eq!(
        (w, c),
        (r.preprocessor.rows(r.window), r.preprocessor.n_channels())
    );
    let mut ws = proprio_data::Windows::new(w, c);
    ws.push(&vec![0.5; w * c], 0, 0, 0);
    let p = r.classifier.try_predict_proba(&ws);
    prop_assert!(p.is_ok(), "{:?}", p.err());
    prop_assert_eq!(p.unwrap().len(), r.classes.len());
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn the_vote_adds_exactly_the_distributions_it_can(
        k in 1usize..5,
        ps in proptest::collection::vec(proptest::collection::vec(prob(), 0..6), 0..8),
    ) {
        let mut vote = MajorityVote::new(k);
        let mut added = 0;
        for p in &ps {
            let before = vote.clone();
            let addable = p.len() == k && p.iter().all(|x| x.is_finite());
            match vote.add(p) {
                Ok(()) => {
                    prop_assert!(addable, "added {p:?} to a vote of {k}");
                    added += 1;
                }
                Err(e) => {
                    prop_assert!(!addable, "refused {p:?}: {e}");
                    prop_assert_eq!(&vote, &before, "a refused distribution changed the vote");
                }
            }
            prop_assert_eq!(vote.count(), added);
        }
        prop_assert_eq!(vote.prediction().is_some(), added > 0);
        prop_assert!(vote.prediction().is_none_or(|c| c < k));
    }

    #[test]
    fn arbitrary_bytes_are_not_a_bundle(
        body in proptest::collection::vec(any::<u8>(), 0..300),
        framed in any::<bool>(),
    ) {
        // Framed: the magic, this version and a right checksum, then arbitrary bytes.
        let bytes = if framed {
            let mut b = bundle_bytes()[..12].to_vec();
            b.extend_from_slice(&[0; 4]);
            b.extend_from_slice(&body);
            with_crc(b)
        } else {
            body
        };
        prop_assert!(Bundle::from_bytes(&bytes, &[decode]).is_err());
    }

    #[test]
    fn a_damaged_bundle_is_an_error(at in any::<usize>(), mask in 1u8..=255, cut in any::<bool>()) {
        let valid = bundle_bytes();
        let i = at % valid.len();
        let mut bytes = valid.to_vec();
        if cut {
            bytes.truncate(i);
        } else {
            bytes[i] ^= mask;
        }
        // The checksum sees every single-byte change and every cut.
        prop_assert!(Bundle::from_bytes(&bytes, &[decode]).is_err());
        // Behind a recomputed checksum: an error, or a bundle that works.
        if i >= 16 {
            if let Ok(b) = Bundle::from_bytes(&with_crc(bytes), &[decode]) {
                check_loaded(&b)?;
            }
        }
    }
}

#[test]
fn the_valid_bundle_loads() {
    let b = Bundle::from_bytes(bundle_bytes(), &[decode]).unwrap();
    assert_eq!(b.recognizer.classes, ["down", "up"]);
    assert_eq!(b.recognizer.classifier.kind(), "rf");
}
