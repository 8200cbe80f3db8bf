//! The `render` tool's job: a mesh, the maps and a photograph in; a PNG
//! (and optionally an EXR) out, written all at once or not at all.
//!
//! Choosing the maps from a prefilter folder (`--maps`): the irradiance
//! map, and the reflection map whose shininess equals the material's; if
//! none does, the two nearest shininess values on either side, blended
//! linearly in `log s` (`t = (ln s - ln s0) / (ln s1 - ln s0)`); outside
//! the range of the folder, the nearest one alone (blending two maps on
//! one side would extrapolate). Both cases are a note on stderr.
//!
//! The sun (issue 25): `--sun auto` (the default) uses the maps folder's
//! `sun.json` when there is one, `--sun FILE` names one, `--sun off`
//! ignores it. With a sun the environment for the shadow defaults to the
//! residual (the probe with its sun taken out: the manifest's output of
//! kind `residual`, else `residual.exr` in the folder), never the
//! manifest's input, which still holds the sun: it would be counted twice.

use super::staging::{refuse_overwrite, Overwrite};
use super::JobReport;
use crate::envmap::{EnvMap, Grid, Rgb};
use crate::io::{self, Image, IoError, Layout, Limits, Manifest, ReadOptions};
use crate::mesh::{self, MeshError, Placement};
use crate::render::{
    self, background, AoSettings, Camera, CameraError, Lighting, Material, Reflection, Samples,
    Scene, ShadowSettings, Stats, SunSettings, ToneMap,
};
use crate::sun::{Sun, SUN_FILE};
use glam::DVec3;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Where the prefiltered maps come from.
#[derive(Clone, Debug, PartialEq)]
pub enum MapSource {
    /// A `prefilter` output folder with its manifest.
    Folder(PathBuf),
    /// An irradiance map and a reflection map.
    Files {
        /// `I(n)`.
        irradiance: PathBuf,
        /// `R_s(r)`.
        reflection: PathBuf,
    },
}

/// Where the sun comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum SunChoice {
    /// The maps folder's `sun.json`, when it has one.
    Auto,
    /// No sun, whatever the folder holds.
    Off,
    /// This `sun.json`.
    File(PathBuf),
}

/// The residual's kind in a manifest.
const RESIDUAL_KIND: &str = "residual";
/// The residual's file name when the manifest does not list it.
const RESIDUAL_FILE: &str = "residual.exr";

/// One render.
#[derive(Clone, Debug)]
pub struct RenderJob {
    /// The mesh file.
    pub mesh: PathBuf,
    /// The maps.
    pub maps: MapSource,
    /// The environment itself (for the shadow); see [`run_render`].
    pub env: Option<PathBuf>,
    /// The photograph.
    pub background: PathBuf,
    /// The PNG to write.
    pub png: PathBuf,
    /// The linear EXR to write, if any.
    pub exr: Option<PathBuf>,
    /// Camera position.
    pub eye: DVec3,
    /// Where it looks.
    pub target: DVec3,
    /// Its up vector.
    pub up: DVec3,
    /// Vertical field of view in degrees.
    pub fov_deg: f64,
    /// Image width (default: the photo's, or kept to its aspect).
    pub width: Option<usize>,
    /// Image height.
    pub height: Option<usize>,
    /// How the mesh is put into the world.
    pub placement: Placement,
    /// The surface.
    pub material: Material,
    /// Phong shininess (chooses the reflection map from a folder).
    pub shininess: f64,
    /// The environment's turn about +Y in degrees.
    pub env_rotate_deg: f64,
    /// Samples per pixel.
    pub samples: Samples,
    /// Ambient occlusion rays per vertex, or none.
    pub ao_rays: Option<u32>,
    /// Occluder distance (default: the mesh's bounding radius).
    pub ao_distance: Option<f32>,
    /// Shadow directions per pixel, or no shadow.
    pub shadow_samples: Option<u32>,
    /// Height of the ground (default: the placed mesh's lowest point).
    pub ground_y: Option<f64>,
    /// The object's exposure in stops.
    pub exposure_ev: f32,
    /// The object's tone map.
    pub tonemap: ToneMap,
    /// The sun.
    pub sun: SunChoice,
    /// The sun's shadow rays per pixel.
    pub sun_samples: u32,
}

/// Why a render failed. Every message is one line naming the file.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The mesh.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// Reading or writing an image or map.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A maps folder that lacks a map, or an input that cannot be used.
    #[error("{}: {detail}", path.display())]
    Input {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// The camera cannot be built.
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
    /// An output would replace an input (a usage error).
    #[error(transparent)]
    Overwrite(#[from] Overwrite),
}

fn input_error(path: &Path, detail: impl Into<String>) -> RenderError {
    RenderError::Input {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// A map the render read, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapUsed {
    /// The file.
    pub path: PathBuf,
    /// Its shininess (reflection maps).
    pub shininess: Option<f64>,
    /// Its weight in the blend.
    pub weight: f64,
}

/// The sun the render used.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SunUsed {
    /// Its `sun.json`.
    pub path: PathBuf,
    /// How it was found.
    pub choice: String,
    /// Towards the sun, in the world (after `--env-rotate-deg`).
    pub direction: [f64; 3],
    /// Angular radius, degrees.
    pub angular_radius_deg: f64,
    /// Irradiance at normal incidence, RGB.
    pub irradiance: [f64; 3],
    /// The specular lobe: `centre`, or `disc RINGSxSECTORS`.
    pub specular: String,
    /// Shadow rays per pixel.
    pub samples: u32,
}

/// What `--json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct RenderSummary {
    /// Files written.
    pub outputs: Vec<PathBuf>,
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Mesh vertices (after welding).
    pub vertices: usize,
    /// The irradiance map.
    pub irradiance: MapUsed,
    /// The reflection maps and their weights.
    pub reflection: Vec<MapUsed>,
    /// How the reflection maps were chosen.
    pub reflection_choice: String,
    /// The environment used for the shadow, if any, and how it was found.
    pub env: Option<PathBuf>,
    /// How the environment was found.
    pub env_choice: Option<String>,
    /// The sun, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sun: Option<SunUsed>,
    /// Counts and per-stage seconds of the frame.
    pub frame: Stats,
    /// Seconds to read the mesh.
    pub mesh_seconds: f64,
    /// Seconds to read the maps, environment and photograph.
    pub read_seconds: f64,
    /// Seconds to encode and write the outputs.
    pub write_seconds: f64,
}

/// A progress adapter from the job's report to the renderer's stages.
struct Stages<'a>(&'a dyn JobReport);

impl render::Progress for Stages<'_> {
    fn stage(&self, name: &str, total: u64) {
        self.0.output_started(name, total);
    }
    fn advance(&self, steps: u64) {
        self.0.advance(steps);
    }
    fn finish(&self) {
        self.0.output_finished();
    }
}

/// Runs a render. Reads everything first, then renders, then writes the
/// PNG and the EXR together: an error at any point leaves no output.
///
/// The environment for the shadow: `job.env`; else, with a maps folder,
/// the manifest's input (as typed from the working directory, then from
/// the folder); else the reflection map stands in, with a note. It is only
/// read when the shadow is on.
pub fn run_render(job: &RenderJob, report: &dyn JobReport) -> Result<RenderSummary, RenderError> {
    check_outputs(job)?;
    let clock = Instant::now();
    let mesh = mesh::load(&job.mesh)?.placed(&job.placement);
    let mesh_seconds = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let maps = read_maps(job, report)?;
    let sun = read_sun(job)?;
    let photo = io::read_image(&job.background, &Limits::default())?;
    let (width, height) = output_size(job, photo.width, photo.height, &job.background)?;
    let backdrop = background::resize(&photo.pixels, (photo.width, photo.height), (width, height));
    let env = match job.shadow_samples {
        Some(_) => Some(read_env(job, &maps, sun.is_some(), report)?),
        None => None,
    };
    let read_seconds = clock.elapsed().as_secs_f64();

    let camera = Camera::look_at(job.eye, job.target, job.up, job.fov_deg, width, height)?;
    let (_, radius) = mesh.bounding_sphere();
    let lowest = mesh.bounds().0.y;
    let ground_y = job.ground_y.unwrap_or(f64::from(lowest));
    let scene = Scene {
        mesh: &mesh,
        camera,
        material: job.material,
        lighting: &maps.lighting,
        env_rotate_deg: job.env_rotate_deg,
        background: &backdrop,
        samples: job.samples,
        ao: job.ao_rays.map(|rays| AoSettings {
            rays,
            distance: job.ao_distance.unwrap_or(radius),
        }),
        shadow: match (&env, job.shadow_samples) {
            (Some((map, _, _)), Some(samples)) => Some(ShadowSettings {
                ground_y,
                samples,
                env: map,
            }),
            _ => None,
        },
        sun: sun.as_ref().map(|(s, _, _)| SunSettings {
            direction: s.dir(),
            angular_radius_deg: s.angular_radius_deg,
            irradiance: s.irradiance,
            shininess: job.shininess,
            samples: job.sun_samples,
        }),
        exposure_ev: job.exposure_ev,
        tonemap: job.tonemap,
    };
    let sun_used = sun.map(|(s, path, choice)| {
        // The renderer's own light, for what it reports.
        let light = render::sun_light::SunLight::new(
            s.dir(),
            s.angular_radius_deg,
            s.irradiance,
            render::shading::turn(job.env_rotate_deg),
            job.shininess,
            job.sun_samples,
        );
        SunUsed {
            path,
            choice,
            direction: light.direction().to_array(),
            angular_radius_deg: s.angular_radius_deg,
            irradiance: s.irradiance,
            specular: match light.lobe() {
                render::sun_light::SunLobe::Centre => "centre".into(),
                render::sun_light::SunLobe::Disc { rings, sectors, .. } => {
                    format!("disc {rings}x{sectors}")
                }
            },
            samples: light.samples(),
        }
    });
    let frame = render::render(&scene, &Stages(report));

    let clock = Instant::now();
    let display = Image {
        width,
        height,
        pixels: frame.display,
    };
    let linear = Image {
        width,
        height,
        pixels: frame.linear,
    };
    let mut files: Vec<(&Path, &Image)> = vec![(&job.png, &display)];
    if let Some(exr) = &job.exr {
        files.push((exr, &linear));
    }
    io::write_images(&files)?;
    let write_seconds = clock.elapsed().as_secs_f64();
    let (env_path, env_choice) = match env {
        Some((_, path, how)) => (Some(path), Some(how)),
        None => (None, None),
    };
    Ok(RenderSummary {
        outputs: files.iter().map(|(p, _)| p.to_path_buf()).collect(),
        width,
        height,
        vertices: mesh.positions.len(),
        irradiance: maps.irradiance,
        reflection: maps.reflection,
        reflection_choice: maps.choice,
        env: env_path,
        env_choice,
        sun: sun_used,
        frame: frame.stats,
        mesh_seconds,
        read_seconds,
        write_seconds,
    })
}

/// Outputs must not overwrite an input ([`refuse_overwrite`]): the mesh
/// and the files it reads (a glTF's buffers, [`mesh::files_read`]), the
/// background, the maps (given, or a folder's manifest and every map
/// it lists) and the environment (given, or the manifest's input where it
/// may be found).
fn check_outputs(job: &RenderJob) -> Result<(), RenderError> {
    let mut inputs = vec![job.mesh.clone(), job.background.clone()];
    // A mesh that cannot be read fails later, with its own message.
    inputs.extend(mesh::files_read(&job.mesh).unwrap_or_default());
    match &job.maps {
        MapSource::Files {
            irradiance,
            reflection,
        } => {
            inputs.push(irradiance.clone());
            inputs.push(reflection.clone());
        }
        MapSource::Folder(dir) => {
            let manifest_path = dir.join("manifest.json");
            // An unreadable manifest fails later, with its own message.
            if let Ok(manifest) = Manifest::read(&manifest_path) {
                for o in &manifest.outputs {
                    inputs.push(dir.join(&o.path));
                    inputs.extend(o.faces.iter().flatten().map(|f| dir.join(f)));
                }
                inputs.push(PathBuf::from(&manifest.input));
                inputs.push(dir.join(&manifest.input));
            }
            inputs.push(manifest_path);
        }
    }
    inputs.extend(job.env.clone());
    match (&job.sun, &job.maps) {
        (SunChoice::File(p), _) => inputs.push(p.clone()),
        (SunChoice::Auto, MapSource::Folder(dir)) => {
            inputs.push(dir.join(SUN_FILE));
            inputs.push(dir.join(RESIDUAL_FILE));
        }
        _ => {}
    }
    let outputs = std::iter::once(job.png.as_path()).chain(job.exr.as_deref());
    refuse_overwrite(outputs, &inputs)?;
    Ok(())
}

/// The image size: the flags, else the photo's; one of them alone keeps
/// the photo's aspect.
fn output_size(
    job: &RenderJob,
    photo_w: usize,
    photo_h: usize,
    path: &Path,
) -> Result<(usize, usize), RenderError> {
    let keep = |given: usize, from: usize, to: usize| {
        ((given as f64 * to as f64 / from as f64).round() as usize).max(1)
    };
    let size = match (job.width, job.height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, keep(w, photo_w, photo_h)),
        (None, Some(h)) => (keep(h, photo_h, photo_w), h),
        (None, None) => (photo_w, photo_h),
    };
    if size.0 > render::raster::MAX_SIDE || size.1 > render::raster::MAX_SIDE {
        return Err(input_error(
            path,
            format!(
                "a {} x {} render is larger than {} a side",
                size.0,
                size.1,
                render::raster::MAX_SIDE
            ),
        ));
    }
    Ok(size)
}

/// The lighting and what was chosen.
struct Maps {
    lighting: Lighting,
    irradiance: MapUsed,
    reflection: Vec<MapUsed>,
    choice: String,
    /// The folder's manifest (for the environment's default).
    manifest: Option<(PathBuf, Manifest)>,
}

/// The layout a manifest names, as the reader takes it.
fn layout_of(name: &str) -> Option<Layout> {
    match name {
        "faces" => Some(Layout::Faces),
        "cross" => Some(Layout::Cross),
        "equirect" => Some(Layout::Equirect),
        _ => None,
    }
}

fn read_checked(path: &Path, layout: Option<Layout>) -> Result<EnvMap, RenderError> {
    let map = io::read_map(
        path,
        &ReadOptions {
            layout,
            ..ReadOptions::default()
        },
    )?;
    if let Some((count, first)) = super::non_finite(&map) {
        return Err(input_error(
            path,
            format!(
                "{} not finite (the first at {first})",
                super::texels(count, ["is", "are"])
            ),
        ));
    }
    Ok(map)
}

fn read_maps(job: &RenderJob, report: &dyn JobReport) -> Result<Maps, RenderError> {
    match &job.maps {
        MapSource::Files {
            irradiance,
            reflection,
        } => {
            let i = read_checked(irradiance, None)?;
            let r = read_checked(reflection, None)?;
            Ok(Maps {
                lighting: Lighting::new(i, Reflection::One(r), job.env_rotate_deg),
                irradiance: MapUsed {
                    path: irradiance.clone(),
                    shininess: None,
                    weight: 1.0,
                },
                reflection: vec![MapUsed {
                    path: reflection.clone(),
                    shininess: None,
                    weight: 1.0,
                }],
                choice: "given".into(),
                manifest: None,
            })
        }
        MapSource::Folder(dir) => {
            let manifest_path = dir.join("manifest.json");
            let manifest = Manifest::read(&manifest_path)?;
            let layout = layout_of;
            let irr = manifest
                .outputs
                .iter()
                .find(|o| o.kind == "irradiance")
                .ok_or_else(|| input_error(&manifest_path, "the folder has no irradiance map"))?;
            let mut refl: Vec<(f64, &io::ManifestOutput)> = manifest
                .outputs
                .iter()
                .filter(|o| o.kind == "reflection")
                .filter_map(|o| o.shininess.filter(|s| *s > 0.0).map(|s| (s, o)))
                .collect();
            if refl.is_empty() {
                return Err(input_error(
                    &manifest_path,
                    "the folder has no reflection map",
                ));
            }
            refl.sort_by(|a, b| a.0.total_cmp(&b.0));
            let s = job.shininess;
            let pick = choose(&refl.iter().map(|r| r.0).collect::<Vec<_>>(), s);
            let irradiance = read_checked(&dir.join(&irr.path), layout(irr.layout.as_str()))?;
            let read = |k: usize| {
                read_checked(
                    &dir.join(&refl[k].1.path),
                    layout(refl[k].1.layout.as_str()),
                )
            };
            let used = |k: usize, weight: f64| MapUsed {
                path: dir.join(&refl[k].1.path),
                shininess: Some(refl[k].0),
                weight,
            };
            let (reflection, uses, choice) = match pick {
                Choice::Exact(k) => (
                    Reflection::One(read(k)?),
                    vec![used(k, 1.0)],
                    "exact".to_string(),
                ),
                Choice::Nearest(k) => {
                    let why = format!(
                        "shininess {s} is outside the folder's {} to {}: using the map of {} alone",
                        refl[0].0,
                        refl[refl.len() - 1].0,
                        refl[k].0
                    );
                    report.warn(&why);
                    (
                        Reflection::One(read(k)?),
                        vec![used(k, 1.0)],
                        format!("nearest: {why}"),
                    )
                }
                Choice::Blend(k, t) => {
                    let why = format!(
                        "no reflection map of shininess {s}: blending {} and {} in log s ({:.3} of the second)",
                        refl[k].0,
                        refl[k + 1].0,
                        t
                    );
                    report.warn(&why);
                    (
                        Reflection::Blend {
                            lower: read(k)?,
                            upper: read(k + 1)?,
                            t: t as f32,
                        },
                        vec![used(k, 1.0 - t), used(k + 1, t)],
                        format!("blend: {why}"),
                    )
                }
            };
            Ok(Maps {
                lighting: Lighting::new(irradiance, reflection, job.env_rotate_deg),
                irradiance: MapUsed {
                    path: dir.join(&irr.path),
                    shininess: None,
                    weight: 1.0,
                },
                reflection: uses,
                choice,
                manifest: Some((dir.clone(), manifest)),
            })
        }
    }
}

/// How a shininess is served by sorted available values.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Choice {
    Exact(usize),
    Nearest(usize),
    /// Values `k` and `k + 1`, weight `t` on the second.
    Blend(usize, f64),
}

/// Relative difference under which two shininess values are the same.
const SAME_SHININESS: f64 = 1e-9;

fn choose(sorted: &[f64], s: f64) -> Choice {
    if let Some(k) = sorted
        .iter()
        .position(|&v| (v - s).abs() <= SAME_SHININESS * s)
    {
        return Choice::Exact(k);
    }
    match sorted.iter().position(|&v| v > s) {
        Some(0) => Choice::Nearest(0),
        None => Choice::Nearest(sorted.len() - 1),
        Some(k) => {
            let (lo, hi) = (sorted[k - 1], sorted[k]);
            // The renderer's libm-free logarithm: the weight, and so the
            // image, has the same bits on every machine.
            let ln = render::math::ln;
            Choice::Blend(k - 1, (ln(s) - ln(lo)) / (ln(hi) - ln(lo)))
        }
    }
}

/// The sun, its file and how it was found ([`SunChoice`]).
fn read_sun(job: &RenderJob) -> Result<Option<(Sun, PathBuf, String)>, RenderError> {
    let (path, how) = match (&job.sun, &job.maps) {
        (SunChoice::Off, _) => return Ok(None),
        (SunChoice::File(p), _) => (p.clone(), "given".to_string()),
        (SunChoice::Auto, MapSource::Folder(dir)) => {
            let p = dir.join(SUN_FILE);
            if !p.is_file() {
                return Ok(None);
            }
            (p, "the maps folder's".to_string())
        }
        (SunChoice::Auto, MapSource::Files { .. }) => return Ok(None),
    };
    Ok(Some((Sun::read(&path)?, path, how)))
}

/// The environment for the shadow, as an equirect map, its path and how it
/// was found. With a sun, a folder's default is its residual.
fn read_env(
    job: &RenderJob,
    maps: &Maps,
    sun: bool,
    report: &dyn JobReport,
) -> Result<(EnvMap, PathBuf, String), RenderError> {
    let mut layout = None;
    let (path, how) = match (&job.env, &maps.manifest) {
        (Some(p), _) => (p.clone(), "given".to_string()),
        (None, Some((dir, manifest))) if sun => {
            match manifest.outputs.iter().find(|o| o.kind == RESIDUAL_KIND) {
                Some(o) => {
                    layout = layout_of(o.layout.as_str());
                    (dir.join(&o.path), "the manifest's residual".to_string())
                }
                None => {
                    let p = dir.join(RESIDUAL_FILE);
                    if !p.is_file() {
                        return Err(input_error(
                            &p,
                            "with a sun the shadow's environment is the residual (the probe without its sun), and the folder has none; give it with --env",
                        ));
                    }
                    (p, "the folder's residual".to_string())
                }
            }
        }
        (None, Some((dir, manifest))) => {
            let typed = PathBuf::from(&manifest.input);
            let beside = dir.join(&manifest.input);
            if typed.is_file() {
                (typed, "the manifest's input".to_string())
            } else if beside.is_file() {
                (beside, "the manifest's input, from its folder".to_string())
            } else {
                return Err(input_error(
                    &typed,
                    format!(
                        "the environment named by {} is not found (nor {}); give it with --env",
                        dir.join("manifest.json").display(),
                        beside.display()
                    ),
                ));
            }
        }
        (None, None) => {
            let sharpest = maps
                .reflection
                .last()
                .map(|m| m.path.clone())
                .unwrap_or_default();
            report.warn(&format!(
                "no --env: the reflection map {} stands in for the environment (softer shadows)",
                sharpest.display()
            ));
            (sharpest, "the reflection map stands in".to_string())
        }
    };
    let map = read_checked(&path, layout)?;
    let map = match map.grid() {
        Grid::Equirect { .. } => map,
        Grid::Cube { size } => render::lookup::to_equirect(&map, 2 * size),
    };
    Ok((map, path, how))
}

/// A colour flag's value from one or three components.
pub fn rgb(v: &[f32]) -> Option<Rgb> {
    match *v {
        [g] => Some([g; 3]),
        [r, g, b] => Some([r, g, b]),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shininess_is_matched_blended_in_log_s_or_clamped() {
        let s = [10.0, 80.0, 320.0];
        assert_eq!(choose(&s, 80.0), Choice::Exact(1));
        assert_eq!(choose(&s, 5.0), Choice::Nearest(0));
        assert_eq!(choose(&s, 1000.0), Choice::Nearest(2));
        // 160 is halfway between 80 and 320 in log s.
        match choose(&s, 160.0) {
            Choice::Blend(1, t) => assert!((t - 0.5).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }
}
