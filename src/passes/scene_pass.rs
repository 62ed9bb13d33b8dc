//! Scene pass: every (eye, plane) view in multiview passes of at most
//! maxMultiviewViewCount views, into a layered linear colour image and a
//! layered reversed-Z depth image. Optionally applies the depth filter in the
//! fragment shader ("fused"), which saves the filter pass's memory traffic.

use super::bytes_of;
use super::filter_params::DepthFilterGpu;
use super::scene_textures::SceneTextures;
use crate::gpu::barrier::image_barrier;
use crate::gpu::descriptor::{self, DescriptorPool, DescriptorSetLayout};
use crate::gpu::image::ImageView;
use crate::gpu::{
    Access, Buffer, Device, GraphicsDesc, Image, Pipeline, PipelineLayout, ShaderModule,
};
use crate::optics::StoredDepthFilter;
use crate::render::layout::ViewLayout;
use crate::scene::{Scene, Spin, Translation, Vertex};
use anyhow::{Context, Result};
use ash::vk;
use glam::{Mat3, Mat4, Vec4};
use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::Arc;

#[repr(C)]
#[derive(Clone, Copy)]
struct ViewGpu {
    matrix: Mat4,
    /// The eye's nodal point (w unused), for the specular half vector.
    eye_position: Vec4,
    plane: u32,
    eye: u32,
    pad: [u32; 2],
}

#[repr(C)]
#[derive(Clone, Copy)]
struct ObjectGpu {
    model: Mat4,
    normal: Mat4,
    colour_checker: Vec4,
    specular_shininess: Vec4,
    unlit: u32,
    /// Index of its map, or NO_TEXTURE.
    texture: u32,
    pad: [u32; 2],
}

const NO_TEXTURE: u32 = u32::MAX;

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
struct LightingGpu {
    light_dir: Vec4,
    light: Vec4,
    ambient: Vec4,
}

#[repr(C)]
#[derive(Clone, Copy)]
struct Push {
    object: u32,
    view_base: u32,
    fused: u32,
}

struct Draw {
    object: u32,
    texture: Option<usize>,
    first_index: u32,
    index_count: u32,
    vertex_offset: i32,
}

pub struct ScenePass {
    /// One pipeline per view count (the view mask is pipeline state).
    pipelines: BTreeMap<u32, Pipeline>,
    layout: PipelineLayout,
    /// Only with the texture path.
    textures: Option<SceneTextures>,
    _set_layout: DescriptorSetLayout,
    _pool: DescriptorPool,
    set: vk::DescriptorSet,
    _vertices: Buffer,
    indices: Buffer,
    _views: Buffer,
    objects: Buffer,
    objects_gpu: Vec<ObjectGpu>,
    spins: Vec<Spin>,
    translations: Vec<Translation>,
    /// Objects that move, each once.
    moving: Vec<usize>,
    _lighting: Buffer,
    _filter: Buffer,
    draws: Vec<Draw>,
    passes: Vec<Range<usize>>,
    colour_views: Vec<ImageView>,
    depth_views: Vec<ImageView>,
    extent: vk::Extent2D,
    viewport: vk::Viewport,
    variant: SceneVariant,
    /// Per layer, the background's share (None: black, cleared by the pass).
    background: Option<Vec<[f32; 4]>>,
    colour_image: vk::Image,
    colour_layers: u32,
    fused: bool,
    device: Arc<Device>,
}

impl ScenePass {
    /// `fused`: weight radiance by the depth filter here (`filter` None = weight 1).
    pub fn new(
        device: &Arc<Device>,
        layout: &ViewLayout,
        scene: &Scene,
        colour: &Image,
        depth: &Image,
        filter: Option<&StoredDepthFilter>,
        fused: bool,
    ) -> Result<Self> {
        // Geometry: every mesh in one vertex and one index buffer.
        let mut vertices: Vec<Vertex> = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        let mut ranges = Vec::new();
        for m in &scene.meshes {
            ranges.push((
                indices.len() as u32,
                m.indices.len() as u32,
                vertices.len() as i32,
            ));
            vertices.extend_from_slice(&m.vertices);
            indices.extend_from_slice(&m.indices);
        }
        if vertices.is_empty() || indices.is_empty() {
            anyhow::bail!("scene '{}' has nothing to draw", scene.name);
        }
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let vertex_buf =
            Buffer::device_local_with_data(device, "scene vertices", as_bytes(&vertices), storage)?;
        let index_buf = Buffer::device_local_with_data(
            device,
            "scene indices",
            as_bytes(&indices),
            vk::BufferUsageFlags::INDEX_BUFFER,
        )?;
        let views: Vec<ViewGpu> = layout
            .views
            .iter()
            .map(|v| ViewGpu {
                matrix: v.matrix,
                eye_position: v.eye_position.extend(1.0),
                plane: v.plane as u32,
                eye: v.eye as u32,
                pad: [0; 2],
            })
            .collect();
        let objects: Vec<ObjectGpu> = scene
            .objects
            .iter()
            .map(|o| ObjectGpu {
                model: o.model,
                normal: Mat4::from_mat3(Mat3::from_mat4(o.model).inverse().transpose()),
                colour_checker: o.material.colour.extend(o.material.checker),
                specular_shininess: o.material.specular.extend(o.material.shininess),
                unlit: o.material.unlit as u32,
                texture: o.material.texture.map_or(NO_TEXTURE, |t| t as u32),
                pad: [0; 2],
            })
            .collect();
        let lighting = LightingGpu {
            light_dir: scene.light_dir.normalize().extend(0.0),
            light: scene.light.extend(0.0),
            ambient: scene.ambient.extend(0.0),
        };
        let views_buf = Buffer::with_data(device, "scene views", as_bytes(&views), storage)?;
        let objects_buf = Buffer::with_data(device, "scene objects", as_bytes(&objects), storage)?;
        let lighting_buf = Buffer::with_data(
            device,
            "scene lighting",
            bytes_of(&lighting),
            vk::BufferUsageFlags::UNIFORM_BUFFER,
        )?;
        let filter_gpu = DepthFilterGpu::new(filter, layout.planes)?;
        let filter_buf =
            Buffer::with_data(device, "scene depth filter", bytes_of(&filter_gpu), storage)?;

        let vf = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT;
        let sb = vk::DescriptorType::STORAGE_BUFFER;
        let set_layout = DescriptorSetLayout::new(
            device,
            "scene set layout",
            &[
                descriptor::binding(0, sb, vf),
                descriptor::binding(1, sb, vf),
                descriptor::binding(2, sb, vf),
                descriptor::binding(3, vk::DescriptorType::UNIFORM_BUFFER, vf),
                descriptor::binding(4, sb, vf),
            ],
        )?;
        let pool = DescriptorPool::new(
            device,
            "scene pool",
            1,
            &[
                vk::DescriptorPoolSize {
                    ty: sb,
                    descriptor_count: 4,
                },
                vk::DescriptorPoolSize {
                    ty: vk::DescriptorType::UNIFORM_BUFFER,
                    descriptor_count: 1,
                },
            ],
        )?;
        let set = pool.allocate(&set_layout)?;
        for (binding, buf) in [
            (0, &vertex_buf),
            (1, &views_buf),
            (2, &objects_buf),
            (4, &filter_buf),
        ] {
            descriptor::write_buffer(device, set, binding, sb, buf.raw);
        }
        descriptor::write_buffer(
            device,
            set,
            3,
            vk::DescriptorType::UNIFORM_BUFFER,
            lighting_buf.raw,
        );

        let push = [vk::PushConstantRange {
            stage_flags: vf,
            offset: 0,
            size: std::mem::size_of::<Push>() as u32,
        }];
        // The scene pass builds only the work the scene calls for (its
        // effects): no texture lookup, image, sampler or set without
        // "textures", no Blinn-Phong code without "specular".
        let effects = scene.effects();
        let variant = SceneVariant {
            checker: effects.checker,
            textures: effects.textures,
            specular: effects.specular,
        };
        let textures = if variant.textures {
            Some(SceneTextures::new(device, &scene.textures)?)
        } else {
            None
        };
        let mut set_layouts = vec![set_layout.raw];
        set_layouts.extend(textures.as_ref().map(|t| t.set_layout.raw));
        let pipeline_layout =
            PipelineLayout::new(device, "scene pipeline layout", &set_layouts, &push)?;
        let mut defines: Vec<(&str, &str)> = Vec::new();
        if variant.checker {
            defines.push(("CHECKER", "1"));
        }
        if variant.textures {
            defines.push(("TEXTURES", "1"));
        }
        if variant.specular {
            defines.push(("SPECULAR", "1"));
        }
        let vs = ShaderModule::from_registry_with(device, "scene.vert", &defines)?;
        let fs = ShaderModule::from_registry_with(device, "scene.frag", &defines)?;
        let mut pipelines = BTreeMap::new();
        for r in &layout.passes {
            let count = r.len() as u32;
            if pipelines.contains_key(&count) {
                continue;
            }
            let p = Pipeline::graphics(
                device,
                &format!("scene pipeline ({count} views)"),
                &pipeline_layout,
                &GraphicsDesc {
                    vertex: &vs,
                    fragment: &fs,
                    color_formats: &[colour.desc.format],
                    depth_format: Some(depth.desc.format),
                    view_mask: (1u32 << count) - 1,
                    // Reversed Z: nearer is larger.
                    depth_compare: vk::CompareOp::GREATER,
                    cull_mode: vk::CullModeFlags::NONE,
                    topology: vk::PrimitiveTopology::TRIANGLE_LIST,
                },
            )?;
            pipelines.insert(count, p);
        }
        let mut colour_views = Vec::new();
        let mut depth_views = Vec::new();
        for r in &layout.passes {
            colour_views.push(colour.range_view(r.start as u32, r.len() as u32)?);
            depth_views.push(depth.range_view(r.start as u32, r.len() as u32)?);
        }
        let draws = scene
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let (first_index, index_count, vertex_offset) = ranges[o.mesh];
                Draw {
                    object: i as u32,
                    texture: o.material.texture,
                    first_index,
                    index_count,
                    vertex_offset,
                }
            })
            .collect();
        Ok(ScenePass {
            pipelines,
            layout: pipeline_layout,
            textures,
            _set_layout: set_layout,
            _pool: pool,
            set,
            _vertices: vertex_buf,
            indices: index_buf,
            _views: views_buf,
            objects: objects_buf,
            objects_gpu: objects.clone(),
            spins: scene.spins.clone(),
            translations: scene.translations.clone(),
            moving: {
                let mut m: Vec<usize> = scene.spins.iter().map(|s| s.object).collect();
                m.extend(scene.translations.iter().map(|t| t.object));
                m.sort_unstable();
                m.dedup();
                m
            },
            _lighting: lighting_buf,
            _filter: filter_buf,
            draws,
            passes: layout.passes.clone(),
            colour_views,
            depth_views,
            extent: vk::Extent2D {
                width: layout.extent[0],
                height: layout.extent[1],
            },
            variant,
            background: background_layers(scene, layout, filter, fused),
            colour_image: colour.raw,
            colour_layers: colour.desc.layers,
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
        !self.moving.is_empty()
    }

    /// Animates: objects turn (spins, about their own origin) and move
    /// (translations) to where they are at time `t` (s). Call only between
    /// frames (the buffer is host-visible and read by the GPU).
    pub fn set_time(&mut self, t: f64) -> Result<()> {
        for &object in &self.moving {
            let mut o = self.objects_gpu[object];
            let base = o.model;
            let mut turn = Mat4::IDENTITY;
            for spin in self.spins.iter().filter(|s| s.object == object) {
                turn = Mat4::from_axis_angle(spin.axis, (t * spin.rad_per_s as f64) as f32) * turn;
            }
            let mut origin = base.w_axis.truncate();
            for tr in self.translations.iter().filter(|s| s.object == object) {
                origin += tr.offset(t);
            }
            let mut rest = base;
            rest.w_axis = Vec4::W;
            o.model = Mat4::from_translation(origin) * turn * rest;
            o.normal = Mat4::from_mat3(Mat3::from_mat4(o.model).inverse().transpose());
            let offset = (object * std::mem::size_of::<ObjectGpu>()) as u64;
            self.objects.write(offset, super::bytes_of(&o))?;
        }
        Ok(())
    }

    /// Records the multiview passes. Colour must be in ColorAttachmentWrite and
    /// depth in DepthAttachmentWrite; both are cleared (black, depth 0 = infinity).
    pub fn record(&self, cmd: vk::CommandBuffer) -> Result<()> {
        let d = &self.device.raw;
        if let Some(bg) = &self.background {
            self.clear_layers(cmd, bg);
        }
        let load = if self.background.is_some() {
            vk::AttachmentLoadOp::LOAD
        } else {
            vk::AttachmentLoadOp::CLEAR
        };
        for (k, r) in self.passes.iter().enumerate() {
            let count = r.len() as u32;
            let colour = [vk::RenderingAttachmentInfo::default()
                .image_view(self.colour_views[k].raw)
                .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                .load_op(load)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue {
                    color: vk::ClearColorValue {
                        float32: [0.0, 0.0, 0.0, 1.0],
                    },
                })];
            let depth = vk::RenderingAttachmentInfo::default()
                .image_view(self.depth_views[k].raw)
                .image_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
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
                    &[self.set],
                    &[],
                );
                d.cmd_bind_index_buffer(cmd, self.indices.raw, 0, vk::IndexType::UINT32);
                for draw in &self.draws {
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

impl ScenePass {
    /// Clears each layer to its share of the background (a multiview pass
    /// has one clear value for all its views), leaving the image as found.
    fn clear_layers(&self, cmd: vk::CommandBuffer, colours: &[[f32; 4]]) {
        let range = |layer: u32, count: u32| {
            vk::ImageSubresourceRange::default()
                .aspect_mask(vk::ImageAspectFlags::COLOR)
                .level_count(1)
                .base_array_layer(layer)
                .layer_count(count)
        };
        let all = range(0, self.colour_layers);
        let (image, d) = (self.colour_image, &self.device);
        image_barrier(
            d,
            cmd,
            image,
            all,
            Access::ColorAttachmentWrite,
            Access::TransferWrite,
        );
        for (layer, c) in colours.iter().enumerate() {
            let value = vk::ClearColorValue { float32: *c };
            unsafe {
                d.raw.cmd_clear_color_image(
                    cmd,
                    image,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &value,
                    &[range(layer as u32, 1)],
                )
            };
        }
        image_barrier(
            d,
            cmd,
            image,
            all,
            Access::TransferWrite,
            Access::ColorAttachmentWrite,
        );
    }
}

/// Each layer's clear colour for the scene's background, which lies at
/// infinity (stored depth 0). Fused, the fragment shader never sees cleared
/// pixels, so the clear itself carries the plane's weight at depth 0 (all on
/// the farthest plane for tent and box); with the separate filter pass, that
/// pass weights cleared pixels by their depth like any other. None when black.
fn background_layers(
    scene: &Scene,
    layout: &ViewLayout,
    filter: Option<&StoredDepthFilter>,
    fused: bool,
) -> Option<Vec<[f32; 4]>> {
    if scene.background == glam::Vec3::ZERO {
        return None;
    }
    let at_infinity = filter.map(|f| f.weights_shader(0.0));
    Some(
        layout
            .views
            .iter()
            .map(|v| {
                let w = match (&at_infinity, fused) {
                    (Some(w), true) => w.weight(v.plane),
                    _ => 1.0,
                };
                (scene.background * w).extend(1.0).to_array()
            })
            .collect(),
    )
}

fn as_bytes<T: Copy>(v: &[T]) -> &[u8] {
    crate::gpu::buffer::as_bytes(v)
}

// The std430 layouts the shaders declare.
const _: () =
    assert!(std::mem::size_of::<ViewGpu>() == 96 && std::mem::size_of::<ObjectGpu>() == 176);
const _: () = assert!(std::mem::size_of::<Vertex>() == 44);
