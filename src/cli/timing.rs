//! `dioptra timing check`: an onset log against a photodiode's rising edges
//! (src/display/photodiode.rs).

use crate::display::photodiode::{check, load_edges, load_flashes};
use anyhow::Result;
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum TimingCommand {
    /// Match a photodiode's rising edges to the flash frames of an onset log
    /// (`run --pattern flash:K --onsets FILE.csv`): latency, jitter, flashes
    /// missed or extra, drift between the clocks.
    Check(CheckArgs),
}

#[derive(Args, Debug)]
pub struct CheckArgs {
    /// The onset log (CSV) of a run with `--pattern flash:K`.
    #[arg(long)]
    pub onsets: PathBuf,
    /// Rising edges, one per row, in a column `time_s`, `time_ms`, `time_us` or `time_ns`.
    #[arg(long)]
    pub photodiode: PathBuf,
    /// The diode's times are this machine's CLOCK_MONOTONIC (then the mean
    /// latency is known, not only its scatter).
    #[arg(long)]
    pub same_clock: bool,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn run(c: &TimingCommand) -> Result<()> {
    match c {
        TimingCommand::Check(a) => {
            let flashes = load_flashes(&a.onsets)?;
            let edges = load_edges(&a.photodiode)?;
            let Some(r) = check(&flashes, &edges, a.same_clock) else {
                anyhow::bail!("nothing to match");
            };
            if a.json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                for l in r.lines() {
                    println!("{l}");
                }
            }
            Ok(())
        }
    }
}
