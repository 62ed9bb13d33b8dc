//! `dioptra calibrate ...`: make a calibration from measurements: transfer
//! tables from photometer readings, plane gains from white-field readings.
//! Every input is checked before anything is written; a calibration is
//! edited in place keeping its comments and key order
//! (src/calibration/edit.rs), and only once the edited file validates.

use crate::calibration::edit::CalibrationEdit;
use crate::calibration::readings::{read_code_readings, read_rows};
use crate::calibration::{gains, transfer_fit, Calibration};
use crate::plot::transfer as transfer_plot;
use crate::render::output::check_file_writable;
use crate::render::output::write_file_atomic;
use anyhow::{bail, Context, Result};
use clap::Subcommand;
use std::path::{Path, PathBuf};

#[derive(Subcommand, Debug)]
pub enum CalibrateCommand {
    /// Photometer readings (`code,luminance` rows, repeats allowed) -> a
    /// monotone transfer table, with a power-law fit (gamma, black, white).
    Transfer {
        #[arg(long)]
        readings: PathBuf,
        /// The table to write (`code,luminance`, every code).
        #[arg(long)]
        out: PathBuf,
        /// A plot of readings, fits and residuals.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Bits per channel of the monitor (default: the calibration's, else 8).
        #[arg(long)]
        bits: Option<u32>,
        /// Also set this calibration's plane `--plane` to the table.
        #[arg(long, requires = "plane")]
        calibration: Option<PathBuf>,
        #[arg(long, requires = "calibration")]
        plane: Option<String>,
        /// The fit as JSON on stdout instead of the summary line.
        #[arg(long)]
        json: bool,
    },
    /// White-field luminance through each plane's path (`plane,luminance`
    /// rows) -> each plane's `gain`, written into the calibration.
    Gains {
        #[arg(long)]
        readings: PathBuf,
        #[arg(long)]
        calibration: PathBuf,
    },
    /// Photos from a camera at one eye, one per plane (near to far) showing
    /// the dots pattern on that plane alone -> each tile's homography, so
    /// that every plane's dots land on the reference plane's.
    Align {
        #[arg(long)]
        eye: String,
        /// One photo per plane, near to far, comma-separated.
        #[arg(long, value_delimiter = ',', required = true)]
        photos: Vec<PathBuf>,
        /// The plane the others are aligned to (default: the middle one).
        #[arg(long, conflicts_with = "camera_fov_deg")]
        reference: Option<String>,
        /// Align every plane to the dots' ideal directions instead, for a
        /// camera of this horizontal field of view (degrees) looking along
        /// the eye's line of sight, upright, centred.
        #[arg(long)]
        camera_fov_deg: Option<f64>,
        /// The calibration the photos were taken through; its tiles are rewritten.
        #[arg(long)]
        calibration: PathBuf,
        /// The dots pattern shown (default `dots`; give the same keys as to `run --pattern`).
        #[arg(long)]
        pattern: Option<String>,
    },
}

pub fn run(c: &CalibrateCommand) -> Result<()> {
    match c {
        CalibrateCommand::Transfer {
            readings,
            out,
            plot,
            bits,
            calibration,
            plane,
            json,
        } => transfer(
            readings,
            out,
            plot.as_deref(),
            *bits,
            calibration.as_deref().zip(plane.as_deref()),
            *json,
        ),
        CalibrateCommand::Gains {
            readings,
            calibration,
        } => gains_cmd(readings, calibration),
        CalibrateCommand::Align {
            eye,
            photos,
            reference,
            camera_fov_deg,
            calibration,
            pattern,
        } => align(
            eye,
            photos,
            reference.as_deref(),
            *camera_fov_deg,
            calibration,
            pattern.as_deref(),
        ),
    }
}

/// Where a calibration in `cal_dir` finds `table`: its name when beside it,
/// else its absolute path.
fn table_reference(cal_dir: &Path, table: &Path) -> Result<String> {
    let abs = std::fs::canonicalize(table).with_context(|| format!("{}", table.display()))?;
    let dir = std::fs::canonicalize(if cal_dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        cal_dir
    })?;
    Ok(match abs.strip_prefix(&dir) {
        Ok(rel) => rel.display().to_string(),
        Err(_) => abs.display().to_string(),
    })
}

fn transfer(
    readings: &Path,
    out: &Path,
    plot: Option<&Path>,
    bits: Option<u32>,
    target: Option<(&Path, &str)>,
    json: bool,
) -> Result<()> {
    // Everything checked before anything is written.
    check_file_writable(out).context("--out")?;
    if let Some(p) = plot {
        check_file_writable(p).context("--plot")?;
    }
    let edit = match target {
        Some((cal_path, name)) => {
            let cal = Calibration::load(cal_path)?;
            let i = cal
                .planes
                .iter()
                .position(|p| p.name == name)
                .with_context(|| {
                    format!(
                        "--plane: {}: no plane is named '{name}'",
                        cal_path.display()
                    )
                })?;
            Some((CalibrationEdit::open(cal_path)?, i, cal))
        }
        None => None,
    };
    let bits = match (bits, &edit) {
        (Some(b), Some((_, _, cal))) if b != cal.monitor.bits_per_channel => bail!(
            "--bits {b}: {} has {} bits per channel",
            cal.origin,
            cal.monitor.bits_per_channel
        ),
        (Some(b), _) => b,
        (None, Some((_, _, cal))) => cal.monitor.bits_per_channel,
        (None, None) => 8,
    };
    if !(1..=16).contains(&bits) {
        bail!("--bits {bits}: must be 1 to 16");
    }
    let top = (1u32 << bits) - 1;
    let file = readings.display().to_string();
    let rows = read_code_readings(readings, top)?;
    let fit = transfer_fit::fit(&file, &rows, top)?;
    // The table must be one the calibration takes.
    let table_rows: Vec<(f64, f64)> = fit
        .table
        .iter()
        .enumerate()
        .map(|(c, &l)| (c as f64, l))
        .collect();
    crate::optics::TransferFunction::from_table(&table_rows, bits).map_err(|e| {
        anyhow::anyhow!("{file}: the fitted table is not a valid transfer table: {e}")
    })?;
    let png = match plot {
        Some(_) => Some(transfer_plot::transfer_png(
            &fit,
            &rows,
            &format!("{file}: transfer"),
        )?),
        None => None,
    };
    write_file_atomic(out, fit.csv().as_bytes())?;
    if let Some((mut e, i, cal)) = edit {
        let reference = table_reference(cal_dir(&cal), out)?;
        let saved = e
            .set_transfer_table(i, &reference)
            .map_err(anyhow::Error::from)
            .and_then(|_| e.save());
        if let Err(err) = saved {
            let _ = std::fs::remove_file(out);
            return Err(err);
        }
    }
    if let (Some(p), Some(png)) = (plot, png) {
        write_file_atomic(p, &png)?;
    }
    let p = fit.power_law;
    if json {
        println!("{}", serde_json::to_string_pretty(&fit)?);
    } else {
        println!(
            "{file}: {} readings at {} codes; power law gamma {:.4}, black {:.6}, white {:.6}, residual rms {:.3e} (max {:.3e}, {:.3}% of the range); noise {:.3e} from {}; wrote {} ({} rows)",
            rows.len(),
            fit.codes.len(),
            p.gamma,
            p.black,
            p.white,
            fit.residual_rms,
            fit.residual_max,
            100.0 * fit.residual_rms / (p.white - p.black),
            fit.noise_sigma,
            fit.noise_from,
            out.display(),
            fit.table.len()
        );
    }
    Ok(())
}

fn cal_dir(cal: &Calibration) -> &Path {
    Path::new(&cal.origin).parent().unwrap_or(Path::new(""))
}

fn gains_cmd(readings: &Path, cal_path: &Path) -> Result<()> {
    let cal = Calibration::load(cal_path)?;
    let mut edit = CalibrationEdit::open(cal_path)?;
    let file = readings.display().to_string();
    let rows = read_rows(readings)?;
    let g = gains::gains(&file, &rows, &cal)?;
    for (i, &v) in g.iter().enumerate() {
        edit.set_gain(i, v)?;
    }
    let saved = edit.save()?;
    let list: Vec<String> = saved
        .planes
        .iter()
        .map(|p| format!("{} {:.4}", p.name, p.gain))
        .collect();
    println!(
        "{file}: gains {} (the brightest path 1); wrote {}",
        list.join(", "),
        cal_path.display()
    );
    Ok(())
}

fn align(
    eye: &str,
    photos: &[PathBuf],
    reference: Option<&str>,
    camera_fov_deg: Option<f64>,
    cal_path: &Path,
    pattern: Option<&str>,
) -> Result<()> {
    if let Some(f) = camera_fov_deg {
        if !(f.is_finite() && f > 0.0 && f < 180.0) {
            bail!("--camera-fov-deg {f}: must be in (0, 180) degrees");
        }
    }
    use crate::calibration::EYE_NAMES;
    let pattern = crate::align::dots_pattern(pattern).map_err(anyhow::Error::msg)?;
    let cal = Calibration::load(cal_path)?;
    let mut edit = CalibrationEdit::open(cal_path)?;
    let e = EYE_NAMES
        .iter()
        .position(|n| *n == eye)
        .with_context(|| format!("--eye {eye}: expected left or right"))?;
    let n = cal.planes.len();
    if photos.len() != n {
        bail!(
            "--photos: {} photos for {} planes ({}): one per plane, near to far",
            photos.len(),
            n,
            cal.planes
                .iter()
                .map(|p| p.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let reference = match reference {
        None => n / 2,
        Some(name) => cal
            .planes
            .iter()
            .position(|p| p.name == name)
            .with_context(|| format!("--reference {name}: {} has no such plane", cal.origin))?,
    };
    let mut matched = Vec::new();
    for (plane, path) in photos.iter().enumerate() {
        let photo = crate::align::detect::Photo::load(path)?;
        let name = path.display().to_string();
        matched.push(crate::align::match_dots(
            &name, &photo, &cal, e, plane, &pattern,
        )?);
    }
    let target = match camera_fov_deg {
        Some(fov) => {
            // Every photo from one camera: one size.
            if let Some(m) = matched.iter().find(|m| m.size != matched[0].size) {
                bail!(
                    "{}: {} x {} pixels, the first photo {} x {}: one camera takes them all",
                    photos[m.plane].display(),
                    m.size[0],
                    m.size[1],
                    matched[0].size[0],
                    matched[0].size[1]
                );
            }
            let half_w = matched[0].size[0] as f64 / 2.0;
            crate::align::Target::Camera {
                focal_px: half_w / (fov.to_radians() / 2.0).tan(),
            }
        }
        None => crate::align::Target::Reference(reference),
    };
    let against = match target {
        crate::align::Target::Reference(r) => format!("'{}'", cal.planes[r].name),
        crate::align::Target::Camera { .. } => "the ideal directions".to_string(),
    };
    let result = crate::align::solve(&cal, e, target, &matched, &pattern)
        .map_err(|m| anyhow::anyhow!("{}: {m}", cal.origin))?;
    for a in &result {
        let entry = cal.tile_file_index[e * n + a.plane];
        edit.set_homography(entry, crate::calibration::homography::rows_of(a.warp))?;
    }
    edit.save()?;
    for a in &result {
        let m = &matched[a.plane];
        println!(
            "{eye} {}: {} of {} dots ({} spots); residual against {against} {:.2} arcmin rms before, {:.3} after",
            cal.planes[a.plane].name,
            a.dots_used,
            m.dots_expected,
            m.spots,
            a.rms_before_arcmin,
            a.rms_after_arcmin
        );
    }
    println!("wrote {}", cal_path.display());
    Ok(())
}
