//! Parquet: proprio's native storage format, and a reader for Parquet tables from elsewhere.
//!
//! Native files are plain tables that pandas opens directly (`pandas.read_parquet`): one row
//! per step with columns `episode`, `label`, `step`, one nullable text column per metadata key,
//! then one `Float64` column per channel. What a table cannot say (channel roles, the class list
//! and its order, which columns are metadata) is stored as JSON under the file's key-value
//! metadata key `proprio`, so reading a native file restores the [`Dataset`] exactly. An episode
//! with no states is kept as one row whose `step` and channels are null.
//!
//! A Parquet file without that key is read like a CSV, with [`CsvColumns`] naming the columns.
//! Writes go to a temporary file in the target directory, renamed into place only on success,
//! so that a failed or interrupted write never leaves a half-written file behind.

use std::collections::BTreeSet;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{Float64Builder, Int64Builder, StringBuilder};
use arrow_array::cast::AsArray;
use arrow_array::types::{
    Float32Type, Float64Type, Int16Type, Int32Type, Int64Type, Int8Type, UInt16Type, UInt32Type,
    UInt64Type, UInt8Type,
};
use arrow_array::{Array, ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde::{Deserialize, Serialize};

use super::assemble::Table;
use super::csv::{file_stem, requested_channels, require_label};
use super::{guard_panics, CsvColumns};
use crate::{Channel, DataError, Dataset};

/// The file key-value metadata key holding [`NativeMeta`].
pub const METADATA_KEY: &str = "proprio";
/// The version of the native layout this build writes; files of a newer version are refused.
pub const FORMAT_VERSION: u64 = 1;

/// What the table alone cannot say, stored as JSON under [`METADATA_KEY`].
#[derive(Debug, Serialize, Deserialize)]
struct NativeMeta {
    format_version: u64,
    classes: Vec<String>,
    channels: Vec<Channel>,
    meta: Vec<String>,
}

fn pq_err(path: &Path, e: impl std::fmt::Display) -> DataError {
    DataError::at(path, None, None, format!("parquet: {e}"))
}

/// Writes `ds` in the native layout, atomically (temporary file in the same directory, then
/// rename).
pub fn write_parquet(ds: &Dataset, path: &Path) -> Result<(), DataError> {
    let meta_keys: Vec<String> = ds
        .episodes
        .iter()
        .flat_map(|e| e.meta.keys().cloned())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    // Column names must be unique, or the table could not be read back by name.
    let mut seen = BTreeSet::new();
    for name in ["episode", "label", "step"]
        .into_iter()
        .chain(meta_keys.iter().map(String::as_str))
        .chain(ds.channels.iter().map(|c| c.name.as_str()))
    {
        if !seen.insert(name) {
            return Err(DataError::Invalid(format!(
                "cannot write {}: the column name `{name}` would appear twice (channel and metadata names must differ from each other and from episode, label, step)",
                path.display()
            )));
        }
    }

    let rows: usize = ds.episodes.iter().map(|e| e.len().max(1)).sum();
    let mut episode = StringBuilder::with_capacity(rows, rows * 16);
    let mut label = StringBuilder::with_capacity(rows, rows * 8);
    let mut step = Int64Builder::with_capacity(rows);
    let mut metas: Vec<StringBuilder> = meta_keys.iter().map(|_| StringBuilder::new()).collect();
    let mut chans: Vec<Float64Builder> = ds
        .channels
        .iter()
        .map(|_| Float64Builder::with_capacity(rows))
        .collect();
    for e in &ds.episodes {
        let n = e.len();
        for t in 0..n.max(1) {
            episode.append_value(&e.id);
            label.append_value(&e.label);
            for (b, k) in metas.iter_mut().zip(&meta_keys) {
                b.append_option(e.get(k));
            }
            if n == 0 {
                // An empty episode: one marker row so that it survives the round trip.
                step.append_null();
                chans.iter_mut().for_each(|b| b.append_null());
            } else {
                step.append_value(t as i64);
                for (b, &v) in chans.iter_mut().zip(e.state(t)) {
                    b.append_value(v);
                }
            }
        }
    }

    let mut fields = vec![
        Field::new("episode", DataType::Utf8, false),
        Field::new("label", DataType::Utf8, false),
        Field::new("step", DataType::Int64, true),
    ];
    fields.extend(
        meta_keys
            .iter()
            .map(|k| Field::new(k, DataType::Utf8, true)),
    );
    fields.extend(
        ds.channels
            .iter()
            .map(|c| Field::new(&c.name, DataType::Float64, true)),
    );
    let schema = Arc::new(Schema::new(fields));
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(episode.finish()),
        Arc::new(label.finish()),
        Arc::new(step.finish()),
    ];
    columns.extend(metas.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
    columns.extend(chans.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
    let batch = RecordBatch::try_new(schema.clone(), columns).map_err(|e| pq_err(path, e))?;

    let native = NativeMeta {
        format_version: FORMAT_VERSION,
        classes: ds.classes.clone(),
        channels: ds.channels.clone(),
        meta: meta_keys,
    };
    let json = serde_json::to_string(&native).expect("metadata serialises");
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_key_value_metadata(Some(vec![KeyValue::new(METADATA_KEY.to_string(), json)]))
        .build();

    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(&dir).map_err(|e| DataError::io(&dir, e))?;
    {
        let mut writer = ArrowWriter::try_new(tmp.as_file_mut(), schema, Some(props))
            .map_err(|e| pq_err(path, e))?;
        writer.write(&batch).map_err(|e| pq_err(path, e))?;
        writer.close().map_err(|e| pq_err(path, e))?;
    }
    tmp.as_file()
        .sync_all()
        .map_err(|e| DataError::io(path, e))?;
    // Temporary files are created private (0600); a written dataset should be readable like
    // any other file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644))
            .map_err(|e| DataError::io(path, e))?;
    }
    tmp.persist(path)
        .map_err(|e| DataError::io(path, e.error))?;
    Ok(())
}

/// Text values of a column of any string, dictionary, integer or boolean type (ids and labels
/// are often stored as integers or pandas categoricals elsewhere).
fn strings(arr: &dyn Array) -> Option<Vec<Option<String>>> {
    macro_rules! prim {
        ($t:ty) => {
            if let Some(a) = arr.as_primitive_opt::<$t>() {
                return Some(a.iter().map(|v| v.map(|v| v.to_string())).collect());
            }
        };
    }
    if let Some(a) = arr.as_string_opt::<i32>() {
        return Some(a.iter().map(|v| v.map(str::to_string)).collect());
    }
    if let Some(a) = arr.as_string_opt::<i64>() {
        return Some(a.iter().map(|v| v.map(str::to_string)).collect());
    }
    if let Some(a) = arr.as_string_view_opt() {
        return Some(a.iter().map(|v| v.map(str::to_string)).collect());
    }
    if let Some(d) = arr.as_any_dictionary_opt() {
        let values = strings(d.values().as_ref())?;
        return Some(
            d.normalized_keys()
                .into_iter()
                .enumerate()
                .map(|(i, k)| {
                    if arr.is_null(i) {
                        None
                    } else {
                        values.get(k).cloned().flatten()
                    }
                })
                .collect(),
        );
    }
    if let Some(a) = arr.as_boolean_opt() {
        return Some(a.iter().map(|v| v.map(|v| v.to_string())).collect());
    }
    prim!(Int64Type);
    prim!(Int32Type);
    prim!(Int16Type);
    prim!(Int8Type);
    prim!(UInt64Type);
    prim!(UInt32Type);
    prim!(UInt16Type);
    prim!(UInt8Type);
    prim!(Float64Type);
    prim!(Float32Type);
    None
}

/// Numeric values of a column of any float or integer type.
fn numbers(arr: &dyn Array) -> Option<Vec<Option<f64>>> {
    macro_rules! prim {
        ($t:ty) => {
            if let Some(a) = arr.as_primitive_opt::<$t>() {
                return Some(a.iter().map(|v| v.map(|v| v as f64)).collect());
            }
        };
    }
    prim!(Float64Type);
    prim!(Float32Type);
    prim!(Int64Type);
    prim!(Int32Type);
    prim!(Int16Type);
    prim!(Int8Type);
    prim!(UInt64Type);
    prim!(UInt32Type);
    prim!(UInt16Type);
    prim!(UInt8Type);
    None
}

/// Reads the columns of one batch that a dataset needs.
struct Columns {
    episode: Option<Vec<Option<String>>>,
    label: Vec<Option<String>>,
    groups: Vec<Vec<Option<String>>>,
    order: Option<Vec<Option<f64>>>,
    channels: Vec<Vec<Option<f64>>>,
}

/// Which columns to read, by name.
struct Wanted<'a> {
    episode: Option<&'a str>,
    label: &'a str,
    groups: &'a [String],
    order: Option<&'a str>,
    channels: Vec<&'a str>,
}

impl Wanted<'_> {
    /// Checks that every wanted column exists, before reading any data.
    fn check(&self, path: &Path, schema: &Schema) -> Result<(), DataError> {
        let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
        let all = self
            .episode
            .into_iter()
            .chain([self.label])
            .chain(self.groups.iter().map(String::as_str))
            .chain(self.order)
            .chain(self.channels.iter().copied());
        for c in all {
            if !names.contains(&c) {
                return Err(DataError::at(
                    path,
                    None,
                    Some(c),
                    format!("no such column; the columns are: {}", names.join(", ")),
                ));
            }
        }
        Ok(())
    }

    fn read(&self, path: &Path, batch: &RecordBatch) -> Result<Columns, DataError> {
        let col = |name: &str| {
            batch
                .column_by_name(name)
                .expect("checked against the schema")
        };
        let text = |name: &str| {
            let a = col(name);
            strings(a.as_ref()).ok_or_else(|| {
                DataError::at(
                    path,
                    None,
                    Some(name),
                    format!("type {} cannot be read as text", a.data_type()),
                )
            })
        };
        let num = |name: &str| {
            let a = col(name);
            numbers(a.as_ref()).ok_or_else(|| {
                DataError::at(
                    path,
                    None,
                    Some(name),
                    format!("type {} is not numeric", a.data_type()),
                )
            })
        };
        Ok(Columns {
            episode: self.episode.map(text).transpose()?,
            label: text(self.label)?,
            groups: self
                .groups
                .iter()
                .map(|g| text(g))
                .collect::<Result<_, _>>()?,
            order: self.order.map(num).transpose()?,
            channels: self
                .channels
                .iter()
                .map(|c| num(c))
                .collect::<Result<_, _>>()?,
        })
    }
}

/// Feeds every row of the file into `table`. `marker_rows`: a row whose order and channels are
/// all null declares an empty episode (native files only).
fn fill(
    path: &Path,
    reader: parquet::arrow::arrow_reader::ParquetRecordBatchReader,
    wanted: &Wanted,
    fixed_id: &str,
    marker_rows: bool,
    table: &mut Table,
) -> Result<(), DataError> {
    let mut row = 0u64;
    let mut vals = vec![0.0; wanted.channels.len()];
    for batch in reader {
        let batch = batch.map_err(|e| pq_err(path, e))?;
        let c = wanted.read(path, &batch)?;
        for i in 0..batch.num_rows() {
            row += 1;
            let at = |col: &str, msg: String| {
                DataError::at(path, Some(row), Some(col), format!("row {row}: {msg}"))
            };
            let episode = match &c.episode {
                Some(e) => e[i]
                    .as_deref()
                    .ok_or_else(|| at(wanted.episode.unwrap(), "null episode id".into()))?,
                None => fixed_id,
            };
            let label = c.label[i]
                .as_deref()
                .ok_or_else(|| at(wanted.label, "null label".into()))?;
            let groups: Vec<Option<&[u8]>> = c
                .groups
                .iter()
                .map(|g| g[i].as_deref().map(str::as_bytes))
                .collect();
            let order = c.order.as_ref().map(|o| o[i]);
            let marker =
                marker_rows && order == Some(None) && c.channels.iter().all(|ch| ch[i].is_none());
            if marker {
                table.push(
                    row,
                    episode.as_bytes(),
                    label.as_bytes(),
                    &groups,
                    None,
                    None,
                )?;
                continue;
            }
            let order = match (order, wanted.order) {
                (Some(Some(v)), _) if v.is_finite() => Some(v),
                (Some(v), Some(name)) => {
                    return Err(at(name, format!("order value {v:?} is null or not finite")))
                }
                _ => None,
            };
            for ((v, ch), name) in vals.iter_mut().zip(&c.channels).zip(&wanted.channels) {
                *v = match ch[i] {
                    Some(x) if x.is_finite() => x,
                    Some(x) => {
                        return Err(at(
                            name,
                            format!(
                                "value {x} is not finite: NaN and infinite values are not accepted"
                            ),
                        ))
                    }
                    None => {
                        return Err(at(
                            name,
                            "null value: every channel needs a number at every step".into(),
                        ))
                    }
                };
            }
            table.push(
                row,
                episode.as_bytes(),
                label.as_bytes(),
                &groups,
                order,
                Some(&vals),
            )?;
        }
    }
    // A native file of no episodes is a valid (empty) dataset; a foreign one is a mistake.
    if row == 0 && !marker_rows {
        return Err(DataError::at(path, None, None, "the file has no rows"));
    }
    Ok(())
}

/// Reads a Parquet file: a native one exactly, another one with `cols` naming its columns.
pub fn read_parquet(path: &Path, cols: &CsvColumns) -> Result<Dataset, DataError> {
    // The parquet crate panics on some corrupt files (found by tests/properties.rs).
    guard_panics(path, "Parquet", || read_parquet_unguarded(path, cols))
}

fn read_parquet_unguarded(path: &Path, cols: &CsvColumns) -> Result<Dataset, DataError> {
    let file = File::open(path).map_err(|e| DataError::io(path, e))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| pq_err(path, e))?;
    let native = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .and_then(|kv| kv.iter().find(|k| k.key == METADATA_KEY))
        .and_then(|k| k.value.clone());
    let schema = builder.schema().clone();
    let reader = builder
        .with_batch_size(1 << 16)
        .build()
        .map_err(|e| pq_err(path, e))?;

    match native {
        Some(json) => {
            let meta = parse_native_meta(path, &json)?;
            let wanted = Wanted {
                episode: Some("episode"),
                label: "label",
                groups: &meta.meta,
                order: Some("step"),
                channels: meta.channels.iter().map(|c| c.name.as_str()).collect(),
            };
            wanted.check(path, &schema)?;
            let mut table = Table::new(
                path.to_path_buf(),
                "row",
                meta.channels.len(),
                "label",
                meta.meta.clone(),
                true,
            );
            fill(path, reader, &wanted, "", true, &mut table)?;
            Dataset::with_classes(meta.channels, meta.classes, table.into_episodes())
        }
        None => {
            let label = require_label(path, cols)?;
            let channels = requested_channels(path, cols)?;
            let wanted = Wanted {
                episode: cols.episode.as_deref(),
                label,
                groups: &cols.groups,
                order: cols.order.as_deref(),
                channels: channels.iter().map(|c| c.name.as_str()).collect(),
            };
            wanted.check(path, &schema)?;
            let mut table = Table::new(
                path.to_path_buf(),
                "row",
                channels.len(),
                label,
                cols.groups.clone(),
                cols.order.is_some(),
            );
            let stem = file_stem(&path.to_string_lossy());
            fill(path, reader, &wanted, &stem, false, &mut table)?;
            table.into_dataset(channels)
        }
    }
}

fn parse_native_meta(path: &Path, json: &str) -> Result<NativeMeta, DataError> {
    let bad = |m: String| {
        DataError::at(
            path,
            None,
            None,
            format!("the `{METADATA_KEY}` metadata: {m}"),
        )
    };
    let v: serde_json::Value =
        serde_json::from_str(json).map_err(|e| bad(format!("not JSON: {e}")))?;
    // Check the version first: a newer layout may not even deserialise into this one.
    match v.get("format_version").and_then(serde_json::Value::as_u64) {
        Some(n) if n > FORMAT_VERSION => {
            return Err(bad(format!(
                "format_version {n} was written by a newer proprio; this build reads format_version {FORMAT_VERSION} or older: upgrade proprio"
            )))
        }
        Some(_) => {}
        None => return Err(bad("no numeric format_version".into())),
    }
    serde_json::from_value(v).map_err(|e| bad(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Episode, Role};

    fn ds() -> Dataset {
        let ch = vec![
            Channel::new("pos", Role::Angle),
            Channel::new("load", Role::Torque),
            Channel::new("pose_x", Role::Truth),
        ];
        let eps = vec![
            Episode::new(
                "b/1",
                "sqr",
                3,
                vec![0.1, -2.0, 1e-9, 0.2, 3.5, f64::MIN_POSITIVE],
            )
            .with_meta("plan", "1")
            .with_meta("session", ""),
            Episode::new("a/2", "cyl", 3, vec![]).with_meta("plan", "2"),
            Episode::new("c", "sqr", 3, vec![1.0, 2.0, 3.0]),
        ];
        // A class with no episodes, out of sorted order: both must survive.
        Dataset::with_classes(ch, vec!["sqr".into(), "none".into(), "cyl".into()], eps).unwrap()
    }

    #[test]
    fn native_round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.parquet");
        let d = ds();
        write_parquet(&d, &p).unwrap();
        assert_eq!(read_parquet(&p, &CsvColumns::default()).unwrap(), d);
        // Only the output is left in the directory: the temporary file was renamed.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        let empty = Dataset::with_classes(d.channels.clone(), d.classes.clone(), vec![]).unwrap();
        write_parquet(&empty, &p).unwrap();
        assert_eq!(read_parquet(&p, &CsvColumns::default()).unwrap(), empty);
    }

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.parquet");
        let mut d = ds();
        d.channels[0].name = "plan".into(); // collides with a metadata column
        assert!(write_parquet(&d, &p).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        assert!(write_parquet(&ds(), &dir.path().join("no/such/dir/d.parquet")).is_err());
    }

    #[test]
    fn newer_format_version_is_refused() {
        let e = parse_native_meta(
            Path::new("f.parquet"),
            r#"{"format_version":2,"classes":[],"channels":[],"meta":[],"new":1}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("f.parquet") && e.contains("format_version 2") && e.contains("newer"),
            "{e}"
        );
    }

    /// A table written by another tool (no `proprio` metadata), with integer and float columns.
    fn write_foreign(p: &Path, obj: Vec<Option<&str>>, x: Vec<Option<f64>>) {
        let n = obj.len();
        let schema = Arc::new(Schema::new(vec![
            Field::new("run", DataType::Int32, false),
            Field::new("obj", DataType::Utf8, true),
            Field::new("t", DataType::Int64, false),
            Field::new("x", DataType::Float64, true),
            Field::new("y", DataType::Float32, false),
        ]));
        let cols: Vec<ArrayRef> = vec![
            Arc::new(arrow_array::Int32Array::from(
                (0..n as i32).map(|i| i % 2).collect::<Vec<_>>(),
            )),
            Arc::new(arrow_array::StringArray::from(obj)),
            Arc::new(arrow_array::Int64Array::from(
                (0..n as i64).rev().collect::<Vec<_>>(),
            )),
            Arc::new(arrow_array::Float64Array::from(x)),
            Arc::new(arrow_array::Float32Array::from(vec![0.5f32; n])),
        ];
        let batch = RecordBatch::try_new(schema.clone(), cols).unwrap();
        let mut w = ArrowWriter::try_new(File::create(p).unwrap(), schema, None).unwrap();
        w.write(&batch).unwrap();
        w.close().unwrap();
    }

    fn foreign_cols() -> CsvColumns {
        CsvColumns {
            episode: Some("run".into()),
            label: Some("obj".into()),
            angles: vec!["x".into()],
            signals: vec!["y".into()],
            order: Some("t".into()),
            ..Default::default()
        }
    }

    #[test]
    fn foreign_parquet_is_read_with_columns() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.parquet");
        write_foreign(
            &p,
            vec![Some("a"), Some("b"), Some("a"), Some("b")],
            vec![Some(1.0), Some(2.0), Some(3.0), Some(4.0)],
        );
        let d = read_parquet(&p, &foreign_cols()).unwrap();
        assert_eq!(d.len(), 2);
        assert_eq!(d.episodes[0].id, "0");
        // Sorted by `t`, which runs backwards.
        assert_eq!(d.episodes[0].values, vec![3.0, 0.5, 1.0, 0.5]);
        assert_eq!(d.channels[1], Channel::new("y", Role::Signal));

        let mut c = foreign_cols();
        c.angles = vec!["nope".into()];
        let e = read_parquet(&p, &c).unwrap_err().to_string();
        assert!(
            e.contains("f.parquet")
                && e.contains("column `nope`")
                && e.contains("run, obj, t, x, y"),
            "{e}"
        );
    }

    #[test]
    fn foreign_parquet_errors_name_row_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.parquet");
        write_foreign(
            &p,
            vec![Some("a"), Some("b"), Some("a")],
            vec![Some(1.0), Some(f64::NAN), Some(3.0)],
        );
        let e = read_parquet(&p, &foreign_cols()).unwrap_err().to_string();
        assert!(
            e.contains("f.parquet:2") && e.contains("column `x`") && e.contains("not finite"),
            "{e}"
        );
        write_foreign(
            &p,
            vec![Some("a"), Some("b"), Some("c")],
            vec![Some(1.0), Some(2.0), Some(3.0)],
        );
        let e = read_parquet(&p, &foreign_cols()).unwrap_err().to_string();
        assert!(
            e.contains("f.parquet:3") && e.contains("column `obj`") && e.contains("constant"),
            "{e}"
        );
    }
}
