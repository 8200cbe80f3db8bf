//! What a study draws from its report alone: `report.md`, `report.html`
//! and `plots/<probe stem>_error.svg`, `plots/<probe stem>_time.svg` (the
//! page's plots as files, for a paper). A run, `compare study plot DIR`
//! and `compare study merge` all write them from the same function, so a
//! re-drawn page is the page the run wrote.

use super::*;
use crate::compare::{probe_plots, study_page, svg, PageProbe, StudyInfo, STUDY_REPORT_VERSION};

/// Where the plot files go, inside the study's folder.
pub(super) const PLOTS_DIR: &str = "plots";

/// The probes of `report`, in order: those its study lists, else those
/// its rows name (a version 1 report).
pub(super) fn page_probes(report: &Report) -> Vec<PageProbe> {
    let names: Vec<String> = match &report.study {
        Some(study) => study.probes.clone(),
        None => {
            let mut names: Vec<String> = Vec::new();
            for p in report.rows.iter().filter_map(|r| r.probe.as_ref()) {
                if !names.contains(p) {
                    names.push(p.clone());
                }
            }
            names
        }
    };
    let paths: Vec<PathBuf> = names.iter().map(PathBuf::from).collect();
    names
        .iter()
        .enumerate()
        .map(|(index, name)| {
            let stem = super::study::image_stem(&paths, index);
            PageProbe {
                name: name.clone(),
                contact_sheet: super::study::sheet_name(paths.len(), &stem),
                stem,
            }
        })
        .collect()
}

/// Every file drawn from `report`: relative path and text.
pub(super) fn drawn_files(report: &Report) -> Vec<(String, String)> {
    let probes = page_probes(report);
    let mut files = vec![
        ("report.md".to_string(), study_markdown(report)),
        ("report.html".to_string(), study_page(report, &probes)),
    ];
    for probe in &probes {
        let [(error, _), (time, _)] = probe_plots(report, probe);
        files.push((
            format!("{PLOTS_DIR}/{}_error.svg", probe.stem),
            svg_file(&error),
        ));
        files.push((
            format!("{PLOTS_DIR}/{}_time.svg", probe.stem),
            svg_file(&time),
        ));
    }
    files
}

/// A plot as a standalone SVG file.
fn svg_file(plot: &svg::Plot) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{}",
        svg::render(plot)
    )
}

/// Writes `text` to `path` atomically.
pub(super) fn write_text(path: &Path, text: &str) -> Result<(), IoError> {
    io::write_atomic(path, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())
            .map_err(|source| IoError::Write {
                path: path.to_path_buf(),
                source,
            })
    })
}

/// `report.md`: a header with the command and the machine, then the table.
pub(super) fn study_markdown(report: &Report) -> String {
    let Some(study) = &report.study else {
        return format!(
            "# Prefilter study\n\n\
             - re-drawn from a version 1 report.json, which records no command line, \
             machine or repeats\n\
             - errors: against the accurate method, RGB pooled, solid-angle weighted\n\n{}",
            report.to_study_markdown()
        );
    };
    let (command, machine) = match study.runs.as_slice() {
        [run] => (
            format!("- command: `{}`\n", run.command),
            format!(
                "- machine: {} worker threads, {} {}\n",
                run.machine.threads, run.machine.os, run.machine.arch
            ),
        ),
        runs => {
            let mut command = String::new();
            let mut machine = String::new();
            for run in runs {
                let shard = run
                    .shard
                    .map(|s| format!(" (shard {s})"))
                    .unwrap_or_default();
                command += &format!("- command{shard}: `{}`\n", run.command);
                machine += &format!("- machine{shard}: {}\n", run.machine);
            }
            (command, machine)
        }
    };
    format!(
        "# Prefilter study\n\n\
         {command}{machine}\
         - seconds: median of {} run(s) of the filtering alone (no file I/O; \
         mipmap builds its pyramid and sh projects in every run); speed-up: accurate seconds / method seconds\n\
         - errors: against the accurate method (bounds tolerance {:e}), RGB pooled, \
         solid-angle weighted; max relative error with a floor of {} x the mean; \
         PSNR on Reinhard v / (1 + v)\n\
         - SH: {} bands\n\
         - lobe: {}\n\n{}",
        study.repeat,
        crate::prefilter::DEFAULT_BOUNDS_TOLERANCE,
        crate::compare::MAX_REL_FLOOR,
        study.sh_bands,
        lobes_line(study),
        report.to_study_markdown()
    )
}

/// The header's description of the study's lobe.
fn lobes_line(study: &StudyInfo) -> &'static str {
    if study.is_ggx() {
        "ggx (split-sum GGX, column roughness: the perceptual roughness, alpha = roughness^2; \
         roughness 0 is a delta, which every method returns as the input resampled)"
    } else {
        "phong (normalised Phong, column s: the shininess)"
    }
}

/// Reads a study's `report.json` (version 1 or 2).
pub(super) fn read_report(path: &Path) -> Result<Report, CompareError> {
    let bad = |reason: String| CompareError::BadReport {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    match value.get("version").and_then(serde_json::Value::as_u64) {
        Some(v) if v == 1 || v == u64::from(STUDY_REPORT_VERSION) => {}
        Some(v) => return Err(bad(format!("version {v} (this build reads 1 and 2)"))),
        None => return Err(bad("no \"version\"".into())),
    }
    let report: Report =
        serde_json::from_value(value).map_err(|e| bad(format!("not a report: {e}")))?;
    if report.rows.is_empty() || report.rows.iter().any(|r| r.method.is_none()) {
        return Err(bad("not a study report (rows without a method)".into()));
    }
    Ok(report)
}

/// `compare study plot DIR`: re-draws `report.md`, `report.html` and the
/// plot files of `dir` from its `report.json`, running nothing; the other
/// files are left as they are. A partial report (a shard) is refused:
/// merge the shards first.
pub fn replot(dir: &Path) -> Result<Report, CompareError> {
    let path = dir.join("report.json");
    let report = read_report(&path)?;
    if let Some(shard) = report.study.as_ref().and_then(|s| s.shard) {
        return Err(CompareError::BadReport {
            path,
            reason: format!(
                "a partial report (shard {shard}): merge the shards first (compare study merge)"
            ),
        });
    }
    let staging = Staging::new(dir, "compare").map_err(|source| CompareError::OutDir {
        path: dir.to_path_buf(),
        source,
    })?;
    staging.folder(PLOTS_DIR)?;
    for (name, text) in drawn_files(&report) {
        write_text(&staging.path(&name), &text).map_err(|e| staging.rename_error(e))?;
    }
    staging.commit(&["report.md", "report.html"])?;
    Ok(report)
}
