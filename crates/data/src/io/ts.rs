//! Reader of the UEA/UCR `.ts` text format (sktime/aeon), so that recognition can be checked on
//! the public time-series classification benchmarks.
//!
//! The header holds `#` comments and `@key value` lines (keys are case-insensitive), then
//! `@data`; each following line is one series: dimensions separated by `:`, values by `,`, the
//! class label last. Equal and unequal length series are read; within one series all dimensions
//! must have the same length, since a state holds every channel. Missing values and timestamped
//! series are rejected rather than guessed at. Channels are `dim_0..dim_{d-1}` with role
//! [`Role::Signal`]; episode ids are the 0-based series index; classes keep `@classLabel` order.

use std::io::{BufRead, BufReader};
use std::path::Path;

use super::csv::sniff_gzip;

use crate::{Channel, DataError, Dataset, Episode, Role};

fn flag(path: &Path, line: u64, key: &str, v: &str) -> Result<bool, DataError> {
    match v.trim().to_ascii_lowercase().as_str() {
        "true" => Ok(true),
        "false" => Ok(false),
        other => Err(DataError::at(
            path,
            Some(line),
            None,
            format!("@{key} must be true or false, not `{other}`"),
        )),
    }
}

/// Reads a `.ts` file (plain or gzip, recognised by its magic bytes) into a dataset of
/// [`Role::Signal`] channels. Errors name the line as an editor shows it (1-based, counting
/// the header, comments and blank lines; LF or CRLF endings).
pub fn read_ts(path: &Path) -> Result<Dataset, DataError> {
    let file = std::fs::File::open(path).map_err(|e| DataError::io(path, e))?;
    let input = sniff_gzip(file).map_err(|e| DataError::io(path, e))?;
    let reader = BufReader::with_capacity(1 << 20, input);
    let at =
        |line: u64, column: Option<&str>, msg: String| DataError::at(path, Some(line), column, msg);

    let mut dimensions: Option<usize> = None;
    let mut classes: Option<Vec<String>> = None;
    let mut in_data = false;
    let mut data_line = 0;
    let mut episodes: Vec<Episode> = Vec::new();
    let mut n_dims: Option<usize> = None;
    let mut any_line = false;

    // Split on `\n` as bytes rather than `lines()`, so that text that is not UTF-8 is
    // reported at its line.
    for (i, line) in reader.split(b'\n').enumerate() {
        let lineno = i as u64 + 1;
        let line = line.map_err(|e| DataError::io(path, e))?;
        let line = std::str::from_utf8(&line).map_err(|e| {
            at(
                lineno,
                None,
                format!("not UTF-8 text (byte {} of the line)", e.valid_up_to() + 1),
            )
        })?;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            any_line |= !line.is_empty();
            continue;
        }
        any_line = true;
        if !in_data {
            let Some(rest) = line.strip_prefix('@') else {
                return Err(at(
                    lineno,
                    None,
                    "expected a `#` comment or an `@key value` header line before `@data`".into(),
                ));
            };
            let (key, value) = rest.split_once(char::is_whitespace).unwrap_or((rest, ""));
            let key_l = key.to_ascii_lowercase();
            match key_l.as_str() {
                "data" => {
                    in_data = true;
                    data_line = lineno;
                }
                "timestamps" if flag(path, lineno, key, value)? => {
                    return Err(at(
                        lineno,
                        None,
                        "timestamped series (@timeStamps true) are not supported: resample to equal steps and write values only".into(),
                    ));
                }
                "dimensions" => {
                    let d: usize = value.trim().parse().map_err(|_| {
                        at(
                            lineno,
                            None,
                            format!(
                                "@dimensions must be a positive integer, not `{}`",
                                value.trim()
                            ),
                        )
                    })?;
                    if d == 0 {
                        return Err(at(lineno, None, "@dimensions must be at least 1".into()));
                    }
                    dimensions = Some(d);
                }
                "classlabel" => {
                    let mut words = value.split_whitespace();
                    let on = flag(path, lineno, key, words.next().unwrap_or(""))?;
                    if !on {
                        return Err(at(
                            lineno,
                            None,
                            "unlabelled series (@classLabel false) cannot form a classification dataset".into(),
                        ));
                    }
                    let labels: Vec<String> = words.map(str::to_string).collect();
                    if labels.is_empty() {
                        return Err(at(
                            lineno,
                            None,
                            "@classLabel true lists no class labels".into(),
                        ));
                    }
                    classes = Some(labels);
                }
                "targetlabel" if flag(path, lineno, key, value)? => {
                    return Err(at(
                        lineno,
                        None,
                        "regression files (@targetLabel true) are not supported: proprio classifies".into(),
                    ));
                }
                // Informational keys: lengths and the missing flag are checked on the data itself.
                _ => {}
            }
            continue;
        }

        let Some(classes) = classes.as_ref() else {
            return Err(at(
                data_line,
                None,
                "no `@classLabel true <labels...>` line before `@data`".into(),
            ));
        };
        let Some((series, label)) = line.rsplit_once(':') else {
            return Err(at(
                lineno,
                None,
                "a series needs its dimensions and a class label separated by `:`".into(),
            ));
        };
        let label = label.trim();
        if !classes.iter().any(|c| c == label) {
            return Err(at(
                lineno,
                Some("class"),
                format!(
                    "label `{label}` is not declared in @classLabel ({})",
                    classes.join(" ")
                ),
            ));
        }
        let dims: Vec<&str> = series.split(':').collect();
        let expected = dimensions.or(n_dims);
        if let Some(d) = expected {
            if dims.len() != d {
                return Err(at(
                    lineno,
                    None,
                    format!("series has {} dimensions, expected {d}", dims.len()),
                ));
            }
        }
        n_dims = Some(dims.len());
        let d = dims.len();
        let mut cols: Vec<Vec<f64>> = Vec::with_capacity(d);
        for (k, dim) in dims.iter().enumerate() {
            let name = format!("dim_{k}");
            let mut vals = Vec::new();
            for (t, v) in dim.split(',').enumerate() {
                let v = v.trim();
                let missing = v == "?" || v.eq_ignore_ascii_case("nan");
                if missing {
                    return Err(at(
                        lineno,
                        Some(&name),
                        format!("missing value `{v}` at step {t}: missing values are not supported (impute or drop them first)"),
                    ));
                }
                let x: f64 = v.parse().map_err(|_| {
                    at(
                        lineno,
                        Some(&name),
                        format!("value `{v}` at step {t} is not a number"),
                    )
                })?;
                if !x.is_finite() {
                    return Err(at(
                        lineno,
                        Some(&name),
                        format!("value `{v}` at step {t} is not finite"),
                    ));
                }
                vals.push(x);
            }
            if let Some(first) = cols.first() {
                if vals.len() != first.len() {
                    return Err(at(
                        lineno,
                        Some(&name),
                        format!(
                            "this dimension has {} values but dim_0 has {}: all dimensions of a series must have the same length",
                            vals.len(),
                            first.len()
                        ),
                    ));
                }
            }
            cols.push(vals);
        }
        let len = cols[0].len();
        let mut values = Vec::with_capacity(len * d);
        for t in 0..len {
            values.extend(cols.iter().map(|c| c[t]));
        }
        episodes.push(Episode::new(episodes.len().to_string(), label, d, values));
    }

    if !any_line {
        return Err(DataError::at(path, None, None, "empty file"));
    }
    if !in_data {
        return Err(DataError::at(
            path,
            None,
            None,
            "no `@data` line: not a .ts file?",
        ));
    }
    let Some(d) = n_dims else {
        return Err(at(data_line, None, "no series after `@data`".into()));
    };
    let channels = (0..d)
        .map(|k| Channel::new(format!("dim_{k}"), Role::Signal))
        .collect();
    Dataset::with_classes(channels, classes.unwrap_or_default(), episodes)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "# a comment\n@problemName T\n@timeStamps false\n@missing false\n@univariate false\n@dimensions 2\n@equalLength false\n@classLabel true b a\n@data\n";

    fn read(body: &str) -> Result<Dataset, DataError> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.ts");
        std::fs::write(&p, format!("{HEAD}{body}")).unwrap();
        read_ts(&p)
    }

    fn err(body: &str) -> String {
        read(body).unwrap_err().to_string()
    }

    #[test]
    fn reads_multivariate_unequal_length_in_class_label_order() {
        let ds = read("1,2,3:4,5,6:a\n7,8:9,10:b\n").unwrap();
        assert_eq!(ds.classes, vec!["b", "a"]);
        assert_eq!(ds.labels(), vec![1, 0]);
        assert_eq!(
            ds.channels,
            vec![
                Channel::new("dim_0", Role::Signal),
                Channel::new("dim_1", Role::Signal)
            ]
        );
        assert_eq!(ds.episodes[0].id, "0");
        assert_eq!(ds.episodes[1].id, "1");
        assert_eq!(ds.episodes[0].values, vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
        assert_eq!(ds.episodes[1].len(), 2);
    }

    #[test]
    fn missing_values_are_rejected_with_line_and_dimension() {
        let e = err("1,2:3,4:a\n1,2:3,?:a\n");
        assert!(
            e.contains("t.ts:11") && e.contains("column `dim_1`") && e.contains("missing"),
            "{e}"
        );
        let e = err("1,NaN:3,4:a\n");
        assert!(
            e.contains("t.ts:10") && e.contains("column `dim_0`") && e.contains("missing"),
            "{e}"
        );
    }

    #[test]
    fn crlf_files_give_the_same_lines() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.ts");
        let text = format!("{HEAD}1,2:3,4:a\n1,2:3,?:a\n").replace('\n', "\r\n");
        std::fs::write(&p, text).unwrap();
        let e = read_ts(&p).unwrap_err().to_string();
        assert!(e.contains("t.ts:11") && e.contains("column `dim_1`"), "{e}");
    }

    #[test]
    fn undeclared_label_is_rejected() {
        let e = err("1,2:3,4:c\n");
        assert!(
            e.contains("t.ts:10") && e.contains("column `class`") && e.contains("`c`"),
            "{e}"
        );
    }

    #[test]
    fn dimensions_of_a_series_must_have_equal_length() {
        let e = err("1,2,3:4,5:a\n");
        assert!(
            e.contains("t.ts:10") && e.contains("column `dim_1`") && e.contains("same length"),
            "{e}"
        );
        let e = err("1,2:a\n");
        assert!(e.contains("t.ts:10") && e.contains("expected 2"), "{e}");
    }

    #[test]
    fn timestamps_and_non_numbers_are_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.ts");
        std::fs::write(&p, "@timeStamps true\n@classLabel true a\n@data\n(0,1):a\n").unwrap();
        let e = read_ts(&p).unwrap_err().to_string();
        assert!(e.contains("s.ts:1") && e.contains("timeStamps"), "{e}");
        let e = err("1,x:3,4:a\n");
        assert!(
            e.contains("t.ts:10") && e.contains("column `dim_0`") && e.contains("`x`"),
            "{e}"
        );
    }

    #[test]
    fn empty_and_dataless_files_are_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("e.ts");
        std::fs::write(&p, "").unwrap();
        assert!(read_ts(&p).unwrap_err().to_string().contains("empty file"));
        let e = err("");
        assert!(e.contains("t.ts:9") && e.contains("no series"), "{e}");
    }

    /// Lines as an editor shows them (1-based; header, comments and blank lines counted):
    /// with the full header and without any, LF and CRLF, plain and gzipped, early and late.
    #[test]
    fn error_lines_are_the_editors_for_lf_crlf_and_gzip() {
        use std::io::Write;
        let dir = tempfile::tempdir().unwrap();
        // HEAD is 9 lines; a blank line and a comment inside the data count too.
        for bad_line in [10usize, 13, 100] {
            let mut lines: Vec<String> = HEAD.lines().map(str::to_string).collect();
            while lines.len() + 1 < bad_line {
                lines.push(match lines.len() % 7 {
                    3 => String::new(),
                    5 => "# note".into(),
                    _ => "1,2:3,4:a".into(),
                });
            }
            lines.push("1,2:3,x:b".into());
            lines.push("1,2:3,4:a".into());
            for (ending, name) in [("\n", "lf"), ("\r\n", "crlf")] {
                let text = lines.join(ending) + ending;
                let want = format!(":{bad_line}, column `dim_1`");
                let plain = dir.path().join(format!("{name}{bad_line}.ts"));
                std::fs::write(&plain, &text).unwrap();
                let e = read_ts(&plain).unwrap_err().to_string();
                assert!(
                    e.contains(&want) && e.contains("`x`"),
                    "{name} {bad_line}: {e}"
                );
                let gz = dir.path().join(format!("{name}{bad_line}.ts.gz"));
                let mut enc = flate2::write::GzEncoder::new(
                    std::fs::File::create(&gz).unwrap(),
                    flate2::Compression::default(),
                );
                enc.write_all(text.as_bytes()).unwrap();
                enc.finish().unwrap();
                let e = read_ts(&gz).unwrap_err().to_string();
                assert!(e.contains(&want), "gzip {name} {bad_line}: {e}");
                assert_eq!(read_ts(&gz).ok(), read_ts(&plain).ok());
            }
        }
        // Without a header: the first series is line 1, and the error says what is missing.
        for ending in ["\n", "\r\n"] {
            let p = dir.path().join("bare.ts");
            std::fs::write(&p, format!("# only data{ending}{ending}1,2:3,4:a{ending}")).unwrap();
            let e = read_ts(&p).unwrap_err().to_string();
            assert!(
                e.contains("bare.ts:3") && e.contains("header line before `@data`"),
                "{e}"
            );
            std::fs::write(
                &p,
                format!("@problemName p{ending}@data{ending}1,2:a{ending}"),
            )
            .unwrap();
            let e = read_ts(&p).unwrap_err().to_string();
            assert!(e.contains("bare.ts:2") && e.contains("@classLabel"), "{e}");
        }
        // Text that is not UTF-8 is reported at its line, not as an I/O error.
        let p = dir.path().join("latin1.ts");
        std::fs::write(&p, [HEAD.as_bytes(), b"1,2:3,4:a\n\xe9\n"].concat()).unwrap();
        let e = read_ts(&p).unwrap_err().to_string();
        assert!(e.contains("latin1.ts:11") && e.contains("not UTF-8"), "{e}");
    }

    #[test]
    fn gzip_and_plain_give_the_same_dataset() {
        use std::io::Write;
        let dir = tempfile::tempdir().unwrap();
        let text = format!("{HEAD}1,2:3,4:a\n5,6:7,8:b\n");
        let plain = dir.path().join("p.ts");
        std::fs::write(&plain, &text).unwrap();
        let gz = dir.path().join("p.ts.gz");
        let mut enc = flate2::write::GzEncoder::new(
            std::fs::File::create(&gz).unwrap(),
            flate2::Compression::default(),
        );
        enc.write_all(text.as_bytes()).unwrap();
        enc.finish().unwrap();
        let ds = read_ts(&plain).unwrap();
        assert_eq!(ds.len(), 2);
        assert_eq!(read_ts(&gz).unwrap(), ds);
    }
}
