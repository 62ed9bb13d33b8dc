//! Diffuse texture maps: PNG or JPEG files decoded to 8-bit sRGB RGBA, the
//! form the scene pass uploads (an sRGB image, so sampling returns linear
//! reflectance).

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// Larger maps are refused: 16384 is a common maxImageDimension2D (lavapipe's).
pub const MAX_SIZE: u32 = 16384;

#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// The file it came from (each file is loaded once per scene).
    pub source: PathBuf,
    pub width: u32,
    pub height: u32,
    /// Row-major from the top row, sRGB-encoded RGBA8.
    pub rgba: Vec<u8>,
}

impl Texture {
    /// Decodes a PNG or JPEG file (any bit depth or colour type; 16-bit
    /// channels are rounded to 8 bits).
    pub fn load(path: &Path) -> Result<Texture> {
        let bytes = crate::input_file::read(path, crate::input_file::MAX_IMAGE_BYTES)
            .context("cannot read")?;
        let image = image::load_from_memory(&bytes).context("cannot decode")?;
        let rgba = image.to_rgba8();
        let (width, height) = rgba.dimensions();
        if width > MAX_SIZE || height > MAX_SIZE {
            bail!("{width} x {height} texels, more than {MAX_SIZE} on a side");
        }
        Ok(Texture {
            source: path.to_path_buf(),
            width,
            height,
            rgba: rgba.into_raw(),
        })
    }

    /// Linear RGB of texel (x, y), decoded as the GPU's sRGB formats do.
    pub fn linear(&self, x: u32, y: u32) -> [f32; 3] {
        let i = 4 * (y as usize * self.width as usize + x as usize);
        std::array::from_fn(|c| srgb_to_linear(self.rgba[i + c]))
    }
}

/// The sRGB EOTF (IEC 61966-2-1), as Vulkan defines it for `_SRGB` formats.
pub fn srgb_to_linear(code: u8) -> f32 {
    let c = code as f64 / 255.0;
    let l = if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    };
    l as f32
}

/// The index of `path`'s texture in `textures`, loading it the first time;
/// a file that cannot be read or decoded is a one-line warning (returned,
/// not printed) and `None`, so its material falls back to the default.
pub fn load_once(textures: &mut Vec<Texture>, path: &Path) -> std::result::Result<usize, String> {
    if let Some(i) = textures.iter().position(|t| t.source == path) {
        return Ok(i);
    }
    match Texture::load(path) {
        Ok(t) => {
            textures.push(t);
            Ok(textures.len() - 1)
        }
        Err(e) => Err(format!(
            "{}: cannot load texture ({e:#}); using the default material",
            path.display()
        )),
    }
}
