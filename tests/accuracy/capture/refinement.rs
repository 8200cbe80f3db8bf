//! Orientation refinement against the truth the simulator writes: every
//! frame's error, not only the matched ones', and the IMU's own error beside
//! it (issue 20).

use super::*;
use glam::DQuat;

/// The angle in degrees of the rotation between two unit quaternions,
/// `2 acos |a . b|` (either sign is the same rotation).
fn angle(a: DQuat, b: DQuat) -> f64 {
    (2.0 * a.dot(b).abs().min(1.0).acos()).to_degrees()
}

/// Per frame: (the IMU's error, the refined error, how far refinement moved
/// it), degrees, against truth.json, with no alignment of any kind.
fn errors(report: &Value, truth: &Value) -> Vec<(f64, f64, f64)> {
    let frames = report["frames"].as_array().unwrap();
    let truth = truth["frames"].as_array().unwrap();
    assert_eq!(frames.len(), truth.len());
    frames
        .iter()
        .zip(truth)
        .map(|(f, t)| {
            let (imu, refined, real) =
                (quat(&f["q_imu"]), quat(&f["q_refined"]), quat(&t["q_wxyz"]));
            (angle(imu, real), angle(refined, real), angle(refined, imu))
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The noisy IMU: white noise 0.5 degrees a sample, drift 3.
const NOISY_IMU: [&str; 4] = ["--imu-noise-deg", "0.5", "--imu-drift-deg", "3"];

/// Checks the targets for a noisy IMU on every frame: the median
/// over all frames under 0.15 degrees, and no frame more than 0.5 degrees
/// further from the truth than its IMU orientation. Returns (IMU median,
/// refined median, worst loss).
fn assert_never_worse(report: &Value, truth: &Value, label: &str) -> (f64, f64, f64) {
    let e = errors(report, truth);
    let imu = median(e.iter().map(|x| x.0).collect());
    let refined = median(e.iter().map(|x| x.1).collect());
    let worst = e
        .iter()
        .map(|x| x.1 - x.0)
        .fold(f64::NEG_INFINITY, f64::max);
    println!(
        "{label}: median error IMU {imu:.3}, refined {refined:.3} deg over all {} frames; worst loss against the IMU {worst:+.3} deg; {}",
        e.len(),
        report["refinement"]["why"]
    );
    assert!(refined < 0.15, "{label}: refined median {refined} deg");
    assert!(
        worst <= 0.5,
        "{label}: a frame ended {worst} deg worse than its IMU orientation"
    );
    (imu, refined, worst)
}

/// Simulates a wide-bracket capture of the probe in `dir` with the noisy
/// IMU and `extra` arguments; its truth.json.
fn noisy_bracket(dir: &Path, extra: &[&str]) -> Value {
    let mut args = vec!["--exposure", WIDE_BRACKET];
    args.extend_from_slice(extra);
    args.extend_from_slice(&NOISY_IMU);
    simulate(dir, PROBE, &args);
    read_json(&dir.join("truth.json"))
}

/// A clean bracketed capture (no noise at all) with a noisy, drifting IMU
/// and the response recovered from the capture: the case that refined 2
/// of 108 frames and turned the rest 16-57 degrees off. Every frame is
/// scored, the map is within 0.1 of the probe, the drift was measured and
/// removed, and the bytes are the same on one thread as on two.
#[test]
fn refinement_of_a_clean_bracket_holds_on_every_frame() {
    let dir = crate::common::tempdir();
    let truth = noisy_bracket(dir.path(), &[]);
    let (map, cov, report) = merge(dir.path(), "refined", &["--threads", "2"]);
    assert_eq!(report["refine"], "features");
    assert_never_worse(&report, &truth, "clean bracket");
    assert_eq!(report["refinement"]["model"], "drift");
    let (err, _) = map_error(&map, &cov, &probe());
    // The response is recovered again on the refined placement, so the
    // merge keeps the probe's colour (it cast blue by 3 % when it paired
    // pixels the IMU put degrees apart).
    let [wb_r, wb_b] = channel_balance(&map, &cov, &probe());
    println!("clean bracket: map error {err:.4}; white balance R {wb_r:+.4}, B {wb_b:+.4} (ln, against G)");
    assert!(err < 0.1, "map error {err}");
    assert!(
        wb_r.abs() < 0.02 && wb_b.abs() < 0.02,
        "cast R {wb_r}, B {wb_b}"
    );
    let (map1, cov1, report1) = merge(dir.path(), "one_thread", &["--threads", "1"]);
    assert!(std::fs::read(&map).unwrap() == std::fs::read(&map1).unwrap());
    assert!(std::fs::read(&cov).unwrap() == std::fs::read(&cov1).unwrap());
    assert_eq!(report["frames"], report1["frames"]);
}

/// The same bracket with sensor noise (0.003) and another seed, one whose
/// top rings (sky, few corners) once drew false matches that ran away
/// frame after frame: the same targets over all frames, and without
/// refinement the map is worse.
#[test]
fn refinement_of_a_noisy_bracket_holds_on_every_frame() {
    let dir = crate::common::tempdir();
    let truth = noisy_bracket(dir.path(), &["--noise", "0.003", "--seed", "3"]);
    let (map, cov, report) = merge(dir.path(), "refined", &[]);
    assert_never_worse(&report, &truth, "noisy bracket, seed 3");
    let (err, _) = map_error(&map, &cov, &probe());
    let (map0, cov0, _) = merge(dir.path(), "imu_only", &["--refine", "none"]);
    let (err0, _) = map_error(&map0, &cov0, &probe());
    println!("noisy bracket, seed 3: map error {err:.4}, without refinement {err0:.4}");
    assert!(err < 0.1 && err0 > err, "{err} vs {err0}");
}

/// A phone's gyroscope log (rates, with an accelerometer for the start
/// and for each frame's tilt),
/// the noisy IMU's 0.5 taken as degrees a second of white rate noise per
/// 100 Hz sample: integrated, a random walk less the still second's mean,
/// which the solve models as such (`"prior": "gyroscope"`). The same
/// targets over all frames, and since the bias is constant (the still
/// interval's estimate is its only error, which the walk's covariance
/// holds) no drift is left to fit. Counted as white noise, the walk's
/// priors put the world at their mean: the refined median was 0.16
/// degrees here, worse than the IMU's own (a finding of issue 24's
/// suite, 0.16 to 0.21 on every probe at 320 x 240).
#[test]
fn refinement_of_a_noisy_gyroscope_holds_on_every_frame() {
    let dir = crate::common::tempdir();
    let truth = noisy_bracket(
        dir.path(),
        &[
            "--noise",
            "0.003",
            "--imu-format",
            "gyroscope",
            "--accelerometer",
            "--frame-size",
            "320x240",
        ],
    );
    let (_, _, report) = merge(dir.path(), "refined", &[]);
    assert_eq!(report["refinement"]["prior"], "gyroscope");
    assert_eq!(report["refinement"]["model"], "offset");
    let (imu, refined, _) = assert_never_worse(&report, &truth, "gyroscope");
    assert!(refined < imu, "refined {refined} against the IMU's {imu}");
    // Every frame is taken held still: each has a gravity term, whose
    // noise is the accelerometer's, 0.01 m/s^2 an axis over g (0.058
    // degrees), or down to 1 / sqrt 2 of it where a frame falls between
    // two samples and the log is interpolated.
    let frames = truth["frames"].as_array().unwrap().len();
    assert_eq!(report["refinement"]["gravity_frames"], frames);
    // Each frame says it had a term, and which matched set it is in: a
    // set when linked, numbered 0 up to the report's count of sets.
    let mut sets = 0;
    for f in report["frames"].as_array().unwrap() {
        assert_eq!(f["gravity"], true, "{f}");
        assert_eq!(f["refined"].as_bool().unwrap(), !f["set"].is_null(), "{f}");
        if let Some(s) = f["set"].as_u64() {
            sets = sets.max(s + 1);
        }
    }
    assert_eq!(report["refinement"]["sets"], sets);
    let noise = report["refinement"]["gravity_noise_deg"].as_f64().unwrap();
    let per_axis = (0.01f64 / 9.80665).to_degrees();
    println!("gravity noise {noise:.4} degrees against {per_axis:.4} a sample");
    assert!(noise > 0.6 * per_axis && noise < 1.2 * per_axis, "{noise}");
}

/// One frame per orientation (auto exposure), no sensor noise: the same
/// targets over all frames.
#[test]
fn refinement_of_an_auto_exposed_capture_holds_on_every_frame() {
    let dir = crate::common::tempdir();
    simulate(dir.path(), PROBE, &NOISY_IMU);
    let truth = read_json(&dir.path().join("truth.json"));
    let (_, _, report) = merge(dir.path(), "refined", &[]);
    assert_never_worse(&report, &truth, "auto exposure");
}

/// Writes `probe` as an EXR in `dir` and simulates a bracketed capture of
/// it with the noisy IMU and sensor noise `noise`.
fn capture_of(dir: &Path, probe: &EnvMap, noise: &str) -> PathBuf {
    let path = dir.join("probe.exr");
    write_map(probe, &path, &Default::default()).unwrap();
    let cap = dir.join("cap");
    let mut args = vec!["--exposure", WIDE_BRACKET, "--noise", noise];
    args.extend_from_slice(&NOISY_IMU);
    simulate(&cap, path.to_str().unwrap(), &args);
    cap
}

/// Nothing to match: a constant probe, and a smooth gradient whose 8-bit
/// steps make corners that move with the exposure (matched, they once
/// turned frames 4 degrees). Refinement must leave every frame within
/// 0.05 degrees of its IMU orientation, with and without sensor noise, and
/// say that nothing matched.
#[test]
fn refinement_leaves_a_capture_without_texture_where_the_imu_put_it() {
    let constant = EnvMap::from_fn(Grid::equirect(256), |_| [1.0; 3]);
    // Smooth everywhere, poles included (a term in the longitude would
    // make a pinwheel at each pole: texture, rightly matched).
    let gradient = EnvMap::from_fn(Grid::equirect(256), |d| {
        let v = 0.2 + (1.0 + d.y) + 0.3 * d.x;
        [v as f32; 3]
    });
    for (name, probe) in [("constant", &constant), ("gradient", &gradient)] {
        for noise in ["0", "0.003"] {
            let dir = crate::common::tempdir();
            let cap = capture_of(dir.path(), probe, noise);
            let (_, _, report) = merge(&cap, "m", &[]);
            let truth = read_json(&cap.join("truth.json"));
            let moved = errors(&report, &truth)
                .iter()
                .map(|e| e.2)
                .fold(0.0, f64::max);
            println!(
                "{name}, noise {noise}: refinement moved frames at most {moved:.4} deg; {}",
                report["refinement"]["why"]
            );
            assert!(
                moved <= 0.05,
                "{name}, noise {noise}: a frame moved {moved} deg"
            );
            assert_eq!(
                report["refinement"]["model"], "none",
                "{name}, noise {noise}"
            );
        }
    }
}

/// An exact IMU, the known response, the wide bracket with sensor noise
/// 0.004: refinement may move no frame by more than a fifth of a pixel
/// (0.2 x 60 / 160 = 0.075 degrees at these frames). The same for an
/// exact gyroscope's rates, whose log is then the truth to 1e-4 degrees
/// (docs/capture.md) and whose priors are that log's slerp: smoothed over
/// 50 ms like an orientation log's, the window across each arrival at a
/// view biased the bracket's priors by the corner it cuts, and
/// refinement followed them, up to 0.16 degrees.
#[test]
fn refinement_keeps_an_exact_imu() {
    let gyroscope = [
        "--imu-format",
        "gyroscope",
        "--imu-noise-deg",
        "0",
        "--imu-drift-deg",
        "0",
    ];
    for (label, extra) in [("exact IMU", &[][..]), ("exact gyroscope", &gyroscope[..])] {
        let dir = crate::common::tempdir();
        let mut args = vec!["--exposure", WIDE_BRACKET, "--noise", "0.004"];
        args.extend_from_slice(extra);
        simulate(dir.path(), PROBE, &args);
        let truth = read_json(&dir.path().join("truth.json"));
        let response = dir.path().join("response_truth.json");
        let (map, cov, report) = merge(
            dir.path(),
            "exact",
            &["--response", response.to_str().unwrap()],
        );
        let pixel = 60.0 / 160.0;
        let moved = errors(&report, &truth)
            .iter()
            .map(|e| e.2)
            .fold(0.0, f64::max);
        let (err, _) = map_error(&map, &cov, &probe());
        println!(
            "{label}: refinement moved frames at most {:.4} px; map error {err:.4}",
            moved / pixel
        );
        assert!(moved <= 0.2 * pixel, "{label}: moved {} px", moved / pixel);
        assert!(err < 0.06, "{label}: map error {err}");
    }
}

/// The report accounts for what refinement did with the IMU, and for
/// every frame: a frame it linked has an edge and inliers, a frame it did
/// not has a reason.
#[test]
fn refinement_reports_what_it_did() {
    let dir = crate::common::tempdir();
    let mut args = vec!["--exposure", WIDE_BRACKET, "--orientations", "6"];
    args.extend_from_slice(&NOISY_IMU);
    simulate(dir.path(), PROBE, &args);
    let (_, _, report) = merge(dir.path(), "m", &[]);
    let r = &report["refinement"];
    for key in [
        "model",
        "why",
        "pairs",
        "edges",
        "edges_kept",
        "sets",
        "rounds",
    ] {
        assert!(!r[key].is_null(), "refinement.{key} missing: {r}");
    }
    for f in report["frames"].as_array().unwrap() {
        let refined = f["refined"].as_bool().unwrap();
        assert_eq!(refined, f["rejected"].is_null(), "{f}");
        if refined {
            assert!(
                f["edges"].as_u64().unwrap() >= 1 && f["inliers"].as_u64().unwrap() >= 8,
                "{f}"
            );
        }
    }
}

/// The drift model's origin is the log's first sample, not the clock's
/// zero: the same capture with every time (log and frames) moved by 1.7e9
/// s, as a log stamped in Unix time is, refines to the same orientations
/// (within the rounding of the times as printed, far under 0.001 degrees)
/// with the same model.
#[test]
fn refinement_does_not_depend_on_the_clocks_origin() {
    const SHIFT: f64 = 1.7e9;
    let dir = crate::common::tempdir();
    let plain = dir.path().join("plain");
    let mut args = vec!["--exposure", WIDE_BRACKET, "--orientations", "12"];
    args.extend_from_slice(&NOISY_IMU);
    simulate(&plain, PROBE, &args);
    let shifted = dir.path().join("shifted");
    std::fs::create_dir(&shifted).unwrap();
    for entry in std::fs::read_dir(&plain).unwrap() {
        let p = entry.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, shifted.join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::create_dir(shifted.join("frames")).unwrap();
    for entry in std::fs::read_dir(plain.join("frames")).unwrap() {
        let p = entry.unwrap().path();
        std::fs::copy(&p, shifted.join("frames").join(p.file_name().unwrap())).unwrap();
    }
    let mut doc = read_json(&shifted.join("capture.json"));
    let imu_name = doc["imu"].as_str().unwrap().to_string();
    for f in doc["frames"].as_array_mut().unwrap() {
        let t = f["t"].as_f64().unwrap();
        f["t"] = serde_json::json!(t + SHIFT);
    }
    std::fs::write(
        shifted.join("capture.json"),
        serde_json::to_string_pretty(&doc).unwrap(),
    )
    .unwrap();
    let log = std::fs::read_to_string(plain.join(&imu_name)).unwrap();
    let moved: String = log
        .lines()
        .map(|line| match line.split_once(',') {
            Some((t, rest)) if t.trim().parse::<f64>().is_ok() => {
                format!("{:.9},{rest}\n", t.trim().parse::<f64>().unwrap() + SHIFT)
            }
            _ => format!("{line}\n"),
        })
        .collect();
    std::fs::write(shifted.join(&imu_name), moved).unwrap();
    let (_, _, a) = merge(&plain, "m", &[]);
    let (_, _, b) = merge(&shifted, "m", &[]);
    assert_eq!(a["refinement"]["model"], b["refinement"]["model"]);
    let worst = a["frames"]
        .as_array()
        .unwrap()
        .iter()
        .zip(b["frames"].as_array().unwrap())
        .map(|(x, y)| angle(quat(&x["q_refined"]), quat(&y["q_refined"])))
        .fold(0.0, f64::max);
    println!(
        "clock moved by {SHIFT} s: refined orientations differ by at most {worst:.2e} deg; model {}",
        a["refinement"]["model"]
    );
    assert!(worst < 1e-3, "{worst} deg");
}
