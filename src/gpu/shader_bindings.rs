//! The descriptor bindings a compiled shader declares, read from its SPIR-V
//! (`DescriptorSet` and `Binding` decorations, and each variable's type):
//! what a pass's descriptor set is checked against when it is built
//! (src/gpu/bound_set.rs), so a binding spelled differently in GLSL and in
//! Rust fails the pass's construction, in every test that builds it.

use anyhow::{bail, Context, Result};
use ash::vk;
use rspirv::dr::{Instruction, Operand};
use rspirv::spirv::{Decoration, Op, StorageClass};
use std::collections::HashMap;

/// One descriptor binding of a shader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShaderBinding {
    pub set: u32,
    pub binding: u32,
    pub ty: vk::DescriptorType,
}

fn id(op: &Operand) -> Option<u32> {
    match op {
        Operand::IdRef(w) | Operand::LiteralBit32(w) => Some(*w),
        _ => None,
    }
}

/// Every descriptor binding `spirv` declares, in (set, binding) order.
pub fn reflect(spirv: &[u32]) -> Result<Vec<ShaderBinding>> {
    let module = rspirv::dr::load_words(without_execution_mode_ids(spirv))
        .map_err(|e| anyhow::anyhow!("{e}"))
        .context("parsing SPIR-V for its bindings")?;
    let types: HashMap<u32, &Instruction> = module
        .types_global_values
        .iter()
        .filter_map(|i| i.result_id.map(|r| (r, i)))
        .collect();
    let mut set = HashMap::new();
    let mut binding = HashMap::new();
    let mut block = Vec::new();
    let mut buffer_block = Vec::new();
    for d in &module.annotations {
        if d.class.opcode != Op::Decorate {
            continue;
        }
        let (Some(target), Some(Operand::Decoration(what))) =
            (d.operands.first().and_then(id), d.operands.get(1))
        else {
            continue;
        };
        let value = d.operands.get(2).and_then(id);
        match (what, value) {
            (Decoration::DescriptorSet, Some(v)) => {
                set.insert(target, v);
            }
            (Decoration::Binding, Some(v)) => {
                binding.insert(target, v);
            }
            (Decoration::Block, _) => block.push(target),
            (Decoration::BufferBlock, _) => buffer_block.push(target),
            _ => {}
        }
    }
    let mut out = Vec::new();
    for v in &module.types_global_values {
        if v.class.opcode != Op::Variable {
            continue;
        }
        let (Some(var), Some(ptr)) = (v.result_id, v.result_type) else {
            continue;
        };
        let (Some(&s), Some(&b)) = (set.get(&var), binding.get(&var)) else {
            continue;
        };
        let ptr = types
            .get(&ptr)
            .context("a variable's pointer type is missing")?;
        let (Some(Operand::StorageClass(class)), Some(mut pointee)) =
            (ptr.operands.first(), ptr.operands.get(1).and_then(id))
        else {
            bail!("variable {var}: not a pointer");
        };
        // Arrays of descriptors take their element's type.
        while let Some(t) = types.get(&pointee) {
            if matches!(t.class.opcode, Op::TypeArray | Op::TypeRuntimeArray) {
                pointee = t.operands.first().and_then(id).context("array element")?;
            } else {
                break;
            }
        }
        let t = types
            .get(&pointee)
            .context("a variable's type is missing")?;
        let ty = match (class, t.class.opcode) {
            (StorageClass::StorageBuffer, _) => vk::DescriptorType::STORAGE_BUFFER,
            (StorageClass::Uniform, _) if buffer_block.contains(&pointee) => {
                vk::DescriptorType::STORAGE_BUFFER
            }
            (StorageClass::Uniform, _) if block.contains(&pointee) => {
                vk::DescriptorType::UNIFORM_BUFFER
            }
            (StorageClass::UniformConstant, Op::TypeSampledImage) => {
                vk::DescriptorType::COMBINED_IMAGE_SAMPLER
            }
            (StorageClass::UniformConstant, Op::TypeSampler) => vk::DescriptorType::SAMPLER,
            // OpTypeImage's 7th operand: 1 sampled, 2 storage.
            (StorageClass::UniformConstant, Op::TypeImage) => match t.operands.get(5) {
                Some(Operand::LiteralBit32(2)) => vk::DescriptorType::STORAGE_IMAGE,
                _ => vk::DescriptorType::SAMPLED_IMAGE,
            },
            (class, op) => bail!("binding {s}.{b}: a {class:?} {op:?}, not a descriptor"),
        };
        out.push(ShaderBinding {
            set: s,
            binding: b,
            ty,
        });
    }
    out.sort_by_key(|x| (x.set, x.binding));
    Ok(out)
}

/// The module without its OpExecutionModeId instructions: glslang 12 states a
/// compute shader's local size with one (LocalSizeId, SPIR-V 1.6), which
/// rspirv 0.13's loader refuses as detached; neither bindings nor layouts depend on it.
pub fn without_execution_mode_ids(words: &[u32]) -> Vec<u32> {
    const OP_EXECUTION_MODE_ID: u32 = 331;
    const HEADER_WORDS: usize = 5;
    let mut out = words[..HEADER_WORDS.min(words.len())].to_vec();
    let mut at = HEADER_WORDS;
    while at < words.len() {
        let count = (words[at] >> 16) as usize;
        let end = (at + count.max(1)).min(words.len());
        if words[at] & 0xffff != OP_EXECUTION_MODE_ID {
            out.extend_from_slice(&words[at..end]);
        }
        at = end;
    }
    out
}
