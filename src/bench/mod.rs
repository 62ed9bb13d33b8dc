//! Benchmarks: `dioptra bench ...`.

pub mod filter;
pub mod plot;
pub mod report;
pub mod simulate;
