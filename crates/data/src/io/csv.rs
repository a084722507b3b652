//! CSV reader (plain or gzip): one row per time step, as robot logs are usually exported.
//!
//! Which columns hold the episode id, the label, the channels, group keys (e.g. `plan`, for
//! grouped cross-validation) and the step order is given by [`CsvColumns`], because every lab
//! names them differently. Rows are read as raw bytes ([`csv::ByteRecord`]) and only the named
//! columns are parsed, which keeps a 550k-row file near one second. Every error names the file,
//! the 1-based line (the header is line 1) and the column, so that the file can be fixed.

use std::io::{self, BufReader, Cursor, Read};
use std::path::{Path, PathBuf};

use flate2::bufread::MultiGzDecoder;

use super::assemble::Table;
use super::CsvColumns;
use crate::{Channel, DataError, Dataset, Role};

/// The gzip magic bytes.
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// A reader that was sniffed for gzip: compressed input is decoded transparently, so that
/// `.csv.gz` files, misnamed files and piped gzip all work.
pub(crate) enum MaybeGz<R: Read> {
    Plain(Peeked<R>),
    Gz(Box<MultiGzDecoder<BufReader<Peeked<R>>>>),
}

/// A reader with the bytes peeked from it put back in front.
pub(crate) type Peeked<R> = io::Chain<Cursor<Vec<u8>>, R>;

impl<R: Read> Read for MaybeGz<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self {
            MaybeGz::Plain(r) => r.read(buf),
            MaybeGz::Gz(r) => r.read(buf),
        }
    }
}

/// Peeks at the first two bytes (looping, as a pipe may deliver one at a time) and wraps the
/// reader in a gzip decoder when they are the gzip magic.
pub(crate) fn sniff_gzip<R: Read>(mut r: R) -> io::Result<MaybeGz<R>> {
    let mut head = [0u8; 2];
    let mut n = 0;
    while n < 2 {
        match r.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    let chained = Cursor::new(head[..n].to_vec()).chain(r);
    Ok(if n == 2 && head == GZIP_MAGIC {
        MaybeGz::Gz(Box::new(MultiGzDecoder::new(BufReader::with_capacity(
            1 << 18,
            chained,
        ))))
    } else {
        MaybeGz::Plain(chained)
    })
}

/// The sniffed input, its line endings turned into LF ([`CrlfToLf`]).
pub(crate) type Lined<R> = CrlfToLf<MaybeGz<R>>;

/// Turns every CRLF into LF as it reads. The csv crate counts a CRLF record's line before its
/// `\n`, so the rows after a CRLF line would be reported one line early; with LF only, its
/// lines are an editor's whatever mix of endings a file has. (A lone CR stays as it is.)
pub(crate) struct CrlfToLf<R> {
    inner: R,
    buf: Box<[u8]>,
    start: usize,
    end: usize,
    /// A CR was read last and is held back until the next byte says whether it ends a line.
    cr: bool,
}

impl<R: Read> CrlfToLf<R> {
    pub(crate) fn new(inner: R) -> Self {
        CrlfToLf {
            inner,
            buf: vec![0; 1 << 16].into_boxed_slice(),
            start: 0,
            end: 0,
            cr: false,
        }
    }
}

impl<R: Read> Read for CrlfToLf<R> {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        if out.is_empty() {
            return Ok(0);
        }
        let mut n = 0;
        loop {
            if self.start == self.end {
                let k = self.inner.read(&mut self.buf)?;
                if k == 0 {
                    if self.cr {
                        self.cr = false;
                        out[n] = b'\r';
                        n += 1;
                    }
                    return Ok(n);
                }
                self.start = 0;
                self.end = k;
            }
            while self.start < self.end && n < out.len() {
                let b = self.buf[self.start];
                if self.cr {
                    self.cr = false;
                    if b != b'\n' {
                        // a lone CR: give it back, then look at `b` again
                        out[n] = b'\r';
                        n += 1;
                        continue;
                    }
                } else if b == b'\r' {
                    self.cr = true;
                    self.start += 1;
                    continue;
                }
                out[n] = b;
                n += 1;
                self.start += 1;
            }
            // Only a held-back CR so far: read on rather than report an end of file.
            if n > 0 {
                return Ok(n);
            }
        }
    }
}

/// The line an editor shows (1-based, the header line 1) of a record's position.
fn line_of(pos: Option<&csv::Position>) -> u64 {
    pos.map_or(0, |p| p.line())
}

/// The id of the single episode of a file without an episode column: its name without
/// `.gz` and `.csv` (or another last extension).
pub(crate) fn file_stem(source: &str) -> String {
    let name = Path::new(source)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| source.to_string());
    let name = name.strip_suffix(".gz").unwrap_or(&name);
    match name.rfind('.') {
        Some(i) if i > 0 => name[..i].to_string(),
        _ => name.to_string(),
    }
}

/// Why a field is not an acceptable number, as a message naming the value.
pub(crate) fn parse_value(b: &[u8]) -> Result<f64, String> {
    let t = b.trim_ascii();
    if t.is_empty() {
        return Err("empty value: every channel needs a number at every step".into());
    }
    let s = std::str::from_utf8(t)
        .map_err(|_| format!("value `{}` is not a number", String::from_utf8_lossy(t)))?;
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!(
            "value `{s}` is not finite: NaN and infinite values are not accepted (clean or drop those steps first)"
        )),
        Err(_) => Err(format!("value `{s}` is not a number")),
    }
}

fn csv_error(path: &Path, e: csv::Error) -> DataError {
    let line = e.position().map(|p| line_of(Some(p)));
    match e.into_kind() {
        csv::ErrorKind::Io(io) => DataError::io(path, io),
        other => DataError::at(path, line, None, format!("malformed CSV: {other:?}")),
    }
}

/// The header of a CSV: column names (trimmed) and lookup by name.
struct Header {
    path: PathBuf,
    names: Vec<String>,
}

impl Header {
    fn read<R: Read>(rdr: &mut csv::Reader<R>, path: &Path) -> Result<Self, DataError> {
        let rec = rdr.byte_headers().map_err(|e| csv_error(path, e))?;
        let mut names: Vec<String> = rec
            .iter()
            .map(|f| String::from_utf8_lossy(f).trim().to_string())
            .collect();
        // Spreadsheet exports often start with a UTF-8 byte order mark, which csv keeps.
        if let Some(first) = names.first_mut() {
            *first = first.trim_start_matches('\u{feff}').trim().to_string();
        }
        if names.is_empty() || (names.len() == 1 && names[0].is_empty()) {
            return Err(DataError::at(
                path,
                Some(1),
                None,
                "empty file: expected a header line naming the columns",
            ));
        }
        Ok(Header {
            path: path.to_path_buf(),
            names,
        })
    }

    /// Index of a column, with an error listing the header's columns when it is missing.
    fn find(&self, name: &str) -> Result<usize, DataError> {
        let name = name.trim();
        let mut hits = self.names.iter().enumerate().filter(|(_, n)| *n == name);
        match (hits.next(), hits.next()) {
            (Some((i, _)), None) => Ok(i),
            (Some(_), Some(_)) => Err(DataError::at(
                &self.path,
                Some(1),
                Some(name),
                "the header has this column more than once, so which one to read is ambiguous",
            )),
            (None, _) => Err(DataError::at(
                &self.path,
                Some(1),
                Some(name),
                format!(
                    "no such column in the header; the columns are: {}",
                    self.names.join(", ")
                ),
            )),
        }
    }

    /// The error for a row whose field count differs from the header's.
    fn ragged(&self, line: u64, got: usize) -> DataError {
        let column = self.names.get(got).map(String::as_str);
        let message = if got < self.names.len() {
            format!(
                "ragged row: {got} fields, but the header has {} (this column and those after it are missing)",
                self.names.len()
            )
        } else {
            format!(
                "ragged row: {got} fields, but the header has {} columns",
                self.names.len()
            )
        };
        DataError::at(&self.path, Some(line), column, message)
    }
}

fn csv_reader<R: Read>(r: R) -> csv::Reader<R> {
    // Flexible: ragged rows are reported by us, with the line and the missing column.
    csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .buffer_capacity(1 << 20)
        .from_reader(r)
}

/// The sniffed, line-checked csv reader of `reader`.
fn open_csv<R: Read>(reader: R, path: &Path) -> Result<csv::Reader<Lined<R>>, DataError> {
    let input = sniff_gzip(reader).map_err(|e| DataError::io(path, e))?;
    Ok(csv_reader(CrlfToLf::new(input)))
}

/// Channels named by the column flags, in role order angles, torques, actions, signals, truth.
pub(crate) fn requested_channels(
    path: &Path,
    cols: &CsvColumns,
) -> Result<Vec<Channel>, DataError> {
    let channels: Vec<Channel> = [
        (&cols.angles, Role::Angle),
        (&cols.torques, Role::Torque),
        (&cols.actions, Role::Action),
        (&cols.signals, Role::Signal),
        (&cols.truth, Role::Truth),
    ]
    .into_iter()
    .flat_map(|(names, role)| names.iter().map(move |n| Channel::new(n.trim(), role)))
    .collect();
    if channels.is_empty() {
        return Err(DataError::at(
            path,
            None,
            None,
            "no channel columns given: name them with --angle-cols, --torque-cols, --action-cols or --signal-cols",
        ));
    }
    Ok(channels)
}

pub(crate) fn require_label<'a>(path: &Path, cols: &'a CsvColumns) -> Result<&'a str, DataError> {
    cols.label.as_deref().ok_or_else(|| {
        DataError::at(
            path,
            None,
            None,
            "no label column given (--label-col): a dataset needs the column that holds each episode's object class",
        )
    })
}

/// Reads a CSV file, plain or gzip (detected by its first bytes, so the `.gz` extension is not
/// needed but is honoured).
pub fn read_csv(path: &Path, cols: &CsvColumns) -> Result<Dataset, DataError> {
    let file = std::fs::File::open(path).map_err(|e| DataError::io(path, e))?;
    read_csv_from(file, &path.to_string_lossy(), cols)
}

/// Reads a CSV from any reader (e.g. stdin); `source` names it in errors and, without an
/// episode column, gives the episode id (its file stem).
pub fn read_csv_from<R: Read>(
    reader: R,
    source: &str,
    cols: &CsvColumns,
) -> Result<Dataset, DataError> {
    let path = PathBuf::from(source);
    let label_col = require_label(&path, cols)?;
    let channels = requested_channels(&path, cols)?;
    let mut rdr = open_csv(reader, &path)?;
    let header = Header::read(&mut rdr, &path)?;

    let ep_i = cols
        .episode
        .as_deref()
        .map(|c| header.find(c))
        .transpose()?;
    let label_i = header.find(label_col)?;
    let group_i = cols
        .groups
        .iter()
        .map(|g| header.find(g))
        .collect::<Result<Vec<_>, _>>()?;
    let order_i = cols.order.as_deref().map(|c| header.find(c)).transpose()?;
    let chan_i = channels
        .iter()
        .map(|c| header.find(&c.name))
        .collect::<Result<Vec<_>, _>>()?;
    let fixed_id = file_stem(source);

    let mut table = Table::new(
        path.clone(),
        "line",
        channels.len(),
        label_col.trim(),
        cols.groups.iter().map(|g| g.trim().to_string()).collect(),
        order_i.is_some(),
    );
    let mut rec = csv::ByteRecord::new();
    let mut vals = vec![0.0; channels.len()];
    let mut rows = 0u64;
    let bad = |line: u64, col: usize, msg: String| {
        DataError::at(&path, Some(line), Some(&header.names[col]), msg)
    };
    while rdr
        .read_byte_record(&mut rec)
        .map_err(|e| csv_error(&path, e))?
    {
        let line = line_of(rec.position());
        if rec.len() != header.names.len() {
            return Err(header.ragged(line, rec.len()));
        }
        rows += 1;
        for (v, &c) in vals.iter_mut().zip(&chan_i) {
            *v = parse_value(&rec[c]).map_err(|m| bad(line, c, m))?;
        }
        let order = match order_i {
            Some(c) => Some(parse_value(&rec[c]).map_err(|m| bad(line, c, m))?),
            None => None,
        };
        // Empty group values mean "not recorded": they stay out of the episode's metadata.
        let groups: Vec<Option<&[u8]>> = group_i
            .iter()
            .map(|&g| Some(rec[g].trim_ascii()).filter(|v| !v.is_empty()))
            .collect();
        let episode: &[u8] = match ep_i {
            Some(c) => rec[c].trim_ascii(),
            None => fixed_id.as_bytes(),
        };
        table.push(
            line,
            episode,
            rec[label_i].trim_ascii(),
            &groups,
            order,
            Some(&vals),
        )?;
    }
    if rows == 0 {
        return Err(DataError::at(
            &path,
            Some(1),
            None,
            "the file has a header but no data rows",
        ));
    }
    table.into_dataset(channels)
}

/// Row-by-row reader for streaming recognition (`proprio recognize --data -`): reads the
/// header, resolves the named channel columns, yields each row's values in that order.
///
/// Input may be gzip. Rows are yielded as they are read, so a live pipe is recognised step by
/// step instead of after end of input.
pub struct CsvStateStream<R: Read> {
    rdr: csv::Reader<Lined<R>>,
    header: Header,
    chan_i: Vec<usize>,
    ep_i: Option<usize>,
    rec: csv::ByteRecord,
    line: u64,
}

impl<R: Read> CsvStateStream<R> {
    pub fn new(
        reader: R,
        source: &str,
        channel_names: &[String],
        episode_col: Option<&str>,
    ) -> Result<Self, DataError> {
        let path = PathBuf::from(source);
        if channel_names.is_empty() {
            return Err(DataError::at(
                &path,
                None,
                None,
                "no channel columns to read",
            ));
        }
        let mut rdr = open_csv(reader, &path)?;
        let header = Header::read(&mut rdr, &path)?;
        let chan_i = channel_names
            .iter()
            .map(|c| header.find(c))
            .collect::<Result<Vec<_>, _>>()?;
        let ep_i = episode_col.map(|c| header.find(c)).transpose()?;
        Ok(CsvStateStream {
            rdr,
            header,
            chan_i,
            ep_i,
            rec: csv::ByteRecord::new(),
            line: 1,
        })
    }

    /// The column names of the header.
    pub fn header(&self) -> &[String] {
        &self.header.names
    }

    /// The line of the last row read (1 before the first row).
    pub fn line(&self) -> u64 {
        self.line
    }

    fn row(&self) -> Result<(Option<String>, Vec<f64>), DataError> {
        let line = self.line;
        if self.rec.len() != self.header.names.len() {
            return Err(self.header.ragged(line, self.rec.len()));
        }
        let vals = self
            .chan_i
            .iter()
            .map(|&c| {
                parse_value(&self.rec[c]).map_err(|m| {
                    DataError::at(
                        &self.header.path,
                        Some(line),
                        Some(&self.header.names[c]),
                        m,
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let ep = self
            .ep_i
            .map(|c| String::from_utf8_lossy(self.rec[c].trim_ascii()).into_owned());
        Ok((ep, vals))
    }
}

impl<R: Read> Iterator for CsvStateStream<R> {
    type Item = Result<(Option<String>, Vec<f64>), DataError>;

    fn next(&mut self) -> Option<Self::Item> {
        match self.rdr.read_byte_record(&mut self.rec) {
            Ok(false) => None,
            Ok(true) => {
                self.line = line_of(self.rec.position());
                Some(self.row())
            }
            Err(e) => Some(Err(csv_error(&self.header.path, e))),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::io::Write;

    use super::*;

    fn cols() -> CsvColumns {
        CsvColumns {
            episode: Some("ep".into()),
            label: Some("obj".into()),
            angles: vec!["a".into()],
            torques: vec!["t".into()],
            groups: vec!["plan".into()],
            ..Default::default()
        }
    }

    fn read(text: &str, c: &CsvColumns) -> Result<Dataset, DataError> {
        read_csv_from(text.as_bytes(), "dir/x.csv", c)
    }

    fn err(text: &str) -> String {
        read(text, &cols()).unwrap_err().to_string()
    }

    const GOOD: &str = "ep,obj,plan,t,a,end_reason\n\
        e1,sqr,1,10,0.1,\n\
        e2,cyl,2,20,0.2,\n\
        e1,sqr,1,11,0.3,drop\n\
        e2,cyl,2,21,0.4,drop\n";

    #[test]
    fn reads_channels_roles_groups_and_noncontiguous_episodes() {
        let ds = read(GOOD, &cols()).unwrap();
        assert_eq!(
            ds.channels,
            vec![
                Channel::new("a", Role::Angle),
                Channel::new("t", Role::Torque)
            ]
        );
        assert_eq!(ds.classes, vec!["cyl", "sqr"]);
        // Episodes in order of first appearance, each with its own rows in file order.
        assert_eq!(ds.episodes[0].id, "e1");
        assert_eq!(ds.episodes[0].values, vec![0.1, 10.0, 0.3, 11.0]);
        assert_eq!(ds.episodes[1].id, "e2");
        assert_eq!(ds.episodes[1].values, vec![0.2, 20.0, 0.4, 21.0]);
        assert_eq!(ds.episodes[1].get("plan"), Some("2"));
        assert_eq!(ds.episodes[0].label, "sqr");
    }

    #[test]
    fn byte_order_mark_and_crlf_are_tolerated() {
        let text = format!("\u{feff}{}", GOOD.replace('\n', "\r\n"));
        assert_eq!(read(&text, &cols()).unwrap(), read(GOOD, &cols()).unwrap());
    }

    #[test]
    fn order_column_sorts_steps_within_episodes() {
        let text =
            "ep,obj,plan,t,a,k\ne1,s,1,3,0.3,3\ne1,s,1,1,0.1,1\ne2,s,1,9,0.9,0\ne1,s,1,2,0.2,2\n";
        let mut c = cols();
        c.order = Some("k".into());
        let ds = read(text, &c).unwrap();
        assert_eq!(ds.episodes[0].values, vec![0.1, 1.0, 0.2, 2.0, 0.3, 3.0]);
        assert_eq!(ds.episodes[1].values, vec![0.9, 9.0]);
        // Without it, file order.
        let ds = read(text, &cols()).unwrap();
        assert_eq!(ds.episodes[0].values, vec![0.3, 3.0, 0.1, 1.0, 0.2, 2.0]);
    }

    #[test]
    fn without_episode_column_the_file_is_one_episode_named_by_its_stem() {
        let mut c = cols();
        c.episode = None;
        c.groups.clear();
        let ds =
            read_csv_from("obj,a,t\ns,1,2\ns,3,4\n".as_bytes(), "dir/run7.csv.gz", &c).unwrap();
        assert_eq!(ds.len(), 1);
        assert_eq!(ds.episodes[0].id, "run7");
        assert_eq!(ds.episodes[0].len(), 2);
    }

    #[test]
    fn missing_column_lists_the_header() {
        let e = err("ep,obj,plan,a\ne1,s,1,0.1\n");
        assert!(e.contains("dir/x.csv:1"), "{e}");
        assert!(e.contains("column `t`"), "{e}");
        assert!(e.contains("ep, obj, plan, a"), "{e}");
    }

    #[test]
    fn non_numeric_value_is_quoted_with_line_and_column() {
        let e = err("ep,obj,plan,t,a\ne1,s,1,1,0.1\ne1,s,1,abc,0.1\n");
        assert!(e.contains("dir/x.csv:3"), "{e}");
        assert!(e.contains("column `t`"), "{e}");
        assert!(e.contains("`abc`"), "{e}");
    }

    #[test]
    fn nan_and_inf_are_rejected() {
        for bad in ["NaN", "inf", "-Infinity"] {
            let e = err(&format!("ep,obj,plan,t,a\ne1,s,1,1,{bad}\n"));
            assert!(e.contains("dir/x.csv:2"), "{e}");
            assert!(e.contains("column `a`"), "{e}");
            assert!(e.contains("not finite"), "{e}");
        }
        let e = err("ep,obj,plan,t,a\ne1,s,1,,0.1\n");
        assert!(
            e.contains("dir/x.csv:2") && e.contains("column `t`") && e.contains("empty value"),
            "{e}"
        );
    }

    #[test]
    fn empty_file_and_header_only() {
        let e = err("");
        assert!(e.contains("dir/x.csv:1") && e.contains("empty file"), "{e}");
        let e = err("ep,obj,plan,t,a\n");
        assert!(
            e.contains("dir/x.csv:1") && e.contains("no data rows"),
            "{e}"
        );
    }

    #[test]
    fn ragged_rows_name_line_and_missing_column() {
        let e = err("ep,obj,plan,t,a\ne1,s,1,1,0.1\ne1,s,1,1\n");
        assert!(e.contains("dir/x.csv:3"), "{e}");
        assert!(e.contains("column `a`"), "{e}");
        assert!(e.contains("ragged"), "{e}");
        let e = err("ep,obj,plan,t,a\ne1,s,1,1,0.1,9\n");
        assert!(e.contains("dir/x.csv:2") && e.contains("ragged"), "{e}");
    }

    #[test]
    fn label_and_groups_must_be_constant_within_an_episode() {
        let e = err("ep,obj,plan,t,a\ne1,s,1,1,0.1\ne2,c,1,1,0.1\ne1,c,1,1,0.1\n");
        assert!(e.contains("dir/x.csv:4"), "{e}");
        assert!(e.contains("column `obj`"), "{e}");
        assert!(e.contains("line 2"), "{e}");
        let e = err("ep,obj,plan,t,a\ne1,s,1,1,0.1\ne1,s,2,1,0.1\n");
        assert!(
            e.contains("dir/x.csv:3") && e.contains("column `plan`"),
            "{e}"
        );
    }

    #[test]
    fn needs_a_label_and_a_channel() {
        let mut c = cols();
        c.label = None;
        assert!(read(GOOD, &c).unwrap_err().to_string().contains("label"));
        let c = CsvColumns {
            label: Some("obj".into()),
            ..Default::default()
        };
        let e = read(GOOD, &c).unwrap_err().to_string();
        for flag in [
            "--angle-cols",
            "--torque-cols",
            "--action-cols",
            "--signal-cols",
        ] {
            assert!(e.contains(flag), "{e}");
        }
    }

    #[test]
    fn gzip_and_plain_give_the_same_dataset() {
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("d.csv");
        std::fs::write(&plain, GOOD).unwrap();
        let gz = dir.path().join("d.csv.gz");
        let mut enc = flate2::write::GzEncoder::new(
            std::fs::File::create(&gz).unwrap(),
            flate2::Compression::default(),
        );
        enc.write_all(GOOD.as_bytes()).unwrap();
        enc.finish().unwrap();
        // Gzip is recognised by its magic bytes even under a misleading name.
        let misnamed = dir.path().join("d2.csv");
        std::fs::copy(&gz, &misnamed).unwrap();
        let a = read_csv(&plain, &cols()).unwrap();
        assert_eq!(a, read_csv(&gz, &cols()).unwrap());
        assert_eq!(a, read_csv(&misnamed, &cols()).unwrap());
    }

    #[test]
    fn state_stream_yields_rows_in_the_requested_order() {
        let names = vec!["t".to_string(), "a".to_string()];
        let mut s = CsvStateStream::new(GOOD.as_bytes(), "-", &names, Some("ep")).unwrap();
        assert_eq!(
            s.next().unwrap().unwrap(),
            (Some("e1".to_string()), vec![10.0, 0.1])
        );
        assert_eq!(
            s.next().unwrap().unwrap(),
            (Some("e2".to_string()), vec![20.0, 0.2])
        );
        assert_eq!(s.line(), 3);
        assert_eq!(s.count(), 2);

        let mut s = CsvStateStream::new("a,t\n1,x\n".as_bytes(), "-", &names, None).unwrap();
        let e = s.next().unwrap().unwrap_err().to_string();
        assert!(
            e.contains("-:2") && e.contains("column `t`") && e.contains("`x`"),
            "{e}"
        );
        assert!(s.next().is_none());

        let e = CsvStateStream::new("a\n1\n".as_bytes(), "-", &names, None)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("column `t`"), "{e}");
    }

    /// Lines as an editor shows them (1-based, the header line 1): LF and CRLF endings, plain
    /// and gzipped, a bad value early and late in the file, and the streaming reader.
    #[test]
    fn error_lines_are_the_editors_for_lf_crlf_and_gzip() {
        let dir = tempfile::tempdir().unwrap();
        for bad_line in [2usize, 3, 100] {
            let mut rows = vec!["ep,obj,plan,t,a".to_string()];
            for k in 2..bad_line {
                rows.push(format!("e{},s,1,{k},0.1", k / 20));
            }
            rows.push("e9,s,1,abc,0.1".into());
            rows.push("e9,s,1,1,0.1".into());
            for (ending, name) in [("\n", "lf"), ("\r\n", "crlf")] {
                let text = rows.join(ending) + ending;
                let want = format!(":{bad_line}, column `t`");
                let e = err(&text);
                assert!(e.contains(&want), "{name} line {bad_line}: {e}");
                let gz = dir.path().join(format!("{name}{bad_line}.csv.gz"));
                let mut enc = flate2::write::GzEncoder::new(
                    std::fs::File::create(&gz).unwrap(),
                    flate2::Compression::default(),
                );
                enc.write_all(text.as_bytes()).unwrap();
                enc.finish().unwrap();
                let e = read_csv(&gz, &cols()).unwrap_err().to_string();
                assert!(e.contains(&want), "gzip {name} line {bad_line}: {e}");
                let names = vec!["t".to_string()];
                let s = CsvStateStream::new(text.as_bytes(), "-", &names, None).unwrap();
                let e = s.filter_map(Result::err).next().unwrap().to_string();
                assert!(e.contains(&format!("-:{bad_line}")), "stream {name}: {e}");
            }
        }
        // Without a header the first row is read as one, and named as line 1.
        for ending in ["\n", "\r\n"] {
            let e = err(&format!("e1,s,1,1,0.1{ending}e1,s,1,2,0.2{ending}"));
            assert!(
                e.contains("dir/x.csv:1, column `ep`") && e.contains("no such column"),
                "{e}"
            );
        }
        // Ragged rows and the header itself, in CRLF.
        let e = err("ep,obj,plan,t,a\r\ne1,s,1,1,0.1\r\ne1,s,1,1\r\n");
        assert!(e.contains("dir/x.csv:3") && e.contains("ragged"), "{e}");
        let e = err("ep,obj,plan,a\r\ne1,s,1,0.1\r\n");
        assert!(e.contains("dir/x.csv:1") && e.contains("column `t`"), "{e}");
    }

    /// A file whose line endings change within it (edited in two editors): still the editor's
    /// line, whichever ending the header and each row have.
    #[test]
    fn error_lines_are_the_editors_when_line_endings_are_mixed() {
        let rows = [
            "ep,obj,plan,t,a",
            "e1,s,1,1,0.1",
            "e1,s,1,2,0.1",
            "e1,s,1,3,0.1",
        ];
        for pattern in 0u32..16 {
            // bit k: row k ends in CRLF
            let mut text = String::new();
            for (k, r) in rows.iter().enumerate() {
                text.push_str(r);
                text.push_str(if pattern >> k & 1 == 1 { "\r\n" } else { "\n" });
            }
            text.push_str("e1,s,1,abc,0.1\n");
            let e = err(&text);
            assert!(e.contains(":5, column `t`"), "pattern {pattern:04b}: {e}");
        }
    }

    /// The CRLF filter keeps every other byte, a lone CR included, however the reads split it.
    #[test]
    fn crlf_becomes_lf_and_nothing_else_changes() {
        let input = b"a\r\nb\rc\r\r\nd\r";
        for chunk in 1..=input.len() {
            let mut r = CrlfToLf::new(std::io::Cursor::new(input.to_vec()));
            let mut out = Vec::new();
            let mut buf = vec![0u8; chunk];
            loop {
                let n = r.read(&mut buf).unwrap();
                if n == 0 {
                    break;
                }
                out.extend_from_slice(&buf[..n]);
            }
            assert_eq!(out, b"a\nb\rc\r\nd\r", "reads of {chunk}");
        }
    }
}
