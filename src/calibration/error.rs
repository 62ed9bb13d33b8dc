//! One-line calibration errors that name the file, the key and the problem.

use std::fmt;

/// What kind of problem a calibration has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrationProblem {
    /// The file cannot be read.
    Unreadable,
    /// Not TOML.
    Syntax,
    /// A value of the wrong type (a string for a number, ...).
    WrongType,
    /// A key the format does not have (the error's key is that key).
    UnknownKey,
    /// A key the format needs and the file lacks (the error's key is its table).
    MissingKey,
    /// NaN or infinity.
    NotFinite,
    /// A value of the right type the display cannot use (out of range,
    /// inconsistent, a table file that does not fit).
    Invalid,
}

#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationError {
    pub file: String,
    /// Dotted TOML path, e.g. `planes[1].distance_m`; empty for whole-file problems.
    pub key: String,
    pub kind: CalibrationProblem,
    pub problem: String,
}

impl CalibrationError {
    /// An [`CalibrationProblem::Invalid`] value.
    pub fn new(file: &str, key: impl Into<String>, problem: impl fmt::Display) -> Self {
        Self::of_kind(CalibrationProblem::Invalid, file, key, problem)
    }

    pub fn of_kind(
        kind: CalibrationProblem,
        file: &str,
        key: impl Into<String>,
        problem: impl fmt::Display,
    ) -> Self {
        CalibrationError {
            file: file.to_string(),
            key: key.into(),
            kind,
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
