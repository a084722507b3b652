//! `proprio convert`: any recording (CSV, gzip CSV, UEA .ts, Parquet, ROS 2 bag) to proprio's
//! Parquet format.

use std::path::Path;

use anyhow::{bail, Result};
use proprio_data::io::{write_parquet, Format};

use crate::args::DataArgs;
use crate::cmd_bag::{self, BagArgs};
use crate::common::load;

pub fn convert(input: &Path, output: &Path, data: &DataArgs, bag: &BagArgs) -> Result<()> {
    if Format::from_path(output) != Some(Format::Parquet) {
        bail!("{}: the output must be a .parquet file", output.display());
    }
    let ds = if cmd_bag::is_bag(input) {
        cmd_bag::read_bag(input, bag)?
    } else {
        load(input, data)?
    };
    write_parquet(&ds, output)?;
    let steps: usize = ds.episodes.iter().map(|e| e.len()).sum();
    eprintln!(
        "wrote {}: {} episodes, {} steps, {} channels, classes {}",
        output.display(),
        ds.len(),
        steps,
        ds.channels.len(),
        ds.classes.join(", ")
    );
    Ok(())
}
