//! The frame recorder: the one place that orders passes and records the
//! barriers between them.
//!
//! A pass describes its work as [`Step`]s, each declaring the images it reads
//! and writes as an [`Access`] (stage, access mask and layout). The recorder
//! keeps every image's last access across command buffers and submissions
//! (one queue, so a barrier orders against everything submitted before it),
//! and before each step records one barrier batch that takes each declared
//! image from its last access to the declared one. No pass and no window
//! code tracks image state or records a barrier itself (after kajiya's render
//! graph, `kajiya-rg/src/hl.rs`, much smaller: one queue, no aliasing, steps
//! run in the order given).
//!
//! Images first seen by the recorder start `Undefined` (contents discarded).
//! Swapchain images are *external*: their state is forgotten after each
//! submission, since every acquire hands them back undefined.

use super::barrier::image_barriers;
use super::{Access, Device, Image, Profiler};
use anyhow::Result;
use ash::vk;
use std::collections::HashMap;
use std::sync::Arc;

/// One image (or a swapchain image) as a step uses it.
#[derive(Clone, Copy, Debug)]
pub struct ImageUse {
    pub image: vk::Image,
    pub range: vk::ImageSubresourceRange,
    pub access: Access,
    /// A swapchain image: forgotten when the submission is recorded.
    pub external: bool,
}

impl ImageUse {
    /// All layers of `image`, used as `access`.
    pub fn new(image: &Image, access: Access) -> Self {
        ImageUse {
            image: image.raw,
            range: image.full_range(),
            access,
            external: false,
        }
    }

    /// A single-layer colour image the recorder does not own (a swapchain image).
    pub fn external(image: vk::Image, access: Access) -> Self {
        ImageUse {
            image,
            range: vk::ImageSubresourceRange {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                base_mip_level: 0,
                level_count: 1,
                base_array_layer: 0,
                layer_count: 1,
            },
            access,
            external: true,
        }
    }

    /// The layout the image is in while the step runs: what the step's
    /// commands name.
    pub fn layout(&self) -> vk::ImageLayout {
        self.access.layout()
    }
}

/// Records a step's commands; its declared images are ready when it runs.
pub type Record<'a> = Box<dyn FnOnce(vk::CommandBuffer) -> Result<()> + 'a>;

/// One piece of a pass: what it uses, and the commands it records.
pub struct Step<'a> {
    /// Timer the step's GPU time goes to (consecutive steps of one name share
    /// one timed span); None: not timed.
    pub timer: Option<&'static str>,
    pub uses: Vec<ImageUse>,
    pub record: Record<'a>,
}

impl<'a> Step<'a> {
    pub fn new(
        timer: Option<&'static str>,
        uses: Vec<ImageUse>,
        record: impl FnOnce(vk::CommandBuffer) -> Result<()> + 'a,
    ) -> Self {
        Step {
            timer,
            uses,
            record: Box::new(record),
        }
    }

    /// A step that records nothing and only puts images into a state (e.g.
    /// a swapchain image into `Present` at the end of a frame).
    pub fn transition(uses: Vec<ImageUse>) -> Self {
        Step::new(None, uses, |_| Ok(()))
    }
}

/// Every image's last access, and the barriers that follow from the steps.
pub struct Recorder {
    states: HashMap<vk::Image, Access>,
    /// Barriers recorded so far (what the tests of the recorder count).
    pub barriers: u64,
    device: Arc<Device>,
}

impl Recorder {
    pub fn new(device: &Arc<Device>) -> Self {
        Recorder {
            states: HashMap::new(),
            barriers: 0,
            device: device.clone(),
        }
    }

    /// How `image` was last used (`Undefined` if never).
    pub fn state(&self, image: &Image) -> Access {
        self.states
            .get(&image.raw)
            .copied()
            .unwrap_or(Access::Undefined)
    }

    /// Records `steps` into a one-shot command buffer, submits it and waits
    /// (uploads, readbacks, work outside the frame ring).
    pub fn submit_and_wait(&mut self, steps: Vec<Step<'_>>) -> Result<()> {
        let device = self.device.clone();
        device.submit_and_wait(|cmd| self.record(cmd, None, steps))
    }

    /// Records `steps` into `cmd` in order, each preceded by the barriers its
    /// declarations need, timing the named ones with `profiler`.
    pub fn record(
        &mut self,
        cmd: vk::CommandBuffer,
        mut profiler: Option<&mut Profiler>,
        steps: Vec<Step<'_>>,
    ) -> Result<()> {
        let mut open: Option<&'static str> = None;
        let mut external = Vec::new();
        for step in steps {
            if open.is_some() && open != step.timer {
                if let Some(p) = profiler.as_deref_mut() {
                    p.end(cmd)?;
                }
                open = None;
            }
            if open.is_none() {
                if let (Some(name), Some(p)) = (step.timer, profiler.as_deref_mut()) {
                    p.begin(cmd, name)?;
                    open = Some(name);
                }
            }
            // The step's barriers count as its own cost: timed after them,
            // lavapipe's copies came out faster than memory (BENCHMARKS.md).
            self.transition(cmd, &step.uses);
            external.extend(step.uses.iter().filter(|u| u.external).map(|u| u.image));
            (step.record)(cmd)?;
        }
        if open.is_some() {
            if let Some(p) = profiler {
                p.end(cmd)?;
            }
        }
        for image in external {
            self.states.remove(&image);
        }
        Ok(())
    }

    /// One barrier batch taking every declared image to its declared access.
    /// A write after anything, or a change of layout or stage, needs a
    /// barrier; a read after the same read does not.
    fn transition(&mut self, cmd: vk::CommandBuffer, uses: &[ImageUse]) {
        let mut batch = Vec::new();
        for u in uses {
            let prev = self
                .states
                .get(&u.image)
                .copied()
                .unwrap_or(Access::Undefined);
            if prev != u.access || u.access.writes() {
                batch.push((u.image, u.range, prev, u.access));
            }
            self.states.insert(u.image, u.access);
        }
        if !batch.is_empty() {
            self.barriers += batch.len() as u64;
            image_barriers(&self.device, cmd, &batch);
        }
    }
}
