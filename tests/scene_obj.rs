//! OBJ loading against the real-world files of `tests/data/obj/`, as its
//! README says each must behave, and the Cornell box and Utah teapot rendered
//! on lavapipe with validation on.

use dioptra::calibration::Calibration;
use dioptra::gpu::context::ContextOptions;
use dioptra::render::headless::render;
use dioptra::render::renderer::RenderOptions;
use dioptra::scene::obj::{load_mesh, load_model, load_scene, ObjError};
use glam::Vec3;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/obj/")).join(name)
}

/// The loader's error for `path`, which must fail: one line naming the file,
/// and of the loader's own kind (what the tests below match on, never a word
/// of the message, which the file name could contain).
fn error_of(path: &Path) -> ObjError {
    let e = load_mesh(path).expect_err("must fail");
    let msg = format!("{e:#}");
    assert!(!msg.contains('\n'), "one line: {msg}");
    assert!(
        msg.contains(&path.display().to_string()),
        "names the file: {msg}"
    );
    match e.downcast::<ObjError>() {
        Ok(kind) => kind,
        Err(e) => panic!("not an ObjError: {e:#}"),
    }
}

#[test]
fn cornell_box_has_its_objects_and_mtl_colours() {
    let m = load_model(&data("cornell_box.obj")).unwrap();
    assert!(m.parts.len() >= 5, "{} parts", m.parts.len());
    let colours: Vec<Vec3> = m.parts.iter().filter_map(|p| p.diffuse).collect();
    assert_eq!(colours.len(), m.parts.len(), "every part has its Kd");
    assert!(
        colours.contains(&Vec3::new(1.0, 0.0, 0.0)),
        "red wall: {colours:?}"
    );
    assert!(
        colours.contains(&Vec3::new(1.0, 1.0, 1.0)),
        "white: {colours:?}"
    );
    // The MTL names texture maps that are not there: a warning, not an error.
    assert!(
        m.warnings.iter().any(|w| w.contains("texture")),
        "{:?}",
        m.warnings
    );
    for p in &m.parts {
        for v in &p.mesh.vertices {
            assert!(
                (Vec3::from(v.normal).length() - 1.0).abs() < 1e-4,
                "computed normals"
            );
        }
    }
}

#[test]
fn utah_teapot_without_its_mtl_warns_and_loads() {
    let m = load_model(&data("utah_teapot.obj")).unwrap();
    assert!(
        m.warnings.iter().any(|w| w.contains("material library")),
        "{:?}",
        m.warnings
    );
    assert!(m.parts.iter().all(|p| p.diffuse.is_none()));
    let tris: usize = m.parts.iter().map(|p| p.mesh.triangles()).sum();
    assert!(tris >= 9_438, "{tris} triangles");
    let s = load_scene(data("utah_teapot.obj").to_str().unwrap()).unwrap();
    assert!(s
        .objects
        .iter()
        .all(|o| o.material.colour == dioptra::scene::obj::DEFAULT_COLOUR));
}

#[test]
fn quad_is_triangulated() {
    let m = load_mesh(&data("quad.obj")).unwrap();
    // Quad (two triangles), Quad_face (one quad: two), Tri_v_vn (one).
    assert_eq!(m.triangles(), 5);
    assert!(m.indices.iter().all(|&i| (i as usize) < m.vertices.len()));
}

#[test]
fn triangle_colored_keeps_vertex_colours() {
    let m = load_mesh(&data("triangle_colored.obj")).unwrap();
    assert_eq!(m.triangles(), 1);
    let mut colours: Vec<[f32; 3]> = m.vertices.iter().map(|v| v.colour).collect();
    colours.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(
        colours,
        vec![[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]
    );
}

#[test]
fn empty_name_triangle_loads() {
    let m = load_model(&data("empty_name_triangle.obj")).unwrap();
    assert_eq!(m.merged().triangles(), 1);
}

#[test]
fn lines_only_is_a_clear_error() {
    let e = error_of(&data("lines.obj"));
    assert!(matches!(e, ObjError::NoTriangles { .. }), "{e:?}");
}

#[test]
fn invalid_index_is_a_clear_error() {
    // `f 4 5 7` with six vertices: tobj's own bounds check catches it.
    let e = error_of(&data("invalid_index.obj"));
    assert!(
        matches!(
            e,
            ObjError::Parse {
                error: tobj::LoadError::FaceVertexOutOfBounds,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn non_finite_coordinates_are_errors() {
    let dir = std::env::temp_dir().join(format!("dioptra-scene-obj-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, bad) in [
        ("nan.obj", "nan"),
        ("inf.obj", "inf"),
        ("neginf.obj", "-inf"),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, format!("v 0 0 0\nv 1 {bad} 0\nv 0 1 0\nf 1 2 3\n")).unwrap();
        let e = error_of(&p);
        assert!(
            matches!(
                e,
                ObjError::NonFinite {
                    what: "vertex coordinate",
                    ..
                }
            ),
            "{e:?}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn missing_file_is_a_clear_error() {
    let e = load_scene("/nonexistent/dir/model.obj").unwrap_err();
    assert!(format!("{e:#}").contains("not found"));
}

#[test]
fn cornell_box_and_teapot_render_on_lavapipe() {
    let cal = Calibration::builtin();
    for name in ["cornell_box.obj", "utah_teapot.obj"] {
        let scene = load_scene(data(name).to_str().unwrap()).unwrap();
        let r = render(
            &cal,
            &scene,
            RenderOptions::default(),
            1,
            &ContextOptions::validating(),
        )
        .expect("render");
        assert_eq!(r.validation_errors, 0);
        let lit = r
            .display
            .iter()
            .filter(|p| p.iter().any(|&c| c > 0))
            .count();
        assert!(lit > 1000, "{name}: only {lit} non-black display pixels");
        let mut layer_lit = 0;
        for (l, size) in r.layer_sizes.iter().enumerate() {
            for y in 0..size[1] {
                for x in 0..size[0] {
                    layer_lit += (r.layers.get(l, x, y)[..3].iter().any(|&v| v > 0.0)) as usize;
                }
            }
        }
        assert!(
            layer_lit > 1000,
            "{name}: only {layer_lit} non-black layer pixels"
        );
    }
}
