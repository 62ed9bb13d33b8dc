//! `dioptra simulate atf-curves`: the apparent focal distance of each rule
//! against the distance it simulates, over the planes' range, at several
//! frequencies and pupils, for one eye (`crate::sim::atf_curves`). The
//! comparison of Ravikumar, Akeley & Banks 2011 is runs of it with two eyes
//! (docs/eye-comparison.md).

use super::eye_args::{EyeChoice, OpticsArgs};
use crate::optics::{DepthFilter, PlaneStack};
use crate::render::output::{check_writable, OutputSet};
use crate::sim::atf_curves::{curves, AtfCurve};
use crate::sim::eye_optics::EyeOptics;
use anyhow::{bail, Context, Result};
use clap::Args;
use std::fmt::Write;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("stack").required(true).args(["calibration", "planes"])))]
pub struct AtfCurvesArgs {
    /// Take the planes from this calibration file.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Plane distances in diopters, comma-separated, in any order.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub planes: Option<Vec<f64>>,
    /// Depth filters, comma-separated: tent, box, smoothstep[:N].
    #[arg(long, value_delimiter = ',', default_value = "tent,box")]
    pub filters: Vec<DepthFilter>,
    /// Spatial frequencies (cycles per degree), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "2,4,8,12,16")]
    pub cpds: Vec<f64>,
    /// Pupil diameters (mm), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "3,6")]
    pub pupils_mm: Vec<f64>,
    /// The eye, as `simulate atf --eye` takes it: `geometric` (the default),
    /// `ideal`, `typical` or an eye file (`.toml`).
    #[arg(long)]
    pub eye: Option<String>,
    #[command(flatten)]
    pub light: OpticsArgs,
    /// Folder for curves.csv, curves.png and summary.json (all or none).
    #[arg(long)]
    pub out: PathBuf,
}

/// |apparent − real object| over the simulated distances between the
/// nearest and farthest plane (the rules' own range; beyond it every rule
/// puts the image on the end plane), RMS and worst. The real object's focus
/// is the simulated distance itself for a symmetric eye.
fn errors(c: &AtfCurve, lo: f64, hi: f64) -> (f64, f64) {
    let e: Vec<f64> = (0..c.truth_d.len())
        .filter(|&i| (lo - 1e-9..=hi + 1e-9).contains(&c.truth_d[i]))
        .map(|i| (c.apparent_d[i] - c.reference_d(i)).abs())
        .collect();
    let n = e.len().max(1) as f64;
    (
        (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
        e.iter().cloned().fold(0.0, f64::max),
    )
}

pub fn run(a: &AtfCurvesArgs) -> Result<()> {
    // Everything is checked before the first curve.
    check_writable(&a.out).context("--out")?;
    let cal = a
        .calibration
        .as_ref()
        .map(|p| crate::calibration::Calibration::load(p))
        .transpose()?;
    let given: Vec<f64> = match (&cal, &a.planes) {
        (Some(c), _) => c.planes.iter().map(|p| p.diopters()).collect(),
        (None, Some(p)) => p.clone(),
        (None, None) => bail!("--planes or --calibration: one is needed"),
    };
    let (stack, _) = PlaneStack::from_unordered(&given).context("--planes")?;
    let planes_d: Vec<f64> = stack.diopters().to_vec();
    for &c in &a.cpds {
        if !(c.is_finite() && c > 0.0) {
            bail!("--cpds: each must be finite and > 0, got {c}");
        }
    }
    for &p in &a.pupils_mm {
        if !(p.is_finite() && p > 0.0 && p <= 10.0) {
            bail!("--pupils-mm: each must be in (0, 10] mm, got {p}");
        }
    }
    let choice = EyeChoice::resolve(&a.light, a.eye.as_deref(), "--eye", false, false)?
        .with_display(cal.as_ref())?;
    // One eye per pupil (an eye file's pupil is checked against each).
    let eyes: Vec<(f64, EyeOptics)> = a
        .pupils_mm
        .iter()
        .map(|&p| {
            Ok((
                p,
                match choice.wave_eye(p)? {
                    None => EyeOptics::Geometric,
                    Some(w) => EyeOptics::Wave(Box::new(w)),
                },
            ))
        })
        .collect::<Result<_>>()?;
    let t0 = std::time::Instant::now();
    let mut all: Vec<(f64, AtfCurve)> = Vec::new();
    for (p, eye) in &eyes {
        for c in curves(&planes_d, &a.filters, &a.cpds, *p, eye)? {
            all.push((*p, c));
        }
    }
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let eye = &eyes[0].1;
    let lo = planes_d.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = planes_d.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut csv = String::from("filter,pupil_mm,cpd,simulated_d,apparent_d,real_object_d\n");
    let mut table = format!(
        "eye {} ({} optics): {}\n|apparent - real object| over {lo:.2}-{hi:.2} D, RMS / worst (D):\n",
        eye.name(),
        eye.optics(),
        eye.effects().join("; ")
    );
    let _ = write!(table, "{:>14} {:>6}", "filter", "pupil");
    for c in &a.cpds {
        let _ = write!(table, " {:>13}", format!("{c} cpd"));
    }
    table.push('\n');
    let mut summary = Vec::new();
    for f in &a.filters {
        for p in &a.pupils_mm {
            let _ = write!(table, "{:>14} {:>4} mm", f.to_string(), p);
            for c in &a.cpds {
                let curve = all
                    .iter()
                    .find(|(q, k)| q == p && k.cpd == *c && k.filter == f.to_string())
                    .map(|(_, k)| k)
                    .context("a curve is missing")?;
                let (rms, worst) = errors(curve, lo, hi);
                let _ = write!(table, " {rms:>6.3}/{worst:>6.3}");
                summary.push(serde_json::json!({
                    "filter": f.to_string(), "pupil_mm": p, "cpd": c,
                    "rms_error_d": rms, "worst_error_d": worst,
                }));
                for (i, (t, ap)) in curve.truth_d.iter().zip(&curve.apparent_d).enumerate() {
                    let real = curve.reference_d(i);
                    let _ = writeln!(csv, "{f},{p},{c},{t:.6},{ap:.6},{real:.6}");
                }
            }
            table.push('\n');
        }
    }
    let light = match eye.wave() {
        None => "no wavelength".to_string(),
        Some(w) if w.light.samples.len() == 1 => format!("{} nm", w.light.samples[0].0),
        Some(w) => format!("{} light, LCA", w.light.name),
    };
    let title = format!(
        "apparent focal distance, eye {} ({} optics, {light}), planes {}",
        eye.name(),
        eye.optics(),
        planes_d
            .iter()
            .map(|d| format!("{d:.2}"))
            .collect::<Vec<_>>()
            .join("/")
    );
    let png = crate::sim::atf_plot::atf_curves_png(&all, &planes_d, &title)?;
    let json = serde_json::json!({
        "planes_d": planes_d,
        "optics": eye.optics(),
        "eye": eye.name(),
        "effects": eye.effects(),
        "error_range_d": [lo, hi],
        "errors_against": "real object",
        "curves_ms": ms,
        "errors": summary,
    });
    let mut set = OutputSet::new(&a.out)?;
    set.add("curves.csv", csv.into_bytes());
    set.add("curves.png", png);
    set.add("summary.json", serde_json::to_vec_pretty(&json)?);
    set.commit()?;
    print!("{table}");
    println!(
        "{} curves in {ms:.0} ms; wrote {}",
        all.len(),
        a.out.join("curves.{csv,png}, summary.json").display()
    );
    Ok(())
}
