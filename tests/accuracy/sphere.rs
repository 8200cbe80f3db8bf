//! The grids of CONVENTIONS sections 2-3 through the public API: round
//! trips between directions and texel coordinates, texel centres that land
//! in their own texel, exact solid angles, seamless cube lookups and
//! resampling between layouts.
//!
//! Every expected value is computed here from the CONVENTIONS formulas (or
//! by brute-force integration), never by calling the function under test
//! twice.

use glam::DVec3;
use lightprobe::envmap::{resample, EnvMap, Grid, Rgb};
use lightprobe::sphere::{equirect_dir_to_uv, equirect_uv_to_dir, Face, FaceCoord};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use std::f64::consts::PI;

/// A unit direction, uniform on the sphere (`y` uniform in `[-1, 1]` and
/// `phi` uniform is Archimedes' equal-area map).
fn unit_dir() -> impl Strategy<Value = DVec3> {
    (-1.0f64..=1.0, 0.0f64..(2.0 * PI)).prop_map(|(y, phi)| {
        let r = (1.0 - y * y).max(0.0).sqrt();
        DVec3::new(r * phi.cos(), y, r * phi.sin())
    })
}

/// Any non-zero direction of any length (the lookups must not care).
fn any_dir() -> impl Strategy<Value = DVec3> {
    (unit_dir(), -6.0f64..6.0).prop_map(|(d, log_len)| d * 10f64.powf(log_len))
}

fn face() -> impl Strategy<Value = Face> {
    (0usize..6).prop_map(|k| Face::ALL[k])
}

fn grid() -> impl Strategy<Value = Grid> {
    prop_oneof![
        (1usize..=300).prop_map(Grid::equirect),
        (1usize..=300).prop_map(|size| Grid::Cube { size }),
    ]
}

/// Round trips through texel coordinates lose only rounding: the
/// functions are a few `f64` operations each (atan2, acos, a division),
/// about 1e-15; 1e-12 leaves room and still catches any formula slip.
const ROUND_TRIP: f64 = 1e-12;

/// The texel of `grid` that direction `d` falls in, from the CONVENTIONS
/// formulas alone (sections 2 and 3), written out independently of the
/// library's inverse mappings.
fn texel_of(grid: Grid, d: DVec3) -> usize {
    let d = d.normalize();
    match grid {
        Grid::Equirect { width, height } => {
            // u = 0.5 + atan2(z, x) / (2 pi), v = acos(y) / pi.
            let u = 0.5 + d.z.atan2(d.x) / (2.0 * PI);
            let v = d.y.acos() / PI;
            let i = ((u * width as f64).floor() as usize).min(width - 1);
            let j = ((v * height as f64).floor() as usize).min(height - 1);
            j * width + i
        }
        Grid::Cube { size } => {
            // The face is the largest |component|; (s, t) inverts the
            // table row d = m (..) of that face with m = |that component|.
            let (x, y, z) = (d.x, d.y, d.z);
            let (face, s, t) = if x.abs() >= y.abs() && x.abs() >= z.abs() {
                if x > 0.0 {
                    (0, -z / x, -y / x) // +X: ( 1, -t, -s)
                } else {
                    (1, -z / x, y / x) // -X: (-1, -t,  s)
                }
            } else if y.abs() >= z.abs() {
                if y > 0.0 {
                    (2, x / y, z / y) // +Y: ( s,  1,  t)
                } else {
                    (3, -x / y, z / y) // -Y: ( s, -1, -t)
                }
            } else if z > 0.0 {
                (4, x / z, -y / z) // +Z: ( s, -t,  1)
            } else {
                (5, x / z, y / z) // -Z: (-s, -t, -1)
            };
            let n = size as f64;
            let cell = |c: f64| (((c + 1.0) * 0.5 * n).floor() as usize).min(size - 1);
            (face * size + cell(t)) * size + cell(s)
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 512,
        // The default looks for lib.rs or main.rs above the test file,
        // which an integration-test module has not got: keep a failing
        // case next to this file instead.
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn equirect_direction_to_uv_and_back(d in unit_dir()) {
        let (u, v) = equirect_dir_to_uv(d);
        prop_assert!((0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v), "{u} {v}");
        let back = equirect_uv_to_dir(u, v);
        prop_assert!((back - d).length() <= ROUND_TRIP, "{d} -> ({u}, {v}) -> {back}");
    }

    #[test]
    fn equirect_uv_to_direction_and_back(u in 0.0f64..1.0, v in 1e-3f64..(1.0 - 1e-3)) {
        // Away from the poles, where u is defined and acos well-conditioned
        // (dv/dy = 1 / (pi sin(pi v)) <= 1 / (pi sin(pi 1e-3)) ~ 100).
        let d = equirect_uv_to_dir(u, v);
        prop_assert!((d.length() - 1.0).abs() <= ROUND_TRIP);
        let (u2, v2) = equirect_dir_to_uv(d);
        // u is periodic: 0 and 1 are the same meridian.
        let du = (u2 - u).abs();
        prop_assert!(du.min(1.0 - du) <= ROUND_TRIP, "u {u} -> {u2}");
        prop_assert!((v2 - v).abs() <= ROUND_TRIP, "v {v} -> {v2}");
    }

    #[test]
    fn cube_direction_to_face_point_and_back(d in any_dir()) {
        let fc = FaceCoord::from_dir(d);
        prop_assert!(fc.s.abs() <= 1.0 && fc.t.abs() <= 1.0, "{fc:?}");
        // The face is the one of the largest |component|, with its sign.
        let (_, _, normal) = fc.face.axes();
        prop_assert!((d.dot(normal) - d.abs().max_element()).abs() <= 1e-15 * d.length());
        let back = fc.face.point_dir(fc.s, fc.t).normalize();
        let want = d.normalize();
        prop_assert!((back - want).length() <= ROUND_TRIP, "{d} -> {fc:?} -> {back}");
    }

    #[test]
    fn cube_face_point_to_direction_and_back(
        face in face(), s in -1.0f64..1.0, t in -1.0f64..1.0, scale in 1e-3f64..1e3,
    ) {
        let fc = FaceCoord::from_dir(face.point_dir(s, t) * scale);
        prop_assert_eq!(fc.face, face);
        prop_assert!((fc.s - s).abs() <= ROUND_TRIP && (fc.t - t).abs() <= ROUND_TRIP, "{fc:?}");
    }

    #[test]
    fn texel_centres_land_in_their_own_texel(grid in grid(), at in 0.0f64..1.0) {
        let t = ((at * grid.len() as f64) as usize).min(grid.len() - 1);
        let d = grid.texel_dir(t);
        prop_assert!((d.length() - 1.0).abs() <= ROUND_TRIP);
        prop_assert_eq!(texel_of(grid, d), t, "{:?} texel {} looks along {}", grid, t, d);
        // The centre is also where texel_point_dir puts (0.5, 0.5).
        prop_assert!((grid.texel_point_dir(t, 0.5, 0.5) - d).length() <= ROUND_TRIP);
    }

    #[test]
    fn points_inside_a_texel_land_in_it(
        grid in grid(), at in 0.0f64..1.0, ox in 0.01f64..0.99, oy in 0.01f64..0.99,
    ) {
        let t = ((at * grid.len() as f64) as usize).min(grid.len() - 1);
        prop_assert_eq!(texel_of(grid, grid.texel_point_dir(t, ox, oy)), t);
    }

    #[test]
    fn cube_texel_solid_angle_matches_numerical_integration(
        size in 1usize..=64, at in 0.0f64..1.0,
    ) {
        // The solid angle of a face patch is the integral of the area
        // element (1 + s^2 + t^2)^(-3/2) ds dt (the cosine of the ray to
        // the plane over the squared distance). A 64 x 64 midpoint rule on
        // the texel errs by about (h^2 / 24)(|f_ss| + |f_tt|) / f relative,
        // with h the sub-step (2 / size / 64 <= 1/32) and
        // f_ss / f = (15 s^2 / rho^2 - 3) / rho^2 in [-3, 2.25]
        // (rho^2 = 1 + s^2 + t^2): below 2.5e-4 (measured 6.0e-5 over every
        // texel of sizes 1-64).
        let grid = Grid::Cube { size };
        let t = ((at * grid.len() as f64) as usize).min(grid.len() - 1);
        let (i, j) = (t % size, (t / size) % size);
        const STEPS: usize = 64;
        let h = 2.0 / size as f64 / STEPS as f64;
        let mut integral = 0.0;
        for a in 0..STEPS {
            for b in 0..STEPS {
                let s = -1.0 + 2.0 * i as f64 / size as f64 + (a as f64 + 0.5) * h;
                let tt = -1.0 + 2.0 * j as f64 / size as f64 + (b as f64 + 0.5) * h;
                integral += (1.0 + s * s + tt * tt).powf(-1.5) * h * h;
            }
        }
        let exact = grid.texel_solid_angle(t);
        prop_assert!(((exact - integral) / integral).abs() < 2.5e-4, "{exact} vs {integral}");
    }

    #[test]
    fn equirect_texel_solid_angle_matches_numerical_integration(
        height in 1usize..=64, at in 0.0f64..1.0,
    ) {
        // dOmega = integral over the texel of sin(theta) dtheta dphi, by a
        // 256-step midpoint rule in theta (relative error h^2 / 24 for sin,
        // h = pi / height / 256: 6.3e-6 for a one-row map, as measured).
        let grid = Grid::equirect(height);
        let t = ((at * grid.len() as f64) as usize).min(grid.len() - 1);
        let j = t / (2 * height);
        const STEPS: usize = 256;
        let h = PI / height as f64 / STEPS as f64;
        let dphi = 2.0 * PI / (2 * height) as f64;
        let integral: f64 = (0..STEPS)
            .map(|k| (PI * j as f64 / height as f64 + (k as f64 + 0.5) * h).sin() * h * dphi)
            .sum();
        let exact = grid.texel_solid_angle(t);
        prop_assert!(((exact - integral) / integral).abs() < 7e-6, "{exact} vs {integral}");
    }
}

#[test]
fn solid_angles_sum_to_4pi() {
    // THEORY section 2: the exact texel solid angles tile the sphere, so
    // they sum to 4 pi to rounding. Recursive summation of n positive
    // terms errs by at most about n u times the sum (Higham, "Accuracy and
    // Stability of Numerical Algorithms", section 4.2; u = 2^-53); each
    // term adds a few u of its own, and the corner values A(x, y) that
    // neighbouring cube texels share are computed identically, so they
    // cancel exactly. Measured: at most 2.4e-12 (512 x 256).
    for n in [1usize, 2, 8, 64, 256] {
        for grid in [Grid::equirect(n), Grid::Cube { size: n }] {
            let mut total = 0.0f64;
            for t in 0..grid.len() {
                let dw = grid.texel_solid_angle(t);
                assert!(dw > 0.0, "{grid:?} texel {t}: {dw}");
                total += dw;
            }
            let rounding = (grid.len() + 8) as f64 * f64::EPSILON / 2.0 * 4.0 * PI;
            assert!(
                (total - 4.0 * PI).abs() <= rounding,
                "{grid:?}: {total}, {:e} off",
                total - 4.0 * PI
            );
        }
    }
}

#[test]
fn every_texel_centre_of_small_grids_lands_in_its_texel() {
    // The exhaustive companion of the property test, on the sizes where
    // an off-by-one or a flipped face axis cannot hide among many texels.
    for n in 1..=8 {
        for grid in [Grid::equirect(n), Grid::Cube { size: n }] {
            for t in 0..grid.len() {
                assert_eq!(texel_of(grid, grid.texel_dir(t)), t, "{grid:?}");
            }
        }
    }
}

/// A smooth field with different gradients in every channel and a
/// quadratic term, so that nothing cancels by symmetry.
fn smooth_field(d: DVec3) -> Rgb {
    [
        (1.0 + d.x) as f32,
        (2.0 + 0.5 * d.y + d.z) as f32,
        (3.0 + d.z * d.x - 0.7 * d.y) as f32,
    ]
}

fn max_channel_difference(a: Rgb, b: Rgb) -> f32 {
    (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f32::max)
}

/// How far either side of a seam the two lookups are taken, along the
/// faces' normals: small enough that the field itself changes by nothing
/// measurable in `f32` (1e-9 of its unit-size gradient).
const SEAM_STEP: f64 = 1e-9;

/// Two lookups `SEAM_STEP` apart may differ by the `f32` rounding of two
/// bilinear blends of values up to 4 (three roundings of ulp(4) / 2 =
/// 2.4e-7 each, on either side): at most about 1.5e-6 (measured: 2.4e-7,
/// one ulp of 2-4). A seam, by contrast, is of the order of what the field
/// changes over a texel (0.02-0.3 for the sizes below).
const SEAM_TOLERANCE: f32 = 2e-6;

/// Face sizes of the seam tests: the degenerate one-texel face, where
/// every lookup reads across edges, and two ordinary ones.
const SEAM_SIZES: [usize; 3] = [1, 2, 8];

/// The largest jump found, and where.
#[derive(Default)]
struct Worst {
    jump: f32,
    at: String,
}

impl Worst {
    fn record(&mut self, jump: f32, at: impl FnOnce() -> String) {
        if jump > self.jump {
            self.jump = jump;
            self.at = at();
        }
    }
}

/// Looks `p` up from just inside face `a` and just inside face `b` (both
/// planes hold `p`): `p + step N_a` and `p + step N_b` meet the cube on
/// `a` and on `b` respectively, a step away from `p`.
fn jump_across(map: &EnvMap, p: DVec3, a: Face, b: Face) -> f32 {
    let in_a = p + SEAM_STEP * a.axes().2;
    let in_b = p + SEAM_STEP * b.axes().2;
    assert_eq!(FaceCoord::from_dir(in_a).face, a, "{p}");
    assert_eq!(FaceCoord::from_dir(in_b).face, b, "{p}");
    max_channel_difference(map.sample(in_a), map.sample(in_b))
}

/// The faces other than `face` whose plane holds the point `p` of `face`'s
/// plane: one on an edge, two at a corner, none inside the face.
fn neighbours_through(face: Face, p: DVec3) -> impl Iterator<Item = Face> {
    Face::ALL
        .into_iter()
        .filter(move |&f| f != face && (p.dot(f.axes().2) - 1.0).abs() < 1e-12)
}

#[test]
fn cube_lookups_are_continuous_across_every_edge() {
    // CONVENTIONS section 3: bilinear lookups never show seams. For each
    // face A and each of its four edges, points p on the edge are looked
    // up from just inside A and just inside the neighbour B; a continuous
    // lookup gives the same value. Here |along| <= 1 - 1/N, outside the
    // corners' half-texel squares (those are the next test).
    let mut seams = Vec::new();
    for size in SEAM_SIZES {
        let map = EnvMap::from_fn(Grid::Cube { size }, smooth_field);
        let limit = 1.0 - 1.0 / size as f64;
        let mut worst = Worst::default();
        for face in Face::ALL {
            for k in 0..=64 {
                let along = -limit + 2.0 * limit * k as f64 / 64.0;
                for (s, t) in [(1.0, along), (-1.0, along), (along, 1.0), (along, -1.0)] {
                    let p = face.point_dir(s, t);
                    let mut neighbours = 0;
                    for nb in neighbours_through(face, p) {
                        neighbours += 1;
                        worst.record(jump_across(&map, p, face, nb), || {
                            format!("{face:?} (s, t) = ({s}, {t}) vs {nb:?}")
                        });
                    }
                    assert_eq!(neighbours, 1, "{face:?} ({s}, {t}) is on one edge");
                }
            }
        }
        if worst.jump > SEAM_TOLERANCE {
            seams.push(format!("N = {size}: {} at {}", worst.jump, worst.at));
        }
    }
    assert!(seams.is_empty(), "seams:\n{}", seams.join("\n"));
}

#[test]
fn cube_lookups_are_continuous_at_every_corner() {
    // Three faces meet at each corner. Points of face A's edges inside a
    // corner's half-texel square (|along| from 1 - 1/N to 1, the corner
    // itself included), where the bilinear stencil reaches diagonally off
    // the face, are looked up from just inside A and just inside every
    // other face whose plane holds them (one on an edge, two at the
    // corner). The same tolerance as on the edges: a seam is a seam.
    let mut seams = Vec::new();
    for size in SEAM_SIZES {
        let map = EnvMap::from_fn(Grid::Cube { size }, smooth_field);
        let mut worst = Worst::default();
        for face in Face::ALL {
            for (cs, ct) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                for k in 0..=16 {
                    let along = 1.0 - k as f64 / 16.0 / size as f64;
                    for (s, t) in [(cs, ct * along), (cs * along, ct)] {
                        let p = face.point_dir(s, t);
                        for nb in neighbours_through(face, p) {
                            worst.record(jump_across(&map, p, face, nb), || {
                                format!("{face:?} (s, t) = ({s}, {t}) vs {nb:?}")
                            });
                        }
                    }
                }
            }
        }
        if worst.jump > SEAM_TOLERANCE {
            seams.push(format!("N = {size}: {} at {}", worst.jump, worst.at));
        }
    }
    assert!(seams.is_empty(), "seams:\n{}", seams.join("\n"));
}

#[test]
fn resampling_equirect_to_cube_and_back_keeps_a_smooth_field() {
    // 128 x 64 -> six 48 x 48 faces -> 128 x 64. Error budget of the
    // round trip for an equirect texel at direction c (h_e = pi / 64, the
    // equirect spacing in theta and phi; h_c = 2 / 48, the cube spacing in
    // face coordinates):
    //
    // 1. Each cube texel is one bilinear lookup of the equirect map
    //    (48 texels per face are finer than 64 rows, so no supersampling):
    //    tensor-product linear interpolation errs by at most
    //    (h^2 / 8) (max|f_xx| + max|f_yy|), here with
    //    max(|f_theta theta| + |f_phi phi|) = 3.03 (channel 3, from
    //    f = 3 + zx - 0.7 y: sin^2(theta) sin(2 phi) / 2 - 0.7 cos(theta)):
    //    3.012e-4 * 3.03 = 9.13e-4.
    // 2. Each texel back is the mean of 2 x 2 lookups in the cube (a cube
    //    texel is 1.5 times coarser) at offsets (+-h_e/4, +-h_e/4): their
    //    mean differs from f(c) by (h_e/4)^2 / 2 * 3.03 = 2.28e-4 (first
    //    order cancels by symmetry).
    // 3. A cube lookup whose stencil stays on one face errs by
    //    (h_c^2 / 8)(max|f_ss| + max|f_tt|) = 2.17e-4 * 2.23 = 4.84e-4 on
    //    the exact field; the texels' own error (1.) passes through the
    //    convex bilinear weights unchanged.
    //
    // Total 1.63e-3 (plus f32 rounding, ~1e-6), for texels whose four
    // lookups all stay inside a face, |s|, |t| <= 1 - 1/N. Near a face
    // edge the stencil reads the neighbour face's texel nearest the
    // extended-plane texel centre, which stands up to 1/N of face
    // coordinate (<= 1/N rad) along the edge from that centre, with weight
    // at most 1/2 (plus at a corner the diagonal texel, weight <= 1/4, up
    // to 2/N rad away): a first-order term of at most G / N with G = 1.22
    // the largest tangential gradient (|(z, -0.7, x)|), 0.0254 at N = 48.
    // The second-derivative maxima were found by finite differences over
    // a 201 x 201 grid per face and a 301 x 301 grid in (theta, phi).
    //
    // Measured: 1.09e-3 inside faces, 1.12e-3 near edges.
    const INSIDE_FACES: f32 = 1.65e-3;
    const NEAR_EDGES: f32 = INSIDE_FACES + 1.22 / 48.0;
    let n = 48;
    let eq = EnvMap::from_fn(Grid::equirect(64), smooth_field);
    let cube = resample(&eq, Grid::Cube { size: n });
    let back = resample(&cube, Grid::equirect(64));
    let grid = eq.grid();
    for t in 0..grid.len() {
        let inside = [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)]
            .iter()
            .all(|&(ox, oy)| {
                let fc = FaceCoord::from_dir(grid.texel_point_dir(t, ox, oy));
                fc.s.abs().max(fc.t.abs()) <= 1.0 - 1.0 / n as f64
            });
        let tolerance = if inside { INSIDE_FACES } else { NEAR_EDGES };
        let error = max_channel_difference(back.texels()[t], eq.texels()[t]);
        assert!(
            error <= tolerance,
            "texel {t} (inside a face: {inside}): {:?} vs {:?}",
            back.texels()[t],
            eq.texels()[t]
        );
    }
}

#[test]
fn the_library_grids_match_the_tests_own_geometry() {
    // The library's texel directions and solid angles against
    // `common::sphere_texels`, which the twins use and which is written
    // from CONVENTIONS sections 2 and 3 without the library's helpers:
    // both must agree to rounding on every texel (directions to 1e-15,
    // solid angles to 1e-13 relative: the same formulas, evaluated in
    // another order).
    for grid in [
        Grid::equirect(1),
        Grid::equirect(5),
        Grid::equirect(16),
        Grid::Cube { size: 1 },
        Grid::Cube { size: 3 },
        Grid::Cube { size: 8 },
    ] {
        for (t, &(d, dw)) in crate::common::sphere_texels(grid).iter().enumerate() {
            let lib = grid.texel_dir(t);
            assert!(
                (lib - d).length() < 1e-15,
                "{grid:?} texel {t}: {lib} vs {d}"
            );
            let lib_dw = grid.texel_solid_angle(t);
            assert!(
                ((lib_dw - dw) / dw).abs() < 1e-13,
                "{grid:?} texel {t}: {lib_dw} vs {dw}"
            );
        }
    }
}

#[test]
fn ties_between_faces_go_to_x_then_y_then_z() {
    // `FaceCoord::from_dir` documents: the largest absolute component picks
    // the face, ties go to x before y before z. On an edge or a corner the
    // point is on both faces, so s and t are +-1 or 0 either way; only the
    // face tells the rule apart.
    for (d, face, s, t) in [
        (DVec3::new(1.0, 1.0, 0.0), Face::PosX, 0.0, -1.0),
        (DVec3::new(-1.0, -1.0, 0.0), Face::NegX, 0.0, 1.0),
        (DVec3::new(1.0, 0.0, 1.0), Face::PosX, -1.0, 0.0),
        (DVec3::new(0.0, 1.0, 1.0), Face::PosY, 0.0, 1.0),
        (DVec3::new(0.0, -1.0, -1.0), Face::NegY, 0.0, 1.0),
        (DVec3::new(1.0, 1.0, 1.0), Face::PosX, -1.0, -1.0),
        (DVec3::new(-2.0, 2.0, -2.0), Face::NegX, -1.0, -1.0),
        (DVec3::new(0.0, 0.0, -3.0), Face::NegZ, 0.0, 0.0),
    ] {
        let c = FaceCoord::from_dir(d);
        assert_eq!((c.face, c.s, c.t), (face, s, t), "{d}");
    }
}
