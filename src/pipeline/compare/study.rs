//! `compare study`: every method against the accurate one, timed in
//! process, written as reports, error images, contact sheets and the
//! report page (the module rules of [`super`]); with `shard`, only that
//! shard's cases, as a partial report for `compare study merge`
//! ([`super::shard`]).

use super::pages::{drawn_files, write_text, PLOTS_DIR};
use super::shard::{case_costs, lobe_kind, lobe_parameter, output_grid, shard_cases, study_hash};
use super::*;
use crate::compare::{
    contact_sheet_of_cells, sheet_cells, Case, Run, Shard, StudyInfo, STUDY_REPORT_VERSION,
};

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
    /// Run only this shard's cases and write a partial report.
    pub shard: Option<Shard>,
}

/// Runs the study and writes its reports; returns the report.
///
/// Every probe is read and checked before any work, and everything is
/// written into a staging folder that is moved into place only once the
/// last report is written (the reports last), so a study that fails leaves
/// its output folder as it was.
///
/// A whole study writes `report.json`, `report.md`, `report.csv`,
/// `report.html`, `plots/`, `errors/` and the contact sheets. A shard
/// writes `report.json` (partial), `errors/` for its cases and, in
/// `cells/`, its cases' contact sheet cells (`<probe stem>_<method>_s80.png`,
/// accurate included) from which the merge lays out the sheets.
pub fn run_study(job: &StudyJob, report: &dyn JobReport) -> Result<Report, CompareError> {
    refuse_overwrite(study_files(job).iter().map(PathBuf::as_path), &job.inputs)?;
    let inputs = job
        .inputs
        .iter()
        .map(|path| {
            let input = io::read_map(path, &ReadOptions::default())?;
            match crate::pipeline::non_finite(&input) {
                Some((count, first)) => Err(CompareError::NonFinite {
                    path: path.clone(),
                    count,
                    first,
                }),
                None => Ok(input),
            }
        })
        .collect::<Result<Vec<EnvMap>, CompareError>>()?;
    let hash = study_hash(job)?;
    let cases: Vec<Case> = match job.shard {
        Some(shard) => {
            let grids: Vec<Grid> = inputs.iter().map(EnvMap::grid).collect();
            shard_cases(&case_costs(job, &grids), job.lobes.len(), shard)
        }
        None => all_cases(job.inputs.len(), job.lobes.len()),
    };
    let staging = Staging::new(&job.out_dir, "compare").map_err(|source| CompareError::OutDir {
        path: job.out_dir.clone(),
        source,
    })?;
    staging.folder(ERRORS_DIR)?;
    if job.shard.is_some() {
        staging.folder(CELLS_DIR)?;
    } else {
        staging.folder(PLOTS_DIR)?;
    }
    let probes: Vec<Probe> = (0..job.inputs.len())
        .map(|index| Probe {
            name: job.inputs[index].display().to_string(),
            stem: image_stem(&job.inputs, index),
        })
        .collect();
    let mut rows = Vec::new();
    // Per probe, per method (accurate first), the cell of each lobe.
    let mut sheets: Vec<SheetRows> = vec![Vec::new(); probes.len()];
    for case in &cases {
        let probe = &probes[case.probe];
        let lobe = job.lobes[case.parameter];
        let (new_rows, maps) = study_one(job, &inputs[case.probe], probe, lobe, &staging, report)?;
        rows.extend(new_rows);
        let cells = sheet_cells(&maps.iter().map(|(_, m)| m.clone()).collect::<Vec<_>>());
        for ((method, _), cell) in maps.iter().zip(cells) {
            if job.shard.is_some() {
                let name = cell_name(&probe.stem, *method, lobe);
                write_png(&cell, &staging.path(&name)).map_err(|e| staging.rename_error(e))?;
            }
            let sheet = &mut sheets[case.probe];
            let row = match sheet.iter().position(|(m, _)| m == method.name()) {
                Some(i) => i,
                None => {
                    sheet.push((method.name().to_string(), vec![None; job.lobes.len()]));
                    sheet.len() - 1
                }
            };
            sheet[row].1[case.parameter] = Some(cell);
        }
    }
    let mut result = Report::new(rows, Vec::new());
    result.version = STUDY_REPORT_VERSION;
    result.study = Some(StudyInfo {
        tool_version: env!("CARGO_PKG_VERSION").into(),
        hash,
        probes: probes.iter().map(|p| p.name.clone()).collect(),
        methods: job.methods.iter().map(|m| m.name().to_string()).collect(),
        lobe: lobe_kind(&job.lobes).into(),
        parameters: job.lobes.iter().map(|&l| lobe_parameter(l)).collect(),
        size: job.size,
        sh_bands: job.sh.bands,
        repeat: job.repeat.max(1),
        shard: job.shard,
        cases: if job.shard.is_some() {
            cases.clone()
        } else {
            Vec::new()
        },
        runs: vec![Run {
            shard: job.shard,
            command: job.command.clone(),
            machine: super::machine::this_machine(job.threads),
        }],
    });
    if job.shard.is_some() {
        write_text(&staging.path("report.json"), &result.to_json())
            .map_err(|e| staging.rename_error(e))?;
        staging.commit(&["report.json"])?;
        return Ok(result);
    }
    let columns = lobe_columns(&job.lobes);
    for (probe, sheet) in probes.iter().zip(&sheets) {
        let image = contact_sheet_of_cells(&columns, sheet);
        let name = sheet_name(probes.len(), &probe.stem);
        write_png(&image, &staging.path(name)).map_err(|e| staging.rename_error(e))?;
    }
    write_whole(&staging, &result)?;
    staging.commit(&LAST)?;
    Ok(result)
}

/// The files a whole study's folder gets last, in this order: a folder
/// whose `report.json` is new has all the others.
pub(super) const LAST: [&str; 4] = ["report.html", "report.md", "report.csv", "report.json"];

/// Writes a whole study's reports into `staging`: report.csv,
/// report.json and everything drawn from the report.
pub(super) fn write_whole(staging: &Staging, result: &Report) -> Result<(), CompareError> {
    let mut files = drawn_files(result);
    files.push(("report.csv".into(), result.to_csv()));
    files.push(("report.json".into(), result.to_json()));
    for (name, text) in files {
        write_text(&staging.path(&name), &text).map_err(|e| staging.rename_error(e))?;
    }
    Ok(())
}

/// A probe's contact sheet rows: method name and a cell per lobe.
pub(super) type SheetRows = Vec<(String, Vec<Option<Image>>)>;

/// Every case of a study of `probes` probes and `parameters` lobes, in
/// study order.
pub(super) fn all_cases(probes: usize, parameters: usize) -> Vec<Case> {
    (0..probes)
        .flat_map(|probe| (0..parameters).map(move |parameter| Case { probe, parameter }))
        .collect()
}

/// The contact sheet's column titles.
pub(super) fn lobe_columns(lobes: &[Lobe]) -> Vec<String> {
    lobes.iter().map(|&lobe| lobe_label(lobe, "=")).collect()
}

/// Where a shard's contact sheet cells go, inside its folder.
pub(super) const CELLS_DIR: &str = "cells";

/// A contact sheet cell's file, relative to a shard's folder.
pub(super) fn cell_name(stem: &str, method: Method, lobe: Lobe) -> String {
    format!(
        "{CELLS_DIR}/{stem}_{}_{}.png",
        method.name(),
        lobe_label(lobe, "")
    )
}

/// The contact sheet of the probe of stem `stem`, one of `probes`.
pub(super) fn sheet_name(probes: usize, stem: &str) -> String {
    if probes == 1 {
        "contact_sheet.png".to_string()
    } else {
        format!("contact_sheet_{stem}.png")
    }
}

/// Where the error images go, inside the study's folder.
pub(super) const ERRORS_DIR: &str = "errors";

/// A probe as the report names it, and the stem of its image files.
struct Probe {
    name: String,
    stem: String,
}

/// The file stem of input `index`, prefixed by its position when another
/// input has the same stem (so that their images do not collide).
pub(super) fn image_stem(inputs: &[PathBuf], index: usize) -> String {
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
pub(super) fn write_png(image: &Image, path: &Path) -> Result<(), IoError> {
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
pub(super) fn lobe_label(lobe: Lobe, sep: &str) -> String {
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
    let grid = output_grid(job, lobe, input.grid());
    let (reference, accurate_seconds, accurate_runs) =
        timed(job, input, lobe, grid, Method::Accurate, probe, report);
    let mut rows = Vec::new();
    let mut maps = vec![(Method::Accurate, reference.clone())];
    for &method in &job.methods {
        let (map, seconds, runs) = if method == Method::Accurate {
            (reference.clone(), accurate_seconds, accurate_runs.clone())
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
        row.seconds_runs = Some(runs);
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

/// The map of `method`, the median seconds of `job.repeat` runs and
/// each run's seconds in the order they ran.
fn timed(
    job: &StudyJob,
    input: &EnvMap,
    lobe: Lobe,
    grid: Grid,
    method: Method,
    probe: &str,
    report: &dyn JobReport,
) -> (EnvMap, f64, Vec<f64>) {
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
    let runs = seconds.clone();
    seconds.sort_by(f64::total_cmp);
    let median = if repeat % 2 == 1 {
        seconds[repeat / 2]
    } else {
        0.5 * (seconds[repeat / 2 - 1] + seconds[repeat / 2])
    };
    (map.expect("at least one run"), median, runs)
}

/// Every file a study writes: the reports, the plots, a contact sheet
/// per probe and an error image per probe, method (but accurate) and
/// lobe; a shard may write any case's error image and cell, and its
/// report.json.
fn study_files(job: &StudyJob) -> Vec<PathBuf> {
    let out = &job.out_dir;
    let mut files: Vec<PathBuf> = LAST.iter().map(|n| out.join(n)).collect();
    for index in 0..job.inputs.len() {
        let stem = image_stem(&job.inputs, index);
        files.push(out.join(sheet_name(job.inputs.len(), &stem)));
        files.push(out.join(format!("{PLOTS_DIR}/{stem}_error.svg")));
        files.push(out.join(format!("{PLOTS_DIR}/{stem}_time.svg")));
        for &lobe in &job.lobes {
            files.push(out.join(cell_name(&stem, Method::Accurate, lobe)));
        }
        for &method in job.methods.iter().filter(|&&m| m != Method::Accurate) {
            for &lobe in &job.lobes {
                files.push(out.join(format!(
                    "{ERRORS_DIR}/{stem}_{}_{}.png",
                    method.name(),
                    lobe_label(lobe, "")
                )));
                files.push(out.join(cell_name(&stem, method, lobe)));
            }
        }
    }
    files
}
