//! `capture-merge calibrate` against response curves known on paper
//! (gamma 2.2, an S-curve, a masked border) and against OpenCV's Debevec
//! calibration of the memorial bracket.

use super::{ln_errors, ln_rows, truth_ln};
use crate::common::capture::*;
use crate::common::{ok, run, MERGE};
use lightprobe::capture::simulate::Curve;
use serde_json::Value;
use std::path::Path;

#[test]
fn capture_calibrate_recovers_gamma_and_scurve_within_0_05() {
    for (name, curve) in [("gamma2.2", Curve::Gamma22), ("scurve", Curve::SCurve)] {
        let dir = crate::common::tempdir();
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
    let dir = crate::common::tempdir();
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
    let dir = crate::common::tempdir();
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
    let Some(src) = crate::common::shared_data(
        "capture_calibrate_full_memorial_agrees_with_opencv",
        "brackets/memorial",
    ) else {
        return;
    };
    let dir = crate::common::tempdir();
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
