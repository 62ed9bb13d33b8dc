//! The eye's optics and light as the commands take them (`--optics`,
//! `--eye`/`--eye-model`, `--wavelength-nm`, `--polychromatic`,
//! `--lca-reference-nm`), checked before any work: shared by `simulate atf`,
//! `retina`, `stack`, `atf-curves` and `study`.

use crate::optics::chromatic::Light;
use crate::optics::eye_model::EyeModel;
use crate::sim::otf;
use crate::sim::wave_grid::WaveEye;
use anyhow::{bail, Context, Result};
use clap::Args;

/// The eye's optics and light, shared by `simulate atf`, `retina` and
/// `stack` (with the eye's name, `--eye` for atf and `--eye-model` for the
/// other two, whose `--eye` is left or right): [`EyeChoice::resolve`].
#[derive(Args, Debug, Clone)]
pub struct OpticsArgs {
    /// The eye's optics: `wave` (the defocused pupil's exact OTF, diffraction
    /// included; docs/defocus.md; the default: the ideal eye at 555 nm) or
    /// `geometric` (the blur disc: fast, right for large blur, the only one
    /// with --diffraction, --engine spatial and --reference pupil, which
    /// make it the default).
    #[arg(long, value_enum)]
    pub optics: Option<OpticsArg>,
    /// Wavelength (nm) of a monochromatic run (no LCA); default 555.
    #[arg(long)]
    pub wavelength_nm: Option<f64>,
    /// Polychromatic light, LCA on (Thibos 1992): `white` (equal-energy,
    /// 400-700 nm in 10 nm steps, V(lambda) luminance), `rgb` (narrowband
    /// 620/530/450 nm primaries, BT.709 luminance shares) or `display` (the
    /// calibration's `[monitor.primaries]`). A wave eye only.
    #[arg(long)]
    pub polychromatic: Option<String>,
    /// With --polychromatic: the wavelength (nm) at which the accommodation
    /// is stated (LCA is 0 there).
    #[arg(long, default_value_t = 555.0)]
    pub lca_reference_nm: f64,
}

/// The eye a run asked for, checked before any work: the optics as given
/// (wave by default, [`EyeChoice::resolve`]), the wavefront model (None:
/// geometric optics, or wave optics without a named eye, the ideal eye) and
/// the light.
pub struct EyeChoice {
    pub optics: OpticsArg,
    pub model: Option<EyeModel>,
    pub wavelength_nm: f64,
    /// The light and the wavelength (nm) the accommodation is stated at;
    /// None for geometric optics.
    pub light: Option<(Light, f64)>,
}

impl EyeChoice {
    /// `eye` is the eye's name or file as given to `flag` (`--eye`,
    /// `--eye-model`); `diffraction` whether `--diffraction` was given;
    /// `geometric_run` whether the run's other flags ask for what only
    /// geometric optics has (`--engine spatial`, `--reference pupil`).
    ///
    /// The default optics is `wave` (the ideal eye at 555 nm): exact at any
    /// defocus, and what every figure the project reports is for. It is
    /// `geometric` where nothing else could be meant: `{flag} geometric`,
    /// `--diffraction` (the disc times the diffraction MTF, the old
    /// approximation) and a geometric-only run with no wave eye named.
    pub fn resolve(
        o: &OpticsArgs,
        eye: Option<&str>,
        flag: &str,
        diffraction: bool,
        geometric_run: bool,
    ) -> Result<Self> {
        let geometric_default = eye == Some("geometric")
            || diffraction
            || (geometric_run && eye.is_none() && o.polychromatic.is_none());
        let optics = o.optics.unwrap_or(if geometric_default {
            OpticsArg::Geometric
        } else {
            OpticsArg::Wave
        });
        if diffraction && optics == OpticsArg::Wave {
            bail!("--diffraction: only with --optics geometric (wave optics includes diffraction)");
        }
        if o.polychromatic.is_some() && o.wavelength_nm.is_some() {
            bail!("--wavelength-nm: a monochromatic run; not with --polychromatic (use --lca-reference-nm)");
        }
        let wavelength_nm = o.wavelength_nm.unwrap_or(555.0);
        let model = match eye {
            None | Some("geometric") => {
                if eye.is_some() && o.optics == Some(OpticsArg::Wave) {
                    bail!("{flag} geometric: not with --optics wave");
                }
                if o.polychromatic.is_some() {
                    if optics == OpticsArg::Geometric {
                        bail!("--polychromatic: needs a wave eye ({flag} ideal, an eye file, or --optics wave)");
                    }
                    Some(EyeModel::ideal())
                } else {
                    None
                }
            }
            Some(name) => {
                if o.optics == Some(OpticsArg::Geometric) || diffraction {
                    bail!(
                        "{flag} {name}: a wave-optics eye; not with --optics geometric or --diffraction"
                    );
                }
                Some(EyeModel::resolve(name).map_err(|e| {
                    // The named-eye errors say `--eye`; this run's flag may differ.
                    let m = e.to_string();
                    match m.strip_prefix("--eye ") {
                        Some(rest) if flag != "--eye" => anyhow::anyhow!("{flag} {rest}"),
                        _ => anyhow::Error::new(e),
                    }
                })?)
            }
        };
        wavelength(wavelength_nm)?;
        let light = if model.is_some() || optics == OpticsArg::Wave {
            Some(match &o.polychromatic {
                // The calibration's primaries: set by `with_display`.
                Some(name) if name == "display" => (
                    Light {
                        name: "display",
                        samples: Vec::new(),
                    },
                    o.lca_reference_nm,
                ),
                Some(name) => (
                    Light::named(name).context("--polychromatic")?,
                    o.lca_reference_nm,
                ),
                None => (Light::monochromatic(wavelength_nm)?, wavelength_nm),
            })
        } else {
            None
        };
        Ok(EyeChoice {
            optics,
            model,
            wavelength_nm,
            light,
        })
    }

    /// `--polychromatic display`: the light of `cal`'s primaries (its
    /// `[monitor.primaries]`); refused in one line where there is no
    /// calibration or it states none. Anything else is left as it is.
    pub fn with_display(mut self, cal: Option<&crate::calibration::Calibration>) -> Result<Self> {
        if let Some((light, _)) = &mut self.light {
            if light.name == "display" {
                let cal = cal.context(
                    "--polychromatic display: needs a calibration (--calibration, or a render folder's)",
                )?;
                let p = cal.monitor.primaries.with_context(|| {
                    format!(
                        "--polychromatic display: {}: monitor.primaries: not stated (docs/calibration-file.md)",
                        cal.origin
                    )
                })?;
                *light = Light::display(&p);
            }
        }
        Ok(self)
    }

    /// Whether the run uses wave optics (a wave eye or `--optics wave`).
    pub fn is_wave(&self) -> bool {
        self.light.is_some()
    }

    /// The wave eye at `pupil_mm` (the eye file's pupil checked), None for
    /// geometric optics.
    pub fn wave_eye(&self, pupil_mm: f64) -> Result<Option<WaveEye>> {
        let Some((light, reference_nm)) = &self.light else {
            return Ok(None);
        };
        let model = self.model.clone().unwrap_or_else(EyeModel::ideal);
        Ok(Some(WaveEye::new(
            pupil_mm,
            model,
            light.clone(),
            *reference_nm,
        )?))
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OpticsArg {
    Geometric,
    Wave,
}

impl OpticsArg {
    pub fn optics(self) -> otf::Optics {
        match self {
            OpticsArg::Geometric => otf::Optics::Geometric,
            OpticsArg::Wave => otf::Optics::Wave,
        }
    }
}

/// `--wavelength-nm` in metres, checked.
pub fn wavelength(nm: f64) -> Result<f64> {
    if !(nm.is_finite() && nm > 0.0) {
        bail!("--wavelength-nm: must be finite and > 0, got {nm}");
    }
    Ok(nm * 1e-9)
}
