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

/// Attempts at a staging folder name not taken (a crashed run of the same
/// process id may have left one behind).
const MAX_NAME_ATTEMPTS: usize = 1000;

/// Where [`Staging::commit`] keeps the files it replaces until it is done,
/// inside the staging folder.
const REPLACED: &str = ".replaced";

impl Staging {
    /// Stages for `out_dir` (made if missing) in a new folder
    /// `.{tool}-{pid}-{n}.tmp` inside it, never one an earlier run left
    /// behind, on the same file system, so that moving is renaming.
    pub(crate) fn new(out_dir: &Path, tool: &str) -> std::io::Result<Staging> {
        let made: Vec<PathBuf> = out_dir
            .ancestors()
            .take_while(|p| !p.as_os_str().is_empty() && !p.exists())
            .map(Path::to_path_buf)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        let mut staging = Staging {
            out_dir: out_dir.to_path_buf(),
            dir: PathBuf::new(),
            made,
            committed: false,
        };
        // From here on a failure drops `staging`, which removes what it made.
        std::fs::create_dir_all(out_dir)?;
        remove_abandoned(out_dir, tool);
        let pid = std::process::id();
        for n in 0..MAX_NAME_ATTEMPTS {
            let dir = out_dir.join(format!(".{tool}-{pid}-{n}.tmp"));
            match std::fs::create_dir(&dir) {
                Ok(()) => {
                    staging.dir = dir;
                    return Ok(staging);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(e),
            }
        }
        Err(std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            "no free name for a staging folder",
        ))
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
    ///
    /// All or nothing here too: a target that is a folder is refused before
    /// anything moves, each file replaced is kept aside first, and if a
    /// move fails the files already moved are taken back and the replaced
    /// ones restored.
    pub(crate) fn commit(mut self, last: &[&str]) -> Result<(), IoError> {
        let mut staged = Vec::new();
        self.list(&self.dir, &mut staged)?;
        staged.sort_by_key(|p| {
            p.file_name()
                .is_some_and(|n| last.iter().any(|l| n == std::ffi::OsStr::new(l)))
        });
        let is_folder =
            |target: &Path| std::fs::symlink_metadata(target).is_ok_and(|m| m.file_type().is_dir());
        if let Some(path) = staged.iter().find(|p| is_folder(&self.final_path(p))) {
            return Err(IoError::Write {
                path: self.final_path(path),
                source: std::io::Error::other("a folder of that name is in the way"),
            });
        }
        let replaced = self.dir.join(REPLACED);
        // (target, where it was staged, where the file it replaced waits)
        let mut moved: Vec<(PathBuf, PathBuf, Option<PathBuf>)> = Vec::new();
        for path in staged {
            let target = self.final_path(&path);
            match self.place(&path, &target, &replaced) {
                Ok(aside) => moved.push((target, path, aside)),
                Err(source) => {
                    for (target, path, aside) in moved.iter().rev() {
                        match aside {
                            // One rename puts the old file back over the new.
                            Some(aside) => {
                                let _ = std::fs::rename(aside, target);
                            }
                            None => {
                                let _ = std::fs::rename(target, path);
                            }
                        }
                    }
                    return Err(IoError::Write {
                        path: target,
                        source,
                    });
                }
            }
        }
        self.committed = true;
        Ok(())
    }

    /// Moves the staged file `path` to `target`. A file already there is
    /// first kept in `replaced` (returned) as a hard link, or a copy where
    /// the file system has no links, and then replaced by one rename: at no
    /// moment is `target` missing, even if the process is killed.
    fn place(
        &self,
        path: &Path,
        target: &Path,
        replaced: &Path,
    ) -> std::io::Result<Option<PathBuf>> {
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent)?;
        }
        let aside = match std::fs::symlink_metadata(target) {
            Ok(_) => {
                let relative = target.strip_prefix(&self.out_dir).unwrap_or(target);
                let aside = replaced.join(relative);
                if let Some(parent) = aside.parent() {
                    std::fs::create_dir_all(parent)?;
                }
                if std::fs::hard_link(target, &aside).is_err() {
                    std::fs::copy(target, &aside)?;
                }
                Some(aside)
            }
            Err(_) => None,
        };
        std::fs::rename(path, target)?;
        Ok(aside)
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

/// Removes the staging folders of `tool` in `out_dir` whose run is over
/// (killed, or interrupted by a signal): their process no longer exists.
/// Only where the system lists its processes in `/proc`; elsewhere they
/// stay. Safe to remove: a commit never leaves a target missing, so what
/// such a folder holds is unfinished output or spare copies.
fn remove_abandoned(out_dir: &Path, tool: &str) {
    let processes = Path::new("/proc");
    if !processes.join("self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(out_dir) else {
        return;
    };
    let prefix = format!(".{tool}-");
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(&prefix))
            .and_then(|n| n.strip_suffix(".tmp"))
            .and_then(|n| n.split_once('-'))
            .and_then(|(pid, count)| count.parse::<u64>().ok().and(pid.parse::<u32>().ok()))
        else {
            continue;
        };
        if !processes.join(pid.to_string()).exists() && entry.path().is_dir() {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// An output that would replace a file the run reads: a usage error (exit
/// 2), found before anything is written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: is also an input ({}); choose another output", output.display(), input.display())]
pub struct Overwrite {
    /// The output as named.
    pub output: PathBuf,
    /// The input it is, as the run names it.
    pub input: PathBuf,
}

/// No output may replace an input (issue 21), the one rule every tool
/// applies as soon as it knows what it reads and before it writes: each
/// path in `outputs` is compared with each in `inputs` by [`same_file`]
/// (symlinks, `..` and hard links resolve to one file). An output that does
/// not exist yet cannot be an input.
pub(crate) fn refuse_overwrite<'a>(
    outputs: impl IntoIterator<Item = &'a Path>,
    inputs: &[PathBuf],
) -> Result<(), Overwrite> {
    for output in outputs {
        if let Some(input) = inputs.iter().find(|i| same_file(output, i)) {
            return Err(Overwrite {
                output: output.to_path_buf(),
                input: input.clone(),
            });
        }
    }
    Ok(())
}

/// Whether two paths name one existing file (through links, or spellings
/// a case-insensitive disk takes as one).
pub(crate) fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(a), Ok(b)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return a.dev() == b.dev() && a.ino() == b.ino();
        }
        false
    }
    #[cfg(not(unix))]
    {
        matches!(
            (a.canonicalize(), b.canonicalize()),
            (Ok(a), Ok(b)) if a == b
        )
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.dir.as_os_str().is_empty() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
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

    /// The names in `dir`.
    fn entries(dir: &Path) -> Vec<std::ffi::OsString> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect()
    }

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
        let left = entries(out);
        assert_eq!(left.len(), 2, "{left:?}");
    }

    #[test]
    fn a_commit_that_fails_puts_everything_back() {
        // The second file cannot be placed (a folder is in the way): the
        // first must not have replaced its old version either.
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path();
        std::fs::write(out.join("a.exr"), "old a").unwrap();
        std::fs::create_dir(out.join("b.exr")).unwrap();
        let staging = Staging::new(out, "test").unwrap();
        std::fs::write(staging.path("a.exr"), "new a").unwrap();
        std::fs::write(staging.path("b.exr"), "new b").unwrap();
        let e = staging.commit(&[]).unwrap_err();
        assert!(e.to_string().contains("b.exr"), "{e}");
        assert_eq!(std::fs::read_to_string(out.join("a.exr")).unwrap(), "old a");
        assert!(out.join("b.exr").is_dir());
        let left = entries(out);
        assert_eq!(left.len(), 2, "{left:?}");
    }

    #[test]
    fn a_failed_move_takes_back_the_files_already_moved() {
        // A failure in the middle of the moves (the target's folder is a
        // file, found only when moving): the old file is restored.
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path();
        std::fs::write(out.join("a.exr"), "old a").unwrap();
        std::fs::write(out.join("errors"), "a file, not a folder").unwrap();
        let staging = Staging::new(out, "test").unwrap();
        std::fs::write(staging.path("a.exr"), "new a").unwrap();
        staging.folder("errors").unwrap();
        std::fs::write(staging.path("errors/x.png"), "x").unwrap();
        assert!(staging.commit(&[]).is_err());
        assert_eq!(std::fs::read_to_string(out.join("a.exr")).unwrap(), "old a");
        let left = entries(out);
        assert_eq!(left.len(), 2, "{left:?}");
    }

    #[test]
    fn folders_of_runs_that_died_are_removed() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path();
        // No process has id 0 in /proc; this one is alive.
        let dead = out.join(".test-0-0.tmp");
        let alive = out.join(format!(".test-{}-7.tmp", std::process::id()));
        let other = out.join(".other-0-0.tmp");
        for dir in [&dead, &alive, &other] {
            std::fs::create_dir(dir).unwrap();
        }
        let staging = Staging::new(out, "test").unwrap();
        if Path::new("/proc/self").exists() {
            assert!(!dead.exists());
        }
        assert!(alive.exists() && other.exists());
        drop(staging);
    }

    #[test]
    fn a_folder_left_by_an_earlier_run_is_not_reused() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path();
        let stale = out.join(format!(".test-{}-0.tmp", std::process::id()));
        std::fs::create_dir(&stale).unwrap();
        std::fs::write(stale.join("stray.exr"), "crash").unwrap();
        let staging = Staging::new(out, "test").unwrap();
        assert_ne!(staging.path(""), stale.join(""));
        std::fs::write(staging.path("new.exr"), "new").unwrap();
        staging.commit(&[]).unwrap();
        assert!(!out.join("stray.exr").exists());
        assert!(out.join("new.exr").is_file());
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
        let left = entries(&out);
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
        let left = entries(out);
        assert_eq!(left, ["keep.exr"]);
        assert_eq!(
            std::fs::read_to_string(out.join("keep.exr")).unwrap(),
            "old"
        );
    }
}
