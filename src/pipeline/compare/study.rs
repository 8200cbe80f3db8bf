//! `compare study`: every method against the accurate one, timed in
//! process, written as reports, error images and contact sheets (the
//! module rules of [`super`]).

use super::*;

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
