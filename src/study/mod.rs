//! `dioptra study`: what accuracy costs in time. Every configuration of the
//! grid ([`grid`]) is rendered on every scene, timed and scored in one run:
//!
//! - **cost**: GPU ms per frame (scene + filter + present, median over the
//!   timed frames after warm-up, from timestamps: the same timer as
//!   `bench filter`, [`crate::bench::filter::timed_frames`]) and the CPU ms
//!   of any CPU stage (the decomposition);
//! - **accuracy** per eye: focal-stack PSNR and SSIM against the depth-aware
//!   layered reference (`crate::sim::stack`, the code `simulate stack`
//!   runs, on the render written as `simulate stack` reads it), mean and
//!   worst over the accommodation states; the apparent focal distance's
//!   error ([`atf`]); the output encoding's intensity error ([`intensity`]).
//!
//! Each render goes through a folder under the system's temporary folder
//! (removed at the end), so the scores are exactly those `simulate stack`
//! gives that folder.

pub mod atf;
pub mod grid;
pub mod intensity;
pub mod merge;
pub mod plot;
pub mod report;
pub mod shard;

use crate::bench::filter::timed_frames;
use crate::calibration::{Calibration, EYE_NAMES};
use crate::decompose::problem::{
    fit_states, install_layers, write_dir, DecomposeOptions, DecomposeReport, EyeReport,
};
use crate::gpu::context::{ContextOptions, GpuContext};
use crate::render::headless::{read_back, write_outputs, Rendered};
use crate::render::renderer::{FrameTimes, RenderOptions, Renderer};
use crate::scene::Scene;
use crate::sim::stack::{run_stack_with, StackOptions};
use anyhow::{Context, Result};
use atf::GratingTarget;
use grid::{Config, StudyFilter};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Spatial frequencies of the apparent-focus error (cycles per degree).
pub const ATF_CPDS: [f64; 3] = [2.0, 4.0, 8.0];

/// What the accuracy figures are measured against.
pub const REFERENCE: &str = "layered depth-aware reference (src/sim/stack.rs: the native tent render's layers at their depth PNGs' depths, blurred per depth slice and composited; attenuates rather than reconstructs light behind a near edge)";
pub const PUPIL_REFERENCE: &str = "pupil-sampled exact reference (src/sim/pupil_reference.rs: the scene rendered from K points over the pupil through each state's focus plane, averaged on the GPU; scores leave out a border as wide as the largest blur radius)";

/// One scene of the study.
pub struct StudyScene {
    pub spec: String,
    pub scene: Scene,
    pub grating: Option<GratingTarget>,
}

impl StudyScene {
    pub fn load(spec: &str) -> Result<Self> {
        Ok(StudyScene {
            spec: spec.to_string(),
            scene: crate::scene::load_scene(spec)?,
            grating: GratingTarget::of_spec(spec)?,
        })
    }
}

/// The scenes of the full study: continuous depth, depth edges, gratings
/// between the far and mid planes (2.2 D: 0.33 D from each), a real model.
pub const FULL_SCENES: [&str; 6] = [
    "builtin:ramp",
    "builtin:occlusion",
    "builtin:grating?cpd=2&diopters=2.2",
    "builtin:grating?cpd=4&diopters=2.2",
    "builtin:grating?cpd=8&diopters=2.2",
    "tests/data/obj/utah_teapot.obj",
];
pub const QUICK_SCENES: [&str; 3] = [
    "builtin:ramp",
    "builtin:occlusion",
    "builtin:grating?cpd=4&diopters=2.2",
];

#[derive(Clone, Debug)]
pub struct StudyOptions {
    pub grid: Vec<Config>,
    pub states: usize,
    pub pupil_mm: f64,
    pub warmup: usize,
    pub frames: usize,
    pub progress: bool,
    pub device: Option<String>,
    /// Score (and fit the decomposition) against the pupil-sampled exact
    /// reference instead of the layered one.
    pub pupil_reference: bool,
    /// Pupil points per state for it (default: by the blur rule).
    pub pupil_samples: Option<usize>,
    /// Run only this part of the grid (`shard`).
    pub shard: Option<shard::Shard>,
    /// Time the optimal rows' decomposition inside the frame on the GPU
    /// (None: where the device is not a CPU device).
    pub optimal_gpu: Option<bool>,
    /// The eye the scores are for (`crate::sim::eye_optics`).
    pub eye: crate::sim::eye_optics::EyeOptics,
}

/// One eye's scores.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct EyeScores {
    pub eye: String,
    pub psnr_mean_db: f64,
    pub psnr_worst_db: f64,
    pub ssim_mean: f64,
    pub ssim_worst: f64,
    /// The CSF-weighted error (`crate::sim::csf_error`), mean and worst
    /// (largest) over the states.
    #[serde(default)]
    pub csf_error_mean: f64,
    #[serde(default)]
    pub csf_error_worst: f64,
    pub intensity: intensity::IntensityError,
    /// Measured apparent distance of the grating (D), grating scenes only.
    pub grating_apparent_d: Option<f64>,
    pub states_d: Vec<f64>,
    pub psnr_db: Vec<f64>,
}

/// One configuration on one scene.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Row {
    /// Its group (scene x plane set) in the unsharded run's order (`shard`).
    pub group: usize,
    /// The shard that measured it (its costs are that machine's), if sharded.
    pub shard: Option<shard::Shard>,
    pub scene: String,
    pub config: String,
    pub filter: String,
    pub planes: String,
    pub planes_d: Vec<f64>,
    pub output: String,
    pub bits: u32,
    /// Medians over the timed frames (ms); for the decomposition, those of
    /// the tent render its layers came from (the same passes run).
    pub scene_ms: f64,
    pub filter_ms: f64,
    pub present_ms: f64,
    pub gpu_ms: f64,
    pub frame_over_scene: f64,
    /// Lowest and highest per-frame GPU ms (scene + filter + present).
    pub gpu_ms_range: [f64; 2],
    /// The decomposition's CPU time, both eyes (setup + iterations).
    pub cpu_ms: f64,
    /// The same decomposition inside the frame, its GPU time (median of
    /// the timed frames; `src/render/optimal_stage.rs`), where measured.
    #[serde(default)]
    pub decompose_gpu_ms: Option<f64>,
    pub psnr_mean_db: f64,
    pub psnr_worst_db: f64,
    pub ssim_mean: f64,
    pub ssim_worst: f64,
    /// The CSF-weighted error, mean of the eyes' means and the worst
    /// (largest) over eyes and states.
    #[serde(default)]
    pub csf_error_mean: f64,
    #[serde(default)]
    pub csf_error_worst: f64,
    /// The decomposition's own objective over its fit states (RGB PSNR, dB),
    /// mean of the eyes.
    pub fit_psnr_db: Option<f64>,
    /// Worst |apparent - real| (D) over the scene's depths at ATF_CPDS
    /// (analytic; None where the filter has no per-depth weights): against
    /// where the study's eye focuses a real object at that depth
    /// (`EyeOptics::real_object_d`: the depth itself for a symmetric eye).
    pub atf_error_d: Vec<Option<f64>>,
    /// The depths the ATF error is the worst over (D).
    pub depths_d: Vec<f64>,
    /// Measured on a grating scene: worst over eyes of apparent - real (D).
    pub grating_error_d: Option<f64>,
    pub intensity_rms: f64,
    pub intensity_max: f64,
    pub eyes: Vec<EyeScores>,
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct StudyReport {
    /// What decides the rows: parts merge only where it is equal.
    pub grid: shard::GridKey,
    /// This run's part of the grid; None for a whole run or a merged one.
    pub shard: Option<shard::Shard>,
    /// A merged run's parts, each with the machine its costs come from.
    pub parts: Vec<shard::Part>,
    /// The base calibration's planes (D), for the ATF plot.
    pub calibration_planes_d: Vec<f64>,
    pub device: String,
    pub api_version: String,
    pub machine: String,
    pub reference: String,
    /// The pupil-sampled references' cost (ms, all scenes and eyes).
    pub pupil_reference_ms: f64,
    pub pupil_mm: f64,
    pub states: usize,
    pub warmup: usize,
    pub frames: usize,
    pub configurations: usize,
    pub scenes: Vec<String>,
    pub total_s: f64,
    /// The scoring eye's optics (`geometric`, `wave`: `crate::sim::eye_optics`), its name and
    /// what it includes; the decomposition fits with `fit_optics` (the
    /// scoring eye's, but for an aberrated eye: `EyeOptics::fit_optics`).
    #[serde(default)]
    pub optics: String,
    #[serde(default)]
    pub eye: String,
    #[serde(default)]
    pub eye_effects: Vec<String>,
    #[serde(default)]
    pub fit_optics: String,
    /// `atf.png`'s analytic curves, for the eye above.
    #[serde(default)]
    pub atf_curves: Vec<crate::sim::atf_curves::AtfCurve>,
    pub rows: Vec<Row>,
}

/// A folder under the system's temporary folder, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Result<Self> {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let p = std::env::temp_dir().join(format!("dioptra-study-{}-{nanos}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).with_context(|| format!("{}: cannot create", p.display()))?;
        Ok(Scratch(p))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The scene's depths (D) for the ATF error, one list for every
/// configuration of the scene: the depth slices of the reference render
/// (`dir`, both eyes; `crate::sim::stack::slices`), without "no surface"
/// (0 D, what the depth PNGs store where nothing was drawn).
fn scene_depths(dir: &Path, cal: &Calibration) -> Result<Vec<f64>> {
    let mut d = Vec::new();
    for eye in 0..EYE_NAMES.len() {
        let stack = crate::sim::eye_stack::load_eye(dir, cal, eye)?;
        let r = crate::sim::stack::load_reference(dir, cal, eye, &stack)?;
        let o = StackOptions::default();
        d.extend(crate::sim::stack::slices(&r.depth_d, o.max_slices).diopters);
    }
    d.retain(|&x| x >= 0.01);
    d.sort_by(|a, b| a.total_cmp(b));
    d.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    Ok(d)
}

fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{} cores ({})", cores, std::env::consts::ARCH)
}

struct Timing {
    scene_ms: f64,
    filter_ms: f64,
    present_ms: f64,
    gpu_ms: f64,
    range: [f64; 2],
}

fn timing(times: &[FrameTimes]) -> Timing {
    let med = |f: fn(&FrameTimes) -> f64| crate::stats::median(times.iter().map(f));
    let per_frame: Vec<f64> = times
        .iter()
        .map(|t| t.scene_ms + t.filter_ms + t.present_ms)
        .collect();
    Timing {
        scene_ms: med(|t| t.scene_ms),
        filter_ms: med(|t| t.filter_ms),
        present_ms: med(|t| t.present_ms),
        gpu_ms: crate::stats::median(per_frame.iter().copied()),
        range: [
            per_frame.iter().cloned().fold(f64::INFINITY, f64::min),
            per_frame.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        ],
    }
}

/// Everything measured on one render folder.
struct Scored {
    eyes: Vec<EyeScores>,
}

/// The render every configuration on one plane set is scored against.
struct Reference<'a> {
    dir: &'a Path,
    cal: &'a Calibration,
    /// Per eye, with `--reference pupil`: the scoring states' images.
    pupil: &'a [crate::sim::pupil_reference::PupilStack],
}

fn score(
    dir: &Path,
    cal: &Calibration,
    rendered: &Rendered,
    scene: &StudyScene,
    reference: &Reference,
    o: &StudyOptions,
) -> Result<Scored> {
    let so = StackOptions {
        states: o.states,
        pupil_mm: o.pupil_mm,
        ..StackOptions::default()
    };
    let errors = intensity::intensity_errors(cal, &rendered.layers, &rendered.display);
    let mut eyes = Vec::new();
    for (eye, name) in EYE_NAMES.iter().enumerate() {
        let r = run_stack_with(
            dir,
            cal,
            eye,
            &so,
            Some((reference.dir, reference.cal)),
            reference.pupil.get(eye),
            o.eye.wave(),
        )?;
        let psnr: Vec<f64> = r.states.iter().map(|s| s.psnr_db).collect();
        let ssim: Vec<f64> = r.states.iter().map(|s| s.ssim).collect();
        let csf: Vec<f64> = r.states.iter().map(|s| s.csf_error).collect();
        let n = psnr.len().max(1) as f64;
        let grating_apparent_d = match &scene.grating {
            Some(g) => Some(atf::measured_apparent_d(
                dir, cal, eye, o.pupil_mm, g, &o.eye,
            )?),
            None => None,
        };
        eyes.push(EyeScores {
            eye: name.to_string(),
            psnr_mean_db: psnr.iter().sum::<f64>() / n,
            psnr_worst_db: psnr.iter().cloned().fold(f64::INFINITY, f64::min),
            ssim_mean: ssim.iter().sum::<f64>() / n,
            ssim_worst: ssim.iter().cloned().fold(f64::INFINITY, f64::min),
            csf_error_mean: csf.iter().sum::<f64>() / n,
            csf_error_worst: csf.iter().cloned().fold(0.0, f64::max),
            intensity: errors[eye],
            grating_apparent_d,
            states_d: r.states.iter().map(|s| s.accommodation_d).collect(),
            psnr_db: psnr,
        });
    }
    Ok(Scored { eyes })
}

#[allow(clippy::too_many_arguments)]
fn row(
    scene: &StudyScene,
    cfg: &Config,
    cal: &Calibration,
    t: &Timing,
    cpu_ms: f64,
    fit_psnr_db: Option<f64>,
    s: &Scored,
    depths_d: &[f64],
    o: &StudyOptions,
) -> Result<Row> {
    let stack = cal.plane_stack();
    let atf_error_d = ATF_CPDS
        .iter()
        .map(|&cpd| match cfg.filter {
            StudyFilter::Optimal(_) => Ok(None),
            f => atf::analytic_worst(&stack, f.rendered(), o.pupil_mm, cpd, depths_d, &o.eye)
                .map(|(e, _)| Some(e.abs())),
        })
        .collect::<Result<Vec<_>>>()?;
    let grating_error_d = match scene.grating.as_ref() {
        Some(g) => {
            let real = o.eye.real_object_d(o.pupil_mm, g.cpd, g.diopters)?;
            s.eyes
                .iter()
                .filter_map(|e| e.grating_apparent_d.map(|a| a - real))
                .max_by(|a, b| a.abs().total_cmp(&b.abs()))
        }
        None => None,
    };
    let worst = |f: fn(&EyeScores) -> f64| s.eyes.iter().map(f).fold(f64::INFINITY, f64::min);
    let mean = |f: fn(&EyeScores) -> f64| s.eyes.iter().map(f).sum::<f64>() / s.eyes.len() as f64;
    Ok(Row {
        // Set by `run`, which knows the group and the shard.
        group: 0,
        shard: None,
        scene: scene.spec.clone(),
        config: cfg.label(),
        filter: cfg.filter.to_string(),
        planes: cfg.planes.to_string(),
        planes_d: cal.planes.iter().map(|p| p.diopters()).collect(),
        output: cfg.output.to_string(),
        bits: cfg.output.bits(),
        scene_ms: t.scene_ms,
        filter_ms: t.filter_ms,
        present_ms: t.present_ms,
        gpu_ms: t.gpu_ms,
        frame_over_scene: t.gpu_ms / t.scene_ms.max(1e-9),
        gpu_ms_range: t.range,
        cpu_ms,
        decompose_gpu_ms: None,
        psnr_mean_db: mean(|e| e.psnr_mean_db),
        psnr_worst_db: worst(|e| e.psnr_worst_db),
        ssim_mean: mean(|e| e.ssim_mean),
        ssim_worst: worst(|e| e.ssim_worst),
        csf_error_mean: mean(|e| e.csf_error_mean),
        csf_error_worst: s.eyes.iter().map(|e| e.csf_error_worst).fold(0.0, f64::max),
        fit_psnr_db,
        atf_error_d,
        depths_d: depths_d.to_vec(),
        grating_error_d,
        intensity_rms: s.eyes.iter().map(|e| e.intensity.rms).fold(0.0, f64::max),
        intensity_max: s.eyes.iter().map(|e| e.intensity.max).fold(0.0, f64::max),
        eyes: s.eyes.clone(),
    })
}

fn options(cfg: &Config) -> RenderOptions {
    // The defaults are the study's: fused, rgba16f layers, fragment present.
    RenderOptions {
        filter: Some(cfg.filter.rendered()),
        ..RenderOptions::default()
    }
}

/// The decomposition from the tent render in `dir`, kept after each of
/// `counts` iterations, then presented and scored like any configuration.
#[allow(clippy::too_many_arguments)]
fn optimal_rows(
    dir: &Path,
    scratch: &Path,
    r: &mut Renderer,
    rendered: &Rendered,
    cal: &Calibration,
    tent: &Config,
    counts: &[usize],
    t: &Timing,
    scene: &StudyScene,
    reference: &Reference,
    depths_d: &[f64],
    o: &StudyOptions,
    bar: &ProgressBar,
) -> Result<Vec<Row>> {
    let max = counts.iter().copied().max().unwrap_or(0);
    let d = DecomposeOptions {
        iterations: max,
        pupil_mm: o.pupil_mm,
        eye: o.eye.fit_eye().map(|w| std::sync::Arc::new(w.clone())),
        ..DecomposeOptions::default()
    };
    // Per eye: (setup ms, layer sizes, [(iterations, layers, history)]).
    let mut eyes = Vec::new();
    for eye in 0..EYE_NAMES.len() {
        bar.set_message(format!(
            "{}: decomposing, {} eye",
            scene.spec, EYE_NAMES[eye]
        ));
        // Against the pupil reference the fit's targets are its images at
        // the fit states (the scoring states include them when there are
        // 2k + 1 of the fit's k + 1; otherwise rendered for them).
        let targets = match reference.pupil.get(eye) {
            None => None,
            Some(ps) => {
                let fit = fit_states(cal, &d);
                let mut imgs = Vec::new();
                let mut missing = Vec::new();
                for &a in &fit {
                    match ps
                        .states
                        .iter()
                        .position(|s| (s.accommodation_d - a).abs() < 1e-9)
                    {
                        Some(i) => imgs.push(Some(ps.images[i].clone())),
                        None => {
                            imgs.push(None);
                            missing.push(a);
                        }
                    }
                }
                if !missing.is_empty() {
                    let extra = crate::sim::pupil_reference::pupil_reference_stack(
                        r.device(),
                        reference.cal,
                        &scene.scene,
                        eye,
                        &missing,
                        o.pupil_mm,
                        &ps.grid,
                        o.pupil_samples,
                    )?;
                    let mut it = extra.images.into_iter();
                    for img in imgs.iter_mut().filter(|i| i.is_none()) {
                        *img = it.next();
                    }
                }
                Some(imgs.into_iter().flatten().collect::<Vec<_>>())
            }
        };
        let p = crate::decompose::problem::eye_problem_with(dir, cal, eye, &d, targets)?;
        let mut history = Vec::new();
        let mut kept = Vec::new();
        let (_, _) = crate::decompose::solve(
            &p.op,
            &p.targets,
            p.start.clone(),
            &p.bounds,
            max,
            |rec, x| {
                history.push(rec.clone());
                if counts.contains(&rec.iteration) {
                    kept.push((rec.iteration, x.clone(), history.clone()));
                }
            },
        );
        eyes.push((
            (p.setup_ms, p.start_from, p.start_ms),
            p.layer_sizes.clone(),
            p.op.lipschitz(),
            p.op.grid,
            kept,
        ));
    }
    let mut rows = Vec::new();
    for &n in counts {
        let cfg = Config {
            filter: StudyFilter::Optimal(n),
            ..*tent
        };
        bar.set_message(format!("{}: {}", scene.spec, cfg.label()));
        let mut layers = Vec::new();
        let mut reports = Vec::new();
        let mut cpu_ms = 0.0;
        let mut fit = 0.0;
        for (eye, ((setup_ms, start_from, start_ms), sizes, lipschitz, g, kept)) in
            eyes.iter().enumerate()
        {
            let (_, x, history) = kept
                .iter()
                .find(|(k, _, _)| *k == n)
                .context("a kept iterate")?;
            let solve_ms = history.last().map_or(0.0, |h| h.total_ms);
            cpu_ms += setup_ms + start_ms + solve_ms;
            fit += history.last().map_or(0.0, |h| h.psnr_db) / EYE_NAMES.len() as f64;
            layers.push((x.clone(), sizes.clone()));
            reports.push(EyeReport {
                eye: EYE_NAMES[eye].to_string(),
                grid: [g.width, g.height],
                setup_ms: *setup_ms,
                start_from: *start_from,
                start_ms: *start_ms,
                lipschitz_bound: *lipschitz,
                iterations: history.clone(),
                solve_ms,
            });
        }
        let report = DecomposeReport {
            from: dir.display().to_string(),
            states_d: fit_states(cal, &d),
            pupil_mm: o.pupil_mm,
            bounds: crate::decompose::problem::bounds(cal),
            method: "the closed form or the render's layers (start_from), then monotone FISTA: the iterate after the given count of one run",
            fit_optics: d.fit_optics(),
            eye: d.eye_name(),
            effects: d.effects(),
            on: d.on,
            eyes: reports,
            total_ms: cpu_ms,
            ms_per_iteration: 0.0,
        };
        let out = scratch.join(format!("optimal-{n}"));
        write_dir(&out, dir, cal, &layers, &report)?;
        let mut shown = Rendered {
            layers: rendered.layers.clone(),
            depth: rendered.depth.clone(),
            display: Vec::new(),
            layer_sizes: rendered.layer_sizes.clone(),
            times: Vec::new(),
            device_name: rendered.device_name.clone(),
            api_version: rendered.api_version.clone(),
            validation_errors: 0,
        };
        install_layers(&mut shown, &layers, cal.planes.len());
        r.present_layers(&shown.layers)?;
        shown.display = r.read_display()?;
        let s = score(&out, cal, &shown, scene, reference, o)?;
        let mut row = row(scene, &cfg, cal, t, cpu_ms, Some(fit), &s, depths_d, o)?;
        let on_gpu = o
            .optimal_gpu
            .unwrap_or(r.device().info().device_type != ash::vk::PhysicalDeviceType::CPU);
        if on_gpu {
            bar.set_message(format!("{}: {} inside the frame", scene.spec, cfg.label()));
            row.decompose_gpu_ms = Some(frame_decompose_ms(r, cal, &scene.scene, n, o)?);
        }
        rows.push(row);
        bar.inc(1);
    }
    Ok(rows)
}

/// The GPU time of `n` iterations of the decomposition inside the frame
/// (after the warm-up, the median of at most 3 timed frames: on lavapipe a
/// frame takes seconds), with the study's pupil.
fn frame_decompose_ms(
    r: &Renderer,
    cal: &Calibration,
    scene: &crate::scene::Scene,
    n: usize,
    o: &StudyOptions,
) -> Result<f64> {
    let mut d = crate::decompose::frame::frame_options(cal, n);
    d.pupil_mm = o.pupil_mm;
    let mut g = crate::decompose::frame::renderer(r.device(), cal, scene, r.options, &d)?;
    for _ in 0..o.warmup.min(1) {
        g.frame()?;
    }
    let times = (0..o.frames.clamp(1, 3))
        .map(|_| g.frame().map(|t| t.decompose_ms))
        .collect::<Result<Vec<_>>>()?;
    Ok(crate::stats::median(times.into_iter()))
}

/// Runs the study: every configuration of `o.grid` on every scene.
pub fn run(scenes: &[StudyScene], base: &Calibration, o: &StudyOptions) -> Result<StudyReport> {
    anyhow::ensure!(!o.grid.is_empty(), "the grid is empty");
    anyhow::ensure!(!scenes.is_empty(), "--scenes: no scene given");
    anyhow::ensure!(o.frames >= 1, "--frames must be at least 1");
    anyhow::ensure!(o.states >= 1, "--states must be at least 1");
    let start = Instant::now();
    let ctx = GpuContext::new(&ContextOptions::from_env(o.device.clone()))?;
    let device: Arc<crate::gpu::Device> = ctx.device.clone();
    let scratch = Scratch::new()?;
    let mut plane_sets: Vec<grid::PlaneSet> = Vec::new();
    for c in &o.grid {
        if !plane_sets.contains(&c.planes) {
            plane_sets.push(c.planes);
        }
    }
    // Groups (scene x plane set) in order; a shard takes some of them.
    let takes = |g: usize| o.shard.is_none_or(|s| s.takes(g));
    let total = (0..scenes.len() * plane_sets.len())
        .filter(|&g| takes(g))
        .map(|g| {
            let planes = plane_sets[g % plane_sets.len()];
            o.grid.iter().filter(|c| c.planes == planes).count()
        })
        .sum::<usize>() as u64;
    let bar = if o.progress {
        ProgressBar::new(total)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} rows (left {eta}) {msg}",
        )
        .expect("a valid template"),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(250));
    let optimal: Vec<usize> = o
        .grid
        .iter()
        .filter_map(|c| match c.filter {
            StudyFilter::Optimal(n) => Some(n),
            _ => None,
        })
        .collect();
    // The decomposition starts from the tent render of the optimal rows'
    // planes and output (one axis at a time: the baseline's).
    let optimal_base = o
        .grid
        .iter()
        .find(|c| matches!(c.filter, StudyFilter::Optimal(_)))
        .map(|c| Config {
            filter: StudyFilter::TENT,
            ..*c
        });
    let mut rows = Vec::new();
    let mut pupil_ms = 0.0;
    for (si, scene) in scenes.iter().enumerate() {
        // From the scene's first reference render (rendered for them alone
        // where a shard does not take the scene's first group).
        let mut scene_d: Option<Vec<f64>> = None;
        let first_group = si * plane_sets.len();
        if !takes(first_group) && (1..plane_sets.len()).any(|p| takes(first_group + p)) {
            let cfg = Config::reference(plane_sets[0]);
            let cal = cfg.calibration(base);
            let what = || format!("{}: {} (for the scene's depths)", scene.spec, cfg.label());
            let mut r =
                Renderer::new(&device, &cal, &scene.scene, options(&cfg)).with_context(what)?;
            let times = timed_frames(&mut r, 0, 1, || {}).with_context(what)?;
            let rendered = read_back(&mut r, times).with_context(what)?;
            ctx.check_validation().with_context(what)?;
            let dir = scratch.0.join(format!("{si}-depths"));
            write_outputs(&dir, &cal, &scene.scene, &options(&cfg), &rendered)?;
            scene_d = Some(scene_depths(&dir, &cal).with_context(what)?);
            let _ = std::fs::remove_dir_all(&dir);
        }
        for (pi, &planes) in plane_sets.iter().enumerate() {
            let group = first_group + pi;
            if !takes(group) {
                continue;
            }
            let group_start = rows.len();
            // The reference first, then the grid's other configurations on
            // these planes (and the decomposition's tent, which may not be one).
            let reference = Config::reference(planes);
            let mut configs = vec![reference];
            configs.extend(
                o.grid
                    .iter()
                    .copied()
                    .filter(|c| c.planes == planes && c != &reference)
                    .filter(|c| !matches!(c.filter, StudyFilter::Optimal(_))),
            );
            if let Some(b) = optimal_base.filter(|b| b.planes == planes) {
                if !configs.contains(&b) {
                    configs.push(b);
                }
            }
            let ref_cal = reference.calibration(base);
            let mut pupil: Vec<crate::sim::pupil_reference::PupilStack> = Vec::new();
            let ref_dir = scratch.0.join(format!("{si}-reference-{planes}"));
            for cfg in &configs {
                bar.set_message(format!("{}: {}", scene.spec, cfg.label()));
                let cal = cfg.calibration(base);
                let what = || format!("{}: {}", scene.spec, cfg.label());
                let mut r =
                    Renderer::new(&device, &cal, &scene.scene, options(cfg)).with_context(what)?;
                let times = timed_frames(&mut r, o.warmup, o.frames, || {}).with_context(what)?;
                let rendered = read_back(&mut r, times).with_context(what)?;
                ctx.check_validation().with_context(what)?;
                let t = timing(&rendered.times);
                let dir = if cfg == &reference {
                    ref_dir.clone()
                } else {
                    scratch
                        .0
                        .join(format!("{si}-{}", cfg.label().replace(' ', "_")))
                };
                write_outputs(&dir, &cal, &scene.scene, &options(cfg), &rendered)?;
                if scene_d.is_none() {
                    scene_d = Some(scene_depths(&dir, &cal).with_context(what)?);
                }
                let depths = scene_d.as_deref().unwrap_or_default();
                if o.pupil_reference && cfg == &reference {
                    bar.set_message(format!("{}: the pupil-sampled reference", scene.spec));
                    pupil = (0..EYE_NAMES.len())
                        .map(|eye| {
                            let grid = crate::sim::eye_stack::eye_grid(&ref_cal, eye);
                            let planes_d: Vec<f64> =
                                ref_cal.planes.iter().map(|p| p.diopters()).collect();
                            let states = crate::sim::stack::accommodation_states(
                                &planes_d,
                                StackOptions::default().margin_d,
                                o.states,
                            );
                            crate::sim::pupil_reference::pupil_reference_stack(
                                &device,
                                &ref_cal,
                                &scene.scene,
                                eye,
                                &states,
                                o.pupil_mm,
                                &grid,
                                o.pupil_samples,
                            )
                        })
                        .collect::<Result<Vec<_>>>()
                        .with_context(what)?;
                    ctx.check_validation().with_context(what)?;
                    pupil_ms += pupil
                        .iter()
                        .map(|p| p.setup_ms + p.states.iter().map(|s| s.ms).sum::<f64>())
                        .sum::<f64>();
                }
                let against = Reference {
                    dir: &ref_dir,
                    cal: &ref_cal,
                    pupil: &pupil,
                };
                if o.grid.contains(cfg) {
                    let s = score(&dir, &cal, &rendered, scene, &against, o).with_context(what)?;
                    rows.push(row(scene, cfg, &cal, &t, 0.0, None, &s, depths, o)?);
                    bar.inc(1);
                }
                if Some(*cfg) == optimal_base {
                    rows.extend(
                        optimal_rows(
                            &dir, &scratch.0, &mut r, &rendered, &cal, cfg, &optimal, &t, scene,
                            &against, depths, o, &bar,
                        )
                        .with_context(what)?,
                    );
                    ctx.check_validation().with_context(what)?;
                }
                if dir != ref_dir {
                    let _ = std::fs::remove_dir_all(&dir);
                }
            }
            let _ = std::fs::remove_dir_all(&ref_dir);
            for r in &mut rows[group_start..] {
                r.group = group;
                r.shard = o.shard;
            }
        }
    }
    bar.finish_and_clear();
    let info = device.info();
    let total_s = start.elapsed().as_secs_f64();
    let parts = o
        .shard
        .map(|shard| shard::Part {
            shard,
            host: shard::host_name(),
            device: info.name.clone(),
            machine: machine(),
            total_s,
            rows: rows.len(),
        })
        .into_iter()
        .collect();
    let reference = if o.pupil_reference {
        PUPIL_REFERENCE
    } else {
        REFERENCE
    };
    // The rules the rows used (box and tent where they used none: the
    // optimal decomposition has no curve of its own).
    let mut rules: Vec<crate::optics::DepthFilter> = Vec::new();
    for f in rows.iter().filter_map(|x| x.filter.parse().ok()) {
        if !rules.contains(&f) {
            rules.push(f);
        }
    }
    if rules.is_empty() {
        rules = vec![
            crate::optics::DepthFilter::Box,
            crate::optics::DepthFilter::Tent,
        ];
    }
    let planes_d: Vec<f64> = base.planes.iter().map(|p| p.diopters()).collect();
    let atf_curves =
        crate::sim::atf_curves::curves(&planes_d, &rules, &ATF_CPDS, o.pupil_mm, &o.eye)?;
    Ok(StudyReport {
        grid: shard::GridKey {
            version: env!("CARGO_PKG_VERSION").to_string(),
            scenes: scenes.iter().map(|s| s.spec.clone()).collect(),
            configs: o.grid.iter().map(Config::label).collect(),
            states: o.states,
            pupil_mm: o.pupil_mm,
            frames: o.frames,
            warmup: o.warmup,
            reference: reference.to_string(),
            pupil_samples: o.pupil_samples,
            calibration: {
                // Not where it was read from: shards may read it elsewhere.
                let what = Calibration {
                    origin: String::new(),
                    ..base.clone()
                };
                format!("{} {}", base.name, shard::fingerprint(&format!("{what:?}")))
            },
            eye: shard::eye_key(&o.eye),
        },
        shard: o.shard,
        parts,
        calibration_planes_d: base.planes.iter().map(|p| p.diopters()).collect(),
        device: info.name.clone(),
        api_version: crate::gpu::version_string(info.api_version),
        machine: machine(),
        reference: reference.to_string(),
        pupil_reference_ms: pupil_ms,
        pupil_mm: o.pupil_mm,
        states: o.states,
        warmup: o.warmup,
        frames: o.frames,
        configurations: o.grid.len(),
        scenes: scenes.iter().map(|s| s.spec.clone()).collect(),
        total_s,
        optics: o.eye.optics().to_string(),
        eye: o.eye.name(),
        eye_effects: o.eye.effects(),
        fit_optics: o.eye.fit_optics().to_string(),
        atf_curves,
        rows,
    })
}
