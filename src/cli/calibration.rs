//! `dioptra calibration ...`: validate and summarise calibration files.

use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum CalibrationCommand {
    /// Validate a calibration and print a summary.
    Check {
        /// The calibration file (TOML); `builtin` checks the built-in one.
        file: PathBuf,
    },
}

pub fn run(c: &CalibrationCommand) -> anyhow::Result<()> {
    match c {
        CalibrationCommand::Check { file } => {
            let cal = if file.as_os_str() == "builtin" {
                crate::calibration::Calibration::builtin()
            } else {
                crate::calibration::Calibration::load(file)?
            };
            print!("{}", crate::calibration::summary::summary(&cal));
            Ok(())
        }
    }
}
