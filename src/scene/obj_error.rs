//! Why an OBJ file cannot be drawn: one kind per cause, so callers (and
//! tests) can tell a parse error from a non-finite value or an empty model
//! without reading the message, which also holds the file's name.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ObjError {
    /// tobj rejected the file (it could not be read, a line did not parse,
    /// a face indexes past the file's vertices).
    #[error("{}: {error}", file.display())]
    Parse {
        file: PathBuf,
        error: tobj::LoadError,
    },
    /// A coordinate, colour or exponent is NaN or infinite.
    #[error("{}: model '{model}' has a non-finite {what}", file.display())]
    NonFinite {
        file: PathBuf,
        model: String,
        what: &'static str,
    },
    /// A triangle indexes a vertex past the model's list.
    #[error("{}: model '{model}' indexes vertex {index} of {count}", file.display())]
    VertexIndex {
        file: PathBuf,
        model: String,
        index: u32,
        count: usize,
    },
    /// A face's texture-coordinate or normal index points past a list the
    /// file has (src/scene/obj_indices.rs; where it has none, a warning).
    #[error("{}: {problem}", file.display())]
    FaceIndex {
        file: PathBuf,
        problem: super::obj_indices::PastTheList,
    },
    /// Only points, lines or nothing at all.
    #[error("{}: no triangles to draw (only points or lines, or empty)", file.display())]
    NoTriangles { file: PathBuf },
}
