//! The pupil reference's GPU part: the scene drawn unfiltered from every
//! pupil viewpoint of every accommodation state (the scene pass's shaders,
//! at most `maxMultiviewViewCount` viewpoints per multiview pass, into that
//! many rgba32f layers), each pass's layers added into one f32 sum image by
//! a compute step, the state's last pass dividing by K. The viewpoints and
//! what the sum means: src/sim/pupil_reference.rs.

use super::scene_pass::ScenePass;
use super::{bytes_of, groups};
use crate::frame_plan::ViewLayout;
use crate::gpu::bound_set::{bind, BoundImage, BoundSets, Resource};
use crate::gpu::recorder::{Recorder, Step};
use crate::gpu::{Access, Device, Image, ImageDesc, Pipeline, PipelineLayout, ShaderModule};
use crate::scene::Scene;
use anyhow::{bail, Result};
use ash::vk;
use std::ops::Range;
use std::sync::Arc;

#[repr(C)]
#[derive(Clone, Copy)]
pub(crate) struct Push {
    pub(crate) size: [u32; 2],
    pub(crate) count: u32,
    pub(crate) first: u32,
    pub(crate) scale: f32,
}

pub struct PupilPass {
    work: PupilWork,
    /// The states of the pass's images, apart from the work whose steps it
    /// records (the steps borrow the one, recording borrows the other).
    recorder: Recorder,
}

struct PupilWork {
    scene: ScenePass,
    pipeline: Pipeline,
    layout: PipelineLayout,
    /// The viewpoints read, the sum written.
    bound: BoundSets,
    /// Per state, its multiview passes (indices into the layout's passes).
    states: Vec<Range<usize>>,
    /// Per multiview pass, its push constants.
    pushes: Vec<Push>,
    _depth: Arc<Image>,
    sum: Arc<Image>,
    device: Arc<Device>,
}

impl PupilPass {
    /// `layout`: every viewpoint of every state, as [`ViewLayout::uniform`]
    /// made it; `state_views`: each state's views (consecutive, in order;
    /// no multiview pass may span two states).
    pub fn new(
        device: &Arc<Device>,
        layout: &ViewLayout,
        state_views: &[Range<usize>],
        scene: &Scene,
    ) -> Result<Self> {
        let [w, h] = layout.extent;
        let batch = layout.passes.iter().map(|r| r.len()).max().unwrap_or(1) as u32;
        let views = Arc::new(Image::new(
            device,
            "pupil viewpoints",
            ImageDesc {
                width: w,
                height: h,
                layers: batch,
                format: vk::Format::R32G32B32A32_SFLOAT,
                // TRANSFER_DST: the scene pass clears layers for a background.
                usage: vk::ImageUsageFlags::COLOR_ATTACHMENT
                    | vk::ImageUsageFlags::STORAGE
                    | vk::ImageUsageFlags::TRANSFER_DST,
            },
        )?);
        let depth = Arc::new(Image::new(
            device,
            "pupil viewpoints: depth",
            ImageDesc {
                width: w,
                height: h,
                layers: batch,
                format: vk::Format::D32_SFLOAT,
                usage: vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
            },
        )?);
        let sum = Arc::new(Image::new(
            device,
            "pupil sum",
            ImageDesc {
                width: w,
                height: h,
                layers: 1,
                format: vk::Format::R32G32B32A32_SFLOAT,
                usage: vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_SRC,
            },
        )?);
        let scene_pass = ScenePass::reusing_layers(device, layout, scene, &views, &depth)?;

        // Which passes belong to which state, and each pass's constants.
        let mut states = Vec::new();
        let mut pushes = Vec::new();
        for sv in state_views {
            let first = pushes.len();
            let k = sv.len();
            for r in layout.passes.iter().filter(|r| sv.contains(&r.start)) {
                if r.end > sv.end {
                    bail!("a multiview pass spans two states ({r:?}, state {sv:?})");
                }
                pushes.push(Push {
                    size: [w, h],
                    count: r.len() as u32,
                    first: (r.start == sv.start) as u32,
                    scale: if r.end == sv.end { 1.0 / k as f32 } else { 1.0 },
                });
            }
            if k == 0 || pushes.len() == first {
                bail!("state views {sv:?}: no viewpoint");
            }
            states.push(first..pushes.len());
        }
        if states.last().map_or(0, |s| s.end) != layout.passes.len() {
            bail!("the layout's passes are not the states' views");
        }

        let shader = ShaderModule::from_registry(device, "pupil_accumulate.comp")?;
        let bound = BoundSets::one(
            device,
            "pupil",
            0,
            &[&shader],
            vec![
                bind(
                    0,
                    Resource::StorageImage(BoundImage::array(&views, Access::ComputeShaderRead)),
                ),
                bind(
                    1,
                    Resource::StorageImage(BoundImage::single(&sum, Access::ComputeShaderWrite)?),
                ),
            ],
        )?;
        let cs = vk::ShaderStageFlags::COMPUTE;
        let push = [vk::PushConstantRange {
            stage_flags: cs,
            offset: 0,
            size: std::mem::size_of::<Push>() as u32,
        }];
        let pipeline_layout =
            PipelineLayout::new(device, "pupil pipeline layout", &[bound.layout()], &push)?;
        let pipeline = Pipeline::compute(device, "pupil accumulate", &pipeline_layout, &shader)?;
        Ok(PupilPass {
            work: PupilWork {
                scene: scene_pass,
                pipeline,
                layout: pipeline_layout,
                bound,
                states,
                pushes,
                _depth: depth,
                sum,
                device: device.clone(),
            },
            recorder: Recorder::new(device),
        })
    }

    /// Renders state `s` and reads its mean back: RGBA f32, row-major from
    /// the top row, `extent` pixels.
    pub fn render(&mut self, s: usize) -> Result<Vec<f32>> {
        if s >= self.work.states.len() {
            bail!("state {s} of {}", self.work.states.len());
        }
        self.recorder.submit_and_wait(self.work.steps(s))?;
        let bytes = self.recorder.readback(&self.work.sum)?;
        Ok(crate::gpu::buffer::f32s_from_bytes(&bytes))
    }
}

impl PupilWork {
    /// State `s`'s steps: each multiview pass of its viewpoints, then its
    /// layers added into the sum.
    fn steps(&self, s: usize) -> Vec<Step<'_>> {
        let mut steps = Vec::new();
        for k in self.states[s].clone() {
            steps.extend(self.scene.pass_steps(0, k));
            let push = self.pushes[k];
            steps.push(Step::new(
                Some("pupil accumulate"),
                self.bound.uses(0),
                move |cmd| {
                    self.record_accumulate(cmd, &push);
                    Ok(())
                },
            ));
        }
        steps
    }

    fn record_accumulate(&self, cmd: vk::CommandBuffer, push: &Push) {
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
                bytes_of(push),
            );
            d.cmd_dispatch(cmd, groups(push.size[0]), groups(push.size[1]), 1);
        }
    }
}
