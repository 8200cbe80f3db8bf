//! Atomic writes: a file appears complete under its name or not at all.
//!
//! Bytes go to a temporary file `.<name>.<pid>-<n>.tmp` beside the target
//! (same directory, hence same file system, so the final rename is atomic),
//! which is flushed and fsynced before it is renamed onto the target. A
//! [`Staged`] file that is dropped before [`Staged::commit`] removes its
//! temporary, so an error or a panic anywhere in between leaves the target
//! as it was and no temporary behind.

use super::IoError;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Distinguishes the temporaries of one process (threads may write the
/// same target concurrently in tests).
static TEMP_COUNTER: AtomicUsize = AtomicUsize::new(0);

/// Tries before giving up on finding a free temporary name.
const MAX_NAME_ATTEMPTS: usize = 64;

/// Atomic write: writes via `f` into a temporary file in the same
/// directory (name starting with `.` and ending in `.tmp`), fsyncs it, then
/// renames it onto `path`. On any error (from `f`, the flush, the fsync or
/// the rename) the temporary file is removed and an existing `path` is left
/// untouched; errors of the file system are [`IoError::Write`] naming
/// `path`, errors returned by `f` are passed through.
pub fn write_atomic(
    path: &Path,
    f: impl FnOnce(&mut BufWriter<File>) -> Result<(), IoError>,
) -> Result<(), IoError> {
    let mut staged = Staged::create(path)?;
    f(staged.writer()?)?;
    staged.finish()?;
    staged.commit()
}

/// A file being written under a temporary name, renamed onto its target by
/// [`Staged::commit`]; removed if dropped before that.
#[derive(Debug)]
pub(crate) struct Staged {
    target: PathBuf,
    temp: PathBuf,
    writer: Option<BufWriter<File>>,
    committed: bool,
}

impl Staged {
    /// Creates the temporary file for `target`.
    pub(crate) fn create(target: &Path) -> Result<Staged, IoError> {
        let name = target.file_name().ok_or_else(|| {
            IoError::write(
                target,
                std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path names no file"),
            )
        })?;
        let dir = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let pid = std::process::id();
        let mut last_error = None;
        for _ in 0..MAX_NAME_ATTEMPTS {
            let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
            let mut temp_name = std::ffi::OsString::from(".");
            temp_name.push(name);
            temp_name.push(format!(".{pid}-{n}.tmp"));
            let temp = dir.join(temp_name);
            match OpenOptions::new().write(true).create_new(true).open(&temp) {
                Ok(file) => {
                    return Ok(Staged {
                        target: target.to_path_buf(),
                        temp,
                        writer: Some(BufWriter::new(file)),
                        committed: false,
                    })
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last_error = Some(e),
                Err(e) => return Err(IoError::write(target, e)),
            }
        }
        Err(IoError::write(
            target,
            last_error.unwrap_or_else(|| std::io::Error::other("no free temporary name")),
        ))
    }

    /// The writer into the temporary file; an error after [`Staged::finish`].
    pub(crate) fn writer(&mut self) -> Result<&mut BufWriter<File>, IoError> {
        let target = &self.target;
        self.writer.as_mut().ok_or_else(|| {
            IoError::write(target, std::io::Error::other("the file is already closed"))
        })
    }

    /// Flushes, fsyncs and closes the temporary file.
    pub(crate) fn finish(&mut self) -> Result<(), IoError> {
        if let Some(mut writer) = self.writer.take() {
            writer
                .flush()
                .map_err(|e| IoError::write(&self.target, e))?;
            let file = writer
                .into_inner()
                .map_err(|e| IoError::write(&self.target, e.into_error()))?;
            file.sync_all()
                .map_err(|e| IoError::write(&self.target, e))?;
        }
        Ok(())
    }

    /// Finishes the temporary file if needed and renames it onto the target.
    pub(crate) fn commit(mut self) -> Result<(), IoError> {
        self.finish()?;
        std::fs::rename(&self.temp, &self.target).map_err(|e| IoError::write(&self.target, e))?;
        self.committed = true;
        sync_parent_dir(&self.target);
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            // Close before removing (needed on Windows); the removal error,
            // if any, cannot be reported from here and the original error
            // is the one that matters.
            self.writer = None;
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Makes the rename itself durable where the platform allows it (opening
/// a directory fails on Windows, which needs no such step).
fn sync_parent_dir(target: &Path) {
    let dir = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// The names of the temporaries [`write_atomic`] left in `dir` (none,
/// when every write committed or cleaned up), for tests.
#[cfg(test)]
pub(super) fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_the_bytes_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.bin");
        write_atomic(&path, |w| {
            w.write_all(b"hello").map_err(|e| IoError::write(&path, e))
        })
        .unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"hello");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn temporary_is_hidden_beside_the_target() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.exr");
        write_atomic(&path, |_| {
            let names = leftovers(dir.path());
            assert_eq!(names.len(), 1, "{names:?}");
            assert!(names[0].starts_with(".b.exr."), "{names:?}");
            Ok(())
        })
        .unwrap();
    }

    #[test]
    fn a_failing_writer_leaves_the_existing_file_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("keep.hdr");
        std::fs::write(&path, b"original").unwrap();
        let err = write_atomic(&path, |w| {
            w.write_all(&[7u8; 100_000]).unwrap();
            Err(IoError::decode(Path::new("source.hdr"), "made-up failure"))
        })
        .unwrap_err();
        assert!(matches!(err, IoError::Decode { .. }), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), b"original");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn a_missing_folder_is_a_write_error_naming_the_target() {
        // Permissions do not stop root, so use folders that cannot exist.
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no/such/folder/out.exr");
        let err = write_atomic(&missing, |_| Ok(())).unwrap_err();
        assert!(matches!(err, IoError::Write { .. }), "{err}");
        assert!(err
            .to_string()
            .starts_with(&format!("{}: cannot write: ", missing.display())));

        let file = dir.path().join("plain-file");
        std::fs::write(&file, b"x").unwrap();
        let under_file = file.join("out.exr");
        let err = write_atomic(&under_file, |_| Ok(())).unwrap_err();
        assert!(matches!(err, IoError::Write { .. }), "{err}");
        assert_eq!(err.path(), under_file);
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn a_panicking_writer_removes_its_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        let result = std::panic::catch_unwind(|| {
            let _ = write_atomic(&path, |w| {
                w.write_all(b"partial").unwrap();
                panic!("encoder bug");
            });
        });
        assert!(result.is_err());
        assert!(!path.exists());
        assert!(leftovers(dir.path()).is_empty());
    }
}
