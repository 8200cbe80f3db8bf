//! `render` with a sun (issue 25), as a user runs it: a maps folder's
//! `sun.json` is used by default and `--sun off` ignores it, `--sun FILE`
//! names one; a bad one is a one-line error naming it; with a sun the
//! shadow's environment is the folder's residual; the bytes are the same
//! for any thread count; `--json` counts the sun's rays.

use crate::common::scene::{write_env, write_png};
use crate::common::{render, s as path, stderr};
use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::sun::Sun;
use std::path::{Path, PathBuf};
use std::process::Output;

/// A high sun, half a degree wide: towards `(0.3, 0.9, 0.2)`, E = 20.
fn sun() -> Sun {
    let omega = 2.0 * std::f64::consts::PI * (1.0 - 0.5f64.to_radians().cos());
    let e = [20.0, 18.0, 15.0];
    Sun {
        direction: DVec3::new(0.3, 0.9, 0.2).normalize().to_array(),
        angular_radius_deg: 0.5,
        solid_angle_sr: omega,
        irradiance: e,
        radiance: e.map(|c| c / omega),
        illuminance: lightprobe::sun::luminance(e),
        texels: 3,
        threshold: 0.5,
    }
}

/// A maps folder (constant maps of 0.4, the residual 0.4 over a darker
/// ground half) with `sun.json`; the manifest lists the residual when
/// `list_residual`, and names a probe that does not exist as its input
/// (with a sun it is never read).
fn folder(dir: &Path, list_residual: bool) -> PathBuf {
    let maps = dir.join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    let c = EnvMap::constant(Grid::equirect(16), [0.4; 3]);
    write_env(&maps, "irradiance.exr", &c);
    write_env(&maps, "reflection_s80.exr", &c);
    let residual = EnvMap::from_fn(Grid::equirect(32), |d| {
        [if d.y > 0.0 { 0.4 } else { 0.1 }; 3]
    });
    write_env(&maps, "residual.exr", &residual);
    let output = |kind: &str, s: Option<u32>, file: &str, h: usize| {
        serde_json::json!({"kind": kind, "shininess": s, "path": file, "method": "accurate",
            "layout": "equirect", "width": 2 * h, "height": h, "seconds": 0.0})
    };
    let mut outputs = vec![
        output("irradiance", None, "irradiance.exr", 16),
        output("reflection", Some(80), "reflection_s80.exr", 16),
    ];
    if list_residual {
        outputs.push(output("residual", None, "residual.exr", 32));
    }
    // The manifest's sun as prefilter writes it: the light and its files.
    let mut sun_entry = serde_json::to_value(sun()).unwrap();
    sun_entry["files"] = serde_json::json!(["sun.json"]);
    let manifest = serde_json::json!({
        "tool": "prefilter", "version": "0.1.0", "input": "nowhere_with_the_sun.hdr",
        "method": "accurate", "params": {}, "outputs": outputs,
        "sun": sun_entry, "maps_exclude_sun": true
    });
    std::fs::write(maps.join("manifest.json"), manifest.to_string()).unwrap();
    std::fs::write(maps.join("sun.json"), sun().to_json()).unwrap();
    maps
}

/// The bunny on a small photo, lit by `maps`, to `out.png` and `out.exr`
/// in `dir`, with `--json`.
fn bunny(dir: &Path, maps: &Path, extra: &[&str]) -> Output {
    let bg = dir.join("bg.png");
    if !bg.exists() {
        write_png(dir, "bg.png", 64, 48, |x, y| {
            [(x * 3) as u8, (y * 5) as u8, 90]
        });
    }
    let (png, exr) = (dir.join("out.png"), dir.join("out.exr"));
    let mut args = vec![
        "--mesh",
        "samples/bunny.obj",
        "--fit",
        "--maps",
        path(maps),
        "--background",
        path(&bg),
        "-o",
        path(&png),
        "--exr",
        path(&exr),
        "--eye",
        "0,1.5,3",
        "--target",
        "0,0.5,0",
        "--ao-rays",
        "8",
        "--shadow-samples",
        "16",
        "--json",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    render(&args)
}

fn summary(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", stderr(out));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn outputs(dir: &Path) -> (Vec<u8>, Vec<u8>) {
    (
        std::fs::read(dir.join("out.png")).unwrap(),
        std::fs::read(dir.join("out.exr")).unwrap(),
    )
}

#[test]
fn a_sun_renders_the_same_bytes_on_one_and_two_threads_and_json_counts_its_rays() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    let maps = folder(d, true);
    let one = summary(&bunny(d, &maps, &["--threads", "1"]));
    let first = outputs(d);
    let two = summary(&bunny(d, &maps, &["--threads", "2"]));
    assert!(
        first == outputs(d),
        "the bytes differ between 1 and 2 threads"
    );
    let frame = &one["frame"];
    assert_eq!(frame["sun_rays"], two["frame"]["sun_rays"]);
    // The ground alone traces 16 sun rays a ground pixel: more than the
    // 16 env rays' count once the object's are added.
    let (sun_rays, env_rays) = (
        frame["sun_rays"].as_u64().unwrap(),
        frame["shadow_rays"].as_u64().unwrap(),
    );
    assert!(sun_rays > env_rays && env_rays > 0, "{frame}");
    assert!(frame["sun_seconds"].as_f64().unwrap() > 0.0, "{frame}");
    assert_eq!(one["sun"]["specular"], "centre");
    assert_eq!(one["sun"]["samples"], 16);
    assert!(one["sun"]["path"].as_str().unwrap().ends_with("sun.json"));
    // The shadow's environment is the residual, not the manifest's input.
    assert!(
        one["env"].as_str().unwrap().ends_with("residual.exr"),
        "{one}"
    );
    assert_eq!(one["env_choice"], "the manifest's residual");
}

#[test]
fn sun_off_ignores_the_folder_s_sun_and_a_bad_sun_json_is_one_line_naming_it() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    let maps = folder(d, false);
    // Unlisted, the residual is still found beside sun.json.
    let with = summary(&bunny(d, &maps, &[]));
    assert_eq!(with["env_choice"], "the folder's residual");
    let lit = outputs(d);
    // --sun off: the folder as if it had no sun.json (the residual given
    // as --env, since the manifest's input is not there), byte for byte.
    let residual = maps.join("residual.exr");
    let off = summary(&bunny(
        d,
        &maps,
        &["--sun", "off", "--env", path(&residual)],
    ));
    assert!(off.get("sun").is_none(), "{off}");
    assert_eq!(off["frame"]["sun_rays"], 0);
    let ignored = outputs(d);
    assert!(ignored != lit, "--sun off changed nothing");
    std::fs::rename(maps.join("sun.json"), d.join("sun.json")).unwrap();
    summary(&bunny(d, &maps, &["--env", path(&residual)]));
    assert!(
        outputs(d) == ignored,
        "--sun off is not the folder without its sun"
    );
    // --sun FILE names it explicitly: the same image as from the folder.
    let named = summary(&bunny(d, &maps, &["--sun", path(&d.join("sun.json"))]));
    assert_eq!(named["sun"]["choice"], "given");
    assert!(outputs(d) == lit);
    std::fs::rename(d.join("sun.json"), maps.join("sun.json")).unwrap();
    // A bad sun.json, in the folder or named: one line naming it, no
    // output; --sun off ignores the folder's.
    for (text, says) in [
        ("{\"direction\": [0, 1, 0]}", "not a sun.json"),
        (
            &sun().to_json().replace(
                "\"angular_radius_deg\": 0.5",
                "\"angular_radius_deg\": 120.0",
            )[..],
            "angular_radius_deg is 120",
        ),
    ] {
        std::fs::write(maps.join("sun.json"), text).unwrap();
        for o in ["out.png", "out.exr"] {
            let _ = std::fs::remove_file(d.join(o));
        }
        for extra in [vec![], vec!["--sun", path(&maps.join("sun.json"))]] {
            let out = bunny(d, &maps, &extra);
            let err = stderr(&out);
            assert_eq!(out.status.code(), Some(1), "{err}");
            assert_eq!(err.lines().count(), 1, "{err:?}");
            assert!(
                err.starts_with("error: ") && err.contains("sun.json") && err.contains(says),
                "{err}"
            );
            assert!(!d.join("out.png").exists() && !d.join("out.exr").exists());
        }
        summary(&bunny(
            d,
            &maps,
            &["--sun", "off", "--env", path(&residual)],
        ));
    }
    // A sun without a residual: the shadow would count it twice with the
    // manifest's input, so it is an error naming the residual it looked
    // for, unless --env gives the environment.
    std::fs::write(maps.join("sun.json"), sun().to_json()).unwrap();
    std::fs::rename(&residual, d.join("kept.exr")).unwrap();
    let out = bunny(d, &maps, &[]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("residual.exr") && err.contains("--env"),
        "{err}"
    );
    summary(&bunny(d, &maps, &["--env", path(&d.join("kept.exr"))]));
}
