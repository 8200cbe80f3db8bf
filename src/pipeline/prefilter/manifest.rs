//! The run's `manifest.json` (CONVENTIONS.md section 5), built from the
//! job as the manifest's typed values ([`PrefilterParams`]): the field
//! order and the number forms are theirs, so a manifest written now has
//! the bytes one written before the types had.

use super::{ChainLadder, LobeKind, MipChain, PrefilterJob, Reflections, Texels, Typed};
use crate::envmap::EnvMap;
use crate::io::{
    self, BrdfLutParams, ChainParams, Format, LobeName, Manifest, ManifestOutput, OutputMethod,
    Params, PrefilterParams, ReducedProvenance, ShProvenance, ShSettings,
};
use crate::prefilter::{
    Bounds, Filtered, Lobe, Method, ReducedLevel, ShOptions, WINDOW_MIN_TRUNCATION,
};

/// The manifest of `job` run on `input`, listing `outputs`.
pub(super) fn manifest(
    job: &PrefilterJob,
    input: &EnvMap,
    outputs: Vec<ManifestOutput>,
) -> Manifest {
    // A chain's levels are listed under "mip_chain", not here.
    let (shininess, roughness): (&[Typed], &[Typed]) = match &job.reflections {
        Reflections::Phong(list) => (list, &[]),
        Reflections::Ggx(list) => (&[], list),
        Reflections::Chain(_) => (&[], &[]),
    };
    let lobe = job.reflections.kind();
    let params = PrefilterParams {
        bc6h_quality: match (job.format.is_container(), job.texels) {
            (true, Texels::Bc6h(quality)) => Some(quality.name().to_string()),
            _ => None,
        },
        bounds_tolerance: match job.options.bounds {
            Bounds::Tolerance(eps) => Some(eps),
            Bounds::Off => None,
        },
        brdf_lut: job
            .brdf_lut
            .as_ref()
            .map(|lut| BrdfLutParams::new(lut.path.display().to_string(), lut.size)),
        encode: matches!(job.format, Format::Ktx2 | Format::Dds)
            .then(|| job.texels.name().to_string()),
        format: job.format,
        half: job.half(),
        irradiance: job.irradiance,
        layout: job.layout,
        lobe: match lobe {
            LobeKind::Phong => LobeName::Phong,
            LobeKind::Ggx => LobeName::Ggx,
        },
        max_error: job.options.max_error,
        mip_chain: job.reflections.chain().map(chain_params),
        preview: job.preview,
        rgb9e5: job.rgb9e5(),
        roughness: (lobe == LobeKind::Ggx).then(|| roughness.iter().map(|r| r.value).collect()),
        sanitize: job.sanitize,
        sh: sh_settings(&job.options.sh),
        shininess: shininess.iter().map(|s| s.value).collect(),
        size: job.size,
        threads: job.threads,
        zstd: job.zstd.map(|level| level.get()),
    };
    Manifest {
        tool: "prefilter".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        input: job.input.display().to_string(),
        method: job.options.method.name().into(),
        params: Params::Prefilter(Box::new(params)),
        cube_rule: Some(io::CUBE_RULE.into()),
        simd: Some(crate::simd::level().name().into()),
        sh_export: io::ShExportFiles::from_names(
            job.sh_exports
                .iter()
                .map(|e| e.file_name().to_string())
                .collect(),
        ),
        gltf_ibl: job.gltf_ibl.as_ref().map(|name| io::ManifestGltfIbl {
            document: name.clone(),
            images: gltf_images(job, name),
        }),
        sun: None,
        maps_exclude_sun: None,
        input_grid: Some(input.grid().into()),
        outputs,
    }
}

/// The face images of the `--gltf-ibl` document `name`, level by level.
pub(super) fn gltf_images(job: &PrefilterJob, name: &str) -> Vec<String> {
    let levels = job
        .reflections
        .chain()
        .map_or(0, |c| c.ladder.lobes().len());
    io::gltf_ibl::face_image_names(name, levels)
        .into_iter()
        .flatten()
        .collect()
}

/// A chain's entry: its levels' lobes and the ladder that chose them.
fn chain_params(chain: &MipChain) -> ChainParams {
    let lobes = chain.ladder.lobes();
    let values = |ggx: bool| -> Vec<f64> {
        lobes
            .iter()
            .filter_map(|&lobe| match lobe {
                Lobe::Phong { shininess } if !ggx => Some(shininess),
                Lobe::Ggx { roughness } if ggx => Some(roughness),
                _ => None,
            })
            .collect()
    };
    let ladder = match chain.ladder {
        ChainLadder::Roughness { ladder, .. } => Some(ladder.describe().to_string()),
        // The manifest's words since the first GGX chain.
        ChainLadder::TypedRoughness(_) => Some("typed: --roughness".to_string()),
        ChainLadder::BabylonLod { lod_scale, .. } => Some(format!(
            "babylon: level m holds alphaG = 2^(m / {lod_scale}) / N, roughness = min(1, sqrt(alphaG)); level 0 roughness 0"
        )),
        ChainLadder::Gloss { .. } | ChainLadder::Shininess(_) => None,
    };
    ChainParams {
        exclude_base: chain.exclude_base,
        levels: lobes.len(),
        roughness: ladder.as_ref().map(|_| values(true)),
        roughness_ladder: ladder,
        shininess: values(false),
        size: chain.size,
    }
}

/// The manifest's name of the method that made an output or a level.
pub(super) fn output_method(method: Method) -> OutputMethod {
    match method {
        Method::Accurate => OutputMethod::Accurate,
        Method::Mipmap => OutputMethod::Mipmap,
        Method::Sh => OutputMethod::Sh,
        Method::Reduced => OutputMethod::Reduced,
        // Auto resolves to one of the above for every output.
        Method::Auto => OutputMethod::Other(method.name().into()),
    }
}

/// The run's SH settings (`params.sh`).
fn sh_settings(sh: &ShOptions) -> ShSettings {
    ShSettings {
        bands: sh.bands,
        window: sh.window.to_string(),
        window_min_truncation: WINDOW_MIN_TRUNCATION,
    }
}

/// How an SH output or level of `lobe` was made; `None` for other methods.
pub(super) fn sh_provenance(filtered: &Filtered, lobe: Lobe) -> Option<ShProvenance> {
    filtered.sh.map(|sh| ShProvenance {
        bands: sh.bands,
        window: sh.window.to_string(),
        window_applied: sh.window_applies(lobe),
        window_min_truncation: WINDOW_MIN_TRUNCATION,
    })
}

/// How a reduced output or level was made.
pub(super) fn reduced_provenance(level: ReducedLevel) -> ReducedProvenance {
    ReducedProvenance {
        check_size: level.check.side(),
        input_side: level.input.side(),
        level: level.level,
        measured_error: level.measured_error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prefilter::ShWindow;

    #[test]
    fn sh_settings_name_the_bands_and_the_window() {
        let twelve = sh_settings(&ShOptions {
            bands: 12,
            window: ShWindow::Lanczos,
        });
        assert_eq!((twelve.bands, twelve.window.as_str()), (12, "lanczos"));
        let default = sh_settings(&ShOptions::default());
        assert_eq!((default.bands, default.window.as_str()), (35, "none"));
        // The manifest's bytes: keys in the order they have always had.
        assert_eq!(
            serde_json::to_string(&twelve).unwrap(),
            r#"{"bands":12,"window":"lanczos","window_min_truncation":0.01}"#
        );
    }
}
