//! Built-in scenes, procedural, so `dioptra render` needs no files.

use super::{Material, Mesh, Scene};
use glam::{Mat4, Quat, Vec3};

/// The default scene: a slanted checkerboard spanning the planes' range
/// (0.28 m to 0.62 m, 3.6 D to 1.6 D), a cube in front of it, a sphere behind
/// it, and a backdrop beyond the far plane. Everything sits in the part of
/// the field both eyes see (about +-2 cm at 0.3 m, +-5 cm at 0.6 m).
pub fn default_scene() -> Scene {
    let mut s = Scene::new("builtin:default");
    let cube = s.add_mesh(Mesh::cube());
    let sphere = s.add_mesh(Mesh::sphere(32, 16));

    // The ramp: 24 cm wide, its left edge at 0.28 m, its right edge at 0.62 m;
    // 1 cm checker squares.
    let (near, far, width, height) = (0.28f32, 0.62f32, 0.24f32, 0.06f32);
    let yaw = ((far - near) / width).atan();
    let ramp = s.add_mesh(Mesh::rectangle(width / yaw.cos(), height));
    s.add(
        ramp,
        Mat4::from_translation(Vec3::new(0.0, -0.018, -(near + far) / 2.0))
            * Mat4::from_rotation_y(yaw),
        Material {
            colour: Vec3::new(0.9, 0.85, 0.7),
            checker: 100.0,
            unlit: false,
        },
    );
    // In front: a small cube at 0.33 m, turned to show three faces.
    s.add(
        cube,
        Mat4::from_scale_rotation_translation(
            Vec3::splat(0.012),
            Quat::from_rotation_y(0.6) * Quat::from_rotation_x(0.45),
            Vec3::new(-0.004, 0.004, -0.33),
        ),
        Material::plain(Vec3::new(0.85, 0.2, 0.15)),
    );
    // Behind: a sphere at 0.52 m, above the ramp so both eyes see it.
    s.add(
        sphere,
        Mat4::from_scale_rotation_translation(
            Vec3::splat(0.011),
            Quat::IDENTITY,
            Vec3::new(0.012, 0.022, -0.52),
        ),
        Material::plain(Vec3::new(0.2, 0.45, 0.9)),
    );
    // Backdrop at 0.9 m (1.1 D, beyond the far plane), 3 cm squares.
    let backdrop = s.add_mesh(Mesh::rectangle(0.6, 0.3));
    s.add(
        backdrop,
        Mat4::from_translation(Vec3::new(0.0, 0.0, -0.9)),
        Material {
            colour: Vec3::new(0.35, 0.4, 0.35),
            checker: 33.3,
            unlit: false,
        },
    );
    s
}

/// Fronto-parallel emissive quads, each at its own distance and radiance,
/// tiled across the shared field: within a quad every plane's weight is
/// constant, which makes intensity constancy checkable pixel by pixel.
/// `cells` are (distance m, radiance) in a row-major 3 x 2 grid.
pub fn fronto_scene(cells: &[(f32, f32)]) -> Scene {
    let mut s = Scene::new("builtin:fronto");
    let quad = s.add_mesh(Mesh::quad());
    for (i, &(dist, radiance)) in cells.iter().enumerate() {
        let (col, row) = ((i % 3) as f32, (i / 3) as f32);
        // Cells subtend 3 x 3 degrees, centred on the head's line of sight.
        let a = 3.0f32.to_radians();
        let centre = Vec3::new((col - 1.0) * a * dist, (0.5 - row) * a * dist, -dist);
        s.add(
            quad,
            Mat4::from_translation(centre)
                * Mat4::from_scale(Vec3::new(a * dist * 0.98, a * dist * 0.98, 1.0)),
            Material::emissive(Vec3::splat(radiance)),
        );
    }
    s
}

/// Small emissive squares at known head-frame points, for geometry checks.
pub fn marker_scene(points: &[Vec3], size_m: f32) -> Scene {
    let mut s = Scene::new("builtin:markers");
    let quad = s.add_mesh(Mesh::quad());
    for p in points {
        s.add(
            quad,
            Mat4::from_translation(*p) * Mat4::from_scale(Vec3::new(size_m, size_m, 1.0)),
            Material::emissive(Vec3::ONE),
        );
    }
    s
}

/// The default scene with the cube turning once every 4 s: a missed frame
/// shows as a jump.
pub fn spin_scene() -> Scene {
    let mut s = default_scene();
    s.name = "builtin:spin".into();
    s.spins.push(super::Spin {
        object: 1,
        axis: Vec3::new(0.3, 1.0, 0.1).normalize(),
        rad_per_s: std::f32::consts::FRAC_PI_2,
    });
    s
}

/// A built-in scene by name (`builtin:NAME`).
pub fn by_name(name: &str) -> Option<Scene> {
    match name {
        "default" => Some(default_scene()),
        "spin" => Some(spin_scene()),
        "fronto" => Some(fronto_scene(&[
            (0.30, 0.8),
            (0.35, 0.5),
            (0.394, 1.0),
            (0.45, 0.1),
            (0.50, 0.02),
            (0.60, 0.6),
        ])),
        _ => None,
    }
}
