//! Named eyes and eye files: the wavefront an eye adds to defocus.
//!
//! - `ideal`: diffraction-limited, no aberrations (the wave OTF of
//!   `wave.rs`, defocus only).
//! - `geometric`: the blur-disc model (`Optics::Geometric` in `sim::otf`);
//!   no wavefront, so it has no entry here beyond its name.
//! - `typical`: the mean higher-order aberrations (orders 3-7) of the 200
//!   eyes of the Indiana Aberration Study over a 6 mm pupil (Thibos, Hong,
//!   Bradley & Cheng 2002), from `typical_eye.rs`, which says what it keeps
//!   and why.
//! - Eye files (TOML), every key checked:
//!
//!   ```toml
//!   name = "my-eye"
//!   source = "where the numbers come from"   # optional
//!   pupil_mm = 6.0          # the pupil the coefficients are measured over
//!   wavelength_nm = 555.0   # the wavelength they are measured at
//!   stiles_crawford_rho = 0.05  # optional: intensity 10^(-rho r^2), r in mm
//!   [zernike_um]            # OSA/ANSI index j = coefficient in µm
//!   j12 = 0.1
//!   ```
//!
//!   Coefficients are taken as µm of wavefront at every wavelength (the
//!   usual assumption: ISETBio, Watson 2015); the eye's defocus with
//!   wavelength is the LCA of `chromatic.rs`. Any error is one
//!   [`EyeFileError`] naming the file and the key.

use super::typical_eye::{TYPICAL_6MM_UM, TYPICAL_PUPIL_MM};
use super::zernike::{Coefficients, Mode, ZernikeError, MAX_INDEX};

/// An eye's wavefront model, as named or read from a file.
#[derive(Clone, Debug, PartialEq)]
pub struct EyeModel {
    pub name: String,
    /// Where it came from: "builtin:ideal" or the file's path.
    pub origin: String,
    pub source: Option<String>,
    /// Higher-order (and any low-order) terms; None for the ideal eye.
    pub coefficients: Option<Coefficients>,
    pub wavelength_nm: Option<f64>,
    /// Stiles–Crawford coefficient (per mm²), 0 for none.
    pub stiles_crawford_rho: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EyeFileError {
    #[error("{file}: cannot read: {reason}")]
    Read { file: String, reason: String },
    #[error("{file}: {reason}")]
    Syntax { file: String, reason: String },
    #[error("{file}: {key}: {reason}")]
    Key {
        file: String,
        key: String,
        reason: String,
    },
    #[error("--eye {0:?}: not a named eye (ideal, typical, geometric) nor a .toml eye file")]
    UnknownName(String),
}

const KEYS: [&str; 6] = [
    "name",
    "source",
    "pupil_mm",
    "wavelength_nm",
    "stiles_crawford_rho",
    "zernike_um",
];

impl EyeModel {
    pub fn ideal() -> Self {
        EyeModel {
            name: "ideal".into(),
            origin: "builtin:ideal".into(),
            source: None,
            coefficients: None,
            wavelength_nm: None,
            stiles_crawford_rho: 0.0,
        }
    }

    /// Whether the wavefront has anything beyond defocus and piston, or an
    /// apodisation: then the OTF needs the 2-D integral.
    pub fn has_aberrations(&self) -> bool {
        self.stiles_crawford_rho != 0.0
            || self
                .coefficients
                .as_ref()
                .is_some_and(|c| c.terms.iter().any(|t| t.0.n > 0 && t.1 != 0.0))
    }

    /// RMS wavefront error (µm) over the measured pupil: with OSA
    /// normalisation (unit variance per term) √(Σ c_j²), piston excluded.
    pub fn rms_um(&self) -> f64 {
        self.coefficients.as_ref().map_or(0.0, |c| {
            c.terms
                .iter()
                .filter(|t| t.0.n > 0)
                .map(|t| t.1 * t.1)
                .sum::<f64>()
                .sqrt()
        })
    }

    /// The coefficients over a pupil of `pupil_mm` (rescaled; a pupil larger
    /// than the measured one is refused, naming the file's `pupil_mm`).
    pub fn coefficients_at(&self, pupil_mm: f64) -> Result<Option<Coefficients>, EyeFileError> {
        let Some(c) = &self.coefficients else {
            return Ok(None);
        };
        c.rescaled(pupil_mm)
            .map(Some)
            .map_err(|e| EyeFileError::Key {
                file: self.origin.clone(),
                key: "pupil_mm".into(),
                reason: e.to_string(),
            })
    }

    /// The `typical` eye (`typical_eye.rs`).
    pub fn typical() -> Self {
        let coefficients = Coefficients::from_osa(TYPICAL_PUPIL_MM, &TYPICAL_6MM_UM)
            .expect("the built-in table holds finite values at valid indices");
        EyeModel {
            name: "typical".into(),
            origin: "builtin:typical".into(),
            source: Some(
                "Indiana Aberration Study means, 200 eyes, 6 mm pupil (Thibos, Hong, Bradley & \
                 Cheng 2002, JOSA A 19:2329), orders 3-7"
                    .into(),
            ),
            coefficients: Some(coefficients),
            wavelength_nm: None,
            stiles_crawford_rho: 0.0,
        }
    }

    /// `ideal`, `typical` or a path to an
    /// eye file. (`geometric` is not a wavefront: the caller handles it.)
    pub fn resolve(name: &str) -> Result<Self, EyeFileError> {
        match name {
            "ideal" => Ok(EyeModel::ideal()),
            "typical" => Ok(EyeModel::typical()),
            path if path.ends_with(".toml") => EyeModel::load(std::path::Path::new(path)),
            other => Err(EyeFileError::UnknownName(other.to_string())),
        }
    }

    pub fn load(path: &std::path::Path) -> Result<Self, EyeFileError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| EyeFileError::Read {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        EyeModel::from_toml(&text, &file)
    }

    /// Parses an eye file; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, EyeFileError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| EyeFileError::Syntax {
            file: file.into(),
            reason: e.message().replace('\n', " "),
        })?;
        let key_err = |key: &str, reason: String| EyeFileError::Key {
            file: file.into(),
            key: key.into(),
            reason,
        };
        for k in table.keys() {
            if !KEYS.contains(&k.as_str()) {
                return Err(key_err(
                    k,
                    format!("unknown key (expected one of {})", KEYS.join(", ")),
                ));
            }
        }
        let string = |key: &str, required: bool| -> Result<Option<String>, EyeFileError> {
            match table.get(key) {
                None if required => Err(key_err(key, "missing".into())),
                None => Ok(None),
                Some(toml::Value::String(s)) => Ok(Some(s.clone())),
                Some(_) => Err(key_err(key, "must be a string".into())),
            }
        };
        let number = |key: &str, v: &toml::Value| -> Result<f64, EyeFileError> {
            match v {
                toml::Value::Float(f) => Ok(*f),
                toml::Value::Integer(i) => Ok(*i as f64),
                _ => Err(key_err(key, "must be a number".into())),
            }
        };
        let positive = |key: &str| -> Result<f64, EyeFileError> {
            let v = table
                .get(key)
                .ok_or_else(|| key_err(key, "missing".into()))?;
            let x = number(key, v)?;
            if !(x.is_finite() && x > 0.0) {
                return Err(key_err(key, format!("must be finite and > 0, got {x}")));
            }
            Ok(x)
        };
        let name = string("name", true)?.unwrap_or_default();
        let source = string("source", false)?;
        let pupil_mm = positive("pupil_mm")?;
        let wavelength_nm = positive("wavelength_nm")?;
        let rho = match table.get("stiles_crawford_rho") {
            None => 0.0,
            Some(v) => {
                let x = number("stiles_crawford_rho", v)?;
                if !(x.is_finite() && x >= 0.0) {
                    return Err(key_err(
                        "stiles_crawford_rho",
                        format!("must be finite and >= 0 (per mm^2), got {x}"),
                    ));
                }
                x
            }
        };
        let mut terms = Vec::new();
        match table.get("zernike_um") {
            None => return Err(key_err("zernike_um", "missing (a table: j12 = 0.1)".into())),
            Some(toml::Value::Table(t)) => {
                for (k, v) in t {
                    let full = format!("zernike_um.{k}");
                    let j: usize = k
                        .strip_prefix('j')
                        .and_then(|n| n.parse().ok())
                        .filter(|&j| j <= MAX_INDEX)
                        .ok_or_else(|| {
                            key_err(&full, format!("not an OSA index j0..j{MAX_INDEX}"))
                        })?;
                    let c = number(&full, v)?;
                    if !c.is_finite() {
                        return Err(key_err(&full, format!("must be finite, got {c} um")));
                    }
                    terms.push((j, c));
                }
            }
            Some(_) => return Err(key_err("zernike_um", "must be a table".into())),
        }
        terms.sort_by_key(|t| t.0);
        let coefficients = Coefficients::from_osa(pupil_mm, &terms).map_err(|e| match e {
            ZernikeError::NotFinite { j, .. } | ZernikeError::BadIndex(j) => {
                key_err(&format!("zernike_um.j{j}"), e.to_string())
            }
            other => key_err("pupil_mm", other.to_string()),
        })?;
        debug_assert!(coefficients
            .terms
            .iter()
            .all(|t| Mode::new(t.0.n, t.0.m).is_ok()));
        Ok(EyeModel {
            name,
            origin: file.into(),
            source,
            coefficients: Some(coefficients),
            wavelength_nm: Some(wavelength_nm),
            stiles_crawford_rho: rho,
        })
    }
}
