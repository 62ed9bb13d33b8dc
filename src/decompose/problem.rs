//! `dioptra decompose`'s job: a render output in, the decomposed layers out
//! as a render-shaped folder (`layers/<eye>-<plane>.png` in each layer's own
//! raster, the depth PNGs, `timing.json` saying `"filter": "optimal"`, and
//! `decompose.json`), so that `dioptra simulate stack --from OUT` scores
//! exactly what the display would show.

use super::operator::{Images, Operator};
use super::{solve, Iteration};
use crate::calibration::{Calibration, EYE_NAMES};
use crate::render::output::{png_rgb16, OutputSet};
use crate::sim::blur::Rgb;
use crate::sim::eye_stack::{load_eye, read_png_linear, AngularGrid};
use crate::sim::frequency::Padding;
use crate::sim::resampler::Resampler;
use crate::sim::spectral::{max_blur_px, plan_padded, Channels};
use crate::sim::stack::{accommodation_states, load_reference, slices};
use crate::sim::wave_grid::{OtfTables, WaveEye};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Bad input, named by the option or file it is about.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecomposeError {
    #[error("{key}: {problem}")]
    BadOption { key: String, problem: String },
    #[error("{}: {problem}", path.display())]
    MissingFile { path: PathBuf, problem: String },
}

impl DecomposeError {
    pub fn key(&self) -> String {
        match self {
            DecomposeError::BadOption { key, .. } => key.clone(),
            DecomposeError::MissingFile { path, .. } => path.display().to_string(),
        }
    }
}

fn bad(key: &str, problem: String) -> anyhow::Error {
    DecomposeError::BadOption {
        key: key.into(),
        problem,
    }
    .into()
}

/// Where the solver starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The per-frequency closed form (src/decompose/closed_form.rs), or the
    /// render's layers where those fit better, then the monotone FISTA.
    #[default]
    ClosedForm,
    /// The monotone FISTA from the render's layers.
    Fista,
}

/// Where the solve runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Processor {
    #[default]
    Cpu,
    /// Compute passes (src/passes/decompose_pass.rs), one submission per eye.
    Gpu,
}

impl Processor {
    /// The transforms' padding: the GPU's FFT takes powers of two only.
    pub fn padding(self) -> Padding {
        match self {
            Processor::Cpu => Padding::Fast,
            Processor::Gpu => Padding::PowerOfTwo,
        }
    }
}

#[derive(Clone, Debug)]
pub struct DecomposeOptions {
    pub method: Method,
    pub on: Processor,
    /// Iterations of the monotone FISTA (after the closed form, its refinement).
    pub iterations: usize,
    pub states: usize,
    /// Accommodation range of the fit (D); None: the planes' range widened
    /// by `margin_d`, as `simulate stack` spans it.
    pub range_d: Option<(f64, f64)>,
    pub pupil_mm: f64,
    pub margin_d: f64,
    pub max_slices: usize,
    /// Pad the transforms for any depth in this range (D) instead of the
    /// reference's measured slices: what a frame fixes before it sees its
    /// depth (`crate::render::optimal_stage`), so that the CPU and the
    /// frame solve one problem.
    pub depth_range_d: Option<(f64, f64)>,
    /// The eye the fit models (its transfer functions and the targets'):
    /// None for the geometric disc; a wave eye, whose OTF is real without
    /// aberrations and complex with them ([`super::operator::wave_transfers`]).
    pub eye: Option<std::sync::Arc<WaveEye>>,
}

impl Default for DecomposeOptions {
    fn default() -> Self {
        DecomposeOptions {
            method: Method::default(),
            on: Processor::default(),
            iterations: 20,
            states: 5,
            range_d: None,
            pupil_mm: 4.0,
            margin_d: 0.3,
            max_slices: 12,
            depth_range_d: None,
            eye: None,
        }
    }
}

impl DecomposeOptions {
    /// `wave` for a fit through a wave eye, else `geometric`.
    pub fn fit_optics(&self) -> &'static str {
        match self.eye {
            Some(_) => "wave",
            None => "geometric",
        }
    }

    /// The fit's eye as reports name it (`geometric`, `ideal`, ...).
    pub fn eye_name(&self) -> String {
        self.eye
            .as_ref()
            .map_or("geometric".into(), |w| w.model.name.clone())
    }

    /// What the fit's optics include, as the simulator's runs say it.
    pub fn effects(&self) -> Vec<String> {
        match &self.eye {
            Some(w) => w.effects.clone(),
            None => crate::sim::otf::geometric_effects(false, 555.0),
        }
    }
}

/// The fit's accommodation states: `states` evenly over the range.
pub fn fit_states(cal: &Calibration, o: &DecomposeOptions) -> Vec<f64> {
    let planes: Vec<f64> = cal.planes.iter().map(|p| p.diopters()).collect();
    match o.range_d {
        None => accommodation_states(&planes, o.margin_d, o.states),
        Some((a, b)) => match o.states {
            0 => vec![],
            1 => vec![0.5 * (a + b)],
            n => (0..n)
                .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
                .collect(),
        },
    }
}

fn layer_path(dir: &Path, eye: usize, plane: &str, depth: bool) -> PathBuf {
    dir.join("layers").join(format!(
        "{}-{plane}{}.png",
        EYE_NAMES[eye],
        if depth { "-depth" } else { "" }
    ))
}

/// The options that need no calibration.
pub fn check_options(o: &DecomposeOptions) -> Result<()> {
    if o.iterations == 0 {
        return Err(bad("--iterations", "need at least 1, got 0".into()));
    }
    if o.states == 0 {
        return Err(bad("--states", "need at least 1, got 0".into()));
    }
    if !(o.pupil_mm.is_finite() && o.pupil_mm > 0.0) {
        return Err(bad(
            "--pupil-mm",
            format!("must be finite and > 0, got {}", o.pupil_mm),
        ));
    }
    if !(o.margin_d.is_finite() && o.margin_d >= 0.0) {
        return Err(bad(
            "--margin-d",
            format!("must be finite and >= 0, got {}", o.margin_d),
        ));
    }
    if let Some(w) = &o.eye {
        // The GPU's passes take real OTFs; an aberrated eye's is complex
        // (the CPU's solvers take either).
        if !w.real_otf() && o.on == Processor::Gpu {
            return Err(bad(
                "--eye-model",
                format!(
                    "{}: an eye with aberrations or apodisation has a complex OTF, which the \
                     GPU's decomposition does not take (the ideal eye, in any light, does; or \
                     --on cpu)",
                    w.model.name
                ),
            ));
        }
        if (w.pupil_mm - o.pupil_mm).abs() > 1e-12 {
            return Err(bad(
                "--pupil-mm",
                format!(
                    "the fit's eye is for a {} mm pupil, the fit for {} mm",
                    w.pupil_mm, o.pupil_mm
                ),
            ));
        }
    }
    Ok(())
}

/// Everything checkable before the work starts.
pub fn check(dir: &Path, cal: &Calibration, o: &DecomposeOptions) -> Result<()> {
    check_options(o)?;
    let planes: Vec<f64> = cal.planes.iter().map(|p| p.diopters()).collect();
    let far = planes.iter().cloned().fold(f64::INFINITY, f64::min);
    let near = planes.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = ((far - o.margin_d).max(0.0), near + o.margin_d);
    if let Some((a, b)) = o.range_d {
        if !(a.is_finite() && b.is_finite()) || a > b || (a == b && o.states > 1) {
            return Err(bad(
                "--range",
                format!("need D0 < D1 (finite diopters), got {a}:{b}"),
            ));
        }
        if a < lo - 1e-9 || b > hi + 1e-9 {
            return Err(bad(
                "--range",
                format!(
                    "{a}:{b} D lies outside the planes' range {lo:.3}:{hi:.3} D (planes {far:.3} to {near:.3} D, widened by --margin-d {})",
                    o.margin_d
                ),
            ));
        }
    }
    let timing = dir.join("timing.json");
    if !timing.is_file() {
        return Err(DecomposeError::MissingFile {
            path: timing,
            problem: "missing (is this a dioptra render output?)".into(),
        }
        .into());
    }
    for eye in 0..EYE_NAMES.len() {
        for p in &cal.planes {
            for depth in [false, true] {
                let path = layer_path(dir, eye, &p.name, depth);
                if !path.is_file() {
                    return Err(DecomposeError::MissingFile {
                        path,
                        problem: if depth {
                            "missing: the decomposition's targets need the depth PNGs".into()
                        } else {
                            "missing layer".into()
                        },
                    }
                    .into());
                }
            }
        }
    }
    Ok(())
}

/// The device memory the GPU decomposition of `cal`'s larger eye needs
/// under `o` (an estimate before the problem is built: every layer at the
/// largest raster, the padding for the planes' blur at the fit states); in
/// the frame (`o.depth_range_d` fixed) both eyes' passes and their targets'.
pub fn memory_bytes(cal: &Calibration, o: &DecomposeOptions) -> u64 {
    let mut planes_d: Vec<f64> = cal.planes.iter().map(|p| p.diopters()).collect();
    let states = fit_states(cal, o);
    if let Some((a, b)) = o.depth_range_d {
        planes_d.extend([a, b]);
    }
    let per_eye = (0..EYE_NAMES.len()).map(|eye| {
        let g = crate::sim::eye_stack::eye_grid(cal, eye);
        let blur = max_blur_px(&g, o.pupil_mm * 1e-3, &planes_d, &states);
        let ([pw, ph], _) =
            crate::sim::frequency::Plan::padded_size(g.width, g.height, blur, Padding::PowerOfTwo);
        let (grid, padded) = ([g.width as u32, g.height as u32], [pw as u32, ph as u32]);
        let solve = crate::passes::decompose_pass::memory_bytes(
            grid,
            padded,
            cal.layer_extent(),
            cal.planes.len(),
            states.len(),
        );
        match o.depth_range_d {
            None => solve,
            Some(_) => {
                solve
                    + crate::passes::targets_pass::memory_bytes(
                        grid,
                        padded,
                        cal.planes.len(),
                        o.max_slices,
                    )
            }
        }
    });
    match o.depth_range_d {
        None => per_eye.max().unwrap_or(0),
        Some(_) => per_eye.sum(),
    }
}

/// Where `render --filter optimal` decomposes by default: on the GPU,
/// unless the device is the CPU itself (lavapipe: the rayon solver is
/// faster there, BENCHMARKS.md) or the solve would take more than half its
/// device-local memory. Returns the choice and why.
pub fn default_processor(
    device: &crate::gpu::Device,
    cal: &Calibration,
    o: &DecomposeOptions,
) -> (Processor, String) {
    let info = device.info();
    let need = memory_bytes(cal, o);
    if info.device_type == ash::vk::PhysicalDeviceType::CPU {
        (Processor::Cpu, format!("{} is a CPU device", info.name))
    } else if need > info.device_local_heap_bytes / 2 {
        (
            Processor::Cpu,
            format!(
                "the GPU decomposition needs {:.0} MiB, more than half of {}'s {:.0} MiB",
                need as f64 / (1 << 20) as f64,
                info.name,
                info.device_local_heap_bytes as f64 / (1 << 20) as f64
            ),
        )
    } else {
        (
            Processor::Gpu,
            format!("{:.0} MiB on {}", need as f64 / (1 << 20) as f64, info.name),
        )
    }
}

/// A plan padded for the largest blur of the planes and of any depth in
/// `range` (D) at the fit states.
fn range_plan(
    g: &AngularGrid,
    pupil_m: f64,
    planes_d: &[f64],
    states_d: &[f64],
    (near_d, far_d): (f64, f64),
    on: Processor,
) -> std::sync::Arc<crate::sim::frequency::Plan> {
    let mut ds = planes_d.to_vec();
    ds.extend([near_d, far_d]);
    plan_padded(g, max_blur_px(g, pupil_m, &ds, states_d), on.padding())
}

/// The model of `eye`'s problem on grid `g` with `plan`: the planes' disc
/// blurs at the fit states, the layers (of `layer_sizes`) resampled onto
/// the grid, equal state weights.
fn operator(
    cal: &Calibration,
    eye: usize,
    g: AngularGrid,
    plan: std::sync::Arc<crate::sim::frequency::Plan>,
    o: &DecomposeOptions,
    layer_sizes: &[[usize; 2]],
) -> Result<Operator> {
    let pupil_m = o.pupil_mm * 1e-3;
    let planes_d: Vec<f64> = cal.planes.iter().map(|p| p.diopters()).collect();
    let states_d = fit_states(cal, o);
    let n = states_d.len();
    let resamplers = layer_sizes
        .iter()
        .enumerate()
        .map(|(pi, &[w, h])| Resampler::new(cal, eye, pi, &g, w, h))
        .collect();
    let transfers = match &o.eye {
        None => super::operator::transfers(&plan, &g, pupil_m, &planes_d, &states_d),
        Some(w) => super::operator::wave_transfers(&plan, &g, w, &planes_d, &states_d)?,
    };
    Ok(Operator {
        transfers,
        plan,
        grid: g,
        pupil_m,
        planes_d,
        states_d,
        weights: vec![1.0 / n as f64; n],
        resamplers,
        channels: 3,
    })
}

/// The problem a frame solves for `eye` (`crate::render::optimal_stage`):
/// the calibration's layers and grid, the transforms padded for
/// `o.depth_range_d` (required: the frame cannot measure its slices first).
pub fn frame_operator(cal: &Calibration, eye: usize, o: &DecomposeOptions) -> Result<Operator> {
    let range = o
        .depth_range_d
        .context("a frame's decomposition needs its depth range fixed ahead")?;
    let g = crate::sim::eye_stack::eye_grid(cal, eye);
    let planes_d: Vec<f64> = cal.planes.iter().map(|p| p.diopters()).collect();
    let plan = range_plan(
        &g,
        o.pupil_mm * 1e-3,
        &planes_d,
        &fit_states(cal, o),
        range,
        o.on,
    );
    let sizes: Vec<[usize; 2]> = (0..cal.planes.len())
        .map(|pi| {
            let [w, h] = cal.tile(eye, pi).layer_size();
            [w as usize, h as usize]
        })
        .collect();
    operator(cal, eye, g, plan, o, &sizes)
}

/// One eye's problem: the model, the targets, the start (the render's own
/// layers) and the bounds.
pub struct EyeProblem {
    pub eye: usize,
    pub op: Operator,
    pub targets: Images,
    pub start: Images,
    pub start_from: Start,
    pub bounds: Vec<f32>,
    pub layer_sizes: Vec<[usize; 2]>,
    /// Reading the render, the targets and the operator.
    pub setup_ms: f64,
    /// Choosing the start (the closed form and the comparison).
    pub start_ms: f64,
}

/// Per-plane upper bounds min(1, G_i / G_ref).
pub fn bounds(cal: &Calibration) -> Vec<f32> {
    let g_ref = cal
        .planes
        .iter()
        .map(|p| p.gain)
        .fold(f64::INFINITY, f64::min);
    cal.planes
        .iter()
        .map(|p| (p.gain / g_ref).min(1.0) as f32)
        .collect()
}

pub fn eye_problem(
    dir: &Path,
    cal: &Calibration,
    eye: usize,
    o: &DecomposeOptions,
) -> Result<EyeProblem> {
    eye_problem_with(dir, cal, eye, o, None)
}

/// Per eye, the fit's targets in place of the layered reference: given the
/// eye, the fit states and the eye's grid, one retinal image per state
/// (e.g. `crate::sim::pupil_reference::pupil_reference_stack`'s).
pub type TargetImages<'a> = &'a mut dyn FnMut(usize, &[f64], &AngularGrid) -> Result<Vec<Rgb>>;

/// [`eye_problem`] with `targets` (one per fit state, on the eye's grid)
/// instead of the layered reference's retinal images.
pub fn eye_problem_with(
    dir: &Path,
    cal: &Calibration,
    eye: usize,
    o: &DecomposeOptions,
    targets: Option<Vec<Rgb>>,
) -> Result<EyeProblem> {
    let t0 = Instant::now();
    // A decomposed folder's targets are those of the render it came from.
    let source = crate::sim::stack::reference_dir(dir);
    let stack = load_eye(&source, cal, eye)?;
    let g = stack.grid;
    let pupil_m = o.pupil_mm * 1e-3;
    let states_d = fit_states(cal, o);
    let planes_d: Vec<f64> = stack.planes.iter().map(|p| p.diopters).collect();
    // The plan pads by the largest blur the problem meets (the layered
    // reference's slices too, where it makes the targets).
    let (targets, plan): (Images, _) = match targets {
        Some(t) => {
            if t.len() != states_d.len()
                || t.iter().any(|i| (i.width, i.height) != (g.width, g.height))
            {
                anyhow::bail!(
                    "the targets are not one image per fit state on the eye's {} x {} grid",
                    g.width,
                    g.height
                );
            }
            let plan = plan_padded(
                &g,
                max_blur_px(&g, pupil_m, &planes_d, &states_d),
                o.on.padding(),
            );
            (t.iter().map(|i| Channels::Rgb.split(&i.px)).collect(), plan)
        }
        None => {
            let reference = load_reference(&source, cal, eye, &stack)?;
            let sl = slices(&reference.depth_d, o.max_slices);
            let plan = match o.depth_range_d {
                Some(range) => range_plan(&g, pupil_m, &planes_d, &states_d, range, o.on),
                None => sl.plan_with(&g, pupil_m, &planes_d, &states_d, o.on.padding()),
            };
            let sref = reference.spectral(&sl, &g, plan.clone(), Channels::Rgb);
            // The targets through the fit's eye: each slice's wave OTF.
            let tables = match &o.eye {
                None => None,
                Some(w) => {
                    let pairs: Vec<(f64, f64)> = sl
                        .diopters
                        .iter()
                        .flat_map(|&d| states_d.iter().map(move |&a| (d, a)))
                        .collect();
                    Some(OtfTables::build(&plan, &g, w, &pairs)?)
                }
            };
            let t = states_d
                .iter()
                .map(|&a| sref.retinal_with(pupil_m, a, tables.as_ref()))
                .collect();
            (t, plan)
        }
    };
    let mut start = Vec::new();
    let mut layer_sizes = Vec::new();
    for p in &cal.planes {
        let img = read_png_linear(&layer_path(dir, eye, &p.name, false))?;
        start.push(Channels::Rgb.split(&img.px));
        layer_sizes.push([img.width, img.height]);
    }
    let op = operator(cal, eye, g, plan, o, &layer_sizes)?;
    let bounds = bounds(cal);
    let setup_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t1 = Instant::now();
    let (start, start_from) = match (o.method, o.on) {
        // The GPU solve chooses its own start (src/decompose/gpu.rs).
        (Method::Fista, _) | (_, Processor::Gpu) => (start, Start::Render),
        (Method::ClosedForm, Processor::Cpu) => {
            // The better of the two by the objective: so the solver never
            // ends worse than the render's own layers.
            let cf = super::closed_form::closed_form(&op, &targets, &start, &bounds);
            let err = |x: &Images| super::mse(&op.forward(x), &targets, &op.weights);
            match err(&cf) <= err(&start) {
                true => (cf, Start::ClosedForm),
                false => (start, Start::Render),
            }
        }
    };
    Ok(EyeProblem {
        eye,
        op,
        targets,
        start,
        start_from,
        bounds,
        layer_sizes,
        setup_ms,
        start_ms: t1.elapsed().as_secs_f64() * 1e3,
    })
}

/// What an eye's solve started from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// The render's (tent) layers.
    Render,
    /// The per-frequency closed form.
    ClosedForm,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct EyeReport {
    pub eye: String,
    pub grid: [usize; 2],
    pub setup_ms: f64,
    pub start_from: Start,
    pub start_ms: f64,
    pub lipschitz_bound: f64,
    pub iterations: Vec<Iteration>,
    pub solve_ms: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct DecomposeReport {
    pub from: String,
    pub states_d: Vec<f64>,
    pub pupil_mm: f64,
    pub bounds: Vec<f32>,
    pub method: &'static str,
    /// The optics of the fit's transfer functions and targets: `geometric`
    /// (the disc) or `wave`.
    pub fit_optics: &'static str,
    /// The fit's eye (`geometric`, `ideal`) and what its optics include.
    pub eye: String,
    pub effects: Vec<String>,
    pub on: Processor,
    pub eyes: Vec<EyeReport>,
    pub total_ms: f64,
    pub ms_per_iteration: f64,
}

/// Decomposes both eyes of `dir`; returns the layers ([eye][plane] as RGB
/// channels with their sizes) and the report.
pub fn decompose_dir(
    dir: &Path,
    cal: &Calibration,
    o: &DecomposeOptions,
    progress: impl FnMut(usize, &Iteration),
) -> Result<(Vec<(Images, Vec<[usize; 2]>)>, DecomposeReport)> {
    decompose_dir_to(dir, cal, o, None, None, progress)
}

/// [`decompose_dir`] fitting `targets` where given (see [`TargetImages`]),
/// on `device` where it runs on the GPU (None: a device of its own).
pub fn decompose_dir_to(
    dir: &Path,
    cal: &Calibration,
    o: &DecomposeOptions,
    mut targets: Option<TargetImages<'_>>,
    device: Option<&std::sync::Arc<crate::gpu::Device>>,
    mut progress: impl FnMut(usize, &Iteration),
) -> Result<(Vec<(Images, Vec<[usize; 2]>)>, DecomposeReport)> {
    check(dir, cal, o)?;
    let t0 = Instant::now();
    let mut layers = Vec::new();
    let mut eyes = Vec::new();
    let pupil_targets = targets.is_some();
    use crate::gpu::context::{ContextOptions, GpuContext};
    let own = match (o.on, device) {
        (Processor::Gpu, None) => Some(GpuContext::new(&ContextOptions::from_env(None))?),
        _ => None,
    };
    let gpu = match o.on {
        Processor::Cpu => None,
        Processor::Gpu => own.as_ref().map(|c| &c.device).or(device),
    };
    for eye in 0..EYE_NAMES.len() {
        let given = match targets.as_mut() {
            Some(f) => Some(f(
                eye,
                &fit_states(cal, o),
                &crate::sim::eye_stack::eye_grid(cal, eye),
            )?),
            None => None,
        };
        let mut p = eye_problem_with(dir, cal, eye, o, given)?;
        let t1 = Instant::now();
        let (x, history) = match &gpu {
            None => solve(
                &p.op,
                &p.targets,
                p.start.clone(),
                &p.bounds,
                o.iterations,
                |r, _| progress(eye, r),
            ),
            Some(device) => {
                let g = super::gpu::solve(
                    device,
                    &p.op,
                    &p.targets,
                    &p.start,
                    &p.bounds,
                    o.method == Method::ClosedForm,
                    o.iterations,
                )?;
                if g.history.length > 0.0 {
                    p.start_from = Start::ClosedForm;
                }
                // One submission: each iteration's time is the mean.
                let ms = g.solve_ms / (o.iterations + 1) as f64;
                let records: Vec<Iteration> = g
                    .history
                    .objective
                    .iter()
                    .zip(&g.history.accepted)
                    .enumerate()
                    .map(|(k, (&f, &accepted))| Iteration {
                        iteration: k,
                        mse: f as f64,
                        psnr_db: super::psnr(f as f64),
                        accepted,
                        ms,
                        total_ms: ms * (k + 1) as f64,
                    })
                    .collect();
                records.iter().for_each(|r| progress(eye, r));
                for (name, ms) in &g.gpu_ms {
                    log::info!("{} eye: GPU {name}: {ms:.1} ms", EYE_NAMES[eye]);
                }
                p.start_ms += g.setup_ms;
                (g.layers, records)
            }
        };
        eyes.push(EyeReport {
            eye: EYE_NAMES[eye].to_string(),
            grid: [p.op.grid.width, p.op.grid.height],
            setup_ms: p.setup_ms,
            start_from: p.start_from,
            start_ms: p.start_ms,
            lipschitz_bound: p.op.lipschitz(),
            iterations: history,
            solve_ms: t1.elapsed().as_secs_f64() * 1e3,
        });
        layers.push((x, p.layer_sizes));
    }
    if let Some(ctx) = &own {
        ctx.check_validation()?;
    }
    let total_ms = t0.elapsed().as_secs_f64() * 1e3;
    let iters: usize = eyes.iter().map(|e| e.iterations.len() - 1).sum();
    let solve: f64 = eyes
        .iter()
        .map(|e| e.iterations.iter().skip(1).map(|i| i.ms).sum::<f64>())
        .sum();
    Ok((
        layers,
        DecomposeReport {
            from: dir.display().to_string(),
            states_d: fit_states(cal, o),
            pupil_mm: o.pupil_mm,
            bounds: bounds(cal),
            method: match (o.method, pupil_targets) {
                (Method::Fista, true) => "monotone FISTA (projected gradient with momentum), step 1/L, from the render's layers; targets: the given retinal images (the pupil-sampled reference)",
                (Method::Fista, false) => "monotone FISTA (projected gradient with momentum), step 1/L, from the render's layers; targets: the depth-aware reference (frequency engine, RGB)",
                (Method::ClosedForm, true) => "the per-frequency closed form (or the render's layers, whichever fits better: start_from), then monotone FISTA, step 1/L; targets: the given retinal images (the pupil-sampled reference)",
                (Method::ClosedForm, false) => "the per-frequency closed form (or the render's layers, whichever fits better: start_from), then monotone FISTA, step 1/L; targets: the depth-aware reference (frequency engine, RGB)",
            },
            fit_optics: o.fit_optics(),
            eye: o.eye_name(),
            effects: o.effects(),
            on: o.on,
            eyes,
            total_ms,
            ms_per_iteration: solve / iters.max(1) as f64,
        },
    ))
}

/// A layer's channels as a 16-bit linear PNG.
pub fn layer_png(ch: &[Vec<f32>], w: usize, h: usize) -> Result<Vec<u8>> {
    let mut rgb = Vec::with_capacity(w * h * 3);
    for i in 0..w * h {
        for c in ch.iter().take(3) {
            rgb.push((c[i].clamp(0.0, 1.0) * 65535.0).round() as u16);
        }
    }
    png_rgb16(w as u32, h as u32, &rgb)
}

/// Writes the render-shaped folder: all or nothing.
pub fn write_dir(
    out: &Path,
    from: &Path,
    cal: &Calibration,
    layers: &[(Images, Vec<[usize; 2]>)],
    report: &DecomposeReport,
) -> Result<()> {
    let mut set = OutputSet::new(out)?;
    for (eye, (x, sizes)) in layers.iter().enumerate() {
        for (pi, p) in cal.planes.iter().enumerate() {
            let [w, h] = sizes[pi];
            let name = format!("layers/{}-{}.png", EYE_NAMES[eye], p.name);
            set.add(&name, layer_png(&x[pi], w, h)?);
            // The render decomposed, whose layers' sum is the scene's
            // radiance: the reference `simulate stack` scores against.
            for depth in [false, true] {
                let src = layer_path(from, eye, &p.name, depth);
                let bytes = std::fs::read(&src)
                    .with_context(|| format!("{}: cannot read", src.display()))?;
                let rel = src.strip_prefix(from).unwrap_or(&src).to_path_buf();
                set.add(
                    &format!("{}/{}", crate::sim::stack::REFERENCE_SUBDIR, rel.display()),
                    bytes,
                );
            }
            let depth = layer_path(from, eye, &p.name, true);
            let bytes = std::fs::read(&depth)
                .with_context(|| format!("{}: cannot read", depth.display()))?;
            set.add(
                &format!("layers/{}-{}-depth.png", EYE_NAMES[eye], p.name),
                bytes,
            );
        }
    }
    let tpath = from.join("timing.json");
    let text = std::fs::read_to_string(&tpath)
        .with_context(|| format!("{}: cannot read", tpath.display()))?;
    let mut timing: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", tpath.display()))?;
    timing["rendered_filter"] = timing["filter"].clone();
    timing["filter"] = serde_json::Value::String("optimal".into());
    timing["decomposed_from"] = serde_json::Value::String(from.display().to_string());
    set.add("timing.json", serde_json::to_vec_pretty(&timing)?);
    set.add("decompose.json", serde_json::to_vec_pretty(report)?);
    set.commit()
}

/// Puts decomposed layers ([eye][plane] channels, as [`decompose_dir`]
/// returns them) into a render's layers, rounded as the 16-bit layer PNGs
/// store them, so that the display presents exactly the layers written;
/// alpha (coverage) is the render's own.
pub fn install_layers(
    rendered: &mut crate::render::headless::Rendered,
    layers: &[(Images, Vec<[usize; 2]>)],
    planes: usize,
) {
    let q = |v: f32| (v.clamp(0.0, 1.0) * 65535.0).round() / 65535.0;
    for (l, size) in rendered.layer_sizes.clone().iter().enumerate() {
        let x = &layers[l / planes].0[l % planes];
        let w = size[0] as usize;
        for y in 0..size[1] {
            for xx in 0..size[0] {
                let i = y as usize * w + xx as usize;
                let t = rendered.layers.get(l, xx, y);
                rendered
                    .layers
                    .set(l, xx, y, [q(x[0][i]), q(x[1][i]), q(x[2][i]), t[3]]);
            }
        }
    }
}
