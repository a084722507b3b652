//! `proprio recognize`: step by step, as the hand would in real time, one line per step, from
//! a data file or CSV rows on standard input; optionally stopping an episode once the vote is
//! sure enough (`--stop-at`) and answering `unknown` while it is not (`--reject-below`).

use std::io::{self, BufWriter, Write};
use std::path::Path;

use anyhow::{bail, Context, Result};
use proprio_data::io::CsvStateStream;
use proprio_recognition::{Recognizer, StepOutput, StopRule};

use crate::args::{DataArgs, DeviceArgs, StopArgs};
use crate::common::{load, load_model, model_columns};

/// The CSV line of one step (with the newest window's probabilities when `probabilities`: Rust's
/// shortest representation, which reads back as the same float), and whether the episode stops
/// there.
fn step_line(
    rec: &Recognizer,
    rule: &StopRule,
    episode: &str,
    o: &StepOutput,
    probabilities: bool,
) -> (String, bool) {
    let c = o.decision_certainty();
    let predicted = if rule.rejects(c) {
        "unknown"
    } else {
        rec.classes[o.prediction].as_str()
    };
    let calibrated = o.calibrated.map(|v| format!("{v:.6}")).unwrap_or_default();
    let mut line = format!(
        "{episode},{},{predicted},{:.6},{calibrated}",
        o.step, o.certainty
    );
    if probabilities {
        for p in &o.probabilities {
            line.push_str(&format!(",{p}"));
        }
    }
    let stop = rule.stops(c, o.windows);
    if stop {
        eprintln!(
            "episode {episode}: stopped at step {} after {} windows: {} certainty {c:.3} ≥ --stop-at {}; answer {predicted}",
            o.step,
            o.windows,
            if o.calibrated.is_some() { "calibrated" } else { "raw" },
            rule.stop_at.unwrap_or(1.0),
        );
    }
    (line, stop)
}

pub fn recognize(
    model: &Path,
    data: &Path,
    episode: Option<&str>,
    probabilities: bool,
    stop: &StopArgs,
    device: &DeviceArgs,
    columns: &DataArgs,
) -> Result<()> {
    let rule = stop.rule()?;
    let bundle = load_model(model, device)?;
    if let Some(note) = bundle.calibration_note() {
        eprintln!("note: {note}");
    }
    let rec = &bundle.recognizer;
    let out = io::stdout();
    let mut out = BufWriter::new(out.lock());
    let mut header = String::from("episode,step,predicted,certainty,calibrated");
    if probabilities {
        for c in &rec.classes {
            header.push_str(&format!(",p_{c}"));
        }
    }
    writeln!(out, "{header}")?;
    if data.as_os_str() == "-" {
        let names: Vec<String> = rec
            .preprocessor
            .channels
            .iter()
            .map(|c| c.name.clone())
            .collect();
        let stream = CsvStateStream::new(
            io::stdin().lock(),
            "<stdin>",
            &names,
            columns.episode_col.as_deref(),
        )?;
        let mut current: Option<Option<String>> = None;
        let mut s = rec.stream();
        let mut stopped = false;
        for row in stream {
            let (id, state) = row?;
            if current.as_ref() != Some(&id) {
                // A new episode id starts a new vote and a new reference state.
                s = rec.stream();
                current = Some(id.clone());
                stopped = false;
            }
            if stopped {
                continue;
            }
            if let Some(o) = s.push(&state)? {
                let (line, stop) =
                    step_line(rec, &rule, id.as_deref().unwrap_or("-"), &o, probabilities);
                writeln!(out, "{line}")?;
                stopped = stop;
                // A live pipe wants each line as it comes.
                out.flush()?;
            }
        }
        return Ok(());
    }
    let ds = load(data, &model_columns(&bundle, columns))?;
    let map = rec.preprocessor.channel_map(&ds.channels)?;
    let episodes: Vec<_> = match episode {
        Some(id) => {
            let Some(e) = ds.episodes.iter().find(|e| e.id == id) else {
                bail!(
                    "{}: no episode `{id}` (the file has {} episodes)",
                    data.display(),
                    ds.len()
                );
            };
            vec![e]
        }
        None => ds.episodes.iter().collect(),
    };
    let mut any = false;
    for ep in episodes {
        let mut s = rec.stream();
        for t in 0..ep.len() {
            let st = ep.state(t);
            let state: Vec<f64> = map.iter().map(|&i| st[i]).collect();
            if let Some(o) = s
                .push(&state)
                .with_context(|| format!("episode `{}`", ep.id))?
            {
                any = true;
                let (line, stop) = step_line(rec, &rule, &ep.id, &o, probabilities);
                writeln!(out, "{line}")?;
                if stop {
                    break;
                }
            }
        }
    }
    out.flush()?;
    if !any {
        bail!(
            "no episode reaches the model's window length {}",
            rec.window
        );
    }
    Ok(())
}
