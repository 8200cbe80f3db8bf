//! `render`'s command line: its flags, their help and the range checks of
//! their values.

use crate::cli;
use clap::{ArgGroup, Parser, ValueEnum};
use glam::DVec3;
use lightprobe::pipeline::rgb;
use lightprobe::render::Samples;
use std::path::PathBuf;

/// Largest image side accepted.
const MAX_SIDE: usize = lightprobe::render::raster::MAX_SIDE;

/// Render a mesh lit by prefiltered maps (k_e + k_d I(n) + k_s R_s(r)) over
/// a photograph, with ambient occlusion and its shadow on the ground, to a
/// PNG and optionally a linear EXR.
// No bare `about`: it would show the crate's description instead of this.
#[derive(Parser, Debug)]
#[command(long_about = None)]
// The shared -q, --quiet, which here drops the notes too: render's notes
// say which maps it chose, of no use to a script that asked for quiet.
#[command(mut_arg("quiet", |a| a.help("No progress bars, notes or summary line (errors still print)")))]
#[command(group(ArgGroup::new("lighting").required(true).args(["maps", "irradiance"])))]
pub struct Args {
    /// The mesh: .obj, .ply (ASCII or binary), .gltf or .glb.
    #[arg(long, value_name = "FILE")]
    pub mesh: PathBuf,

    /// A prefilter output folder: its manifest gives the irradiance map and
    /// the reflection map of --shininess (or the two nearest, blended in
    /// log s).
    #[arg(long, value_name = "PREFILTER_DIR", conflicts_with_all = ["irradiance", "reflection"])]
    pub maps: Option<PathBuf>,

    /// The irradiance map (with --reflection, instead of --maps).
    #[arg(long, value_name = "FILE", requires = "reflection")]
    pub irradiance: Option<PathBuf>,

    /// The reflection map (with --irradiance).
    #[arg(long, value_name = "FILE", requires = "irradiance")]
    pub reflection: Option<PathBuf>,

    /// The radiance map the maps were made from, for the shadow [default:
    /// with --maps, the manifest's input, as typed from the working
    /// directory, then from the manifest's folder; with --irradiance and
    /// --reflection, the reflection map stands in (softer shadows)].
    #[arg(long, value_name = "PROBE")]
    pub env: Option<PathBuf>,

    /// The photograph to render over (.png, .jpg, .exr, .hdr).
    #[arg(long, value_name = "IMAGE")]
    pub background: PathBuf,

    /// The PNG to write (sRGB, 8-bit).
    #[arg(short = 'o', long = "output", value_name = "OUT.png")]
    pub output: PathBuf,

    /// Also write the composite in linear light (before the tone map).
    #[arg(long, value_name = "OUT.exr")]
    pub exr: Option<PathBuf>,

    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,

    /// Camera position x,y,z.
    #[arg(long, value_name = "X,Y,Z", default_value = "0,1,3", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub eye: DVec3,

    /// Point the camera looks at.
    #[arg(long, value_name = "X,Y,Z", default_value = "0,0,0", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub target: DVec3,

    /// Camera up vector.
    #[arg(long, value_name = "X,Y,Z", default_value = "0,1,0", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub up: DVec3,

    /// Vertical field of view in degrees, in (0, 180).
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 40.0,
        allow_hyphen_values = true
    )]
    pub fov_deg: f64,

    /// Image width [default: the background's; with --height alone, its aspect].
    #[arg(long, value_name = "W", value_parser = parse_side)]
    pub width: Option<usize>,

    /// Image height [default: the background's; with --width alone, its aspect].
    #[arg(long, value_name = "H", value_parser = parse_side)]
    pub height: Option<usize>,

    /// Uniform scale of the mesh, > 0 (applied first).
    #[arg(long, value_name = "K", default_value_t = 1.0, value_parser = parse_scale, conflicts_with = "fit", allow_hyphen_values = true)]
    pub scale: f64,

    /// Rotation in degrees about x, then y, then z (after the scale).
    #[arg(long, value_name = "X,Y,Z", default_value = "0,0,0", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub rotate_deg: DVec3,

    /// Translation (applied last).
    #[arg(long, value_name = "X,Y,Z", default_value = "0,0,0", value_parser = parse_vec3, conflicts_with = "fit", allow_hyphen_values = true)]
    pub translate: DVec3,

    /// Instead of --scale and --translate: scale to a bounding sphere of
    /// radius 1, rotate, and stand the bottom centre of the box on --target.
    #[arg(long)]
    pub fit: bool,

    /// Diffuse albedo r,g,b (or one grey value).
    #[arg(long, value_name = "R,G,B", default_value = "0.8,0.8,0.8", value_parser = parse_rgb, allow_hyphen_values = true)]
    pub kd: Rgb3,

    /// Specular weight r,g,b (or one grey value).
    #[arg(long, value_name = "R,G,B", default_value = "0.2,0.2,0.2", value_parser = parse_rgb, allow_hyphen_values = true)]
    pub ks: Rgb3,

    /// Emission r,g,b (or one grey value).
    #[arg(long, value_name = "R,G,B", default_value = "0", value_parser = parse_rgb, allow_hyphen_values = true)]
    pub ke: Rgb3,

    /// Phong shininess, > 0: picks the reflection map from --maps.
    #[arg(long, value_name = "S", default_value_t = 80.0, value_parser = parse_shininess, allow_hyphen_values = true)]
    pub shininess: f64,

    /// Turn the environment (maps and --env) by this many degrees
    /// counter-clockwise seen from +Y.
    #[arg(long, value_name = "DEG", default_value_t = 0.0, value_parser = parse_finite, allow_hyphen_values = true)]
    pub env_rotate_deg: f64,

    /// Samples per pixel (a stratified grid of 1, 2x2 or 4x4).
    #[arg(long, value_name = "N", default_value = "4", value_parser = parse_samples)]
    pub samples: Samples,

    /// The object's shadow on the ground (differential rendering).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub shadow: Switch,

    /// Ambient occlusion (baked per vertex; darkens the diffuse term).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub ao: Switch,

    /// Height of the ground plane [default: the placed mesh's lowest point].
    #[arg(long, value_name = "Y", value_parser = parse_finite, allow_hyphen_values = true)]
    pub ground_y: Option<f64>,

    /// Ambient-occlusion rays per vertex.
    #[arg(long, value_name = "N", default_value_t = 32, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub ao_rays: u32,

    /// Occluders further than D do not darken [default: the mesh's bounding radius].
    #[arg(long, value_name = "D", value_parser = parse_positive, allow_hyphen_values = true)]
    pub ao_distance: Option<f64>,

    /// Environment directions per ground pixel for the shadow.
    #[arg(long, value_name = "N", default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub shadow_samples: u32,

    /// The sun as a disc light: auto (the --maps folder's sun.json, if
    /// any), off (ignore it), or a sun.json. With a sun the shadow's
    /// environment defaults to the folder's residual (the probe without
    /// its sun).
    #[arg(long, value_name = "auto|off|FILE", default_value = "auto", value_parser = parse_sun)]
    pub sun: SunArg,

    /// The sun's shadow rays per pixel, spread over the pixel's samples
    /// (and per ground pixel for the shadow).
    #[arg(long, value_name = "N", default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub sun_samples: u32,

    /// The object's exposure in stops (the photograph is never changed).
    #[arg(long, value_name = "EV", default_value_t = 0.0, value_parser = parse_finite, allow_hyphen_values = true)]
    pub exposure: f64,

    /// The object's tone map for the PNG.
    #[arg(long, value_enum, default_value_t = ToneArg::None)]
    pub tonemap: ToneArg,

    #[command(flatten)]
    pub threads: cli::Threads,

    #[command(flatten)]
    pub quiet: cli::Quiet,
}

pub type Rgb3 = [f32; 3];

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    On,
    Off,
}

/// `--sun`'s value.
#[derive(Clone, Debug, PartialEq)]
pub enum SunArg {
    Auto,
    Off,
    File(PathBuf),
}

/// `auto`, `off`, or a file (`./off` for a file of that name).
fn parse_sun(text: &str) -> Result<SunArg, String> {
    match text {
        "auto" => Ok(SunArg::Auto),
        "off" => Ok(SunArg::Off),
        "" => Err("expected auto, off or a sun.json".into()),
        file => Ok(SunArg::File(PathBuf::from(file))),
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ToneArg {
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
