//! The files a run reads and writes: the checks made before any work
//! (no output may replace the input or another output, the side files'
//! folders exist), and the previous run's outputs removed once the new
//! ones are in place.

use super::{JobError, PrefilterJob};
use crate::io::{self, IoError, Layout, Manifest};
use crate::pipeline::staging::{same_file, Staging};
use crate::pipeline::JobReport;
use std::path::PathBuf;

/// The checks made before any work: no output may replace the input, and
/// `--sh-coefficients` must have a folder and not replace an output.
/// Returns where the coefficients are staged when they go into the output
/// folder (with the maps, all or nothing), `None` when they are written
/// elsewhere once the maps are in place.
pub(super) fn check_targets(
    job: &PrefilterJob,
    staging: &Staging,
) -> Result<Option<PathBuf>, JobError> {
    let planned = planned_files(job);
    let Some(path) = &job.sh_coefficients else {
        return Ok(None);
    };
    let refuse = |why: &str| {
        Err(JobError::Io(IoError::Write {
            path: path.clone(),
            source: std::io::Error::other(why.to_string()),
        }))
    };
    let folder = path.parent().filter(|p| !p.as_os_str().is_empty());
    let folder = folder.unwrap_or(std::path::Path::new("."));
    if !folder.is_dir() {
        return refuse("its folder does not exist");
    }
    if folder.canonicalize().ok() != job.out_dir.canonicalize().ok() {
        return Ok(None);
    }
    let name = path.file_name().unwrap_or_default();
    if name == "manifest.json" || planned.iter().any(|f| f.file_name() == Some(name)) {
        return refuse("it would replace one of the outputs");
    }
    Ok(Some(staging.path(name)))
}

/// Where the `--brdf-lut` table is staged when it goes into the output
/// folder, `None` when it is written elsewhere (or not at all). Refused
/// before any work: a folder that does not exist, or a name that would
/// replace the input, the manifest, the coefficients or another output.
pub(super) fn check_lut_target(
    job: &PrefilterJob,
    staging: &Staging,
) -> Result<Option<PathBuf>, JobError> {
    let Some(lut) = &job.brdf_lut else {
        return Ok(None);
    };
    let path = &lut.path;
    let refuse = |why: &str| {
        Err(JobError::Io(IoError::Write {
            path: path.clone(),
            source: std::io::Error::other(why.to_string()),
        }))
    };
    let folder_of = |p: &std::path::Path| {
        let folder = p.parent().filter(|f| !f.as_os_str().is_empty());
        folder.unwrap_or(std::path::Path::new(".")).to_path_buf()
    };
    let folder = folder_of(path);
    if !folder.is_dir() {
        return refuse("its folder does not exist");
    }
    if path.is_dir() {
        return refuse("it is a folder");
    }
    let same_target = |other: &PathBuf| {
        other.file_name() == path.file_name()
            && folder_of(other).canonicalize().ok() == folder.canonicalize().ok()
    };
    if job.sh_coefficients.as_ref().is_some_and(same_target) {
        return refuse("it would replace the SH coefficients");
    }
    if folder.canonicalize().ok() != job.out_dir.canonicalize().ok() {
        return Ok(None);
    }
    let name = path.file_name().unwrap_or_default();
    let planned = planned_files(job);
    if name == "manifest.json"
        || job.sh_exports.iter().any(|e| name == e.file_name())
        || planned.iter().any(|f| f.file_name() == Some(name))
    {
        return refuse("it would replace one of the outputs");
    }
    Ok(Some(staging.path(name)))
}

/// The previous run's outputs that this one does not write again: a
/// script that globs the folder should not find them beside the new ones.
/// Only files the old manifest lists, by plain name, are candidates.
pub(super) fn stale_outputs(
    job: &PrefilterJob,
    manifest: &Manifest,
    report: &dyn JobReport,
) -> Vec<PathBuf> {
    let old_manifest = job.out_dir.join("manifest.json");
    match Manifest::read(&old_manifest) {
        Ok(old) if old.tool == "prefilter" => {
            let new: Vec<&str> = manifest
                .outputs
                .iter()
                .flat_map(|o| o.files())
                .chain(manifest.side_files())
                .collect();
            old.outputs
                .iter()
                .flat_map(|o| o.files())
                .chain(old.side_files())
                .filter(|f| !new.contains(f) && is_plain_name(f))
                .map(|f| job.out_dir.join(f))
                .collect()
        }
        Err(e) if old_manifest.exists() => {
            report.warn(&format!(
                "{e}; the previous run's outputs in {} are left as they are",
                job.out_dir.display()
            ));
            Vec::new()
        }
        _ => Vec::new(),
    }
}

/// Removes the `stale` outputs once the new ones are in place; never the
/// input, nor a file this run just wrote (the manifest, the coefficients,
/// a map under another spelling of its name on a case-insensitive disk),
/// whatever an edited old manifest lists.
pub(super) fn remove_stale(
    job: &PrefilterJob,
    manifest: &Manifest,
    stale: Vec<PathBuf>,
    report: &dyn JobReport,
) {
    let keep: Vec<PathBuf> = input_files(job)
        .into_iter()
        .chain(
            manifest
                .outputs
                .iter()
                .flat_map(|o| o.files())
                .chain(manifest.side_files())
                .chain(["manifest.json"])
                .map(|f| job.out_dir.join(f)),
        )
        .chain(job.sh_coefficients.clone())
        .chain(job.brdf_lut.as_ref().map(|l| l.path.clone()))
        .collect();
    for path in stale {
        if keep.iter().any(|k| same_file(k, &path)) {
            continue;
        }
        if let Err(e) = std::fs::remove_file(&path) {
            if e.kind() != std::io::ErrorKind::NotFound {
                report.warn(&format!(
                    "{}: left from the previous run, could not be removed: {e}",
                    path.display()
                ));
            }
        }
    }
}

/// Every file the run will write in the output folder: each output's
/// map (or six faces) and preview, by the names `filter_one` gives them.
pub(super) fn planned_files(job: &PrefilterJob) -> Vec<PathBuf> {
    let reflections: Vec<String> = match job.reflections.chain() {
        Some(_) => vec!["reflection_chain".to_string()],
        None => job
            .reflections
            .maps()
            .into_iter()
            .map(|(_, name)| name)
            .collect(),
    };
    let names = job
        .irradiance
        .then(|| "irradiance".to_string())
        .into_iter()
        .chain(reflections);
    let mut files = Vec::new();
    if let Some(name) = &job.gltf_ibl {
        files.push(job.out_dir.join(name));
        files.extend(
            super::manifest::gltf_images(job, name)
                .into_iter()
                .map(|f| job.out_dir.join(f)),
        );
    }
    if job.sun.is_some() {
        let residual = job.out_dir.join(super::sun::RESIDUAL_FILE);
        files.extend(io::face_paths(&residual));
        files.push(residual);
    }
    for name in names {
        let map = job
            .out_dir
            .join(format!("{name}.{}", job.format.extension()));
        let preview = job.out_dir.join(format!("{name}.png"));
        for file in std::iter::once(map).chain(job.preview.then_some(preview)) {
            match job.layout {
                Layout::Faces => files.extend(io::face_paths(&file)),
                _ => files.push(file),
            }
        }
    }
    files
}

/// Every file the job may write: the maps and previews, the manifest, the
/// coefficients, the engines' SH exports and the BRDF table.
pub(super) fn written_files(job: &PrefilterJob) -> Vec<PathBuf> {
    let mut files = planned_files(job);
    files.push(job.out_dir.join("manifest.json"));
    for engine in &job.sh_exports {
        files.push(job.out_dir.join(engine.file_name()));
    }
    files.extend(job.sh_coefficients.iter().cloned());
    files.extend(job.brdf_lut.iter().map(|l| l.path.clone()));
    if job.sun.is_some() {
        files.extend(super::sun::SUN_FILES.iter().map(|f| job.out_dir.join(f)));
    }
    files
}

/// The files the input was read from: the file named, and the six faces
/// its name may stand for.
pub(super) fn input_files(job: &PrefilterJob) -> Vec<PathBuf> {
    let base = io::faces_base(&job.input);
    std::iter::once(job.input.clone())
        .chain(io::face_paths(&base))
        .collect()
}

/// A file name without folders (nothing like `../x` or `/x`).
fn is_plain_name(name: &str) -> bool {
    let mut parts = std::path::Path::new(name).components();
    matches!(
        (parts.next(), parts.next()),
        (Some(std::path::Component::Normal(_)), None)
    )
}
