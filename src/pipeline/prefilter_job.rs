//! `prefilter`: read a probe, check it, filter every requested output and
//! write them with their manifest, all or nothing.
//!
//! Outputs are staged in a hidden folder inside the output folder and only
//! renamed into place once every map and the manifest are written, so a bad
//! input or a full disk leaves the folder as it was.

use super::staging::{refuse_overwrite, same_file, Overwrite, Staging};
use crate::envmap::{check_radiance, describe_texel, sanitize, EnvMap, Grid};
use crate::io::{
    self, Format, IoError, Layout, Manifest, ManifestOutput, ReadOptions, WriteOptions,
};
use crate::prefilter::{Bounds, Filtered, Lobe, Method, Options, Prepared, Progress};
use std::path::PathBuf;
use std::time::Instant;

/// A shininess as the user typed it (the text names the file) and its value.
#[derive(Clone, Debug, PartialEq)]
pub struct Shininess {
    /// The value, `> 0`.
    pub value: f64,
    /// As typed, e.g. `80` or `2.5`: the file is `reflection_s<text>`.
    pub text: String,
}

/// Everything one `prefilter` run needs.
#[derive(Clone, Debug)]
pub struct PrefilterJob {
    /// The probe.
    pub input: PathBuf,
    /// Its layout, or `None` to detect it from the aspect.
    pub input_layout: Option<Layout>,
    /// Where the outputs go (created if missing).
    pub out_dir: PathBuf,
    /// The method and its bounds.
    pub options: Options,
    /// Whether to write the irradiance map.
    pub irradiance: bool,
    /// The Phong reflection maps to write.
    pub shininess: Vec<Shininess>,
    /// The GGX reflection maps to write (`--lobe ggx --roughness`), named
    /// `reflection_r<text>`.
    pub roughness: Vec<Shininess>,
    /// Output side `N` for every map, or `None` for each lobe's default.
    pub size: Option<usize>,
    /// Layout of the written maps.
    pub layout: Layout,
    /// `.exr` or `.hdr`.
    pub format: Format,
    /// Half-float EXR, KTX2 or DDS.
    pub half: bool,
    /// KTX2 texels as `E5B9G9R9` (`--rgb9e5`); negatives become 0, with a
    /// warning.
    pub rgb9e5: bool,
    /// Replace NaN, infinite and negative input values by 0 instead of
    /// refusing (NaN, infinite) or warning (negative).
    pub sanitize: bool,
    /// Also write a tone-mapped `.png` beside every map.
    pub preview: bool,
    /// Worker threads in use (recorded in the manifest).
    pub threads: usize,
    /// Also write the input's SH coefficients (`--sh-coefficients`), with
    /// the SH options' number of bands, to this file.
    pub sh_coefficients: Option<PathBuf>,
    /// One KTX2 or DDS cube map of reflection levels instead of one map per
    /// shininess (`--mip-chain`); `shininess` is then unused.
    pub mip_chain: Option<MipChain>,
    /// Also write `sh_three.json`, the input's 3-band irradiance probe for
    /// three.js (`--sh-export three`), into the output folder.
    pub sh_three: bool,
    /// Also write the split-sum DFG table (`--brdf-lut`).
    pub brdf_lut: Option<BrdfLut>,
}

/// The split-sum DFG table a run writes beside its maps
/// ([`crate::prefilter::dfg_table`]): red the scale and green the bias of
/// `F0`, blue 0, alpha 1, as `.exr` (float32) or 16-bit `.png` (linear
/// codes). Inside the output folder it is staged with the maps (all or
/// nothing); elsewhere it is written atomically once they are in place.
#[derive(Clone, Debug, PartialEq)]
pub struct BrdfLut {
    /// Where it goes: `.exr` or `.png`.
    pub path: PathBuf,
    /// Its side: `size x size` texels.
    pub size: usize,
}

/// The file `--sh-export three` writes in the output folder.
pub const SH_THREE_FILE: &str = "sh_three.json";

/// A reflection chain: level `m` of one cube map holds the Phong
/// reflection map of shininess `shininess[m]` at side `max(1, size >> m)`,
/// each level filtered from the full input on its own grid.
#[derive(Clone, Debug, PartialEq)]
pub struct MipChain {
    /// Side of level 0.
    pub size: usize,
    /// One shininess per level, level 0 first (a Phong chain).
    pub shininess: Vec<f64>,
    /// A GGX chain instead: one roughness per level, level 0 first
    /// (roughness 0 is the input resampled), and the ladder's name for the
    /// manifest. Empty for a Phong chain.
    pub roughness: Vec<f64>,
    /// How the GGX levels' roughness follows from the level, as the
    /// manifest's `roughness_ladder` says it
    /// ([`super::RoughnessLadder::describe`], or a typed list).
    pub ladder: Option<String>,
    /// Level 0 is the input itself resampled, unfiltered (cmft's
    /// `--excludeBase`).
    pub exclude_base: bool,
}

impl MipChain {
    /// cmft's gloss ladder for `count` levels:
    /// `s_m = 2^(scale (1 - m / (count - 1)) + bias)` (`2^(scale + bias)`
    /// for a single level).
    pub fn gloss_ladder(count: usize, scale: f64, bias: f64) -> Vec<f64> {
        (0..count)
            .map(|m| {
                let t = if count > 1 {
                    m as f64 / (count - 1) as f64
                } else {
                    0.0
                };
                (scale * (1.0 - t) + bias).exp2()
            })
            .collect()
    }

    /// Levels down to 4x4 (at least one): 7 for a side of 256.
    pub fn default_count(size: usize) -> usize {
        (0..usize::BITS as usize)
            .take_while(|&m| size >> m >= 4)
            .count()
            .max(1)
    }
}

/// What a running job tells its caller; called from worker threads.
pub trait JobReport: Progress {
    /// An output of `rows` rows starts.
    fn output_started(&self, name: &str, rows: u64);
    /// A stage of `total` steps counted in `unit` (`frames`) starts; it
    /// ends with [`JobReport::output_finished`] as an output does. By
    /// default it is shown as an output of that many rows.
    fn stage_started(&self, name: &str, total: u64, unit: &'static str) {
        let _ = unit;
        self.output_started(name, total);
    }
    /// The output started last is done.
    fn output_finished(&self);
    /// A warning worth a line on stderr.
    fn warn(&self, message: &str);
}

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
        super::texels(*count, ["is", "are"])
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
    let input = read_clean_input(job, report)?;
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
        .chain(job.shininess.iter().map(|s| {
            (
                Lobe::Phong { shininess: s.value },
                format!("reflection_s{}", s.text),
            )
        }))
        .chain(job.roughness.iter().map(|r| {
            (
                Lobe::Ggx { roughness: r.value },
                format!("reflection_r{}", r.text),
            )
        }));
    // One pyramid, projection or set of texel arrays for all outputs.
    let prepared = Prepared::new(&input, &job.options);
    let lobes: Vec<(Lobe, String)> = lobes.collect();
    if job.options.method == Method::Auto {
        if job.sh_coefficients.is_some() {
            // Made anyway for the coefficients file: auto's SH is then free
            // of its projection.
            prepared.sh_projection();
        }
        prepared.plan(&planned_outputs(job, &lobes, input.grid()));
    }
    match &job.mip_chain {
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
        let json = prepared.sh_projection().to_json();
        (
            path,
            serde_json::to_string_pretty(&json).expect("JSON") + "\n",
        )
    });
    let write_coefficients = |at: &PathBuf, path: &PathBuf, text: &str| {
        io::write_atomic(at, |w| {
            use std::io::Write;
            w.write_all(text.as_bytes())
                .map_err(|source| IoError::Write {
                    path: path.clone(),
                    source,
                })
        })
    };
    if let (Some((path, text)), Some(at)) = (&coefficients, &staged_coefficients) {
        write_coefficients(at, path, text)?;
    }
    if job.sh_three {
        let sh = crate::prefilter::sh_project(&input, 3);
        let text =
            serde_json::to_string_pretty(&crate::prefilter::three_json(&sh)).expect("JSON") + "\n";
        let target = job.out_dir.join(SH_THREE_FILE);
        io::write_atomic(&staging.path(SH_THREE_FILE), |w| {
            use std::io::Write;
            w.write_all(text.as_bytes())
                .map_err(|source| IoError::Write {
                    path: target.clone(),
                    source,
                })
        })?;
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
    let manifest = manifest(job, &input, outputs);
    let manifest_path = staging.path("manifest.json");
    io::write_atomic(&manifest_path, |w| {
        use std::io::Write;
        w.write_all(manifest.to_json().as_bytes())
            .map_err(|source| IoError::Write {
                path: job.out_dir.join("manifest.json"),
                source,
            })
    })?;
    let stale = stale_outputs(job, &manifest, report);
    staging.commit(&["manifest.json"])?;
    if let (Some((path, text)), None) = (&coefficients, &staged_coefficients) {
        write_coefficients(path, path, text)?;
    }
    if let (Some(lut), Some(texels), None) = (&job.brdf_lut, &lut, &staged_lut) {
        io::write_table(&lut.path, lut.size, lut.size, texels)?;
    }
    remove_stale(job, &manifest, stale, report);
    Ok(manifest)
}

fn read_clean_input(job: &PrefilterJob, report: &dyn JobReport) -> Result<EnvMap, JobError> {
    let options = ReadOptions {
        layout: job.input_layout,
        ..ReadOptions::default()
    };
    let mut input = io::read_map(&job.input, &options)?;
    let found = check_radiance(&input);
    let path = job.input.display();
    if job.sanitize {
        let changed = sanitize(&mut input);
        if changed > 0 {
            report.warn(&format!(
                "{path}: --sanitize set {} with NaN, infinite or negative values to 0",
                super::texels(changed, ["", ""])
            ));
        }
    } else if let Some((count, first)) = super::non_finite(&input) {
        return Err(JobError::NonFinite {
            path: job.input.clone(),
            count,
            first,
        });
    } else if let Some(first) = found.first_negative {
        report.warn(&format!(
            "{path}: {} negative values (the first at {}); they are used as they are, --sanitize sets them to 0",
            super::texels(found.negative, ["has", "have"]),
            describe_texel(input.grid(), first)
        ));
    }
    Ok(input)
}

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
fn planned_outputs(job: &PrefilterJob, lobes: &[(Lobe, String)], input: Grid) -> Vec<(Lobe, Grid)> {
    match &job.mip_chain {
        None => lobes
            .iter()
            .map(|&(lobe, _)| (lobe, single_grid(job, lobe, input)))
            .collect(),
        Some(chain) => job
            .irradiance
            .then(|| (Lobe::Irradiance, single_grid(job, Lobe::Irradiance, input)))
            .into_iter()
            .chain(
                chain_lobes(chain)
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
    match (lobe, &job.mip_chain) {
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

/// A chain's level lobes: its roughness values for GGX, else its shininess
/// values.
fn chain_lobes(chain: &MipChain) -> Vec<Lobe> {
    if chain.roughness.is_empty() {
        chain
            .shininess
            .iter()
            .map(|&shininess| Lobe::Phong { shininess })
            .collect()
    } else {
        chain
            .roughness
            .iter()
            .map(|&roughness| Lobe::Ggx { roughness })
            .collect()
    }
}

fn filter_one(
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
    warn_negatives_lost(job, &filtered.map, &file, report);
    let write = WriteOptions {
        layout: job.layout,
        half: job.half,
        rgb9e5: job.rgb9e5,
        ..WriteOptions::default()
    };
    let written = io::write_map(&filtered.map, &staging.path(&file), &write)
        .map_err(|e| staging.rename_error(e))?;
    let file_names = |paths: &[PathBuf]| -> Vec<String> {
        paths
            .iter()
            .map(|p| {
                p.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .collect()
    };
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
        .to_string(),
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
        method: filtered.method.name().to_string(),
        layout: job.layout.name().to_string(),
        width,
        height,
        seconds,
        bounds_tolerance: match job.options.bounds {
            Bounds::Tolerance(eps) => Some(eps),
            Bounds::Off => None,
        },
        evaluations: filtered.stats.evaluated,
        in_cone: filtered.stats.in_cone,
        why: filtered.why.clone(),
        sh: sh_described(&filtered, lobe),
        reduced: filtered.reduced.map(|r| r.describe()),
        preview: previews.first().cloned(),
        preview_faces: (job.layout == Layout::Faces && !previews.is_empty()).then_some(previews),
        levels: None,
    })
}

/// The manifest's `sh` of an SH map: the bands and window it was made
/// with ([`Filtered::sh`]) and whether the window applied to `lobe`.
fn sh_described(filtered: &Filtered, lobe: Lobe) -> Option<serde_json::Value> {
    filtered.sh.map(|sh| {
        let mut described = sh.describe();
        described["window_applied"] = serde_json::json!(sh.window_applies(lobe));
        described
    })
}

/// Under `--rgb9e5`, one line for a map with negative values, which the
/// format cannot hold (they are stored as 0).
fn warn_negatives_lost(job: &PrefilterJob, map: &EnvMap, file: &str, report: &dyn JobReport) {
    if !job.rgb9e5 {
        return;
    }
    let negative = map
        .texels()
        .iter()
        .filter(|t| t.iter().any(|&c| c < 0.0))
        .count();
    if negative > 0 {
        report.warn(&format!(
            "{}: {} negative values, stored as 0 (RGB9E5 holds no negatives)",
            job.out_dir.join(file).display(),
            super::texels(negative, ["has", "have"])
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
fn filter_chain(
    job: &PrefilterJob,
    chain: &MipChain,
    prepared: &Prepared,
    staging: &Staging,
    report: &dyn JobReport,
) -> Result<ManifestOutput, JobError> {
    let lobes = chain_lobes(chain);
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
                (map, None, "none".to_string(), None, None, None)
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
                let method = filtered.method.name().to_string();
                let sh = sh_described(&filtered, lobe);
                let reduced = filtered.reduced.map(|r| r.describe());
                (filtered.map, s, method, filtered.why, sh, reduced)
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
    for map in &maps {
        warn_negatives_lost(job, map, &file, report);
    }
    let texel = WriteOptions {
        half: job.half,
        rgb9e5: job.rgb9e5,
        ..WriteOptions::default()
    }
    .texel_format();
    io::write_levels(&maps, &staging.path(&file), texel, &keys)
        .map_err(|e| staging.rename_error(e))?;
    let methods: Vec<&str> = levels.iter().map(|l| l.method.as_str()).collect();
    let method = if methods.iter().all(|m| *m == methods[methods.len() - 1]) {
        methods[methods.len() - 1].to_string()
    } else {
        "mixed".to_string()
    };
    Ok(ManifestOutput {
        kind: "reflection_chain".into(),
        shininess: None,
        roughness: None,
        path: file,
        faces: None,
        method,
        layout: Layout::Cube.name().into(),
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

/// The checks made before any work: no output may replace the input, and
/// `--sh-coefficients` must have a folder and not replace an output.
/// Returns where the coefficients are staged when they go into the output
/// folder (with the maps, all or nothing), `None` when they are written
/// elsewhere once the maps are in place.
fn check_targets(job: &PrefilterJob, staging: &Staging) -> Result<Option<PathBuf>, JobError> {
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
fn check_lut_target(job: &PrefilterJob, staging: &Staging) -> Result<Option<PathBuf>, JobError> {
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
        || name == SH_THREE_FILE
        || planned.iter().any(|f| f.file_name() == Some(name))
    {
        return refuse("it would replace one of the outputs");
    }
    Ok(Some(staging.path(name)))
}

/// Computes the `--brdf-lut` table: its texels (scale, bias, 0, 1) and its
/// manifest entry (`path` the plain name when `inside` the output folder,
/// else the path as given).
fn brdf_table(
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
        method: "quadrature".into(),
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

/// The previous run's outputs that this one does not write again: a
/// script that globs the folder should not find them beside the new ones.
/// Only files the old manifest lists, by plain name, are candidates.
fn stale_outputs(job: &PrefilterJob, manifest: &Manifest, report: &dyn JobReport) -> Vec<PathBuf> {
    let old_manifest = job.out_dir.join("manifest.json");
    match Manifest::read(&old_manifest) {
        Ok(old) if old.tool == "prefilter" => {
            let new: Vec<&str> = manifest
                .outputs
                .iter()
                .flat_map(|o| o.files())
                .chain(manifest.sh_export.as_deref())
                .collect();
            old.outputs
                .iter()
                .flat_map(|o| o.files())
                .chain(old.sh_export.as_deref())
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
fn remove_stale(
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
                .chain(manifest.sh_export.as_deref())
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
fn planned_files(job: &PrefilterJob) -> Vec<PathBuf> {
    let reflections: Vec<String> = match job.mip_chain {
        Some(_) => vec!["reflection_chain".to_string()],
        None => job
            .shininess
            .iter()
            .map(|s| format!("reflection_s{}", s.text))
            .chain(
                job.roughness
                    .iter()
                    .map(|r| format!("reflection_r{}", r.text)),
            )
            .collect(),
    };
    let names = job
        .irradiance
        .then(|| "irradiance".to_string())
        .into_iter()
        .chain(reflections);
    let mut files = Vec::new();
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
/// coefficients, the three.js export and the BRDF table.
fn written_files(job: &PrefilterJob) -> Vec<PathBuf> {
    let mut files = planned_files(job);
    files.push(job.out_dir.join("manifest.json"));
    if job.sh_three {
        files.push(job.out_dir.join(SH_THREE_FILE));
    }
    files.extend(job.sh_coefficients.iter().cloned());
    files.extend(job.brdf_lut.iter().map(|l| l.path.clone()));
    files
}

/// The files the input was read from: the file named, and the six faces
/// its name may stand for.
fn input_files(job: &PrefilterJob) -> Vec<PathBuf> {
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

fn manifest(job: &PrefilterJob, input: &EnvMap, outputs: Vec<ManifestOutput>) -> Manifest {
    use serde_json::{json, Value};
    let mut params = serde_json::Map::new();
    // A chain's levels are listed under "mip_chain", not here.
    let listed = if job.mip_chain.is_some() {
        &[][..]
    } else {
        &job.shininess[..]
    };
    let shininess: Vec<Value> = listed
        .iter()
        .map(|s| match s.value {
            v if v.fract() == 0.0 && v.abs() < 9.0e15 => json!(v as i64),
            v => json!(v),
        })
        .collect();
    params.insert("irradiance".into(), json!(job.irradiance));
    params.insert("shininess".into(), Value::Array(shininess));
    let lobe = if job.roughness.is_empty()
        && job
            .mip_chain
            .as_ref()
            .is_none_or(|c| c.roughness.is_empty())
    {
        "phong"
    } else {
        "ggx"
    };
    params.insert("lobe".into(), json!(lobe));
    if lobe == "ggx" {
        let listed = if job.mip_chain.is_some() {
            &[][..]
        } else {
            &job.roughness[..]
        };
        let values: Vec<f64> = listed.iter().map(|r| r.value).collect();
        params.insert("roughness".into(), json!(values));
    }
    if let Some(chain) = &job.mip_chain {
        let mut described = json!({"size": chain.size, "levels": chain.shininess.len().max(chain.roughness.len()),
                   "shininess": chain.shininess, "exclude_base": chain.exclude_base});
        if !chain.roughness.is_empty() {
            described["roughness"] = json!(chain.roughness);
            described["roughness_ladder"] = json!(chain.ladder);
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
    params.insert("half".into(), json!(job.half));
    params.insert("rgb9e5".into(), json!(job.rgb9e5));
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
    let input_grid = match input.grid() {
        Grid::Equirect { width, height } => {
            json!({"layout": "equirect", "width": width, "height": height})
        }
        Grid::Cube { size } => json!({"layout": "cube", "size": size}),
    };
    Manifest {
        tool: "prefilter".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        input: job.input.display().to_string(),
        method: job.options.method.name().into(),
        params,
        cube_rule: Some(io::CUBE_RULE.into()),
        sh_export: job.sh_three.then(|| SH_THREE_FILE.to_string()),
        input_grid,
        outputs,
    }
}
