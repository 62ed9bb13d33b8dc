//! The decomposition on the GPU: the CPU's operator handed to
//! `crate::passes::decompose_pass` as plain data (the resamplers' taps and
//! their transpose, the OTFs on the full padded grid, the weights, bounds
//! and step), so that both processors solve one problem, and one eye solved
//! in one submission.
//!
//! The operator's plan must be padded to powers of two
//! (`crate::sim::frequency::Padding::PowerOfTwo`): the per-frequency solve
//! depends on the padded size (its problem is circular), so the CPU and
//! GPU agree only on one.

use super::closed_form::MU;
use super::operator::{Images, Operator};
use crate::gpu::recorder::Recorder;
use crate::gpu::{Device, Profiler};
use crate::passes::decompose_pass::{DecomposeInputs, DecomposePass, History};
use crate::passes::fft_pass::MAX_LEN;
use anyhow::{bail, Result};
use std::sync::Arc;
use std::time::Instant;

/// The operator's OTFs on every bin of the padded grid (row-major).
fn full_grid(op: &Operator) -> Vec<Vec<Vec<f32>>> {
    op.transfers
        .iter()
        .map(|row| row.iter().map(|t| op.plan.transfer_full(t)).collect())
        .collect()
}

/// `op` and `bounds` as the GPU pass takes them.
pub fn inputs(op: &Operator, bounds: &[f32]) -> Result<DecomposeInputs> {
    let (pw, ph) = (op.plan.pw, op.plan.ph);
    if op.complex() {
        bail!(
            "the GPU decomposition takes real OTFs; an aberrated eye's is complex (fit on the CPU)"
        );
    }
    if !(pw.is_power_of_two() && ph.is_power_of_two()) {
        bail!("the GPU decomposition needs a plan padded to powers of two, got {pw} x {ph}");
    }
    if pw.max(ph) > MAX_LEN as usize {
        bail!(
            "the eye's grid pads to {pw} x {ph}, over the GPU transform's longest line ({MAX_LEN})"
        );
    }
    Ok(DecomposeInputs {
        grid: [op.grid.width as u32, op.grid.height as u32],
        padded: [pw as u32, ph as u32],
        layer_sizes: op
            .resamplers
            .iter()
            .map(|r| [r.layer_w as u32, r.layer_h as u32])
            .collect(),
        states: op.states_d.len(),
        taps: op.resamplers.iter().map(|r| r.packed_taps()).collect(),
        readers: op.resamplers.iter().map(|r| r.readers()).collect(),
        otf: full_grid(op),
        weights: op.weights.iter().map(|&w| w as f32).collect(),
        bounds: bounds.to_vec(),
        step: (1.0 / op.lipschitz()) as f32,
        mu: MU as f32,
    })
}

/// What one eye's GPU solve gave.
pub struct GpuSolve {
    pub layers: Images,
    pub history: History,
    /// Building the pass and uploading its constants (ms).
    pub setup_ms: f64,
    /// The solve's submission, host wall time (ms).
    pub solve_ms: f64,
    /// GPU time per kind of step (timestamps), summed over the solve.
    pub gpu_ms: Vec<(String, f64)>,
}

/// Solves `op`'s problem for `targets` from `start` on `device`: the closed
/// form first where `closed_form`, then `iterations` of the monotone FISTA.
pub fn solve(
    device: &Arc<Device>,
    op: &Operator,
    targets: &Images,
    start: &Images,
    bounds: &[f32],
    closed_form: bool,
    iterations: usize,
) -> Result<GpuSolve> {
    let t0 = Instant::now();
    let mut rec = Recorder::new(device);
    let pass = DecomposePass::new(device, &mut rec, &inputs(op, bounds)?)?;
    let rgb = |ch: &Vec<Vec<f32>>| -> Vec<[f32; 3]> {
        (0..ch[0].len())
            .map(|i| [ch[0][i], ch[1][i], ch[2][i]])
            .collect()
    };
    let t: Vec<Vec<[f32; 3]>> = targets.iter().map(rgb).collect();
    let s: Vec<Vec<[f32; 3]>> = start.iter().map(rgb).collect();
    pass.upload(&mut rec, &t, &s)?;
    let setup_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t1 = Instant::now();
    let steps = pass.steps(closed_form, iterations)?;
    let mut profiler = Profiler::new(device, steps.len() as u32)?;
    device.submit_and_wait(|cmd| {
        profiler.begin_frame(cmd);
        rec.record(cmd, Some(&mut profiler), steps)
    })?;
    let solve_ms = t1.elapsed().as_secs_f64() * 1e3;
    let mut gpu_ms: Vec<(String, f64)> = Vec::new();
    for t in profiler.results()? {
        match gpu_ms.iter_mut().find(|(n, _)| *n == t.name) {
            Some((_, ms)) => *ms += t.ms,
            None => gpu_ms.push((t.name, t.ms)),
        }
    }
    let layers = pass
        .read_layers(&mut rec)?
        .into_iter()
        .map(|l| (0..3).map(|c| l.iter().map(|p| p[c]).collect()).collect())
        .collect();
    let history = pass.read_history(&mut rec, iterations)?;
    Ok(GpuSolve {
        layers,
        history,
        setup_ms,
        solve_ms,
        gpu_ms,
    })
}
