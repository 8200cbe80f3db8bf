//! `render`: a mesh lit by prefiltered maps, composited with its shadow
//! into a photograph (see the README and `render --help`).

mod cli;

use clap::parser::ValueSource;
use clap::{ArgGroup, CommandFactory, FromArgMatches, Parser, ValueEnum};
use glam::{DVec3, Vec3};
use lightprobe::mesh::{Placement, Transform};
use lightprobe::pipeline::{rgb, run_render, JobReport, MapSource, RenderError, RenderJob};
use lightprobe::render::{Camera, Material, Samples, ToneMap};
use std::path::PathBuf;
use std::process::ExitCode;

/// Largest image side accepted.
const MAX_SIDE: usize = lightprobe::render::raster::MAX_SIDE;

/// Render a mesh lit by prefiltered maps (k_e + k_d I(n) + k_s R_s(r)) over
/// a photograph, with ambient occlusion and its shadow on the ground, to a
/// PNG and optionally a linear EXR.
// No bare `about`: it would show the crate's description instead of this.
#[derive(Parser, Debug)]
#[command(version, long_about = None)]
#[command(group(ArgGroup::new("lighting").required(true).args(["maps", "irradiance"])))]
struct Args {
    /// The mesh: .obj, .ply (ASCII or binary), .gltf or .glb.
    #[arg(long, value_name = "FILE")]
    mesh: PathBuf,

    /// A prefilter output folder: its manifest gives the irradiance map and
    /// the reflection map of --shininess (or the two nearest, blended in
    /// log s).
    #[arg(long, value_name = "PREFILTER_DIR", conflicts_with_all = ["irradiance", "reflection"])]
    maps: Option<PathBuf>,

    /// The irradiance map (with --reflection, instead of --maps).
    #[arg(long, value_name = "FILE", requires = "reflection")]
    irradiance: Option<PathBuf>,

    /// The reflection map (with --irradiance).
    #[arg(long, value_name = "FILE", requires = "irradiance")]
    reflection: Option<PathBuf>,

    /// The radiance map the maps were made from, for the shadow [default:
    /// with --maps, the manifest's input, as typed from the working
    /// directory, then from the manifest's folder; with --irradiance and
    /// --reflection, the reflection map stands in (softer shadows)].
    #[arg(long, value_name = "PROBE")]
    env: Option<PathBuf>,

    /// The photograph to render over (.png, .jpg, .exr, .hdr).
    #[arg(long, value_name = "IMAGE")]
    background: PathBuf,

    /// The PNG to write (sRGB, 8-bit).
    #[arg(short = 'o', long = "output", value_name = "OUT.png")]
    output: PathBuf,

    /// Also write the composite in linear light (before the tone map).
    #[arg(long, value_name = "OUT.exr")]
    exr: Option<PathBuf>,

    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,

    /// Camera position x,y,z.
    #[arg(long, value_name = "X,Y,Z", default_value = "0,1,3", value_parser = parse_vec3, allow_hyphen_values = true)]
    eye: DVec3,

    /// Point the camera looks at.
    #[arg(long, value_name = "X,Y,Z", default_value = "0,0,0", value_parser = parse_vec3, allow_hyphen_values = true)]
    target: DVec3,

    /// Camera up vector.
    #[arg(long, value_name = "X,Y,Z", default_value = "0,1,0", value_parser = parse_vec3, allow_hyphen_values = true)]
    up: DVec3,

    /// Vertical field of view in degrees, in (0, 180).
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 40.0,
        allow_hyphen_values = true
    )]
    fov_deg: f64,

    /// Image width [default: the background's; with --height alone, its aspect].
    #[arg(long, value_name = "W", value_parser = parse_side)]
    width: Option<usize>,

    /// Image height [default: the background's; with --width alone, its aspect].
    #[arg(long, value_name = "H", value_parser = parse_side)]
    height: Option<usize>,

    /// Uniform scale of the mesh, > 0 (applied first).
    #[arg(long, value_name = "K", default_value_t = 1.0, value_parser = parse_scale, conflicts_with = "fit", allow_hyphen_values = true)]
    scale: f64,

    /// Rotation in degrees about x, then y, then z (after the scale).
    #[arg(long, value_name = "X,Y,Z", default_value = "0,0,0", value_parser = parse_vec3, allow_hyphen_values = true)]
    rotate_deg: DVec3,

    /// Translation (applied last).
    #[arg(long, value_name = "X,Y,Z", default_value = "0,0,0", value_parser = parse_vec3, conflicts_with = "fit", allow_hyphen_values = true)]
    translate: DVec3,

    /// Instead of --scale and --translate: scale to a bounding sphere of
    /// radius 1, rotate, and stand the bottom centre of the box on --target.
    #[arg(long)]
    fit: bool,

    /// Diffuse albedo r,g,b (or one grey value).
    #[arg(long, value_name = "R,G,B", default_value = "0.8,0.8,0.8", value_parser = parse_rgb, allow_hyphen_values = true)]
    kd: Rgb3,

    /// Specular weight r,g,b (or one grey value).
    #[arg(long, value_name = "R,G,B", default_value = "0.2,0.2,0.2", value_parser = parse_rgb, allow_hyphen_values = true)]
    ks: Rgb3,

    /// Emission r,g,b (or one grey value).
    #[arg(long, value_name = "R,G,B", default_value = "0", value_parser = parse_rgb, allow_hyphen_values = true)]
    ke: Rgb3,

    /// Phong shininess, > 0: picks the reflection map from --maps.
    #[arg(long, value_name = "S", default_value_t = 80.0, value_parser = parse_shininess, allow_hyphen_values = true)]
    shininess: f64,

    /// Turn the environment (maps and --env) by this many degrees
    /// counter-clockwise seen from +Y.
    #[arg(long, value_name = "DEG", default_value_t = 0.0, value_parser = parse_finite, allow_hyphen_values = true)]
    env_rotate_deg: f64,

    /// Samples per pixel (a stratified grid of 1, 2x2 or 4x4).
    #[arg(long, value_name = "N", default_value = "4", value_parser = parse_samples)]
    samples: Samples,

    /// The object's shadow on the ground (differential rendering).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    shadow: Switch,

    /// Ambient occlusion (baked per vertex; darkens the diffuse term).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    ao: Switch,

    /// Height of the ground plane [default: the placed mesh's lowest point].
    #[arg(long, value_name = "Y", value_parser = parse_finite, allow_hyphen_values = true)]
    ground_y: Option<f64>,

    /// Ambient-occlusion rays per vertex.
    #[arg(long, value_name = "N", default_value_t = 32, value_parser = clap::value_parser!(u32).range(1..=65536))]
    ao_rays: u32,

    /// Occluders further than D do not darken [default: the mesh's bounding radius].
    #[arg(long, value_name = "D", value_parser = parse_positive, allow_hyphen_values = true)]
    ao_distance: Option<f64>,

    /// Environment directions per ground pixel for the shadow.
    #[arg(long, value_name = "N", default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=65536))]
    shadow_samples: u32,

    /// The object's exposure in stops (the photograph is never changed).
    #[arg(long, value_name = "EV", default_value_t = 0.0, value_parser = parse_finite, allow_hyphen_values = true)]
    exposure: f64,

    /// The object's tone map for the PNG.
    #[arg(long, value_enum, default_value_t = ToneArg::None)]
    tonemap: ToneArg,

    /// Worker threads [default: one per core]. Output bytes do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,

    /// No progress bars, notes or summary line (errors still print).
    #[arg(short, long)]
    quiet: bool,
}

type Rgb3 = [f32; 3];

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Switch {
    On,
    Off,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ToneArg {
    None,
    Reinhard,
    Aces,
}

fn numbers(text: &str) -> Result<Vec<f64>, String> {
    text.split(',')
        .map(|p| {
            let p = p.trim();
            match p.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(format!("{p:?} is not a finite number")),
                Err(_) => Err(format!("{p:?} is not a number")),
            }
        })
        .collect()
}

fn parse_vec3(text: &str) -> Result<DVec3, String> {
    match numbers(text)?[..] {
        [x, y, z] => Ok(DVec3::new(x, y, z)),
        _ => Err(format!("{text:?} is not three numbers x,y,z")),
    }
}

fn parse_rgb(text: &str) -> Result<Rgb3, String> {
    let v: Vec<f32> = numbers(text)?.into_iter().map(|x| x as f32).collect();
    rgb(&v).ok_or_else(|| format!("{text:?} is not r,g,b or one grey value"))
}

fn parse_finite(text: &str) -> Result<f64, String> {
    match numbers(text)?[..] {
        [v] => Ok(v),
        _ => Err(format!("{text:?} is not one number")),
    }
}

fn parse_positive(text: &str) -> Result<f64, String> {
    let v = parse_finite(text)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{text} is not above 0"))
    }
}

fn parse_scale(text: &str) -> Result<f64, String> {
    parse_positive(text)
}

fn parse_shininess(text: &str) -> Result<f64, String> {
    parse_positive(text)
}

fn parse_side(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (1..=MAX_SIDE).contains(&n) => Ok(n),
        _ => Err(format!("{text:?} is not a size from 1 to {MAX_SIDE}")),
    }
}

fn parse_samples(text: &str) -> Result<Samples, String> {
    match text {
        "1" => Ok(Samples::One),
        "4" => Ok(Samples::Four),
        "16" => Ok(Samples::Sixteen),
        _ => Err(format!("{text:?} is not 1, 4 or 16")),
    }
}

fn usage(message: &str) -> clap::Error {
    clap::Error::raw(
        clap::error::ErrorKind::ArgumentConflict,
        format!("{message}\n"),
    )
}

/// Second level of checking: what clap cannot express, then the job.
fn job_from(args: Args) -> Result<RenderJob, clap::Error> {
    if let Err(e) = Camera::look_at(args.eye, args.target, args.up, args.fov_deg, 1, 1) {
        return Err(usage(&format!("--eye, --target, --up, --fov-deg: {e}")));
    }
    let ext = |p: &PathBuf| {
        p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
    };
    if ext(&args.output).as_deref() != Some("png") {
        return Err(usage("-o: the output must be a .png file"));
    }
    if let Some(exr) = &args.exr {
        if ext(exr).as_deref() != Some("exr") {
            return Err(usage("--exr: the file must end in .exr"));
        }
        if exr == &args.output {
            return Err(usage("--exr and -o name the same file"));
        }
    }
    let maps = match (args.maps, args.irradiance, args.reflection) {
        (Some(dir), _, _) => MapSource::Folder(dir),
        (None, Some(irradiance), Some(reflection)) => MapSource::Files {
            irradiance,
            reflection,
        },
        _ => return Err(usage("give --maps DIR, or --irradiance and --reflection")),
    };
    let rotate = args.rotate_deg.as_vec3();
    let placement = if args.fit {
        Placement::Fit {
            rotate_deg: rotate,
            target: args.target.as_vec3(),
        }
    } else {
        Placement::Transform(Transform {
            scale: args.scale as f32,
            rotate_deg: rotate,
            translate: Vec3::new(
                args.translate.x as f32,
                args.translate.y as f32,
                args.translate.z as f32,
            ),
        })
    };
    Ok(RenderJob {
        mesh: args.mesh,
        maps,
        env: args.env,
        background: args.background,
        png: args.output,
        exr: args.exr,
        eye: args.eye,
        target: args.target,
        up: args.up,
        fov_deg: args.fov_deg,
        width: args.width,
        height: args.height,
        placement,
        material: Material {
            ke: args.ke,
            kd: args.kd,
            ks: args.ks,
        },
        shininess: args.shininess,
        env_rotate_deg: args.env_rotate_deg,
        samples: args.samples,
        ao_rays: (args.ao == Switch::On).then_some(args.ao_rays),
        ao_distance: args.ao_distance.map(|d| d as f32),
        shadow_samples: (args.shadow == Switch::On).then_some(args.shadow_samples),
        ground_y: args.ground_y,
        exposure_ev: args.exposure as f32,
        tonemap: match args.tonemap {
            ToneArg::None => ToneMap::None,
            ToneArg::Reinhard => ToneMap::Reinhard,
            ToneArg::Aces => ToneMap::Aces,
        },
    })
}

fn main() -> ExitCode {
    let mut matches = Args::command()
        .try_get_matches()
        .unwrap_or_else(|e| cli::exit_usage(e));
    let given = |id: &str| matches.value_source(id) == Some(ValueSource::CommandLine);
    let shininess_ignored = given("shininess") && !given("maps");
    let ao_flags_ignored: Vec<&str> = [("ao_rays", "--ao-rays"), ("ao_distance", "--ao-distance")]
        .into_iter()
        .filter(|(id, _)| given(id))
        .map(|(_, f)| f)
        .collect();
    let shadow_flags_ignored: Vec<&str> = [
        ("shadow_samples", "--shadow-samples"),
        ("ground_y", "--ground-y"),
        ("env", "--env"),
    ]
    .into_iter()
    .filter(|(id, _)| given(id))
    .map(|(_, f)| f)
    .collect();
    let args = Args::from_arg_matches_mut(&mut matches)
        .unwrap_or_else(|e| cli::exit_usage(e.format(&mut Args::command())));
    let (quiet, json, threads) = (args.quiet, args.json, args.threads);
    let (ao_on, shadow_on) = (args.ao == Switch::On, args.shadow == Switch::On);
    let job = job_from(args).unwrap_or_else(|e| cli::exit_usage(e));
    if let Some(n) = threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n.into())
            .build_global()
        {
            return cli::fail(&e);
        }
    }
    let reporter = cli::Reporter::new(quiet);
    if !quiet {
        if shininess_ignored {
            reporter.warn(
                "--shininess only chooses maps from --maps; ignored with --irradiance/--reflection",
            );
        }
        if !ao_on {
            for f in &ao_flags_ignored {
                reporter.warn(&format!("{f} ignored with --ao off"));
            }
        }
        if !shadow_on {
            for f in &shadow_flags_ignored {
                reporter.warn(&format!("{f} ignored with --shadow off"));
            }
        }
    }
    let quiet_report = Quiet;
    let report: &dyn JobReport = if quiet { &quiet_report } else { &reporter };
    match run_render(&job, report) {
        Ok(summary) => {
            if json {
                match serde_json::to_string_pretty(&summary) {
                    Ok(text) => println!("{text}"),
                    Err(e) => return cli::fail(&e),
                }
            } else if !quiet {
                let s = &summary.frame;
                println!(
                    "{}: {} x {}, {} triangles, {} pixels covered, {:.2} s (ao {:.2} s, shadow {:.2} s, raster {:.2} s)",
                    job.png.display(),
                    summary.width,
                    summary.height,
                    s.triangles,
                    s.pixels_covered,
                    s.bvh_seconds + s.ao_seconds + s.shadow_seconds + s.raster_seconds,
                    s.ao_seconds,
                    s.shadow_seconds,
                    s.raster_seconds
                );
            }
            ExitCode::SUCCESS
        }
        Err(RenderError::Overwrite(o)) => cli::fail_usage(&o),
        Err(e) => cli::fail(&e),
    }
}

/// `--quiet`: no bars and no notes.
struct Quiet;

impl lightprobe::prefilter::Progress for Quiet {
    fn advance(&self, _rows: u64) {}
}

impl JobReport for Quiet {
    fn output_started(&self, _name: &str, _rows: u64) {}
    fn output_finished(&self) {}
    fn warn(&self, _message: &str) {}
}
