//! `dioptra simulate ...`: what the eye receives from the display.

use crate::optics::{FilterKind, PlaneStack};
use crate::sim::blur::Choice;
use crate::sim::otf::{self, Eye, WeightedPlanes};
use crate::sim::plot::{sweep_png, SweepPlot};
use crate::sim::retina::{self, RetinaOptions};
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Subcommand, Debug)]
pub enum SimulateCommand {
    /// Apparent focal distance: the accommodation maximising the retinal
    /// contrast of a sinusoid depth-filtered to simulate a distance.
    Atf(AtfArgs),
    /// Retinal image of one eye from a `dioptra render` output.
    Retina(RetinaArgs),
}

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("stack").required(true).args(["calibration", "planes"])))]
pub struct AtfArgs {
    /// Take the planes from this calibration file.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Plane distances in diopters, comma-separated, in any order.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub planes: Option<Vec<f64>>,
    #[arg(long, default_value = "tent")]
    pub filter: FilterKind,
    /// Pupil diameter (mm).
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub pupil_mm: f64,
    /// Spatial frequency of the sinusoid (cycles per degree).
    #[arg(long, allow_negative_numbers = true)]
    pub cpd: f64,
    /// Dioptric distance the depth-filtered image simulates (1/m).
    #[arg(long, allow_negative_numbers = true)]
    pub target_d: f64,
    /// Include the diffraction-limited MTF of the pupil (scales contrast only).
    #[arg(long)]
    pub diffraction: bool,
    /// Wavelength for diffraction (nm).
    #[arg(long, default_value_t = 555.0)]
    pub wavelength_nm: f64,
    /// Also print contrast against accommodation over the search range.
    #[arg(long)]
    pub sweep: bool,
    /// Accommodation states in the sweep.
    #[arg(long, default_value_t = 201)]
    pub steps: usize,
    /// Write the sweep as a PNG plot (implies --sweep).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print {"apparent_d": x, "peak_contrast": y} (and "sweep" with --sweep).
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EyeArg {
    Left,
    Right,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    Auto,
    Direct,
    Fft,
}

#[derive(Args, Debug)]
pub struct RetinaArgs {
    /// A `dioptra render --out` folder (layers/*.png and timing.json).
    #[arg(long)]
    pub from: PathBuf,
    #[arg(long, value_enum)]
    pub eye: EyeArg,
    /// Where the eye is focused (diopters).
    #[arg(long, allow_negative_numbers = true)]
    pub accommodation_d: f64,
    /// Pupil diameter (mm).
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub pupil_mm: f64,
    /// The render's calibration (default: the one its timing.json names).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Include the diffraction-limited MTF of the pupil (FFT for every plane).
    #[arg(long)]
    pub diffraction: bool,
    #[arg(long, default_value_t = 555.0)]
    pub wavelength_nm: f64,
    /// Convolution method (auto: direct for small kernels, FFT for large).
    #[arg(long, value_enum, default_value = "auto")]
    pub method: MethodArg,
    /// The retinal image: linear 16-bit RGB PNG on the common angular grid.
    #[arg(long)]
    pub out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(c: &SimulateCommand) -> Result<()> {
    match c {
        SimulateCommand::Atf(a) => atf(a),
        SimulateCommand::Retina(a) => retina_cmd(a),
    }
}

fn positive_pupil(mm: f64) -> Result<()> {
    if !(mm.is_finite() && mm > 0.0) {
        bail!("--pupil-mm: must be finite and > 0, got {mm}");
    }
    Ok(())
}

fn wavelength(nm: f64) -> Result<f64> {
    if !(nm.is_finite() && nm > 0.0) {
        bail!("--wavelength-nm: must be finite and > 0, got {nm}");
    }
    Ok(nm * 1e-9)
}

fn atf(a: &AtfArgs) -> Result<()> {
    let given: Vec<f64> = match (&a.calibration, &a.planes) {
        (Some(path), _) => crate::calibration::Calibration::load(path)?
            .planes
            .iter()
            .map(|p| p.diopters())
            .collect(),
        (None, Some(p)) => p.clone(),
        (None, None) => unreachable!("clap requires one"),
    };
    let (stack, _) = PlaneStack::from_unordered(&given).context("--planes")?;
    positive_pupil(a.pupil_mm)?;
    if !(a.cpd.is_finite() && a.cpd >= 0.0) {
        bail!("--cpd: must be finite and >= 0, got {}", a.cpd);
    }
    if !(a.target_d.is_finite() && a.target_d >= 0.0) {
        bail!("--target-d: must be finite and >= 0, got {}", a.target_d);
    }
    let mut eye = Eye::new(a.pupil_mm, a.cpd).with_diffraction(a.diffraction);
    eye.wavelength_m = wavelength(a.wavelength_nm)?;
    let planes = WeightedPlanes::filtered(&stack, a.filter, a.target_d)?;
    let (lo, hi) = otf::search_range(&planes, a.target_d);
    let focus = otf::apparent_focus_in(&eye, &planes, lo, hi)?;
    let want_sweep = a.sweep || a.plot.is_some();
    let sweep = if want_sweep {
        if a.steps < 2 {
            bail!("--steps: need at least 2, got {}", a.steps);
        }
        otf::sweep(&eye, &planes, lo, hi, a.steps)
    } else {
        Vec::new()
    };
    if let Some(path) = &a.plot {
        let png = sweep_png(&SweepPlot {
            title: format!(
                "{} filter, planes {:?} D, target {} D, {} mm, {} cpd{}",
                a.filter,
                stack.diopters(),
                a.target_d,
                a.pupil_mm,
                a.cpd,
                if a.diffraction { ", diffraction" } else { "" }
            ),
            sweep: &sweep,
            planes_d: stack.diopters(),
            target_d: a.target_d,
            apparent_d: focus.apparent_d,
            peak_contrast: focus.peak_contrast,
        })?;
        write_file(path, &png)?;
    }
    if a.json {
        let mut v = serde_json::json!({
            "apparent_d": focus.apparent_d,
            "peak_contrast": focus.peak_contrast,
        });
        if want_sweep {
            v["sweep"] = serde_json::to_value(&sweep)?;
        }
        println!("{v}");
    } else {
        if want_sweep {
            println!("accommodation_d\totf\tcontrast");
            for r in &sweep {
                println!("{:.6}\t{:.6}\t{:.6}", r.accommodation_d, r.otf, r.contrast);
            }
        }
        println!(
            "apparent focus {:.4} D (target {} D), peak contrast {:.4}{}",
            focus.apparent_d,
            a.target_d,
            focus.peak_contrast,
            if focus.peak_otf < 0.0 {
                " (reversed)"
            } else {
                ""
            }
        );
        if let Some(p) = &a.plot {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` through a temporary file in the same folder.
fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        bail!("{}: no such folder", dir.display());
    }
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file name", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    std::fs::write(&tmp, bytes).with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::anyhow!("{}: cannot write: {e}", path.display())
    })
}

fn retina_cmd(a: &RetinaArgs) -> Result<()> {
    positive_pupil(a.pupil_mm)?;
    if !a.accommodation_d.is_finite() {
        bail!(
            "--accommodation-d: must be finite, got {}",
            a.accommodation_d
        );
    }
    let cal = match &a.calibration {
        Some(p) => crate::calibration::Calibration::load(p)?,
        None => retina::render_calibration(&a.from)?,
    };
    let eye = match a.eye {
        EyeArg::Left => 0,
        EyeArg::Right => 1,
    };
    let t0 = std::time::Instant::now();
    let stack = retina::load_eye(&a.from, &cal, eye)?;
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut o = RetinaOptions::new(a.pupil_mm, a.accommodation_d);
    o.diffraction = a.diffraction;
    o.wavelength_m = wavelength(a.wavelength_nm)?;
    o.choice = match a.method {
        MethodArg::Auto => Choice::Auto,
        MethodArg::Direct => Choice::Direct,
        MethodArg::Fft => Choice::Fft,
    };
    let t1 = std::time::Instant::now();
    let (img, reports) = retina::retinal_image(&stack, &o)?;
    let blur_ms = t1.elapsed().as_secs_f64() * 1e3;
    write_file(&a.out, &retina::png_linear16(&img)?)?;
    let g = stack.grid;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "eye": stack.eye,
                "grid": g,
                "accommodation_d": a.accommodation_d,
                "pupil_mm": a.pupil_mm,
                "planes": reports,
                "load_ms": load_ms,
                "blur_ms": blur_ms,
                "out": a.out.display().to_string(),
            })
        );
    } else {
        println!(
            "{} eye, focused at {} D, {} mm pupil: {} x {} px at {:.3} arcmin per px",
            stack.eye, a.accommodation_d, a.pupil_mm, g.width, g.height, g.arcmin_per_px
        );
        for r in &reports {
            let what = match r.method.as_str() {
                "empty" => "skipped (layer empty)".to_string(),
                "copy" => "copied (blur under half a pixel)".to_string(),
                m => format!("{m} convolution"),
            };
            println!(
                "  {:<6} {:.3} D: defocus {:+.3} D, blur {:.2} arcmin = {:.2} px: {what}, {:.1} ms",
                r.plane, r.diopters, r.defocus_d, r.blur_arcmin, r.blur_px, r.ms
            );
        }
        println!(
            "loaded and resampled in {load_ms:.0} ms, blurred and summed in {blur_ms:.0} ms; wrote {}",
            a.out.display()
        );
    }
    Ok(())
}
