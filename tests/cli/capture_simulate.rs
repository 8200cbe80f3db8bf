//! `capture-simulate`'s lenses, vignetting and panoramic head (issue 23)
//! as a user runs them: what `capture.json` and the frames hold, measured
//! against formulas written here from the issue (OpenCV's, Hugin's, the
//! head's `R_y(yaw) R_x(pitch) R_z(roll)`), not from the library's
//! helpers; and the flags that do not go together as usage errors.

use crate::common::capture::{read_json, simulate, PROBE, WIDE_BRACKET};
use crate::common::scene::{rgb8, write_env};
use crate::common::{assert_usage_error, run, tempdir, SIMULATE};
use glam::{DQuat, DVec3};
use lightprobe::envmap::{EnvMap, Grid};
use serde_json::Value;
use std::path::Path;

/// A quaternion `[w, x, y, z]` as truth.json writes it.
fn quat(v: &Value) -> DQuat {
    let t: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    DQuat::from_xyzw(t[1], t[2], t[3], t[0])
}

/// The head orientation, `R_y(yaw) R_x(pitch) R_z(roll)`, degrees.
fn head(yaw: f64, pitch: f64, roll: f64) -> DQuat {
    DQuat::from_rotation_y(yaw.to_radians())
        * DQuat::from_rotation_x(pitch.to_radians())
        * DQuat::from_rotation_z(roll.to_radians())
}

/// The angle between two orientations, radians, from the vector part of
/// `a b^-1` (precise near 0, where an arc cosine is not).
fn angle(a: DQuat, b: DQuat) -> f64 {
    let d = a * b.inverse();
    2.0 * d.xyz().length().atan2(d.w.abs())
}

/// A frame's code, read back as linear exposure through gamma 2.2.
fn linear(code: u8) -> f64 {
    (f64::from(code) / 255.0).powf(2.2)
}

/// A frame's `(px, py)` channel `c`.
fn code(frame: &[u8], width: usize, px: usize, py: usize, c: usize) -> u8 {
    frame[3 * (py * width + px) + c]
}

/// The stated pose of a frame of capture.json: yaw, pitch, roll.
fn stated(f: &Value) -> (f64, f64, f64) {
    let a = |k: &str| f[k].as_f64().unwrap_or_else(|| panic!("{k} in {f}"));
    (a("yaw_deg"), a("pitch_deg"), a("roll_deg"))
}

/// (a) A 180-degree fisheye on head:6 with the wide bracket: 8 views of 3
/// frames, capture.json with the distortion, the field and the circle
/// (the largest that fits a 160 x 120 frame: radius 60), each frame's
/// pose and no IMU; with noise 0, every pixel wholly outside the circle
/// (its nearest point over 60 pixels from the centre (80, 60)) is 0 in
/// every frame and channel, and the centre is not.
#[test]
fn a_fisheye_on_a_panoramic_head() {
    let dir = tempdir();
    let cap = dir.path().join("cap");
    simulate(
        &cap,
        PROBE,
        &[
            "--lens",
            "fisheye:0,0,0,0",
            "--hfov-deg",
            "180",
            "--rig",
            "head:6",
            "--exposure",
            WIDE_BRACKET,
        ],
    );
    let json = read_json(&cap.join("capture.json"));
    let camera = &json["camera"];
    assert_eq!(camera["fov_deg"], 180.0);
    assert_eq!(camera["distortion"]["model"], "fisheye");
    assert_eq!(camera["distortion"]["circle_radius_px"], 60.0);
    for k in ["k1", "k2", "k3", "k4"] {
        assert_eq!(camera["distortion"][k], 0.0, "{k}");
    }
    assert!(camera.get("hfov_deg").is_none() && camera.get("cx").is_none());
    assert!(json.get("imu").is_none(), "{json}");
    assert!(!cap.join("imu.csv").exists());
    let frames = json["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 8 * 3);
    let truth = read_json(&cap.join("truth.json"));
    let truth_frames = truth["frames"].as_array().unwrap();
    assert_eq!(truth_frames.len(), 24);
    let mut settings: Vec<(f64, f64)> = (0..6).map(|k| (60.0 * k as f64, 0.0)).collect();
    settings.extend([(0.0, 90.0), (0.0, -90.0)]);
    for (k, f) in frames.iter().enumerate() {
        let (yaw, pitch) = settings[k / 3];
        assert_eq!(stated(f), (yaw, pitch, 0.0), "frame {k}");
        assert!(
            f.get("t").is_none() && f.get("pose_sigma_deg").is_none(),
            "{f}"
        );
        let q = quat(&truth_frames[k]["q_wxyz"]);
        assert!(angle(q, head(yaw, pitch, 0.0)) < 1e-12, "frame {k}");
    }
    let (w, h, r) = (160usize, 120usize, 60.0f64);
    let outside = |px: usize, py: usize| {
        let nx = (80.0f64).clamp(px as f64, px as f64 + 1.0);
        let ny = (60.0f64).clamp(py as f64, py as f64 + 1.0);
        (nx - 80.0).hypot(ny - 60.0) > r
    };
    let count = (0..h)
        .flat_map(|py| (0..w).map(move |px| (px, py)))
        .filter(|&(px, py)| outside(px, py))
        .count();
    // The frame is 19200 pixels, the disc about pi 60^2 = 11310.
    assert!((7500..8000).contains(&count), "{count}");
    for (k, f) in frames.iter().enumerate() {
        let codes = rgb8(&cap.join(f["file"].as_str().unwrap()));
        for py in 0..h {
            for px in (0..w).filter(|&px| outside(px, py)) {
                for c in 0..3 {
                    assert_eq!(code(&codes, w, px, py, c), 0, "frame {k} ({px}, {py})");
                }
            }
        }
        if k % 3 == 0 {
            assert!(
                code(&codes, w, 80, 60, 1) > 0,
                "frame {k}'s centre is black"
            );
        }
    }
}

/// OpenCV's pixel of camera-space direction `c` through a Brown-Conrady
/// lens (`calibrateCamera`'s model, written from its documentation and
/// the axes: OpenCV looks along +Z with y down, we along -Z with
/// y up; pixel centres at integers).
fn opencv_pixel(c: DVec3, k: [f64; 5], f: f64, cx: f64, cy: f64) -> (f64, f64) {
    let [k1, k2, p1, p2, k3] = k;
    let (x, y) = (c.x / -c.z, -c.y / -c.z);
    let r2 = x * x + y * y;
    let radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
    let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    (f * xd + cx, f * yd + cy)
}

/// The centroid `(u, v)` (OpenCV's pixel coordinates, centres at
/// integers) of the green linear values over `background` of a `w`-wide
/// frame, within `half` pixels of `(u0, v0)`.
fn spot_centroid(codes: &[u8], w: usize, (u0, v0): (f64, f64), half: usize) -> (f64, f64) {
    let background = linear(code(codes, w, w / 2, 400, 1));
    let (mut sum, mut su, mut sv) = (0.0, 0.0, 0.0);
    for py in (v0.round() as usize - half)..=(v0.round() as usize + half) {
        for px in (u0.round() as usize - half)..=(u0.round() as usize + half) {
            let wgt = linear(code(codes, w, px, py, 1)) - background;
            sum += wgt;
            su += wgt * px as f64;
            sv += wgt * py as f64;
        }
    }
    (su / sum, sv / sum)
}

/// (b) Brown-Conrady at a phone's k1 = 0.1, k2 = -0.2: a bright Gaussian
/// spot (sigma 0.5 degree) of a uniform probe, seen by head:1's first
/// view (looking along -Z), is where OpenCV's formula puts its direction.
/// A 640 x 480 frame at 60 degrees has f = 320 / tan 30 = 554.3 pixels;
/// the spot at (x', y') = (0.45, -0.30) (right and up) is moved by the
/// distortion 1.2 % outwards, (3.03, -2.02) pixels from its pinhole
/// place. The same capture through a pinhole gives that place: the spot
/// moves between the two frames by the formula's shift within 0.1 pixel.
/// Each centroid also lies within 0.25 pixel of the formula's point: a
/// blob 28 degrees off the axis is imaged larger on its outer side
/// (x = f tan theta), which moves its centroid outwards by about 1.5
/// sigma^2 x'' + sigma^2 tan(theta) x' = 0.09 + 0.03 pixel (x' = f
/// sec^2 theta, x'' = 2 f tan theta sec^2 theta), the same in both
/// frames to a few hundredths; the probe's texels (0.18 degree) and the
/// codes' rounding move it by less.
#[test]
fn brown_conrady_pixels_are_where_opencv_puts_them() {
    let dir = tempdir();
    let c = DVec3::new(0.45, 0.30, -1.0).normalize();
    let sigma = 0.5f64.to_radians();
    let probe = EnvMap::from_fn(Grid::equirect(1024), |d| {
        let a = d.normalize().dot(c).clamp(-1.0, 1.0).acos();
        let v = (1.0 + 4.0 * (-a * a / (2.0 * sigma * sigma)).exp()) as f32;
        [v; 3]
    });
    let probe = write_env(dir.path(), "spot.exr", &probe);
    let (w, f) = (640usize, 320.0 / 30f64.to_radians().tan());
    let k = [0.1, -0.2, 0.0, 0.0, 0.0];
    let (u, v) = opencv_pixel(c, k, f, 319.5, 239.5);
    let (u0, v0) = opencv_pixel(c, [0.0; 5], f, 319.5, 239.5);
    assert!(
        (u - u0 - 3.03).abs() < 0.01 && (v - v0 + 2.02).abs() < 0.01,
        "{u} {v} {u0} {v0}"
    );
    let mut centroids = Vec::new();
    for (name, lens) in [
        ("bc", "brown-conrady:0.1,-0.2,0,0,0"),
        ("pinhole", "pinhole"),
    ] {
        let cap = dir.path().join(name);
        simulate(
            &cap,
            probe.to_str().unwrap(),
            &["--lens", lens, "--frame-size", "640x480", "--rig", "head:1"],
        );
        let truth = read_json(&cap.join("truth.json"));
        assert!(angle(quat(&truth["frames"][0]["q_wxyz"]), DQuat::IDENTITY) < 1e-12);
        let codes = rgb8(&cap.join("frames/0000.png"));
        // The peak is not clipped: 5 times the background at 0.18 is 0.9.
        assert!(codes.iter().all(|&z| z < 255));
        centroids.push(spot_centroid(&codes, w, (u, v), 30));
    }
    let json = read_json(&dir.path().join("bc/capture.json"));
    let d = &json["camera"]["distortion"];
    assert_eq!(
        (d["model"].as_str(), d["k1"].as_f64(), d["k2"].as_f64()),
        (Some("brown-conrady"), Some(0.1), Some(-0.2))
    );
    assert_eq!(json["camera"]["hfov_deg"], 60.0);
    let [(bu, bv), (pu, pv)] = [centroids[0], centroids[1]];
    let shift = ((bu - pu) - (u - u0), (bv - pv) - (v - v0));
    assert!(
        shift.0.hypot(shift.1) < 0.1,
        "the spot moved by ({:.3}, {:.3}), OpenCV's formula says ({:.3}, {:.3})",
        bu - pu,
        bv - pv,
        u - u0,
        v - v0
    );
    assert!(
        (bu - u).hypot(bv - v) < 0.25 && (pu - u0).hypot(pv - v0) < 0.25,
        "spots at ({bu:.2}, {bv:.2}) and ({pu:.2}, {pv:.2}), OpenCV's ({u:.2}, {v:.2}) and ({u0:.2}, {v0:.2})"
    );
}

/// (c) Coefficients that fold the image, a field a pinhole cannot have, a
/// vignetting gain that reaches 0 and flags of the other rig: each is
/// exit 2 with one line naming the flags, and nothing is written.
#[test]
fn lens_and_rig_usage_errors() {
    let dir = tempdir();
    let out = dir.path().join("cap");
    let cases: [(&[&str], &str); 9] = [
        (
            &["--lens", "brown-conrady:-2,0,0,0,0", "--hfov-deg", "120"],
            "--lens brown-conrady:-2,0,0,0,0 --hfov-deg 120 --frame-size 160x120: camera.distortion: these brown-conrady coefficients fold the image",
        ),
        (
            &["--lens", "fisheye:-0.5,0,0,0", "--hfov-deg", "300"],
            "fisheye coefficients fold the image",
        ),
        (&["--lens", "brown-conrady:0.1,-0.2"], "brown-conrady takes five"),
        (&["--hfov-deg", "200"], "--hfov-deg 200 is wider than a pinhole lens"),
        (&["--vignetting", "-1.5,0,0"], "camera.vignetting [-1.5, 0.0, 0.0] makes the gain 0 or negative"),
        (&["--rig", "head:6", "--path", "spiral"], "--path is a sweep's"),
        (&["--rig", "head:6", "--orientations", "3"], "--orientations is a sweep's"),
        (&["--rig", "head:6", "--imu-noise-deg", "1"], "--imu-noise-deg is a sweep's"),
        (&["--pose-noise-deg", "0"], "--pose-noise-deg is a panoramic head's"),
    ];
    for (extra, says) in cases {
        let mut args = vec![
            PROBE,
            "-o",
            out.to_str().unwrap(),
            "--frame-size",
            "160x120",
        ];
        args.extend_from_slice(extra);
        assert_usage_error(&run(SIMULATE, &args), says);
        assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    }
    let mut args = vec![PROBE, "-o", out.to_str().unwrap(), "--frame-size", "16x12"];
    args.extend_from_slice(&["--rig", "head:2", "--imu-drift-deg", "1"]);
    assert_usage_error(&run(SIMULATE, &args), "--imu-drift-deg is a sweep's");
}

/// Hugin's gain at pixel `(px, py)`'s centre of a `w x h` frame, on
/// paper: `1 + v1 r^2`, `r` the distance from the centre over the
/// half-diagonal.
fn hugin_gain(v1: f64, w: usize, h: usize, px: usize, py: usize) -> f64 {
    let (x, y) = (
        px as f64 + 0.5 - w as f64 / 2.0,
        py as f64 + 0.5 - h as f64 / 2.0,
    );
    let r2 = (x * x + y * y) / ((w * w + h * h) as f64 / 4.0);
    1.0 + v1 * r2
}

/// (d) Vignetting -0.3, 0, 0 on a uniform probe of 1, noise 0, gamma 2.2,
/// at 4 times the auto exposure: the frame's linear values are the gain,
/// times the exposure 4 x 0.18 / (mean gain over the frame), the auto
/// exposure metering the vignetted image. On a 160 x 120 frame (half
/// diagonal 100) the corner pixels' centres are 99.30 from the centre,
/// gain 0.7042; the centre pixels' 0.71, gain 0.99998; the mean gain is
/// 1 - 0.3 (160^2 / 12 + 120^2 / 12) / 100^2 = 0.9, so the centre's linear
/// value is 0.8 (code 230) and the corners' 0.563 (code 196). A code is
/// rounded by 0.5 at most, 0.56 % of a linear value at code 196 (2.2 x
/// 0.5 / 196): each is its value on paper within 0.6 %, and the corner
/// over the centre is 0.7042 within 1.2 % (without the vignetting it
/// would be 1).
#[test]
fn vignetting_darkens_the_corners_by_hugins_gain() {
    let dir = tempdir();
    let probe = write_env(
        dir.path(),
        "flat.exr",
        &EnvMap::constant(Grid::equirect(16), [1.0; 3]),
    );
    let cap = dir.path().join("cap");
    simulate(
        &cap,
        probe.to_str().unwrap(),
        &[
            "--vignetting",
            "-0.3,0,0",
            "--orientations",
            "1",
            "--exposure",
            "bracket:4",
        ],
    );
    let json = read_json(&cap.join("capture.json"));
    assert_eq!(
        json["camera"]["vignetting"],
        serde_json::json!([-0.3, 0.0, 0.0])
    );
    let (w, h) = (160usize, 120usize);
    let codes = rgb8(&cap.join("frames/0000.png"));
    let mean_gain = (0..h)
        .flat_map(|py| (0..w).map(move |px| hugin_gain(-0.3, w, h, px, py)))
        .sum::<f64>()
        / (w * h) as f64;
    let t = 4.0 * 0.18 / mean_gain;
    let corners = [(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)];
    let centres = [(79, 59), (80, 59), (79, 60), (80, 60)];
    let mean = |px: &[(usize, usize)]| {
        px.iter()
            .map(|&(x, y)| {
                (0..3)
                    .map(|c| linear(code(&codes, w, x, y, c)))
                    .sum::<f64>()
                    / 3.0
            })
            .sum::<f64>()
            / px.len() as f64
    };
    let (corner, centre) = (mean(&corners), mean(&centres));
    let g_corner = hugin_gain(-0.3, w, h, 0, 0);
    let g_centre = hugin_gain(-0.3, w, h, 79, 59);
    assert!((g_corner - 0.7042).abs() < 1e-4, "{g_corner}");
    let ratio = corner / centre;
    assert!(
        (ratio / (g_corner / g_centre) - 1.0).abs() < 0.012,
        "{ratio}"
    );
    assert!(
        (corner / (t * g_corner) - 1.0).abs() < 0.006,
        "{corner} {}",
        t * g_corner
    );
    assert!(
        (centre / (t * g_centre) - 1.0).abs() < 0.006,
        "{centre} {}",
        t * g_centre
    );
}

/// The stated poses of head:200 (202 views of one frame on 8 x 8 frames)
/// and their angles from the truth, radians.
fn stated_errors(dir: &Path, noise: &str) -> (Vec<Value>, Vec<f64>) {
    simulate(
        dir,
        PROBE,
        &[
            "--rig",
            "head:200",
            "--frame-size",
            "8x8",
            "--pose-noise-deg",
            noise,
        ],
    );
    let json = read_json(&dir.join("capture.json"));
    let truth = read_json(&dir.join("truth.json"));
    let frames = json["frames"].as_array().unwrap().clone();
    let errors = frames
        .iter()
        .zip(truth["frames"].as_array().unwrap())
        .map(|(f, t)| {
            let (yaw, pitch, roll) = stated(f);
            angle(head(yaw, pitch, roll), quat(&t["q_wxyz"]))
        })
        .collect();
    (frames, errors)
}

/// (e) Pose noise 2 degrees: the stated poses' angles from truth.json have
/// an RMS of 2 degrees. Each squared angle is (A^2 / 3) chi-square(3)
/// (mean A^2, variance 2 A^4 / 3), so the mean square of m = 202 views
/// has a relative spread of sqrt(2 / (3 m)) = 0.057: within 25 % of A^2
/// is over 4 spreads. pose_sigma_deg states A. With 0 the stated poses
/// are the head's settings, number for number, and the truth is exactly
/// their rotation.
#[test]
fn head_pose_noise_has_the_rms_angle_asked() {
    let dir = tempdir();
    let (frames, errors) = stated_errors(&dir.path().join("noisy"), "2");
    assert_eq!(errors.len(), 202);
    let a = 2f64.to_radians();
    let ms = errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64;
    assert!(
        (ms / (a * a) - 1.0).abs() < 0.25,
        "RMS {} degrees",
        ms.sqrt().to_degrees()
    );
    assert!(frames.iter().all(|f| f["pose_sigma_deg"] == 2.0));
    let (frames, errors) = stated_errors(&dir.path().join("exact"), "0");
    for (k, (f, e)) in frames.iter().zip(&errors).enumerate() {
        let want = match k {
            200 => (0.0, 90.0, 0.0),
            201 => (0.0, -90.0, 0.0),
            k => (360.0 * k as f64 / 200.0, 0.0, 0.0),
        };
        assert_eq!(stated(f), want, "frame {k}");
        assert!(f.get("pose_sigma_deg").is_none(), "{f}");
        assert!(*e < 1e-12, "frame {k}: {e}");
    }
}

// Issue 24: the phone cases. Every expectation is written here from the
// issue's definitions (R_log = M^-1 R_cam C^-1 with M = R_x(-90 deg),
// EXIF 2.3's orientation tag), not from the simulator's helpers; the
// round trips go through capture-merge's own readers.

/// `R_x(deg)`, `R_y(deg)`, `R_z(deg)`.
fn rx(deg: f64) -> DQuat {
    DQuat::from_rotation_x(deg.to_radians())
}
fn ry(deg: f64) -> DQuat {
    DQuat::from_rotation_y(deg.to_radians())
}
fn rz(deg: f64) -> DQuat {
    DQuat::from_rotation_z(deg.to_radians())
}

/// The rows of a CSV log after its header, as numbers, and the header.
fn csv_rows(path: &Path) -> (String, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let rows = lines
        .map(|l| l.split(',').map(|f| f.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

/// A simulated capture merged unrefined through its own true response:
/// the truth's and the report's frames (the report's `q_imu` is the
/// orientation the merge read from the log at each frame's time).
fn merged_unrefined(cap: &Path) -> (Vec<DQuat>, Vec<DQuat>) {
    let r = cap.join("response_truth.json");
    let (_, _, report) = crate::common::capture::merge(
        cap,
        "merged",
        &["--response", r.to_str().unwrap(), "--refine", "none"],
    );
    let truth = read_json(&cap.join("truth.json"));
    let t = truth["frames"].as_array().unwrap();
    let m = report["frames"].as_array().unwrap();
    assert_eq!(t.len(), m.len());
    (
        t.iter().map(|f| quat(&f["q_wxyz"])).collect(),
        m.iter().map(|f| quat(&f["q_imu"])).collect(),
    )
}

/// The largest angle between `R_y(yaw) q_true` and the merge's `q_imu`
/// over the frames, degrees.
fn worst_deg(truth: &[DQuat], merged: &[DQuat], yaw_deg: f64) -> f64 {
    truth
        .iter()
        .zip(merged)
        .map(|(&t, &m)| angle(ry(yaw_deg) * t, m).to_degrees())
        .fold(0.0, f64::max)
}

/// (f) An Android rotation-vector log of a phone held in landscape-left:
/// capture.json names the format and the camera's place, the log's times
/// are integer nanoseconds 10^7 apart, and its sample at 0.1 s (view 0's
/// first frame, held, no noise) is by hand `R_x(90) q_0 R_z(90)` (M^-1 =
/// R_x(90); landscape-left is C = R_z(-90)), scalar last and made
/// non-negative. Merged, every frame's orientation is its truth within
/// 1e-5 degrees (the log's nine decimals).
#[test]
fn an_android_log_in_landscape_on_paper_and_merged() {
    let dir = tempdir();
    let cap = dir.path().join("cap");
    simulate(
        &cap,
        PROBE,
        &[
            "--imu-format",
            "android-rotation-vector",
            "--camera-to-device",
            "rear-landscape-left",
            "--orientations",
            "6",
        ],
    );
    let json = read_json(&cap.join("capture.json"));
    assert_eq!(json["imu"], "imu.csv");
    assert_eq!(json["imu_format"], "android-rotation-vector");
    assert_eq!(json["camera_to_device"], "rear-landscape-left");
    let (header, rows) = csv_rows(&cap.join("imu.csv"));
    assert_eq!(header, "timestamp_ns,x,y,z,w");
    let text = std::fs::read_to_string(cap.join("imu.csv")).unwrap();
    for (k, line) in text.lines().skip(1).enumerate() {
        let ns = line.split(',').next().unwrap();
        assert_eq!(ns, (k as u64 * 10_000_000).to_string(), "row {k}");
    }
    let truth = read_json(&cap.join("truth.json"));
    assert_eq!(truth["imu_format"], "android-rotation-vector");
    assert_eq!(truth["camera_to_device"], "rear-landscape-left");
    assert!(truth.get("log_world_yaw_deg").is_none(), "{truth}");
    let q0 = quat(&truth["frames"][0]["q_wxyz"]);
    let mut want = rx(90.0) * q0 * rz(90.0);
    if want.w < 0.0 {
        want = -want;
    }
    let r = &rows[10];
    assert_eq!(r[0], 1e8);
    let got = DQuat::from_xyzw(r[1], r[2], r[3], r[4]);
    assert!(
        (got - want).length() < 2e-9,
        "row at 0.1 s {got}, by hand {want}"
    );
    let (t, m) = merged_unrefined(&cap);
    let worst = worst_deg(&t, &m, 0.0);
    assert!(worst < 1e-5, "{worst} degrees");
}

/// (g) The logs of an arbitrary yaw: Android's game rotation vector (the
/// front camera) and Core Motion's attitude (`t,x,y,z,w`, seconds) write
/// the world turned by truth.json's log_world_yaw_deg about its z, so a
/// merge's orientations are `R_y(yaw) q_true` (within 1e-5 degrees), and
/// not `q_true` (the yaw drawn is over a degree from 0 for seed 1).
#[test]
fn logs_of_an_arbitrary_yaw_merge_turned_by_the_recorded_yaw() {
    let dir = tempdir();
    for (format, c2d, header) in [
        (
            "android-game-rotation-vector",
            "front-portrait",
            "timestamp_ns,x,y,z,w",
        ),
        ("ios-attitude", "rear-portrait", "t,x,y,z,w"),
    ] {
        let cap = dir.path().join(format);
        simulate(
            &cap,
            PROBE,
            &[
                "--imu-format",
                format,
                "--camera-to-device",
                c2d,
                "--orientations",
                "6",
            ],
        );
        assert_eq!(csv_rows(&cap.join("imu.csv")).0, header);
        let json = read_json(&cap.join("capture.json"));
        assert_eq!(json["imu_format"], format);
        let truth = read_json(&cap.join("truth.json"));
        let yaw = truth["log_world_yaw_deg"].as_f64().unwrap();
        assert!((0.0..360.0).contains(&yaw), "{yaw}");
        let (t, m) = merged_unrefined(&cap);
        let worst = worst_deg(&t, &m, yaw);
        assert!(worst < 1e-5, "{format}: {worst} degrees");
        let unturned = worst_deg(&t, &m, 0.0);
        assert!(unturned > 1.0, "{format}: {unturned}");
    }
}

/// (h) A gyroscope log: `t,wx,wy,wz`, the device still (every rate 0 with
/// no noise and no drift) over the reader's 1 s still interval, the first
/// frame after it; merged, every frame within 1e-4 degrees of its truth
/// (the device starts at the identity, the reader's start without an
/// accelerometer). With --accelerometer in landscape-right (C = R_z(90)):
/// acc.csv's first sample is gravity's reaction in device axes, by hand
/// C q_0^-1 (0, 9.80665, 0) with q_0 view 0 (the device starts still
/// there), capture.json names it, and the merge (tilt from gravity, the
/// yaw of view 0, 0 on the rings path) is within 1e-4 degrees. With a
/// drift of 3 degrees the rates are offset by one constant bias of
/// 3 degrees over the log's length (rad/s), which the reader's still
/// interval removes: still within 1e-4 degrees. (The accelerometer's
/// noise is 0 here: its default is the next test's.)
#[test]
fn gyroscope_logs_start_still_and_merge_to_the_truth() {
    let dir = tempdir();
    let cap = dir.path().join("gyro");
    simulate(
        &cap,
        PROBE,
        &["--imu-format", "gyroscope", "--orientations", "5"],
    );
    let (header, rows) = csv_rows(&cap.join("imu.csv"));
    assert_eq!(header, "t,wx,wy,wz");
    for r in rows.iter().take_while(|r| r[0] <= 1.0) {
        assert!(r[1..].iter().all(|&w| w == 0.0), "{r:?}");
    }
    let json = read_json(&cap.join("capture.json"));
    assert_eq!(json["imu_format"], "gyroscope");
    assert!(json.get("accelerometer").is_none(), "{json}");
    assert!(json["frames"][0]["t"].as_f64().unwrap() > 1.0);
    assert!(!cap.join("acc.csv").exists());
    let (t, m) = merged_unrefined(&cap);
    let worst = worst_deg(&t, &m, 0.0);
    assert!(worst < 1e-4, "gyroscope: {worst} degrees");

    let cap = dir.path().join("gyro_acc");
    simulate(
        &cap,
        PROBE,
        &[
            "--imu-format",
            "gyroscope",
            "--accelerometer",
            "--accelerometer-noise",
            "0",
            "--camera-to-device",
            "rear-landscape-right",
            "--orientations",
            "5",
        ],
    );
    let json = read_json(&cap.join("capture.json"));
    assert_eq!(json["accelerometer"], "acc.csv");
    assert_eq!(json["camera_to_device"], "rear-landscape-right");
    let (header, acc) = csv_rows(&cap.join("acc.csv"));
    assert_eq!(header, "t,ax,ay,az");
    let truth = read_json(&cap.join("truth.json"));
    assert_eq!(truth["accelerometer"], true);
    assert_eq!(truth["log_world_yaw_deg"], 0.0);
    let q0 = quat(&truth["frames"][0]["q_wxyz"]);
    let want = rz(90.0) * (q0.inverse() * DVec3::Y) * 9.80665;
    let got = DVec3::new(acc[0][1], acc[0][2], acc[0][3]);
    assert!((got - want).length() < 1e-8, "{got} {want}");
    let (t, m) = merged_unrefined(&cap);
    let worst = worst_deg(&t, &m, 0.0);
    assert!(worst < 1e-4, "gyroscope with gravity: {worst} degrees");

    let cap = dir.path().join("gyro_drift");
    simulate(
        &cap,
        PROBE,
        &[
            "--imu-format",
            "gyroscope",
            "--imu-drift-deg",
            "3",
            "--orientations",
            "5",
        ],
    );
    let (_, rows) = csv_rows(&cap.join("imu.csv"));
    let length = rows.last().unwrap()[0];
    let bias = DVec3::new(rows[0][1], rows[0][2], rows[0][3]);
    assert!(
        (bias.length() - 3f64.to_radians() / length).abs() < 1e-8,
        "{bias} over {length} s"
    );
    for r in rows.iter().take_while(|r| r[0] <= 1.0) {
        assert!((DVec3::new(r[1], r[2], r[3]) - bias).length() < 1e-8);
    }
    let (t, m) = merged_unrefined(&cap);
    let worst = worst_deg(&t, &m, 0.0);
    assert!(worst < 1e-4, "gyroscope with a bias: {worst} degrees");
}

/// (i) --motion sweep:30:0 (instant turns) with a bracket of three: the
/// frames of a bracket are stamped 0.04 s apart and their true
/// orientations are 30 x 0.04 = 1.2 degrees apart (the sweep's constant
/// angular speed; the last view, where the sweep stops, aside). Merged, the log's orientation at
/// each frame's time is its truth (median under 1e-3 degrees: the
/// gyroscope's sample straddling a corner of the path turns about the
/// mean of the two rates at once rather than one after the other, off by
/// about |w1 x w2| dt^2 / 8, 2e-4 degrees at 30 deg/s and a right-angle
/// corner; the merge's smoothing of the log cuts the corners at the
/// frames taken as it passes a view, by under 0.15 degrees), in the
/// lightprobe format and the gyroscope's. The default sweep:30 records its
/// turn of 0.2 s and merges the same way (its frames, taken inside their
/// view's turn, are not 1.2 degrees apart).
#[test]
fn a_sweep_takes_its_brackets_on_the_move() {
    let dir = tempdir();
    for (format, motion) in [
        ("lightprobe", "sweep:30:0"),
        ("gyroscope", "sweep:30:0"),
        ("lightprobe", "sweep:30"),
    ] {
        let cap = dir.path().join(format!("{format}{}", motion.len()));
        simulate(
            &cap,
            PROBE,
            &[
                "--imu-format",
                format,
                "--motion",
                motion,
                "--exposure",
                "bracket:4,1,0.25",
                "--orientations",
                "6",
            ],
        );
        let json = read_json(&cap.join("capture.json"));
        let truth = read_json(&cap.join("truth.json"));
        let instant = motion.ends_with(":0");
        let recorded = if instant {
            "sweep:30:0"
        } else {
            "sweep:30:0.2"
        };
        assert_eq!(truth["motion"], recorded);
        let stamps: Vec<f64> = json["frames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["t"].as_f64().unwrap())
            .collect();
        let q: Vec<DQuat> = truth["frames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| quat(&f["q_wxyz"]))
            .collect();
        assert_eq!(q.len(), 18);
        for view in 0..5 {
            if !instant {
                break;
            }
            for b in 0..2 {
                let k = 3 * view + b;
                assert!((stamps[k + 1] - stamps[k] - 0.04).abs() < 1e-9);
                let a = angle(q[k], q[k + 1]).to_degrees();
                assert!((a - 1.2).abs() < 1e-6, "{format} frames {k}: {a}");
            }
        }
        let (t, m) = merged_unrefined(&cap);
        let mut errors: Vec<f64> = t
            .iter()
            .zip(&m)
            .map(|(&a, &b)| angle(a, b).to_degrees())
            .collect();
        errors.sort_by(f64::total_cmp);
        assert!(errors[errors.len() / 2] < 1e-3, "{format}: {errors:?}");
        assert!(errors[errors.len() - 1] < 0.15, "{format}: {errors:?}");
    }
}

/// (j) --time-offset 0.05 on a sweep at 30 deg/s (instant turns, so that
/// the speed is 30 deg/s at every frame): the views come 0.05 s
/// later on the IMU's clock (so every stamp stays inside the log) and are
/// stamped 0.05 s early, so the stamps and true orientations are those
/// without it and the log is the same 0.05 s later; truth.json records
/// time_offset_s and capture.json does not;
/// merged as stamped, each frame is placed where the camera was 0.05 s
/// earlier, 30 x 0.05 = 1.5 degrees back along the sweep: the median
/// error is 1.5 degrees within 0.05. Merged with `--time-offset 0.05`
/// (the reader's convention, issue 24's), each frame is where it was
/// taken again.
#[test]
fn a_clock_offset_shifts_the_stamps_and_misplaces_a_sweep() {
    let dir = tempdir();
    let args = |offset: &'static str| {
        vec![
            "--motion",
            "sweep:30:0",
            "--orientations",
            "8",
            "--time-offset",
            offset,
        ]
    };
    let (plain, late) = (dir.path().join("plain"), dir.path().join("late"));
    simulate(&plain, PROBE, &args("0"));
    simulate(&late, PROBE, &args("0.05"));
    let stamps = |cap: &Path| -> Vec<f64> {
        read_json(&cap.join("capture.json"))["frames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["t"].as_f64().unwrap())
            .collect()
    };
    // The views come 0.05 s later on the IMU's clock (so that every stamp
    // stays inside the log) and are stamped 0.05 s early: the same stamps,
    // the same true orientations, and a log that reads at t what the
    // plain one reads at t - 0.05.
    for (a, b) in stamps(&plain).iter().zip(stamps(&late)) {
        assert!((a - b).abs() < 1e-9, "{a} {b}");
    }
    assert_eq!(
        read_json(&plain.join("truth.json"))["frames"],
        read_json(&late.join("truth.json"))["frames"]
    );
    let rows = |cap: &Path| -> Vec<String> {
        std::fs::read_to_string(cap.join("imu.csv"))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split_once(',').unwrap().1.to_string())
            .collect()
    };
    let (p, l) = (rows(&plain), rows(&late));
    // 100 Hz: five samples later, the same orientations.
    assert_eq!(p[10..20], l[15..25]);
    let json = read_json(&late.join("capture.json"));
    assert!(json.get("time_offset_s").is_none(), "{json}");
    assert_eq!(read_json(&late.join("truth.json"))["time_offset_s"], 0.05);
    let (t, m) = merged_unrefined(&late);
    let mut errors: Vec<f64> = t
        .iter()
        .zip(&m)
        .map(|(&a, &b)| angle(a, b).to_degrees())
        .collect();
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    assert!((median - 1.5).abs() < 0.05, "{errors:?}");
    // Told the offset, the merge places every frame where it was taken,
    // as the sweep without an offset (a test above): the same sign.
    let r = late.join("response_truth.json");
    let (_, _, report) = crate::common::capture::merge(
        &late,
        "told",
        &[
            "--response",
            r.to_str().unwrap(),
            "--refine",
            "none",
            "--time-offset",
            "0.05",
        ],
    );
    let mut told: Vec<f64> = t
        .iter()
        .zip(report["frames"].as_array().unwrap())
        .map(|(&a, f)| angle(a, quat(&f["q_imu"])).to_degrees())
        .collect();
    told.sort_by(f64::total_cmp);
    assert!(told[told.len() / 2] < 1e-3, "{told:?}");
    assert!(told[told.len() - 1] < 0.15, "{told:?}");
}

/// (k) --exif-orientation 6 ("rotate 90 CW to display") on PNG frames:
/// each stored frame is the upright one (the same capture without the
/// flag) turned a quarter counter-clockwise, H wide and W tall, stored
/// pixel (x, y) being upright pixel (W-1-y, x), and its EXIF says
/// Orientation 6; with JPEG and tag 8 the file's EXIF says 8 and the
/// stored frame is 120 x 160 (read back upright, 160 x 120, by the
/// merge's reader). capture.json's camera keeps the upright size;
/// truth.json records the tag.
#[test]
fn frames_stored_with_an_exif_orientation() {
    let dir = tempdir();
    let (upright, six, eight) = (
        dir.path().join("upright"),
        dir.path().join("six"),
        dir.path().join("eight"),
    );
    simulate(&upright, PROBE, &["--orientations", "2"]);
    simulate(
        &six,
        PROBE,
        &["--orientations", "2", "--exif-orientation", "6"],
    );
    simulate(
        &eight,
        PROBE,
        &[
            "--orientations",
            "2",
            "--exif-orientation",
            "8",
            "--format",
            "jpg",
        ],
    );
    let orientation = |p: &Path| {
        let file = std::fs::File::open(p).unwrap();
        let exif = exif::Reader::new()
            .read_from_container(&mut std::io::BufReader::new(file))
            .unwrap();
        exif.get_field(exif::Tag::Orientation, exif::In::PRIMARY)
            .unwrap()
            .value
            .get_uint(0)
    };
    let (w, h) = (160usize, 120usize);
    for k in 0..2 {
        let name = format!("frames/{k:04}.png");
        let u = rgb8(&upright.join(&name));
        let stored = image::open(six.join(&name)).unwrap().into_rgb8();
        assert_eq!(stored.dimensions(), (h as u32, w as u32));
        let s = stored.into_raw();
        for y in 0..w {
            for x in 0..h {
                for c in 0..3 {
                    assert_eq!(
                        s[3 * (y * h + x) + c],
                        u[3 * (x * w + (w - 1 - y)) + c],
                        "frame {k} stored ({x}, {y})"
                    );
                }
            }
        }
        assert_eq!(orientation(&six.join(&name)), Some(6));
        let jpg = eight.join(format!("frames/{k:04}.jpg"));
        assert_eq!(orientation(&jpg), Some(8));
        assert_eq!(
            image::open(&jpg).unwrap().into_rgb8().dimensions(),
            (h as u32, w as u32)
        );
        // The merge's reader turns it upright: the camera's size again.
        let read = lightprobe::io::read_frame(&jpg, &lightprobe::io::Limits::default()).unwrap();
        assert_eq!((read.width, read.height), (w, h));
    }
    let json = read_json(&six.join("capture.json"));
    assert_eq!(
        (
            json["camera"]["width"].as_u64(),
            json["camera"]["height"].as_u64()
        ),
        (Some(160), Some(120))
    );
    assert_eq!(read_json(&six.join("truth.json"))["exif_orientation"], 6);
}

/// The accelerometer's defaults: white noise of 0.01 m/s^2 per sample
/// and axis, so over the still second (the device at rest at view 0,
/// reading a constant) the readings' spread about their mean is 0.01
/// (pooled over the three axes, about 300 draws: within 15 %, three and
/// a half times the estimate's own 4 %); `truth.json` records the
/// noise and the lever arm, 0.3 m. With `--lever-arm 0` and no noise,
/// each frame's reading (the log interpolated at its time) is gravity's
/// reaction at its true orientation within 0.01 degrees (the device turns
/// about its own centre; interpolating a reading that turns 0.3 degrees
/// a sample costs a few millionths); with the default lever arm some
/// frame's reading is more than 0.4 degrees off it (a steady level turn
/// at 30 degrees a second reads `atan(0.3 (pi/6)^2 / g)`, 0.48 degrees,
/// and the turns at the views more).
#[test]
fn accelerometer_noise_and_lever_arm() {
    let dir = tempdir();
    let cap = dir.path().join("acc");
    let sweep = [
        "--imu-format",
        "gyroscope",
        "--accelerometer",
        "--orientations",
        "5",
        "--motion",
        "sweep:30",
    ];
    simulate(&cap, PROBE, &sweep);
    let truth = read_json(&cap.join("truth.json"));
    assert_eq!(truth["accelerometer_noise"], 0.01);
    assert_eq!(truth["lever_arm_m"], 0.3);
    let (_, acc) = csv_rows(&cap.join("acc.csv"));
    let still: Vec<&Vec<f64>> = acc.iter().filter(|r| r[0] <= 1.0).collect();
    let n = still.len() as f64;
    // Pooled over the three axes, each about its own mean.
    let mut var = 0.0;
    for axis in 1..4 {
        let mean = still.iter().map(|r| r[axis]).sum::<f64>() / n;
        var += still.iter().map(|r| (r[axis] - mean).powi(2)).sum::<f64>() / (3.0 * (n - 1.0));
    }
    assert!(
        (var.sqrt() / 0.01 - 1.0).abs() < 0.15,
        "{} over {n} samples",
        var.sqrt()
    );
    // The angle between each frame's reading (interpolated at its stamp,
    // the clock offset being 0) and gravity's reaction at its true
    // orientation, C q^-1 Y (C = I), degrees.
    let angles = |cap: &std::path::Path| -> Vec<f64> {
        let (_, acc) = csv_rows(&cap.join("acc.csv"));
        let json = read_json(&cap.join("capture.json"));
        let truth = read_json(&cap.join("truth.json"));
        let frames = json["frames"].as_array().unwrap();
        frames
            .iter()
            .zip(truth["frames"].as_array().unwrap())
            .map(|(f, t)| {
                let at = f["t"].as_f64().unwrap();
                let k = acc.iter().position(|r| r[0] > at).unwrap();
                let (a, b) = (&acc[k - 1], &acc[k]);
                let w = (at - a[0]) / (b[0] - a[0]);
                let v = |r: &Vec<f64>| DVec3::new(r[1], r[2], r[3]);
                let reading = v(a) * (1.0 - w) + v(b) * w;
                let up = quat(&t["q_wxyz"]).inverse() * DVec3::Y;
                reading.angle_between(up).to_degrees()
            })
            .collect()
    };
    let swept = angles(&cap);
    let most = swept.iter().cloned().fold(0.0, f64::max);
    assert!(most > 0.4, "{most}");
    let centre = dir.path().join("centre");
    let mut args = sweep.to_vec();
    args.extend(["--lever-arm", "0", "--accelerometer-noise", "0"]);
    simulate(&centre, PROBE, &args);
    let most = angles(&centre).into_iter().fold(0.0, f64::max);
    assert!(most < 0.01, "{most}");
}

/// (l) The phone flags that do not go together: exit 2 with one line,
/// nothing written.
#[test]
fn phone_usage_errors() {
    let dir = tempdir();
    let out = dir.path().join("cap");
    let cases: [(&[&str], &str); 11] = [
        (&["--accelerometer"], "--accelerometer is a gyroscope log's"),
        (
            &["--imu-format", "gyroscope", "--lever-arm", "0.5"],
            "--lever-arm describes the accelerometer log, which only --accelerometer writes",
        ),
        (
            &["--imu-format", "gyroscope", "--accelerometer-noise", "0"],
            "--accelerometer-noise describes the accelerometer log",
        ),
        (
            &["--imu-format", "ios-attitude", "--accelerometer"],
            "--accelerometer is a gyroscope log's",
        ),
        (
            &["--camera-to-device", "front-portrait"],
            "--camera-to-device is for a phone's log",
        ),
        (&["--motion", "sweep:0"], "not hold or sweep:DEG_PER_S"),
        (&["--motion", "sweep:30:2.5"], "a turn of 0 to 2 s"),
        (
            &["--motion", "sweep:30:"],
            "not hold or sweep:DEG_PER_S[:TURN_S]",
        ),
        (&["--exif-orientation", "9"], "--exif-orientation"),
        (
            &["--rig", "head:4", "--imu-format", "gyroscope"],
            "--imu-format is a sweep's",
        ),
        (
            &["--rig", "head:4", "--time-offset", "0.1"],
            "--time-offset is a sweep's",
        ),
    ];
    for (extra, says) in cases {
        let mut args = vec![PROBE, "-o", out.to_str().unwrap(), "--frame-size", "16x12"];
        args.extend_from_slice(extra);
        assert_usage_error(&run(SIMULATE, &args), says);
        assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    }
}

/// (m) Round trip through the reader: frames stored with each EXIF
/// orientation 1 to 8 (PNG, lossless) read back through
/// `lightprobe::io::read_frame`, which turns them upright by their tag,
/// are the upright capture's frames code for code; and a capture stored
/// with tag 6 merges to the very map of the upright one (the same bytes),
/// its frames placed as the upright's.
#[test]
fn exif_stored_frames_read_back_upright_and_merge_the_same() {
    use lightprobe::io::{read_frame, Limits};
    let dir = tempdir();
    let upright = dir.path().join("upright");
    simulate(&upright, PROBE, &["--orientations", "4"]);
    let frame = |cap: &Path, k: usize| {
        read_frame(&cap.join(format!("frames/{k:04}.png")), &Limits::default()).unwrap()
    };
    for tag in 1..=8 {
        let cap = dir.path().join(format!("tag{tag}"));
        let n = tag.to_string();
        simulate(
            &cap,
            PROBE,
            &["--orientations", "4", "--exif-orientation", &n],
        );
        for k in 0..4 {
            let (a, b) = (frame(&upright, k), frame(&cap, k));
            assert_eq!((b.width, b.height), (160, 120), "tag {tag}");
            assert!(a.codes == b.codes, "tag {tag} frame {k}");
        }
    }
    let unrefined = |cap: &Path| {
        let r = cap.join("response_truth.json");
        crate::common::capture::merge(
            cap,
            "m",
            &["--refine", "none", "--response", r.to_str().unwrap()],
        )
    };
    let (map_u, _, rep_u) = unrefined(&upright);
    let (map_6, _, rep_6) = unrefined(&dir.path().join("tag6"));
    assert_eq!(std::fs::read(map_u).unwrap(), std::fs::read(map_6).unwrap());
    assert_eq!(rep_u["frames"].as_array().unwrap().len(), 4);
    for (a, b) in rep_u["frames"]
        .as_array()
        .unwrap()
        .iter()
        .zip(rep_6["frames"].as_array().unwrap())
    {
        assert_eq!(a["q_imu"], b["q_imu"]);
    }
}
