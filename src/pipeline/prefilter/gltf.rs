//! `--gltf-ibl NAME.gltf`: the chain as a glTF `EXT_lights_image_based`
//! light ([`crate::io::gltf_ibl`]), staged with the other outputs.
//!
//! Rules:
//! - The levels are the chain's, on Babylon's glTF rule (the job's
//!   [`super::ChainLadder::BabylonLod`]), each face an RGBD PNG named by
//!   [`io::gltf_ibl::face_image_names`]; values RGBD cannot hold (above
//!   255, negative) are clamped or stored as 0 with one warning each.
//! - `irradianceCoefficients` are Babylon's harmonics of the input (the
//!   residual with `--sun auto`) times pi
//!   ([`crate::prefilter::babylon_harmonics`]): Babylon's loader scales
//!   them by `intensity` (1) and `1 / pi`
//!   (`convertIrradianceToLambertianRadiance`) before its polynomial, so
//!   that its shading returns `I(n)`, as the `.env` file's does.

use super::PrefilterJob;
use crate::envmap::EnvMap;
use crate::io::gltf_ibl::{face_image_names, gltf_ibl_document, rgbd_faces, GltfIbl};
use crate::io::{self, rgbd::RgbdLoss, IoError};
use crate::pipeline::staging::Staging;
use crate::pipeline::JobReport;
use std::io::Write;
use std::path::Path;

/// Writes the document `name` and its faces of `levels` into `staging`;
/// `input` is the map the chain was filtered from.
pub(super) fn write_gltf_ibl(
    job: &PrefilterJob,
    name: &str,
    levels: &[EnvMap],
    input: &EnvMap,
    staging: &Staging,
    report: &dyn JobReport,
) -> Result<(), IoError> {
    let document = job.out_dir.join(name);
    let failed = |e: io::gltf_ibl::GltfIblError| IoError::Write {
        path: document.clone(),
        source: std::io::Error::other(e.to_string()),
    };
    let names = face_image_names(name, levels.len());
    let mut loss = RgbdLoss::default();
    for (level, files) in levels.iter().zip(&names) {
        let (faces, lost) = rgbd_faces(level).map_err(failed)?;
        loss = loss.combined(lost);
        for (file, png) in files.iter().zip(&faces) {
            let at = staging.path(file);
            io::write_atomic(&at, |w| {
                w.write_all(png).map_err(|e| IoError::write(&at, e))
            })
            .map_err(|e| staging.rename_error(e))?;
        }
    }
    let sh = crate::prefilter::sh_project(input, 3);
    let harmonics = crate::prefilter::babylon_harmonics(&sh);
    let ibl = GltfIbl {
        name: Path::new(name)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        generator: format!("lightprobe {}", env!("CARGO_PKG_VERSION")),
        irradiance_coefficients: harmonics.map(|rgb| rgb.map(|c| c * std::f64::consts::PI)),
        intensity: 1.0,
        specular_image_size: levels.first().map_or(0, |l| l.grid().side()),
        levels: names,
    };
    let text = gltf_ibl_document(&ibl).map_err(failed)?;
    super::run::write_text(&staging.path(name), &document, &text)?;
    super::outputs::warn_rgbd_lost(loss, &document, report);
    Ok(())
}
