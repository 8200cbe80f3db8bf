//! `capture-simulate`: capture sets rendered from a known HDR probe, with
//! truth.json beside them, so every merge can be scored (see the README).
//!
//! Parsing in two levels: clap and the parsers of `capture_simulate_args`
//! check each value; here the combinations of flags are checked (a head's
//! rig has no path, no IMU and no phone log, a sweep has no pose noise, a
//! pinhole's field is below 170 degrees, an accelerometer goes with a
//! gyroscope log only, a camera's place in the device with a phone's log
//! only), and the camera is read from the very
//! `camera` object `capture.json` will hold, through `capture-merge`'s
//! parser, so a lens that folds the image is a usage error here.

mod capture_simulate_args;
mod cli;

use capture_simulate_args::{
    Args, FormatArg, PathArg, RigArg, MAX_FISHEYE_FOV_DEG, MAX_PINHOLE_FOV_DEG,
};
use lightprobe::capture::set::logs::ImuFormat;
use lightprobe::capture::simulate::{
    camera_json, camera_of, head_rig, rings_path, spiral_path, Curve, LensSpec, Rig, SimOptions,
};
use lightprobe::capture::simulate_phone::{format_name, Phone};
use lightprobe::pipeline::{read_response_file, run_simulate, CaptureJobError, SimulateJob};
use std::path::PathBuf;
use std::process::ExitCode;

/// The flags a sweep takes and a head refuses (clap ids and names).
const SWEEP_FLAGS: [(&str, &str); 11] = [
    ("path", "--path"),
    ("orientations", "--orientations"),
    ("imu_noise_deg", "--imu-noise-deg"),
    ("imu_drift_deg", "--imu-drift-deg"),
    ("imu_format", "--imu-format"),
    ("accelerometer", "--accelerometer"),
    ("accelerometer_noise", "--accelerometer-noise"),
    ("lever_arm", "--lever-arm"),
    ("camera_to_device", "--camera-to-device"),
    ("motion", "--motion"),
    ("time_offset", "--time-offset"),
];

fn main() -> ExitCode {
    let (args, typed) = cli::parse::<Args>();
    if let Err(code) = args.threads.install() {
        return code;
    }
    match args.rig {
        RigArg::Head(n) => {
            if let Some((_, flag)) = SWEEP_FLAGS.iter().find(|(id, _)| typed(id)) {
                cli::exit_usage(format!(
                    "{flag} is a sweep's, and --rig head:{n} takes its views from the head, with no IMU log"
                ));
            }
        }
        RigArg::Sweep => {
            if typed("pose_noise_deg") {
                cli::exit_usage(
                    "--pose-noise-deg is a panoramic head's (--rig head:N); a sweep's orientations come from its IMU log (--imu-noise-deg, --imu-drift-deg)",
                );
            }
        }
    }
    let format = args.imu_format.format();
    if args.accelerometer && format != ImuFormat::Gyroscope {
        cli::exit_usage(format!(
            "--accelerometer is a gyroscope log's (--imu-format gyroscope); an orientation log ({}) already knows which way is up",
            format_name(format)
        ));
    }
    for (id, flag) in [
        ("accelerometer_noise", "--accelerometer-noise"),
        ("lever_arm", "--lever-arm"),
    ] {
        if typed(id) && !args.accelerometer {
            cli::exit_usage(format!(
                "{flag} describes the accelerometer log, which only --accelerometer writes"
            ));
        }
    }
    if typed("camera_to_device") && format == ImuFormat::Lightprobe {
        cli::exit_usage(
            "--camera-to-device is for a phone's log (--imu-format); the lightprobe format's quaternions are already the camera's",
        );
    }
    let fisheye = matches!(args.lens.spec, LensSpec::Fisheye { .. });
    if !fisheye && args.hfov_deg >= MAX_PINHOLE_FOV_DEG {
        cli::exit_usage(format!(
            "--hfov-deg {} is wider than a {} lens is simulated at (below {MAX_PINHOLE_FOV_DEG} degrees; a fisheye takes up to {MAX_FISHEYE_FOV_DEG})",
            args.hfov_deg, args.lens.text
        ));
    }
    let (w, h) = args.frame_size;
    let camera_object = camera_json(w, h, args.hfov_deg, &args.lens.spec, args.vignetting);
    let (camera, vignetting) = match camera_of(&camera_object) {
        Ok(c) => c,
        Err(detail) => {
            let vignetting = args
                .vignetting
                .map(|[a, b, c]| format!(" --vignetting {a},{b},{c}"))
                .unwrap_or_default();
            cli::exit_usage(format!(
                "--lens {} --hfov-deg {} --frame-size {w}x{h}{vignetting}: {detail}",
                args.lens.text, args.hfov_deg
            ))
        }
    };
    let curve = match args.response.as_str() {
        "gamma2.2" => Curve::Gamma22,
        "scurve" => Curve::SCurve,
        file => {
            let path = PathBuf::from(file);
            match read_response_file(&path) {
                Ok((r, _)) => Curve::Table(r),
                Err(e) => return cli::fail(&e),
            }
        }
    };
    let rig = match args.rig {
        RigArg::Sweep => {
            let rings = rings_path(&camera);
            let path = match (args.path, args.orientations) {
                (PathArg::Rings, None) => rings,
                (PathArg::Rings, Some(n)) => rings.into_iter().take(n as usize).collect(),
                (PathArg::Spiral, n) => spiral_path(n.map_or(rings.len(), |n| n as usize)),
            };
            Rig::Sweep {
                path,
                imu_noise_deg: args.imu_noise_deg,
                imu_drift_deg: args.imu_drift_deg,
            }
        }
        RigArg::Head(n) => Rig::Head {
            settings: head_rig(n),
            pose_noise_deg: args.pose_noise_deg,
        },
    };
    let job = SimulateJob {
        probe: args.probe.clone(),
        out_dir: args.out_dir.clone(),
        camera_json: camera_object,
        options: SimOptions {
            camera,
            vignetting,
            rig,
            bracket: args.exposure.0.clone(),
            curve,
            noise: args.noise,
            seed: args.seed,
            phone: Phone {
                format,
                camera_to_device: args.camera_to_device.rotation(),
                accelerometer: args.accelerometer,
                accelerometer_noise: args.accelerometer_noise,
                lever_arm_m: args.lever_arm,
                motion: args.motion,
                time_offset_s: args.time_offset,
            },
        },
        format: match args.format {
            FormatArg::Png => "png".into(),
            FormatArg::Jpg => "jpg".into(),
        },
        response_file: (!matches!(args.response.as_str(), "gamma2.2" | "scurve"))
            .then(|| PathBuf::from(&args.response)),
        exif_orientation: args.exif_orientation,
    };
    let reporter = cli::Reporter::new(args.quiet.quiet);
    match run_simulate(&job, &reporter) {
        Ok(truth) => {
            if args.json {
                println!("{truth}");
            } else if !args.quiet.quiet {
                let views = job.options.rig.len();
                eprintln!(
                    "{}: {} frames from {views} orientations",
                    args.out_dir.display(),
                    views * job.options.bracket.len(),
                );
            }
            ExitCode::SUCCESS
        }
        Err(CaptureJobError::Overwrite(o)) => cli::fail_usage(&o),
        Err(e) => cli::fail(&e),
    }
}
