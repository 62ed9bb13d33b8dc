//! `dioptra decompose`: the optimal decomposition of a render's layers
//! (see `crate::decompose`).

use crate::cli::eye_args::{EyeChoice, OpticsArgs};
use crate::cli::simulate::{pupil_inputs, ReferenceArg};
use crate::decompose::problem::{decompose_dir_to, write_dir, DecomposeError, DecomposeOptions};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct DecomposeArgs {
    /// A `dioptra render --out` folder (layers, depth PNGs, timing.json).
    #[arg(long)]
    pub from: PathBuf,
    /// The render-shaped output folder (layers, depth PNGs, timing.json,
    /// decompose.json); written only if everything succeeds.
    #[arg(long)]
    pub out: PathBuf,
    /// Where the solver starts: `closed-form` (the per-frequency least
    /// squares, or the render's layers where those fit better) or `fista`
    /// (the render's layers).
    #[arg(long, value_enum, default_value = "closed-form")]
    pub method: crate::decompose::problem::Method,
    /// Where the solve runs: `cpu` (rayon) or `gpu` (compute passes,
    /// src/passes/decompose_pass.rs; the transforms padded to powers of two).
    #[arg(long, value_enum, default_value = "cpu")]
    pub on: crate::decompose::problem::Processor,
    /// Iterations of the monotone FISTA after the start: the accuracy knob.
    #[arg(long, default_value_t = 20)]
    pub iterations: usize,
    /// Accommodation states in the fit.
    #[arg(long, default_value_t = 5)]
    pub states: usize,
    /// Accommodation range of the fit, D0:D1 diopters (default: the planes'
    /// range widened by --margin-d).
    #[arg(long, allow_hyphen_values = true)]
    pub range: Option<String>,
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub pupil_mm: f64,
    #[arg(long, default_value_t = 0.3, allow_negative_numbers = true)]
    pub margin_d: f64,
    /// Most depth slices for the targets' depth-varying blur.
    #[arg(long, default_value_t = 12)]
    pub slices: usize,
    /// The render's calibration (default: the one its timing.json names).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// The fit's targets: `layered` (the render's layers, depth-sliced and
    /// blurred) or `pupil` (the scene rendered on the GPU from points over
    /// the pupil, src/sim/pupil_reference.rs).
    #[arg(long, value_enum, default_value = "layered")]
    pub reference: ReferenceArg,
    /// Pupil points per state for `--reference pupil` (default: by the blur).
    #[arg(long)]
    pub pupil_samples: Option<usize>,
    /// The scene the render drew, for `--reference pupil` (default: the one
    /// its timing.json names).
    #[arg(long)]
    pub scene: Option<String>,
    /// The eye the fit models, in its transfer functions and its targets:
    /// `ideal` (wave optics without aberrations, as `--optics wave`; any
    /// light, `--polychromatic` included; the default), `geometric` (the
    /// blur disc; the default with --reference pupil), `typical` or an eye
    /// file (aberrated: a complex OTF, fitted on the CPU; `--on gpu` with
    /// one is refused in one line).
    #[arg(long)]
    pub eye_model: Option<String>,
    #[command(flatten)]
    pub light: OpticsArgs,
}

/// "D0:D1" as diopters.
pub fn parse_range(s: &str) -> Result<(f64, f64)> {
    let bad = || DecomposeError::BadOption {
        key: "--range".into(),
        problem: format!("expected D0:D1 in diopters, got '{s}'"),
    };
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let a: f64 = a.trim().parse().map_err(|_| bad())?;
    let b: f64 = b.trim().parse().map_err(|_| bad())?;
    Ok((a, b))
}

pub fn run(a: &DecomposeArgs) -> Result<()> {
    let o = DecomposeOptions {
        method: a.method,
        on: a.on,
        iterations: a.iterations,
        states: a.states,
        range_d: a.range.as_deref().map(parse_range).transpose()?,
        pupil_mm: a.pupil_mm,
        margin_d: a.margin_d,
        max_slices: a.slices,
        depth_range_d: None,
        eye: None,
    };
    // Option errors first, before the calibration or any file is read.
    crate::decompose::problem::check_options(&o)?;
    let choice = EyeChoice::resolve(
        &a.light,
        a.eye_model.as_deref(),
        "--eye-model",
        false,
        a.reference == ReferenceArg::Pupil,
    )?;
    if choice.is_wave() && a.reference == ReferenceArg::Pupil {
        anyhow::bail!(
            "--reference pupil: the pupil-sampled reference is geometric optics; not with a wave eye"
        );
    }
    crate::render::output::check_writable(&a.out)?;
    let pupil_scene = pupil_inputs(a.reference, a.pupil_samples, &a.scene, &a.from)?;
    let cal = match &a.calibration {
        Some(p) => crate::calibration::Calibration::load(p)?,
        None => crate::sim::eye_stack::render_calibration(&a.from)?,
    };
    // The eye, once the display's primaries are known; refused before any work.
    let o = DecomposeOptions {
        eye: choice
            .with_display(Some(&cal))?
            .wave_eye(a.pupil_mm)?
            .map(std::sync::Arc::new),
        ..o
    };
    crate::decompose::problem::check_options(&o)?;
    if let Some(w) = &o.eye {
        println!("fit eye: {} ({})", w.model.name, w.effects.join(", "));
    }
    let progress = |eye: usize, r: &crate::decompose::Iteration| {
        log::info!(
            "{} eye: iteration {:3}: retinal MSE {:.3e} ({:.2} dB){} {:.0} ms",
            crate::calibration::EYE_NAMES[eye],
            r.iteration,
            r.mse,
            r.psnr_db,
            if r.accepted { "" } else { " (step refused)" },
            r.ms
        )
    };
    let (layers, report) = match &pupil_scene {
        Some(scene) => {
            use crate::gpu::context::{ContextOptions, GpuContext};
            let ctx = GpuContext::new(&ContextOptions::from_env(None))?;
            let mut targets = |eye: usize,
                               states: &[f64],
                               grid: &crate::sim::eye_stack::AngularGrid|
             -> Result<Vec<crate::sim::blur::Rgb>> {
                let p = crate::sim::pupil_reference::pupil_reference_stack(
                    &ctx.device,
                    &cal,
                    scene,
                    eye,
                    states,
                    a.pupil_mm,
                    grid,
                    a.pupil_samples,
                )?;
                for s in &p.states {
                    log::info!(
                        "{} eye: pupil-sampled target at {:.3} D: K = {}, {:.0} ms",
                        crate::calibration::EYE_NAMES[eye],
                        s.accommodation_d,
                        s.samples,
                        s.ms
                    );
                }
                Ok(p.images)
            };
            let r = decompose_dir_to(
                &a.from,
                &cal,
                &o,
                Some(&mut targets),
                Some(&ctx.device),
                progress,
            )?;
            ctx.check_validation()?;
            r
        }
        None => decompose_dir_to(&a.from, &cal, &o, None, None, progress)?,
    };
    write_dir(&a.out, &a.from, &cal, &layers, &report)?;
    let against = match a.reference {
        ReferenceArg::Layered => "the layered reference",
        ReferenceArg::Pupil => "the pupil-sampled reference",
    };
    for e in &report.eyes {
        let first = &e.iterations[0];
        let last = e.iterations.last().unwrap();
        println!(
            "{} eye, grid {} x {}: retinal PSNR over the fit states against {against} {:.2} dB ({}) -> {:.2} dB after {} iterations, {:.0} ms ({:.0} ms setup)",
            e.eye,
            e.grid[0],
            e.grid[1],
            first.psnr_db,
            match e.start_from {
                crate::decompose::problem::Start::Render => "the render's layers",
                crate::decompose::problem::Start::ClosedForm => "the closed form",
            },
            last.psnr_db,
            last.iteration,
            e.solve_ms,
            e.setup_ms
        );
    }
    println!(
        "{:.0} ms per iteration per eye, {:.0} ms in all; wrote {}",
        report.ms_per_iteration,
        report.total_ms,
        a.out.join("{layers,timing.json,decompose.json}").display()
    );
    Ok(())
}
