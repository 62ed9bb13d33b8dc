//! Format-preserving edits of a calibration file (toml_edit): the user's
//! comments, key order and spacing stay; only the values set change. An
//! edit is validated as a whole calibration before anything is written, and
//! written by rename, so a failed edit leaves the file as it was.

use super::{Calibration, CalibrationError};
use std::path::{Path, PathBuf};
use toml_edit::{value, Array, DocumentMut, InlineTable, Item};

pub struct CalibrationEdit {
    path: PathBuf,
    origin: String,
    doc: DocumentMut,
}

impl CalibrationEdit {
    pub fn open(path: &Path) -> Result<Self, CalibrationError> {
        let origin = path.display().to_string();
        // Valid before it is touched.
        Calibration::load(path)?;
        let text = crate::input_file::read_text(path, crate::input_file::MAX_TEXT_BYTES)
            .map_err(|e| CalibrationError::new(&origin, "", format!("cannot read: {e}")))?;
        let doc = text
            .parse::<DocumentMut>()
            .map_err(|e| CalibrationError::new(&origin, "", e.to_string()))?;
        Ok(CalibrationEdit {
            path: path.to_path_buf(),
            origin,
            doc,
        })
    }

    fn table(&mut self, array: &str, i: usize) -> Result<&mut toml_edit::Table, CalibrationError> {
        let origin = self.origin.clone();
        self.doc
            .get_mut(array)
            .and_then(Item::as_array_of_tables_mut)
            .and_then(|a| a.get_mut(i))
            .ok_or_else(|| {
                CalibrationError::new(&origin, format!("{array}[{i}]"), "not in the file")
            })
    }

    /// `planes[i].gain = g`.
    pub fn set_gain(&mut self, plane: usize, gain: f64) -> Result<(), CalibrationError> {
        self.table("planes", plane)?["gain"] = value(round(gain));
        Ok(())
    }

    /// `planes[i].transfer = { table = "FILE" }`.
    pub fn set_transfer_table(&mut self, plane: usize, file: &str) -> Result<(), CalibrationError> {
        let mut t = InlineTable::new();
        t.insert("table", file.into());
        self.table("planes", plane)?["transfer"] = value(t);
        Ok(())
    }

    /// `tiles[i].homography = [[...], [...], [...]]`, replacing any
    /// shift/scale/roll of that tile (`i` is the `[[tiles]]` entry).
    pub fn set_homography(
        &mut self,
        tile_entry: usize,
        rows: [[f64; 3]; 3],
    ) -> Result<(), CalibrationError> {
        let t = self.table("tiles", tile_entry)?;
        for k in ["shift_px", "scale", "roll_deg"] {
            t.remove(k);
        }
        let mut outer = Array::new();
        for r in rows {
            let mut a = Array::new();
            for v in r {
                a.push(round(v));
            }
            outer.push(a);
        }
        t["homography"] = value(outer);
        Ok(())
    }

    pub fn text(&self) -> String {
        self.doc.to_string()
    }

    /// Checks the edited file as a calibration, then replaces the file.
    pub fn save(&self) -> Result<Calibration, anyhow::Error> {
        let text = self.text();
        let base = self
            .path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let cal = Calibration::from_toml(&text, &self.origin, Some(&base))?;
        let tmp = self.path.with_extension("toml.partial");
        std::fs::write(&tmp, &text)
            .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", tmp.display()))?;
        std::fs::rename(&tmp, &self.path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            anyhow::anyhow!("{}: cannot write: {e}", self.path.display())
        })?;
        Ok(cal)
    }
}

/// Ten significant digits: enough for any measurement, short to read.
fn round(v: f64) -> f64 {
    if v == 0.0 {
        return 0.0;
    }
    let digits = 10 - v.abs().log10().ceil() as i32;
    let f = 10f64.powi(digits.clamp(-300, 300));
    (v * f).round() / f
}
