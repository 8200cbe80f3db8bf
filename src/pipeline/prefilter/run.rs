//! `prefilter`: read a probe, check it, filter every requested output and
//! write them with their manifest, all or nothing.
//!
//! Outputs are staged in a hidden folder inside the output folder and only
//! renamed into place once every map and the manifest are written, so a bad
//! input or a full disk leaves the folder as it was.

use super::files::{
    check_lut_target, check_targets, input_files, remove_stale, stale_outputs, written_files,
};
use super::manifest::manifest;
use super::outputs::{brdf_table, filter_chain, filter_one, planned_outputs};
use super::sun::{take_sun, write_sun};
use super::PrefilterJob;
use crate::envmap::{check_radiance, describe_texel, sanitize, EnvMap};
use crate::io::{self, IoError, Layout, Manifest, ReadOptions};
use crate::pipeline::staging::{refuse_overwrite, Overwrite, Staging};
use crate::pipeline::JobReport;
use crate::prefilter::{Lobe, Method, Prepared};
use std::path::{Path, PathBuf};

/// Why a job failed. Every message is one line naming the file.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// Reading or writing a file.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The input has NaN or infinite values.
    #[error(
        "{}: {} NaN or infinite (the first at {first}); --sanitize replaces them by 0",
        path.display(),
        crate::pipeline::texels(*count, ["is", "are"])
    )]
    NonFinite {
        /// The input.
        path: PathBuf,
        /// Texels affected.
        count: usize,
        /// Where the first one is.
        first: String,
    },
    /// An output would replace the input (a usage error).
    #[error(transparent)]
    Overwrite(#[from] Overwrite),
    /// The output folder cannot be made or used.
    #[error("{}: cannot create or write in the output folder: {source}", path.display())]
    OutDir {
        /// The folder.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
}

/// Runs the job; returns the manifest it wrote.
pub fn run_prefilter(job: &PrefilterJob, report: &dyn JobReport) -> Result<Manifest, JobError> {
    refuse_overwrite(
        written_files(job).iter().map(PathBuf::as_path),
        &input_files(job),
    )?;
    let (read, layout) = read_clean_input(job, report)?;
    // With a sun, every map is filtered from the residual.
    let (input, taken) = match job.sun {
        Some(tau) => take_sun(read, layout, tau, job, report),
        None => (read, None),
    };
    let input = &input;
    let staging = Staging::new(&job.out_dir, "prefilter").map_err(|source| JobError::OutDir {
        path: job.out_dir.clone(),
        source,
    })?;
    let staged_coefficients = check_targets(job, &staging)?;
    let staged_lut = check_lut_target(job, &staging)?;
    let mut outputs = Vec::new();
    let lobes = job
        .irradiance
        .then_some((Lobe::Irradiance, "irradiance".to_string()))
        .into_iter()
        .chain(job.reflections.maps());
    // One pyramid, projection or set of texel arrays for all outputs.
    let prepared = Prepared::new(input, &job.options);
    let lobes: Vec<(Lobe, String)> = lobes.collect();
    if job.options.method == Method::Auto {
        if job.sh_coefficients.is_some() {
            // Made anyway for the coefficients file: auto's SH is then free
            // of its projection.
            prepared.sh_projection();
        }
        prepared.plan(&planned_outputs(job, &lobes, input.grid()));
    }
    match job.reflections.chain() {
        None => {
            for (lobe, name) in lobes {
                outputs.push(filter_one(job, &prepared, lobe, &name, &staging, report)?);
            }
        }
        Some(chain) => {
            if job.irradiance {
                let name = "irradiance";
                outputs.push(filter_one(
                    job,
                    &prepared,
                    Lobe::Irradiance,
                    name,
                    &staging,
                    report,
                )?);
            }
            outputs.push(filter_chain(job, chain, &prepared, &staging, report)?);
        }
    }
    let coefficients = job.sh_coefficients.as_ref().map(|path| {
        let mut json = prepared.sh_projection().to_json();
        mark_sun_excluded(&mut json, taken.is_some());
        (
            path,
            serde_json::to_string_pretty(&json).expect("JSON") + "\n",
        )
    });
    if let (Some((path, text)), Some(at)) = (&coefficients, &staged_coefficients) {
        write_text(at, path, text)?;
    }
    if !job.sh_exports.is_empty() {
        // One projection for every engine's file.
        let sh = crate::prefilter::sh_project(input, 3);
        for engine in &job.sh_exports {
            let mut json = engine.json(&sh);
            mark_sun_excluded(&mut json, taken.is_some());
            let text = serde_json::to_string_pretty(&json).expect("JSON") + "\n";
            let name = engine.file_name();
            write_text(&staging.path(name), &job.out_dir.join(name), &text)?;
        }
    }
    let lut = match &job.brdf_lut {
        Some(lut) => {
            let (output, texels) = brdf_table(lut, staged_lut.is_some(), report);
            if let Some(at) = &staged_lut {
                io::write_table(at, lut.size, lut.size, &texels)
                    .map_err(|e| staging.rename_error(e))?;
            }
            outputs.push(output);
            Some(texels)
        }
        None => None,
    };
    let mut sun = None;
    if let Some(t) = &taken {
        let (entry, residual) = write_sun(job, t, input, &staging)?;
        outputs.push(residual);
        sun = Some(entry);
    }
    let mut manifest = manifest(job, input, outputs);
    manifest.maps_exclude_sun = sun.is_some().then_some(true);
    manifest.sun = sun;
    let manifest_path = staging.path("manifest.json");
    write_text(
        &manifest_path,
        &job.out_dir.join("manifest.json"),
        &manifest.to_json(),
    )?;
    let stale = stale_outputs(job, &manifest, report);
    staging.commit(&["manifest.json"])?;
    if let (Some((path, text)), None) = (&coefficients, &staged_coefficients) {
        write_text(path, path, text)?;
    }
    if let (Some(lut), Some(texels), None) = (&job.brdf_lut, &lut, &staged_lut) {
        io::write_table(&lut.path, lut.size, lut.size, texels)?;
    }
    remove_stale(job, &manifest, stale, report);
    Ok(manifest)
}

/// Writes `text` atomically at `at` (a staged path, or the target
/// itself), an error naming `target`.
pub(super) fn write_text(at: &Path, target: &Path, text: &str) -> Result<(), IoError> {
    io::write_atomic(at, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())
            .map_err(|source| IoError::Write {
                path: target.to_path_buf(),
                source,
            })
    })
}

/// Says in an SH file that it is of the map with the sun taken out.
fn mark_sun_excluded(json: &mut serde_json::Value, excluded: bool) {
    if let (true, Some(o)) = (excluded, json.as_object_mut()) {
        o.insert("maps_exclude_sun".into(), serde_json::Value::Bool(true));
    }
}

/// The input, checked (and sanitised when asked), with the layout it was
/// read in.
fn read_clean_input(
    job: &PrefilterJob,
    report: &dyn JobReport,
) -> Result<(EnvMap, Layout), JobError> {
    let options = ReadOptions {
        layout: job.input_layout,
        ..ReadOptions::default()
    };
    let (mut input, layout) = io::read_map_and_layout(&job.input, &options)?;
    let found = check_radiance(&input);
    let path = job.input.display();
    if job.sanitize {
        let changed = sanitize(&mut input);
        if changed > 0 {
            report.warn(&format!(
                "{path}: --sanitize set {} with NaN, infinite or negative values to 0",
                crate::pipeline::texels(changed, ["", ""])
            ));
        }
    } else if let Some((count, first)) = crate::pipeline::non_finite(&input) {
        return Err(JobError::NonFinite {
            path: job.input.clone(),
            count,
            first,
        });
    } else if let Some(first) = found.first_negative {
        report.warn(&format!(
            "{path}: {} negative values (the first at {}); they are used as they are, --sanitize sets them to 0",
            crate::pipeline::texels(found.negative, ["has", "have"]),
            describe_texel(input.grid(), first)
        ));
    }
    Ok((input, layout))
}
