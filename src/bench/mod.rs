//! Benchmarks: `dioptra bench ...`.

pub mod filter;
pub mod plot;
