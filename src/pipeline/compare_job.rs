//! `compare`: errors of maps against references, and the gates that fail a
//! pipeline when they drift.
//!
//! - [`compare_files`]: two map files, any layouts and sizes `io` reads;
//!   the candidate is looked up bilinearly at the reference's texels.
//! - [`compare_dirs`]: two `prefilter` output folders, outputs paired by
//!   the manifests' kind and lobe parameter: shininess for Phong outputs,
//!   roughness for GGX ones (a GGX output never pairs with a Phong output
//!   of the same number), chains level by level on the level's number and
//!   parameter; outputs on one side only are returned as [`Unmatched`],
//!   not an error, unless nothing pairs.
//! - [`check_gates`]: the worst row over `--max-rel-rmse` / `--max-abs`,
//!   both on the pooled RGB metrics.
//! - [`run_study`]: every method against the accurate one on each probe
//!   and reflection lobe (Phong shininess or GGX roughness), timed in
//!   process (median of `repeat` runs of the filtering alone, no file
//!   I/O), written as `report.md`, `report.csv` and `report.json`, with a
//!   false-colour relative error image per method, probe and lobe in
//!   `errors/` (`<probe stem>_<method>_s<s>.png`, `..._r<r>.png` for GGX,
//!   see [`crate::compare::error_image`]). GGX at roughness 0 is a delta:
//!   every method returns the input resampled onto the output grid, so its
//!   rows are 0 error and their seconds time the resampling
//!   and a contact sheet per probe ([`crate::compare::contact_sheet`]:
//!   `contact_sheet.png` for one probe, `contact_sheet_<probe stem>.png`
//!   for several).

use super::staging::{refuse_overwrite, Overwrite, Staging};
use super::JobReport;
use crate::compare::{compare_maps, contact_sheet, error_image, Image, Report, Row, Unmatched};
use crate::envmap::{EnvMap, Grid};
use crate::io::{self, ChainLevel, IoError, Layout, Manifest, ManifestOutput, ReadOptions};
use crate::prefilter::{prefilter, Lobe, Method, Options, ShOptions};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a comparison could not be made. Every message is one line naming
/// the file.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// Reading a map or a manifest.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A study output would replace a probe (a usage error).
    #[error(transparent)]
    Overwrite(#[from] Overwrite),
    /// A manifest file with no bytes.
    #[error("{}: empty manifest", path.display())]
    EmptyManifest {
        /// The manifest.
        path: PathBuf,
    },
    /// A manifest that lists no outputs.
    #[error("{}: the manifest lists no outputs", path.display())]
    NoOutputs {
        /// The manifest.
        path: PathBuf,
    },
    /// A manifest output whose layout is not one `prefilter` writes.
    #[error("{}: output {output}: unknown layout {layout:?} (expected equirect, cross, vcross, hstrip, vstrip, faces or cube)", path.display())]
    BadLayout {
        /// The manifest.
        path: PathBuf,
        /// The output's file.
        output: String,
        /// The layout found.
        layout: String,
    },
    /// A study probe with NaN or infinite values.
    #[error("{}: {} NaN or infinite (the first at {first})", path.display(), super::texels(*count, ["is", "are"]))]
    NonFinite {
        /// The probe.
        path: PathBuf,
        /// Texels affected.
        count: usize,
        /// Where the first one is.
        first: String,
    },
    /// The study's output folder cannot be made.
    #[error("{}: cannot create or write in the output folder: {source}", path.display())]
    OutDir {
        /// The folder.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// Two folders without a single output in common.
    #[error("{} and {}: no output of one folder has a kind and shininess or roughness found in the other", reference.display(), candidate.display())]
    NothingPaired {
        /// The reference folder.
        reference: PathBuf,
        /// The candidate folder.
        candidate: PathBuf,
    },
}

/// Compares the map file `candidate` with the map file `reference`
/// (layouts detected from the aspect); `kind` and `shininess` are `None`.
pub fn compare_files(reference: &Path, candidate: &Path) -> Result<Row, CompareError> {
    let y = io::read_map(reference, &ReadOptions::default())?;
    let x = io::read_map(candidate, &ReadOptions::default())?;
    Ok(Row::new(
        reference.display().to_string(),
        candidate.display().to_string(),
        &compare_maps(&y, &x),
    ))
}

/// Compares every output of the `prefilter` folder `candidate` with the
/// output of `reference` of the same kind, shininess and roughness (a
/// Phong output has no roughness and a GGX one no shininess, so the two
/// never pair); rows follow the reference manifest's order, then the
/// unmatched outputs (reference side first).
pub fn compare_dirs(reference: &Path, candidate: &Path) -> Result<Report, CompareError> {
    let (ref_manifest, ref_tables) = without_tables(read_manifest(reference)?);
    let (cand_manifest, cand_tables) = without_tables(read_manifest(candidate)?);
    let same = |a: &ManifestOutput, b: &ManifestOutput| {
        a.kind == b.kind && same_parameter((a.shininess, a.roughness), (b.shininess, b.roughness))
    };
    let same_level = |a: &ChainLevel, b: &ChainLevel| {
        a.level == b.level && same_parameter((a.shininess, a.roughness), (b.shininess, b.roughness))
    };
    let mut rows = Vec::new();
    let mut unmatched = Vec::new();
    let mut old_rule_cubes = [false; 2];
    for out in &ref_manifest.outputs {
        match cand_manifest.outputs.iter().find(|c| same(out, c)) {
            Some(cand) => {
                old_rule_cubes[0] |= old_rule_cube(&ref_manifest, out, &cand_manifest);
                old_rule_cubes[1] |= old_rule_cube(&cand_manifest, cand, &ref_manifest);
                let ref_path = reference.join(&out.path);
                let cand_path = candidate.join(&cand.path);
                if let (Some(ref_levels), Some(cand_levels)) = (&out.levels, &cand.levels) {
                    let y = read_chain(reference, out)?;
                    let x = read_chain(candidate, cand)?;
                    for (level, y) in ref_levels.iter().zip(&y) {
                        let found = cand_levels
                            .iter()
                            .zip(&x)
                            .find(|(c, _)| same_level(level, c));
                        let Some((_, x)) = found else {
                            unmatched.push(unmatched_level("reference", reference, out, level));
                            continue;
                        };
                        let mut row = Row::new(
                            ref_path.display().to_string(),
                            cand_path.display().to_string(),
                            &compare_maps(y, x),
                        );
                        row.kind = Some(out.kind.clone());
                        row.set_lobe(level.shininess, level.roughness);
                        row.level = Some(level.level);
                        rows.push(row);
                    }
                    for level in cand_levels {
                        if !ref_levels.iter().any(|r| same_level(r, level)) {
                            unmatched.push(unmatched_level("candidate", candidate, cand, level));
                        }
                    }
                    continue;
                }
                let y = read_output(reference, out)?;
                let x = read_output(candidate, cand)?;
                let mut row = Row::new(
                    ref_path.display().to_string(),
                    cand_path.display().to_string(),
                    &compare_maps(&y, &x),
                );
                row.kind = Some(out.kind.clone());
                row.set_lobe(out.shininess, out.roughness);
                rows.push(row);
            }
            None => unmatched.push(unmatched_of("reference", reference, out)),
        }
    }
    for out in &cand_manifest.outputs {
        if !ref_manifest.outputs.iter().any(|r| same(r, out)) {
            unmatched.push(unmatched_of("candidate", candidate, out));
        }
    }
    if rows.is_empty() {
        return Err(CompareError::NothingPaired {
            reference: reference.to_path_buf(),
            candidate: candidate.to_path_buf(),
        });
    }
    let mut report = Report::new(rows, unmatched);
    for (dir, tables) in [(reference, ref_tables), (candidate, cand_tables)] {
        for table in tables {
            report.warnings.push(format!(
                "{}: a BRDF table ({BRDF_LUT_KIND}), not an environment map: not compared",
                dir.join(table).display()
            ));
        }
    }
    let sides = [(reference, candidate), (candidate, reference)];
    for ((dir, other), old) in sides.into_iter().zip(old_rule_cubes) {
        if old {
            report.warnings.push(format!(
                "{}: no cube_rule: its cube maps were written before the left-handed face rule \
                 and are mirrored in x against those of {} (run prefilter again to rewrite them)",
                dir.join("manifest.json").display(),
                other.display()
            ));
        }
    }
    Ok(report)
}

/// The manifest's kind of `prefilter --brdf-lut`'s table.
const BRDF_LUT_KIND: &str = "brdf_lut";

/// `manifest` without its BRDF tables (they depend on no input and are no
/// map on the sphere, so folder comparison leaves them out), and their
/// paths.
fn without_tables(mut manifest: Manifest) -> (Manifest, Vec<String>) {
    let (tables, maps) = manifest
        .outputs
        .into_iter()
        .partition(|o| o.kind == BRDF_LUT_KIND);
    manifest.outputs = maps;
    let tables: Vec<ManifestOutput> = tables;
    (manifest, tables.into_iter().map(|t| t.path).collect())
}

/// Whether two (shininess, roughness) pairs are the same lobe: equal bit
/// for bit, absent on both sides alike.
fn same_parameter(a: (Option<f64>, Option<f64>), b: (Option<f64>, Option<f64>)) -> bool {
    let bits = |(s, r): (Option<f64>, Option<f64>)| (s.map(f64::to_bits), r.map(f64::to_bits));
    bits(a) == bits(b)
}

/// Whether `out` of `manifest` is a cube file written before the face rule
/// of CONVENTIONS section 3 (no `cube_rule` key) and `other`, the manifest
/// it is paired with, has the rule: the pair is mirrored against itself.
fn old_rule_cube(manifest: &Manifest, out: &ManifestOutput, other: &Manifest) -> bool {
    out.layout != "equirect" && manifest.cube_rule.is_none() && other.cube_rule.is_some()
}

fn unmatched_of(side: &str, dir: &Path, out: &ManifestOutput) -> Unmatched {
    Unmatched {
        side: side.into(),
        kind: out.kind.clone(),
        shininess: out.shininess,
        roughness: out.roughness,
        path: dir.join(&out.path).display().to_string(),
    }
}

fn unmatched_level(side: &str, dir: &Path, out: &ManifestOutput, level: &ChainLevel) -> Unmatched {
    Unmatched {
        side: side.into(),
        kind: format!("{} level {}", out.kind, level.level),
        shininess: level.shininess,
        roughness: level.roughness,
        path: dir.join(&out.path).display().to_string(),
    }
}

/// Every level of a chain output, as many as its manifest lists.
fn read_chain(dir: &Path, out: &ManifestOutput) -> Result<Vec<EnvMap>, CompareError> {
    let path = dir.join(&out.path);
    let levels = io::read_levels(&path, &ReadOptions::default())?;
    let listed = out.levels.as_ref().map_or(0, Vec::len);
    if levels.len() < listed {
        return Err(CompareError::Io(IoError::decode(
            &path,
            format!("{} levels, but the manifest lists {listed}", levels.len()),
        )));
    }
    Ok(levels)
}

fn read_manifest(dir: &Path) -> Result<Manifest, CompareError> {
    let path = dir.join("manifest.json");
    if std::fs::metadata(&path).is_ok_and(|m| m.is_file() && m.len() == 0) {
        return Err(CompareError::EmptyManifest { path });
    }
    let manifest = Manifest::read(&path)?;
    if manifest.outputs.is_empty() {
        return Err(CompareError::NoOutputs { path });
    }
    Ok(manifest)
}

fn read_output(dir: &Path, out: &ManifestOutput) -> Result<crate::envmap::EnvMap, CompareError> {
    let Some(layout) = Layout::from_name(&out.layout) else {
        return Err(CompareError::BadLayout {
            path: dir.join("manifest.json"),
            output: out.path.clone(),
            layout: out.layout.clone(),
        });
    };
    let options = ReadOptions {
        layout: Some(layout),
        ..ReadOptions::default()
    };
    Ok(io::read_map(&dir.join(&out.path), &options)?)
}

/// Upper limits on the pooled RGB metrics of every row.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Gates {
    /// `--max-rel-rmse`: largest relative RMSE allowed.
    pub max_rel_rmse: Option<f64>,
    /// `--max-abs`: largest absolute error allowed.
    pub max_abs: Option<f64>,
}

/// The row that exceeds a gate by the largest factor.
#[derive(Clone, Debug, PartialEq)]
pub struct Exceeded {
    /// The row's label and candidate.
    pub output: String,
    /// `rel_rmse` or `max_abs`.
    pub metric: &'static str,
    /// Its value.
    pub value: f64,
    /// The gate.
    pub limit: f64,
    /// Rows over a gate, this one included.
    pub count: usize,
}

impl std::fmt::Display for Exceeded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "over threshold: {}: {} {} > {} ({} output{} over)",
            self.output,
            self.metric,
            self.value,
            self.limit,
            self.count,
            if self.count == 1 { "" } else { "s" }
        )
    }
}

/// The worst row over a gate, if any: the largest `value / limit` over
/// both gates. A NaN metric counts as over.
pub fn check_gates(rows: &[Row], gates: &Gates) -> Option<Exceeded> {
    let mut worst: Option<(f64, Exceeded)> = None;
    let mut count = 0;
    for row in rows {
        let mut over_here = false;
        for (metric, value, limit) in [
            ("rel_rmse", row.pooled.rel_rmse, gates.max_rel_rmse),
            ("max_abs", row.pooled.max_abs, gates.max_abs),
        ] {
            let Some(limit) = limit else { continue };
            if value > limit || value.is_nan() {
                over_here = true;
                let factor = if value.is_nan() {
                    f64::INFINITY
                } else {
                    value / limit
                };
                if worst.as_ref().is_none_or(|(f, _)| factor > *f) {
                    let output = match (&row.kind, &row.method) {
                        (_, Some(method)) => format!(
                            "{} {method} {}",
                            row.probe.as_deref().unwrap_or(""),
                            row.parameter().unwrap_or_default()
                        ),
                        (Some(_), None) => format!("{} ({})", row.label(), row.candidate),
                        (None, None) => row.candidate.clone(),
                    };
                    worst = Some((
                        factor,
                        Exceeded {
                            output,
                            metric,
                            value,
                            limit,
                            count: 0,
                        },
                    ));
                }
            }
        }
        count += usize::from(over_here);
    }
    worst.map(|(_, e)| Exceeded { count, ..e })
}

/// Everything one `compare study` run needs.
#[derive(Clone, Debug)]
pub struct StudyJob {
    /// The probes.
    pub inputs: Vec<PathBuf>,
    /// Where `report.md`, `report.csv` and `report.json` go (created if
    /// missing).
    pub out_dir: PathBuf,
    /// The methods compared with the accurate one (which is always run as
    /// the reference; listing it adds its own row, error 0, speed-up 1).
    pub methods: Vec<Method>,
    /// The lobe of each reflection map: Phong shininess or GGX roughness
    /// (the study's columns, in order).
    pub lobes: Vec<Lobe>,
    /// Output side `N` (equirect `2N x N`), or `None` for each lobe's
    /// default grid.
    pub size: Option<usize>,
    /// Settings of the SH method.
    pub sh: ShOptions,
    /// Runs timed per method and output; the median is reported.
    pub repeat: usize,
    /// Worker threads in use (recorded in the report's header).
    pub threads: usize,
    /// The command line, recorded in the report's header.
    pub command: String,
}

/// Runs the study and writes its reports; returns the report.
///
/// Every probe is read and checked before any work, and everything is
/// written into a staging folder that is moved into place only once the
/// last report is written (the reports last), so a study that fails leaves
/// its output folder as it was.
pub fn run_study(job: &StudyJob, report: &dyn JobReport) -> Result<Report, CompareError> {
    refuse_overwrite(study_files(job).iter().map(PathBuf::as_path), &job.inputs)?;
    let inputs = job
        .inputs
        .iter()
        .map(|path| {
            let input = io::read_map(path, &ReadOptions::default())?;
            match super::non_finite(&input) {
                Some((count, first)) => Err(CompareError::NonFinite {
                    path: path.clone(),
                    count,
                    first,
                }),
                None => Ok(input),
            }
        })
        .collect::<Result<Vec<EnvMap>, CompareError>>()?;
    let staging = Staging::new(&job.out_dir, "compare").map_err(|source| CompareError::OutDir {
        path: job.out_dir.clone(),
        source,
    })?;
    staging.folder(ERRORS_DIR)?;
    let mut rows = Vec::new();
    for (index, input) in inputs.iter().enumerate() {
        // Contact sheet rows: accurate first, then the methods in order.
        let mut sheet_rows: Vec<(Method, Vec<EnvMap>)> = Vec::new();
        let probe = Probe {
            name: job.inputs[index].display().to_string(),
            stem: image_stem(&job.inputs, index),
        };
        for &lobe in &job.lobes {
            let (new_rows, maps) = study_one(job, input, &probe, lobe, &staging, report)?;
            rows.extend(new_rows);
            for (method, map) in maps {
                match sheet_rows.iter_mut().find(|(m, _)| *m == method) {
                    Some((_, row)) => row.push(map),
                    None => sheet_rows.push((method, vec![map])),
                }
            }
        }
        let sheet = contact_sheet(
            &job.lobes
                .iter()
                .map(|&lobe| lobe_label(lobe, "="))
                .collect::<Vec<_>>(),
            &sheet_rows
                .into_iter()
                .map(|(m, maps)| (m.name().to_string(), maps))
                .collect::<Vec<_>>(),
        );
        let name = if job.inputs.len() == 1 {
            "contact_sheet.png".to_string()
        } else {
            format!("contact_sheet_{}.png", probe.stem)
        };
        write_png(&sheet, &staging.path(name)).map_err(|e| staging.rename_error(e))?;
    }
    let result = Report::new(rows, Vec::new());
    for (name, text) in [
        ("report.md", study_markdown(job, &result)),
        ("report.csv", result.to_csv()),
        ("report.json", result.to_json()),
    ] {
        let path = staging.path(name);
        io::write_atomic(&path, |w| {
            use std::io::Write;
            w.write_all(text.as_bytes())
                .map_err(|source| IoError::Write {
                    path: path.clone(),
                    source,
                })
        })
        .map_err(|e| staging.rename_error(e))?;
    }
    staging.commit(&["report.md", "report.csv", "report.json"])?;
    Ok(result)
}

/// Where the error images go, inside the study's folder.
const ERRORS_DIR: &str = "errors";

/// A probe as the report names it, and the stem of its image files.
struct Probe {
    name: String,
    stem: String,
}

/// The file stem of input `index`, prefixed by its position when another
/// input has the same stem (so that their images do not collide).
fn image_stem(inputs: &[PathBuf], index: usize) -> String {
    let stem = |p: &PathBuf| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let mine = stem(&inputs[index]);
    if inputs.iter().filter(|p| stem(p) == mine).count() > 1 {
        format!("{}-{mine}", index + 1)
    } else {
        mine
    }
}

/// Writes `image` as an 8-bit RGB PNG.
fn write_png(image: &Image, path: &Path) -> Result<(), IoError> {
    use image::ImageEncoder;
    let bytes: Vec<u8> = image.pixels.iter().flatten().copied().collect();
    io::write_atomic(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(
                &bytes,
                image.width as u32,
                image.height as u32,
                image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| IoError::Write {
                path: path.to_path_buf(),
                source: std::io::Error::other(e),
            })
    })
}

/// A probe and lobe's rows, and the maps of the contact sheet (the
/// accurate one first).
type StudyOutput = (Vec<Row>, Vec<(Method, EnvMap)>);

/// A lobe's parameter as the study names it: `s80` / `r0.25` in file
/// names (`sep` empty), `s=80` / `r=0.25` in labels (`sep` `=`).
fn lobe_label(lobe: Lobe, sep: &str) -> String {
    match lobe {
        Lobe::Irradiance => "irradiance".into(),
        Lobe::Phong { shininess } => format!("s{sep}{shininess}"),
        Lobe::Ggx { roughness } => format!("r{sep}{roughness}"),
    }
}

/// The rows of one probe and lobe: the accurate reference, then each
/// method against it, with their error images.
fn study_one(
    job: &StudyJob,
    input: &EnvMap,
    probe: &Probe,
    lobe: Lobe,
    staging: &Staging,
    report: &dyn JobReport,
) -> Result<StudyOutput, CompareError> {
    let probe_stem = &probe.stem;
    let probe = probe.name.as_str();
    let grid = match job.size {
        Some(n) => Grid::equirect(n),
        None => lobe.default_grid(false, input.grid()),
    };
    let (reference, accurate_seconds) =
        timed(job, input, lobe, grid, Method::Accurate, probe, report);
    let mut rows = Vec::new();
    let mut maps = vec![(Method::Accurate, reference.clone())];
    for &method in &job.methods {
        let (map, seconds) = if method == Method::Accurate {
            (reference.clone(), accurate_seconds)
        } else {
            timed(job, input, lobe, grid, method, probe, report)
        };
        let mut row = Row::new(
            format!("{probe} accurate"),
            format!("{probe} {}", method.name()),
            &compare_maps(&reference, &map),
        );
        match lobe {
            Lobe::Irradiance => row.kind = Some("irradiance".into()),
            Lobe::Phong { shininess } => {
                row.kind = Some("reflection".into());
                row.set_lobe(Some(shininess), None);
            }
            Lobe::Ggx { roughness } => {
                row.kind = Some("reflection".into());
                row.set_lobe(None, Some(roughness));
            }
        }
        row.probe = Some(probe.to_string());
        row.method = Some(method.name().to_string());
        row.seconds = Some(seconds);
        row.speedup = (seconds > 0.0).then(|| accurate_seconds / seconds);
        if method != Method::Accurate {
            let name = format!(
                "{ERRORS_DIR}/{probe_stem}_{}_{}.png",
                method.name(),
                lobe_label(lobe, "")
            );
            write_png(&error_image(&reference, &map), &staging.path(&name))
                .map_err(|e| staging.rename_error(e))?;
            row.error_image = Some(name);
            maps.push((method, map));
        }
        rows.push(row);
    }
    Ok((rows, maps))
}

/// The map of `method` and the median seconds of `job.repeat` runs.
fn timed(
    job: &StudyJob,
    input: &EnvMap,
    lobe: Lobe,
    grid: Grid,
    method: Method,
    probe: &str,
    report: &dyn JobReport,
) -> (EnvMap, f64) {
    let options = Options {
        method,
        sh: job.sh,
        ..Options::default()
    };
    let repeat = job.repeat.max(1);
    let name = format!("{probe} {} {}", method.name(), lobe_label(lobe, "="));
    report.output_started(&name, (grid.rows() * repeat) as u64);
    let mut seconds = Vec::with_capacity(repeat);
    let mut map = None;
    for _ in 0..repeat {
        let start = Instant::now();
        let filtered = prefilter(input, lobe, grid, &options, report);
        seconds.push(start.elapsed().as_secs_f64());
        map = Some(filtered.map);
    }
    report.output_finished();
    seconds.sort_by(f64::total_cmp);
    let median = if repeat % 2 == 1 {
        seconds[repeat / 2]
    } else {
        0.5 * (seconds[repeat / 2 - 1] + seconds[repeat / 2])
    };
    (map.expect("at least one run"), median)
}

/// Every file a study writes: the three reports, a contact sheet per probe
/// and an error image per probe, method (but accurate) and lobe.
fn study_files(job: &StudyJob) -> Vec<PathBuf> {
    let out = &job.out_dir;
    let mut files: Vec<PathBuf> = ["report.md", "report.csv", "report.json"]
        .iter()
        .map(|n| out.join(n))
        .collect();
    for index in 0..job.inputs.len() {
        let stem = image_stem(&job.inputs, index);
        files.push(out.join(if job.inputs.len() == 1 {
            "contact_sheet.png".to_string()
        } else {
            format!("contact_sheet_{stem}.png")
        }));
        for method in job.methods.iter().filter(|&&m| m != Method::Accurate) {
            for &lobe in &job.lobes {
                files.push(out.join(format!(
                    "{ERRORS_DIR}/{stem}_{}_{}.png",
                    method.name(),
                    lobe_label(lobe, "")
                )));
            }
        }
    }
    files
}

/// `report.md`: a header with the command and the machine, then the table.
fn study_markdown(job: &StudyJob, report: &Report) -> String {
    format!(
        "# Prefilter study\n\n\
         - command: `{}`\n\
         - machine: {} worker threads, {} {}\n\
         - seconds: median of {} run(s) of the filtering alone (no file I/O; \
         mipmap builds its pyramid and sh projects in every run); speed-up: accurate seconds / method seconds\n\
         - errors: against the accurate method (bounds tolerance {:e}), RGB pooled, \
         solid-angle weighted; max relative error with a floor of {} x the mean; \
         PSNR on Reinhard v / (1 + v)\n\
         - SH: {} bands\n\
         - lobe: {}\n\n{}",
        job.command,
        job.threads,
        std::env::consts::OS,
        std::env::consts::ARCH,
        job.repeat.max(1),
        crate::prefilter::DEFAULT_BOUNDS_TOLERANCE,
        crate::compare::MAX_REL_FLOOR,
        job.sh.bands,
        lobes_line(&job.lobes),
        report.to_study_markdown()
    )
}

/// The header's description of the study's lobes.
fn lobes_line(lobes: &[Lobe]) -> String {
    let mut names = Vec::new();
    if lobes.iter().any(|l| matches!(l, Lobe::Phong { .. })) {
        names.push("phong (normalised Phong, column s: the shininess)");
    }
    if lobes.iter().any(|l| matches!(l, Lobe::Ggx { .. })) {
        names.push(
            "ggx (split-sum GGX, column roughness: the perceptual roughness, alpha = roughness^2; \
             roughness 0 is a delta, which every method returns as the input resampled)",
        );
    }
    if lobes.iter().any(|l| matches!(l, Lobe::Irradiance)) {
        names.push("irradiance");
    }
    names.join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::{EnvMap, Grid};

    fn row(name: &str, scale: f32) -> Row {
        let y = EnvMap::constant(Grid::equirect(2), [1.0; 3]);
        let x = EnvMap::constant(Grid::equirect(2), [scale; 3]);
        Row::new("ref".into(), name.into(), &compare_maps(&y, &x))
    }

    #[test]
    fn the_worst_row_over_either_gate_is_named() {
        // a: 20 % off, b: 50 % off. With rel_rmse <= 0.1 and max_abs <= 0.4,
        // b is over both, worst by 0.5 / 0.1 = 5 against a's 0.2 / 0.1 = 2.
        let rows = [row("a", 1.2), row("b", 1.5), row("c", 1.0)];
        let gates = Gates {
            max_rel_rmse: Some(0.1),
            max_abs: Some(0.4),
        };
        let worst = check_gates(&rows, &gates).unwrap();
        assert_eq!((worst.output.as_str(), worst.metric), ("b", "rel_rmse"));
        assert_eq!(worst.count, 2);
        assert!(worst
            .to_string()
            .starts_with("over threshold: b: rel_rmse 0.5"));
        assert_eq!(check_gates(&rows, &Gates::default()), None);
        let loose = Gates {
            max_rel_rmse: Some(0.5),
            max_abs: None,
        };
        assert_eq!(check_gates(&rows, &loose), None);
    }
}
