//! The sun as a disc light (issue 25), measured against geometry and
//! radiometry done here, never with the renderer's own helpers: the
//! penumbra's width against the disc's visible fraction integrated across
//! the edge, the diffuse and specular terms on paper and against a
//! numeric integral over the disc, and the shadow catcher's ratio with
//! the sun counted on both sides.
//!
//! Every scene is lit by a maps folder written here: zero (or constant)
//! maps standing for the residual, `residual.exr`, and a `sun.json`.

use crate::common::scene::{write_env, write_png};
use crate::common::{render, s as path, stderr};
use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_image, write_images, Image, Limits};
use lightprobe::sun::Sun;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// A `sun.json` record towards `dir` of radius `radius_deg` and
/// irradiance `e`.
pub fn sun_record(dir: DVec3, radius_deg: f64, e: [f64; 3]) -> Sun {
    let omega = 2.0 * PI * (1.0 - radius_deg.to_radians().cos());
    Sun {
        direction: dir.normalize().to_array(),
        angular_radius_deg: radius_deg,
        solid_angle_sr: omega,
        irradiance: e,
        radiance: e.map(|c| c / omega),
        illuminance: 0.2126 * e[0] + 0.7152 * e[1] + 0.0722 * e[2],
        texels: 1,
        threshold: 0.5,
    }
}

/// A maps folder under a sky of constant radiance `sky` (the residual):
/// the irradiance and reflection maps of s = 80 and 300 are `sky`
/// (CONVENTIONS 4: a constant map prefilters to itself), so is
/// `residual.exr`, and `sun.json` holds `sun`.
pub fn sun_folder(dir: &Path, sky: f32, sun: &Sun) -> PathBuf {
    let maps = dir.join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    let map = EnvMap::constant(Grid::equirect(16), [sky; 3]);
    for name in [
        "irradiance.exr",
        "reflection_s80.exr",
        "reflection_s300.exr",
    ] {
        write_env(&maps, name, &map);
    }
    write_env(
        &maps,
        "residual.exr",
        &EnvMap::constant(Grid::equirect(64), [sky; 3]),
    );
    let output = |kind: &str, s: Option<u32>, file: &str, h: usize| {
        serde_json::json!({"kind": kind, "shininess": s, "path": file, "method": "accurate",
            "layout": "equirect", "width": 2 * h, "height": h, "seconds": 0.0})
    };
    let manifest = serde_json::json!({
        "tool": "prefilter", "version": "0.1.0", "input": "probe_with_its_sun.hdr",
        "method": "accurate", "params": {},
        "outputs": [
            output("irradiance", None, "irradiance.exr", 16),
            output("reflection", Some(80), "reflection_s80.exr", 16),
            output("reflection", Some(300), "reflection_s300.exr", 16),
            output("residual", None, "residual.exr", 64),
        ]
    });
    std::fs::write(maps.join("manifest.json"), manifest.to_string()).unwrap();
    std::fs::write(maps.join("sun.json"), sun.to_json()).unwrap();
    maps
}

/// A linear EXR background of `w x h`, every pixel 1: the composite's
/// linear value on the ground is then the shadow ratio itself.
fn white_exr(dir: &Path, w: usize, h: usize) -> PathBuf {
    let p = dir.join("white.exr");
    let img = Image {
        width: w,
        height: h,
        pixels: vec![[1.0; 3]; w * h],
    };
    write_images(&[(&p, &img)]).unwrap();
    p
}

/// An OBJ of quads, each four corners counter-clockwise seen from the
/// side its normal `n` points to (flat-shaded: one file normal each).
fn write_quads(dir: &Path, name: &str, quads: &[([DVec3; 4], DVec3)]) -> PathBuf {
    let mut text = String::new();
    for (k, (q, n)) in quads.iter().enumerate() {
        for p in q {
            text += &format!("v {} {} {}\n", p.x, p.y, p.z);
        }
        text += &format!("vn {} {} {}\n", n.x, n.y, n.z);
        let (a, b, c, d, m) = (4 * k + 1, 4 * k + 2, 4 * k + 3, 4 * k + 4, k + 1);
        text += &format!("f {a}//{m} {b}//{m} {c}//{m}\nf {a}//{m} {c}//{m} {d}//{m}\n");
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A horizontal strip `x in [x0, x1]`, `z in [-len, len]` at height `y`,
/// facing up.
fn strip(x0: f64, x1: f64, y: f64, len: f64) -> ([DVec3; 4], DVec3) {
    (
        [
            DVec3::new(x0, y, len),
            DVec3::new(x1, y, len),
            DVec3::new(x1, y, -len),
            DVec3::new(x0, y, -len),
        ],
        DVec3::Y,
    )
}

/// Renders `mesh` lit by `maps` looking straight down from height
/// `above` at `(cx, 0, 0)` over `half` either side in x, `w x h` pixels
/// (columns along +x, rows along +z), ground at y = 0, and returns the
/// linear EXR and the ground x of each column (CONVENTIONS 7: the ground
/// is perpendicular to the view, so column `i` sees `x = cx + above (i +
/// 1/2 - w/2) / f`, `f = (h/2) / tan(fov/2)`).
#[allow(clippy::too_many_arguments)]
fn look_down(
    dir: &Path,
    mesh: &Path,
    maps: &Path,
    cx: f64,
    above: f64,
    half: f64,
    (w, h): (usize, usize),
    extra: &[&str],
) -> (Image, Vec<f64>) {
    let f = above * (w as f64 / 2.0) / half;
    let fov = 2.0 * ((h as f64 / 2.0) / f).atan().to_degrees();
    let bg = white_exr(dir, w, h);
    let (exr, png) = (dir.join("out.exr"), dir.join("out.png"));
    let (eye, target, fov_s) = (
        format!("{cx},{above},0"),
        format!("{cx},0,0"),
        format!("{fov}"),
    );
    let mut args = vec![
        "--mesh",
        path(mesh),
        "--maps",
        path(maps),
        "--background",
        path(&bg),
        "-o",
        path(&png),
        "--exr",
        path(&exr),
        "--eye",
        &eye,
        "--target",
        &target,
        "--up",
        "0,0,-1",
        "--fov-deg",
        &fov_s,
        "--ground-y",
        "0",
        "--samples",
        "1",
        "--ao",
        "off",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let out = render(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    let img = read_image(&exr, &Limits::default()).unwrap();
    let xs = (0..w)
        .map(|i| cx + above * (i as f64 + 0.5 - w as f64 / 2.0) / f)
        .collect();
    (img, xs)
}

/// The mean over rows of channel 0, per column.
fn column_means(img: &Image) -> Vec<f64> {
    (0..img.width)
        .map(|i| {
            (0..img.height)
                .map(|j| f64::from(img.pixels[j * img.width + i][0]))
                .sum::<f64>()
                / img.height as f64
        })
        .collect()
}

/// Where a profile falling from 1 to 0 along `xs` crosses `level`
/// (linear between the two samples around it; the first crossing).
fn crossing(xs: &[f64], p: &[f64], level: f64) -> f64 {
    for k in 1..p.len() {
        if p[k - 1] >= level && p[k] < level {
            let t = (p[k - 1] - level) / (p[k - 1] - p[k]);
            return xs[k - 1] + t * (xs[k] - xs[k - 1]);
        }
    }
    panic!("the profile never crosses {level}: {p:?}");
}

/// The twin: the fraction of the sun's disc (radius `alpha`, around the
/// unit `l`) seen from the ground point `(x, 0, 0)` past a horizontal
/// strip `x in [x0, x1]` at height `h` (infinitely long in z), by a
/// midpoint rule over the disc in its tangent plane (`n x n` cells, each
/// of solid angle `da db / (1 + a^2 + b^2)^(3/2)`).
fn visible_fraction(x: f64, l: DVec3, alpha: f64, (x0, x1, h): (f64, f64, f64), n: usize) -> f64 {
    let e1 = l.cross(DVec3::Z).normalize();
    let e2 = l.cross(e1);
    let t = alpha.tan();
    let (mut open, mut all) = (0.0, 0.0);
    for i in 0..n {
        for j in 0..n {
            let a = -t + 2.0 * t * (i as f64 + 0.5) / n as f64;
            let b = -t + 2.0 * t * (j as f64 + 0.5) / n as f64;
            if a * a + b * b > t * t {
                continue;
            }
            let dw = 1.0 / (1.0 + a * a + b * b).powf(1.5);
            let w = (l + a * e1 + b * e2).normalize();
            // Where the ray x + s w reaches the strip's height.
            let at = x + h * w.x / w.y;
            all += dw;
            if !(x0..=x1).contains(&at) {
                open += dw;
            }
        }
    }
    open / all
}

#[test]
fn the_penumbra_has_the_width_of_the_sun_s_disc() {
    // A strip 0.5 wide at height 1 over x in [-0.25, 0.25], the sun at
    // elevation 45 degrees towards -x: the shadow lies over x in
    // [0.75, 1.25] and its leading edge, at x = 0.75, is a penumbra whose
    // width grows with the disc (about 2 alpha h / sin^2(45 deg)). The
    // residual is black, so the ground's ratio is the disc's visible
    // fraction; the rows of the image (along the strip) are averaged.
    let geometry = (-0.25, 0.25, 1.0);
    let l = DVec3::new(-1.0, 1.0, 0.0).normalize();
    for radius_deg in [0.5, 2.0] {
        let dir = crate::common::tempdir();
        let d = dir.path();
        let maps = sun_folder(d, 0.0, &sun_record(l, radius_deg, [5.0; 3]));
        let mesh = write_quads(d, "bar.obj", &[strip(-0.25, 0.25, 1.0, 50.0)]);
        // Three penumbra widths (4 alpha h) either side of the edge.
        let half = 6.0 * radius_deg.to_radians();
        let (img, xs) = look_down(d, &mesh, &maps, 0.75, 10.0, half, (401, 101), &[]);
        let p = column_means(&img);
        let (lit, umbra) = (p[0], p[p.len() - 1]);
        assert!(lit == 1.0 && umbra == 0.0, "lit {lit}, umbra {umbra}");
        let width = crossing(&xs, &p, 0.1) - crossing(&xs, &p, 0.9);
        let alpha = radius_deg.to_radians();
        let twin: Vec<f64> = xs
            .iter()
            .map(|&x| visible_fraction(x, l, alpha, geometry, 200))
            .collect();
        let want = crossing(&xs, &twin, 0.1) - crossing(&xs, &twin, 0.9);
        // The twin against paper: the disc's radius lands 2 alpha h /
        // ... = alpha h / sin^2(45 deg) = 2 alpha wide on the ground, and a
        // straight edge uncovers a disc from 10 % to 90 % over 1.374 radii
        // (the segment (acos t - t sqrt(1 - t^2)) / pi is 0.1 at t =
        // 0.687), so the width is 2.748 alpha.
        assert!(
            (want / (2.748 * alpha) - 1.0).abs() < 0.03,
            "{radius_deg} deg: twin width {want}"
        );
        assert!(
            (width - want).abs() < 0.15 * want,
            "{radius_deg} deg: 10-90 % width {width}, the disc's {want}"
        );
    }
}

/// The centre pixel of an odd-sized render of `mesh` from `eye` towards
/// the origin, lit by `maps`, one sample a pixel, no shadow.
fn centre_pixel(d: &Path, mesh: &Path, maps: &Path, eye: &str, extra: &[&str]) -> [f32; 3] {
    let bg = write_png(d, "bg.png", 41, 31, |_, _| [0, 0, 0]);
    let (exr, png) = (d.join("centre.exr"), d.join("centre.png"));
    let mut args = vec![
        "--mesh",
        path(mesh),
        "--maps",
        path(maps),
        "--background",
        path(&bg),
        "-o",
        path(&png),
        "--exr",
        path(&exr),
        "--eye",
        eye,
        "--target",
        "0,0,0",
        "--samples",
        "1",
        "--shadow",
        "off",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let out = render(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    read_image(&exr, &Limits::default()).unwrap().pixels[15 * 41 + 20]
}

#[test]
fn the_sun_s_diffuse_term_is_kd_e_cos_over_pi_and_ao_never_dims_it() {
    // A flat floor y = 0 (normal +Y, x and z in [-1, 1]) with a wall
    // just beyond its edge at x = -1.05 (z in [-3, 3], 2 high) that
    // occludes the floor's ambient occlusion (AO on) but not the sun,
    // which is towards +x. The residual is black, so the centre pixel
    // (the floor's origin) is k_d E max(n.l, 0) / pi on paper, whatever
    // the AO: AO darkens the residual's diffuse only. Under a constant
    // residual sky c the same pixel is k_d (A c + E n.l / pi) with A
    // clearly under 1 there, which shows the AO is at work.
    let dir = crate::common::tempdir();
    let d = dir.path();
    let l = DVec3::new(1.0, 2.0, 0.5).normalize();
    let e = [2.0, 3.0, 4.0];
    let floor = strip(-1.0, 1.0, 0.0, 1.0);
    let wall = (
        [
            DVec3::new(-1.05, 0.0, -3.0),
            DVec3::new(-1.05, 0.0, 3.0),
            DVec3::new(-1.05, 2.0, 3.0),
            DVec3::new(-1.05, 2.0, -3.0),
        ],
        DVec3::X,
    );
    let mesh = write_quads(d, "floor.obj", &[floor, wall]);
    let kd = [0.5, 0.25, 0.75];
    let flags = ["--kd", "0.5,0.25,0.75", "--ks", "0"];
    let maps = sun_folder(d, 0.0, &sun_record(l, 0.5, e));
    let got = centre_pixel(d, &mesh, &maps, "0,3,2", &flags);
    let sun: [f64; 3] = std::array::from_fn(|c| kd[c] * e[c] * l.y / PI);
    for c in 0..3 {
        assert!(
            (f64::from(got[c]) - sun[c]).abs() < 1e-5 * sun[c],
            "channel {c}: {got:?}, want {}",
            sun[c]
        );
    }
    let sky = 1.0;
    let maps = sun_folder(d, sky, &sun_record(l, 0.5, e));
    let got = centre_pixel(d, &mesh, &maps, "0,3,2", &flags);
    for c in 0..3 {
        let ao = (f64::from(got[c]) - sun[c]) / (kd[c] * f64::from(sky));
        assert!(ao > 0.3 && ao < 0.95, "channel {c}: A = {ao}");
    }
}

/// `((s + 1) / (2 pi)) (1 / Omega) integral_disc max(0, r.w)^s dw` by a
/// midpoint rule in the disc's tangent plane (`n x n` cells).
fn lobe_over_disc(r: DVec3, l: DVec3, alpha: f64, s: f64, n: usize) -> f64 {
    let e1 = l.cross(DVec3::X).normalize();
    let e2 = l.cross(e1);
    let t = alpha.tan();
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..n {
            let a = -t + 2.0 * t * (i as f64 + 0.5) / n as f64;
            let b = -t + 2.0 * t * (j as f64 + 0.5) / n as f64;
            if a * a + b * b > t * t {
                continue;
            }
            let dw = (2.0 * t / n as f64).powi(2) / (1.0 + a * a + b * b).powf(1.5);
            let w = (l + a * e1 + b * e2).normalize();
            sum += r.dot(w).max(0.0).powf(s) * dw;
        }
    }
    let omega = 2.0 * PI * (1.0 - alpha.cos());
    (s + 1.0) / (2.0 * PI) * sum / omega
}

#[test]
fn the_sun_s_specular_term_is_the_lobe_at_its_centre_or_over_its_disc() {
    // The floor seen from (0, 3, 2): the centre pixel's reflection
    // direction is r = (0, 3, -2) / sqrt 13. The sun is put gamma away
    // from r in the y-z plane. k_d 0, k_s 0.7, black residual:
    // - half a degree, s = 80 (s alpha^2 / 4 = 0.0015, the centre):
    //   0.7 ((s + 1) / (2 pi)) E cos(gamma)^s on paper;
    // - two degrees, s = 300 (0.09, integrated): the lobe's mean over the
    //   disc, integrated here on a 600 x 600 grid, which at gamma = 0 is
    //   more than 5 % under the centre's value, so the centre would fail.
    let dir = crate::common::tempdir();
    let d = dir.path();
    let mesh = write_quads(d, "floor.obj", &[strip(-1.0, 1.0, 0.0, 1.0)]);
    let r = DVec3::new(0.0, 3.0, -2.0).normalize();
    let elevation = r.y.atan2(-r.z);
    let towards = |gamma_deg: f64| {
        let e = elevation + gamma_deg.to_radians();
        DVec3::new(0.0, e.sin(), -e.cos())
    };
    let e = [1.0, 2.0, 3.0];
    for (radius_deg, s, gamma_deg) in [
        (0.5, 80.0, 0.0),
        (0.5, 80.0, 5.0),
        (2.0, 300.0, 0.0),
        (2.0, 300.0, 1.5),
        (2.0, 300.0, 3.0),
    ] {
        let l = towards(gamma_deg);
        let maps = sun_folder(d, 0.0, &sun_record(l, radius_deg, e));
        let shininess = format!("{s}");
        let got = centre_pixel(
            d,
            &mesh,
            &maps,
            "0,3,2",
            &["--kd", "0", "--ks", "0.7", "--shininess", &shininess],
        );
        let alpha = radius_deg.to_radians();
        let centre = (s + 1.0) / (2.0 * PI) * r.dot(l).powf(s);
        let lobe = if s * alpha * alpha / 4.0 <= 0.01 {
            assert!(
                (centre - lobe_over_disc(r, l, alpha, s, 300)).abs() < 0.01 * centre,
                "the centre stands for the disc"
            );
            centre
        } else {
            let disc = lobe_over_disc(r, l, alpha, s, 600);
            if gamma_deg == 0.0 {
                assert!(disc < 0.95 * centre, "{disc} vs {centre}");
            }
            disc
        };
        for c in 0..3 {
            let want = 0.7 * e[c] * lobe;
            assert!(
                (f64::from(got[c]) - want).abs() < 0.01 * want,
                "{radius_deg} deg, s {s}, gamma {gamma_deg}: {got:?}, want {want}"
            );
        }
    }
}

#[test]
fn the_catcher_s_ratio_counts_the_sun_a_high_sun_casts_a_crisp_shadow() {
    // A strip 0.2 wide at height 1 (x in [-0.1, 0.1], 100 long), the sun
    // half a degree wide at elevation 70 degrees towards -x, E = 10, over
    // a constant residual sky c = 1: E_env = pi c on the ground, the sun
    // E sin 70 = 9.40. The umbra is centred on x = cot 70 = 0.364.
    // On paper, at a ground point the strip hides the cosine-weighted
    // fraction F = (sin b1 - sin b0) / 2 of the sky (the view factor of
    // an infinite strip, b the angles of its edges from the vertical),
    // so the ratio is
    //   umbra: E_env (1 - F) / (E_env + E_sun),
    //   lit:   (E_env (1 - F) + E_sun) / (E_env + E_sun),
    // and without the sun in the ratio the umbra would be 1 - F (0.92).
    let dir = crate::common::tempdir();
    let d = dir.path();
    let elev = 70f64.to_radians();
    let l = DVec3::new(-elev.cos(), elev.sin(), 0.0);
    let maps = sun_folder(d, 1.0, &sun_record(l, 0.5, [10.0; 3]));
    let mesh = write_quads(d, "bar.obj", &[strip(-0.1, 0.1, 1.0, 50.0)]);
    let centre = 1.0 / elev.tan();
    let (img, xs) = look_down(
        d,
        &mesh,
        &maps,
        centre,
        10.0,
        0.2,
        (201, 101),
        &["--shadow-samples", "256"],
    );
    let p = column_means(&img);
    let (e_env, e_sun) = (PI, 10.0 * elev.sin());
    let view_factor = |x: f64| {
        let b0 = (x - 0.1).atan2(1.0);
        let b1 = (x + 0.1).atan2(1.0);
        (b1.sin() - b0.sin()) / 2.0
    };
    let (mut umbra, mut lit) = (Vec::new(), Vec::new());
    for (&x, &v) in xs.iter().zip(&p) {
        let f = view_factor(x);
        if (x - centre).abs() < 0.08 {
            umbra.push((v, e_env * (1.0 - f) / (e_env + e_sun)));
        } else if (x - centre).abs() > 0.12 {
            lit.push((v, (e_env * (1.0 - f) + e_sun) / (e_env + e_sun)));
        }
    }
    assert!(umbra.len() > 50 && lit.len() > 20);
    let mean = |v: &[(f64, f64)], k: usize| {
        v.iter()
            .map(|p| if k == 0 { p.0 } else { p.1 })
            .sum::<f64>()
            / v.len() as f64
    };
    let (umbra_got, umbra_want) = (mean(&umbra, 0), mean(&umbra, 1));
    let (lit_got, lit_want) = (mean(&lit, 0), mean(&lit, 1));
    assert!(
        (umbra_got - umbra_want).abs() < 0.02,
        "umbra {umbra_got}, on paper {umbra_want}"
    );
    assert!(
        (lit_got - lit_want).abs() < 0.01,
        "lit {lit_got}, on paper {lit_want}"
    );
    assert!(umbra_got < 0.3 && lit_got > 0.9, "{umbra_got} {lit_got}");
    // Crisp: from the lit side to the umbra within the half-degree
    // penumbra (2 alpha / sin^2(70 deg) = 0.02 on the ground) plus a
    // pixel each side (0.002).
    let mid = (umbra_want + lit_want) / 2.0;
    let from = crossing(&xs, &p, lit_want - 0.1 * (lit_want - umbra_want));
    let to = crossing(&xs, &p, umbra_want + 0.1 * (lit_want - umbra_want));
    assert!(to - from < 0.024, "edge width {} (mid {mid})", to - from);
}
