//! Scene pass: every (eye, plane) view in multiview passes of at most
//! maxMultiviewViewCount views, into a layered linear colour image and a
//! layered reversed-Z depth image. Optionally applies the depth filter in the
//! fragment shader ("fused"), which saves the filter pass's memory traffic.

use super::bytes_of;
use super::filter_params::DepthFilterGpu;
use super::scene_background::{background_layers, record_clear};
use super::scene_geometry::SceneGeometry;
use super::scene_objects::SceneObjects;
use super::scene_textures::SceneTextures;
use crate::frame_plan::ViewLayout;
use crate::gpu::bound_set::{bind, BoundSets, Resource};
use crate::gpu::image::ImageView;
use crate::gpu::recorder::{ImageUse, Step};
use crate::gpu::{
    Access, Buffer, Device, GraphicsDesc, Image, Pipeline, PipelineLayout, ShaderModule,
};
use crate::optics::StoredDepthFilter;
use crate::scene::Scene;
use anyhow::{Context, Result};
use ash::vk;
use glam::{Mat4, Vec4};
use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::Arc;

#[repr(C)]
#[derive(Clone, Copy)]
pub(crate) struct ViewGpu {
    pub(crate) matrix: Mat4,
    /// The eye's nodal point (w unused), for the specular half vector.
    pub(crate) eye_position: Vec4,
    pub(crate) plane: u32,
    pub(crate) eye: u32,
    pub(crate) pad: [u32; 2],
}

/// Which optional paths the scene pass's fragment shader was built with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneVariant {
    /// Procedural checkerboard (`CHECKER`).
    pub checker: bool,
    /// Diffuse maps sampled from images (`TEXTURES`).
    pub textures: bool,
    /// The Blinn-Phong term, from each view's own eye (`SPECULAR`).
    pub specular: bool,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub(crate) struct LightingGpu {
    pub(crate) light_dir: Vec4,
    pub(crate) light: Vec4,
    pub(crate) ambient: Vec4,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub(crate) struct Push {
    pub(crate) object: u32,
    pub(crate) view_base: u32,
    pub(crate) fused: u32,
}

pub struct ScenePass {
    /// One pipeline per view count (the view mask is pipeline state).
    pipelines: BTreeMap<u32, Pipeline>,
    layout: PipelineLayout,
    /// Only with the texture path.
    textures: Option<SceneTextures>,
    /// Set 0, one per frame slot (each binds that slot's object buffer).
    bound: BoundSets,
    geometry: SceneGeometry,
    objects: SceneObjects,
    _views: Buffer,
    _lighting: Buffer,
    _filter: Buffer,
    passes: Vec<Range<usize>>,
    /// Per multiview pass, views of its layers (they hold the images).
    colour_views: Vec<ImageView>,
    depth_views: Vec<ImageView>,
    colour: Arc<Image>,
    depth: Arc<Image>,
    extent: vk::Extent2D,
    viewport: vk::Viewport,
    variant: SceneVariant,
    /// Per layer, the background's share (None: black, cleared by the pass).
    background: Option<Vec<[f32; 4]>>,
    fused: bool,
    device: Arc<Device>,
}

/// The per-view constants the shaders read.
fn views_gpu(layout: &ViewLayout) -> Vec<ViewGpu> {
    layout
        .views
        .iter()
        .map(|v| ViewGpu {
            matrix: v.matrix,
            eye_position: v.eye_position.extend(1.0),
            plane: v.plane as u32,
            eye: v.eye as u32,
            pad: [0; 2],
        })
        .collect()
}

/// What the scene calls for, as shader variant and `#define`s: no texture
/// lookup, image, sampler or set without "textures", no Blinn-Phong code
/// without "specular".
fn variant_of(scene: &Scene) -> (SceneVariant, Vec<(&'static str, &'static str)>) {
    let effects = scene.effects();
    let variant = SceneVariant {
        checker: effects.checker,
        textures: effects.textures,
        specular: effects.specular,
    };
    let mut defines = Vec::new();
    for (on, name) in [
        (variant.checker, "CHECKER"),
        (variant.textures, "TEXTURES"),
        (variant.specular, "SPECULAR"),
    ] {
        if on {
            defines.push((name, "1"));
        }
    }
    (variant, defines)
}

impl ScenePass {
    /// `fused`: weight radiance by the depth filter here (`filter` None =
    /// weight 1). `slots`: frames in flight (one object buffer each).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        device: &Arc<Device>,
        layout: &ViewLayout,
        scene: &Scene,
        colour: &Arc<Image>,
        depth: &Arc<Image>,
        filter: Option<&StoredDepthFilter>,
        fused: bool,
        slots: usize,
    ) -> Result<Self> {
        Self::build(
            device, layout, scene, colour, depth, filter, fused, slots, false,
        )
    }

    /// Unfiltered radiance, one frame slot, and every multiview pass drawing
    /// into the first layers of `colour` and `depth` (as many as its views),
    /// one pass at a time ([`Self::pass_steps`]): many views through a few
    /// layers, for the pupil reference (src/passes/pupil_pass.rs).
    pub fn reusing_layers(
        device: &Arc<Device>,
        layout: &ViewLayout,
        scene: &Scene,
        colour: &Arc<Image>,
        depth: &Arc<Image>,
    ) -> Result<Self> {
        Self::build(device, layout, scene, colour, depth, None, false, 1, true)
    }

    #[allow(clippy::too_many_arguments)]
    fn build(
        device: &Arc<Device>,
        layout: &ViewLayout,
        scene: &Scene,
        colour: &Arc<Image>,
        depth: &Arc<Image>,
        filter: Option<&StoredDepthFilter>,
        fused: bool,
        slots: usize,
        reuse_layers: bool,
    ) -> Result<Self> {
        let geometry = SceneGeometry::new(device, scene)?;
        let objects = SceneObjects::new(device, scene, slots)?;
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let views_buf =
            Buffer::with_data(device, "scene views", as_bytes(&views_gpu(layout)), storage)?;
        let lighting = LightingGpu {
            light_dir: scene.light_dir.normalize().extend(0.0),
            light: scene.light.extend(0.0),
            ambient: scene.ambient.extend(0.0),
        };
        let lighting_buf = Buffer::with_data(
            device,
            "scene lighting",
            bytes_of(&lighting),
            vk::BufferUsageFlags::UNIFORM_BUFFER,
        )?;
        let filter_gpu = DepthFilterGpu::new(filter, layout.planes)?;
        let filter_buf =
            Buffer::with_data(device, "scene depth filter", bytes_of(&filter_gpu), storage)?;

        let (variant, defines) = variant_of(scene);
        let vs = ShaderModule::from_registry_with(device, "scene.vert", &defines)?;
        let fs = ShaderModule::from_registry_with(device, "scene.frag", &defines)?;
        // Set 0: one per frame slot, each with that slot's objects.
        let sets: Vec<_> = (0..objects.slots())
            .map(|slot| {
                vec![
                    bind(0, Resource::Buffer(&geometry.vertices)),
                    bind(1, Resource::Buffer(&views_buf)),
                    bind(2, Resource::Buffer(objects.buffer(slot))),
                    bind(3, Resource::Buffer(&lighting_buf)),
                    bind(4, Resource::Buffer(&filter_buf)),
                ]
            })
            .collect();
        let bound = BoundSets::new(device, "scene", 0, &[&vs, &fs], &sets)?;
        let textures = if variant.textures {
            Some(SceneTextures::new(device, &fs, &scene.textures)?)
        } else {
            None
        };
        let mut set_layouts = vec![bound.layout()];
        set_layouts.extend(textures.as_ref().map(|t| t.bound.layout()));
        let push = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
            offset: 0,
            size: std::mem::size_of::<Push>() as u32,
        }];
        let pipeline_layout =
            PipelineLayout::new(device, "scene pipeline layout", &set_layouts, &push)?;
        let pipelines = Self::pipelines(
            device,
            layout,
            &pipeline_layout,
            [&vs, &fs],
            [colour.desc.format, depth.desc.format],
        )?;
        let mut colour_views = Vec::new();
        let mut depth_views = Vec::new();
        for r in &layout.passes {
            let first = if reuse_layers { 0 } else { r.start as u32 };
            colour_views.push(colour.range_view(first, r.len() as u32)?);
            depth_views.push(depth.range_view(first, r.len() as u32)?);
        }
        Ok(ScenePass {
            pipelines,
            layout: pipeline_layout,
            textures,
            bound,
            geometry,
            objects,
            _views: views_buf,
            _lighting: lighting_buf,
            _filter: filter_buf,
            passes: layout.passes.clone(),
            colour_views,
            depth_views,
            colour: colour.clone(),
            depth: depth.clone(),
            extent: vk::Extent2D {
                width: layout.extent[0],
                height: layout.extent[1],
            },
            variant,
            background: background_layers(scene, layout, filter, fused),
            viewport: vk::Viewport {
                x: layout.viewport_offset[0] as f32,
                y: layout.viewport_offset[1] as f32,
                width: layout.viewport_size[0] as f32,
                height: layout.viewport_size[1] as f32,
                min_depth: 0.0,
                max_depth: 1.0,
            },
            fused,
            device: device.clone(),
        })
    }

    /// One pipeline per distinct view count of the multiview passes.
    fn pipelines(
        device: &Arc<Device>,
        layout: &ViewLayout,
        pipeline_layout: &PipelineLayout,
        [vs, fs]: [&ShaderModule; 2],
        [colour_format, depth_format]: [vk::Format; 2],
    ) -> Result<BTreeMap<u32, Pipeline>> {
        let mut pipelines = BTreeMap::new();
        for r in &layout.passes {
            let count = r.len() as u32;
            if pipelines.contains_key(&count) {
                continue;
            }
            let p = Pipeline::graphics(
                device,
                &format!("scene pipeline ({count} views)"),
                pipeline_layout,
                &GraphicsDesc {
                    vertex: vs,
                    fragment: fs,
                    color_formats: &[colour_format],
                    depth_format: Some(depth_format),
                    view_mask: (1u32 << count) - 1,
                    // Reversed Z: nearer is larger.
                    depth_compare: vk::CompareOp::GREATER,
                    cull_mode: vk::CullModeFlags::NONE,
                    topology: vk::PrimitiveTopology::TRIANGLE_LIST,
                },
            )?;
            pipelines.insert(count, p);
        }
        Ok(pipelines)
    }

    /// Whether the fragment shader was built with a texture path (checker or maps).
    pub fn textured(&self) -> bool {
        self.variant.checker || self.variant.textures
    }

    /// The optional paths the fragment shader was built with.
    pub fn variant(&self) -> SceneVariant {
        self.variant
    }

    /// Texture images uploaded (0: no image, sampler or set for maps).
    pub fn texture_images(&self) -> usize {
        self.textures.as_ref().map_or(0, SceneTextures::images)
    }

    /// Whether anything is uploaded per frame (only for animated scenes).
    pub fn animated(&self) -> bool {
        self.objects.animated()
    }

    /// Changes object `object` in place (a `set`); see [`SceneObjects::change`].
    pub fn change(&mut self, object: usize, change: &crate::scene::adjust::Change) -> Result<()> {
        self.objects.change(object, change)
    }

    /// Brings slot `slot`'s objects up to the changes made; see [`SceneObjects::sync`].
    pub fn sync(&mut self, slot: usize) -> Result<()> {
        self.objects.sync(slot)
    }

    /// Animates frame slot `slot` to time `t` (s); see [`SceneObjects::set_time`].
    pub fn set_time(&mut self, slot: usize, t: f64) -> Result<()> {
        self.objects.set_time(slot, t)
    }

    /// The pass's steps for frame slot `slot`: the background clear (when the
    /// background is not black), then the multiview passes, which clear
    /// depth to 0 (infinity) and colour to black unless the background was.
    pub fn steps(&self, slot: usize) -> Vec<Step<'_>> {
        self.steps_of(slot, 0..self.passes.len(), self.background.as_deref())
    }

    /// Multiview pass `k` alone, with its background clear, into the first
    /// layers (built by [`Self::reusing_layers`]).
    pub fn pass_steps(&self, slot: usize, k: usize) -> Vec<Step<'_>> {
        let r = self.passes[k].clone();
        let background = self.background.as_ref().map(|bg| &bg[r]);
        self.steps_of(slot, k..k + 1, background)
    }

    /// Multiview passes `which`, after clearing the first layers to `background`.
    fn steps_of<'a>(
        &'a self,
        slot: usize,
        which: Range<usize>,
        background: Option<&'a [[f32; 4]]>,
    ) -> Vec<Step<'a>> {
        let mut steps = Vec::new();
        if let Some(bg) = background {
            let dst = ImageUse::new(&self.colour, Access::TransferWrite);
            steps.push(Step::new(Some("scene"), vec![dst], move |cmd| {
                record_clear(&self.device, cmd, (&self.colour, dst), bg);
                Ok(())
            }));
        }
        let attachments = [
            ImageUse::new(&self.colour, Access::ColorAttachmentWrite),
            ImageUse::new(&self.depth, Access::DepthAttachmentWrite),
        ];
        steps.push(Step::new(Some("scene"), attachments.to_vec(), move |cmd| {
            self.record_passes(cmd, slot, which, attachments)
        }));
        steps
    }

    fn record_passes(
        &self,
        cmd: vk::CommandBuffer,
        slot: usize,
        which: Range<usize>,
        [colour_use, depth_use]: [ImageUse; 2],
    ) -> Result<()> {
        let d = &self.device.raw;
        let load = if self.background.is_some() {
            vk::AttachmentLoadOp::LOAD
        } else {
            vk::AttachmentLoadOp::CLEAR
        };
        let set = self.bound.set(slot);
        for (k, r) in self.passes.iter().enumerate() {
            if !which.contains(&k) {
                continue;
            }
            let count = r.len() as u32;
            let colour = [vk::RenderingAttachmentInfo::default()
                .image_view(self.colour_views[k].raw)
                .image_layout(colour_use.layout())
                .load_op(load)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue {
                    color: vk::ClearColorValue {
                        float32: [0.0, 0.0, 0.0, 1.0],
                    },
                })];
            let depth = vk::RenderingAttachmentInfo::default()
                .image_view(self.depth_views[k].raw)
                .image_layout(depth_use.layout())
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue {
                    depth_stencil: vk::ClearDepthStencilValue {
                        depth: 0.0,
                        stencil: 0,
                    },
                });
            let info = vk::RenderingInfo::default()
                .render_area(vk::Rect2D {
                    offset: vk::Offset2D::default(),
                    extent: self.extent,
                })
                .layer_count(1)
                .view_mask((1u32 << count) - 1)
                .color_attachments(&colour)
                .depth_attachment(&depth);
            let pipeline = self
                .pipelines
                .get(&count)
                .context("no scene pipeline for this view count")?;
            unsafe {
                d.cmd_begin_rendering(cmd, &info);
                d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline.raw);
                // Guard-band viewport; the scissor keeps the layer.
                d.cmd_set_viewport(cmd, 0, &[self.viewport]);
                d.cmd_set_scissor(
                    cmd,
                    0,
                    &[vk::Rect2D {
                        offset: vk::Offset2D::default(),
                        extent: self.extent,
                    }],
                );
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::GRAPHICS,
                    self.layout.raw,
                    0,
                    &[set],
                    &[],
                );
                d.cmd_bind_index_buffer(cmd, self.geometry.indices.raw, 0, vk::IndexType::UINT32);
                for draw in &self.geometry.draws {
                    if let Some(t) = &self.textures {
                        d.cmd_bind_descriptor_sets(
                            cmd,
                            vk::PipelineBindPoint::GRAPHICS,
                            self.layout.raw,
                            1,
                            &[t.set(draw.texture)],
                            &[],
                        );
                    }
                    let push = Push {
                        object: draw.object,
                        view_base: r.start as u32,
                        fused: self.fused as u32,
                    };
                    d.cmd_push_constants(
                        cmd,
                        self.layout.raw,
                        vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
                        0,
                        bytes_of(&push),
                    );
                    d.cmd_draw_indexed(
                        cmd,
                        draw.index_count,
                        1,
                        draw.first_index,
                        draw.vertex_offset,
                        0,
                    );
                }
                d.cmd_end_rendering(cmd);
            }
        }
        Ok(())
    }
}

fn as_bytes<T: Copy>(v: &[T]) -> &[u8] {
    crate::gpu::buffer::as_bytes(v)
}

// The std430 layout the shaders declare.
const _: () = assert!(std::mem::size_of::<ViewGpu>() == 96);
