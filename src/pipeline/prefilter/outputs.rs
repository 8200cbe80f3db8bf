//! Filtering the outputs: each single map on its grid, each level of a
//! chain, the BRDF table, and their manifest entries.

use super::{BrdfLut, JobError, MipChain, PrefilterJob, Texels};
use crate::envmap::{EnvMap, Grid};
use crate::io::{self, Layout, ManifestOutput, OutputMethod, WriteOptions};
use crate::pipeline::staging::Staging;
use crate::pipeline::JobReport;
use crate::prefilter::{Bounds, Lobe, Prepared};
use std::path::PathBuf;
use std::time::Instant;

/// The grid of an output: the job's size and layout, or the lobe's
/// default.
fn output_grid(job: &PrefilterJob, lobe: Lobe, input: Grid) -> Grid {
    let cube = job.layout != Layout::Equirect;
    match job.size {
        Some(n) if cube => Grid::Cube { size: n },
        Some(n) => Grid::equirect(n),
        None => lobe.default_grid(cube, input),
    }
}

/// Every `(lobe, grid)` the job filters, in order, for auto's plan: the
/// single maps of `lobes` (or the irradiance map beside a chain) and the
/// chain's filtered levels.
pub(super) fn planned_outputs(
    job: &PrefilterJob,
    lobes: &[(Lobe, String)],
    input: Grid,
) -> Vec<(Lobe, Grid)> {
    match job.reflections.chain() {
        None => lobes
            .iter()
            .map(|&(lobe, _)| (lobe, single_grid(job, lobe, input)))
            .collect(),
        Some(chain) => job
            .irradiance
            .then(|| (Lobe::Irradiance, single_grid(job, Lobe::Irradiance, input)))
            .into_iter()
            .chain(
                chain
                    .ladder
                    .lobes()
                    .into_iter()
                    .enumerate()
                    .filter(|&(m, _)| !(m == 0 && chain.exclude_base))
                    .map(|(m, lobe)| (lobe, level_grid(chain, m))),
            )
            .collect(),
    }
}

/// The grid of a map written on its own: the job's size and layout, or
/// the lobe's default; beside a chain the irradiance map's default cube.
fn single_grid(job: &PrefilterJob, lobe: Lobe, input: Grid) -> Grid {
    match (lobe, job.reflections.chain()) {
        (Lobe::Irradiance, Some(_)) => Grid::Cube {
            size: lobe.default_grid(true, input).side(),
        },
        _ => output_grid(job, lobe, input),
    }
}

/// Level `m` of `chain`: a cube of side `max(1, N >> m)`.
fn level_grid(chain: &MipChain, m: usize) -> Grid {
    Grid::Cube {
        size: io::level_side(chain.size, m),
    }
}

pub(super) fn filter_one(
    job: &PrefilterJob,
    prepared: &Prepared,
    lobe: Lobe,
    name: &str,
    staging: &Staging,
    report: &dyn JobReport,
) -> Result<ManifestOutput, JobError> {
    let grid = single_grid(job, lobe, prepared.input().grid());
    report.output_started(name, grid.rows() as u64);
    let start = Instant::now();
    let filtered = prepared.filter(lobe, grid, report);
    let seconds = start.elapsed().as_secs_f64();
    report.output_finished();

    let file = format!("{name}.{}", job.format.extension());
    warn_range_lost(job, std::slice::from_ref(&filtered.map), &file, report);
    let write = WriteOptions {
        layout: job.layout,
        half: job.half(),
        encoding: job.format.is_container().then(|| job.texels.texel_format()),
        zstd: job.zstd,
        ..WriteOptions::default()
    };
    let written = io::write_map(&filtered.map, &staging.path(&file), &write)
        .map_err(|e| staging.rename_error(e))?;
    let previews = if job.preview {
        let preview = WriteOptions {
            layout: preview_layout(job.layout),
            ..WriteOptions::default()
        };
        let written = io::write_map(
            &filtered.map,
            &staging.path(format!("{name}.png")),
            &preview,
        )
        .map_err(|e| staging.rename_error(e))?;
        file_names(&written)
    } else {
        Vec::new()
    };
    let names = file_names(&written);
    let n = grid.side();
    let (width, height) = job.layout.image_size(n);
    Ok(ManifestOutput {
        kind: match lobe {
            Lobe::Irradiance => "irradiance",
            Lobe::Phong { .. } | Lobe::Ggx { .. } => "reflection",
        }
        .into(),
        shininess: match lobe {
            Lobe::Irradiance | Lobe::Ggx { .. } => None,
            Lobe::Phong { shininess } => Some(shininess),
        },
        roughness: match lobe {
            Lobe::Ggx { roughness } => Some(roughness),
            _ => None,
        },
        path: names[0].clone(),
        faces: (job.layout == Layout::Faces).then(|| names.clone()),
        method: super::manifest::output_method(filtered.method),
        layout: job.layout.into(),
        width,
        height,
        seconds,
        bounds_tolerance: match job.options.bounds {
            Bounds::Tolerance(eps) => Some(eps),
            Bounds::Off => None,
        },
        evaluations: filtered.stats.evaluated,
        in_cone: filtered.stats.in_cone,
        why: filtered.why.as_ref().map(ToString::to_string),
        sh: super::manifest::sh_provenance(&filtered, lobe),
        reduced: filtered.reduced.map(super::manifest::reduced_provenance),
        preview: previews.first().cloned(),
        preview_faces: (job.layout == Layout::Faces && !previews.is_empty()).then_some(previews),
        levels: None,
    })
}

/// The manifest's `sh` of an SH map: the bands and window it was made
/// with ([`Filtered::sh`]) and whether the window applied to `lobe`.
/// Under a packed encoding (`--encode rgb9e5`, `r11g11b10` or `bc6h`), one line
/// per file for the channel values it cannot hold and stores as 0
/// (negative or NaN), and one for those above its maxima, clamped, with
/// the largest ([`crate::io::TexelFormat::range_loss`]), over every map
/// (level) that goes into `file`.
fn warn_range_lost(job: &PrefilterJob, maps: &[EnvMap], file: &str, report: &dyn JobReport) {
    if !job.texels.is_packed() {
        return;
    }
    let format = job.texels.texel_format();
    let (mut zeroed, mut clamped, mut largest) = (0, 0, 0.0f32);
    for map in maps {
        let loss = format.range_loss(map.texels());
        zeroed += loss.zeroed;
        clamped += loss.clamped;
        largest = largest.max(loss.largest);
    }
    let (name, maxima) = match job.texels {
        Texels::Rgb9e5 => ("RGB9E5", "65408"),
        Texels::Bc6h(_) => ("BC6H", "65504"),
        _ => ("R11G11B10", "65024 for R and G, 64512 for B"),
    };
    let path = job.out_dir.join(file);
    if zeroed > 0 {
        report.warn(&format!(
            "{}: {zeroed} negative or NaN channel values, stored as 0 ({name} holds no negatives)",
            path.display()
        ));
    }
    if clamped > 0 {
        report.warn(&format!(
            "{}: {clamped} channel values above {name}'s maximum ({maxima}), clamped; the largest is {largest}",
            path.display()
        ));
    }
}

/// The layout of a map's PNG preview: a container's cube is previewed as
/// a cross.
fn preview_layout(layout: Layout) -> Layout {
    match layout {
        Layout::Cube => Layout::Cross,
        other => other,
    }
}

/// Filters every level of `chain` from the full input, each at its own
/// size, and writes them as one cube map, `reflection_chain.<ext>`.
pub(super) fn filter_chain(
    job: &PrefilterJob,
    chain: &MipChain,
    prepared: &Prepared,
    staging: &Staging,
    report: &dyn JobReport,
) -> Result<ManifestOutput, JobError> {
    let lobes = chain.ladder.lobes();
    let mut maps = Vec::with_capacity(lobes.len());
    let mut levels = Vec::with_capacity(lobes.len());
    let (mut evaluations, mut in_cone) = (0, 0);
    for (m, &lobe) in lobes.iter().enumerate() {
        let grid = level_grid(chain, m);
        let size = grid.side();
        let start = Instant::now();
        let roughness = match lobe {
            Lobe::Ggx { roughness } => Some(roughness),
            _ => None,
        };
        let (map, shininess, method, why, sh, reduced) =
            if (m == 0 && chain.exclude_base) || lobe.is_delta() {
                let map = crate::envmap::resample(prepared.input(), grid);
                (map, None, OutputMethod::Unfiltered, None, None, None)
            } else {
                let s = match lobe {
                    Lobe::Phong { shininess } => Some(shininess),
                    _ => None,
                };
                report.output_started(&format!("reflection_chain level {m}"), grid.rows() as u64);
                let filtered = prepared.filter(lobe, grid, report);
                report.output_finished();
                evaluations += filtered.stats.evaluated;
                in_cone += filtered.stats.in_cone;
                let method = super::manifest::output_method(filtered.method);
                let sh = super::manifest::sh_provenance(&filtered, lobe);
                let reduced = filtered.reduced.map(super::manifest::reduced_provenance);
                let why = filtered.why.as_ref().map(ToString::to_string);
                (filtered.map, s, method, why, sh, reduced)
            };
        levels.push(io::ChainLevel {
            level: m,
            size,
            shininess,
            roughness,
            method,
            seconds: start.elapsed().as_secs_f64(),
            why,
            sh,
            reduced,
        });
        maps.push(map);
    }
    let file = format!("reflection_chain.{}", job.format.extension());
    if job.format == io::Format::Env {
        // Babylon's .env: the levels as RGBD PNGs and the input's
        // irradiance as Babylon's polynomial.
        let sh = crate::prefilter::sh_project(prepared.input(), 3);
        let polynomial = crate::prefilter::babylon_polynomial(&sh);
        let loss = io::write_env(&maps, &polynomial, &staging.path(&file))
            .map_err(|e| staging.rename_error(e))?;
        warn_rgbd_lost(loss, &job.out_dir.join(&file), report);
    } else {
        write_container_chain(job, &levels, &maps, &file, staging, report)?;
    }
    if let Some(name) = &job.gltf_ibl {
        super::gltf::write_gltf_ibl(job, name, &maps, prepared.input(), staging, report)?;
    }
    let last = &levels[levels.len() - 1].method;
    let method = if levels.iter().all(|l| l.method == *last) {
        last.clone()
    } else {
        OutputMethod::Mixed
    };
    Ok(ManifestOutput {
        kind: "reflection_chain".into(),
        shininess: None,
        roughness: None,
        path: file,
        faces: None,
        method,
        layout: Layout::Cube.into(),
        width: chain.size,
        height: chain.size,
        seconds: levels.iter().map(|l| l.seconds).sum(),
        bounds_tolerance: match job.options.bounds {
            Bounds::Tolerance(eps) => Some(eps),
            Bounds::Off => None,
        },
        evaluations,
        in_cone,
        why: None,
        sh: None,
        reduced: None,
        preview: None,
        preview_faces: None,
        levels: Some(levels),
    })
}

/// Writes a KTX2 or DDS chain, `file`, with what each level holds in a
/// KTX2 file's key-value data.
fn write_container_chain(
    job: &PrefilterJob,
    levels: &[io::ChainLevel],
    maps: &[EnvMap],
    file: &str,
    staging: &Staging,
    report: &dyn JobReport,
) -> Result<(), JobError> {
    // What each level holds, without the timings: the file's bytes must
    // not depend on the run (the manifest keeps the seconds).
    let described: Vec<serde_json::Value> = levels
        .iter()
        .map(|l| {
            let mut level = serde_json::json!({"level": l.level, "size": l.size,
                               "shininess": l.shininess, "method": l.method});
            if let Some(r) = l.roughness {
                level["roughness"] = serde_json::json!(r);
            }
            level
        })
        .collect();
    let keys = [(
        "lightprobe.levels".to_string(),
        serde_json::to_string(&described).expect("JSON"),
    )];
    warn_range_lost(job, maps, file, report);
    let write = WriteOptions {
        layout: Layout::Cube,
        encoding: Some(job.texels.texel_format()),
        zstd: job.zstd,
        ..WriteOptions::default()
    };
    io::write_levels_with(maps, &staging.path(file), &write, &keys)
        .map_err(|e| staging.rename_error(e))?;
    Ok(())
}

/// One line for the channel values a `.env` file's RGBD cannot hold:
/// negative or NaN (stored as 0) and above 255 (clamped), with the
/// largest.
pub(super) fn warn_rgbd_lost(
    loss: io::rgbd::RgbdLoss,
    path: &std::path::Path,
    report: &dyn JobReport,
) {
    if loss.zeroed > 0 {
        report.warn(&format!(
            "{}: {} negative or NaN channel values, stored as 0 (RGBD holds no negatives)",
            path.display(),
            loss.zeroed
        ));
    }
    if loss.clamped > 0 {
        report.warn(&format!(
            "{}: {} channel values above RGBD's maximum (255), clamped; the largest is {}",
            path.display(),
            loss.clamped,
            loss.largest
        ));
    }
}

/// Computes the `--brdf-lut` table: its texels (scale, bias, 0, 1) and its
/// manifest entry (`path` the plain name when `inside` the output folder,
/// else the path as given).
pub(super) fn brdf_table(
    lut: &BrdfLut,
    inside: bool,
    report: &dyn JobReport,
) -> (ManifestOutput, Vec<[f32; 4]>) {
    let name = if inside {
        lut.path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    } else {
        lut.path.display().to_string()
    };
    report.output_started("brdf_lut", lut.size as u64);
    let start = Instant::now();
    let table = crate::prefilter::dfg_table(lut.size, lut.size, report);
    let seconds = start.elapsed().as_secs_f64();
    report.output_finished();
    let texels = table
        .texels
        .iter()
        .map(|&[scale, bias]| [scale as f32, bias as f32, 0.0, 1.0])
        .collect();
    let output = ManifestOutput {
        kind: "brdf_lut".into(),
        shininess: None,
        roughness: None,
        path: name,
        faces: None,
        method: OutputMethod::Quadrature,
        layout: "table".into(),
        width: lut.size,
        height: lut.size,
        seconds,
        bounds_tolerance: None,
        evaluations: 0,
        in_cone: 0,
        why: None,
        sh: None,
        reduced: None,
        preview: None,
        preview_faces: None,
        levels: None,
    };
    (output, texels)
}

/// The plain names of the files `paths` (as the manifest lists them).
pub(super) fn file_names(paths: &[PathBuf]) -> Vec<String> {
    paths
        .iter()
        .map(|p| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        })
        .collect()
}
