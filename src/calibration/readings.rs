//! Photometer readings as a lab writes them: CSV rows `code,luminance`
//! (`calibrate transfer`) or `plane,luminance` (`calibrate gains`), repeats
//! allowed, `#` comments, an optional header row. Each problem is one typed
//! error naming the file, where in it, and what is wrong.

use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReadingsProblem {
    Unreadable,
    /// A row that is not two fields, or a field that is not what it must be.
    BadRow,
    /// NaN or infinity.
    NotFinite,
    /// A code that is not a whole number in 0..=top.
    BadCode,
    /// Fewer than 5 readings, or fewer than 5 different codes.
    TooFew,
    /// Code 0 or the top code not measured.
    MissingEnd,
    /// Lower luminance at a higher code, by more than the readings' noise.
    NonMonotone,
    /// White no brighter than black.
    NoRange,
    /// A plane the calibration does not have, or one without a reading.
    UnknownPlane,
    MissingPlane,
    /// A luminance that must be > 0 (a white field) and is not.
    NotPositive,
}

/// One-line error: `FILE: KEY: PROBLEM` (KEY is e.g. `line 7` or `code 136`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{file}: {key}: {problem}")]
pub struct ReadingsError {
    pub file: String,
    pub key: String,
    pub kind: ReadingsProblem,
    pub problem: String,
}

impl ReadingsError {
    pub fn new(
        file: &str,
        key: impl Into<String>,
        kind: ReadingsProblem,
        problem: impl Into<String>,
    ) -> Self {
        ReadingsError {
            file: file.to_string(),
            key: key.into(),
            kind,
            problem: super::error::one_line(&problem.into()),
        }
    }
}

/// A row: its line in the file, its first field as written, its luminance.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub line: u64,
    pub label: String,
    pub luminance: f64,
}

/// Reads two-column rows; the luminance must parse as a number (NaN and
/// infinity are errors), the first field is left to the caller.
pub fn read_rows(path: &Path) -> Result<Vec<Row>, ReadingsError> {
    let file = path.display().to_string();
    let text =
        crate::input_file::read_text(path, crate::input_file::MAX_TEXT_BYTES).map_err(|e| {
            ReadingsError::new(
                &file,
                "file",
                ReadingsProblem::Unreadable,
                format!("cannot read: {e}"),
            )
        })?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut rows = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            ReadingsError::new(
                &file,
                format!("line {line}"),
                ReadingsProblem::BadRow,
                e.to_string(),
            )
        })?;
        let line = rec.position().map_or(i as u64 + 1, |p| p.line());
        let key = format!("line {line}");
        if rec.len() != 2 {
            return Err(ReadingsError::new(
                &file,
                key,
                ReadingsProblem::BadRow,
                format!("expected 2 columns, got {}", rec.len()),
            ));
        }
        let luminance = match rec[1].parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            Ok(v) => {
                return Err(ReadingsError::new(
                    &file,
                    key,
                    ReadingsProblem::NotFinite,
                    format!("luminance is {v}"),
                ))
            }
            // A header: only as the first row.
            Err(_) if i == 0 => continue,
            Err(_) => {
                return Err(ReadingsError::new(
                    &file,
                    key,
                    ReadingsProblem::BadRow,
                    format!("luminance '{}' is not a number", &rec[1]),
                ))
            }
        };
        rows.push(Row {
            line,
            label: rec[0].to_string(),
            luminance,
        });
    }
    Ok(rows)
}

/// `code,luminance` rows: codes whole numbers in 0..=top.
pub fn read_code_readings(path: &Path, top: u32) -> Result<Vec<(u32, f64)>, ReadingsError> {
    let file = path.display().to_string();
    read_rows(path)?
        .into_iter()
        .map(|r| {
            let key = format!("line {}", r.line);
            let code: f64 = r.label.parse().map_err(|_| {
                ReadingsError::new(
                    &file,
                    &key,
                    ReadingsProblem::BadCode,
                    format!("code '{}' is not a number", r.label),
                )
            })?;
            if !(code >= 0.0 && code <= top as f64 && code.fract() == 0.0) {
                return Err(ReadingsError::new(
                    &file,
                    &key,
                    ReadingsProblem::BadCode,
                    format!("code {} is not a whole number in 0..={top}", r.label),
                ));
            }
            Ok((code as u32, r.luminance))
        })
        .collect()
}
