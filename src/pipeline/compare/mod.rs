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
//!   for several), the report page `report.html` and its plots in
//!   `plots/` ([`crate::compare::study_page`]); `report.json` is version 2
//!   ([`crate::compare::StudyInfo`]).
//! - [`replot`]: `compare study plot DIR`, the page, `report.md` and the
//!   plots re-drawn from `report.json` (version 1 or 2).
//! - With a shard, [`run_study`] runs that shard's cases only
//!   (`shard.rs`: the split and the study hash) and [`merge_study`] puts
//!   the shards together (`merge.rs`).

mod gates;
mod machine;
mod merge;
mod pages;
mod shard;
mod study;

pub use gates::{check_gates, Exceeded, Gates};
pub use merge::{merge_study, MergeError, Merged};
pub use pages::replot;
pub use study::{run_study, StudyJob};

use crate::compare::{compare_maps, error_image, Image, Report, Row, Unmatched};
use crate::envmap::{EnvMap, Grid};
use crate::io::{self, ChainLevel, IoError, Manifest, ManifestOutput, ReadOptions};
use crate::pipeline::staging::{refuse_overwrite, Overwrite, Staging};
use crate::pipeline::JobReport;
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
    #[error("{}: {} NaN or infinite (the first at {first})", path.display(), crate::pipeline::texels(*count, ["is", "are"]))]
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
    /// A study report that cannot be read or is not a study's.
    #[error("{}: {reason}", path.display())]
    BadReport {
        /// The report.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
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
                        row.kind = Some(out.kind.to_string());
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
                row.kind = Some(out.kind.to_string());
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
        kind: out.kind.to_string(),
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
    let Some(layout) = out.layout.map() else {
        return Err(CompareError::BadLayout {
            path: dir.join("manifest.json"),
            output: out.path.clone(),
            layout: out.layout.to_string(),
        });
    };
    let options = ReadOptions {
        layout: Some(layout),
        ..ReadOptions::default()
    };
    Ok(io::read_map(&dir.join(&out.path), &options)?)
}
