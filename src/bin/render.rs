//! `render`: a mesh lit by prefiltered maps, composited with its shadow
//! into a photograph (see the README and `render --help`).

mod cli;
mod render_args;

use glam::Vec3;
use lightprobe::mesh::{Placement, Transform};
use lightprobe::pipeline::{run_render, JobReport, MapSource, RenderError, RenderJob, SunChoice};
use lightprobe::render::{Camera, Material, ToneMap};
use render_args::{Args, SunArg, Switch, ToneArg};
use std::path::PathBuf;
use std::process::ExitCode;

/// Second level of checking: what clap cannot express, then the job.
fn job_from(args: Args) -> Result<RenderJob, String> {
    if let Err(e) = Camera::look_at(args.eye, args.target, args.up, args.fov_deg, 1, 1) {
        return Err(format!("--eye, --target, --up, --fov-deg: {e}"));
    }
    let ext = |p: &PathBuf| {
        p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
    };
    if ext(&args.output).as_deref() != Some("png") {
        return Err("-o: the output must be a .png file".into());
    }
    if let Some(exr) = &args.exr {
        if ext(exr).as_deref() != Some("exr") {
            return Err("--exr: the file must end in .exr".into());
        }
        if exr == &args.output {
            return Err("--exr and -o name the same file".into());
        }
    }
    let maps = match (args.maps, args.irradiance, args.reflection) {
        (Some(dir), _, _) => MapSource::Folder(dir),
        (None, Some(irradiance), Some(reflection)) => MapSource::Files {
            irradiance,
            reflection,
        },
        _ => return Err("give --maps DIR, or --irradiance and --reflection".into()),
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
        sun: match args.sun {
            SunArg::Auto => SunChoice::Auto,
            SunArg::Off => SunChoice::Off,
            SunArg::File(p) => SunChoice::File(p),
        },
        sun_samples: args.sun_samples,
    })
}

fn main() -> ExitCode {
    let (args, given) = cli::parse::<Args>();
    // With --irradiance/--reflection the shininess still shapes a named
    // sun's specular lobe.
    let shininess_ignored =
        given("shininess") && !given("maps") && !matches!(args.sun, SunArg::File(_));
    let sun_samples_ignored = given("sun_samples") && args.sun == SunArg::Off;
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
    let (quiet, json, threads) = (args.quiet.quiet, args.json, args.threads);
    let (ao_on, shadow_on) = (args.ao == Switch::On, args.shadow == Switch::On);
    let job = job_from(args).unwrap_or_else(|e| cli::exit_usage(e));
    if let Err(code) = threads.install() {
        return code;
    }
    let reporter = cli::Reporter::new(quiet);
    if !quiet {
        if shininess_ignored {
            reporter.warn(
                "--shininess only chooses maps from --maps (and a --sun FILE's lobe); ignored with --irradiance/--reflection",
            );
        }
        if sun_samples_ignored {
            reporter.warn("--sun-samples ignored with --sun off");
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
                    "{}: {} x {}, {} triangles, {} pixels covered, {:.2} s (ao {:.2} s, shadow {:.2} s, raster {:.2} s){}",
                    job.png.display(),
                    summary.width,
                    summary.height,
                    s.triangles,
                    s.pixels_covered,
                    s.bvh_seconds + s.ao_seconds + s.shadow_seconds + s.raster_seconds,
                    s.ao_seconds,
                    s.shadow_seconds,
                    s.raster_seconds,
                    if summary.sun.is_some() {
                        format!(", sun {} rays, {:.2} CPU s", s.sun_rays, s.sun_seconds)
                    } else {
                        String::new()
                    }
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
