//! `dioptra render`: offscreen frames to PNG and JSON.

use crate::gpu::context::ContextOptions;
use crate::optics::FilterKind;
use crate::render::renderer::{LayerFormat, Placement, RenderOptions};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Calibration file (default: the built-in 2004 prototype).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// `builtin:NAME[?key=value&...]`, a scene file (.toml) or an OBJ file (default: builtin:default).
    #[arg(long, default_value = "builtin:default")]
    pub scene: String,
    /// Depth filter: tent, box, or none (every plane shows everything).
    #[arg(long, default_value = "tent")]
    pub filter: FilterArg,
    /// Where the filter's weights are applied.
    #[arg(long, value_enum, default_value = "fused")]
    pub placement: Placement,
    #[arg(long, value_enum, default_value = "f16")]
    pub layer_format: LayerFormat,
    #[arg(long, default_value_t = 1)]
    pub frames: usize,
    /// Views per multiview pass (default: the device's maxMultiviewViewCount).
    #[arg(long)]
    pub views_per_pass: Option<usize>,
    /// Pick the Vulkan device whose name contains this.
    #[arg(long)]
    pub device: Option<String>,
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FilterArg(pub Option<FilterKind>);

impl std::str::FromStr for FilterArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "none" {
            return Ok(FilterArg(None));
        }
        s.parse::<FilterKind>()
            .map(|k| FilterArg(Some(k)))
            .map_err(|_| format!("unknown filter '{s}' (expected tent, box or none)"))
    }
}

pub fn run(a: &RenderArgs) -> anyhow::Result<()> {
    use anyhow::Context;
    if a.frames == 0 {
        anyhow::bail!("--frames 0: must be at least 1");
    }
    if a.views_per_pass == Some(0) {
        anyhow::bail!("--views-per-pass 0: must be at least 1");
    }
    crate::render::output::check_writable(&a.out).context("--out")?;
    let cal = super::load_calibration(a.calibration.as_ref())?;
    let scene = crate::scene::obj::load_scene(&a.scene)?;
    let options = RenderOptions {
        filter: a.filter.0,
        placement: a.placement,
        layer_format: a.layer_format,
        with_copy: false,
        views_per_pass: a.views_per_pass,
    };
    let r = crate::render::headless::render_to_dir(
        &a.out,
        &cal,
        &scene,
        options,
        a.frames,
        &ContextOptions::from_env(a.device.clone()),
    )?;
    let last = r.times.last().copied().unwrap_or_default();
    println!(
        "{}: {} frame(s) on {}; last frame GPU scene {:.2} ms, filter {:.2} ms, present {:.2} ms; wrote {}",
        scene.name,
        r.times.len(),
        r.device_name,
        last.scene_ms,
        last.filter_ms,
        last.present_ms,
        a.out.display()
    );
    Ok(())
}
