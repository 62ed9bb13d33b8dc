//! `dioptra bench ...`: benchmarks on the Vulkan device (validation off).

use crate::bench::filter::{self, BenchOptions};
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Separate depth-filter pass vs scene, present, a plain copy and the fused
    /// scene pass, for 1..=max-planes planes per eye: bench.csv, bench.json, bench.png.
    Filter(FilterBenchArgs),
}

#[derive(Args, Debug)]
pub struct FilterBenchArgs {
    #[arg(long, default_value = "bench-out")]
    pub out: PathBuf,
    /// Timed frames per configuration (medians over these).
    #[arg(long, default_value_t = 20)]
    pub frames: usize,
    /// Frames rendered and discarded first (shader JIT).
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// Largest number of planes per eye (1 to 16).
    #[arg(long, default_value_t = 8)]
    pub max_planes: usize,
}

pub fn run(c: &BenchCommand) -> anyhow::Result<()> {
    match c {
        BenchCommand::Filter(a) => {
            let opts = BenchOptions {
                frames: a.frames,
                warmup: a.warmup,
                max_planes: a.max_planes,
                progress: true,
            };
            let report = filter::run_to_dir(&a.out, &opts)?;
            print!("{}", filter::table(&report));
            println!("wrote {}", a.out.join("bench.{csv,json,png}").display());
            Ok(())
        }
    }
}
