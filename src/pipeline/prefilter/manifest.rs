//! The run's `manifest.json` (CONVENTIONS.md section 5), built from the
//! job as the manifest's typed values ([`PrefilterParams`]): the field
//! order and the number forms are theirs, so a manifest written now has
//! the bytes one written before the types had.

use super::{ChainLadder, LobeKind, MipChain, PrefilterJob, Reflections, Typed};
use crate::envmap::EnvMap;
use crate::io::{
    self, BrdfLutParams, ChainParams, LobeName, Manifest, ManifestOutput, Params, PrefilterParams,
};
use crate::prefilter::{Bounds, Lobe};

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
        bounds_tolerance: match job.options.bounds {
            Bounds::Tolerance(eps) => Some(eps),
            Bounds::Off => None,
        },
        brdf_lut: job
            .brdf_lut
            .as_ref()
            .map(|lut| BrdfLutParams::new(lut.path.display().to_string(), lut.size)),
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
        sh: job.options.sh.describe(),
        shininess: shininess.iter().map(|s| s.value).collect(),
        size: job.size,
        threads: job.threads,
    };
    Manifest {
        tool: "prefilter".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        input: job.input.display().to_string(),
        method: job.options.method.name().into(),
        params: Params::Prefilter(Box::new(params)),
        cube_rule: Some(io::CUBE_RULE.into()),
        simd: Some(crate::simd::level().name().into()),
        sh_export: job.sh_three.then(|| super::SH_THREE_FILE.to_string()),
        input_grid: Some(input.grid().into()),
        outputs,
    }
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
        ChainLadder::Roughness { ladder, .. } => Some(ladder.describe()),
        // The manifest's words since the first GGX chain.
        ChainLadder::TypedRoughness(_) => Some("typed: --roughness"),
        ChainLadder::Gloss { .. } | ChainLadder::Shininess(_) => None,
    };
    ChainParams {
        exclude_base: chain.exclude_base,
        levels: lobes.len(),
        roughness: ladder.map(|_| values(true)),
        roughness_ladder: ladder.map(str::to_string),
        shininess: values(false),
        size: chain.size,
    }
}
