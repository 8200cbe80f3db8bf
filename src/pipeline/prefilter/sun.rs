//! `--sun auto` in a prefilter run (issue 25; docs/sun.md): the sun found
//! in the input and taken out ([`crate::sun`]), the maps filtered from
//! the residual, and the light's files staged with the maps.
//!
//! Rules:
//! - No sun found: one line saying why, and the run goes on as with
//!   `--sun off` (the same maps, no sun files, no `sun` in the manifest).
//! - With one: `sun.json`, `sun_gltf.json`, `sun_three.json` and
//!   `residual.exr` (the input with the sun filled, texel for texel: in
//!   the input's own layout for equirect, cross and strip inputs, as six
//!   faces for a faces input, as a horizontal cross for a KTX2 or DDS
//!   input; at the input's precision, halves when the fill could keep
//!   every value a half ([`crate::sun::fill`]), else float32; each with
//!   the cheapest lossless coder that compresses it, RLE for halves and
//!   PIZ for float32, as the file only adds to the job's time), listed
//!   in the manifest (`sun` with its files, `maps_exclude_sun: true`,
//!   and the residual as an output of kind `residual`, method `none`).

use super::{JobError, PrefilterJob};
use crate::envmap::EnvMap;
use crate::io::{
    self, ExrCompression, Layout, ManifestOutput, ManifestSun, OutputMethod, WriteOptions,
};
use crate::pipeline::staging::Staging;
use crate::pipeline::JobReport;
use crate::sun::{export, fill, find, Sun, SUN_FILE};
use std::time::Instant;

/// The residual map's file.
pub const RESIDUAL_FILE: &str = "residual.exr";
/// The light's files.
pub const SUN_FILES: [&str; 3] = [SUN_FILE, export::GLTF_FILE, export::THREE_FILE];

/// The sun taken out of the input.
pub(super) struct Taken {
    /// The light.
    pub sun: Sun,
    /// The layout `residual.exr` is written in (module rules).
    pub residual_layout: Layout,
    /// Every residual value is a half: `residual.exr` is written as halves.
    pub half: bool,
    /// Seconds spent finding and removing it.
    pub seconds: f64,
}

/// Finds and removes the sun at threshold `tau` (module rules): the map
/// to filter (the residual, filled in place; the input itself when there
/// is no sun) and the sun taken, `None` with the reason reported when
/// there is none.
pub(super) fn take_sun(
    input: EnvMap,
    input_layout: Layout,
    tau: f64,
    job: &PrefilterJob,
    report: &dyn JobReport,
) -> (EnvMap, Option<Taken>) {
    let start = Instant::now();
    match find::find(&input, tau) {
        Ok(region) => {
            let removed = fill::remove(input, &region);
            let taken = Taken {
                sun: removed.sun,
                half: removed.half,
                residual_layout: match input_layout {
                    Layout::Cube => Layout::Cross,
                    other => other,
                },
                seconds: start.elapsed().as_secs_f64(),
            };
            (removed.residual, Some(taken))
        }
        Err(none) => {
            report.warn(&format!(
                "{}: {}; the maps are filtered as with --sun off",
                job.input.display(),
                none.describe()
            ));
            (input, None)
        }
    }
}

/// Stages the light's files and the residual map; returns the manifest's
/// sun and the residual's entry.
pub(super) fn write_sun(
    job: &PrefilterJob,
    taken: &Taken,
    residual: &EnvMap,
    staging: &Staging,
) -> Result<(ManifestSun, ManifestOutput), JobError> {
    let text = |v: &serde_json::Value| serde_json::to_string_pretty(v).expect("JSON") + "\n";
    let files = [
        (SUN_FILE, taken.sun.to_json()),
        (export::GLTF_FILE, text(&export::gltf_json(&taken.sun))),
        (export::THREE_FILE, text(&export::three_json(&taken.sun))),
    ];
    for (name, body) in &files {
        super::run::write_text(&staging.path(name), &job.out_dir.join(name), body)?;
    }
    let layout = taken.residual_layout;
    let write = WriteOptions {
        layout,
        half: taken.half,
        // The cheapest coder that compresses what is written.
        exr_compression: if taken.half {
            ExrCompression::Rle
        } else {
            ExrCompression::Piz
        },
        ..WriteOptions::default()
    };
    let written = io::write_map(residual, &staging.path(RESIDUAL_FILE), &write)
        .map_err(|e| staging.rename_error(e))?;
    let names = super::outputs::file_names(&written);
    let (width, height) = layout.image_size(residual.grid().side());
    let output = ManifestOutput {
        kind: "residual".into(),
        shininess: None,
        roughness: None,
        path: names[0].clone(),
        faces: (layout == Layout::Faces).then(|| names.clone()),
        method: OutputMethod::Unfiltered,
        layout: layout.into(),
        width,
        height,
        seconds: taken.seconds,
        bounds_tolerance: None,
        evaluations: 0,
        in_cone: 0,
        why: Some("the input with the sun taken out (sun.json), texel for texel".into()),
        sh: None,
        reduced: None,
        preview: None,
        preview_faces: None,
        levels: None,
    };
    let sun = ManifestSun {
        light: taken.sun,
        files: SUN_FILES.iter().map(|f| f.to_string()).collect(),
    };
    Ok((sun, output))
}
