//! A scene from what the command line names: a built-in stimulus, a scene
//! file or an OBJ model.

use super::Scene;
use anyhow::{bail, Result};
use std::path::Path;

/// `builtin:NAME?key=value&...`, a scene file (`.toml`) or an OBJ file
/// (placed at 0.394 m, the prototype's mid plane).
pub fn load_scene(spec: &str) -> Result<Scene> {
    if let Some(name) = spec.strip_prefix("builtin:") {
        return super::builtin::from_spec(name);
    }
    let path = Path::new(spec);
    if !path.exists() {
        bail!("{spec}: scene file not found");
    }
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
    {
        return super::file::load(path);
    }
    super::obj::model_scene(path, 0.394)
}
