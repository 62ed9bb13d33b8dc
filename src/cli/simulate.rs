//! `dioptra simulate ...`: what the eye receives from the display.

use super::eye_args::{wavelength, EyeChoice, OpticsArg, OpticsArgs};
use crate::optics::chromatic::Light;
use crate::optics::eye_model::EyeModel;
use crate::optics::{DepthFilter, PlaneStack};
use crate::render::output::write_file_atomic;
use crate::sim::blur::Choice;
use crate::sim::eye_optics::EyeOptics;
use crate::sim::eye_stack;
use crate::sim::otf::{self, geometric_effects, Eye, WeightedPlanes};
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
    /// Apparent against simulated focal distance over the planes' range, per
    /// rule, frequency and pupil, for one eye: curves.csv, curves.png and
    /// each curve's error (the 2011 comparison: docs/eye-comparison.md).
    AtfCurves(super::atf_curves::AtfCurvesArgs),
    /// Retinal image of one eye from a `dioptra render` output.
    Retina(RetinaArgs),
    /// Focal-stack accuracy: N accommodation states, display vs real-scene
    /// reference (PSNR, SSIM, contrast at 2/4/8/16 cpd), JSON and a plot.
    /// Box against tent: render the scene twice (--filter tent / box) and
    /// pass the box output as --compare-box.
    Stack(StackArgs),
}

#[derive(Args, Debug)]
pub struct StackArgs {
    /// A `dioptra render --out` folder (layers, depth PNGs, timing.json).
    #[arg(long)]
    pub from: PathBuf,
    /// A second render of the same scene (e.g. with --filter box), compared the same way.
    #[arg(long)]
    pub compare_box: Option<PathBuf>,
    /// More outputs of the same scene (another filter, a `dioptra decompose`
    /// output), scored the same way and printed side by side; repeatable.
    #[arg(long)]
    pub compare: Vec<PathBuf>,
    #[arg(long, default_value_t = 9)]
    pub states: usize,
    #[arg(long, value_enum, default_value = "left")]
    pub eye: EyeArg,
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub pupil_mm: f64,
    /// States span the planes' range widened by this much each side (D).
    #[arg(long, default_value_t = 0.3)]
    pub margin_d: f64,
    /// Most depth slices for the reference's depth-varying blur.
    #[arg(long, default_value_t = 12)]
    pub slices: usize,
    /// The render's calibration (default: the one its timing.json names).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Time each skipped convolution on the full grid (default: on a crop, scaled).
    #[arg(long)]
    pub measure_skips: bool,
    #[arg(long, value_enum, default_value = "frequency")]
    pub engine: EngineArg,
    /// What the display is scored against: `layered` (the render's layers,
    /// depth-sliced and blurred) or `pupil` (the scene rendered on the GPU
    /// from points over the pupil: exact geometric optics, occlusions too).
    #[arg(long, value_enum, default_value = "layered")]
    pub reference: ReferenceArg,
    /// Pupil points per state for `--reference pupil` (default: by the
    /// state's largest blur, one per pixel of the blur disc, at most 1024).
    #[arg(long)]
    pub pupil_samples: Option<usize>,
    /// The scene the render drew, for `--reference pupil` (default: the one
    /// its timing.json names).
    #[arg(long)]
    pub scene: Option<String>,
    /// The eye's optics model, as `simulate atf --eye` takes it: `ideal`
    /// (wave optics, no aberrations; the default, as `--optics wave`),
    /// `geometric` (the blur disc, as `--optics geometric`), `typical` (Thibos et al. 2002's mean
    /// eye, up to 6 mm) or an eye file (`.toml`). Wave optics:
    /// each plane's (and reference slice's) transfer function is the eye's
    /// OTF on the frequency grid (docs/simulation.md).
    #[arg(long)]
    pub eye_model: Option<String>,
    #[command(flatten)]
    pub light: OpticsArgs,
    /// Folder for stack.json and stack.png (default: no files).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("stack").required(true).args(["calibration", "planes"])))]
pub struct AtfArgs {
    /// Also the focus that maximises the visual Strehl ratio of the
    /// displayed image (docs/defocus.md; about 0.3 s for the ideal eye, tens
    /// of seconds for white light or an eye file).
    #[arg(long)]
    pub vsotf: bool,
    /// Take the planes from this calibration file.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Plane distances in diopters, comma-separated, in any order.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub planes: Option<Vec<f64>>,
    /// Depth filter: tent, box or smoothstep[:N] (docs/depth-filter.md).
    #[arg(long, default_value = "tent")]
    pub filter: DepthFilter,
    /// Pupil diameter (mm).
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub pupil_mm: f64,
    /// Spatial frequency of the sinusoid (cycles per degree).
    #[arg(long, allow_negative_numbers = true)]
    pub cpd: f64,
    /// Dioptric distance the depth-filtered image simulates (1/m).
    #[arg(long, allow_negative_numbers = true)]
    pub target_d: f64,
    /// The eye: `ideal` (wave optics, no aberrations; the default),
    /// `geometric` (the blur disc; the default with --diffraction),
    /// `typical` (the mean higher-order aberrations of 200
    /// eyes, Thibos et al. 2002, pupils up to 6 mm) or an eye
    /// file (`.toml`: Zernike coefficients, pupil, wavelength, optional
    /// Stiles-Crawford). Aberrated eyes: the OTF along x, a vertical grating.
    #[arg(long)]
    pub eye: Option<String>,
    /// Include the diffraction-limited MTF of the pupil (scales contrast
    /// only; `--optics geometric` only, wave optics has it already).
    #[arg(long)]
    pub diffraction: bool,
    #[command(flatten)]
    pub light: OpticsArgs,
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

/// The optics engine: `frequency` (layers transformed once, the analytic
/// OTF per state) or `spatial` (disc kernels per plane and state, the
/// independent reference).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EngineArg {
    Spatial,
    Frequency,
}

impl EngineArg {
    pub fn engine(self) -> retina::Engine {
        match self {
            EngineArg::Spatial => retina::Engine::Spatial,
            EngineArg::Frequency => retina::Engine::Frequency,
        }
    }
}

/// The real-scene reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ReferenceArg {
    Layered,
    Pupil,
}

/// The pupil reference's inputs, checked before any work: the scene (from
/// `--scene` or the render's timing.json) and the sample count.
pub(crate) fn pupil_inputs(
    reference: ReferenceArg,
    samples: Option<usize>,
    scene: &Option<String>,
    dir: &Path,
) -> Result<Option<crate::scene::Scene>> {
    use crate::sim::pupil_reference::MAX_REQUESTED_SAMPLES;
    if reference != ReferenceArg::Pupil {
        if samples.is_some() {
            bail!("--pupil-samples: only with --reference pupil");
        }
        if scene.is_some() {
            bail!("--scene: only with --reference pupil");
        }
        return Ok(None);
    }
    if let Some(k) = samples {
        if !(1..=MAX_REQUESTED_SAMPLES).contains(&k) {
            bail!("--pupil-samples: must be 1 to {MAX_REQUESTED_SAMPLES}, got {k}");
        }
    }
    let spec = match scene {
        Some(s) => s.clone(),
        None => {
            let path = dir.join("timing.json");
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("{}: not JSON", path.display()))?;
            v["scene"]
                .as_str()
                .with_context(|| {
                    format!("{}: scene: no scene named (give --scene)", path.display())
                })?
                .to_string()
        }
    };
    let scene = crate::scene::load::load_scene(&spec).with_context(|| {
        format!("--scene: {spec} (the scene the render drew is needed for --reference pupil)")
    })?;
    Ok(Some(scene))
}

/// The pupil-sampled stack of `eye` at `states_d`, with validation checked.
fn pupil_stack(
    cal: &crate::calibration::Calibration,
    scene: &crate::scene::Scene,
    eye: usize,
    states_d: &[f64],
    pupil_mm: f64,
    samples: Option<usize>,
) -> Result<crate::sim::pupil_reference::PupilStack> {
    use crate::gpu::context::{ContextOptions, GpuContext};
    let ctx = GpuContext::new(&ContextOptions::from_env(None))?;
    let grid = eye_stack::eye_grid(cal, eye);
    let stack = crate::sim::pupil_reference::pupil_reference_stack(
        &ctx.device,
        cal,
        scene,
        eye,
        states_d,
        pupil_mm,
        &grid,
        samples,
    )?;
    ctx.check_validation()?;
    Ok(stack)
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
    /// Include the diffraction-limited MTF of the pupil (FFT for every plane;
    /// `--optics geometric` only, wave optics has it already).
    #[arg(long)]
    pub diffraction: bool,
    /// The eye's optics model, as `simulate atf --eye` takes it: `ideal`
    /// (wave optics, no aberrations; the default, as `--optics wave`),
    /// `geometric` (the blur disc, as `--optics geometric`), `typical` (Thibos et al. 2002's mean
    /// eye, up to 6 mm) or an eye file (`.toml`). Wave optics:
    /// each plane's (and reference slice's) transfer function is the eye's
    /// OTF on the frequency grid (docs/simulation.md).
    #[arg(long)]
    pub eye_model: Option<String>,
    #[command(flatten)]
    pub light: OpticsArgs,
    #[arg(long, value_enum, default_value = "frequency")]
    pub engine: EngineArg,
    /// Convolution method of the spatial engine (auto: direct for small
    /// kernels, FFT for large).
    #[arg(long, value_enum, default_value = "auto")]
    pub method: MethodArg,
    /// The retinal image: linear 16-bit RGB PNG on the common angular grid
    /// (with `--reference pupil`: the pupil-sampled image of the scene).
    #[arg(long)]
    pub out: PathBuf,
    /// What the display is scored against: `layered` (the render's layers,
    /// depth-sliced and blurred) or `pupil` (the scene rendered on the GPU
    /// from points over the pupil: exact geometric optics, occlusions too).
    #[arg(long, value_enum, default_value = "layered")]
    pub reference: ReferenceArg,
    /// Pupil points per state for `--reference pupil` (default: by the
    /// state's largest blur, one per pixel of the blur disc, at most 1024).
    #[arg(long)]
    pub pupil_samples: Option<usize>,
    /// The scene the render drew, for `--reference pupil` (default: the one
    /// its timing.json names).
    #[arg(long)]
    pub scene: Option<String>,

    /// Time each skipped convolution once on the full grid (default: time it
    /// on a crop and scale by pixel count).
    #[arg(long)]
    pub measure_skips: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(c: &SimulateCommand) -> Result<()> {
    match c {
        SimulateCommand::Atf(a) => atf(a),
        SimulateCommand::AtfCurves(a) => super::atf_curves::run(a),
        SimulateCommand::Retina(a) => retina_cmd(a),
        SimulateCommand::Stack(a) => stack_cmd(a),
    }
}

use crate::render::output::check_file_writable;

/// Wave optics is the frequency engine's, against the layered reference:
/// refused otherwise before any work.
fn wave_only_where_it_can(wave: bool, engine: EngineArg, reference: ReferenceArg) -> Result<()> {
    if wave && engine != EngineArg::Frequency {
        bail!("--optics wave: the frequency engine only (not --engine spatial)");
    }
    if wave && reference != ReferenceArg::Layered {
        bail!("--optics wave: not with --reference pupil (the pupil-sampled reference is geometric optics)");
    }
    Ok(())
}

fn positive_pupil(mm: f64) -> Result<()> {
    if !(mm.is_finite() && mm > 0.0) {
        bail!("--pupil-mm: must be finite and > 0, got {mm}");
    }
    Ok(())
}

fn atf(a: &AtfArgs) -> Result<()> {
    if let Some(p) = &a.plot {
        check_file_writable(p).context("--plot")?;
    }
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
    let cal = a
        .calibration
        .as_ref()
        .map(|p| crate::calibration::Calibration::load(p))
        .transpose()?;
    let choice = EyeChoice::resolve(&a.light, a.eye.as_deref(), "--eye", a.diffraction, false)?
        .with_display(cal.as_ref())?;
    let (optics, wavelength_nm, model) = (choice.optics, choice.wavelength_nm, &choice.model);
    let mut eye = Eye::new(a.pupil_mm, a.cpd)
        .with_diffraction(a.diffraction)
        .with_optics(optics.optics());
    eye.wavelength_m = wavelength(wavelength_nm)?;
    let planes = WeightedPlanes::filtered(&stack, a.filter, a.target_d)?;
    let (lo, hi) = otf::search_range(&planes, a.target_d);
    let want_sweep = a.sweep || a.plot.is_some();
    if want_sweep && a.steps < 2 {
        bail!("--steps: need at least 2, got {}", a.steps);
    }
    let (focus, sweep, effects) = match model {
        None => {
            let focus = otf::apparent_focus_in(&eye, &planes, lo, hi)?;
            let sweep = if want_sweep {
                otf::sweep(&eye, &planes, lo, hi, a.steps)
            } else {
                Vec::new()
            };
            let effects = match optics {
                OpticsArg::Geometric => geometric_effects(a.diffraction, wavelength_nm),
                OpticsArg::Wave => vec![
                    "defocus (wave optics, eye ideal)".to_string(),
                    "diffraction".into(),
                    format!("monochromatic {wavelength_nm} nm (no LCA)"),
                ],
            };
            (focus, sweep, effects)
        }
        Some(model) => {
            let (light, reference) = choice.light.as_ref().context("a wave eye has its light")?;
            let m = otf::ModelEye::new(&eye, model, light, *reference, &planes, lo, hi)?;
            let focus = m.apparent_focus_in(&planes, lo, hi)?;
            let sweep = if want_sweep {
                m.sweep(&planes, lo, hi, a.steps)
            } else {
                Vec::new()
            };
            (focus, sweep, m.effects.clone())
        }
    };
    // Where this eye focuses a real object at the target: the reference the
    // apparent focus is judged against (moved by aberrations and LCA).
    let real_object_d = match model {
        None => a.target_d,
        Some(_) => match choice.wave_eye(a.pupil_mm)? {
            Some(w) => EyeOptics::Wave(Box::new(w)).real_object_d(a.pupil_mm, a.cpd, a.target_d)?,
            None => a.target_d,
        },
    };
    // Only where asked: simulate what the run calls for.
    let vs = match a.vsotf {
        true => Some(atf_vsotf(
            &choice,
            a.pupil_mm,
            &planes,
            lo,
            hi,
            focus.apparent_d,
        )?),
        false => None,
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
                match (&a.eye, optics, a.diffraction) {
                    (Some(e), _, _) if e != "geometric" => format!(", eye {e}"),
                    (_, OpticsArg::Wave, _) => ", wave optics".into(),
                    (_, _, true) => ", diffraction".into(),
                    _ => String::new(),
                }
            ),
            sweep: &sweep,
            planes_d: stack.diopters(),
            target_d: a.target_d,
            apparent_d: focus.apparent_d,
            peak_contrast: focus.peak_contrast,
        })?;
        write_file_atomic(path, &png)?;
    }
    if a.json {
        let mut v = serde_json::json!({
            "apparent_d": focus.apparent_d,
            "peak_contrast": focus.peak_contrast,
            "real_object_d": real_object_d,
            "effects": effects,
        });
        if let Some(vs) = &vs {
            v["vsotf_apparent_d"] = serde_json::json!(vs.apparent_d);
            v["vsotf_peak"] = serde_json::json!(vs.peak);
            v["vsotf_at_apparent_d"] = serde_json::json!(vs.at_contrast_focus);
            v["vsotf_eye"] = serde_json::json!(vs.eye);
        }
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
        if real_object_d != a.target_d {
            println!(
                "this eye focuses a real object at {} D best at {real_object_d:.4} D (apparent - real {:+.4} D)",
                a.target_d,
                focus.apparent_d - real_object_d
            );
        }
        println!("effects: {}", effects.join("; "));
        if let Some(vs) = &vs {
            println!(
                "VSOTF focus {:.4} D, peak VSOTF {:.4} (VSOTF {:.4} at the contrast's apparent focus; {})",
                vs.apparent_d, vs.peak, vs.at_contrast_focus, vs.eye
            );
        }
        if let Some(p) = &a.plot {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

/// The VSOTF-based apparent focus of `simulate atf` (docs/defocus.md,
/// "Visual Strehl ratio").
struct AtfVsotf {
    /// The accommodation maximising the multiplane VSOTF.
    apparent_d: f64,
    peak: f64,
    /// The VSOTF at the contrast's apparent focus.
    at_contrast_focus: f64,
    /// The eye and light it is computed for.
    eye: String,
}

/// The multiplane retinal image's VSOTF (its effective OTF
/// Σ w_i OTF(D_i − D_a), over all frequencies weighted by the CSF) maximised
/// over the accommodation range atf searches. Wave optics always: the run's
/// wave eye and light, or for a geometric run the ideal eye at the run's
/// wavelength (VSOTF's reference is the diffraction-limited OTF, which the
/// blur disc has no counterpart of).
fn atf_vsotf(
    choice: &EyeChoice,
    pupil_mm: f64,
    planes: &WeightedPlanes,
    lo: f64,
    hi: f64,
    contrast_focus_d: f64,
) -> Result<AtfVsotf> {
    use crate::optics::vsotf::{best_focus, Vsotf};
    let model = choice.model.clone().unwrap_or_else(EyeModel::ideal);
    let (light, reference_nm) = match &choice.light {
        Some((l, r)) => (l.clone(), *r),
        None => (
            Light::monochromatic(choice.wavelength_nm)?,
            choice.wavelength_nm,
        ),
    };
    let reach = planes
        .diopters
        .iter()
        .map(|&d| (d - lo).abs().max((d - hi).abs()))
        .fold(0.0, f64::max);
    let v = Vsotf::new(&model, pupil_mm, &light, reference_nm, reach).context("VSOTF")?;
    let (apparent_d, peak) =
        best_focus(&v, &planes.diopters, &planes.weights, lo, hi).context("VSOTF")?;
    let at_contrast_focus = v
        .multiplane(&planes.diopters, &planes.weights, contrast_focus_d)
        .context("VSOTF")?;
    let eye = format!(
        "wave optics, eye {}, {}, CSF Mannos & Sakrison 1974",
        model.name,
        if light.is_monochromatic() {
            format!("monochromatic {} nm", light.samples[0].0)
        } else {
            format!(
                "light {} with LCA, focus stated at {reference_nm} nm",
                light.name
            )
        }
    );
    Ok(AtfVsotf {
        apparent_d,
        peak,
        at_contrast_focus,
        eye,
    })
}

fn retina_cmd(a: &RetinaArgs) -> Result<()> {
    check_file_writable(&a.out).context("--out")?;
    positive_pupil(a.pupil_mm)?;
    if !a.accommodation_d.is_finite() {
        bail!(
            "--accommodation-d: must be finite, got {}",
            a.accommodation_d
        );
    }
    let cal = match &a.calibration {
        Some(p) => crate::calibration::Calibration::load(p)?,
        None => eye_stack::render_calibration(&a.from)?,
    };
    let choice = EyeChoice::resolve(
        &a.light,
        a.eye_model.as_deref(),
        "--eye-model",
        a.diffraction,
        a.engine != EngineArg::Frequency || a.reference != ReferenceArg::Layered,
    )?
    .with_display(Some(&cal))?;
    let wave = choice.wave_eye(a.pupil_mm)?;
    wave_only_where_it_can(wave.is_some(), a.engine, a.reference)?;
    let pupil_scene = pupil_inputs(a.reference, a.pupil_samples, &a.scene, &a.from)?;
    let eye = match a.eye {
        EyeArg::Left => 0,
        EyeArg::Right => 1,
    };
    let t0 = std::time::Instant::now();
    let stack = eye_stack::load_eye(&a.from, &cal, eye)?;
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut o = RetinaOptions::new(a.pupil_mm, a.accommodation_d);
    o.diffraction = a.diffraction;
    o.wavelength_m = wavelength(choice.wavelength_nm)?;
    o.choice = match a.method {
        MethodArg::Auto => Choice::Auto,
        MethodArg::Direct => Choice::Direct,
        MethodArg::Fft => Choice::Fft,
    };
    o.skip_timing = if a.measure_skips {
        retina::SkipTiming::Measure
    } else {
        retina::SkipTiming::Estimate
    };
    o.engine = a.engine.engine();
    let (img, reports, tables) = retina::retinal_image_with(&stack, &o, wave.as_ref())?;
    let effects = match &wave {
        Some(w) => w.effects.clone(),
        None => geometric_effects(o.diffraction, choice.wavelength_nm),
    };
    let (n_tables, tables_ms) = tables.unwrap_or((0, 0.0));
    // The work itself: the time spent estimating skips is not in `ms`.
    let blur_ms = reports.iter().map(|r| r.ms).sum::<f64>();
    let (skipped, saved_ms) = eye_stack::skip_totals(&reports);
    let g = stack.grid;
    if let Some(scene) = &pupil_scene {
        let p = pupil_stack(
            &cal,
            scene,
            eye,
            &[a.accommodation_d],
            a.pupil_mm,
            a.pupil_samples,
        )?;
        let (exact, st) = (&p.images[0], &p.states[0]);
        let psnr = crate::sim::stack::psnr(
            &crate::sim::stack::luminance(&img),
            &crate::sim::stack::luminance(exact),
        );
        write_file_atomic(&a.out, &eye_stack::png_linear16(exact)?)?;
        if a.json {
            println!(
                "{}",
                serde_json::json!({
                    "eye": stack.eye,
                    "grid": g,
                    "accommodation_d": a.accommodation_d,
                    "pupil_mm": a.pupil_mm,
                    "reference": "pupil",
                    "pupil": st,
                    "raster": p.raster,
                    "setup_ms": p.setup_ms,
                    "display_psnr_db": psnr,
                    "out": a.out.display().to_string(),
                })
            );
        } else {
            println!(
                "{} eye, focused at {} D, {} mm pupil: {} x {} px at {:.3} arcmin per px",
                stack.eye, a.accommodation_d, a.pupil_mm, g.width, g.height, g.arcmin_per_px
            );
            println!(
                "pupil-sampled reference: K = {}{} (largest blur {:.1} px; error on a unit step edge <= {:.3}), {:.0} ms ({:.0} ms setup, raster {} x {})",
                st.samples,
                if st.requested { ", as asked" } else { "" },
                st.max_blur_px,
                st.step_error_bound,
                st.ms,
                p.setup_ms,
                p.raster[0],
                p.raster[1]
            );
            println!(
                "the display's retinal image ({} engine) against it: PSNR {psnr:.2} dB; wrote {} (the pupil-sampled image)",
                o.engine.name(),
                a.out.display()
            );
        }
        return Ok(());
    }
    write_file_atomic(&a.out, &eye_stack::png_linear16(&img)?)?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "eye": stack.eye,
                "grid": g,
                "accommodation_d": a.accommodation_d,
                "pupil_mm": a.pupil_mm,
                "planes": reports,
                "engine": o.engine,
                "optics": if wave.is_some() { "wave" } else { "geometric" },
                "effects": effects,
                "otf_tables": n_tables,
                "otf_tables_ms": tables_ms,
                "load_ms": load_ms,
                "blur_ms": blur_ms,
                "skipped": {
                    "planes": skipped,
                    "of": reports.len(),
                    "saved_ms": saved_ms,
                    "method": o.skip_timing.describe(),
                },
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
                "empty" => format!("skipped (layer empty), saved ~{:.1} ms", r.saved_ms),
                "copy" => format!(
                    "copied (blur under half a pixel), saved ~{:.1} ms",
                    r.saved_ms
                ),
                "frequency" => "frequency engine (transforms shared over planes)".to_string(),
                m => format!("{m} convolution"),
            };
            println!(
                "  {:<6} {:.3} D: defocus {:+.3} D, blur {:.2} arcmin = {:.2} px: {what}, {:.1} ms",
                r.plane, r.diopters, r.defocus_d, r.blur_arcmin, r.blur_px, r.ms
            );
        }
        if o.engine == retina::Engine::Frequency {
            println!(
                "skipped {skipped} of {} planes (empty layers are not transformed)",
                reports.len()
            );
        } else {
            println!(
                "skipped {skipped} of {} planes, saving ~{saved_ms:.1} ms ({})",
                reports.len(),
                o.skip_timing.describe()
            );
        }
        if wave.is_some() {
            println!("wave optics: {n_tables} OTF table(s) built in {tables_ms:.1} ms (not in the planes' ms)");
        }
        println!("effects: {}", effects.join("; "));
        println!(
            "loaded and resampled in {load_ms:.0} ms, blurred and summed in {blur_ms:.0} ms; wrote {}",
            a.out.display()
        );
    }
    Ok(())
}

fn stack_cmd(a: &StackArgs) -> Result<()> {
    use crate::sim::stack;
    if let Some(out) = &a.out {
        crate::render::output::check_writable(out).context("--out")?;
    }
    positive_pupil(a.pupil_mm)?;
    if !(a.margin_d.is_finite() && a.margin_d >= 0.0) {
        bail!("--margin-d: must be finite and >= 0, got {}", a.margin_d);
    }
    let eye = match a.eye {
        EyeArg::Left => 0,
        EyeArg::Right => 1,
    };
    // The display's primaries, where asked for, are those of the first
    // folder's calibration.
    let first_cal = match &a.calibration {
        Some(p) => crate::calibration::Calibration::load(p)?,
        None => eye_stack::render_calibration(&a.from)?,
    };
    let choice = EyeChoice::resolve(
        &a.light,
        a.eye_model.as_deref(),
        "--eye-model",
        false,
        a.engine != EngineArg::Frequency || a.reference != ReferenceArg::Layered,
    )?
    .with_display(Some(&first_cal))?;
    let wave = choice.wave_eye(a.pupil_mm)?;
    wave_only_where_it_can(wave.is_some(), a.engine, a.reference)?;
    let pupil_scene = pupil_inputs(a.reference, a.pupil_samples, &a.scene, &a.from)?;
    let o = stack::StackOptions {
        states: a.states,
        pupil_mm: a.pupil_mm,
        margin_d: a.margin_d,
        max_slices: a.slices,
        choice: Choice::Auto,
        skip_timing: if a.measure_skips {
            retina::SkipTiming::Measure
        } else {
            retina::SkipTiming::Estimate
        },
        engine: a.engine.engine(),
    };
    let cal_of = |dir: &Path| -> Result<crate::calibration::Calibration> {
        match &a.calibration {
            Some(p) => Ok(crate::calibration::Calibration::load(p)?),
            None => eye_stack::render_calibration(dir),
        }
    };
    // One pupil-sampled stack for every run: the same scene and states.
    let pupil = match &pupil_scene {
        Some(scene) => {
            let cal = cal_of(&a.from)?;
            let planes_d: Vec<f64> = cal.planes.iter().map(|p| p.diopters()).collect();
            let states_d = stack::accommodation_states(&planes_d, a.margin_d, a.states);
            Some(pupil_stack(
                &cal,
                scene,
                eye,
                &states_d,
                a.pupil_mm,
                a.pupil_samples,
            )?)
        }
        None => None,
    };
    let one = |dir: &Path| -> Result<stack::StackReport> {
        let cal = cal_of(dir)?;
        stack::run_stack_with(dir, &cal, eye, &o, None, pupil.as_ref(), wave.as_ref())
    };
    let mut dirs = vec![a.from.clone()];
    dirs.extend(a.compare_box.iter().cloned());
    dirs.extend(a.compare.iter().cloned());
    let reports: Vec<stack::StackReport> = dirs.iter().map(|d| one(d)).collect::<Result<_>>()?;
    let runs: Vec<(String, &stack::StackReport)> = dirs
        .iter()
        .map(|d| d.display().to_string())
        .zip(&reports)
        .collect();
    let json = serde_json::json!({
        "runs": runs.iter().map(|(d, r)| {
            let mut v = serde_json::to_value(r).unwrap_or_default();
            v["from"] = serde_json::Value::String(d.clone());
            v
        }).collect::<Vec<_>>(),
    });
    if let Some(out) = &a.out {
        std::fs::create_dir_all(out)
            .with_context(|| format!("{}: cannot create", out.display()))?;
        write_file_atomic(&out.join("stack.json"), &serde_json::to_vec_pretty(&json)?)?;
        let labels: Vec<String> = runs
            .iter()
            .map(|(d, r)| format!("{} ({d})", r.filter))
            .collect();
        let series: Vec<(&str, &stack::StackReport)> = labels
            .iter()
            .zip(&runs)
            .map(|(l, (_, r))| (l.as_str(), *r))
            .collect();
        write_file_atomic(
            &out.join("stack.png"),
            &crate::sim::plot::stack_png(&series)?,
        )?;
        if let Some(p) = &pupil {
            write_pupil_images(out, p, &reports[0])?;
        }
    }
    if a.json {
        println!("{json}");
        return Ok(());
    }
    print!("{}", side_by_side(&runs));
    if let Some(p) = &pupil {
        print!("{}", layered_vs_pupil(p, &reports[0]));
    }
    if let Some(out) = &a.out {
        println!("wrote {}", out.join("stack.{json,png}").display());
        if pupil.is_some() {
            println!(
                "wrote {}",
                out.join("{pupil,layered-minus-pupil}-<eye>-<state>D.png")
                    .display()
            );
        }
    }
    Ok(())
}

/// Per state, `pupil-<eye>-<a>D.png` (the pupil-sampled retinal image,
/// linear 16-bit RGB) and `layered-minus-pupil-<eye>-<a>D.png` (the layered
/// reference's luminance error, 16-bit gray: 0.5 + 2 (Y_layered - Y_pupil),
/// so mid-gray is no error and black or white an error of 0.25 or more).
fn write_pupil_images(
    out: &Path,
    p: &crate::sim::pupil_reference::PupilStack,
    r: &crate::sim::stack::StackReport,
) -> Result<()> {
    let g = &p.grid;
    for (s, st) in r.states.iter().enumerate() {
        let name = |what: &str| format!("{what}-{}-{:.3}D.png", r.eye, st.accommodation_d);
        write_file_atomic(
            &out.join(name("pupil")),
            &eye_stack::png_linear16(&p.images[s])?,
        )?;
        if let Some(d) = &st.layered_minus_pupil {
            let v: Vec<u16> = d
                .iter()
                .map(|&e| ((0.5 + 2.0 * e as f64).clamp(0.0, 1.0) * 65535.0).round() as u16)
                .collect();
            write_file_atomic(
                &out.join(name("layered-minus-pupil")),
                &crate::render::headless::png_gray16(g.width as u32, g.height as u32, &v)?,
            )?;
        }
    }
    Ok(())
}

/// The pupil-sampled reference's cost per state and the layered reference's
/// error against it.
pub fn layered_vs_pupil(
    p: &crate::sim::pupil_reference::PupilStack,
    r: &crate::sim::stack::StackReport,
) -> String {
    use std::fmt::Write as _;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "pupil-sampled reference (the scores above are against it, leaving out a border as wide as each state's largest blur radius, where it sees the scene beyond the layers' edge): raster {} x {}, {} viewpoint(s) per multiview pass, {:.0} ms setup",
        p.raster[0], p.raster[1], p.views_per_pass, p.setup_ms
    );
    let _ = writeln!(
        t,
        "  accom_D |     K |  blur_px | step_err_bound |     ms | border px | layered vs pupil: PSNR_dB  worst  worst_near_depth_edges (edge px %)"
    );
    for s in &r.states {
        let (Some(ps), Some(e)) = (&s.pupil, &s.layered_vs_pupil) else {
            continue;
        };
        let _ = writeln!(
            t,
            "  {:7.3} | {:5} | {:8.1} | {:14.4} | {:6.0} | {:9} | {:>24.2}  {:.4}  {:.4} ({:.1} %)",
            s.accommodation_d,
            ps.samples,
            ps.max_blur_px,
            ps.step_error_bound,
            ps.ms,
            s.scored_margin_px,
            e.psnr_db,
            e.worst,
            e.worst_near_edges,
            100.0 * e.edge_fraction
        );
    }
    t
}

/// The runs' scores side by side, one row per accommodation state (rows
/// are matched by state; a run without that state shows "-").
pub fn side_by_side(runs: &[(String, &crate::sim::stack::StackReport)]) -> String {
    use std::fmt::Write as _;
    let mut t = String::new();
    for (k, (d, r)) in runs.iter().enumerate() {
        let _ = writeln!(
            t,
            "[{k}] {}: {d}: {} eye, {} engine, {} mm pupil, grid {} x {} at {:.3} arcmin/px, median depth {:.3} D, {} reference slice(s), scored against the {} reference",
            r.filter, r.eye, r.engine.name(), r.pupil_mm, r.grid.width, r.grid.height, r.grid.arcmin_per_px, r.median_d, r.slices_d.len(), r.reference
        );
        let n = r.states.len().max(1) as f64;
        let _ = writeln!(
            t,
            "    {:.1} ms per state for the display, {:.1} for the reference ({:.0} ms transforms once); skipped {} of {} (plane, state) pairs",
            r.states.iter().map(|s| s.display_ms).sum::<f64>() / n,
            r.states.iter().map(|s| s.reference_ms).sum::<f64>() / n,
            r.transform_ms,
            r.skipped_pairs,
            r.total_pairs
        );
        if r.optics == "wave" && r.otf_tables_reused {
            let _ = writeln!(
                t,
                "    wave optics: {} OTF table(s) (plane or slice, state), the earlier run's on the same grid and states (0 ms)",
                r.otf_tables
            );
        } else if r.optics == "wave" {
            let _ = writeln!(
                t,
                "    wave optics: {} OTF table(s) (plane or slice, state) built once in {:.1} ms (not in the states' ms)",
                r.otf_tables, r.otf_tables_ms
            );
        }
        let _ = writeln!(t, "    effects: {}", r.effects.join("; "));
        if let Some(dc) = &r.decomposition {
            let _ = writeln!(
                t,
                "    decomposition: {} iterations, {:.0} ms per iteration, {:.0} ms; fit PSNR {:.2} -> {:.2} dB over states {:?} D",
                dc.iterations, dc.ms_per_iteration, dc.solve_ms, dc.fit_psnr_start_db, dc.fit_psnr_db, dc.fit_states_d
            );
        }
    }
    let Some((_, first)) = runs.first() else {
        return t;
    };
    let names: Vec<String> = runs.iter().map(|(_, r)| r.filter.clone()).collect();
    let col = |v: Option<f64>, prec: usize| match v {
        Some(x) => format!("{x:>9.prec$}"),
        None => format!("{:>9}", "-"),
    };
    let find = |r: &crate::sim::stack::StackReport, a: f64| {
        r.states
            .iter()
            .find(|s| (s.accommodation_d - a).abs() < 1e-9)
            .cloned()
    };
    let head: Vec<String> = names.iter().map(|n| format!("{n:>9}")).collect();
    let _ = writeln!(
        t,
        "  accom_D | PSNR_dB {} | SSIM {} | CSF_err {}",
        head.join(" "),
        head.join(" "),
        head.join(" ")
    );
    for s in &first.states {
        let a = s.accommodation_d;
        let p: Vec<String> = runs
            .iter()
            .map(|(_, r)| col(find(r, a).map(|x| x.psnr_db), 2))
            .collect();
        let q: Vec<String> = runs
            .iter()
            .map(|(_, r)| col(find(r, a).map(|x| x.ssim), 4))
            .collect();
        let c: Vec<String> = runs
            .iter()
            .map(|(_, r)| col(find(r, a).map(|x| x.csf_error), 5))
            .collect();
        let _ = writeln!(
            t,
            "  {a:7.3} |         {} |      {} |         {}",
            p.join(" "),
            q.join(" "),
            c.join(" ")
        );
    }
    let _ = writeln!(
        t,
        "  contrast at 2/4/8/16 cpd: {} | real target",
        names.join(" | ")
    );
    for s in &first.states {
        let a = s.accommodation_d;
        let mut cells: Vec<String> = runs
            .iter()
            .map(|(_, r)| match find(r, a) {
                Some(x) => x
                    .contrast
                    .iter()
                    .map(|c| format!("{:.2}", c.display))
                    .collect::<Vec<_>>()
                    .join("/"),
                None => "-".into(),
            })
            .collect();
        cells.push(
            s.contrast
                .iter()
                .map(|c| format!("{:.2}", c.reference))
                .collect::<Vec<_>>()
                .join("/"),
        );
        let _ = writeln!(t, "  {a:7.3} | {}", cells.join(" | "));
    }
    t
}
