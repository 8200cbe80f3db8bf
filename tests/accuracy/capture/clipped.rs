//! Clipped means clipped (issue 20): with sensor noise a saturated pixel
//! reads 253 or 254 as often as 255, and those codes must still count as
//! clipped.

use super::*;
use glam::{DQuat, DVec3};

/// Whether camera-to-world orientation `q` of a pinhole camera `w x h`,
/// horizontal field `hfov_deg`, sees world direction `d` strictly inside
/// its frame (CONVENTIONS section 6: pixel `(px, py)` looks along `((px +
/// 0.5 - cx) / fx, -(py + 0.5 - cy) / fy, -1)`, `fx = fy = (w / 2) /
/// tan(hfov / 2)`, so direction `c` lands at `x = cx + fx c.x / -c.z`,
/// `y = cy - fy c.y / -c.z` in pixel units).
fn sees(q: DQuat, d: DVec3, w: f64, h: f64, hfov_deg: f64) -> bool {
    let c = q.inverse() * d;
    if c.z >= 0.0 {
        return false;
    }
    let f = (w / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
    let x = w / 2.0 + f * c.x / -c.z;
    let y = h / 2.0 - f * c.y / -c.z;
    x > 0.0 && x < w && y > 0.0 && y < h
}

/// A lamp of radiance 402 (radius 3 degrees) in a grey room of radiance
/// 1, a 4x and 1/8x bracket: the 1/8x frames expose the lamp at about
/// 0.18 x 402 / 8 = 9 times the clip level, so it is clipped in every
/// frame, and with noise 0.004 (one code) its pixels read 253 to 255. Its
/// texel must carry at least the lower bound the shortest clipped
/// exposure proves, `f^-1(255) / t_min` in every channel (exactly it: no
/// frame measures it), with the bound's colour within 2 %, and be counted
/// saturated. (Before the margin it merged to 12.5 / 19.9 / 74.)
#[test]
fn a_lamp_clipped_in_every_frame_keeps_its_lower_bound_under_noise() {
    let dir = crate::common::tempdir();
    let lamp = DVec3::new(0.5, 0.3, -1.0).normalize();
    let cos_lamp = 3f64.to_radians().cos();
    let probe = EnvMap::from_fn(Grid::equirect(512), |d| {
        if d.dot(lamp) > cos_lamp {
            [402.0; 3]
        } else {
            [1.0; 3]
        }
    });
    let probe_path = dir.path().join("lamp.exr");
    write_map(&probe, &probe_path, &Default::default()).unwrap();
    let cap = dir.path().join("cap");
    simulate(
        &cap,
        probe_path.to_str().unwrap(),
        &["--exposure", "bracket:4,0.125", "--noise", "0.004"],
    );
    let response = cap.join("response_truth.json");
    let (map, coverage, report) = merge(
        &cap,
        "lamp",
        &["--refine", "none", "--response", response.to_str().unwrap()],
    );
    // The shortest exposure among the frames that see the lamp's centre.
    let capture = read_json(&cap.join("capture.json"));
    let truth = read_json(&cap.join("truth.json"));
    let cam = &capture["camera"];
    let (w, h, hfov) = (
        cam["width"].as_f64().unwrap(),
        cam["height"].as_f64().unwrap(),
        cam["hfov_deg"].as_f64().unwrap(),
    );
    let t_min = capture["frames"]
        .as_array()
        .unwrap()
        .iter()
        .zip(truth["frames"].as_array().unwrap())
        .filter(|(_, t)| sees(quat(&t["q_wxyz"]), lamp, w, h, hfov))
        .map(|(f, _)| f["exposure_s"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert!(t_min.is_finite(), "no frame sees the lamp");
    // response.json holds exp(g) per code: f^-1(255) is its last row.
    let top = &read_json(&response)["values"][255];
    let bound: Vec<f64> = (0..3).map(|c| top[c].as_f64().unwrap() / t_min).collect();
    // The merged texel nearest the lamp's centre (CONVENTIONS section 2).
    let m = read_map(&map, &ReadOptions::default()).unwrap();
    let (mw, mh) = (m.grid().row_len(), m.grid().rows());
    let u = 0.5 + lamp.z.atan2(lamp.x) / (2.0 * std::f64::consts::PI);
    let v = lamp.y.acos() / std::f64::consts::PI;
    let (i, j) = ((u * mw as f64) as usize, (v * mh as f64) as usize);
    let got = m.texels()[j * mw + i].map(f64::from);
    println!(
        "lamp: merged {:.1} / {:.1} / {:.1}, bound {:.1} / {:.1} / {:.1} (t_min {t_min:.5}); clip margin {}",
        got[0], got[1], got[2], bound[0], bound[1], bound[2], report["clip"]["margin"]
    );
    for c in 0..3 {
        assert!(
            got[c] >= bound[c] * (1.0 - 1e-5),
            "channel {c}: {} under the bound {}",
            got[c],
            bound[c]
        );
    }
    for c in [0, 2] {
        let ratio = (got[c] / got[1]) / (bound[c] / bound[1]);
        assert!((ratio - 1.0).abs() < 0.02, "channel {c} against G: {ratio}");
    }
    assert!(report["saturated"].as_f64().unwrap() > 0.0);
    // The coverage PNG says so at the lamp: red, clipped in every frame
    // that saw it (CONVENTIONS' coverage colours).
    let cov = read_frame(&coverage, &Limits::default()).unwrap();
    assert_eq!((cov.width, cov.height), (mw, mh));
    let k = 3 * (j * mw + i);
    assert_eq!(&cov.codes[k..k + 3], &[255, 0, 0], "coverage at the lamp");
    // One code of noise leaves clipped pixels within a few codes of 255.
    let margin = report["clip"]["margin"][1].as_u64().unwrap();
    assert!((1..=5).contains(&margin), "margin {margin}");
}
