//! Safe output writing: a set of files lands in its folder all together or not
//! at all, and an unwritable folder is found before any rendering is done.
//!
//! Files are written into a fresh hidden staging folder inside the output
//! folder (so the final renames stay on one file system), then renamed into
//! place. Files they replace are moved into the staging folder first, so a
//! failure part-way through the renames can put everything back.
//!
//! Every error is one line naming the path and the problem.

use anyhow::{anyhow, bail, Result};
use std::fs;
use std::io::Write;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static UNIQUE: AtomicU64 = AtomicU64::new(0);

/// A name no other process or call uses: `prefix-pid-counter-nanos`.
fn unique_name(prefix: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!(
        ".dioptra-{prefix}-{}-{}-{nanos}",
        std::process::id(),
        UNIQUE.fetch_add(1, Ordering::Relaxed)
    )
}

/// A folder's path for messages, with a trailing slash: "out/".
fn dir_name(p: &Path) -> String {
    let s = p.display().to_string();
    if s.ends_with('/') {
        s
    } else {
        format!("{s}/")
    }
}

/// What an output could not do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputProblem {
    CannotCreate,
    CannotCreateStaging,
    CannotWrite,
    CannotRemove,
    CannotReplace,
}

impl std::fmt::Display for OutputProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            OutputProblem::CannotCreate => "cannot create",
            OutputProblem::CannotCreateStaging => "cannot create staging folder",
            OutputProblem::CannotWrite => "cannot write",
            OutputProblem::CannotRemove => "cannot remove",
            OutputProblem::CannotReplace => "cannot replace",
        })
    }
}

/// One line: the path (a folder with its trailing slash), what could not be
/// done, and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{path}: {kind}: {cause}")]
pub struct OutputError {
    pub path: String,
    pub kind: OutputProblem,
    pub cause: String,
}

fn fail(
    path: impl std::fmt::Display,
    kind: OutputProblem,
    cause: impl std::fmt::Display,
) -> anyhow::Error {
    OutputError {
        path: path.to_string(),
        kind,
        cause: cause.to_string(),
    }
    .into()
}

/// Creates `dir` and any missing parents, returning the folders it created,
/// outermost first (so removing them in reverse undoes it).
fn create_dirs(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut missing = Vec::new();
    let mut p = Some(dir);
    while let Some(d) = p {
        if d.as_os_str().is_empty() {
            break;
        }
        match fs::symlink_metadata(d) {
            Ok(m) if m.is_dir() => break,
            // A symlink to a folder counts as the folder.
            Ok(m) if m.file_type().is_symlink() && d.is_dir() => break,
            Ok(_) => {
                if d == dir {
                    return Err(fail(
                        dir_name(dir),
                        OutputProblem::CannotCreate,
                        "a file is in the way",
                    ));
                }
                // Creating its child below reports it as not a directory.
                break;
            }
            Err(_) => missing.push(d),
        }
        p = d.parent();
    }
    let mut created = Vec::new();
    for d in missing.into_iter().rev() {
        if let Err(e) = fs::create_dir(d) {
            if e.kind() == std::io::ErrorKind::AlreadyExists && d.is_dir() {
                continue;
            }
            remove_dirs(&created);
            return Err(fail(dir_name(dir), OutputProblem::CannotCreate, e));
        }
        created.push(d.to_path_buf());
    }
    Ok(created)
}

/// Removes folders made by [`create_dirs`], innermost first; only empty ones.
fn remove_dirs(created: &[PathBuf]) {
    for d in created.iter().rev() {
        let _ = fs::remove_dir(d);
    }
}

/// Checks that files can be written into `dir`: creates it if needed (and
/// removes it again if it did), then creates and deletes a probe file.
pub fn check_writable(dir: &Path) -> Result<()> {
    let created = create_dirs(dir)?;
    let result = probe(dir);
    remove_dirs(&created);
    result
}

fn probe(dir: &Path) -> Result<()> {
    if !dir.is_dir() {
        return Err(fail(
            dir_name(dir),
            OutputProblem::CannotWrite,
            "not a directory",
        ));
    }
    let path = dir.join(unique_name("probe"));
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&path)
        .map_err(|e| fail(dir_name(dir), OutputProblem::CannotWrite, e))?;
    let written = f.write_all(b"dioptra").and_then(|_| f.flush());
    drop(f);
    let removed = fs::remove_file(&path);
    written.map_err(|e| fail(path.display(), OutputProblem::CannotWrite, e))?;
    removed.map_err(|e| fail(path.display(), OutputProblem::CannotRemove, e))?;
    Ok(())
}

/// Checks, before any work, that the file `path` can be written: its folder
/// exists and takes a probe file (created, then removed), and `path` itself,
/// when it exists, is a file open for writing (opened without truncating).
/// For outputs written through a temporary file in the same folder, and
/// for files appended to.
pub fn check_file_writable(path: &Path) -> Result<()> {
    if path.as_os_str().is_empty() || path.file_name().is_none() {
        return Err(fail(
            path.display(),
            OutputProblem::CannotWrite,
            "not a file name",
        ));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(fail(
            path.display(),
            OutputProblem::CannotWrite,
            format!("{}: no such folder", dir.display()),
        ));
    }
    if path.is_dir() {
        return Err(fail(
            path.display(),
            OutputProblem::CannotWrite,
            "a folder is in the way",
        ));
    }
    if path.exists() {
        fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| fail(path.display(), OutputProblem::CannotWrite, e))?;
    }
    probe(&dir).map_err(|e| fail(path.display(), OutputProblem::CannotWrite, e))
}

/// Writes `bytes` to `path` through a temporary file in the same folder.
pub fn write_file_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        bail!("{}: no such folder", dir.display());
    }
    let name = path
        .file_name()
        .ok_or_else(|| anyhow!("{}: not a file name", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    std::fs::write(&tmp, bytes).map_err(|e| anyhow!("{}: cannot write: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::anyhow!("{}: cannot write: {e}", path.display())
    })
}

/// Files to write into one folder, all or nothing (see the module docs).
#[derive(Debug)]
pub struct OutputSet {
    dir: PathBuf,
    files: Vec<(String, Vec<u8>)>,
}

/// What one commit has done so far, to undo on failure.
#[derive(Default)]
struct Undo {
    /// Folders made for the commit (the output folder and sub-folders), in order.
    created: Vec<PathBuf>,
    /// Files renamed into place: (final path, backup of what it replaced).
    placed: Vec<(PathBuf, Option<PathBuf>)>,
}

impl OutputSet {
    /// An empty set for `dir`, checked writable now (see [`check_writable`]),
    /// so that a bad folder fails before any rendering work.
    pub fn new(dir: &Path) -> Result<Self> {
        check_writable(dir)?;
        Ok(OutputSet {
            dir: dir.to_path_buf(),
            files: Vec::new(),
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Adds a file at `relative` (a path inside the folder, '/'-separated;
    /// checked at commit).
    pub fn add(&mut self, relative: &str, bytes: Vec<u8>) {
        self.files.push((relative.to_string(), bytes));
    }

    /// The relative paths added so far.
    pub fn paths(&self) -> impl Iterator<Item = &str> {
        self.files.iter().map(|(p, _)| p.as_str())
    }

    fn check_paths(&self) -> Result<()> {
        let mut seen = std::collections::HashSet::new();
        for (rel, _) in &self.files {
            let p = Path::new(rel);
            let ok = rel
                .split('/')
                .all(|s| !s.is_empty() && s != "." && s != "..")
                && p.components().all(|c| matches!(c, Component::Normal(_)));
            if !ok {
                bail!(
                    "{}: not a file path inside {}",
                    self.dir.join(rel).display(),
                    dir_name(&self.dir)
                );
            }
            if !seen.insert(p.to_path_buf()) {
                bail!("{}: added twice", self.dir.join(rel).display());
            }
        }
        Ok(())
    }

    /// Writes every file, or on any error none: whatever was written is
    /// removed, replaced files are restored and a folder made here is removed.
    pub fn commit(self) -> Result<()> {
        self.check_paths()?;
        let mut undo = Undo {
            created: create_dirs(&self.dir)?,
            ..Undo::default()
        };
        let staging = self.dir.join(unique_name("staging"));
        if let Err(e) = fs::create_dir(&staging) {
            remove_dirs(&undo.created);
            return Err(fail(
                dir_name(&self.dir),
                OutputProblem::CannotCreateStaging,
                e,
            ));
        }
        let result = self
            .stage(&staging.join("files"))
            .and_then(|_| self.place(&staging, &mut undo));
        match result {
            Ok(()) => {
                // Only the backups of replaced files are left there.
                let _ = fs::remove_dir_all(&staging);
                Ok(())
            }
            Err(e) => {
                rollback(&undo);
                let _ = fs::remove_dir_all(&staging);
                remove_dirs(&undo.created);
                Err(e)
            }
        }
    }

    fn stage(&self, files: &Path) -> Result<()> {
        for (rel, bytes) in &self.files {
            let path = files.join(rel);
            if let Some(parent) = path.parent() {
                fs::create_dir_all(parent).map_err(|e| {
                    let name = self.dir.join(rel);
                    if e.kind() == std::io::ErrorKind::AlreadyExists {
                        fail(
                            name.display(),
                            OutputProblem::CannotWrite,
                            "a folder on its path is a file",
                        )
                    } else {
                        fail(name.display(), OutputProblem::CannotWrite, e)
                    }
                })?;
            }
            let mut f = fs::File::create(&path)
                .map_err(|e| fail(self.dir.join(rel).display(), OutputProblem::CannotWrite, e))?;
            f.write_all(bytes)
                .and_then(|_| f.flush())
                .map_err(|e| fail(self.dir.join(rel).display(), OutputProblem::CannotWrite, e))?;
        }
        Ok(())
    }

    fn place(&self, staging: &Path, undo: &mut Undo) -> Result<()> {
        let files = staging.join("files");
        let backups = staging.join("replaced");
        for (i, (rel, _)) in self.files.iter().enumerate() {
            let target = self.dir.join(rel);
            if let Some(parent) = target.parent() {
                undo.created.extend(create_dirs(parent)?);
            }
            let backup = match fs::symlink_metadata(&target) {
                Ok(m) if m.is_dir() => {
                    return Err(fail(
                        target.display(),
                        OutputProblem::CannotReplace,
                        "it is a directory",
                    ))
                }
                Ok(_) => {
                    fs::create_dir_all(&backups)
                        .map_err(|e| fail(dir_name(&backups), OutputProblem::CannotCreate, e))?;
                    let b = backups.join(i.to_string());
                    fs::rename(&target, &b)
                        .map_err(|e| fail(target.display(), OutputProblem::CannotReplace, e))?;
                    Some(b)
                }
                Err(_) => None,
            };
            if let Err(e) = fs::rename(files.join(rel), &target) {
                if let Some(b) = &backup {
                    let _ = fs::rename(b, &target);
                }
                return Err(fail(target.display(), OutputProblem::CannotWrite, e));
            }
            undo.placed.push((target, backup));
        }
        Ok(())
    }
}

/// Takes back the files placed so far and restores what they replaced.
fn rollback(undo: &Undo) {
    for (target, backup) in undo.placed.iter().rev() {
        let _ = fs::remove_file(target);
        if let Some(b) = backup {
            let _ = fs::rename(b, target);
        }
    }
}

fn encode_png(width: u32, height: u32, depth: png::BitDepth, data: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(depth);
    let mut writer = encoder
        .write_header()
        .map_err(|e| anyhow!("PNG {width} x {height}: {e}"))?;
    writer
        .write_image_data(data)
        .map_err(|e| anyhow!("PNG {width} x {height}: {e}"))?;
    writer
        .finish()
        .map_err(|e| anyhow!("PNG {width} x {height}: {e}"))?;
    Ok(out)
}

fn check_len(width: u32, height: u32, len: usize) -> Result<()> {
    let want = width as u64 * height as u64 * 3;
    if width == 0 || height == 0 || len as u64 != want {
        bail!("PNG {width} x {height}: {len} RGB values given, {want} needed");
    }
    Ok(())
}

/// An 8-bit RGB PNG of `rgb` (row-major, 3 bytes a pixel).
pub fn png_rgb8(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>> {
    check_len(width, height, rgb.len())?;
    encode_png(width, height, png::BitDepth::Eight, rgb)
}

/// A 16-bit RGB PNG of `rgb` (row-major, 3 values a pixel; stored big-endian
/// as PNG requires).
pub fn png_rgb16(width: u32, height: u32, rgb: &[u16]) -> Result<Vec<u8>> {
    check_len(width, height, rgb.len())?;
    let bytes: Vec<u8> = rgb.iter().flat_map(|v| v.to_be_bytes()).collect();
    encode_png(width, height, png::BitDepth::Sixteen, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh, not yet existing path under the system's temporary folder.
    fn scratch(name: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!(
            "dioptra-output-test-{name}-{}-{}",
            std::process::id(),
            UNIQUE.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = fs::remove_dir_all(&p);
        p
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn commit_writes_every_file() {
        let root = scratch("ok");
        let dir = root.join("out");
        let mut set = OutputSet::new(&dir).unwrap();
        // Checking did not leave the folder behind.
        assert!(!root.exists());
        set.add("a.bin", vec![1, 2, 3]);
        set.add("sub/b.txt", b"hello".to_vec());
        set.commit().unwrap();
        assert_eq!(listing(&dir), vec!["a.bin", "sub"]);
        assert_eq!(fs::read(dir.join("a.bin")).unwrap(), vec![1, 2, 3]);
        assert_eq!(fs::read(dir.join("sub/b.txt")).unwrap(), b"hello");
        // Replacing existing files.
        let mut set = OutputSet::new(&dir).unwrap();
        set.add("a.bin", vec![9]);
        set.commit().unwrap();
        assert_eq!(fs::read(dir.join("a.bin")).unwrap(), vec![9]);
        assert_eq!(listing(&dir), vec!["a.bin", "sub"]);
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn failure_while_staging_leaves_nothing() {
        let root = scratch("stage");
        let dir = root.join("out");
        let mut set = OutputSet::new(&dir).unwrap();
        set.add("a.bin", vec![1]);
        // Its parent is the file above: fails after a.bin is staged.
        set.add("a.bin/b.bin", vec![2]);
        let err = set.commit().unwrap_err().to_string();
        assert!(!err.contains('\n'), "{err}");
        assert!(err.contains("a.bin/b.bin"), "{err}");
        assert!(!dir.exists(), "{err}");
        assert!(!root.exists(), "{err}");
    }

    #[test]
    fn failure_while_placing_restores_the_folder() {
        let dir = scratch("place");
        fs::create_dir_all(&dir).unwrap();
        fs::write(dir.join("x"), b"old x").unwrap();
        fs::write(dir.join("a.bin"), b"old a").unwrap();
        let mut set = OutputSet::new(&dir).unwrap();
        set.add("a.bin", b"new a".to_vec());
        set.add("new.bin", b"new".to_vec());
        // An existing file is this one's parent: fails after two are placed.
        set.add("x/y.bin", vec![2]);
        let err = set.commit().unwrap_err().to_string();
        assert!(!err.contains('\n'), "{err}");
        assert!(err.contains("x/"), "{err}");
        assert_eq!(listing(&dir), vec!["a.bin", "x"], "{err}");
        assert_eq!(fs::read(dir.join("a.bin")).unwrap(), b"old a");
        assert_eq!(fs::read(dir.join("x")).unwrap(), b"old x");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_paths_are_refused_before_writing() {
        let dir = scratch("paths");
        for bad in ["../escape", "/abs", "", "a/./b", "dup"] {
            let mut set = OutputSet::new(&dir).unwrap();
            set.add("dup", vec![]);
            set.add(bad, vec![]);
            let err = set.commit().unwrap_err().to_string();
            assert!(!err.contains('\n'), "{err}");
            assert!(!dir.exists(), "{bad}: {err}");
        }
    }

    #[test]
    fn unwritable_folders_give_one_line() {
        let root = scratch("file");
        fs::create_dir_all(&root).unwrap();
        let file = root.join("regular");
        fs::write(&file, b"").unwrap();
        for dir in [
            file.join("sub"),
            file.clone(),
            PathBuf::from("/etc/hostname/sub"),
        ] {
            if dir.starts_with("/etc") && !Path::new("/etc/hostname").is_file() {
                continue;
            }
            let err = check_writable(&dir).unwrap_err().to_string();
            assert!(!err.contains('\n'), "{err}");
            assert!(err.starts_with(&dir_name(&dir)), "{err}");
            let err = OutputSet::new(&dir).unwrap_err().to_string();
            assert!(err.contains("cannot create"), "{err}");
        }
        assert_eq!(
            check_writable(&file.join("sub")).unwrap_err().to_string(),
            format!(
                "{}/sub/: cannot create: Not a directory (os error 20)",
                file.display()
            )
        );
        assert_eq!(listing(&root), vec!["regular"]);
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn pngs_decode_to_their_pixels() {
        let rgb8: Vec<u8> = (0..2 * 3 * 3).map(|i| (i * 13) as u8).collect();
        let rgb16: Vec<u16> = (0..2 * 3 * 3).map(|i| (i * 3001) as u16).collect();
        for (bytes, want) in [
            (png_rgb8(2, 3, &rgb8).unwrap(), rgb8.clone()),
            (
                png_rgb16(2, 3, &rgb16).unwrap(),
                rgb16.iter().flat_map(|v| v.to_be_bytes()).collect(),
            ),
        ] {
            let decoder = png::Decoder::new(bytes.as_slice());
            let mut reader = decoder.read_info().unwrap();
            let mut buf = vec![0; reader.output_buffer_size()];
            let info = reader.next_frame(&mut buf).unwrap();
            assert_eq!((info.width, info.height), (2, 3));
            assert_eq!(info.color_type, png::ColorType::Rgb);
            assert_eq!(&buf[..info.buffer_size()], want.as_slice());
        }
        assert!(png_rgb8(2, 3, &rgb8[1..]).is_err());
        assert!(png_rgb16(0, 3, &[]).is_err());
    }
}
