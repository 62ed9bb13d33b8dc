//! The `--gpu-load` busy pass: at the start of every frame, a chain of
//! dependent arithmetic in one invocation, dispatched as many times in a
//! row as the load asks for (each dispatch waits for the one before), so
//! that a frame's GPU time can be put at a chosen share of the refresh on
//! any machine, for the pacing benchmark and the windowed timing tests. The
//! time a dispatch takes is measured when the pass is made. It reads and
//! writes no image: the recorder needs no barrier for it.

use crate::gpu::barrier::memory_barrier;
use crate::gpu::bound_set::{bind, BoundSets, Resource};
use crate::gpu::recorder::Step;
use crate::gpu::{
    Buffer, Device, MemoryLocation, Pipeline, PipelineLayout, Profiler, ShaderModule,
};
use crate::passes::bytes_of;
use anyhow::{bail, Result};
use ash::vk;
use std::sync::Arc;

/// Steps of the chain per dispatch: under llvmpipe's 65535 loop iterations
/// per invocation (shaders/busy.comp).
const STEPS: u32 = 60_000;

/// At most this many dispatches a frame (seconds of load on any device).
const MAX_DISPATCHES: u32 = 100_000;

pub struct LoadPass {
    pipeline: Pipeline,
    layout: PipelineLayout,
    bound: BoundSets,
    /// Dispatches each frame runs.
    pub dispatches: u32,
    /// Nanoseconds a dispatch takes on this device, with its barrier (measured).
    pub ns_per_dispatch: f64,
    _sink: Buffer,
    device: Arc<Device>,
}

impl LoadPass {
    pub fn new(device: &Arc<Device>) -> Result<Self> {
        let cs = vk::ShaderStageFlags::COMPUTE;
        let sink = Buffer::new(
            device,
            "load sink",
            4,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuOnly,
        )?;
        let shader = ShaderModule::from_registry(device, "busy.comp")?;
        let bound = BoundSets::one(
            device,
            "load",
            0,
            &[&shader],
            vec![bind(0, Resource::Buffer(&sink))],
        )?;
        let push = [vk::PushConstantRange {
            stage_flags: cs,
            offset: 0,
            size: 4,
        }];
        let layout = PipelineLayout::new(device, "load pipeline layout", &[bound.layout()], &push)?;
        let pipeline = Pipeline::compute(device, "load pipeline", &layout, &shader)?;
        let mut pass = LoadPass {
            pipeline,
            layout,
            bound,
            dispatches: 0,
            ns_per_dispatch: 1.0,
            _sink: sink,
            device: device.clone(),
        };
        pass.ns_per_dispatch = pass.measure_dispatch()?;
        Ok(pass)
    }

    /// How long a dispatch takes (ns): runs of two lengths timed with
    /// timestamps, their difference over their dispatches, so the fixed cost
    /// of a submission cancels; the long run grows until it takes 4 ms or
    /// more, so that the timestamps' resolution does not matter.
    fn measure_dispatch(&self) -> Result<f64> {
        let mut profiler = Profiler::new(&self.device, 2)?;
        let timed = |profiler: &mut Profiler, n: u32| -> Result<f64> {
            self.device.submit_and_wait(|cmd| {
                profiler.begin_frame(cmd);
                profiler.begin(cmd, "load")?;
                self.record(cmd, n);
                profiler.end(cmd)
            })?;
            Ok(profiler.results()?[0].ms * 1e6)
        };
        // The first dispatch compiles the shader (lavapipe JITs on first use).
        timed(&mut profiler, 1)?;
        let short = 1u32;
        let mut long = 4u32;
        let mut b = timed(&mut profiler, long)?;
        while b < 4e6 && long < MAX_DISPATCHES / 4 {
            long *= 4;
            b = timed(&mut profiler, long)?;
        }
        let a = timed(&mut profiler, short)?;
        let ns = (b - a) / (long - short) as f64;
        if !(ns.is_finite() && ns > 0.0) {
            bail!(
                "--gpu-load: the busy pass on {} took {a:.0} ns for {short} dispatch and {b:.0} ns for {long}",
                self.device.info().name
            );
        }
        Ok(ns)
    }

    /// Busy for about `ns` each frame (0: none).
    pub fn set_spin_ns(&mut self, ns: f64) {
        self.dispatches = (ns.max(0.0) / self.ns_per_dispatch)
            .round()
            .min(MAX_DISPATCHES as f64) as u32;
    }

    pub fn spin_ns(&self) -> f64 {
        self.dispatches as f64 * self.ns_per_dispatch
    }

    fn record(&self, cmd: vk::CommandBuffer, dispatches: u32) {
        let d = &self.device.raw;
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline.raw);
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                self.layout.raw,
                0,
                &[self.bound.set(0)],
                &[],
            );
            d.cmd_push_constants(
                cmd,
                self.layout.raw,
                vk::ShaderStageFlags::COMPUTE,
                0,
                bytes_of(&STEPS),
            );
        }
        for k in 0..dispatches {
            if k > 0 {
                // An execution dependency only: each dispatch after the last,
                // so that the load adds up in time on a GPU that would run
                // them side by side.
                let compute = vk::PipelineStageFlags2::COMPUTE_SHADER;
                memory_barrier(
                    &self.device,
                    cmd,
                    (compute, vk::AccessFlags2::NONE),
                    (compute, vk::AccessFlags2::NONE),
                );
            }
            unsafe { d.cmd_dispatch(cmd, 1, 1, 1) };
        }
    }

    /// The busy work, timed as "load".
    pub fn steps(&self) -> Vec<Step<'_>> {
        let dispatches = self.dispatches;
        vec![Step::new(Some("load"), vec![], move |cmd| {
            self.record(cmd, dispatches);
            Ok(())
        })]
    }
}
