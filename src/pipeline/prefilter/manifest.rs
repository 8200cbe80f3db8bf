//! The run's `manifest.json` (CONVENTIONS.md section 5).

use super::{ChainLadder, LobeKind, PrefilterJob, Reflections, Typed};
use crate::envmap::EnvMap;
use crate::io::{self, Manifest, ManifestOutput};
use crate::prefilter::{Bounds, Lobe};

/// The manifest of `job` run on `input`, listing `outputs`.
pub(super) fn manifest(
    job: &PrefilterJob,
    input: &EnvMap,
    outputs: Vec<ManifestOutput>,
) -> Manifest {
    use serde_json::{json, Value};
    let mut params = serde_json::Map::new();
    // A chain's levels are listed under "mip_chain", not here.
    let (shininess, roughness): (&[Typed], &[Typed]) = match &job.reflections {
        Reflections::Phong(list) => (list, &[]),
        Reflections::Ggx(list) => (&[], list),
        Reflections::Chain(_) => (&[], &[]),
    };
    let shininess: Vec<Value> = shininess
        .iter()
        .map(|s| match s.value {
            v if v.fract() == 0.0 && v.abs() < 9.0e15 => json!(v as i64),
            v => json!(v),
        })
        .collect();
    params.insert("irradiance".into(), json!(job.irradiance));
    params.insert("shininess".into(), Value::Array(shininess));
    let lobe = job.reflections.kind();
    params.insert("lobe".into(), json!(lobe.name()));
    if lobe == LobeKind::Ggx {
        let values: Vec<f64> = roughness.iter().map(|r| r.value).collect();
        params.insert("roughness".into(), json!(values));
    }
    if let Some(chain) = job.reflections.chain() {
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
        let mut described = json!({"size": chain.size, "levels": lobes.len(),
                   "shininess": values(false), "exclude_base": chain.exclude_base});
        let ladder = match chain.ladder {
            ChainLadder::Roughness { ladder, .. } => Some(ladder.describe()),
            // The manifest's words since the first GGX chain.
            ChainLadder::TypedRoughness(_) => Some("typed: --roughness"),
            ChainLadder::Gloss { .. } | ChainLadder::Shininess(_) => None,
        };
        if let Some(ladder) = ladder {
            described["roughness"] = json!(values(true));
            described["roughness_ladder"] = json!(ladder);
        }
        params.insert("mip_chain".into(), described);
    }
    if let Some(lut) = &job.brdf_lut {
        params.insert(
            "brdf_lut".into(),
            json!({"path": lut.path.display().to_string(), "size": lut.size,
                   "channels": "R scale of F0, G bias, B 0, A 1 (GGX, height-correlated Smith)",
                   "texels": "column i at n.v = (i + 0.5) / W, row j (top first) at roughness (j + 0.5) / H"}),
        );
    }
    params.insert("size".into(), json!(job.size));
    params.insert("layout".into(), json!(job.layout.name()));
    params.insert("format".into(), json!(job.format.extension()));
    params.insert("half".into(), json!(job.half()));
    params.insert("rgb9e5".into(), json!(job.rgb9e5()));
    params.insert(
        "bounds_tolerance".into(),
        match job.options.bounds {
            Bounds::Tolerance(eps) => json!(eps),
            Bounds::Off => Value::Null,
        },
    );
    params.insert("sanitize".into(), json!(job.sanitize));
    params.insert("preview".into(), json!(job.preview));
    params.insert("threads".into(), json!(job.threads));
    params.insert("sh".into(), job.options.sh.describe());
    params.insert("max_error".into(), json!(job.options.max_error));
    Manifest {
        tool: "prefilter".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        input: job.input.display().to_string(),
        method: job.options.method.name().into(),
        params: params.into(),
        cube_rule: Some(io::CUBE_RULE.into()),
        sh_export: job.sh_three.then(|| super::SH_THREE_FILE.to_string()),
        input_grid: Some(input.grid().into()),
        outputs,
    }
}
