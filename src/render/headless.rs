//! Offscreen rendering: N frames, then the display image, the layers and the
//! timings, written all-or-nothing.
//!
//! Outputs of [`write_outputs`]: `display.png`; `layers/<eye>-<plane>.png`
//! (linear radiance, 16-bit RGB); `layers/<eye>-<plane>-depth.png`, each
//! layer's stored depth as 16-bit gray in millidiopters: value =
//! round(1000 * stored depth / near_clip_m), clamped to 0..=65535 (so 0 is
//! optical infinity or no surface, 65.535 D the largest representable);
//! and `timing.json`.

use crate::calibration::{Calibration, EYE_NAMES};
use crate::gpu::context::{ContextOptions, GpuContext};
use crate::render::output::{check_writable, png_rgb16, png_rgb8, OutputSet};
use crate::render::present_reference::Layers;
use crate::render::renderer::{FrameTimes, RenderOptions, Renderer};
use crate::scene::Scene;
use crate::stats::{median, percentile};
use anyhow::Result;
use std::path::Path;

pub struct Rendered {
    pub device_name: String,
    pub api_version: String,
    pub layers: Layers,
    /// Stored depth, layer-major like `layers`.
    pub depth: Vec<f32>,
    /// Monitor image, RGB codes row-major.
    pub display: Vec<[u16; 3]>,
    pub layer_sizes: Vec<[u32; 2]>,
    pub times: Vec<FrameTimes>,
    pub validation_errors: u32,
}

/// Renders `frames` frames (at least one) with `r` and reads the last one
/// back (validation errors are the caller's to count).
pub fn render_frames(r: &mut Renderer, frames: usize) -> Result<Rendered> {
    let mut times = Vec::new();
    for _ in 0..frames.max(1) {
        times.push(r.frame()?);
    }
    read_back(r, times)
}

/// The last frame `r` rendered, read back, with the `times` of the frames.
pub fn read_back(r: &mut Renderer, times: Vec<FrameTimes>) -> Result<Rendered> {
    let info = r.device().info();
    Ok(Rendered {
        device_name: info.name.clone(),
        api_version: crate::gpu::version_string(info.api_version),
        layers: r.read_layers()?,
        depth: r.read_depth()?,
        display: r.read_display()?,
        layer_sizes: r.layout.views.iter().map(|v| v.layer_size).collect(),
        times,
        validation_errors: 0,
    })
}

/// Renders `frames` frames (at least one) and reads the last one back.
pub fn render(
    cal: &Calibration,
    scene: &Scene,
    options: RenderOptions,
    frames: usize,
    context: &ContextOptions,
) -> Result<Rendered> {
    let ctx = GpuContext::new(context)?;
    let rendered = {
        let mut r = Renderer::new(&ctx.device, cal, scene, options)?;
        render_frames(&mut r, frames)?
    };
    ctx.check_validation()?;
    crate::render::lit_check::check(cal, scene, &rendered.layers, &rendered.display)?;
    Ok(Rendered {
        validation_errors: ctx.validation.errors(),
        ..rendered
    })
}

/// Stored depth of layer `l` (the `size` corner of `r.depth`'s layer-major
/// `r.layers.extent` grid) as millidiopters: round(1000 * depth / near_clip_m),
/// clamped to 0..=65535 (NaN gives 0).
pub fn layer_millidiopters(r: &Rendered, l: usize, size: [u32; 2], near_clip_m: f64) -> Vec<u16> {
    let [w, h] = r.layers.extent;
    let (w, h) = (w as usize, h as usize);
    let mut out = Vec::with_capacity((size[0] * size[1]) as usize);
    for y in 0..size[1] as usize {
        for x in 0..size[0] as usize {
            let d = r.depth.get((l * h + y) * w + x).copied().unwrap_or(0.0) as f64;
            out.push(millidiopters(d / near_clip_m));
        }
    }
    out
}

/// Diopters to the depth PNGs' millidiopter code.
pub fn millidiopters(diopters: f64) -> u16 {
    let v = (diopters * 1000.0).round();
    if v.is_nan() {
        0
    } else {
        v.clamp(0.0, 65535.0) as u16
    }
}

/// A 16-bit grayscale PNG (row-major, big-endian as PNG requires).
pub fn png_gray16(width: u32, height: u32, v: &[u16]) -> Result<Vec<u8>> {
    if width == 0 || height == 0 || v.len() as u64 != width as u64 * height as u64 {
        anyhow::bail!("PNG {width} x {height}: {} values given", v.len());
    }
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_be_bytes()).collect();
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Sixteen);
    let e = |e: png::EncodingError| anyhow::anyhow!("PNG {width} x {height}: {e}");
    let mut writer = encoder.write_header().map_err(e)?;
    writer.write_image_data(&bytes).map_err(e)?;
    writer.finish().map_err(e)?;
    Ok(out)
}

/// `display.png`: 8-bit codes, or above 8 bits a 16-bit PNG of the codes
/// scaled to the full range.
pub fn display_png(cal: &Calibration, display: &[[u16; 3]]) -> Result<Vec<u8>> {
    let (w, h) = (cal.monitor.width_px, cal.monitor.height_px);
    if cal.monitor.bits_per_channel <= 8 {
        let rgb: Vec<u8> = display
            .iter()
            .flat_map(|p| p.map(|c| c.min(255) as u8))
            .collect();
        png_rgb8(w, h, &rgb)
    } else {
        let max = ((1u32 << cal.monitor.bits_per_channel) - 1) as f64;
        let rgb: Vec<u16> = display
            .iter()
            .flat_map(|p| p.map(|c| (c as f64 / max * 65535.0).round() as u16))
            .collect();
        png_rgb16(w, h, &rgb)
    }
}

/// Layer `l`'s `size` rectangle as a 16-bit linear RGB PNG (clamped to 0..1).
pub fn layer_png(layers: &Layers, l: usize, size: [u32; 2]) -> Result<Vec<u8>> {
    let mut rgb = Vec::with_capacity((size[0] * size[1] * 3) as usize);
    for y in 0..size[1] {
        for x in 0..size[0] {
            let t = layers.get(l, x, y);
            rgb.extend(
                t[..3]
                    .iter()
                    .map(|&v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16),
            );
        }
    }
    png_rgb16(size[0], size[1], &rgb)
}

/// `display.png`, `layers/<eye>-<plane>.png` (linear, 16-bit),
/// `layers/<eye>-<plane>-depth.png` (millidiopters, 16-bit gray) and `timing.json`.
pub fn write_outputs(
    out: &Path,
    cal: &Calibration,
    scene: &Scene,
    options: &RenderOptions,
    r: &Rendered,
) -> Result<()> {
    let mut set = OutputSet::new(out)?;
    set.add("display.png", display_png(cal, &r.display)?);
    let planes = cal.planes.len();
    for (l, size) in r.layer_sizes.iter().enumerate() {
        let name = format!(
            "layers/{}-{}.png",
            EYE_NAMES[l / planes],
            cal.planes[l % planes].name
        );
        set.add(&name, layer_png(&r.layers, l, *size)?);
        let name = format!(
            "layers/{}-{}-depth.png",
            EYE_NAMES[l / planes],
            cal.planes[l % planes].name
        );
        let md = layer_millidiopters(r, l, *size, cal.near_clip_m);
        set.add(&name, png_gray16(size[0], size[1], &md)?);
    }
    let col = |f: fn(&FrameTimes) -> f64| r.times.iter().map(f).collect::<Vec<f64>>();
    let timing = serde_json::json!({
        "device": r.device_name,
        "api_version": r.api_version,
        // Absolute, so `simulate` finds it from any directory.
        "calibration": std::fs::canonicalize(&cal.origin).map(|p| p.display().to_string()).unwrap_or_else(|_| cal.origin.clone()),
        "scene": scene.name,
        "filter": options.filter.map_or("none".to_string(), |f| f.to_string()),
        "placement": options.placement,
        "frames": r.times.len(),
        "note": "GPU times from timestamp queries around each pass; CPU time is record + submit + wait per frame. The first frame includes shader JIT compilation.",
        "median_ms": {
            "scene": median(col(|t| t.scene_ms)),
            "filter": median(col(|t| t.filter_ms)),
            "present": median(col(|t| t.present_ms)),
            "gpu": median(col(|t| t.gpu_ms)),
            "cpu": median(col(|t| t.cpu_ms)),
        },
        // Nearest rank: with 200 frames the third slowest, past the first frame's JIT.
        "p99_ms": {
            "scene": percentile(col(|t| t.scene_ms), 99.0),
            "filter": percentile(col(|t| t.filter_ms), 99.0),
            "present": percentile(col(|t| t.present_ms), 99.0),
            "gpu": percentile(col(|t| t.gpu_ms), 99.0),
            "cpu": percentile(col(|t| t.cpu_ms), 99.0),
        },
        "per_frame": r.times,
    });
    set.add("timing.json", serde_json::to_vec_pretty(&timing)?);
    set.commit()
}

/// The whole `dioptra render` job; the output folder is checked first so a
/// bad path fails before any GPU work.
pub fn render_to_dir(
    out: &Path,
    cal: &Calibration,
    scene: &Scene,
    options: RenderOptions,
    frames: usize,
    context: &ContextOptions,
) -> Result<Rendered> {
    check_writable(out)?;
    let r = render(cal, scene, options, frames, context)?;
    write_outputs(out, cal, scene, &options, &r)?;
    Ok(r)
}
