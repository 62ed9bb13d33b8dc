//! OBJ edge cases: texture and normal indices past the file's lists (warned
//! about or refused, naming the line), models whose every triangle has zero
//! area (warned about), and an MTL colour tobj would panic on (a warning and
//! the default material; found by tests/fuzz.rs).

use dioptra::scene::obj::{load_model, ObjError};
use std::path::PathBuf;

fn write(name: &str, files: &[(&str, &str)]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dioptra-obj-edge-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (f, text) in files {
        std::fs::write(dir.join(f), text).unwrap();
    }
    dir.join(files[0].0)
}

const TRIANGLE: &str = "v 0 0 -1\nv 1 0 -1\nv 0 1 -1\n";

#[test]
fn indices_past_a_missing_list_are_warned_about_with_their_line() {
    // No vt and no vn at all: tobj would drop the indices without a word.
    let path = write(
        "no-lists",
        &[(
            "m.obj",
            &format!("{TRIANGLE}f 1 2 3\nf 1/1 2/2 3/3\nf 1//1 2//1 3//1\n"),
        )],
    );
    let m = load_model(&path).unwrap();
    assert_eq!(m.parts.len(), 1);
    let w = &m.warnings;
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w[0].contains(
            ": line 5: texture coordinate index 1 points past the file's 0 texture coordinates"
        ),
        "{}",
        w[0]
    );
    assert!(
        w[1].contains(": line 6: normal index 1 points past the file's 0 normals"),
        "{}",
        w[1]
    );
}

#[test]
fn indices_past_an_existing_list_are_refused_with_their_line() {
    let path = write(
        "past",
        &[(
            "m.obj",
            &format!("{TRIANGLE}vt 0 0\nvt 1 0\nf 1/1 2/2 3/2\nf 1/1 2/2 3/9\nf 1/1 2/3 3/2\n"),
        )],
    );
    let e = load_model(&path)
        .unwrap_err()
        .downcast::<ObjError>()
        .unwrap();
    match e {
        ObjError::FaceIndex { problem, .. } => {
            assert_eq!(
                (
                    problem.line,
                    problem.what,
                    problem.index,
                    problem.count,
                    problem.faces
                ),
                (7, "texture coordinate", 9, 2, 2)
            );
        }
        other => panic!("{other:?}"),
    }
    let path = write(
        "past-normal",
        &[("m.obj", &format!("{TRIANGLE}vn 0 0 1\nf 1//1 2//1 3//-2\n"))],
    );
    let e = load_model(&path)
        .unwrap_err()
        .downcast::<ObjError>()
        .unwrap();
    assert!(
        matches!(&e, ObjError::FaceIndex { problem, .. } if problem.line == 5 && problem.what == "normal" && problem.index == -2),
        "{e:?}"
    );
}

#[test]
fn a_model_of_zero_area_triangles_is_warned_about() {
    // Collinear, and one point three times: nothing to rasterise.
    let path = write(
        "flat",
        &[(
            "m.obj",
            "v 0 0 -1\nv 1 1 -1\nv 2 2 -1\nv 5 5 -1\nf 1 2 3\nf 1 2 4\n",
        )],
    );
    let m = load_model(&path).unwrap();
    assert!(
        m.warnings
            .iter()
            .any(|w| w.ends_with("every triangle has zero area: the model draws nothing")),
        "{:?}",
        m.warnings
    );
    // One real triangle among them: no warning.
    let path = write(
        "one-real",
        &[(
            "m.obj",
            "v 0 0 -1\nv 1 1 -1\nv 2 2 -1\nv 0 1 -1\nf 1 2 3\nf 1 2 4\n",
        )],
    );
    assert!(load_model(&path).unwrap().warnings.is_empty());
}

#[test]
fn a_short_mtl_colour_is_a_warning_not_a_panic() {
    // tobj 4.0.5 unwraps a short colour list (kept as a fuzz regression too).
    let mtl = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/fuzz/mtl/short-colour.mtl"
    ))
    .unwrap();
    let path = write(
        "short",
        &[
            (
                "m.obj",
                &format!("mtllib m.mtl\n{TRIANGLE}usemtl m\nf 1 2 3\n"),
            ),
            ("m.mtl", &mtl),
        ],
    );
    let m = load_model(&path).unwrap();
    assert_eq!(m.parts[0].diffuse, None);
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    assert!(
        m.warnings[0].contains("m.mtl: line 3: Ks needs three numbers, got 2"),
        "{}",
        m.warnings[0]
    );
}
