//! Output folders that change all at once or not at all.

use crate::io::IoError;
use std::path::{Path, PathBuf};

/// A hidden folder inside an output folder that collects a run's files,
/// subfolders included; [`Staging::commit`] moves them into place, and
/// dropping it without a commit removes them, so a run that fails (a bad
/// input, a full disk) leaves the output folder as it was.
pub(crate) struct Staging {
    out_dir: PathBuf,
    dir: PathBuf,
    /// The folders of `out_dir`'s path that [`Staging::new`] made, the
    /// outermost first: removed again (if empty) when nothing is committed.
    made: Vec<PathBuf>,
    committed: bool,
}

impl Staging {
    /// Stages for `out_dir` (made if missing) in `.{tool}-{pid}.tmp` inside
    /// it, the same file system, so that moving is renaming.
    pub(crate) fn new(out_dir: &Path, tool: &str) -> std::io::Result<Staging> {
        let made: Vec<PathBuf> = out_dir
            .ancestors()
            .take_while(|p| !p.as_os_str().is_empty() && !p.exists())
            .map(Path::to_path_buf)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        let dir = out_dir.join(format!(".{tool}-{}.tmp", std::process::id()));
        let staging = Staging {
            out_dir: out_dir.to_path_buf(),
            dir,
            made,
            committed: false,
        };
        std::fs::create_dir_all(&staging.dir)?;
        Ok(staging)
    }

    /// Where the file at `relative` (e.g. `errors/a.png`) of the output
    /// folder is staged; its folder must be made with [`Staging::folder`].
    pub(crate) fn path(&self, relative: impl AsRef<Path>) -> PathBuf {
        self.dir.join(relative)
    }

    /// Makes the staged subfolder `relative`.
    pub(crate) fn folder(&self, relative: impl AsRef<Path>) -> Result<(), IoError> {
        let staged = self.path(relative);
        std::fs::create_dir_all(&staged).map_err(|source| IoError::Write {
            path: self.final_path(&staged),
            source,
        })
    }

    /// An error about a staged file, re-pointed at its final name.
    pub(crate) fn rename_error(&self, error: IoError) -> IoError {
        match error {
            IoError::Write { path, source } => IoError::Write {
                path: self.final_path(&path),
                source,
            },
            other => other,
        }
    }

    fn final_path(&self, staged: &Path) -> PathBuf {
        match staged.strip_prefix(&self.dir) {
            Ok(relative) => self.out_dir.join(relative),
            Err(_) => staged.to_path_buf(),
        }
    }

    /// Moves every staged file to its place in the output folder (making
    /// its subfolders), the files named in `last` after all the others: a
    /// folder whose `last` files are new has all its other files.
    pub(crate) fn commit(mut self, last: &[&str]) -> Result<(), IoError> {
        // From here on the output folder is the user's, even if a move fails.
        self.committed = true;
        let mut staged = Vec::new();
        self.list(&self.dir, &mut staged)?;
        staged.sort_by_key(|p| {
            p.file_name()
                .is_some_and(|n| last.iter().any(|l| n == std::ffi::OsStr::new(l)))
        });
        for path in staged {
            let target = self.final_path(&path);
            let write_error = |source| IoError::Write {
                path: target.clone(),
                source,
            };
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent).map_err(write_error)?;
            }
            std::fs::rename(&path, &target).map_err(write_error)?;
        }
        Ok(())
    }

    /// The files under `dir`, depth first.
    fn list(&self, dir: &Path, files: &mut Vec<PathBuf>) -> Result<(), IoError> {
        let entries = std::fs::read_dir(dir).map_err(|source| IoError::Write {
            path: self.final_path(dir),
            source,
        })?;
        let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        for path in paths {
            if path.is_dir() {
                self.list(&path, files)?;
            } else {
                files.push(path);
            }
        }
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
        if !self.committed {
            // Innermost first; `remove_dir` leaves a folder that is not empty.
            for folder in self.made.iter().rev() {
                let _ = std::fs::remove_dir(folder);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_commit_moves_subfolders_and_the_last_files_last() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path();
        std::fs::write(out.join("report.json"), "old").unwrap();
        let staging = Staging::new(out, "test").unwrap();
        staging.folder("errors").unwrap();
        std::fs::write(staging.path("errors/a.png"), "a").unwrap();
        std::fs::write(staging.path("report.json"), "new").unwrap();
        // Not yet: the folder is as it was.
        assert!(!out.join("errors").exists());
        assert_eq!(
            std::fs::read_to_string(out.join("report.json")).unwrap(),
            "old"
        );
        staging.commit(&["report.json"]).unwrap();
        assert_eq!(
            std::fs::read_to_string(out.join("errors/a.png")).unwrap(),
            "a"
        );
        assert_eq!(
            std::fs::read_to_string(out.join("report.json")).unwrap(),
            "new"
        );
        let left: Vec<_> = std::fs::read_dir(out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left.len(), 2, "{left:?}");
    }

    #[test]
    fn dropping_without_a_commit_removes_the_folders_it_made() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("a/b/c");
        drop(Staging::new(&out, "test").unwrap());
        assert!(!tmp.path().join("a").exists());
        // Committed, they stay, even with nothing in them.
        Staging::new(&out, "test").unwrap().commit(&[]).unwrap();
        assert!(out.is_dir());
        let left: Vec<_> = std::fs::read_dir(&out).unwrap().collect();
        assert!(left.is_empty());
    }

    #[test]
    fn dropping_without_a_commit_leaves_the_folder_as_it_was() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path();
        std::fs::write(out.join("keep.exr"), "old").unwrap();
        {
            let staging = Staging::new(out, "test").unwrap();
            staging.folder("errors").unwrap();
            std::fs::write(staging.path("keep.exr"), "new").unwrap();
            std::fs::write(staging.path("errors/b.png"), "b").unwrap();
            let error = IoError::Write {
                path: staging.path("errors/b.png"),
                source: std::io::Error::other("disk full"),
            };
            let IoError::Write { path, .. } = staging.rename_error(error) else {
                unreachable!()
            };
            assert_eq!(path, out.join("errors/b.png"));
        }
        let left: Vec<_> = std::fs::read_dir(out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["keep.exr"]);
        assert_eq!(
            std::fs::read_to_string(out.join("keep.exr")).unwrap(),
            "old"
        );
    }
}
