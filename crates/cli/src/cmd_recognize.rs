//! `proprio recognize`: step by step, as the hand would in real time, one line per step, from
//! a data file or CSV rows on standard input.

use std::io::{self, BufWriter, Write};
use std::path::Path;

use anyhow::{bail, Context, Result};
use proprio_data::io::CsvStateStream;

use crate::args::DataArgs;
use crate::common::{load, load_model, model_columns};

pub fn recognize(
    model: &Path,
    data: &Path,
    episode: Option<&str>,
    columns: &DataArgs,
) -> Result<()> {
    let bundle = load_model(model)?;
    let rec = &bundle.recognizer;
    let out = io::stdout();
    let mut out = BufWriter::new(out.lock());
    writeln!(out, "episode,step,predicted,certainty")?;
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
        for row in stream {
            let (id, state) = row?;
            if current.as_ref() != Some(&id) {
                // A new episode id starts a new vote and a new reference state.
                s = rec.stream();
                current = Some(id.clone());
            }
            if let Some(o) = s.push(&state)? {
                writeln!(
                    out,
                    "{},{},{},{:.6}",
                    id.as_deref().unwrap_or("-"),
                    o.step,
                    rec.classes[o.prediction],
                    o.certainty
                )?;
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
                writeln!(
                    out,
                    "{},{},{},{:.6}",
                    ep.id, o.step, rec.classes[o.prediction], o.certainty
                )?;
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
