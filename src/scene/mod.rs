//! Scenes: meshes placed in the head frame, with simple materials and light.
//! Pure data; the scene pass uploads it.

pub mod adjust;
pub mod builtin;
pub mod effects;
pub mod file;
pub mod load;
pub mod mesh;
pub mod mtl_check;
pub mod obj;
pub mod obj_error;
pub mod obj_indices;
pub mod spec;
pub mod texture;

pub use load::load_scene;

pub use mesh::{Mesh, Vertex};
pub use texture::Texture;

use glam::{Mat4, Vec3};

/// The Blinn-Phong exponent where none is given.
pub const DEFAULT_SHININESS: f32 = 32.0;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Linear RGB reflectance (or emitted radiance when `unlit`).
    pub colour: Vec3,
    /// Checkerboard squares per uv unit; 0 for a plain surface.
    pub checker: f32,
    /// Emit `colour` as is, with no lighting: for calibrated stimuli.
    pub unlit: bool,
    /// Diffuse map (index into `Scene::textures`); its texels multiply `colour`.
    pub texture: Option<usize>,
    /// Blinn-Phong specular reflectance (zero: none) and exponent.
    pub specular: Vec3,
    pub shininess: f32,
}

impl Default for Material {
    fn default() -> Self {
        Material::plain(Vec3::splat(0.8))
    }
}

impl Material {
    /// Whether it has a specular highlight (lit, with a non-zero Ks).
    pub fn is_specular(&self) -> bool {
        !self.unlit && self.specular.max_element() > 0.0
    }

    pub fn plain(colour: Vec3) -> Self {
        Material {
            colour,
            checker: 0.0,
            unlit: false,
            texture: None,
            specular: Vec3::ZERO,
            shininess: DEFAULT_SHININESS,
        }
    }

    pub fn emissive(colour: Vec3) -> Self {
        Material {
            unlit: true,
            ..Material::plain(colour)
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    pub mesh: usize,
    /// Model -> head frame (m).
    pub model: Mat4,
    pub material: Material,
    /// The distance its `diopters` refer to (a grating's plane); None: its
    /// bounding box's centre's (`adjust.rs`).
    pub distance_m: Option<f32>,
    /// Its emitted radiance's mean and contrast, where the scene knows them
    /// (a grating's); None: read from its vertices when needed.
    pub modulation: Option<Modulation>,
}

/// An emitted radiance of mean·(1 + contrast·s), s within −1..=1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Modulation {
    pub mean: f32,
    /// Michelson contrast, 0..=1.
    pub contrast: f32,
}

/// An object turning about an axis through its own origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spin {
    pub object: usize,
    pub axis: Vec3,
    pub rad_per_s: f32,
}

/// An object moving to and fro along a line through its position:
/// offset(t) = direction · amplitude · sin(2π t / period).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Translation {
    pub object: usize,
    /// Unit vector, head frame.
    pub direction: Vec3,
    pub amplitude_m: f32,
    pub period_s: f32,
}

impl Translation {
    /// Where the object is, relative to its rest position, at time `t` (s).
    pub fn offset(&self, t: f64) -> Vec3 {
        let phase = std::f64::consts::TAU * t / self.period_s as f64;
        self.direction * (self.amplitude_m as f64 * phase.sin()) as f32
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub name: String,
    pub meshes: Vec<Mesh>,
    pub objects: Vec<Object>,
    /// Direction the light travels, head frame.
    pub light_dir: Vec3,
    pub light: Vec3,
    pub ambient: Vec3,
    /// Linear radiance at infinity, behind everything (the layers' clear colour).
    pub background: Vec3,
    /// Animation; empty for a still scene (nothing is uploaded per frame).
    pub spins: Vec<Spin>,
    pub translations: Vec<Translation>,
    /// Decoded diffuse maps, shared by the materials that name them.
    pub textures: Vec<Texture>,
    /// What a scene file declares; None (built-ins, OBJ files): what it uses.
    pub declared: Option<effects::Effects>,
}

impl Scene {
    pub fn new(name: &str) -> Self {
        Scene {
            name: name.to_string(),
            meshes: Vec::new(),
            objects: Vec::new(),
            light_dir: Vec3::new(-0.3, -0.5, -1.0).normalize(),
            light: Vec3::splat(0.75),
            ambient: Vec3::splat(0.25),
            background: Vec3::ZERO,
            spins: Vec::new(),
            translations: Vec::new(),
            textures: Vec::new(),
            declared: None,
        }
    }

    pub fn add_mesh(&mut self, mesh: Mesh) -> usize {
        self.meshes.push(mesh);
        self.meshes.len() - 1
    }

    pub fn add(&mut self, mesh: usize, model: Mat4, material: Material) {
        self.objects.push(Object {
            mesh,
            model,
            material,
            distance_m: None,
            modulation: None,
        });
    }

    /// What the scene pass builds for: the declared effects, or those used.
    pub fn effects(&self) -> effects::Effects {
        self.declared
            .unwrap_or_else(|| effects::Effects::used_by(self, 0..self.objects.len()))
    }

    /// Whether anything moves (only then is anything uploaded per frame).
    pub fn is_animated(&self) -> bool {
        !self.spins.is_empty() || !self.translations.is_empty()
    }

    pub fn triangles(&self) -> usize {
        self.objects
            .iter()
            .map(|o| self.meshes[o.mesh].triangles())
            .sum()
    }
}
