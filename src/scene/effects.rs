//! Effects: what a scene calls for. A scene file declares them; the scene
//! pass builds its shader variant from them (a scene without "textures" gets
//! no texture path), so declaring is how a scene asks for work. Built-ins and
//! bare OBJ files declare nothing: their effects are what they use.

use super::Scene;

/// The names a scene file may list, in `Effects` field order.
pub const NAMES: &[&str] = &[
    "lighting",
    "checker",
    "animation",
    "vertex_colours",
    "textures",
    "specular",
];

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Effects {
    /// Lit materials (descriptive: the lighting code is always built).
    pub lighting: bool,
    /// The procedural checkerboard (`material.checker`).
    pub checker: bool,
    /// Spins and translations (per-frame transform uploads).
    pub animation: bool,
    /// Per-vertex colours from a model (descriptive).
    pub vertex_colours: bool,
    /// Diffuse maps.
    pub textures: bool,
    /// Blinn-Phong highlights.
    pub specular: bool,
}

impl Effects {
    /// Sets the effect called `name`; false if there is none.
    pub fn set(&mut self, name: &str) -> bool {
        let flag = match name {
            "lighting" => &mut self.lighting,
            "checker" => &mut self.checker,
            "animation" => &mut self.animation,
            "vertex_colours" => &mut self.vertex_colours,
            "textures" => &mut self.textures,
            "specular" => &mut self.specular,
            _ => return false,
        };
        *flag = true;
        true
    }

    /// What objects `objects` of `s` (and, for animation, their motion) use.
    pub fn used_by(s: &Scene, objects: std::ops::Range<usize>) -> Effects {
        let mut e = Effects::default();
        for i in objects {
            let o = &s.objects[i];
            let m = &o.material;
            e.lighting |= !m.unlit;
            e.checker |= m.checker > 0.0;
            e.textures |= m.texture.is_some();
            e.specular |= m.is_specular();
            e.vertex_colours |= s.meshes[o.mesh]
                .vertices
                .iter()
                .any(|v| v.colour != [1.0; 3]);
            e.animation |= s.spins.iter().any(|a| a.object == i)
                || s.translations.iter().any(|a| a.object == i);
        }
        e
    }

    /// The first effect `self` uses that `declared` lacks, among those a
    /// scene must declare (the descriptive ones need not be).
    pub fn undeclared(&self, declared: &Effects) -> Option<&'static str> {
        [
            (self.checker && !declared.checker, "checker"),
            (self.animation && !declared.animation, "animation"),
            (self.textures && !declared.textures, "textures"),
            (self.specular && !declared.specular, "specular"),
        ]
        .into_iter()
        .find_map(|(missing, name)| missing.then_some(name))
    }
}
