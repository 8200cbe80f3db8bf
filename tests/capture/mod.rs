//! capture-merge and capture-simulate, end to end: calibration against
//! curves known on paper and against OpenCV, merges of simulated captures
//! against the probe they were made from, and every bad input.

use lightprobe::capture::camera::Camera;
use lightprobe::capture::simulate::{auto_exposure, expose, look, render_radiance, Curve, Rng};
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_frame, read_map, write_frame, write_map, Frame8, Limits, ReadOptions};
use lightprobe::sphere::equirect_row_solid_angle;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod clipped;
mod refinement;

const MERGE: &str = env!("CARGO_BIN_EXE_capture-merge");
const SIMULATE: &str = env!("CARGO_BIN_EXE_capture-simulate");
const PROBE: &str = "samples/venice_sunset_1k.hdr";
/// The bracket of the issue: 4x, 1/8x and 1/256x the auto exposure.
const WIDE_BRACKET: &str = "bracket:4,0.125,0.00390625";
/// Small frames keep the suite fast; the default rings path still covers
/// the sphere (the path depends on the field of view, not the size).
const SMALL_FRAMES: &str = "160x120";

fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        .output()
        .expect("the binary runs")
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn probe() -> EnvMap {
    read_map(Path::new(PROBE), &ReadOptions::default()).unwrap()
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `ln` of channel `c` of a response.json's rows.
fn ln_rows(doc: &Value, c: usize) -> Vec<f64> {
    doc["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r[c].as_f64().unwrap().ln())
        .collect()
}

/// RMSE and max of `a - b` over codes `lo..=hi`.
fn ln_errors(a: &[f64], b: &[f64], lo: usize, hi: usize) -> (f64, f64) {
    let d: Vec<f64> = (lo..=hi).map(|z| a[z] - b[z]).collect();
    let rmse = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
    (rmse, d.iter().fold(0.0f64, |m, x| m.max(x.abs())))
}

// ------------------------------------------------------------ calibration

/// Truth on paper: `g(z) = ln f^-1(z / 255) - ln f^-1(128 / 255)`.
/// Gamma 2.2: `f^-1(s) = s^2.2`, so `g = 2.2 ln(z / 128)`. S-curve
/// `s = x^2.4 / (x^2.4 + m^2.4)`: `x = m (s / (1 - s))^(1 / 2.4)`, so
/// `g = (ln(z / (255 - z)) - ln(128 / 127)) / 2.4`.
fn truth_ln(curve: &str, z: usize) -> f64 {
    let z = z as f64;
    match curve {
        "gamma2.2" => 2.2 * (z / 128.0).ln(),
        "scurve" => ((z / (255.0 - z)).ln() - (128.0f64 / 127.0).ln()) / 2.4,
        _ => unreachable!(),
    }
}

/// A static bracket of nine frames (1/16x to 16x the auto exposure, one
/// stop apart: an S-curve is so steep in the middle that two stops jump
/// from code 20 to 235, leaving the middle codes tied to the tails only) of one view of the probe, noise 0.003, written as PNG
/// with exposures.txt. `border` paints that many rows and columns of pure
/// blue around the frames of the two longest exposures.
fn write_bracket(dir: &Path, curve: &Curve, border: usize) {
    let cam = Camera::from_hfov(160, 120, 70.0);
    let radiance = render_radiance(&probe(), &cam, look(200.0, 5.0));
    let t_auto = auto_exposure(&radiance);
    let mut rng = Rng::new(7);
    let mut list = String::from("# file seconds\n");
    for (k, m) in [0.0625, 0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0]
        .iter()
        .enumerate()
    {
        let t = m * t_auto;
        let mut codes = expose(&radiance, t, curve, 0.003, &mut rng);
        if k >= 7 {
            for y in 0..cam.height {
                for x in 0..cam.width {
                    if x < border
                        || y < border
                        || x + border >= cam.width
                        || y + border >= cam.height
                    {
                        codes[3 * (y * cam.width + x)..][..3].copy_from_slice(&[0, 0, 255]);
                    }
                }
            }
        }
        let name = format!("f{k}.png");
        write_frame(
            &dir.join(&name),
            &Frame8 {
                width: cam.width,
                height: cam.height,
                codes,
            },
        )
        .unwrap();
        list.push_str(&format!("{name} {t}\n"));
    }
    std::fs::write(dir.join("exposures.txt"), list).unwrap();
}

fn calibrate(dir: &Path, extra: &[&str]) -> Value {
    let out = dir.join("response.json");
    let mut args = vec![
        "calibrate",
        dir.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    ok(&run(MERGE, &args));
    read_json(&out)
}

#[test]
fn capture_calibrate_recovers_gamma_and_scurve_within_0_05() {
    for (name, curve) in [("gamma2.2", Curve::Gamma22), ("scurve", Curve::SCurve)] {
        let dir = tempfile::tempdir().unwrap();
        write_bracket(dir.path(), &curve, 0);
        let doc = calibrate(dir.path(), &[]);
        assert_eq!(doc["kind"], "inverse_response");
        assert_eq!(doc["normalised_at"], 128);
        let truth: Vec<f64> = (0..256)
            .map(|z| {
                if z == 0 || z == 255 {
                    0.0
                } else {
                    truth_ln(name, z)
                }
            })
            .collect();
        for c in 0..3 {
            let g = ln_rows(&doc, c);
            assert!(g.windows(2).all(|w| w[1] > w[0]), "{name}: not increasing");
            assert_eq!(g[128], 0.0);
            let (rmse, max) = ln_errors(&g, &truth, 16, 240);
            println!(
                "calibrate {name} channel {c}: RMSE {rmse:.4} max {max:.4} (ln, codes 16..240)"
            );
            assert!(rmse < 0.05, "{name} channel {c}: RMSE {rmse}");
        }
    }
}

/// A solid blue border on the two longest exposures (12 px, 36 % of the
/// pixels) does not bend the curve: it stays within 0.05 of the truth.
/// (Its codes 0 and 255 have zero weight; with the mask switched off the
/// test still passes, which is the point: see `capture::calibrate`.)
#[test]
fn capture_calibrate_masks_a_solid_border() {
    let dir = tempfile::tempdir().unwrap();
    write_bracket(dir.path(), &Curve::Gamma22, 12);
    let doc = calibrate(dir.path(), &[]);
    assert!(doc["masked_pixels"].as_u64().unwrap() > 0);
    let truth: Vec<f64> = (0..256)
        .map(|z| if z == 0 { 0.0 } else { truth_ln("gamma2.2", z) })
        .collect();
    for c in 0..3 {
        let (rmse, _) = ln_errors(&ln_rows(&doc, c), &truth, 16, 240);
        println!("calibrate with border, channel {c}: RMSE {rmse:.4}");
        assert!(rmse < 0.05, "channel {c}: RMSE {rmse}");
    }
}

fn opencv_memorial() -> Vec<[f64; 3]> {
    std::fs::read_to_string("tests/data/memorial_crop30_calibrate_debevec.csv")
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

fn assert_agrees_with_opencv(doc: &Value, label: &str) {
    let cv = opencv_memorial();
    assert_eq!(cv.len(), 256);
    for c in 0..3 {
        let theirs: Vec<f64> = cv.iter().map(|r| r[c].ln()).collect();
        let (rmse, max) = ln_errors(&ln_rows(doc, c), &theirs, 48, 240);
        println!("memorial {label} channel {c}: RMSE {rmse:.4} max {max:.4} against OpenCV (ln, 48..240)");
        assert!(
            rmse < 0.1 && max < 0.25,
            "{label} channel {c}: RMSE {rmse} max {max}"
        );
    }
}

/// The repository's copy: the frames OpenCV calibrated (30 px cropped),
/// every 4th pixel of every 4th row, codes unchanged.
#[test]
fn capture_calibrate_memorial_agrees_with_opencv() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new("tests/data/memorial_crop30_step4");
    for e in std::fs::read_dir(src).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dir.path().join(p.file_name().unwrap())).unwrap();
    }
    assert_agrees_with_opencv(&calibrate(dir.path(), &[]), "step 4");
}

/// The full frames with their blue registration borders, cropped by
/// `--crop 30` as OpenCV's were.
#[test]
fn capture_calibrate_full_memorial_agrees_with_opencv() {
    let src = Path::new("../shared/data/brackets/memorial");
    if !src.is_dir() {
        println!("skipped: ../shared/data absent");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("response.json");
    ok(&run(
        MERGE,
        &[
            "calibrate",
            src.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--crop",
            "30",
            "--quiet",
        ],
    ));
    assert_agrees_with_opencv(&read_json(&out), "full");
}

// ------------------------------------------------------------------ merge

fn simulate(dir: &Path, probe: &str, extra: &[&str]) {
    let mut args = vec![probe, "-o", dir.to_str().unwrap(), "--quiet"];
    if !extra.contains(&"--frame-size") {
        args.extend_from_slice(&["--frame-size", SMALL_FRAMES]);
    }
    args.extend_from_slice(extra);
    ok(&run(SIMULATE, &args));
}

fn merge(dir: &Path, name: &str, extra: &[&str]) -> (PathBuf, PathBuf, Value) {
    let map = dir.join(format!("{name}.exr"));
    let cov = dir.join(format!("{name}_coverage.png"));
    let rep = dir.join(format!("{name}_report.json"));
    let mut args = vec![
        dir.to_str().unwrap(),
        "-o",
        map.to_str().unwrap(),
        "--width",
        "512",
        "--coverage",
        cov.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    ok(&run(MERGE, &args));
    let report = read_json(&rep);
    (map, cov, report)
}

/// Box-downsamples an equirect map to `w x w/2`, each texel's solid angle
/// weighting its high-resolution texels.
fn box_down(map: &EnvMap, w: usize) -> Vec<[f64; 3]> {
    let (mw, mh) = (map.grid().row_len(), map.grid().rows());
    let (f, h) = (mw / w, w / 2);
    let mut out = vec![[0.0; 3]; w * h];
    let mut wsum = vec![0.0; w * h];
    for j in 0..mh {
        let dw = equirect_row_solid_angle(j, mw, mh);
        for i in 0..mw {
            let k = (j / f) * w + i / f;
            let t = map.texels()[j * mw + i];
            for c in 0..3 {
                out[k][c] += dw * f64::from(t[c]);
            }
            wsum[k] += dw;
        }
    }
    for (o, s) in out.iter_mut().zip(wsum) {
        *o = o.map(|v| v / s);
    }
    out
}

fn lum(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// The map error: merged map and probe box-downsampled to 256 x
/// 128; over texels whose every full-resolution texel the coverage PNG
/// shows seen (white or red), one global scale `s` is fitted as the
/// solid-angle weighted median of `ln L_probe - ln L_merged` (luminance),
/// and the error is the solid-angle weighted RMSE of `ln L_merged + s -
/// ln L_probe`. Returns (RMSE, scale).
fn map_error(merged: &Path, coverage: &Path, probe: &EnvMap) -> (f64, f64) {
    let m = read_map(merged, &ReadOptions::default()).unwrap();
    let cov = read_frame(coverage, &Limits::default()).unwrap();
    let (w, h) = (256, 128);
    let (a, b) = (box_down(&m, w), box_down(probe, w));
    let f = cov.width / w;
    let mut seen = vec![true; w * h];
    for y in 0..cov.height {
        for x in 0..cov.width {
            if cov.codes[3 * (y * cov.width + x)] == 0 {
                seen[(y / f) * w + x / f] = false;
            }
        }
    }
    let mut diffs: Vec<(f64, f64)> = Vec::new();
    for j in 0..h {
        let dw = equirect_row_solid_angle(j, w, h);
        for i in 0..w {
            let k = j * w + i;
            if seen[k] {
                diffs.push((lum(b[k]).ln() - lum(a[k]).max(1e-30).ln(), dw));
            }
        }
    }
    let mut sorted = diffs.clone();
    sorted.sort_by(|x, y| x.0.total_cmp(&y.0));
    let total: f64 = sorted.iter().map(|d| d.1).sum();
    let mut acc = 0.0;
    let mut scale = sorted[0].0;
    for d in &sorted {
        acc += d.1;
        if acc >= total / 2.0 {
            scale = d.0;
            break;
        }
    }
    let se: f64 = diffs.iter().map(|d| d.1 * (d.0 - scale).powi(2)).sum();
    ((se / total).sqrt(), scale)
}

/// White balance of a merge: per channel, the solid-angle weighted median
/// over covered texels (256 x 128, as in [`map_error`]) of `ln probe_c -
/// ln merged_c`; returns R's and B's minus G's (0 when the merge keeps
/// the probe's colour).
fn channel_balance(merged: &Path, coverage: &Path, probe: &EnvMap) -> [f64; 2] {
    let m = read_map(merged, &ReadOptions::default()).unwrap();
    let cov = read_frame(coverage, &Limits::default()).unwrap();
    let (w, h) = (256, 128);
    let (a, b) = (box_down(&m, w), box_down(probe, w));
    let f = cov.width / w;
    let mut seen = vec![true; w * h];
    for y in 0..cov.height {
        for x in 0..cov.width {
            if cov.codes[3 * (y * cov.width + x)] == 0 {
                seen[(y / f) * w + x / f] = false;
            }
        }
    }
    let scale = |c: usize| {
        let mut d: Vec<(f64, f64)> = Vec::new();
        for j in 0..h {
            let dw = equirect_row_solid_angle(j, w, h);
            for i in 0..w {
                let k = j * w + i;
                if seen[k] {
                    d.push((b[k][c].ln() - a[k][c].max(1e-30).ln(), dw));
                }
            }
        }
        d.sort_by(|x, y| x.0.total_cmp(&y.0));
        let total: f64 = d.iter().map(|x| x.1).sum();
        let mut acc = 0.0;
        for x in &d {
            acc += x.1;
            if acc >= total / 2.0 {
                return x.0;
            }
        }
        d[d.len() - 1].0
    };
    let (r, g, bl) = (scale(0), scale(1), scale(2));
    [r - g, bl - g]
}

/// Known response, exact IMU, the default rings path and the issue's
/// bracket: map error under 0.06, coverage at least 99 %, the probe's own
/// radiance scale (within 2 %), and the same bytes for one thread and two.
#[test]
fn capture_merge_known_response_exact_imu_matches_the_probe() {
    let dir = tempfile::tempdir().unwrap();
    simulate(
        dir.path(),
        PROBE,
        &["--exposure", WIDE_BRACKET, "--noise", "0.002"],
    );
    let truth = read_json(&dir.path().join("truth.json"));
    let frames = truth["frames"].as_array().unwrap().len();
    let response = dir.path().join("response_truth.json");
    let r = response.to_str().unwrap();
    let (map, cov, report) = merge(
        dir.path(),
        "known",
        &["--response", r, "--threads", "2", "--refine", "none"],
    );
    assert_eq!(report["frames"].as_array().unwrap().len(), frames);
    let coverage = report["coverage"].as_f64().unwrap();
    let (err, scale) = map_error(&map, &cov, &probe());
    println!("known response, exact IMU: {frames} frames, coverage {coverage:.4}, map error {err:.4} (scale {scale:.3})");
    assert!(coverage >= 0.99, "coverage {coverage}");
    assert!(err < 0.06, "map error {err}");
    // The simulator writes exposure times in the probe's units.
    assert!(scale.abs() < 0.02, "scale {scale}");
    let (map1, _, _) = merge(
        dir.path(),
        "one_thread",
        &["--response", r, "--threads", "1", "--refine", "none"],
    );
    assert!(
        std::fs::read(&map).unwrap() == std::fs::read(&map1).unwrap(),
        "thread count changed the bytes"
    );
}

/// No response given: it is recovered from the capture (gamma 2.2
/// camera, noise 0.003), within 0.05 of the truth, and the map is within
/// 0.1 of the probe. (The S-curve is not used here: it spans 7.5 stops
/// from code 1 to 254, and the 5-stop bracket steps leave texels
/// whose best code is in its flat tails, where one code is 0.1 in ln.)
#[test]
fn capture_merge_recovers_the_response_from_the_capture() {
    let dir = tempfile::tempdir().unwrap();
    simulate(
        dir.path(),
        PROBE,
        &["--exposure", WIDE_BRACKET, "--noise", "0.003"],
    );
    let (map, cov, report) = merge(dir.path(), "self", &["--refine", "none"]);
    assert_eq!(report["response"]["source"], "capture");
    let truth: Vec<f64> = (0..256)
        .map(|z| {
            if z == 0 || z == 255 {
                0.0
            } else {
                truth_ln("gamma2.2", z)
            }
        })
        .collect();
    let (rmse, _) = ln_errors(&ln_rows(&report["response"], 1), &truth, 16, 240);
    let (err, _) = map_error(&map, &cov, &probe());
    println!("response from the capture: curve RMSE {rmse:.4} (ln, 16..240), map error {err:.4}");
    assert!(rmse < 0.05, "curve RMSE {rmse}");
    assert!(err < 0.1, "map error {err}");
}

/// A grey sky of radiance 1 with a sun disk of radius 3 degrees and
/// radiance 400, clipped in the 4x and 1/8x frames (0.18 x 400 / 8 = 9
/// times the clip level) and not in the 1/256x ones (0.28): the merged
/// sun keeps its energy within 10 % (after the global scale the sky fixes,
/// which is 1 / the merged sky radiance).
#[test]
fn capture_merge_keeps_the_suns_energy() {
    let dir = tempfile::tempdir().unwrap();
    let sun_dir = glam::DVec3::new(0.3, 0.35, -1.0).normalize();
    let cos_sun = 3f64.to_radians().cos();
    let probe = EnvMap::from_fn(Grid::equirect(256), |d| {
        if d.dot(sun_dir) > cos_sun {
            [400.0; 3]
        } else {
            [1.0; 3]
        }
    });
    let probe_path = dir.path().join("sun.exr");
    write_map(&probe, &probe_path, &Default::default()).unwrap();
    let cap = dir.path().join("cap");
    simulate(
        &cap,
        probe_path.to_str().unwrap(),
        &["--exposure", WIDE_BRACKET],
    );
    let (map, _, report) = merge(
        &cap,
        "sun",
        &[
            "--response",
            cap.join("response_truth.json").to_str().unwrap(),
            "--refine",
            "none",
        ],
    );
    let m = read_map(&map, &ReadOptions::default()).unwrap();
    // Energy in a cap of 8 degrees around the sun, minus the sky's share.
    let energy = |map: &EnvMap| {
        let g = map.grid();
        let sky = map.texels()[g.len() - 1][1] as f64; // a texel at the bottom pole
        let mut e = 0.0;
        for t in 0..g.len() {
            if g.texel_dir(t).dot(sun_dir) > 8f64.to_radians().cos() {
                e += g.texel_solid_angle(t) * (map.texels()[t][1] as f64 / sky - 1.0);
            }
        }
        e
    };
    let (got, want) = (energy(&m), energy(&probe));
    println!(
        "sun energy: merged {got:.5} sr, probe {want:.5} sr ({:+.2} %); saturated {}",
        100.0 * (got / want - 1.0),
        report["saturated"]
    );
    assert!((got / want - 1.0).abs() < 0.1, "{got} vs {want}");
}

/// With exact IMU the log's orientation at each frame is the truth; the
/// simulator writes what the issue lists.
#[test]
fn capture_simulate_writes_a_scorable_capture() {
    let dir = tempfile::tempdir().unwrap();
    simulate(
        dir.path(),
        PROBE,
        &["--orientations", "3", "--exposure", "bracket:1,0.25"],
    );
    let truth = read_json(&dir.path().join("truth.json"));
    assert_eq!(truth["probe"], PROBE);
    let frames = truth["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 6);
    let cap = lightprobe::pipeline::load_capture(dir.path(), &Quiet).unwrap();
    for (f, q) in frames.iter().zip(&cap.q_imu) {
        let t: Vec<f64> = f["q_wxyz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let qt = glam::DQuat::from_xyzw(t[1], t[2], t[3], t[0]);
        let angle = lightprobe::capture::orientation::angle_between_deg(qt, *q);
        assert!(angle < 1e-5, "{angle} degrees");
    }
    // Bracket frames are 1 and 1/4 of the auto exposure, in that order.
    assert!((cap.ln_t[0] - cap.ln_t[1] - 4f64.ln()).abs() < 1e-9);
    let imu = std::fs::read_to_string(dir.path().join("imu.csv")).unwrap();
    let times: Vec<f64> = imu
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        times.windows(2).all(|w| (w[1] - w[0] - 0.01).abs() < 1e-9),
        "100 Hz"
    );
}

struct Quiet;
impl lightprobe::prefilter::Progress for Quiet {
    fn advance(&self, _: u64) {}
}
impl lightprobe::pipeline::JobReport for Quiet {
    fn output_started(&self, _: &str, _: u64) {}
    fn output_finished(&self) {}
    fn warn(&self, _: &str) {}
}

// ------------------------------------------------------------- bad inputs

fn copy_dir(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let p = e.unwrap().path();
        let to = dst.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &to);
        } else {
            std::fs::copy(&p, &to).unwrap();
        }
    }
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let text = std::fs::read_to_string(path).unwrap();
    std::fs::write(path, f(text)).unwrap();
}

fn edit_json(path: &Path, f: impl FnOnce(&mut Value)) {
    let mut v = read_json(path);
    f(&mut v);
    std::fs::write(path, v.to_string()).unwrap();
}

/// Each bad input: exit 1, one line on stderr naming the file and the
/// fault, and no output written.
#[test]
fn capture_merge_bad_inputs_are_one_line_errors_and_write_nothing() {
    let base = tempfile::tempdir().unwrap();
    let good = base.path().join("good");
    simulate(
        &good,
        PROBE,
        &[
            "--orientations",
            "2",
            "--exposure",
            "bracket:1,0.25",
            "--frame-size",
            "32x24",
        ],
    );
    let response = good.join("response_truth.json");
    type Break = Box<dyn Fn(&Path)>;
    let cases: Vec<(&str, &str, &str, Break)> = vec![
        (
            "missing frame",
            "0001.png",
            "cannot open",
            Box::new(|d| std::fs::remove_file(d.join("frames/0001.png")).unwrap()),
        ),
        (
            "unreadable frame",
            "0002.png",
            "corrupt",
            Box::new(|d| {
                std::fs::write(d.join("frames/0002.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap()
            }),
        ),
        (
            "frame of another size",
            "0003.png",
            "differs from the camera's 32x24",
            Box::new(|d| {
                write_frame(
                    &d.join("frames/0003.png"),
                    &Frame8 {
                        width: 16,
                        height: 24,
                        codes: vec![100; 16 * 24 * 3],
                    },
                )
                .unwrap()
            }),
        ),
        (
            "no exposure anywhere",
            "0000.png",
            "no exposure time",
            Box::new(|d| {
                edit_json(&d.join("capture.json"), |v| {
                    v["frames"][0].as_object_mut().unwrap().remove("exposure_s");
                })
            }),
        ),
        (
            "bad imu header",
            "imu.csv",
            "header",
            Box::new(|d| {
                edit(&d.join("imu.csv"), |t| {
                    t.replacen("t,qw,qx,qy,qz", "time,w,x,y,z", 1)
                })
            }),
        ),
        (
            "unsorted imu",
            "imu.csv",
            "before the previous",
            Box::new(|d| {
                edit(&d.join("imu.csv"), |t| {
                    let mut l: Vec<&str> = t.lines().collect();
                    l.swap(5, 6);
                    l.join("\n")
                })
            }),
        ),
        (
            "repeated imu time",
            "imu.csv",
            "repeats",
            Box::new(|d| {
                edit(&d.join("imu.csv"), |t| {
                    let l: Vec<&str> = t.lines().collect();
                    let mut v = l.clone();
                    v.insert(5, l[5]);
                    v.join("\n")
                })
            }),
        ),
        (
            "frame time outside the log",
            "imu.csv",
            "outside the log",
            Box::new(|d| {
                edit_json(&d.join("capture.json"), |v| {
                    v["frames"][3]["t"] = 99.0.into();
                })
            }),
        ),
        (
            "frame time in a gap",
            "imu.csv",
            "gap",
            Box::new(|d| {
                edit(&d.join("imu.csv"), |t| {
                    // Drop the samples from 0.05 s to 0.65 s: frame 0 at 0.1 s falls in the gap.
                    t.lines()
                        .filter(|l| {
                            l.split(',')
                                .next()
                                .and_then(|x| x.parse::<f64>().ok())
                                .is_none_or(|x| !(0.05..=0.65).contains(&x))
                        })
                        .collect::<Vec<_>>()
                        .join("\n")
                })
            }),
        ),
        (
            "quaternion far from unit",
            "imu.csv",
            "length",
            Box::new(|d| {
                edit(&d.join("imu.csv"), |t| {
                    let mut l: Vec<String> = t.lines().map(String::from).collect();
                    l[3] = "0.0200,1.1,0,0,0".into();
                    l.join("\n")
                })
            }),
        ),
        (
            "response of 255 rows",
            "bad_response.json",
            "255 rows",
            Box::new(|d| {
                let mut v = read_json(&d.join("response_truth.json"));
                v["values"].as_array_mut().unwrap().pop();
                std::fs::write(d.join("bad_response.json"), v.to_string()).unwrap();
                edit_json(&d.join("capture.json"), |c| {
                    c["response"] = "bad_response.json".into()
                });
            }),
        ),
        (
            "response with a zero",
            "bad_response.json",
            "not a positive finite number",
            Box::new(|d| {
                let mut v = read_json(&d.join("response_truth.json"));
                v["values"][9][1] = 0.0.into();
                std::fs::write(d.join("bad_response.json"), v.to_string()).unwrap();
                edit_json(&d.join("capture.json"), |c| {
                    c["response"] = "bad_response.json".into()
                });
            }),
        ),
    ];
    let _ = &response;
    for (k, (what, file, says, breaker)) in cases.iter().enumerate() {
        let dir = base.path().join(format!("case{k}"));
        copy_dir(&good, &dir);
        breaker(&dir);
        let out_dir = base.path().join(format!("out{k}"));
        std::fs::create_dir(&out_dir).unwrap();
        let (map, cov, rep) = (
            out_dir.join("m.exr"),
            out_dir.join("c.png"),
            out_dir.join("r.json"),
        );
        let out = run(
            MERGE,
            &[
                dir.to_str().unwrap(),
                "-o",
                map.to_str().unwrap(),
                "--width",
                "64",
                "--coverage",
                cov.to_str().unwrap(),
                "--report",
                rep.to_str().unwrap(),
            ],
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{what}: {stderr}");
        let lines: Vec<&str> = stderr
            .lines()
            .filter(|l| !l.starts_with("warning:"))
            .collect();
        assert_eq!(lines.len(), 1, "{what}: {stderr}");
        assert!(
            lines[0].starts_with("error: ") && lines[0].contains(file) && lines[0].contains(says),
            "{what}: {stderr}"
        );
        assert_eq!(
            std::fs::read_dir(&out_dir).unwrap().count(),
            0,
            "{what}: something was written"
        );
    }
}

/// A quaternion off unit length by less than 1e-3 is normalised with a
/// warning; a response that dips is made monotone with a warning; a frame
/// time within one IMU sample interval before the log takes the first
/// sample with a note (and further out is an error).
#[test]
fn capture_merge_warns_and_goes_on_for_small_faults() {
    let dir = tempfile::tempdir().unwrap();
    simulate(
        dir.path(),
        PROBE,
        &["--orientations", "2", "--frame-size", "32x24"],
    );
    edit(&dir.path().join("imu.csv"), |t| {
        let mut l: Vec<String> = t.lines().map(String::from).collect();
        let f: Vec<f64> = l[2].split(',').map(|x| x.parse().unwrap()).collect();
        l[2] = format!(
            "{},{},{},{},{}",
            f[0],
            f[1] * 1.0005,
            f[2] * 1.0005,
            f[3] * 1.0005,
            f[4] * 1.0005
        );
        l.join("\n") + "\n"
    });
    let resp = dir.path().join("response_truth.json");
    edit_json(&resp, |v| {
        v["values"][1] = serde_json::json!([0.5, 0.5, 0.5])
    });
    // The log starts at 0 s with samples every 0.01 s: a frame half an
    // interval before it takes the first sample, with a note.
    edit_json(&dir.path().join("capture.json"), |v| {
        v["frames"][0]["t"] = (-0.005).into();
    });
    let map = dir.path().join("m.exr");
    let args = [
        dir.path().to_str().unwrap(),
        "-o",
        map.to_str().unwrap(),
        "--width",
        "64",
        "--response",
        resp.to_str().unwrap(),
    ];
    let out = run(MERGE, &args);
    ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("imu.csv: 1 quaternions were not of unit length"),
        "{stderr}"
    );
    assert!(stderr.contains("made monotone"), "{stderr}");
    assert!(
        stderr.contains(
            "frames/0000.png: frame time -0.005 s is 0.0050 s before the first IMU sample"
        ),
        "{stderr}"
    );
    // One and a half intervals before is outside the log: an error.
    edit_json(&dir.path().join("capture.json"), |v| {
        v["frames"][0]["t"] = (-0.015).into();
    });
    let out = run(MERGE, &args);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("frames/0000.png: frame time -0.015 s is outside the log"),
        "{stderr}"
    );
}

#[test]
fn capture_calibrate_bad_brackets_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    write_bracket(dir.path(), &Curve::Gamma22, 0);
    // A frame listed but missing.
    edit(&dir.path().join("exposures.txt"), |t| t + "ghost.png 0.5\n");
    let out_path = dir.path().join("response.json");
    let out = run(
        MERGE,
        &[
            "calibrate",
            dir.path().to_str().unwrap(),
            "-o",
            out_path.to_str().unwrap(),
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("ghost.png") && stderr.contains("cannot open"),
        "{stderr}"
    );
    assert!(!out_path.exists());
    // A frame of another size.
    edit(&dir.path().join("exposures.txt"), |t| {
        t.replace("ghost.png 0.5\n", "small.png 0.5\n")
    });
    write_frame(
        &dir.path().join("small.png"),
        &Frame8 {
            width: 8,
            height: 8,
            codes: vec![9; 192],
        },
    )
    .unwrap();
    let out = run(
        MERGE,
        &[
            "calibrate",
            dir.path().to_str().unwrap(),
            "-o",
            out_path.to_str().unwrap(),
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr.contains("small.png: 8x8 differs"), "{stderr}");
    assert!(!out_path.exists());
}

/// A quaternion as the report and truth.json write it, `[w, x, y, z]`.
fn quat(v: &Value) -> glam::DQuat {
    let t: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    glam::DQuat::from_xyzw(t[1], t[2], t[3], t[0])
}

// ------------------------------------------------------- all or nothing

/// The names in a folder, sorted (hidden staging folders included).
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A failure part way through a merge leaves the outputs of an earlier
/// run byte for byte as they were and no temporary behind: a report path
/// that is a folder (found only when the files are moved into place,
/// after the map and coverage are written), the same with the report in
/// a second folder, and a bad frame found late (the last one).
#[test]
fn capture_merge_a_failure_part_way_leaves_earlier_outputs_untouched() {
    let base = tempfile::tempdir().unwrap();
    let cap = base.path().join("cap");
    simulate(
        &cap,
        PROBE,
        &[
            "--orientations",
            "2",
            "--exposure",
            "bracket:1,0.25",
            "--frame-size",
            "32x24",
        ],
    );
    let out = base.path().join("out");
    let other = base.path().join("other");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::create_dir_all(&other).unwrap();
    let (map, cov) = (out.join("m.exr"), out.join("cov.png"));
    std::fs::write(&map, b"the old map").unwrap();
    std::fs::write(&cov, b"the old coverage").unwrap();
    let merge_to = |report: &Path| {
        run(
            MERGE,
            &[
                cap.to_str().unwrap(),
                "-o",
                map.to_str().unwrap(),
                "--width",
                "64",
                "--coverage",
                cov.to_str().unwrap(),
                "--report",
                report.to_str().unwrap(),
                "--refine",
                "none",
                "--quiet",
            ],
        )
    };
    let check = |what: &str, o: &Output, names_it: &str, out_names: &[&str]| {
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{what}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{what}: {stderr}");
        assert!(stderr.contains(names_it), "{what}: {stderr}");
        assert_eq!(std::fs::read(&map).unwrap(), b"the old map", "{what}");
        assert_eq!(std::fs::read(&cov).unwrap(), b"the old coverage", "{what}");
        assert_eq!(names(&out), out_names, "{what}");
        assert!(names(&other).is_empty(), "{what}: {:?}", names(&other));
    };
    // The report's name is taken by a folder.
    let in_the_way = out.join("report.json");
    std::fs::create_dir(&in_the_way).unwrap();
    let o = merge_to(&in_the_way);
    check(
        "report is a folder",
        &o,
        "report.json",
        &["cov.png", "m.exr", "report.json"],
    );
    // The report goes to a second folder, where a folder is in its way:
    // the map and coverage, whose folder is committed first, stay old.
    std::fs::remove_dir(&in_the_way).unwrap();
    let elsewhere = other.join("r.json");
    std::fs::create_dir(&elsewhere).unwrap();
    let o = merge_to(&elsewhere);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("r.json"), "{stderr}");
    assert_eq!(std::fs::read(&map).unwrap(), b"the old map");
    assert_eq!(std::fs::read(&cov).unwrap(), b"the old coverage");
    assert_eq!(names(&out), ["cov.png", "m.exr"]);
    assert_eq!(names(&other), ["r.json"]);
    std::fs::remove_dir(&elsewhere).unwrap();
    // The last frame is corrupt.
    std::fs::write(cap.join("frames/0003.png"), b"\x89PNG\r\n\x1a\ntruncated").unwrap();
    let o = merge_to(&out.join("report.json"));
    check("a bad last frame", &o, "0003.png", &["cov.png", "m.exr"]);
}

/// A capture folder is written all at once or not at all: with a folder
/// in the way of the last frame, the run fails naming it, and the old
/// capture.json, the frames folder and everything else are as they were.
#[test]
fn capture_simulate_a_failure_part_way_leaves_the_folder_as_it_was() {
    let base = tempfile::tempdir().unwrap();
    let out = base.path().join("cap");
    std::fs::create_dir_all(out.join("frames/0003.png")).unwrap();
    std::fs::write(out.join("capture.json"), b"the old capture").unwrap();
    let o = run(
        SIMULATE,
        &[
            PROBE,
            "-o",
            out.to_str().unwrap(),
            "--orientations",
            "2",
            "--exposure",
            "bracket:1,0.25",
            "--frame-size",
            "32x24",
            "--quiet",
        ],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("0003.png"), "{stderr}");
    assert_eq!(names(&out), ["capture.json", "frames"]);
    assert_eq!(names(&out.join("frames")), ["0003.png"]);
    assert_eq!(
        std::fs::read(out.join("capture.json")).unwrap(),
        b"the old capture"
    );
    // A folder that did not exist is not left behind either (the probe
    // is bad, found before anything else).
    let fresh = base.path().join("fresh/cap");
    let bad = base.path().join("bad.hdr");
    std::fs::write(&bad, b"#?RADIANCE\nnot really").unwrap();
    let o = run(
        SIMULATE,
        &[bad.to_str().unwrap(), "-o", fresh.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(!base.path().join("fresh").exists());
}

// ----------------------------------------------------------- coverage

/// The coverage PNG's four colours, checked against a twin of the
/// placement written from CONVENTIONS section 6 (a texel is seen when its
/// direction projects inside some frame) and against the map itself: a
/// partial capture (the first 3 views of the rings path) of a sky with a
/// sun 1000 times brighter, auto exposed (so the sun clips in every
/// frame). With `--fill none` unseen texels are black and exactly 0 in
/// the map; with `--fill blur` the same texels are blue and non-zero;
/// saturated texels are red and lie on the sun; the rest is white.
#[test]
fn capture_merge_coverage_png_tells_unseen_filled_seen_saturated() {
    let dir = tempfile::tempdir().unwrap();
    // The sun a little off the first view's axis.
    let first = lightprobe::capture::simulate::rings_path(&Camera::from_hfov(64, 48, 60.0))[0];
    let sun_dir = (first * glam::DVec3::new(0.05, 0.03, -1.0)).normalize();
    let cos_sun = 4f64.to_radians().cos();
    let probe = EnvMap::from_fn(Grid::equirect(256), |d| {
        if d.dot(sun_dir) > cos_sun {
            [1000.0; 3]
        } else {
            [0.5 + 0.4 * d.y as f32; 3]
        }
    });
    let probe_path = dir.path().join("sun.exr");
    write_map(&probe, &probe_path, &Default::default()).unwrap();
    let cap = dir.path().join("cap");
    simulate(
        &cap,
        probe_path.to_str().unwrap(),
        &["--orientations", "3", "--frame-size", "64x48"],
    );
    let truth = read_json(&cap.join("truth.json"));
    let resp = cap.join("response_truth.json");
    let (w, h) = (128usize, 64usize);
    let run_fill = |fill: &str| {
        let map = dir.path().join(format!("{fill}.exr"));
        let cov = dir.path().join(format!("{fill}.png"));
        ok(&run(
            MERGE,
            &[
                cap.to_str().unwrap(),
                "-o",
                map.to_str().unwrap(),
                "--width",
                "128",
                "--fill",
                fill,
                "--coverage",
                cov.to_str().unwrap(),
                "--response",
                resp.to_str().unwrap(),
                "--refine",
                "none",
                "--quiet",
            ],
        ));
        let m = read_map(&map, &ReadOptions::default()).unwrap();
        let c = read_frame(&cov, &Limits::default()).unwrap();
        assert_eq!((c.width, c.height), (w, h));
        let colours: Vec<[u8; 3]> = c.codes.chunks(3).map(|p| [p[0], p[1], p[2]]).collect();
        (m, colours)
    };
    let (m_none, c_none) = run_fill("none");
    let (m_blur, c_blur) = run_fill("blur");
    // The twin: CONVENTIONS section 6's pinhole, hfov 60 on 64 x 48.
    let fx = 32.0 / 30f64.to_radians().tan();
    let seen_by_twin = |d: glam::DVec3| {
        truth["frames"].as_array().unwrap().iter().any(|f| {
            let c = quat(&f["q_wxyz"]).inverse() * d;
            if c.z >= 0.0 {
                return false;
            }
            let x = 32.0 + fx * c.x / -c.z;
            let y = 24.0 - fx * c.y / -c.z;
            x > 0.0 && x < 64.0 && y > 0.0 && y < 48.0
        })
    };
    const WHITE: [u8; 3] = [255, 255, 255];
    const RED: [u8; 3] = [255, 0, 0];
    const BLUE: [u8; 3] = [0, 0, 255];
    const BLACK: [u8; 3] = [0, 0, 0];
    let grid = Grid::equirect(h);
    let (mut agree, mut red, mut black) = (0usize, 0usize, 0usize);
    for t in 0..w * h {
        let d = grid.texel_dir(t);
        let (a, b) = (c_none[t], c_blur[t]);
        assert!([WHITE, RED, BLACK].contains(&a), "texel {t}: {a:?}");
        match a {
            BLACK => {
                black += 1;
                assert_eq!(b, BLUE, "texel {t}");
                assert_eq!(m_none.texels()[t], [0.0; 3], "texel {t}");
                assert!(m_blur.texels()[t][1] > 0.0, "texel {t}");
            }
            _ => {
                assert_eq!(a, b, "texel {t}");
                assert!(m_none.texels()[t][1] > 0.0, "texel {t}");
            }
        }
        if a == RED {
            red += 1;
            // On the sun, give or take a texel of 2.8 degrees.
            assert!(d.dot(sun_dir) > 7f64.to_radians().cos(), "texel {t}");
        }
        if (a != BLACK) == seen_by_twin(d) {
            agree += 1;
        }
    }
    println!(
        "coverage PNG: {red} red, {black} black of {} texels; twin agrees on {agree}",
        w * h
    );
    assert!(red > 0 && black > w * h / 2, "{red} red, {black} black");
    // Texels on a frame's edge may go either way.
    assert!(agree as f64 > 0.98 * (w * h) as f64, "{agree}");
    // The sun's own texel is red.
    let (u, v) = lightprobe::sphere::equirect_dir_to_uv(sun_dir);
    let k = ((v * h as f64) as usize) * w + (u * w as f64) as usize;
    assert_eq!(c_none[k], RED);
}

// --------------------------------------------------------------- EXIF

/// An EXIF APP1 segment written byte by byte from the TIFF 6.0 and EXIF
/// 2.3 layouts (big-endian "MM"): IFD0 holds only the Exif IFD pointer
/// (tag 0x8769); the Exif IFD holds ExposureTime (0x829A, one RATIONAL,
/// stored after the IFD) and, if given, PhotographicSensitivity (0x8827,
/// one SHORT, inline). Written here rather than by a crate so that the
/// reader under test (kamadak-exif, read-only) is checked against bytes
/// it did not make.
fn exif_app1(exposure: (u32, u32), iso: Option<u16>) -> Vec<u8> {
    let entry = |tag: u16, kind: u16, count: u32, value: [u8; 4]| {
        let mut e = Vec::new();
        e.extend_from_slice(&tag.to_be_bytes());
        e.extend_from_slice(&kind.to_be_bytes());
        e.extend_from_slice(&count.to_be_bytes());
        e.extend_from_slice(&value);
        e
    };
    const LONG: u16 = 4;
    const RATIONAL: u16 = 5;
    const SHORT: u16 = 3;
    let exif_ifd_at: u32 = 8 + 2 + 12 + 4;
    let n: u32 = if iso.is_some() { 2 } else { 1 };
    let data_at = exif_ifd_at + 2 + 12 * n + 4;
    let mut tiff = b"MM\x00\x2a".to_vec();
    tiff.extend_from_slice(&8u32.to_be_bytes());
    tiff.extend_from_slice(&1u16.to_be_bytes());
    tiff.extend(entry(0x8769, LONG, 1, exif_ifd_at.to_be_bytes()));
    tiff.extend_from_slice(&0u32.to_be_bytes());
    assert_eq!(tiff.len() as u32, exif_ifd_at);
    tiff.extend_from_slice(&(n as u16).to_be_bytes());
    tiff.extend(entry(0x829a, RATIONAL, 1, data_at.to_be_bytes()));
    if let Some(iso) = iso {
        let v = iso.to_be_bytes();
        tiff.extend(entry(0x8827, SHORT, 1, [v[0], v[1], 0, 0]));
    }
    tiff.extend_from_slice(&0u32.to_be_bytes());
    assert_eq!(tiff.len() as u32, data_at);
    tiff.extend_from_slice(&exposure.0.to_be_bytes());
    tiff.extend_from_slice(&exposure.1.to_be_bytes());
    let mut payload = b"Exif\x00\x00".to_vec();
    payload.extend(tiff);
    let mut seg = vec![0xff, 0xe1];
    seg.extend_from_slice(&((payload.len() + 2) as u16).to_be_bytes());
    seg.extend(payload);
    seg
}

/// What a frame's EXIF holds: `ExposureTime` as a fraction, and an ISO.
type ExifFields = Option<((u32, u32), Option<u16>)>;

/// The JPEG at `path` with an EXIF segment right after its SOI marker.
fn add_exif(path: &Path, exposure: (u32, u32), iso: Option<u16>) {
    let jpeg = std::fs::read(path).unwrap();
    assert_eq!(jpeg[..2], [0xff, 0xd8]);
    let mut out = jpeg[..2].to_vec();
    out.extend(exif_app1(exposure, iso));
    out.extend_from_slice(&jpeg[2..]);
    std::fs::write(path, out).unwrap();
}

/// The hand-made segment reads back through the library's EXIF reader.
#[test]
fn capture_exif_fixture_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.jpg");
    write_frame(
        &p,
        &Frame8 {
            width: 8,
            height: 8,
            codes: vec![100; 192],
        },
    )
    .unwrap();
    add_exif(&p, (1, 250), Some(400));
    let e = lightprobe::io::read_exif_exposure(&p);
    assert_eq!(e.exposure_s, Some(1.0 / 250.0));
    assert_eq!(e.iso, Some(400.0));
    assert_eq!(read_frame(&p, &Limits::default()).unwrap().codes, {
        let mut q = p.clone();
        q.set_file_name("b.jpg");
        write_frame(
            &q,
            &Frame8 {
                width: 8,
                height: 8,
                codes: vec![100; 192],
            },
        )
        .unwrap();
        read_frame(&q, &Limits::default()).unwrap().codes
    });
}

/// Exposure times from EXIF, ISO as a gain: a JPEG capture whose frames'
/// times are exact fractions `n / 10^6`. Merged with the times in
/// capture.json (A), with no times there and the same fractions in each
/// frame's EXIF (B), and with frame 1's EXIF saying twice the time at half
/// the ISO of the others (C: `2t x 50/100 = t` exactly in floating point),
/// the map is the same bytes; with that doubled time and no ISO (D) it is
/// not (the EXIF's values are what is used).
#[test]
fn capture_merge_reads_exposure_and_iso_from_exif() {
    let base = tempfile::tempdir().unwrap();
    let src = base.path().join("src");
    simulate(
        &src,
        PROBE,
        &[
            "--orientations",
            "2",
            "--exposure",
            "bracket:1,0.25",
            "--frame-size",
            "32x24",
            "--format",
            "jpg",
        ],
    );
    const DEN: u32 = 1_000_000;
    let spec = read_json(&src.join("capture.json"));
    let frames = spec["frames"].as_array().unwrap().clone();
    let nums: Vec<u32> = frames
        .iter()
        .map(|f| (f["exposure_s"].as_f64().unwrap() * f64::from(DEN)).round() as u32)
        .collect();
    let variant = |name: &str, in_json: bool, exif: &dyn Fn(usize) -> ExifFields| {
        let dir = base.path().join(name);
        copy_dir(&src, &dir);
        edit_json(&dir.join("capture.json"), |v| {
            for (k, f) in v["frames"].as_array_mut().unwrap().iter_mut().enumerate() {
                let f = f.as_object_mut().unwrap();
                if in_json {
                    f.insert(
                        "exposure_s".into(),
                        (f64::from(nums[k]) / f64::from(DEN)).into(),
                    );
                } else {
                    f.remove("exposure_s");
                }
            }
        });
        for (k, f) in frames.iter().enumerate() {
            if let Some((t, iso)) = exif(k) {
                add_exif(&dir.join(f["file"].as_str().unwrap()), t, iso);
            }
        }
        let map = dir.join("m.exr");
        ok(&run(
            MERGE,
            &[
                dir.to_str().unwrap(),
                "-o",
                map.to_str().unwrap(),
                "--width",
                "64",
                "--response",
                src.join("response_truth.json").to_str().unwrap(),
                "--refine",
                "none",
                "--quiet",
            ],
        ));
        std::fs::read(map).unwrap()
    };
    let a = variant("a", true, &|_| None);
    let b = variant("b", false, &|k| Some(((nums[k], DEN), None)));
    let c = variant("c", false, &|k| {
        Some(if k == 1 {
            ((2 * nums[k], DEN), Some(50))
        } else {
            ((nums[k], DEN), Some(100))
        })
    });
    let d = variant("d", false, &|k| {
        Some(((if k == 1 { 2 * nums[k] } else { nums[k] }, DEN), None))
    });
    assert!(
        a == b,
        "EXIF exposure times differ from the same times in capture.json"
    );
    assert!(a == c, "ISO was not folded in as a gain");
    assert!(a != d, "a doubled EXIF time changed nothing");
}

/// `calibrate` on a bracket folder with no exposures.txt reads each
/// frame's EXIF: the same JPEG frames give the same curve as with the
/// times listed in exposures.txt (as the same fractions), and the same
/// curve again when one frame's EXIF says twice the time at half the ISO.
#[test]
fn capture_calibrate_reads_exposures_from_exif() {
    let base = tempfile::tempdir().unwrap();
    let png = base.path().join("png");
    std::fs::create_dir_all(&png).unwrap();
    write_bracket(&png, &Curve::Gamma22, 0);
    const DEN: u32 = 1 << 20;
    let listed = std::fs::read_to_string(png.join("exposures.txt")).unwrap();
    let entries: Vec<(String, u32)> = listed
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let (f, t) = l.split_once(' ').unwrap();
            let t: f64 = t.parse().unwrap();
            (
                f.replace(".png", ".jpg"),
                (t * f64::from(DEN)).round() as u32,
            )
        })
        .collect();
    let folder = |name: &str, list: bool, iso_trick: bool| {
        let dir = base.path().join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let mut text = String::new();
        for (k, (file, n)) in entries.iter().enumerate() {
            let frame =
                read_frame(&png.join(file.replace(".jpg", ".png")), &Limits::default()).unwrap();
            let path = dir.join(file);
            write_frame(&path, &frame).unwrap();
            let (t, iso) = match (iso_trick, k) {
                (true, 2) => ((2 * n, DEN), Some(50)),
                (true, _) => ((*n, DEN), Some(100)),
                (false, _) => ((*n, DEN), None),
            };
            add_exif(&path, t, iso);
            text.push_str(&format!("{file} {n}/{DEN}\n"));
        }
        if list {
            std::fs::write(dir.join("exposures.txt"), text).unwrap();
        }
        calibrate(&dir, &[])["values"].clone()
    };
    let listed = folder("listed", true, false);
    let from_exif = folder("exif", false, false);
    let with_iso = folder("iso", false, true);
    assert_eq!(listed, from_exif);
    assert_eq!(listed, with_iso);
}
