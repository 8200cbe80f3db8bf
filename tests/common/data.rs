//! Where the tests' files are: the repository's own (`tests/data/`,
//! `samples/`), `../shared/data` beside the checkout when there is one,
//! and scratch folders.

use lightprobe::envmap::EnvMap;
use lightprobe::io::{read_map, ReadOptions};
use std::path::{Path, PathBuf};

/// A file or folder of the repository, by its path from the repository's
/// root (`tests/data/sunset.exr`, `samples/venice_sunset_1k.hdr`).
pub fn in_repo(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// `../shared/data/<relative>` (the large data set beside the checkout),
/// or `None` when this checkout has none, with one line on stderr naming
/// `test` and saying so: a test that needs it then passes without having
/// run, so every feature it covers also has a test on `tests/data/` or
/// the bundled probe. `relative` may be empty (the folder itself).
pub fn shared_data(test: &str, relative: &str) -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(relative);
    if path.exists() {
        Some(path)
    } else {
        eprintln!("{test}: skipped: ../shared/data/{relative} absent");
        None
    }
}

/// A fresh scratch folder, removed when dropped.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("a temporary folder")
}

/// The map at `relative` in the repository (a bundled probe), read.
pub fn read_probe(relative: &str) -> EnvMap {
    read_map(&in_repo(relative), &ReadOptions::default()).expect("bundled probe reads")
}

/// The names in `dir`, sorted; none when `dir` is absent.
pub fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}
