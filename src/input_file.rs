//! Reading a file a user names: regular files only, and no larger than the
//! loader's bound. A calibration, scene or OBJ may name any path, and a
//! device such as /dev/zero reads forever (the fuzz harness, tests/fuzz.rs,
//! found an OBJ whose `mtllib /dev/zero` ran the loader out of memory); a
//! FIFO would block.

use std::io::Read;
use std::path::Path;

/// Calibration and scene TOML, CSV tables, MTL libraries.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;
/// OBJ models (a million triangles is about 100 MB of OBJ).
pub const MAX_MODEL_BYTES: u64 = 2 << 30;
/// Texture maps (16384 x 16384 RGBA, uncompressed, is 1 GiB).
pub const MAX_IMAGE_BYTES: u64 = 1 << 30;

/// The bytes of `path`, if it is a regular file of at most `max` bytes.
pub fn read(path: &Path, max: u64) -> std::io::Result<Vec<u8>> {
    use std::io::{Error, ErrorKind};
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(Error::new(ErrorKind::InvalidInput, "not a regular file"));
    }
    if meta.len() > max {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("{} bytes, more than {max}", meta.len()),
        ));
    }
    // Bounded even if the file grows while it is read.
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)?
        .take(max + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("more than {max} bytes"),
        ));
    }
    Ok(bytes)
}

/// As [`read`], as UTF-8 text.
pub fn read_text(path: &Path, max: u64) -> std::io::Result<String> {
    String::from_utf8(read(path, max)?)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_large_files_are_refused() {
        let e = read(Path::new("/dev/zero"), MAX_TEXT_BYTES).unwrap_err();
        assert_eq!(e.to_string(), "not a regular file");
        let p = std::env::temp_dir().join(format!("dioptra-input-{}", std::process::id()));
        std::fs::write(&p, [b'x'; 100]).unwrap();
        assert_eq!(read(&p, 100).unwrap().len(), 100);
        assert_eq!(
            read(&p, 99).unwrap_err().to_string(),
            "100 bytes, more than 99"
        );
        std::fs::remove_file(&p).unwrap();
    }
}
