//! The onset log (`dioptra run --onsets FILE`): one row per frame as soon as
//! its display time is known, written and flushed row by row, so a run that
//! crashes keeps every row up to the crash. CSV, or JSON lines for a name
//! ending in `.jsonl`. Times are CLOCK_MONOTONIC nanoseconds (the column
//! names say so); onsets include the calibration's present-to-light delay,
//! which each row states too.

use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnsetFormat {
    Csv,
    JsonLines,
}

impl OnsetFormat {
    /// From the file name: `.csv` or `.jsonl`; anything else is refused.
    pub fn of(path: &Path) -> Result<Self> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => Ok(OnsetFormat::Csv),
            Some("jsonl") => Ok(OnsetFormat::JsonLines),
            _ => bail!(
                "{}: --onsets: the name must end in .csv or .jsonl (JSON lines)",
                path.display()
            ),
        }
    }
}

/// Where a row's onset came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OnsetSource {
    /// The compositor's wp_presentation feedback.
    PresentationTime,
    /// When the next FIFO present returned, having waited for this frame.
    PresentReturn,
    /// Not observed: the target plus the lateness the pacer predicts.
    Predicted,
}

impl OnsetSource {
    pub fn name(self) -> &'static str {
        match self {
            OnsetSource::PresentationTime => "presentation_time",
            OnsetSource::PresentReturn => "present_return",
            OnsetSource::Predicted => "predicted",
        }
    }
}

/// One row. Times in CLOCK_MONOTONIC ns.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OnsetRow {
    /// 0-based presented frame number.
    pub frame: u64,
    /// The stimulus (scene) shown, or `blank` (`--control`).
    pub stimulus: String,
    /// Refresh count the frame was meant for (from the first frame shown).
    pub target_refresh: u64,
    pub intended_onset_monotonic_ns: u64,
    pub onset_monotonic_ns: u64,
    pub onset_source: OnsetSource,
    /// Refreshes before this frame that showed the previous one again.
    pub missed: u32,
    /// Sequential mode: the plane's name.
    pub plane: Option<String>,
    /// `--pattern flash:K`: whether the flash patch was white.
    pub flash: Option<bool>,
    /// Included in both onsets (the calibration's `[timing] present_to_light_ms`).
    pub present_to_light_ns: u64,
    /// `--control`: the trial the frame falls in (between its `trial_start`
    /// and `trial_end`).
    pub trial: Option<String>,
}

pub const CSV_HEADER: &str = "frame,stimulus,target_refresh,intended_onset_monotonic_ns,onset_monotonic_ns,onset_source,missed,plane,flash,present_to_light_ns,trial";

/// A CSV field, quoted where it must be (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

impl OnsetRow {
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{}",
            self.frame,
            csv_field(&self.stimulus),
            self.target_refresh,
            self.intended_onset_monotonic_ns,
            self.onset_monotonic_ns,
            self.onset_source.name(),
            self.missed,
            self.plane.as_deref().map(csv_field).unwrap_or_default(),
            self.flash
                .map(|f| (f as u8).to_string())
                .unwrap_or_default(),
            self.present_to_light_ns,
            self.trial.as_deref().map(csv_field).unwrap_or_default()
        )
    }
}

pub struct OnsetLog {
    path: PathBuf,
    file: std::fs::File,
    format: OnsetFormat,
}

impl OnsetLog {
    /// Creates (or truncates) the log and writes its header (CSV).
    pub fn create(path: &Path) -> Result<Self> {
        let format = OnsetFormat::of(path)?;
        let file = std::fs::File::create(path)
            .with_context(|| format!("{}: --onsets: cannot create", path.display()))?;
        let mut log = OnsetLog {
            path: path.to_path_buf(),
            file,
            format,
        };
        if format == OnsetFormat::Csv {
            log.line(CSV_HEADER)?;
        }
        Ok(log)
    }

    fn line(&mut self, s: &str) -> Result<()> {
        // One write per row: what reached the file is whole rows.
        let mut b = s.as_bytes().to_vec();
        b.push(b'\n');
        self.file
            .write_all(&b)
            .and_then(|_| self.file.flush())
            .with_context(|| format!("{}: --onsets: cannot write", self.path.display()))
    }

    pub fn write(&mut self, row: &OnsetRow) -> Result<()> {
        let s = match self.format {
            OnsetFormat::Csv => row.csv(),
            OnsetFormat::JsonLines => serde_json::to_string(row)?,
        };
        self.line(&s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row() -> OnsetRow {
        OnsetRow {
            frame: 7,
            stimulus: "builtin:grating?cpd=4&diopters=2.2".into(),
            target_refresh: 9,
            intended_onset_monotonic_ns: 1_000,
            onset_monotonic_ns: 26_000,
            onset_source: OnsetSource::PresentationTime,
            missed: 1,
            plane: Some("mid".into()),
            flash: Some(true),
            present_to_light_ns: 5,
            trial: Some("t1".into()),
        }
    }

    #[test]
    fn csv_rows_have_a_field_per_header_column() {
        let r = row();
        assert_eq!(
            r.csv(),
            "7,builtin:grating?cpd=4&diopters=2.2,9,1000,26000,presentation_time,1,mid,1,5,t1"
        );
        assert_eq!(r.csv().split(',').count(), CSV_HEADER.split(',').count());
        let q = OnsetRow {
            stimulus: "a,\"b\"".into(),
            plane: None,
            flash: None,
            trial: None,
            ..r
        };
        assert_eq!(
            q.csv(),
            "7,\"a,\"\"b\"\"\",9,1000,26000,presentation_time,1,,,5,"
        );
    }

    #[test]
    fn json_rows_name_every_column() {
        let v: serde_json::Value = serde_json::to_value(row()).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        let mut header: Vec<&str> = CSV_HEADER.split(',').collect();
        header.sort();
        let mut keys = keys;
        keys.sort();
        assert_eq!(keys, header);
        assert_eq!(v["onset_source"], "presentation_time");
    }

    #[test]
    fn the_format_is_the_extension() {
        assert_eq!(
            OnsetFormat::of(Path::new("a.csv")).unwrap(),
            OnsetFormat::Csv
        );
        assert_eq!(
            OnsetFormat::of(Path::new("d/a.jsonl")).unwrap(),
            OnsetFormat::JsonLines
        );
        for bad in ["a.txt", "a", "a.CSV.bak"] {
            let e = OnsetFormat::of(Path::new(bad)).unwrap_err().to_string();
            assert!(e.starts_with(&format!("{bad}: --onsets")), "{e}");
        }
    }

    #[test]
    fn rows_are_on_disk_as_soon_as_written() {
        let p = std::env::temp_dir().join(format!("dioptra-onsets-{}.csv", std::process::id()));
        let mut log = OnsetLog::create(&p).unwrap();
        log.write(&row()).unwrap();
        // Read while the log is still open: nothing is left in a buffer.
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text, format!("{CSV_HEADER}\n{}\n", row().csv()));
        drop(log);
        std::fs::remove_file(&p).ok();
    }
}
