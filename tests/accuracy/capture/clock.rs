//! The camera-IMU clock offset (issue 24): `capture.json`'s
//! `time_offset_s` and `--time-offset S` place a frame stamped `t` at IMU
//! time `t + S`, worked on paper against a log that turns at a known
//! rate; and the keys' and flags' errors.

use crate::common::capture::*;
use crate::common::{run, MERGE};
use glam::{DQuat, DVec3};
use std::path::Path;

/// A log turning about +Y at 10 degrees a second from t = 0 to 2 s
/// (`q(t) = R_y(10 t degrees)`, 100 Hz), two 8 x 6 frames stamped 0.5 and
/// 1.2 s, and `capture.json` with `extra` keys.
fn turning_capture(cap: &Path, extra: &str) {
    write_flat_frames(cap, &["a.png", "b.png"]);
    let mut log = String::from("t,qw,qx,qy,qz\n");
    for k in 0..=200 {
        let t = k as f64 / 100.0;
        let h = (10.0 * t).to_radians() / 2.0;
        log.push_str(&format!("{t},{},0,{},0\n", h.cos(), h.sin()));
    }
    std::fs::write(cap.join("imu.csv"), log).unwrap();
    let response = lightprobe::capture::set::response_json(
        &lightprobe::capture::simulate::Curve::Gamma22.inverse_response(),
    );
    std::fs::write(cap.join("response.json"), response.to_string()).unwrap();
    std::fs::write(
        cap.join("capture.json"),
        format!(
            r#"{{"camera": {{"width": 8, "height": 6, "hfov_deg": 60}},
                "frames": [{{"file": "a.png", "t": 0.5, "exposure_s": 0.01}},
                           {{"file": "b.png", "t": 1.2, "exposure_s": 0.01}}],
                "response": "response.json"{extra}}}"#
        ),
    )
    .unwrap();
}

/// The yaw in degrees of a rotation about +Y.
fn yaw_deg(q: DQuat) -> f64 {
    let v = q * DVec3::NEG_Z;
    (-v.x).atan2(-v.z).to_degrees()
}

#[test]
fn a_time_offset_places_frames_later_in_the_log() {
    let dir = crate::common::tempdir();
    let cap = dir.path();
    turning_capture(cap, "");
    let l = lightprobe::pipeline::load_capture(cap, &Quiet).unwrap();
    // 10 degrees a second: 5 and 12 degrees at the stamps.
    assert!(
        (yaw_deg(l.q_imu[0]) - 5.0).abs() < 1e-9,
        "{}",
        yaw_deg(l.q_imu[0])
    );
    assert!((yaw_deg(l.q_imu[1]) - 12.0).abs() < 1e-9);
    // Taken 0.25 s later on the IMU's clock: 7.5 and 14.5 degrees, and the
    // drift model's times (from the log's first sample) move with them.
    turning_capture(cap, r#", "time_offset_s": 0.25"#);
    let l = lightprobe::pipeline::load_capture(cap, &Quiet).unwrap();
    assert!(
        (yaw_deg(l.q_imu[0]) - 7.5).abs() < 1e-9,
        "{}",
        yaw_deg(l.q_imu[0])
    );
    assert!((yaw_deg(l.q_imu[1]) - 14.5).abs() < 1e-9);
    assert!((l.times[0] - 0.75).abs() < 1e-12 && (l.times[1] - 1.45).abs() < 1e-12);
    assert_eq!(l.time_offset_s, 0.25);
    // --time-offset overrides it; the report says which was used.
    let (_, _, report) = merge(cap, "m", &["--refine", "none", "--time-offset", "-0.3"]);
    assert_eq!(report["time_offset_s"], -0.3);
    assert_eq!(report["time_offset"]["source"], "--time-offset");
    let q = quat(&report["frames"][0]["q_imu"]);
    assert!((yaw_deg(q) - 2.0).abs() < 1e-9, "{}", yaw_deg(q));
    let (_, _, report) = merge(cap, "n", &["--refine", "none"]);
    assert_eq!(report["time_offset_s"], 0.25);
    assert_eq!(report["time_offset"]["source"], "capture.json");
}

#[test]
fn clock_offset_errors_name_the_problem() {
    let dir = crate::common::tempdir();
    let cap = dir.path();
    let load_err = |cap: &Path| {
        lightprobe::pipeline::load_capture(cap, &Quiet)
            .err()
            .unwrap()
            .to_string()
    };
    turning_capture(cap, r#", "time_offset_s": "30ms""#);
    let e = load_err(cap);
    assert!(
        e.contains("time_offset_s") && e.contains("capture.json"),
        "{e}"
    );
    turning_capture(cap, r#", "time_offset_s": 30"#);
    assert!(load_err(cap).contains("within 10"));
    // Shifted out of the log: the frame at 1.2 s lands at 2.4 s.
    turning_capture(cap, r#", "time_offset_s": 1.2"#);
    let e = load_err(cap);
    assert!(e.contains("b.png") && e.contains("imu.csv"), "{e}");
    turning_capture(cap, "");
    let out = dir.path().join("m.exr");
    for (flags, says) in [
        (vec!["--time-offset", "soon"], "soon"),
        (
            vec!["--time-offset", "auto", "--refine", "none"],
            "--refine none",
        ),
    ] {
        let mut args = vec![cap.to_str().unwrap(), "-o", out.to_str().unwrap()];
        args.extend(flags);
        let o = run(MERGE, &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "{err}");
    }
}

/// `--time-offset auto` on a simulated 30 degree a second sweep whose
/// frames are stamped 200 ms early, the suite's `sweep30-offset200ms` at
/// 320 x 240 (a noisy IMU: 0.5 degrees of white noise, 3 of drift): the
/// estimate comes within 5 ms of 200 ms and the frames end a median
/// under 0.15 degrees from the truth, where the offset left at 0 puts
/// them about 30 x 0.2 = 6 degrees back along the sweep. That far off,
/// refinement alone links none of the frames whose placement depends on
/// the offset; the coarse search finds it first (the report says how).
/// One frame a view at 160 x 120 with an exact IMU, stamped 50 ms early,
/// links none of the frames where the sweep turns from ring to ring at
/// the offset 0 (a steady turn fits every offset alike), and refinement
/// there, trusting the exact priors, would follow them: the coarse
/// search, matching the pairs across those turns along the offsets,
/// brings it within 5 ms too. So does a bracket sweep logged as a
/// gyroscope's rates, 60 ms early.
#[test]
fn the_clock_offset_of_a_sweep_is_estimated() {
    let dir = crate::common::tempdir();
    let median_error = |cap: &Path, report: &serde_json::Value| {
        let truth = read_json(&cap.join("truth.json"));
        let mut e: Vec<f64> = report["frames"]
            .as_array()
            .unwrap()
            .iter()
            .zip(truth["frames"].as_array().unwrap())
            .map(|(r, t)| {
                let (a, b) = (quat(&r["q_refined"]), quat(&t["q_wxyz"]));
                (2.0 * a.dot(b).abs().min(1.0).acos()).to_degrees()
            })
            .collect();
        e.sort_by(f64::total_cmp);
        e[e.len() / 2]
    };
    // The suite's noisy bracket at 320 x 240.
    let noisy = [
        "--exposure",
        WIDE_BRACKET,
        "--frame-size",
        "320x240",
        "--imu-noise-deg",
        "0.5",
        "--imu-drift-deg",
        "3",
        "--noise",
        "0.003",
    ];
    let sweep = ["--motion", "sweep:30", "--time-offset", "0.2"];
    let cap = dir.path().join("bracket");
    let mut args = sweep.to_vec();
    args.extend(noisy);
    simulate(&cap, PROBE, &args);
    let r = cap.join("response_truth.json");
    let r = r.to_str().unwrap();
    let (_, _, left) = merge(&cap, "left", &["--response", r]);
    let (_, _, auto) = merge(&cap, "auto", &["--response", r, "--time-offset", "auto"]);
    let estimate = auto["time_offset_s"].as_f64().unwrap();
    println!(
        "sweep stamped 200 ms early: estimated {:.1} ms; median error {:.3} deg estimated, {:.3} deg left at 0",
        1000.0 * estimate,
        median_error(&cap, &auto),
        median_error(&cap, &left)
    );
    assert_eq!(auto["time_offset"]["source"], "estimated");
    assert!((estimate - 0.2).abs() <= 0.005, "{estimate}");
    assert!(auto["time_offset"]["coarse"]["matched"].as_u64().unwrap() > 0);
    assert!(median_error(&cap, &auto) < 0.15);
    assert!(median_error(&cap, &left) > 3.0);
    let cap = dir.path().join("single");
    let mut args = vec!["--motion", "sweep:30", "--time-offset", "0.05"];
    args.extend(["--exposure", "auto"]);
    simulate(&cap, PROBE, &args);
    let r = cap.join("response_truth.json");
    let (_, _, auto) = merge(
        &cap,
        "auto",
        &["--response", r.to_str().unwrap(), "--time-offset", "auto"],
    );
    assert_eq!(
        auto["time_offset"]["source"], "estimated",
        "{}",
        auto["time_offset"]
    );
    let estimate = auto["time_offset_s"].as_f64().unwrap();
    assert!((estimate - 0.05).abs() <= 0.005, "{}", auto["time_offset"]);
    // The bracket sweep logged as a phone's gyroscope rates (0.5 degrees
    // a second of rate noise per sample, 3 of drift, an accelerometer),
    // stamped 60 ms early: the log's errors are a walk, strongly
    // correlated from frame to frame, and the cost weighs them by its
    // covariance. Unweighted, this one came 8.5 ms off.
    let cap = dir.path().join("gyroscope");
    let mut args = vec!["--motion", "sweep:30", "--time-offset", "0.06"];
    args.extend(noisy);
    args.extend(["--imu-format", "gyroscope", "--accelerometer"]);
    simulate(&cap, PROBE, &args);
    let (_, _, auto) = merge(&cap, "auto", &["--time-offset", "auto"]);
    let estimate = auto["time_offset_s"].as_f64().unwrap();
    println!(
        "gyroscope sweep stamped 60 ms early: estimated {:.1} ms; median error {:.3} deg",
        1000.0 * estimate,
        median_error(&cap, &auto)
    );
    assert!((estimate - 0.06).abs() <= 0.005, "{}", auto["time_offset"]);
    assert!(median_error(&cap, &auto) < 0.15);
}
