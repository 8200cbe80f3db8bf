//! The outputs of one run, each staged in its own folder and committed
//! together (the module rules of [`super`]).

use super::*;

/// The outputs of one run, each staged in a [`Staging`] of its own folder
/// (module rules).
pub(super) struct StagedOutputs {
    /// (folder as given, its staging).
    folders: Vec<(PathBuf, Staging)>,
}

/// The folder of an output path (`.` for a bare name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

impl StagedOutputs {
    /// Stages for every target's folder (which must exist).
    pub(super) fn new(targets: &[&Path], tool: &str) -> Result<StagedOutputs, IoError> {
        let mut folders: Vec<(PathBuf, Staging)> = Vec::new();
        for target in targets {
            let folder = folder_of(target);
            if folders.iter().any(|(f, _)| *f == folder) {
                continue;
            }
            let staging = Staging::new(&folder, tool).map_err(|source| IoError::Write {
                path: target.to_path_buf(),
                source,
            })?;
            folders.push((folder, staging));
        }
        Ok(StagedOutputs { folders })
    }

    fn staging(&self, target: &Path) -> &Staging {
        let folder = folder_of(target);
        &self
            .folders
            .iter()
            .find(|(f, _)| *f == folder)
            .expect("every target's folder is staged")
            .1
    }

    /// Where `target` is written until the commit.
    pub(super) fn path(&self, target: &Path) -> PathBuf {
        self.staging(target)
            .path(target.file_name().unwrap_or(target.as_os_str()))
    }

    /// A write error about the staged `target`, naming the target.
    pub(super) fn rename_error(&self, target: &Path, e: IoError) -> IoError {
        self.staging(target).rename_error(e)
    }

    /// Refuses targets that are folders, then commits each folder, the
    /// files named in `last` after the others in theirs.
    pub(super) fn commit(self, targets: &[&Path], last: &[&str]) -> Result<(), IoError> {
        for target in targets {
            if std::fs::symlink_metadata(target).is_ok_and(|m| m.file_type().is_dir()) {
                return Err(IoError::Write {
                    path: target.to_path_buf(),
                    source: std::io::Error::other("a folder of that name is in the way"),
                });
            }
        }
        for (_, staging) in self.folders {
            staging.commit(last)?;
        }
        Ok(())
    }
}
