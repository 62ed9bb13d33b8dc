//! `dioptra study`: the accuracy-versus-time study (`crate::study`).

use crate::render::output::{check_writable, OutputSet};
use crate::study::grid::{parse_filters, parse_outputs, parse_planes, parse_resolutions, Axes};
use crate::study::merge::{merge, read_part};
use crate::study::shard::Shard;
use crate::study::{self, StudyOptions, StudyScene};
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

/// `dioptra study [OPTIONS] --out DIR`, or `dioptra study merge DIR... --out DIR`.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct StudyCommand {
    #[command(subcommand)]
    pub sub: Option<StudySub>,
    #[command(flatten)]
    pub run: StudyArgs,
}

#[derive(Subcommand, Debug)]
pub enum StudySub {
    /// Combine the parts of a sharded study (`--shard K/N`) into the files
    /// one unsharded run writes; parts of other grids or versions, a shard
    /// twice or one missing are refused, naming the part.
    Merge(MergeArgs),
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The parts' output folders (each with its study.json).
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ReferenceArg {
    Layered,
    Pupil,
}

/// `--optimal-gpu`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OptimalGpuArg {
    Auto,
    On,
    Off,
}

#[derive(Args, Debug)]
pub struct StudyArgs {
    /// Scenes, comma-separated (default: builtin:ramp, builtin:occlusion,
    /// gratings at 2, 4 and 8 cpd at 2.2 D and the Utah teapot; --quick:
    /// ramp, occlusion and the 4 cpd grating).
    #[arg(long)]
    pub scenes: Option<String>,
    /// Depth filters: box, tent, smoothstep[:N], optimal:N (N iterations of
    /// the decomposition).
    #[arg(long)]
    pub filters: Option<String>,
    /// Plane sets: cal (the calibration's own planes and tiles) or a count 2
    /// to 8 spread evenly over the prototype's 1.87-3.21 D.
    #[arg(long)]
    pub planes: Option<String>,
    /// Output encodings: dither8, nearest8, dither10.
    #[arg(long)]
    pub outputs: Option<String>,
    /// Layer resolutions: native, half (layers at half the tiles' pixels on
    /// each axis, magnified by the present pass).
    #[arg(long)]
    pub resolutions: Option<String>,
    /// A few configurations and scenes, 5 states, on the small layout of
    /// calibration/laptop.toml (the prototype's planes and field at 0.45 of
    /// its pixels) unless --calibration is given.
    #[arg(long)]
    pub quick: bool,
    /// Calibration of the `cal` plane set, whose pixel pitch the even plane
    /// sets share (default: the built-in 2004 prototype).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    #[arg(long, default_value_t = 4.0)]
    pub pupil_mm: f64,
    /// Accommodation states of the focal stack (default 9; --quick 5).
    #[arg(long)]
    pub states: Option<usize>,
    /// Timed frames per configuration (at least 10 for the medians the study quotes).
    #[arg(long)]
    pub frames: Option<usize>,
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// What accuracy is scored against: layered (the native tent render's
    /// depth-sliced reference) or pupil (the scene pupil-sampled on the GPU,
    /// exact at occlusions, 1-4 minutes per eye and plane set on lavapipe);
    /// with pupil the decomposition fits it too.
    #[arg(long, value_enum, default_value = "layered")]
    pub reference: ReferenceArg,
    /// The optimal rows' GPU cost: each row's decomposition rendered inside
    /// the frame (render --filter optimal:N) and timed (auto: where the
    /// device is not a CPU device; on lavapipe it takes seconds per frame).
    #[arg(long, value_enum, default_value = "auto")]
    pub optimal_gpu: OptimalGpuArg,
    /// Pupil points per state for --reference pupil (default: by the blur).
    #[arg(long)]
    pub pupil_samples: Option<usize>,
    #[arg(long)]
    pub device: Option<String>,
    /// Run only the K-th of N deterministic parts of the grid (scene x
    /// plane-set groups, interleaved); `dioptra study merge` combines them.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// The eye the scores are for, as `simulate stack --eye-model` takes it:
    /// `ideal` (wave optics, no aberrations; the default), `geometric` (the
    /// blur disc; the default with --reference pupil), `typical` (Thibos et al. 2002's mean eye, up to 6 mm)
    /// or an eye file (`.toml`). Wave optics scores the focal
    /// stacks with the eye's OTF and finds the apparent focus with it; the
    /// decomposition fits with it too (on the CPU; an aberrated eye's OTF is
    /// complex).
    #[arg(long)]
    pub eye_model: Option<String>,
    #[command(flatten)]
    pub light: crate::cli::eye_args::OpticsArgs,
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
}

/// calibration/laptop.toml, built in.
fn laptop() -> crate::calibration::Calibration {
    crate::calibration::Calibration::from_toml(
        include_str!("../../calibration/laptop.toml"),
        "builtin:laptop",
        None,
    )
    .expect("calibration/laptop.toml is valid")
}

pub fn run(c: &StudyCommand) -> Result<()> {
    match &c.sub {
        Some(StudySub::Merge(m)) => run_merge(m),
        None => run_study(&c.run),
    }
}

/// Writes the report's files into `out`, all or none.
fn write_report(report: &study::StudyReport, out: &Path) -> Result<()> {
    let mut set = OutputSet::new(out)?;
    set.add("study.csv", study::report::csv(report).into_bytes());
    set.add("study.json", serde_json::to_vec_pretty(report)?);
    set.add("study.md", study::report::markdown(report).into_bytes());
    set.add("pareto.png", study::plot::pareto_png(report)?);
    set.add("atf.png", study::plot::atf_png(report)?);
    set.commit()
}

fn run_merge(m: &MergeArgs) -> Result<()> {
    check_writable(&m.out).context("--out")?;
    let parts = m
        .parts
        .iter()
        .map(|dir| read_part(dir).map(|r| (dir.clone(), r)))
        .collect::<Result<Vec<_>, _>>()?;
    let report = merge(parts)?;
    write_report(&report, &m.out)?;
    println!(
        "{} rows from {} shards; wrote {}",
        report.rows.len(),
        report.parts.len(),
        m.out
            .join("study.{csv,json,md}, pareto.png, atf.png")
            .display()
    );
    Ok(())
}

fn run_study(a: &StudyArgs) -> Result<()> {
    // Everything is checked before the first render.
    let out = a.out.clone().context("--out: required")?;
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let d = if a.quick { Axes::quick() } else { Axes::full() };
    let axes = Axes {
        filters: match &a.filters {
            Some(s) => parse_filters(s)?,
            None => d.filters,
        },
        planes: match &a.planes {
            Some(s) => parse_planes(s)?,
            None => d.planes,
        },
        outputs: match &a.outputs {
            Some(s) => parse_outputs(s)?,
            None => d.outputs,
        },
        resolutions: match &a.resolutions {
            Some(s) => parse_resolutions(s)?,
            None => d.resolutions,
        },
    };
    if !(a.pupil_mm.is_finite() && a.pupil_mm > 0.0 && a.pupil_mm <= 10.0) {
        anyhow::bail!("--pupil-mm: must be in (0, 10] mm, got {}", a.pupil_mm);
    }
    let frames = a.frames.unwrap_or(10);
    if a.pupil_samples == Some(0) {
        anyhow::bail!("--pupil-samples: must be at least 1");
    }
    if frames == 0 {
        anyhow::bail!("--frames: must be at least 1");
    }
    let states = a.states.unwrap_or(if a.quick { 5 } else { 9 });
    if states == 0 {
        anyhow::bail!("--states: must be at least 1");
    }
    // The eye before the scenes: a bad eye is refused before any scene loads.
    let base = match (&a.calibration, a.quick) {
        (Some(p), _) => crate::calibration::Calibration::load(p)?,
        (None, false) => crate::calibration::Calibration::builtin(),
        (None, true) => laptop(),
    };
    let choice = crate::cli::eye_args::EyeChoice::resolve(
        &a.light,
        a.eye_model.as_deref(),
        "--eye-model",
        false,
        a.reference == ReferenceArg::Pupil,
    )?
    .with_display(Some(&base))?;
    let eye = match choice.wave_eye(a.pupil_mm)? {
        None => crate::sim::eye_optics::EyeOptics::Geometric,
        Some(_) if a.reference == ReferenceArg::Pupil => anyhow::bail!(
            "--reference pupil: geometric optics only (the pupil-sampled reference is a ray \
             average); not with a wave eye"
        ),
        Some(w) => crate::sim::eye_optics::EyeOptics::Wave(Box::new(w)),
    };
    let specs: Vec<String> = match &a.scenes {
        Some(s) => s
            .split(',')
            .map(|x| x.trim().to_string())
            .filter(|x| !x.is_empty())
            .collect(),
        None if a.quick => study::QUICK_SCENES.iter().map(|s| s.to_string()).collect(),
        None => study::FULL_SCENES.iter().map(|s| s.to_string()).collect(),
    };
    if specs.is_empty() {
        anyhow::bail!("--scenes: empty: give at least one scene");
    }
    let scenes = specs
        .iter()
        .map(|s| StudyScene::load(s).with_context(|| "--scenes".to_string()))
        .collect::<Result<Vec<_>>>()?;
    check_writable(&out).context("--out")?;
    let o = StudyOptions {
        grid: axes.grid(),
        states,
        pupil_mm: a.pupil_mm,
        warmup: a.warmup,
        frames,
        progress: !crate::cli::logging::quiet(),
        device: a.device.clone(),
        pupil_reference: a.reference == ReferenceArg::Pupil,
        pupil_samples: a.pupil_samples,
        shard,
        optimal_gpu: match a.optimal_gpu {
            OptimalGpuArg::Auto => None,
            OptimalGpuArg::On => Some(true),
            OptimalGpuArg::Off => Some(false),
        },
        eye,
    };
    let report = study::run(&scenes, &base, &o)?;
    write_report(&report, &out)?;
    print!("{}", study::report::markdown(&report));
    println!(
        "\n{} rows in {:.0} s; wrote {}",
        report.rows.len(),
        report.total_s,
        out.join("study.{csv,json,md}, pareto.png, atf.png")
            .display()
    );
    Ok(())
}
