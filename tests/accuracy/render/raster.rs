//! The shadow and the coverage rules against geometry worked out on paper.

use crate::common::scene::{constant_maps, rgb8, write_env, write_png, write_sphere};
use crate::common::{render, s as path, stderr};
use glam::{DMat3, DVec3, Vec3};
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_image, Limits};
use lightprobe::render::bvh::Bvh;
use lightprobe::render::raster::{rasterize_tile, setup, Samples, ATTRS};
use lightprobe::render::sampling::EnvSampler;
use lightprobe::render::shadow::Catcher;
use lightprobe::render::Camera;

/// CONVENTIONS section 2, written out again: the centre direction of
/// texel `(i, j)` of a `w x h` equirect map.
fn texel_dir(i: usize, j: usize, w: usize, h: usize) -> DVec3 {
    let u = (i as f64 + 0.5) / w as f64;
    let v = (j as f64 + 0.5) / h as f64;
    let (theta, phi) = (std::f64::consts::PI * v, std::f64::consts::TAU * (u - 0.5));
    DVec3::new(
        theta.sin() * phi.cos(),
        theta.cos(),
        theta.sin() * phi.sin(),
    )
}

/// The ray `o + t d` (t > 0) meets the sphere `(c, r)`.
fn hits_sphere(o: DVec3, d: DVec3, c: DVec3, r: f64) -> bool {
    let d = d.normalize();
    let b = d.dot(o - c);
    let disc = b * b - ((o - c).length_squared() - r * r);
    disc >= 0.0 && -b + disc.sqrt() > 0.0
}

#[test]
fn a_sun_casts_the_analytic_shadow_of_a_sphere_and_leaves_the_rest_untouched() {
    // A unit sphere resting on y = 0, seen from straight above, under an
    // environment that is black but for one texel. Every shadow sample
    // goes to that texel, so each ground pixel is either the photo or
    // black (ratio 0). On paper, a ground point x is in shadow when the
    // ray from x towards the texel's centre direction meets the sphere.
    let dir = crate::common::tempdir();
    let d = dir.path();
    let (w, h) = (128, 64);
    let (si, sj) = (80, 16);
    let mut sun = EnvMap::constant(Grid::equirect(h), [0.0; 3]);
    sun.texels_mut()[sj * w + si] = [1000.0; 3];
    let env = write_env(d, "sun.exr", &sun);
    let (irr, refl) = constant_maps(d, 1.0);
    let size = 201;
    let bg = write_png(d, "bg.png", size, size, |x, y| {
        [20 + (x * 7 % 200) as u8, 20 + (y * 5 % 200) as u8, 120]
    });
    let (png, exr) = (d.join("out.png"), d.join("out.exr"));
    let centre = DVec3::new(0.0, 1.0, 0.0);
    let sphere = write_sphere(d, centre, 1.0, 96);
    let out = render(&[
        "--mesh",
        path(&sphere),
        "--irradiance",
        path(&irr),
        "--reflection",
        path(&refl),
        "--env",
        path(&env),
        "--background",
        path(&bg),
        "-o",
        path(&png),
        "--exr",
        path(&exr),
        "--eye",
        "0,10,0",
        "--target",
        "0,0,0",
        "--up",
        "0,0,-1",
        "--fov-deg",
        "60",
        "--ground-y",
        "0",
        "--kd",
        "0",
        "--ks",
        "0",
        "--ke",
        "100",
        "--ao",
        "off",
        "--shadow",
        "on",
        "--shadow-samples",
        "8",
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let linear = read_image(&exr, &Limits::default()).unwrap().pixels;
    let shown = rgb8(&png);
    let photo = rgb8(&bg);
    let l = texel_dir(si, sj, w, h);
    // The camera of CONVENTIONS 7 for this view: forward -Y, right +X,
    // up' -Z, f = (H/2) / tan(30 degrees).
    let eye = DVec3::new(0.0, 10.0, 0.0);
    let f = (size as f64 / 2.0) / 30f64.to_radians().tan();
    let (mut rendered, mut analytic) = (Vec::new(), Vec::new());
    for py in 0..size as usize {
        for px in 0..size as usize {
            let ray = DVec3::new(0.0, -1.0, 0.0)
                + ((px as f64 + 0.5 - size as f64 / 2.0) / f) * DVec3::X
                - ((py as f64 + 0.5 - size as f64 / 2.0) / f) * DVec3::NEG_Z;
            let i = py * size as usize + px;
            let object = linear[i][0] > 1.0;
            if hits_sphere(eye, ray, centre, 1.0) || object {
                continue;
            }
            let x = eye + (-eye.y / ray.y) * ray;
            if hits_sphere(x, l, centre, 1.0) {
                analytic.push((px as f64, py as f64));
            }
            // Untouched pixels are the photo's bytes; shadowed ones are black.
            let (got, want) = (&shown[3 * i..3 * i + 3], &photo[3 * i..3 * i + 3]);
            if got == [0, 0, 0] {
                rendered.push((px as f64, py as f64));
            } else {
                assert_eq!(got, want, "pixel ({px}, {py}) changed but is not in shadow");
            }
        }
    }
    let centroid = |v: &[(f64, f64)]| {
        let n = v.len() as f64;
        (
            v.iter().map(|p| p.0).sum::<f64>() / n,
            v.iter().map(|p| p.1).sum::<f64>() / n,
        )
    };
    assert!(
        analytic.len() > 300,
        "{} shadow pixels on paper",
        analytic.len()
    );
    let (a, b) = (centroid(&rendered), centroid(&analytic));
    assert!(
        (a.0 - b.0).hypot(a.1 - b.1) < 2.0,
        "shadow centroid {a:?}, on paper {b:?}"
    );
    // Area within a 2-pixel band around the outline: perimeter of the
    // shadow's visible part is under 4 sqrt(area) * 2 for these shapes.
    let band = 2.0 * 8.0 * (analytic.len() as f64).sqrt();
    let diff = (rendered.len() as f64 - analytic.len() as f64).abs();
    assert!(
        diff < band,
        "{} shadow pixels, {} on paper",
        rendered.len(),
        analytic.len()
    );
}

/// A UV sphere's vertices and triangles (radius 1 at `centre`).
fn sphere_mesh(centre: Vec3, rings: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let segs = 2 * rings;
    let mut p = Vec::new();
    for i in 0..=rings {
        let t = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segs {
            let f = std::f32::consts::TAU * j as f32 / segs as f32;
            p.push(centre + Vec3::new(t.sin() * f.cos(), t.cos(), t.sin() * f.sin()));
        }
    }
    let v = |i: usize, j: usize| (i * segs + j % segs) as u32;
    let mut tris = Vec::new();
    for i in 0..rings {
        for j in 0..segs {
            tris.push([v(i, j), v(i, j + 1), v(i + 1, j + 1)]);
            tris.push([v(i, j), v(i + 1, j + 1), v(i + 1, j)]);
        }
    }
    (p, tris)
}

#[test]
fn under_a_grey_sky_the_contact_point_is_darkest_and_far_away_is_one() {
    // A unit sphere resting on the ground under a constant sky: at the
    // contact point the sphere fills the upper hemisphere (the tangent
    // plane there is the ground), so E_with is about 0; at distance d the
    // sphere's cone shrinks like 1/d^2, so the ratio tends to 1.
    let (p, t) = sphere_mesh(Vec3::new(0.0, 1.0, 0.0), 48);
    let bvh = Bvh::new(&p, &t);
    let sky = EnvMap::constant(Grid::equirect(64), [1.0; 3]);
    let sampler = EnvSampler::new(&sky).unwrap();
    let catcher = Catcher::new(&bvh, &sampler, DMat3::IDENTITY, 0.0, 1024, 1e-4);
    let ratio = |x: f64| catcher.ratio(DVec3::new(x, 0.0, 0.3 * x), 1)[0];
    let contact = ratio(0.0);
    assert!(contact < 0.02, "contact {contact}");
    let mut last = contact;
    for k in 1..40 {
        let r = ratio(k as f64 * 0.25);
        assert!(
            r > contact,
            "at {}: {r} <= contact {contact}",
            k as f64 * 0.25
        );
        assert!(
            r > last - 0.02,
            "not rising at {}: {r} after {last}",
            k as f64 * 0.25
        );
        last = r;
    }
    assert!(ratio(40.0) > 0.995, "far {}", ratio(40.0));
}

#[test]
fn a_cube_is_covered_exactly_once_by_its_front_faces() {
    // The 12 triangles of a closed cube: over every sample, the front
    // faces cover it at most once and as often as the back faces do
    // (both are the silhouette); coverage of an edge shared by two front
    // triangles sums to one, never two (the top-left rule), never zero.
    let corner =
        |k: usize| DVec3::new((k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64) - 0.5;
    // Faces as quads, counter-clockwise from outside.
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let tris: Vec<[usize; 3]> = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    for eye in [
        DVec3::new(2.0, 1.5, 3.0),
        DVec3::new(-1.7, -2.2, 1.1),
        DVec3::new(0.0, 0.0, 3.0),
        DVec3::new(3.0, 0.0, 0.0),
    ] {
        let cam = Camera::look_at(eye, DVec3::ZERO, DVec3::Y, 40.0, 64, 48).unwrap();
        let mut screen = Vec::new();
        for t in &tris {
            setup(
                &cam,
                1e-3,
                t.map(|k| (corner(k), [0.0; ATTRS])),
                &mut screen,
            );
        }
        let samples = Samples::Sixteen;
        let n = cam.width * cam.height * samples.count();
        let (mut front, mut back) = (vec![0u32; n], vec![0u32; n]);
        for (k, tri) in screen.iter().enumerate() {
            let tile = rasterize_tile(&screen, &[k as u32], samples, (0, 0, cam.width, cam.height));
            let count = if tri.back { &mut back } else { &mut front };
            for (c, h) in count.iter_mut().zip(&tile.hits) {
                *c += u32::from(h.is_some());
            }
        }
        assert!(
            front.iter().all(|&c| c <= 1),
            "eye {eye}: a sample covered twice"
        );
        assert_eq!(front, back, "eye {eye}: a crack or an overlap");
        assert!(front.iter().filter(|&&c| c == 1).count() > 1000);
    }
}

#[test]
fn attributes_are_interpolated_perspective_correctly() {
    // A floor quad receding from the camera, each vertex carrying its
    // world position as attributes: at every covered sample the
    // interpolated position must be the point where that sample's view
    // ray (CONVENTIONS 7, written out here) meets the floor y = 0.
    // Screen-linear interpolation misses it by up to tens of percent of
    // the depth.
    let cam = Camera::look_at(
        DVec3::new(0.0, 1.0, 2.0),
        DVec3::new(0.0, 0.0, -3.0),
        DVec3::Y,
        60.0,
        48,
        32,
    )
    .unwrap();
    let corners = [
        DVec3::new(-4.0, 0.0, 1.0),
        DVec3::new(4.0, 0.0, 1.0),
        DVec3::new(4.0, 0.0, -30.0),
        DVec3::new(-4.0, 0.0, -30.0),
    ];
    let with_attr = |p: DVec3| {
        let mut a = [0.0; ATTRS];
        a[..3].copy_from_slice(&p.to_array());
        (p, a)
    };
    let mut screen = Vec::new();
    for t in [[0, 1, 2], [0, 2, 3]] {
        setup(&cam, 1e-3, t.map(|k| with_attr(corners[k])), &mut screen);
    }
    let samples = Samples::Four;
    let list: Vec<u32> = (0..screen.len() as u32).collect();
    let tile = rasterize_tile(&screen, &list, samples, (0, 0, cam.width, cam.height));
    let (forward, right, up) = (
        (DVec3::new(0.0, -1.0, -5.0)).normalize(),
        DVec3::X,
        DVec3::X.cross(DVec3::new(0.0, -1.0, -5.0).normalize()),
    );
    let f = 16.0 / 30f64.to_radians().tan();
    let mut checked = 0;
    for (s, hit) in tile.hits.iter().enumerate() {
        let Some(hit) = hit else { continue };
        let (pixel, k) = (s / 4, s % 4);
        let (px, py) = ((pixel % 48) as f64, (pixel / 48) as f64);
        let x = px + samples.offset_px(k % 2);
        let y = py + samples.offset_px(k / 2);
        let d = forward + ((x - 24.0) / f) * right - ((y - 16.0) / f) * up;
        let want = DVec3::new(0.0, 1.0, 2.0) + (-1.0 / d.y) * d;
        let a = screen[hit.tri as usize].attributes(hit.b);
        let got = DVec3::new(a[0], a[1], a[2]);
        // Vertices are snapped to 1/256 pixel: allow that much of a pixel's
        // footprint on the floor.
        let footprint = want.distance(DVec3::new(0.0, 1.0, 2.0)) / f / d.normalize().y.abs();
        assert!(
            got.distance(want) < 0.01 * footprint + 1e-9,
            "sample ({x}, {y}): {got} vs {want}"
        );
        checked += 1;
    }
    assert!(checked > 1000, "{checked}");
}
