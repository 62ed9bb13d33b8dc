//! Which swapchain format shows the monitor's codes: UNORM, never SRGB (the
//! present pass already wrote display codes), at least as deep as the
//! monitor's bits per channel. A surface that offers nothing so deep is an
//! error naming both depths, unless a lower depth is allowed.

use anyhow::{bail, Result};
use ash::vk;

/// Bits per colour channel of the UNORM formats a swapchain may use.
pub fn unorm_bits(format: vk::Format) -> Option<u32> {
    use vk::Format as F;
    match format {
        F::B8G8R8A8_UNORM | F::R8G8B8A8_UNORM | F::A8B8G8R8_UNORM_PACK32 => Some(8),
        F::A2R10G10B10_UNORM_PACK32 | F::A2B10G10R10_UNORM_PACK32 => Some(10),
        F::R16G16B16A16_UNORM => Some(16),
        _ => None,
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    pub format: vk::SurfaceFormatKHR,
    /// Bits per channel the format shows.
    pub bits: u32,
}

/// The shallowest offered UNORM format at least `bits` deep (8 bits
/// preferred for 8-bit monitors: what every compositor takes); else, with
/// `allow_lower`, the deepest offered; else an error.
pub fn choose(offered: &[vk::SurfaceFormatKHR], bits: u32, allow_lower: bool) -> Result<Choice> {
    let candidates: Vec<Choice> = offered
        .iter()
        .filter(|f| f.color_space == vk::ColorSpaceKHR::SRGB_NONLINEAR)
        .filter_map(|f| {
            unorm_bits(f.format).map(|b| Choice {
                format: *f,
                bits: b,
            })
        })
        .collect();
    let deep_enough = candidates
        .iter()
        .filter(|c| c.bits >= bits.max(8))
        .min_by_key(|c| c.bits);
    if let Some(c) = deep_enough {
        return Ok(*c);
    }
    let deepest = candidates.iter().max_by_key(|c| c.bits);
    match deepest {
        Some(c) if allow_lower => Ok(*c),
        Some(c) => bail!(
            "the monitor has {bits} bits per channel, but this surface shows at most {} \
             (it offers {}): use a deeper display, or pass --allow-lower-depth to show \
             the codes cut to {} bits",
            c.bits,
            names(offered),
            c.bits
        ),
        None => bail!(
            "the surface offers no UNORM format to show codes in (it offers {})",
            names(offered)
        ),
    }
}

fn names(offered: &[vk::SurfaceFormatKHR]) -> String {
    offered
        .iter()
        .map(|f| format!("{:?}", f.format))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(format: vk::Format) -> vk::SurfaceFormatKHR {
        vk::SurfaceFormatKHR {
            format,
            color_space: vk::ColorSpaceKHR::SRGB_NONLINEAR,
        }
    }

    #[test]
    fn picks_the_shallowest_format_deep_enough() {
        let offered = [
            f(vk::Format::B8G8R8A8_SRGB),
            f(vk::Format::A2R10G10B10_UNORM_PACK32),
            f(vk::Format::B8G8R8A8_UNORM),
        ];
        for (bits, want) in [
            (8, vk::Format::B8G8R8A8_UNORM),
            (6, vk::Format::B8G8R8A8_UNORM),
            (10, vk::Format::A2R10G10B10_UNORM_PACK32),
        ] {
            let c = choose(&offered, bits, false).unwrap();
            assert_eq!(c.format.format, want, "{bits} bits");
        }
        // 16 bits on this surface: refused, naming both depths; allowed lower: 10.
        let e = choose(&offered, 16, false).unwrap_err().to_string();
        assert!(
            e.contains("16 bits per channel") && e.contains("at most 10"),
            "{e}"
        );
        assert!(e.contains("--allow-lower-depth"), "{e}");
        let c = choose(&offered, 16, true).unwrap();
        assert_eq!(
            (c.format.format, c.bits),
            (vk::Format::A2R10G10B10_UNORM_PACK32, 10)
        );
        let c = choose(&[f(vk::Format::R16G16B16A16_UNORM)], 12, false).unwrap();
        assert_eq!(c.bits, 16);
        assert!(choose(&[f(vk::Format::B8G8R8A8_SRGB)], 8, true).is_err());
    }
}
