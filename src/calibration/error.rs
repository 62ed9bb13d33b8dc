//! One-line calibration errors that name the file, the key and the problem.

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationError {
    pub file: String,
    /// Dotted TOML path, e.g. `planes[1].distance_m`; empty for whole-file problems.
    pub key: String,
    pub problem: String,
}

impl CalibrationError {
    pub fn new(file: &str, key: impl Into<String>, problem: impl fmt::Display) -> Self {
        CalibrationError {
            file: file.to_string(),
            key: key.into(),
            problem: one_line(&problem.to_string()),
        }
    }
}

impl fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.file, self.problem)
        } else {
            write!(f, "{}: {}: {}", self.file, self.key, self.problem)
        }
    }
}

impl std::error::Error for CalibrationError {}

/// Collapse a multi-line message (as TOML parse errors are) to one line.
pub fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
