//! `compare study merge DIR... -o DIR`: partial reports of one study's
//! shards into the study, as one run would have written it: report.json,
//! report.md, report.csv, report.html, the plots, the error images (copied)
//! and the contact sheets (laid out from the shards' cells).
//!
//! Refused, with a one-line error naming the folder: a folder with no
//! partial report (a whole study, a version 1 report, no report.json);
//! partial reports of different studies (their study hashes differ) or
//! of different shard counts; a shard given twice; a missing shard; a
//! case that no shard or two shards ran. Shards measured on different
//! machines are merged with a warning (in the report's `warnings` and on
//! stderr): their times do not compare across shards, the speed-ups within
//! a case still do.

use super::pages::read_report;
use super::study::{
    lobe_columns, sheet_name, write_png, write_whole, SheetRows, CELLS_DIR, ERRORS_DIR, LAST,
};
use super::*;
use crate::compare::{Case, Shard, StudyInfo};

/// Why shards do not merge. Every message is one line naming a folder.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// No folders given (a usage error).
    #[error("give the shards' folders")]
    NoShards,
    /// A folder whose report is not a partial one.
    #[error("{}: not a partial report of compare study --shard ({reason})", dir.display())]
    NotPartial {
        /// The folder.
        dir: PathBuf,
        /// What it holds instead.
        reason: String,
    },
    /// Two shards of different studies.
    #[error("{}: a shard of another study than {} (study hash {} against {})", dir.display(), first.display(), short(hash), short(first_hash))]
    OtherStudy {
        /// The folder.
        dir: PathBuf,
        /// The first folder.
        first: PathBuf,
        /// Its hash.
        hash: String,
        /// The first folder's hash.
        first_hash: String,
    },
    /// Two shards of different shard counts.
    #[error("{}: shard {shard}, but {} is one of {count}", dir.display(), first.display())]
    OtherCount {
        /// The folder.
        dir: PathBuf,
        /// Its shard.
        shard: Shard,
        /// The first folder.
        first: PathBuf,
        /// The first folder's count.
        count: usize,
    },
    /// One shard given twice.
    #[error("{}: shard {shard} again (also in {})", dir.display(), other.display())]
    Duplicate {
        /// The second folder.
        dir: PathBuf,
        /// The shard.
        shard: Shard,
        /// The first folder with it.
        other: PathBuf,
    },
    /// A shard not given.
    #[error("shard {shard} is missing (the folders given hold shards {given})")]
    Missing {
        /// The shard.
        shard: Shard,
        /// The shards given, `1, 2`.
        given: String,
    },
    /// A case that two shards ran, or none.
    #[error("{}: case {case} {problem}", dir.display())]
    Case {
        /// The folder concerned.
        dir: PathBuf,
        /// The probe and lobe parameter.
        case: String,
        /// `"also in <dir>"` or `"in no shard"`.
        problem: String,
    },
    /// A partial report whose rows are not its cases' rows.
    #[error("{}: {reason}", path.display())]
    Inconsistent {
        /// The report.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Reading a report, or an image, or writing the study.
    #[error(transparent)]
    Compare(#[from] CompareError),
    /// An output would replace a shard's file (a usage error).
    #[error(transparent)]
    Overwrite(#[from] Overwrite),
}

impl From<IoError> for MergeError {
    fn from(e: IoError) -> MergeError {
        MergeError::Compare(CompareError::Io(e))
    }
}

/// A hash's first 12 hex digits, for messages.
fn short(hash: &str) -> &str {
    &hash[..hash.len().min(12)]
}

/// What a merge did.
#[derive(Clone, Debug)]
pub struct Merged {
    /// The study's report, as written.
    pub report: Report,
}

/// Merges the partial reports in `dirs` into `out_dir` (the module's
/// rules).
pub fn merge_study(dirs: &[PathBuf], out_dir: &Path) -> Result<Merged, MergeError> {
    if dirs.is_empty() {
        return Err(MergeError::NoShards);
    }
    let mut parts: Vec<(PathBuf, Report, StudyInfo, Shard)> = Vec::new();
    for dir in dirs {
        let path = dir.join("report.json");
        let report = read_report(&path)?;
        let not_partial = |reason: &str| MergeError::NotPartial {
            dir: dir.clone(),
            reason: reason.into(),
        };
        let study = report
            .study
            .clone()
            .ok_or_else(|| not_partial("a version 1 report, which has no study hash"))?;
        let shard = study.shard.ok_or_else(|| not_partial("a whole study"))?;
        parts.push((dir.clone(), report, study, shard));
    }
    let (first_dir, first_study) = (parts[0].0.clone(), parts[0].2.clone());
    for (dir, _, study, shard) in &parts {
        if study.hash != first_study.hash {
            return Err(MergeError::OtherStudy {
                dir: dir.clone(),
                first: first_dir.clone(),
                hash: study.hash.clone(),
                first_hash: first_study.hash.clone(),
            });
        }
        let count = first_study.shard.expect("partial").count;
        if shard.count != count {
            return Err(MergeError::OtherCount {
                dir: dir.clone(),
                shard: *shard,
                first: first_dir.clone(),
                count,
            });
        }
    }
    let count = parts[0].3.count;
    let mut by_index: Vec<Option<usize>> = vec![None; count];
    for (n, (dir, _, _, shard)) in parts.iter().enumerate() {
        let slot = &mut by_index[shard.index - 1];
        if let Some(other) = slot {
            return Err(MergeError::Duplicate {
                dir: dir.clone(),
                shard: *shard,
                other: parts[*other].0.clone(),
            });
        }
        *slot = Some(n);
    }
    if let Some(missing) = by_index.iter().position(Option::is_none) {
        let mut given: Vec<usize> = parts.iter().map(|p| p.3.index).collect();
        given.sort_unstable();
        return Err(MergeError::Missing {
            shard: Shard {
                index: missing + 1,
                count,
            },
            given: given
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    // Shards in order from here on.
    let parts: Vec<&(PathBuf, Report, StudyInfo, Shard)> = by_index
        .iter()
        .map(|n| &parts[n.expect("checked")])
        .collect();

    // Each case's rows, from the one shard that ran it.
    let (probes, parameters) = (first_study.probes.len(), first_study.parameters.len());
    let per_case = first_study.methods.len();
    let case_label = |c: &Case| {
        let p = if first_study.is_ggx() { "r" } else { "s" };
        match (
            first_study.probes.get(c.probe),
            first_study.parameters.get(c.parameter),
        ) {
            (Some(probe), Some(v)) => format!("{probe} {p}={v}"),
            _ => format!("(probe {}, parameter {})", c.probe, c.parameter),
        }
    };
    let mut owner: Vec<Option<(usize, usize)>> = vec![None; probes * parameters];
    for (k, (dir, report, study, _)) in parts.iter().enumerate() {
        let path = dir.join("report.json");
        if report.rows.len() != study.cases.len() * per_case {
            return Err(MergeError::Inconsistent {
                path,
                reason: format!(
                    "{} rows for {} cases of {per_case} methods",
                    report.rows.len(),
                    study.cases.len()
                ),
            });
        }
        for (i, case) in study.cases.iter().enumerate() {
            if case.probe >= probes || case.parameter >= parameters {
                return Err(MergeError::Inconsistent {
                    path,
                    reason: format!("case {} is not in the study", case_label(case)),
                });
            }
            let slot = &mut owner[case.probe * parameters + case.parameter];
            if let Some((other, _)) = slot {
                return Err(MergeError::Case {
                    dir: dir.clone(),
                    case: case_label(case),
                    problem: format!("also in {}", parts[*other].0.display()),
                });
            }
            *slot = Some((k, i));
        }
    }
    let mut rows = Vec::new();
    for (c, slot) in owner.iter().enumerate() {
        let case = Case {
            probe: c / parameters,
            parameter: c % parameters,
        };
        let Some((k, i)) = slot else {
            return Err(MergeError::Case {
                dir: first_dir.clone(),
                case: case_label(&case),
                problem: "in no shard".into(),
            });
        };
        rows.extend_from_slice(&parts[*k].1.rows[i * per_case..(i + 1) * per_case]);
    }

    let mut study = first_study.clone();
    study.shard = None;
    study.cases = Vec::new();
    study.runs = parts.iter().flat_map(|p| p.2.runs.clone()).collect();
    let mut report = Report::new(rows, Vec::new());
    report.version = parts[0].1.version;
    let machines: Vec<&crate::compare::Machine> = study.runs.iter().map(|r| &r.machine).collect();
    if machines.iter().any(|m| *m != machines[0]) {
        let list: Vec<String> = study
            .runs
            .iter()
            .map(|r| {
                let shard = r.shard.map(|s| s.to_string()).unwrap_or_default();
                format!("shard {shard}: {}", r.machine)
            })
            .collect();
        report.warnings.push(format!(
            "the shards ran on different machines ({}): their times do not compare across \
             shards; the speed-ups within a case still do",
            list.join("; ")
        ));
    }
    report.study = Some(study.clone());

    write_merged(&parts, &report, &study, out_dir)?;
    Ok(Merged { report })
}

/// Writes the merged study into `out_dir`, all or nothing.
fn write_merged(
    parts: &[&(PathBuf, Report, StudyInfo, Shard)],
    report: &Report,
    study: &StudyInfo,
    out_dir: &Path,
) -> Result<(), MergeError> {
    let inputs: Vec<PathBuf> = parts.iter().map(|p| p.0.join("report.json")).collect();
    let outputs: Vec<PathBuf> = LAST.iter().map(|n| out_dir.join(n)).collect();
    refuse_overwrite(outputs.iter().map(PathBuf::as_path), &inputs)?;
    let staging = Staging::new(out_dir, "compare").map_err(|source| CompareError::OutDir {
        path: out_dir.to_path_buf(),
        source,
    })?;
    staging.folder(ERRORS_DIR)?;
    staging.folder(super::pages::PLOTS_DIR)?;
    // Error images: copied from the shard that made them.
    for (dir, part, _, _) in parts {
        for image in part.rows.iter().filter_map(|r| r.error_image.as_ref()) {
            let from = dir.join(image);
            let bytes = std::fs::read(&from).map_err(|source| IoError::Read {
                path: from.clone(),
                source,
            })?;
            let to = staging.path(image);
            io::write_atomic(&to, |w| {
                use std::io::Write;
                w.write_all(&bytes).map_err(|source| IoError::Write {
                    path: to.clone(),
                    source,
                })
            })
            .map_err(|e| staging.rename_error(e))?;
        }
    }
    // Contact sheets: rows accurate then the other methods, a cell per
    // parameter, read from the shard that ran the case.
    let paths: Vec<PathBuf> = study.probes.iter().map(PathBuf::from).collect();
    let lobes: Vec<Lobe> = study
        .parameters
        .iter()
        .map(|&v| {
            if study.is_ggx() {
                Lobe::Ggx { roughness: v }
            } else {
                Lobe::Phong { shininess: v }
            }
        })
        .collect();
    let mut sheet_methods = vec!["accurate".to_string()];
    sheet_methods.extend(study.methods.iter().filter(|m| *m != "accurate").cloned());
    for p in 0..paths.len() {
        let stem = super::study::image_stem(&paths, p);
        let mut sheet: SheetRows = Vec::new();
        for method in &sheet_methods {
            let mut cells = Vec::new();
            for (j, &lobe) in lobes.iter().enumerate() {
                let (dir, _, _, _) = parts
                    .iter()
                    .find(|part| {
                        part.2.cases.contains(&Case {
                            probe: p,
                            parameter: j,
                        })
                    })
                    .expect("every case has a shard");
                let name = format!(
                    "{CELLS_DIR}/{stem}_{method}_{}.png",
                    super::study::lobe_label(lobe, "")
                );
                cells.push(Some(read_cell(&dir.join(name))?));
            }
            sheet.push((method.clone(), cells));
        }
        let image = crate::compare::contact_sheet_of_cells(&lobe_columns(&lobes), &sheet);
        let name = sheet_name(paths.len(), &stem);
        write_png(&image, &staging.path(name)).map_err(|e| staging.rename_error(e))?;
    }
    write_whole(&staging, report)?;
    staging.commit(&LAST)?;
    Ok(())
}

/// A contact sheet cell a shard wrote.
fn read_cell(path: &Path) -> Result<Image, MergeError> {
    let image = image::open(path)
        .map_err(|e| IoError::decode(path, format!("not a contact sheet cell: {e}")))?
        .to_rgb8();
    Ok(Image {
        width: image.width() as usize,
        height: image.height() as usize,
        pixels: image.pixels().map(|p| p.0).collect(),
    })
}
