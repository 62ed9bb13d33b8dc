//! Triangle meshes and the primitives the built-in scenes are made of.

use glam::{Vec2, Vec3};

/// One vertex as the scene pass reads it (tightly packed, 44 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub colour: [f32; 3],
    pub uv: [f32; 2],
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

impl Mesh {
    pub fn triangles(&self) -> usize {
        self.indices.len() / 3
    }

    /// Whether some triangle has an area: its edges are not parallel (the
    /// sine of their angle above 1e-6; below, it covers no pixel at any size
    /// a display shows).
    pub fn has_area(&self) -> bool {
        self.indices.chunks_exact(3).any(|t| {
            let [a, b, c] = [t[0], t[1], t[2]]
                .map(|i| Vec3::from(self.vertices[i as usize].position).as_dvec3());
            let (u, v) = (b - a, c - a);
            let scale = u.length() * v.length();
            scale > 0.0 && u.cross(v).length() > 1e-6 * scale
        })
    }

    fn push_quad(&mut self, corners: [Vec3; 4], normal: Vec3) {
        self.push_quad_uv(corners, normal, Vec2::ONE);
    }

    fn push_quad_uv(&mut self, corners: [Vec3; 4], normal: Vec3, uv_max: Vec2) {
        let base = self.vertices.len() as u32;
        let uvs = [
            Vec2::new(0.0, 0.0),
            Vec2::new(uv_max.x, 0.0),
            uv_max,
            Vec2::new(0.0, uv_max.y),
        ];
        for (p, uv) in corners.iter().zip(uvs) {
            self.vertices.push(Vertex {
                position: p.to_array(),
                normal: normal.to_array(),
                colour: [1.0; 3],
                uv: uv.to_array(),
            });
        }
        self.indices
            .extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }

    /// Appends a flat quad (corners counter-clockwise seen from the front)
    /// with one colour at every corner.
    pub fn push_coloured_quad(&mut self, corners: [Vec3; 4], colour: Vec3) {
        let base = self.vertices.len() as u32;
        let normal = (corners[1] - corners[0])
            .cross(corners[2] - corners[0])
            .normalize_or_zero();
        for (p, uv) in corners
            .iter()
            .zip([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
        {
            self.vertices.push(Vertex {
                position: p.to_array(),
                normal: normal.to_array(),
                colour: colour.to_array(),
                uv,
            });
        }
        self.indices
            .extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }

    /// The unit square in the xy plane, centred at the origin, facing +z;
    /// uv (0, 0) at the lower left.
    pub fn quad() -> Mesh {
        let mut m = Mesh::default();
        m.push_quad(
            [
                Vec3::new(-0.5, -0.5, 0.0),
                Vec3::new(0.5, -0.5, 0.0),
                Vec3::new(0.5, 0.5, 0.0),
                Vec3::new(-0.5, 0.5, 0.0),
            ],
            Vec3::Z,
        );
        m
    }

    /// A `width` x `height` rectangle (m) in the xy plane, centred, facing +z,
    /// with uv in metres so that checker squares are square in the world.
    pub fn rectangle(width: f32, height: f32) -> Mesh {
        let (w, h) = (width / 2.0, height / 2.0);
        let mut m = Mesh::default();
        m.push_quad_uv(
            [
                Vec3::new(-w, -h, 0.0),
                Vec3::new(w, -h, 0.0),
                Vec3::new(w, h, 0.0),
                Vec3::new(-w, h, 0.0),
            ],
            Vec3::Z,
            Vec2::new(width, height),
        );
        m
    }

    /// The unit cube centred at the origin, each face with its own uv square.
    pub fn cube() -> Mesh {
        let mut m = Mesh::default();
        for axis in 0..3 {
            for sign in [-1.0f32, 1.0] {
                let n =
                    Vec3::from_array(std::array::from_fn(|i| if i == axis { sign } else { 0.0 }));
                // Two tangents so that (t, b, n) is right-handed: faces wind outward.
                let t = Vec3::from_array(std::array::from_fn(|i| {
                    if i == (axis + 1) % 3 {
                        1.0
                    } else {
                        0.0
                    }
                }));
                let b = n.cross(t);
                let c = n * 0.5;
                m.push_quad(
                    [
                        c - 0.5 * t - 0.5 * b,
                        c + 0.5 * t - 0.5 * b,
                        c + 0.5 * t + 0.5 * b,
                        c - 0.5 * t + 0.5 * b,
                    ],
                    n,
                );
            }
        }
        m
    }

    /// A UV sphere of radius 1 centred at the origin.
    pub fn sphere(segments: u32, rings: u32) -> Mesh {
        let mut m = Mesh::default();
        for r in 0..=rings {
            let theta = std::f32::consts::PI * r as f32 / rings as f32;
            for s in 0..=segments {
                let phi = 2.0 * std::f32::consts::PI * s as f32 / segments as f32;
                let p = Vec3::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                );
                m.vertices.push(Vertex {
                    position: p.to_array(),
                    normal: p.to_array(),
                    colour: [1.0; 3],
                    uv: [s as f32 / segments as f32, r as f32 / rings as f32],
                });
            }
        }
        let row = segments + 1;
        for r in 0..rings {
            for s in 0..segments {
                let (a, b) = (r * row + s, (r + 1) * row + s);
                m.indices.extend([a, a + 1, b, a + 1, b + 1, b]);
            }
        }
        m
    }
}
