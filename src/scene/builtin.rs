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
            ..Material::default()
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
            ..Material::default()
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

/// A slanted checkerboard from `near_m` (left edge) to `far_m` (right edge),
/// 24 cm wide, 1 cm squares: the classic depth-filter case.
pub fn ramp_scene(near_m: f32, far_m: f32) -> Scene {
    let mut s = Scene::new("builtin:ramp");
    let width = 0.24f32;
    let yaw = ((far_m - near_m) / width).atan();
    let ramp = s.add_mesh(Mesh::rectangle(width / yaw.cos(), 0.06));
    s.add(
        ramp,
        Mat4::from_translation(Vec3::new(0.0, 0.0, -(near_m + far_m) / 2.0))
            * Mat4::from_rotation_y(yaw),
        Material {
            colour: Vec3::new(0.9, 0.85, 0.7),
            checker: 100.0,
            unlit: false,
            ..Material::default()
        },
    );
    s
}

/// Parameters of [`grating_scene`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grating {
    /// Cycles per degree of visual angle, seen from the head centre.
    pub cpd: f32,
    pub distance_m: f32,
    /// Michelson contrast, 0..=1.
    pub contrast: f32,
    /// Mean radiance.
    pub mean: f32,
    pub width_deg: f32,
    pub height_deg: f32,
    /// Phase of the sinusoid at straight ahead (degrees of phase).
    pub phase_deg: f32,
}

impl Default for Grating {
    fn default() -> Self {
        Grating {
            cpd: 2.0,
            distance_m: 0.394,
            contrast: 1.0,
            mean: 0.5,
            width_deg: 8.0,
            height_deg: 4.0,
            phase_deg: 0.0,
        }
    }
}

impl Grating {
    /// From `builtin:grating`'s keys (its defaults for those not given),
    /// each checked against its range.
    pub fn from_params(p: &mut super::spec::Params) -> anyhow::Result<Grating> {
        p.keys(&[
            "cpd",
            "distance_m",
            "diopters",
            "contrast",
            "mean",
            "width_deg",
            "height_deg",
            "phase_deg",
        ])?;
        let d = Grating::default();
        let g = Grating {
            cpd: p.within("cpd", d.cpd, 0.01, 60.0)?,
            distance_m: p.distance(d.distance_m)?,
            contrast: p.within("contrast", d.contrast, 0.0, 1.0)?,
            mean: p.positive("mean", d.mean)?,
            width_deg: p.within("width_deg", d.width_deg, 0.01, 60.0)?,
            height_deg: p.within("height_deg", d.height_deg, 0.01, 60.0)?,
            phase_deg: p.f32("phase_deg", d.phase_deg)?,
        };
        if g.sample_count() > 1_000_000 {
            return Err(p.err("cpd", "cpd x width_deg too large (over 62,500 cycles)"));
        }
        Ok(g)
    }

    /// Radiance at azimuth `deg` (degrees from straight ahead, head centre).
    pub fn radiance(&self, deg: f32) -> f32 {
        let phase = std::f32::consts::TAU * self.cpd * deg + self.phase_deg.to_radians();
        self.mean * (1.0 + self.contrast * phase.sin())
    }

    /// Vertex azimuths: 16 per cycle, evenly spaced in angle.
    pub fn sample_count(&self) -> usize {
        ((self.width_deg * self.cpd * 16.0).ceil() as usize).max(1)
    }
}

/// A fronto-parallel emissive sinusoidal grating: vertical strips whose
/// corners sit at equal steps of azimuth (seen from the head centre) and carry
/// the sinusoid's radiance, so the grating is exact in cycles per degree at
/// every vertex and linearly interpolated between (16 vertices per cycle).
pub fn grating_scene(g: &Grating) -> Scene {
    let mut s = Scene::new("builtin:grating");
    let d = g.distance_m;
    let n = g.sample_count();
    let half_h = d * (g.height_deg.to_radians() / 2.0).tan();
    let mut mesh = Mesh::default();
    for k in 0..=n {
        let deg = -g.width_deg / 2.0 + g.width_deg * k as f32 / n as f32;
        let x = d * deg.to_radians().tan();
        let c = Vec3::splat(g.radiance(deg));
        for y in [-half_h, half_h] {
            mesh.vertices.push(super::Vertex {
                position: [x, y, -d],
                normal: [0.0, 0.0, 1.0],
                colour: c.to_array(),
                uv: [k as f32 / n as f32, (y > 0.0) as u32 as f32],
            });
        }
    }
    for k in 0..n as u32 {
        let (a, b) = (2 * k, 2 * k + 2);
        mesh.indices.extend([a, b, b + 1, a, b + 1, a + 1]);
    }
    let m = s.add_mesh(mesh);
    s.add(m, Mat4::IDENTITY, Material::emissive(Vec3::ONE));
    let o = s.objects.last_mut().expect("just added");
    o.distance_m = Some(d);
    o.modulation = Some(super::Modulation {
        mean: g.mean,
        contrast: g.contrast,
    });
    s
}

/// SplitMix64: a small deterministic generator, so a seed gives the same
/// stimulus on every machine.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// Parameters of [`fuse_scene`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fuse {
    /// Distance of the surround's dots.
    pub distance_m: f32,
    /// The central square's dots are this many diopters nearer (0: flat).
    pub offset_d: f32,
    pub dots: u32,
    /// Side of the square field of dots, degrees.
    pub field_deg: f32,
    /// Side of one dot, degrees.
    pub dot_deg: f32,
    pub seed: u64,
}

impl Default for Fuse {
    fn default() -> Self {
        Fuse {
            distance_m: 0.394,
            offset_d: 0.3,
            dots: 600,
            field_deg: 6.0,
            dot_deg: 0.12,
            seed: 1,
        }
    }
}

/// The random-dot stereogram of Akeley's fuse experiment: small emissive
/// squares scattered over a square field at `distance_m`, those in the
/// central square (half the field's side) moved `offset_d` diopters nearer
/// along their line of sight from the head centre, so each dot keeps its
/// direction and angular size: the square is visible only in depth.
pub fn fuse_scene(f: &Fuse) -> Scene {
    let mut s = Scene::new("builtin:fuse");
    let mut rng = SplitMix(f.seed);
    let mut mesh = Mesh::default();
    for _ in 0..f.dots {
        let ax = (rng.unit() - 0.5) * f.field_deg;
        let ay = (rng.unit() - 0.5) * f.field_deg;
        let central = ax.abs() < f.field_deg / 4.0 && ay.abs() < f.field_deg / 4.0;
        let d = if central {
            1.0 / (1.0 / f.distance_m + f.offset_d)
        } else {
            f.distance_m
        };
        let h = f.dot_deg / 2.0;
        let p = |x: f32, y: f32| Vec3::new(d * x.to_radians().tan(), d * y.to_radians().tan(), -d);
        mesh.push_coloured_quad(
            [
                p(ax - h, ay - h),
                p(ax + h, ay - h),
                p(ax + h, ay + h),
                p(ax - h, ay + h),
            ],
            Vec3::ONE,
        );
    }
    let m = s.add_mesh(mesh);
    s.add(m, Mat4::IDENTITY, Material::emissive(Vec3::splat(0.9)));
    // `set`'s diopters move the surround (the centre keeps its ratio).
    s.objects.last_mut().expect("just added").distance_m = Some(f.distance_m);
    s
}

/// A lit cube at `near_m` in front of a checkerboard backdrop at `far_m`
/// (2 cm squares), for the artefacts at silhouettes.
pub fn occlusion_scene(near_m: f32, far_m: f32) -> Scene {
    let mut s = Scene::new("builtin:occlusion");
    let side = 2.0 * far_m * 12f32.to_radians().tan();
    let backdrop = s.add_mesh(Mesh::rectangle(side, side / 2.0));
    s.add(
        backdrop,
        Mat4::from_translation(Vec3::new(0.0, 0.0, -far_m)),
        Material {
            colour: Vec3::new(0.8, 0.8, 0.75),
            checker: 50.0,
            unlit: false,
            ..Material::default()
        },
    );
    let cube = s.add_mesh(Mesh::cube());
    // About 2.5 degrees across at any distance.
    s.add(
        cube,
        Mat4::from_scale_rotation_translation(
            Vec3::splat(near_m * 0.045),
            Quat::from_rotation_y(0.5) * Quat::from_rotation_x(0.35),
            Vec3::new(0.0, 0.0, -near_m),
        ),
        Material::plain(Vec3::new(0.85, 0.25, 0.15)),
    );
    s
}

/// The built-ins' names, for messages.
pub const NAMES: &[&str] = &[
    "default",
    "spin",
    "fronto",
    "ramp",
    "grating",
    "fuse",
    "occlusion",
];

/// A built-in scene from `NAME?key=value&...` (the part after `builtin:`).
pub fn from_spec(spec: &str) -> anyhow::Result<Scene> {
    let mut p = super::spec::Params::parse(spec)?;
    let mut scene = match p.name.as_str() {
        "default" | "spin" | "fronto" => {
            p.keys(&[])?;
            by_name(&p.name).expect("listed")
        }
        "ramp" | "occlusion" => {
            p.keys(&["near_m", "far_m"])?;
            let (dn, df) = if p.name == "ramp" {
                (0.28, 0.62)
            } else {
                (0.311, 0.536)
            };
            let near = p.positive("near_m", dn)?;
            let far = p.positive("far_m", df)?;
            if far <= near {
                return Err(p.err(
                    "far_m",
                    format!("must be beyond near_m ({near}), got {far}"),
                ));
            }
            if p.name == "ramp" {
                ramp_scene(near, far)
            } else {
                occlusion_scene(near, far)
            }
        }
        "grating" => grating_scene(&Grating::from_params(&mut p)?),
        "fuse" => {
            p.keys(&[
                "distance_m",
                "diopters",
                "offset_d",
                "dots",
                "field_deg",
                "dot_deg",
                "seed",
            ])?;
            let d = Fuse::default();
            let f = Fuse {
                distance_m: p.distance(d.distance_m)?,
                offset_d: p.within("offset_d", d.offset_d, -10.0, 10.0)?,
                dots: p.u64_in("dots", d.dots as u64, 1, 200_000)? as u32,
                field_deg: p.within("field_deg", d.field_deg, 0.1, 60.0)?,
                dot_deg: p.within("dot_deg", d.dot_deg, 0.001, 10.0)?,
                seed: p.u64_in("seed", d.seed, 0, u64::MAX)?,
            };
            if 1.0 / f.distance_m + f.offset_d <= 0.0 {
                return Err(p.err("offset_d", "puts the central square beyond infinity"));
            }
            fuse_scene(&f)
        }
        other => anyhow::bail!(
            "builtin:{spec}: no such built-in scene '{other}' (built-ins: {})",
            NAMES.join(", ")
        ),
    };
    scene.name = format!("builtin:{spec}");
    Ok(scene)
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
