//! ROS 2 bags (MCAP storage) into a [`Dataset`] (behind the `rosbag` feature).
//!
//! Two kinds of recording are understood:
//!
//! * `sensor_msgs/msg/JointState` on a chosen topic (default `/joint_states`): each message is
//!   one state, `position` → angle channels and `effort` → torque channels of the chosen joints
//!   (default: every joint of the first message, in its order). Joints are looked up by name in
//!   every message, so the publisher may order them differently from one message to the next.
//! * `std_msgs/msg/Float32MultiArray` on `/gripper/pos` and `/gripper/load`, as the Yale
//!   OpenHand ROS node publishes them: each `/gripper/pos` message is one state, with the latest
//!   `/gripper/load` at or before it (states before the first load are dropped). Joints are
//!   named by `joints` if given, else `motor0`, `motor1`, ...
//!
//! Channels are named `{joint}.angle` and `{joint}.torque` by [`joint_channels`], as the live
//! hand's are. Messages are ordered by log time. A bag is one episode, or several when
//! `gap_s` splits it where consecutive states are further apart than that. Messages must be
//! CDR-encoded (`message_encoding` `cdr`), as every ROS 2 bag's are.
//!
//! A bag is a `.mcap` file, or a rosbag2 directory (with `metadata.yaml`) whose `.mcap` files
//! are read together.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::guard_panics;
use crate::{joint_channels, DataError, Dataset, Episode};

/// CDR message definitions (the fields in declaration order, as ROS 2 serializes them).
pub mod msg {
    use super::*;

    /// `builtin_interfaces/msg/Time`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Time {
        pub sec: i32,
        pub nanosec: u32,
    }

    /// `std_msgs/msg/Header`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Header {
        pub stamp: Time,
        pub frame_id: String,
    }

    /// `sensor_msgs/msg/JointState`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct JointState {
        pub header: Header,
        pub name: Vec<String>,
        pub position: Vec<f64>,
        pub velocity: Vec<f64>,
        pub effort: Vec<f64>,
    }

    /// `std_msgs/msg/MultiArrayDimension`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct MultiArrayDimension {
        pub label: String,
        pub size: u32,
        pub stride: u32,
    }

    /// `std_msgs/msg/MultiArrayLayout`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct MultiArrayLayout {
        pub dim: Vec<MultiArrayDimension>,
        pub data_offset: u32,
    }

    /// `std_msgs/msg/Float32MultiArray`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Float32MultiArray {
        pub layout: MultiArrayLayout,
        pub data: Vec<f32>,
    }

    pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
    pub const FLOAT32_MULTI_ARRAY: &str = "std_msgs/msg/Float32MultiArray";

    /// Decodes a CDR message (with its 4-byte encapsulation header).
    pub fn decode<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T, cdr::Error> {
        cdr::deserialize(bytes)
    }

    /// Encodes a message as ROS 2 does (little-endian CDR with its encapsulation header).
    pub fn encode<T: Serialize>(m: &T) -> Result<Vec<u8>, cdr::Error> {
        cdr::serialize::<_, _, cdr::CdrLe>(m, cdr::Infinite)
    }
}

/// The OpenHand node's topics.
pub const GRIPPER_POS_TOPIC: &str = "/gripper/pos";
pub const GRIPPER_LOAD_TOPIC: &str = "/gripper/load";

/// How to read a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct BagOptions {
    /// Label of every episode (the object held).
    pub label: String,
    /// The JointState topic.
    pub topic: String,
    /// Joints to keep, in this order; empty: all joints of the first message.
    pub joints: Vec<String>,
    /// Split episodes where consecutive states are more than this many seconds apart.
    pub gap_s: Option<f64>,
}

impl BagOptions {
    pub fn new(label: impl Into<String>) -> Self {
        BagOptions {
            label: label.into(),
            topic: "/joint_states".into(),
            joints: Vec::new(),
            gap_s: None,
        }
    }
}

/// A bag's problem, naming the bag (errors are [`DataError`]s, as every reader's).
fn invalid(path: &Path, message: impl Into<String>) -> DataError {
    DataError::at(path, None, None, message)
}

/// Whether `path` looks like a bag: a `.mcap` file, or a directory with `metadata.yaml`.
pub fn is_bag(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
        || (path.is_dir() && path.join("metadata.yaml").is_file())
}

/// The MCAP files of a bag, in name order.
fn mcap_files(path: &Path) -> Result<Vec<PathBuf>, DataError> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let io = |source| DataError::io(path, source);
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(invalid(path, "a bag directory without .mcap files (only MCAP storage is read; convert sqlite3 bags with `ros2 bag convert`)"));
    }
    Ok(files)
}

/// The least record length limit of the MCAP reader (see `read_messages`), 1 MiB: a message
/// of up to this size reads even from a small compressed file, and a corrupt length costs at
/// most this much memory (the reader zero-fills what it reserves).
const RECORD_FLOOR: usize = 1 << 20;

struct Raw {
    topic: String,
    schema: String,
    encoding: String,
    log_time: u64,
    data: Vec<u8>,
}

/// Every message of the bag on the wanted topics, ordered by log time; and every topic seen.
fn read_messages(
    path: &Path,
    topics: &[&str],
) -> Result<(Vec<Raw>, BTreeMap<String, String>), DataError> {
    let mut out = Vec::new();
    let mut seen = BTreeMap::new();
    for file in mcap_files(path)? {
        let f = File::open(&file).map_err(|source| DataError::io(&file, source))?;
        let size = f
            .metadata()
            .map_err(|source| DataError::io(&file, source))?
            .len();
        // A record's length is read from the file: without a limit, a corrupt one makes the
        // reader reserve that much memory and abort the process. No record is longer than its
        // file, except inside a compressed chunk, hence the floor.
        let limit = usize::try_from(size)
            .unwrap_or(usize::MAX)
            .max(RECORD_FLOOR);
        // Chunk checksums too: a damaged chunk is an error rather than wrong states (the whole
        // file is read before any state is used).
        let options = mcap::sans_io::LinearReaderOptions {
            validate_chunk_crcs: true,
            ..Default::default()
        }
        .with_record_length_limit(limit);
        let reader = mcap::io::MessageReader::new_with_options(BufReader::new(f), options);
        // The mcap crate panics on some corrupt files (found by the property tests below).
        guard_panics(&file, "MCAP", || {
            read_file(&file, reader, topics, &mut out, &mut seen)
        })?;
    }
    out.sort_by_key(|r| r.log_time);
    Ok((out, seen))
}

/// The messages of one MCAP file into `out`, the topics into `seen`.
fn read_file(
    file: &Path,
    reader: mcap::io::MessageReader<BufReader<File>>,
    topics: &[&str],
    out: &mut Vec<Raw>,
    seen: &mut BTreeMap<String, String>,
) -> Result<(), DataError> {
    for m in reader {
        let m = m.map_err(|e| invalid(file, format!("not a readable MCAP file: {e}")))?;
        let schema = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        seen.entry(m.channel.topic.clone())
            .or_insert_with(|| schema.clone());
        if topics.contains(&m.channel.topic.as_str()) {
            out.push(Raw {
                topic: m.channel.topic.clone(),
                schema,
                encoding: m.channel.message_encoding.clone(),
                log_time: m.log_time,
                data: m.data.into_owned(),
            });
        }
    }
    Ok(())
}

fn check_type(path: &Path, r: &Raw, want: &str) -> Result<(), DataError> {
    if r.schema != want {
        return Err(invalid(
            path,
            format!("topic `{}` carries `{}`, not `{want}`", r.topic, r.schema),
        ));
    }
    if r.encoding != "cdr" {
        return Err(invalid(
            path,
            format!(
                "topic `{}` is encoded as `{}`, not CDR",
                r.topic, r.encoding
            ),
        ));
    }
    Ok(())
}

/// Reads one bag into a dataset (see the module documentation).
pub fn read_bag(path: &Path, opts: &BagOptions) -> Result<Dataset, DataError> {
    if opts.label.trim().is_empty() {
        return Err(invalid(path, "a bag needs a label (the object held)"));
    }
    if let Some(g) = opts.gap_s {
        if !g.is_finite() || g <= 0.0 {
            return Err(invalid(path, format!("the gap must be positive, not {g}")));
        }
    }
    let wanted = [opts.topic.as_str(), GRIPPER_POS_TOPIC, GRIPPER_LOAD_TOPIC];
    let (msgs, seen) = read_messages(path, &wanted)?;
    let (joints, times, rows) = if seen.contains_key(&opts.topic) {
        joint_states(path, opts, &msgs)?
    } else if seen.contains_key(GRIPPER_POS_TOPIC) {
        gripper(path, opts, &msgs)?
    } else {
        return Err(invalid(
            path,
            format!(
                "no topic `{}` (JointState) nor `{GRIPPER_POS_TOPIC}`; the bag has: {}",
                opts.topic,
                seen.iter()
                    .map(|(t, s)| format!("{t} ({s})"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    };
    if rows.is_empty() {
        return Err(invalid(path, "no states in the bag"));
    }
    let chans = joint_channels(&joints);
    let n = chans.len();
    // Split at gaps.
    let mut bounds = vec![0];
    if let Some(g) = opts.gap_s {
        let g_ns = g * 1e9;
        for i in 1..times.len() {
            if (times[i] - times[i - 1]) as f64 > g_ns {
                bounds.push(i);
            }
        }
    }
    bounds.push(rows.len());
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bag".into());
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let parts = bounds.len() - 1;
    let episodes = bounds
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let values: Vec<f64> = rows[w[0]..w[1]].iter().flatten().copied().collect();
            let id = if parts > 1 {
                format!("{stem}-{k}")
            } else {
                stem.clone()
            };
            Ok(Episode::try_new(id, opts.label.clone(), n, values)
                .map_err(|e| invalid(path, e.to_string()))?
                .with_meta("bag", name.clone())
                .with_meta("start_ns", times[w[0]].to_string()))
        })
        .collect::<Result<Vec<_>, DataError>>()?;
    Dataset::new(chans, episodes).map_err(|e| invalid(path, e.to_string()))
}

type States = (Vec<String>, Vec<u64>, Vec<Vec<f64>>);

fn joint_states(path: &Path, opts: &BagOptions, msgs: &[Raw]) -> Result<States, DataError> {
    let mut joints = opts.joints.clone();
    let mut times = Vec::new();
    let mut rows = Vec::new();
    let mut with_effort = None;
    for (k, r) in msgs.iter().filter(|r| r.topic == opts.topic).enumerate() {
        check_type(path, r, msg::JOINT_STATE)?;
        let m: msg::JointState = msg::decode(&r.data).map_err(|e| {
            invalid(
                path,
                format!("message {k} on `{}`: bad CDR: {e}", opts.topic),
            )
        })?;
        if joints.is_empty() {
            joints = m.name.clone();
            if joints.is_empty() {
                return Err(invalid(path, "the first JointState has no joint names"));
            }
        }
        let effort = !m.effort.is_empty();
        if *with_effort.get_or_insert(effort) != effort {
            return Err(invalid(
                path,
                format!(
                    "message {k} on `{}` has efforts where others do not (or the reverse)",
                    opts.topic
                ),
            ));
        }
        let mut row = Vec::with_capacity(joints.len() * 2);
        let mut torques = Vec::with_capacity(joints.len());
        for j in &joints {
            let i = m.name.iter().position(|n| n == j).ok_or_else(|| {
                invalid(
                    path,
                    format!(
                        "message {k} on `{}` has no joint `{j}` (it has {:?})",
                        opts.topic, m.name
                    ),
                )
            })?;
            let p = *m.position.get(i).ok_or_else(|| {
                invalid(path, format!("message {k}: joint `{j}` has no position"))
            })?;
            row.push(p);
            if effort {
                torques.push(*m.effort.get(i).ok_or_else(|| {
                    invalid(path, format!("message {k}: joint `{j}` has no effort"))
                })?);
            }
        }
        if !effort {
            torques = vec![f64::NAN; joints.len()];
        }
        row.extend(torques);
        times.push(r.log_time);
        rows.push(row);
    }
    if with_effort == Some(false) {
        return Err(invalid(
            path,
            format!(
                "the JointState messages on `{}` have no efforts: torques are needed",
                opts.topic
            ),
        ));
    }
    Ok((joints, times, rows))
}

fn gripper(path: &Path, opts: &BagOptions, msgs: &[Raw]) -> Result<States, DataError> {
    let mut joints = opts.joints.clone();
    let mut times = Vec::new();
    let mut rows = Vec::new();
    let mut load: Option<Vec<f64>> = None;
    for (k, r) in msgs.iter().enumerate() {
        if r.topic != GRIPPER_POS_TOPIC && r.topic != GRIPPER_LOAD_TOPIC {
            continue;
        }
        check_type(path, r, msg::FLOAT32_MULTI_ARRAY)?;
        let m: msg::Float32MultiArray = msg::decode(&r.data)
            .map_err(|e| invalid(path, format!("message {k} on `{}`: bad CDR: {e}", r.topic)))?;
        let data: Vec<f64> = m.data.iter().map(|&x| x as f64).collect();
        if joints.is_empty() {
            joints = (0..data.len()).map(|i| format!("motor{i}")).collect();
            if joints.is_empty() {
                return Err(invalid(
                    path,
                    format!("message {k} on `{}` has no values", r.topic),
                ));
            }
        }
        if data.len() != joints.len() {
            return Err(invalid(
                path,
                format!(
                    "message {k} on `{}` has {} values for {} joints {joints:?}",
                    r.topic,
                    data.len(),
                    joints.len()
                ),
            ));
        }
        if r.topic == GRIPPER_LOAD_TOPIC {
            load = Some(data);
        } else if let Some(l) = &load {
            let mut row = data;
            row.extend_from_slice(l);
            times.push(r.log_time);
            rows.push(row);
        }
    }
    Ok((joints, times, rows))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap as Map;

    fn write_bag(
        path: &Path,
        compression: Option<mcap::Compression>,
        msgs: &[(&str, &str, u64, Vec<u8>)],
    ) {
        let opts = mcap::WriteOptions::new()
            .compression(compression)
            .profile("ros2");
        let mut w = opts
            .create(std::io::BufWriter::new(File::create(path).unwrap()))
            .unwrap();
        let mut chans = Map::new();
        for (topic, ty, t, data) in msgs {
            let id = *chans.entry(topic.to_string()).or_insert_with(|| {
                let s = w.add_schema(ty, "ros2msg", b"").unwrap();
                w.add_channel(s, topic, "cdr", &Map::new()).unwrap()
            });
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: id,
                    sequence: 0,
                    log_time: *t,
                    publish_time: *t,
                },
                data,
            )
            .unwrap();
        }
        w.finish().unwrap();
    }

    fn js(names: &[&str], pos: &[f64], eff: &[f64]) -> Vec<u8> {
        msg::encode(&msg::JointState {
            header: msg::Header {
                stamp: msg::Time { sec: 1, nanosec: 2 },
                frame_id: "base".into(),
            },
            name: names.iter().map(|s| s.to_string()).collect(),
            position: pos.to_vec(),
            velocity: vec![],
            effort: eff.to_vec(),
        })
        .unwrap()
    }

    #[test]
    fn joint_states_by_name_and_gap() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("grasp.mcap");
        let s = 1_000_000_000u64;
        write_bag(
            &p,
            Some(mcap::Compression::Zstd),
            &[
                (
                    "/joint_states",
                    msg::JOINT_STATE,
                    s,
                    js(&["a", "b", "c"], &[0.1, 0.2, 0.3], &[1.0, 2.0, 3.0]),
                ),
                // Out of file order in time, and joints reordered.
                (
                    "/joint_states",
                    msg::JOINT_STATE,
                    3 * s,
                    js(&["c", "b", "a"], &[3.3, 2.2, 1.1], &[30.0, 20.0, 10.0]),
                ),
                (
                    "/joint_states",
                    msg::JOINT_STATE,
                    s + s / 10,
                    js(&["a", "b", "c"], &[0.4, 0.5, 0.6], &[4.0, 5.0, 6.0]),
                ),
                ("/other", msg::FLOAT32_MULTI_ARRAY, s, vec![0, 1, 0, 0]),
            ],
        );
        let mut o = BagOptions::new("cube");
        o.joints = vec!["b".into(), "a".into()];
        let d = read_bag(&p, &o).unwrap();
        let names: Vec<&str> = d.channels.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["b.angle", "a.angle", "b.torque", "a.torque"]);
        assert_eq!(d.len(), 1);
        assert_eq!(
            d.episodes[0].values,
            vec![0.2, 0.1, 2.0, 1.0, 0.5, 0.4, 5.0, 4.0, 2.2, 1.1, 20.0, 10.0]
        );
        o.gap_s = Some(1.0);
        let d = read_bag(&p, &o).unwrap();
        assert_eq!(d.len(), 2);
        assert_eq!((d.episodes[0].len(), d.episodes[1].len()), (2, 1));
        assert_eq!(d.episodes[1].id, "grasp-1");
        assert_eq!(d.classes, vec!["cube"]);
        o.joints = vec!["z".into()];
        let e = read_bag(&p, &o).unwrap_err().to_string();
        assert!(e.contains("no joint `z`"), "{e}");
        o.topic = "/nothing".into();
        let e = read_bag(&p, &o).unwrap_err().to_string();
        assert!(
            e.contains("/joint_states (sensor_msgs/msg/JointState)"),
            "{e}"
        );
    }

    /// A valid bag of both kinds of topic, as bytes, its chunks compressed or not.
    fn valid_bag(dir: &Path, compression: Option<mcap::Compression>) -> Vec<u8> {
        let p = dir.join("valid.mcap");
        let arr = |v: &[f32]| {
            msg::encode(&msg::Float32MultiArray {
                layout: msg::MultiArrayLayout::default(),
                data: v.to_vec(),
            })
            .unwrap()
        };
        write_bag(
            &p,
            compression,
            &[
                (
                    "/joint_states",
                    msg::JOINT_STATE,
                    1,
                    js(&["a", "b"], &[0.1, 0.2], &[1.0, 2.0]),
                ),
                (
                    "/joint_states",
                    msg::JOINT_STATE,
                    2,
                    js(&["a", "b"], &[0.3, 0.4], &[3.0, 4.0]),
                ),
                (
                    GRIPPER_LOAD_TOPIC,
                    msg::FLOAT32_MULTI_ARRAY,
                    1,
                    arr(&[5.0, 6.0]),
                ),
                (
                    GRIPPER_POS_TOPIC,
                    msg::FLOAT32_MULTI_ARRAY,
                    2,
                    arr(&[0.5, 0.6]),
                ),
            ],
        );
        std::fs::read(&p).unwrap()
    }

    /// Reads `bytes` as a bag through both topics: an error or a valid dataset.
    fn read_both(dir: &Path, bytes: &[u8]) -> Result<(), proptest::test_runner::TestCaseError> {
        let p = dir.join("x.mcap");
        std::fs::write(&p, bytes).unwrap();
        for topic in ["/joint_states", "/none"] {
            let mut o = BagOptions::new("obj");
            o.topic = topic.into();
            if let Ok(ds) = read_bag(&p, &o) {
                let again = Dataset::with_classes(ds.channels, ds.classes, ds.episodes);
                proptest::prop_assert!(again.is_ok(), "{:?}", again.err());
            }
        }
        Ok(())
    }

    #[test]
    fn empty_gripper_messages_are_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("empty.mcap");
        let empty = msg::encode(&msg::Float32MultiArray::default()).unwrap();
        write_bag(
            &p,
            None,
            &[
                (
                    GRIPPER_LOAD_TOPIC,
                    msg::FLOAT32_MULTI_ARRAY,
                    1,
                    empty.clone(),
                ),
                (GRIPPER_POS_TOPIC, msg::FLOAT32_MULTI_ARRAY, 2, empty),
            ],
        );
        let e = read_bag(&p, &BagOptions::new("obj"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("message 0 on `/gripper/load` has no values"),
            "{e}"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// Arbitrary bytes, with and without MCAP's magic in front, give an error.
        #[test]
        fn arbitrary_bytes_are_an_error(
            bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..512)
        ) {
            let dir = tempfile::tempdir().unwrap();
            read_both(dir.path(), &bytes)?;
            let mut magic = b"\x89MCAP0\r\n".to_vec();
            magic.extend_from_slice(&bytes);
            read_both(dir.path(), &magic)?;
        }

        /// A valid bag (chunks plain or zstd) with one byte flipped, or cut short, gives an
        /// error or a valid dataset.
        #[test]
        fn damaged_bags_are_an_error(
            at in 0usize..100_000,
            mask in 1u8..=255,
            cut in proptest::prelude::any::<bool>(),
            zstd in proptest::prelude::any::<bool>(),
        ) {
            let dir = tempfile::tempdir().unwrap();
            let mut bytes = valid_bag(dir.path(), zstd.then_some(mcap::Compression::Zstd));
            let i = at % bytes.len();
            if cut {
                bytes.truncate(i);
            } else {
                bytes[i] ^= mask;
            }
            read_both(dir.path(), &bytes)?;
        }
    }
}
