//! A mesh of a million triangles (lavapipe, validation on): a finely
//! tessellated sphere written as an OBJ file, loaded by the normal loader and
//! rendered; its silhouette in every view matches the analytic sphere (the
//! pixels whose rays pass within its radius) except within a pixel of the edge.

mod scene_support;

use dioptra::gpu::context::{ContextOptions, GpuContext};
use dioptra::render::renderer::{RenderOptions, Renderer};
use dioptra::scene::load_scene;
use glam::DVec3;
use scene_support::{pixel_ray, pixel_width_at, ray_distance, temp_dir, tiny_calibration};
use std::io::Write;
use std::time::Instant;

/// A unit UV sphere with one vertex at each pole: 2 · segments · (rings − 1)
/// triangles.
fn write_sphere(path: &std::path::Path, segments: usize, rings: usize) -> usize {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    writeln!(f, "o sphere\nv 0 1 0").unwrap();
    for r in 1..rings {
        let theta = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let phi = std::f64::consts::TAU * s as f64 / segments as f64;
            let (x, y, z) = (
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            writeln!(f, "v {x:.7} {y:.7} {z:.7}").unwrap();
        }
    }
    writeln!(f, "v 0 -1 0").unwrap();
    // OBJ indices from 1: the north pole, then rings of `segments`, then the south pole.
    let ring = |r: usize, s: usize| 2 + (r - 1) * segments + s % segments;
    let south = 2 + (rings - 1) * segments;
    let mut tris = 0;
    for s in 0..segments {
        writeln!(f, "f 1 {} {}", ring(1, s + 1), ring(1, s)).unwrap();
        writeln!(
            f,
            "f {south} {} {}",
            ring(rings - 1, s),
            ring(rings - 1, s + 1)
        )
        .unwrap();
        tris += 2;
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (
                ring(r, s),
                ring(r, s + 1),
                ring(r + 1, s),
                ring(r + 1, s + 1),
            );
            writeln!(f, "f {a} {b} {d}\nf {a} {d} {c}").unwrap();
            tris += 2;
        }
    }
    tris
}

#[test]
fn million_triangle_sphere_matches_the_analytic_silhouette() {
    let dir = temp_dir("large-mesh");
    let path = dir.join("sphere.obj");
    let written = write_sphere(&path, 1000, 501);
    assert!(written >= 1_000_000, "{written} triangles");

    let t0 = Instant::now();
    // The normal path: placed 4 cm across at the mid plane (0.394 m).
    let scene = load_scene(path.to_str().unwrap()).unwrap();
    let load_s = t0.elapsed().as_secs_f64();
    assert_eq!(scene.triangles(), written);

    let cal = tiny_calibration();
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    // No depth filter: every layer shows the whole sphere.
    let options = RenderOptions {
        filter: None,
        ..RenderOptions::default()
    };
    let t1 = Instant::now();
    let mut r = Renderer::new(&ctx.device, &cal, &scene, options).unwrap();
    let upload_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    r.frame().unwrap();
    let render_s = t2.elapsed().as_secs_f64();
    let layers = r.read_layers().unwrap();
    eprintln!(
        "{written} triangles: load {load_s:.2} s, upload {upload_s:.2} s, first frame {render_s:.2} s"
    );

    let (centre, radius) = (DVec3::new(0.0, 0.0, -0.394), 0.02);
    let mut covered = 0;
    for (v, view) in r.layout.views.iter().enumerate() {
        // One pixel's width at the sphere's distance.
        let px_m = pixel_width_at(&cal, view, 0.394);
        for y in 0..view.layer_size[1] {
            for x in 0..view.layer_size[0] {
                let (o, dir) = pixel_ray(&cal, &r.layout, v, x, y);
                let miss = ray_distance(o, dir, centre) - radius;
                if miss.abs() < px_m {
                    continue; // within a pixel of the silhouette
                }
                let lit = layers.get(v, x, y)[0] > 0.0;
                assert_eq!(
                    lit,
                    miss < 0.0,
                    "view {v} pixel ({x}, {y}): lit {lit}, ray passes {:.2} px {} the sphere",
                    miss.abs() / px_m,
                    if miss < 0.0 { "inside" } else { "outside" }
                );
                covered += lit as usize;
            }
        }
    }
    // About 2.9 degrees of radius at 0.13 to 0.2 degrees a pixel.
    assert!(covered > 6 * 500, "{covered} covered pixels");
    drop(r);
    ctx.check_validation().unwrap();
    std::fs::remove_dir_all(&dir).ok();
}
