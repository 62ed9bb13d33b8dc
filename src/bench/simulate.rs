//! `dioptra bench simulate`: the focal stack (`dioptra simulate stack`) at
//! the prototype's tile sizes: time per accommodation state for the display
//! (per-plane disc blurs, direct or FFT by operation count) and the
//! reference (depth-sliced blur), and what the item-4 skips (empty layers,
//! blur under half a pixel) saved on a scene that needs little: one
//! fronto-parallel quad at the middle plane, box filter, so only that plane
//! is lit. Without `--from`, both scenes are rendered first with the built-in
//! calibration (validation off). Writes bench-simulate.json and .csv.

use crate::calibration::Calibration;
use crate::gpu::context::ContextOptions;
use crate::optics::FilterKind;
use crate::render::headless;
use crate::render::renderer::RenderOptions;
use crate::sim::retina::{self, SkipTiming};
use crate::sim::stack::{run_stack, StackOptions, StackReport};
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub scene: String,
    pub from: String,
    pub states: usize,
    pub grid: [usize; 2],
    pub display_ms_per_state: f64,
    pub reference_ms_per_state: f64,
    pub skipped_pairs: usize,
    pub total_pairs: usize,
    pub saved_ms_per_state: f64,
    pub load_ms: f64,
}

fn row(scene: &str, from: &Path, r: &StackReport) -> Row {
    let n = r.states.len().max(1) as f64;
    Row {
        scene: scene.to_string(),
        from: from.display().to_string(),
        states: r.states.len(),
        grid: [r.grid.width, r.grid.height],
        display_ms_per_state: r.states.iter().map(|s| s.display_ms).sum::<f64>() / n,
        reference_ms_per_state: r.states.iter().map(|s| s.reference_ms).sum::<f64>() / n,
        skipped_pairs: r.skipped_pairs,
        total_pairs: r.total_pairs,
        saved_ms_per_state: r.saved_ms / n,
        load_ms: r.load_ms,
    }
}

/// Renders `scene` with the built-in calibration into `dir` (validation off).
pub fn render_builtin(dir: &Path, scene: &crate::scene::Scene, filter: FilterKind) -> Result<()> {
    let cal = Calibration::builtin();
    let options = RenderOptions {
        filter: Some(filter),
        ..RenderOptions::default()
    };
    let context = ContextOptions {
        validation: false,
        sync_validation: false,
        device: None,
    };
    let r = headless::render(&cal, scene, options, 1, &context)?;
    headless::write_outputs(dir, &cal, scene, &options, &r)
}

pub fn run(out: &Path, from: Option<&Path>, states: usize, skip: SkipTiming) -> Result<Vec<Row>> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let mut inputs: Vec<(String, PathBuf)> = Vec::new();
    match from {
        Some(d) => inputs.push(("given".into(), d.to_path_buf())),
        None => {
            let a = out.join("render-fronto");
            render_builtin(
                &a,
                &crate::scene::builtin::by_name("fronto").unwrap(),
                FilterKind::Tent,
            )?;
            inputs.push(("builtin:fronto (tent)".into(), a));
            let b = out.join("render-little");
            let little = crate::scene::builtin::fronto_scene(&[(0.394, 1.0)]);
            render_builtin(&b, &little, FilterKind::Box)?;
            inputs.push(("one quad at the mid plane (box)".into(), b));
        }
    }
    let o = StackOptions {
        states,
        skip_timing: skip,
        ..StackOptions::default()
    };
    let mut rows = Vec::new();
    for (name, dir) in &inputs {
        let cal = retina::render_calibration(dir)?;
        let r = run_stack(dir, &cal, 0, &o)?;
        rows.push(row(name, dir, &r));
    }
    let mut csv = String::from("scene,states,grid_w,grid_h,display_ms_per_state,reference_ms_per_state,skipped_pairs,total_pairs,saved_ms_per_state,load_ms\n");
    for r in &rows {
        let _ = writeln!(
            csv,
            "\"{}\",{},{},{},{:.3},{:.3},{},{},{:.3},{:.3}",
            r.scene,
            r.states,
            r.grid[0],
            r.grid[1],
            r.display_ms_per_state,
            r.reference_ms_per_state,
            r.skipped_pairs,
            r.total_pairs,
            r.saved_ms_per_state,
            r.load_ms
        );
    }
    std::fs::write(out.join("bench-simulate.csv"), csv)?;
    let json = serde_json::json!({
        "note": "CPU times (ms), left eye, 4 mm pupil; saved_ms: the skipped convolutions' cost, ".to_string() + skip.describe(),
        "build": if cfg!(debug_assertions) { "debug" } else { "release" },
        "rows": rows,
    });
    std::fs::write(
        out.join("bench-simulate.json"),
        serde_json::to_vec_pretty(&json)?,
    )?;
    Ok(rows)
}
