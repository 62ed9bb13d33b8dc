//! Plane gains from white-field readings (`dioptra calibrate gains`): the
//! luminance of a full-white field seen through each plane's optical path,
//! rows `plane,luminance` (repeats averaged). A plane's gain is its path's
//! throughput; only ratios matter (plane i is sent G_ref / G_i of its
//! target, docs/intensity.md), so the brightest path gets gain 1.

use super::readings::{ReadingsError, ReadingsProblem, Row};
use super::Calibration;

pub fn gains(file: &str, rows: &[Row], cal: &Calibration) -> Result<Vec<f64>, ReadingsError> {
    let n = cal.planes.len();
    let (mut sum, mut count) = (vec![0.0; n], vec![0usize; n]);
    for r in rows {
        let key = format!("line {}", r.line);
        let i = cal
            .planes
            .iter()
            .position(|p| p.name == r.label)
            .ok_or_else(|| {
                let names: Vec<&str> = cal.planes.iter().map(|p| p.name.as_str()).collect();
                ReadingsError::new(
                    file,
                    &key,
                    ReadingsProblem::UnknownPlane,
                    format!(
                        "no plane is named '{}' in {} (planes: {})",
                        r.label,
                        cal.origin,
                        names.join(", ")
                    ),
                )
            })?;
        if r.luminance <= 0.0 {
            return Err(ReadingsError::new(
                file,
                &key,
                ReadingsProblem::NotPositive,
                format!("a white field's luminance must be > 0, got {}", r.luminance),
            ));
        }
        sum[i] += r.luminance;
        count[i] += 1;
    }
    if let Some(i) = count.iter().position(|&c| c == 0) {
        return Err(ReadingsError::new(
            file,
            "readings",
            ReadingsProblem::MissingPlane,
            format!("no reading for plane '{}'", cal.planes[i].name),
        ));
    }
    let means: Vec<f64> = sum.iter().zip(&count).map(|(s, &c)| s / c as f64).collect();
    let max = means.iter().cloned().fold(0.0, f64::max);
    Ok(means.iter().map(|m| m / max).collect())
}
