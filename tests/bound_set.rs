//! Descriptor sets declared once (src/gpu/bound_set.rs): the bindings read
//! from SPIR-V are the ones the GLSL source spells, and a set whose Rust side
//! differs from its shaders (a wrong kind, a binding left out or unknown, an
//! access whose stages miss the shader's) is refused by kind and binding,
//! on lavapipe with validation on.

#[path = "common/mod.rs"]
mod common;

use ash::vk;
use dioptra::gpu::bound_set::{bind, BindError, BoundImage, BoundSets, Resource, ResourceKind};
use dioptra::gpu::shader::compile_glsl;
use dioptra::gpu::shader_bindings::{reflect, ShaderBinding};
use dioptra::gpu::{Access, Buffer, Device, Image, ImageDesc, ShaderModule};
use std::sync::Arc;

const EVERY_KIND: &str = r#"#version 450
layout(local_size_x = 1) in;
layout(std140, set = 0, binding = 0) uniform U { vec4 u; };
layout(std430, set = 0, binding = 3) buffer S { vec4 s[]; };
layout(set = 0, binding = 1) uniform sampler2D combined;
layout(set = 1, binding = 0, rgba32f) uniform image2DArray storage;
layout(set = 1, binding = 2) uniform texture2D sampled;
layout(set = 1, binding = 5) uniform sampler lone_sampler;
void main() {
    vec4 t = texture(combined, vec2(0.5)) + texelFetch(sampler2D(sampled, lone_sampler), ivec2(0), 0);
    imageStore(storage, ivec3(0), u + s[0] + t);
}
"#;

fn b(set: u32, binding: u32, ty: vk::DescriptorType) -> ShaderBinding {
    ShaderBinding { set, binding, ty }
}

/// Every descriptor kind GLSL can declare, read back as the source says.
#[test]
fn reflection_reads_every_kind_the_source_declares() {
    use vk::DescriptorType as T;
    let spirv = compile_glsl("every_kind.comp", EVERY_KIND).unwrap();
    assert_eq!(
        reflect(&spirv).unwrap(),
        vec![
            b(0, 0, T::UNIFORM_BUFFER),
            b(0, 1, T::COMBINED_IMAGE_SAMPLER),
            b(0, 3, T::STORAGE_BUFFER),
            b(1, 0, T::STORAGE_IMAGE),
            b(1, 2, T::SAMPLED_IMAGE),
            b(1, 5, T::SAMPLER),
        ]
    );
}

/// The project's own shaders, against their GLSL (shaders/present_common.glsl,
/// present.comp, layer_remap.comp): the fragment form of the present pass
/// has no storage display (binding 1), the compute form has.
#[test]
fn the_present_shaders_declare_what_their_source_does() {
    use dioptra::gpu::shader::{compile_glsl_with, registered_source};
    use vk::DescriptorType as T;
    let frag = compile_glsl("present.frag", registered_source("present.frag").unwrap()).unwrap();
    let comp = compile_glsl_with(
        "present.comp",
        registered_source("present.comp").unwrap(),
        &[("OUTPUT_FORMAT", "rgba8")],
    )
    .unwrap();
    let sampled_and_tables = [
        b(0, 0, T::COMBINED_IMAGE_SAMPLER),
        b(0, 2, T::STORAGE_BUFFER),
        b(0, 3, T::STORAGE_BUFFER),
    ];
    assert_eq!(reflect(&frag).unwrap(), sampled_and_tables.to_vec());
    let mut with_display = sampled_and_tables.to_vec();
    with_display.insert(1, b(0, 1, T::STORAGE_IMAGE));
    assert_eq!(reflect(&comp).unwrap(), with_display);
}

fn image(device: &Arc<Device>, name: &str) -> Arc<Image> {
    Arc::new(
        Image::new(
            device,
            name,
            ImageDesc {
                width: 8,
                height: 4,
                layers: 2,
                format: vk::Format::R32G32B32A32_SFLOAT,
                usage: vk::ImageUsageFlags::STORAGE,
            },
        )
        .unwrap(),
    )
}

fn bind_error(result: anyhow::Result<BoundSets>) -> BindError {
    match result {
        Ok(_) => panic!("the set was accepted"),
        Err(e) => e
            .downcast::<BindError>()
            .unwrap_or_else(|e| panic!("not a BindError: {e:#}")),
    }
}

/// shaders/layer_remap.comp reads binding 0 and writes binding 1, both
/// storage images: bound right, the set's uses are those accesses; bound
/// wrong in each way, the error names the way and the binding.
#[test]
fn a_set_unlike_its_shaders_is_refused_by_kind_and_binding() {
    let (counter, device) = common::setup(false).unwrap();
    let shader = ShaderModule::from_registry(&device, "layer_remap.comp").unwrap();
    let (src, dst) = (image(&device, "src"), image(&device, "dst"));
    let buffer =
        Buffer::with_data(&device, "b", &[0; 16], vk::BufferUsageFlags::STORAGE_BUFFER).unwrap();
    let read = |i| Resource::StorageImage(BoundImage::array(i, Access::ComputeShaderRead));
    let write = |i| Resource::StorageImage(BoundImage::array(i, Access::ComputeShaderWrite));
    let set = |binds| BoundSets::one(&device, "remap", 0, &[&shader], binds);

    let good = set(vec![bind(0, read(&src)), bind(1, write(&dst))]).unwrap();
    let uses: Vec<_> = good.uses(0).iter().map(|u| (u.image, u.access)).collect();
    assert_eq!(
        uses,
        vec![
            (src.raw, Access::ComputeShaderRead),
            (dst.raw, Access::ComputeShaderWrite)
        ]
    );

    let remap = "remap".to_owned();
    let key = |k: &str| k.to_owned();
    assert_eq!(
        bind_error(set(vec![
            bind(0, Resource::Buffer(&buffer)),
            bind(1, write(&dst))
        ])),
        BindError::WrongKind {
            set: remap.clone(),
            binding: key("0.0"),
            shader: vk::DescriptorType::STORAGE_IMAGE,
            bound: ResourceKind::Buffer,
        }
    );
    assert_eq!(
        bind_error(set(vec![bind(0, read(&src))])),
        BindError::Unbound {
            set: remap.clone(),
            binding: key("0.1"),
        }
    );
    assert_eq!(
        bind_error(set(vec![
            bind(0, read(&src)),
            bind(1, write(&dst)),
            bind(2, read(&src))
        ])),
        BindError::NotInShaders {
            set: remap.clone(),
            binding: key("0.2"),
        }
    );
    assert_eq!(
        bind_error(set(vec![
            bind(0, read(&src)),
            bind(0, read(&src)),
            bind(1, write(&dst))
        ])),
        BindError::BoundTwice {
            set: remap.clone(),
            binding: key("0.0"),
        }
    );
    // A fragment-stage access for a compute shader's image: its barrier
    // would not wait for the dispatch.
    let fragment = Resource::StorageImage(BoundImage::array(&src, Access::FragmentShaderRead));
    assert_eq!(
        bind_error(set(vec![bind(0, fragment), bind(1, write(&dst))])),
        BindError::StagesUncovered {
            set: remap.clone(),
            binding: key("0.0"),
            stages: vk::ShaderStageFlags::COMPUTE,
            access: Access::FragmentShaderRead,
        }
    );
    drop((good, shader, src, dst, buffer, device));
    common::assert_no_validation_errors(&counter);
}

/// Two shaders of one pipeline that declare one binding as different kinds.
#[test]
fn shaders_that_disagree_on_a_binding_are_refused() {
    let (_counter, device) = common::setup(false).unwrap();
    let with = |decl: &str, body: &str| {
        let src = format!(
            "#version 450\nlayout(local_size_x = 1) in;\n{decl}\nvoid main() {{ {body} }}\n"
        );
        ShaderModule::from_glsl(&device, "x.comp", &src).unwrap()
    };
    let a = with(
        "layout(std430, set = 0, binding = 0) buffer B { float b[]; };",
        "b[0] = 1.0;",
    );
    let c = with(
        "layout(set = 0, binding = 0, r32f) uniform image2D i;",
        "imageStore(i, ivec2(0), vec4(1.0));",
    );
    let e = bind_error(BoundSets::one(&device, "two", 0, &[&a, &c], Vec::new()));
    assert!(
        matches!(&e, BindError::ShadersDisagree { binding, .. } if binding == "0.0"),
        "{e:?}"
    );
}
