//! How `render` chooses its maps and its environment (issue 10, "Maps"
//! and "The environment itself"), run through the binary.
//!
//! The maps folder is written here by hand, in the manifest format of
//! CONVENTIONS section 5, with reflection maps that are constant and of
//! different colours: with `kd 0, ks 1` every fully covered pixel of the
//! linear EXR is then the reflection term itself, whatever the normal, and
//! the blend the renderer applies can be read off and compared with the
//! one computed here from the two files.

use crate::common::scene::{write_env, write_png, write_sphere};
use crate::common::{s as path, stderr};
use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_image, read_map, Limits, ReadOptions};
use std::path::{Path, PathBuf};
use std::process::Output;

/// The reflection maps' colours: s = 10 and s = 80.
const LOW: [f32; 3] = [1.0, 0.5, 0.25];
const HIGH: [f32; 3] = [0.2, 0.4, 0.8];

/// A prefilter folder with an irradiance map and reflection maps of
/// s = 10 and 80, whose manifest names `input` as its input.
fn maps_folder(dir: &Path, input: &str) -> PathBuf {
    let maps = dir.join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    write_env(
        &maps,
        "irradiance.exr",
        &EnvMap::constant(Grid::equirect(8), [0.3; 3]),
    );
    write_env(
        &maps,
        "reflection_s10.exr",
        &EnvMap::constant(Grid::equirect(16), LOW),
    );
    write_env(
        &maps,
        "reflection_s80.exr",
        &EnvMap::constant(Grid::equirect(16), HIGH),
    );
    let output = |kind: &str, s: Option<u32>, file: &str, h: usize| {
        serde_json::json!({"kind": kind, "shininess": s, "path": file, "method": "accurate",
            "layout": "equirect", "width": 2 * h, "height": h, "seconds": 0.0})
    };
    let manifest = serde_json::json!({
        "tool": "prefilter", "version": "0.1.0", "input": input, "method": "accurate",
        "params": {},
        "outputs": [
            output("irradiance", None, "irradiance.exr", 8),
            output("reflection", Some(10), "reflection_s10.exr", 16),
            output("reflection", Some(80), "reflection_s80.exr", 16),
        ]
    });
    std::fs::write(maps.join("manifest.json"), manifest.to_string()).unwrap();
    maps
}

/// `render` in `cwd` on a sphere over a small grey photo, `kd 0, ks 1`.
fn run_in(cwd: &Path, dir: &Path, extra: &[&str]) -> Output {
    let sphere = dir.join("sphere.obj");
    if !sphere.exists() {
        write_sphere(dir, DVec3::ZERO, 1.0, 16);
    }
    let bg = dir.join("bg.png");
    if !bg.exists() {
        write_png(dir, "bg.png", 48, 36, |_, _| [90, 90, 90]);
    }
    let mut args = vec![
        "--mesh",
        path(&sphere),
        "--background",
        path(&bg),
        "--eye",
        "0,0,4",
        "--kd",
        "0",
        "--ks",
        "1",
        "--samples",
        "1",
        "--ao",
        "off",
        "--json",
    ];
    args.extend_from_slice(extra);
    crate::common::run_in(crate::common::RENDER, cwd, &args)
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).expect("--json prints JSON")
}

/// The value of the EXR's centre pixel (on the sphere).
fn centre(exr: &Path) -> [f32; 3] {
    let img = read_image(exr, &Limits::default()).unwrap();
    img.pixels[(img.height / 2) * img.width + img.width / 2]
}

/// The one texel value of a constant map file.
fn constant_of(p: &Path) -> [f32; 3] {
    let map = read_map(p, &ReadOptions::default()).unwrap();
    let first = map.texels()[0];
    assert!(map.texels().iter().all(|t| *t == first));
    first
}

#[test]
fn a_shininess_between_the_folders_is_blended_in_log_s_with_a_note() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    let maps = maps_folder(d, "nowhere.exr");
    let exr = d.join("out.exr");
    // s = 40 lies between 10 and 80: on paper the weight of the s = 80
    // map is t = ln(40 / 10) / ln(80 / 10) = 2 ln 2 / 3 ln 2 = 2/3.
    let out = run_in(
        d,
        d,
        &[
            "--maps",
            path(&maps),
            "--shininess",
            "40",
            "--shadow",
            "off",
            "-o",
            path(&d.join("out.png")),
            "--exr",
            path(&exr),
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert_eq!(err.lines().count(), 1, "not one line: {err:?}");
    assert!(
        err.starts_with("warning: ") && err.contains("blending 10 and 80 in log s"),
        "{err:?}"
    );
    let low = constant_of(&maps.join("reflection_s10.exr"));
    let high = constant_of(&maps.join("reflection_s80.exr"));
    let t = 2.0 / 3.0;
    let got = centre(&exr);
    for k in 0..3 {
        let want = (1.0 - t) * f64::from(low[k]) + t * f64::from(high[k]);
        assert!(
            (f64::from(got[k]) - want).abs() < 1e-6,
            "channel {k}: {got:?}, want {want}"
        );
    }
    let summary = json(&out);
    let weights: Vec<f64> = summary["reflection"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["weight"].as_f64().unwrap())
        .collect();
    assert!((weights[0] - 1.0 / 3.0).abs() < 1e-12 && (weights[1] - t).abs() < 1e-12);
    // An exact match is used alone, without a note.
    let out = run_in(
        d,
        d,
        &[
            "--maps",
            path(&maps),
            "--shininess",
            "80",
            "--shadow",
            "off",
            "-o",
            path(&d.join("out.png")),
            "--exr",
            path(&exr),
        ],
    );
    assert!(
        out.status.success() && stderr(&out).is_empty(),
        "{}",
        stderr(&out)
    );
    assert_eq!(centre(&exr), high);
}

#[test]
fn a_shininess_outside_the_folders_range_takes_the_nearest_map_with_a_note() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    let maps = maps_folder(d, "nowhere.exr");
    let exr = d.join("out.exr");
    for (s, want) in [("5", LOW), ("1000", HIGH)] {
        let out = run_in(
            d,
            d,
            &[
                "--maps",
                path(&maps),
                "--shininess",
                s,
                "--shadow",
                "off",
                "-o",
                path(&d.join("out.png")),
                "--exr",
                path(&exr),
            ],
        );
        assert!(out.status.success(), "{}", stderr(&out));
        let err = stderr(&out);
        assert_eq!(err.lines().count(), 1, "s {s}: not one line: {err:?}");
        assert!(
            err.starts_with("warning: ") && err.contains("outside the folder's 10 to 80"),
            "{err:?}"
        );
        // The nearest map alone, not an extrapolation of the two.
        assert_eq!(centre(&exr), want, "s {s}");
    }
}

#[test]
fn the_environment_defaults_to_the_manifests_input_from_the_working_directory_then_the_folder() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    let maps = maps_folder(d, "probe.exr");
    let sky = EnvMap::constant(Grid::equirect(16), [1.0; 3]);
    let elsewhere = d.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let run = |cwd: &Path| {
        run_in(
            cwd,
            d,
            &[
                "--maps",
                path(&maps),
                "--shininess",
                "80",
                "-o",
                path(&d.join("out.png")),
            ],
        )
    };
    // Beside the manifest only: found from the folder.
    write_env(&maps, "probe.exr", &sky);
    let out = run(&elsewhere);
    assert!(out.status.success(), "{}", stderr(&out));
    let summary = json(&out);
    assert_eq!(summary["env"], path(&maps.join("probe.exr")));
    assert_eq!(
        summary["env_choice"],
        "the manifest's input, from its folder"
    );
    // In the working directory too: that one, as typed, comes first.
    write_env(&elsewhere, "probe.exr", &sky);
    let out = run(&elsewhere);
    assert!(out.status.success(), "{}", stderr(&out));
    let summary = json(&out);
    assert_eq!(summary["env"], "probe.exr");
    assert_eq!(summary["env_choice"], "the manifest's input");
    // In neither: one line naming it, exit 1, nothing written.
    std::fs::remove_file(d.join("out.png")).unwrap();
    std::fs::remove_file(elsewhere.join("probe.exr")).unwrap();
    std::fs::remove_file(maps.join("probe.exr")).unwrap();
    let out = run(&elsewhere);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "not one line: {err:?}");
    assert!(
        err.starts_with("error: probe.exr: ") && err.contains("--env"),
        "{err:?}"
    );
    assert!(!d.join("out.png").exists());
}

#[test]
fn explicit_maps_without_env_let_the_reflection_map_stand_in_with_a_note() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    // A reflection map with a bright region overhead, so that the sphere
    // casts a shadow on the plane under it (y = -1, in view below the
    // horizon).
    let refl_map = EnvMap::from_fn(Grid::equirect(16), |w| {
        [(0.2 + 4.0 * w.y.max(0.0).powi(4)) as f32; 3]
    });
    let refl = write_env(d, "refl.exr", &refl_map);
    let irr = write_env(d, "irr.exr", &EnvMap::constant(Grid::equirect(8), [0.5; 3]));
    let files = ["--irradiance", path(&irr), "--reflection", path(&refl)];
    let (png, given) = (d.join("out.png"), d.join("given.png"));
    let mut args = files.to_vec();
    args.extend_from_slice(&["-o", path(&png)]);
    let out = run_in(d, d, &args);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert_eq!(err.lines().count(), 1, "not one line: {err:?}");
    assert!(
        err.starts_with("warning: no --env: the reflection map ")
            && err.contains("refl.exr")
            && err.contains("stands in"),
        "{err:?}"
    );
    let summary = json(&out);
    assert_eq!(summary["env"], path(&refl));
    assert!(summary["frame"]["shadow_rays"].as_u64().unwrap() > 0);
    // The same image as naming that map with --env, without the note.
    let mut args = files.to_vec();
    args.extend_from_slice(&["--env", path(&refl), "-o", path(&given)]);
    let out = run_in(d, d, &args);
    assert!(
        out.status.success() && stderr(&out).is_empty(),
        "{}",
        stderr(&out)
    );
    assert!(std::fs::read(&png).unwrap() == std::fs::read(&given).unwrap());
}
