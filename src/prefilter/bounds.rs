//! Which input texels a lobe can reach: exact, conservative spans per row.
//!
//! The lobe around axis `r` is cut off outside the cap `{w : r.w >= k}`.
//! Only texel *centres* are ever evaluated, so a row's span is exact when it
//! holds every texel whose centre lies in the cap:
//!
//! - an equirect row is a circle of latitude `theta`; its centres in the cap
//!   are those with `cos(phi - phi_c) >= (k - cos theta cos theta_c) /
//!   (sin theta sin theta_c)` (THEORY section 3), one interval of `phi`,
//!   split where it wraps;
//! - a cube-face row is a great-circle arc `(s, t, 1)` for fixed `t`; on it
//!   `c(s) = (P s + Q) / sqrt(s^2 + 1 + t^2)`, and for `k > 0` the cap is
//!   convex, so `{s : c(s) >= k}` is one interval whose ends are roots of
//!   `(P s + Q)^2 = k^2 (s^2 + 1 + t^2)`. Unlike a linear angle-to-texel
//!   box (cmft, CubeMapGen) this follows the cone's true footprint, which
//!   reaches `tan(a)` and further near the edges.
//!
//! Conservative by construction, not by tuning: the caller asks for the cap
//! of `k = cmin - COS_MARGIN`, wider than the kernel's cut-off `cmin` by far
//! more than the kernel's `f32` rounding of the cosine (below 5e-7; in the
//! direction form `r_x x + r_y y + r_z z` of a tile, the rounding of `r`
//! and of the stored direction, `2^-24` each by Cauchy-Schwarz, and three
//! roundings of terms at most 1 bound it by 3e-7), and each
//! span is widened by one texel on either side. A texel the kernel would
//! keep therefore lies strictly inside the cap that the spans enclose. The
//! kernel still tests `c >= cmin` itself, so the spans only decide what is
//! looked at, never what is counted.

use std::f64::consts::PI;

/// How much wider (in cosine) the cap the spans enclose is than the cut-off.
pub(crate) const COS_MARGIN: f64 = 4e-6;

/// `floor(x)` as an integer, without the library call that `f64::floor`
/// is on x86-64's baseline instruction set (it showed in profiles).
fn floor(x: f64) -> i64 {
    let t = x as i64;
    t - i64::from(t as f64 > x)
}

/// `ceil(x)` as an integer; see [`floor`].
fn ceil(x: f64) -> i64 {
    let t = x as i64;
    t + i64::from((t as f64) < x)
}

/// The texel columns of one row that the cap can reach.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Columns {
    /// No texel.
    None,
    /// Every texel of the row.
    All,
    /// Texels `lo..=hi`, indices taken modulo the row length (so `lo` may be
    /// negative or `hi` past the end when the span wraps, in equirect rows).
    Range(i64, i64),
}

impl Columns {
    /// The span as at most two index ranges inside `0..len`.
    pub(crate) fn ranges(self, len: usize) -> [std::ops::Range<usize>; 2] {
        let n = len as i64;
        match self {
            Columns::None => [0..0, 0..0],
            Columns::All => [0..len, 0..0],
            Columns::Range(lo, hi) => {
                if hi - lo + 1 >= n {
                    return [0..len, 0..0];
                }
                let start = lo.rem_euclid(n) as usize;
                let count = (hi - lo + 1) as usize;
                if start + count <= len {
                    [start..start + count, 0..0]
                } else {
                    [start..len, 0..start + count - len]
                }
            }
        }
    }
}

/// The cap `{w : axis.w >= k}` in the angles an equirect grid uses.
#[derive(Clone, Copy, Debug)]
pub(crate) struct EquirectCap {
    k: f64,
    cos_tc: f64,
    sin_tc: f64,
    phi_c: f64,
    /// Cap radius `acos(k)`.
    radius: f64,
}

impl EquirectCap {
    pub(crate) fn new(axis: glam::DVec3, k: f64) -> EquirectCap {
        EquirectCap {
            k,
            cos_tc: axis.y,
            sin_tc: (axis.x * axis.x + axis.z * axis.z).sqrt(),
            phi_c: axis.z.atan2(axis.x),
            radius: k.clamp(-1.0, 1.0).acos(),
        }
    }

    /// Rows `lo..=hi` of an `H`-row map whose centres can be in the cap.
    pub(crate) fn rows(&self, height: usize) -> std::ops::RangeInclusive<usize> {
        let theta_c = self.cos_tc.clamp(-1.0, 1.0).acos();
        let h = height as f64;
        let row = |theta: f64| theta * h / PI - 0.5;
        let lo = (floor(row(theta_c - self.radius)) - 1).max(0) as usize;
        let hi = (ceil(row(theta_c + self.radius)) + 1).min(height as i64 - 1) as usize;
        lo..=hi
    }

    /// Columns of a row at polar angle `theta` (given as its cosine and sine)
    /// whose centres can be in the cap, in a row of `width` texels.
    pub(crate) fn columns(&self, cos_t: f64, sin_t: f64, width: usize) -> Columns {
        let denom = sin_t * self.sin_tc;
        let num = self.k - cos_t * self.cos_tc;
        if denom <= 0.0 {
            // The axis is a pole: a row is all in or all out.
            return if num <= 0.0 {
                Columns::All
            } else {
                Columns::None
            };
        }
        let x = num / denom;
        if x <= -1.0 {
            return Columns::All;
        }
        if x > 1.0 {
            return Columns::None;
        }
        let dphi = x.acos();
        let w = width as f64;
        let column = |phi: f64| (phi / (2.0 * PI) + 0.5) * w - 0.5;
        let lo = floor(column(self.phi_c - dphi)) - 1;
        let hi = ceil(column(self.phi_c + dphi)) + 1;
        Columns::Range(lo, hi)
    }
}

/// The rows of a cube face whose centres can be in the cap `{w : r.w >= k}`,
/// `k > 0`, for the face with axes `(S, T, N)`: `r_t = r.T`, `r_n = r.N`.
///
/// Two conservative tests. The face is inside the cone of half-angle
/// `acos(1 / sqrt 3)` around `N`, so by the triangle inequality the cap
/// misses it when `angle(r, N) > acos(k) + acos(1 / sqrt 3)`. And row `t`
/// lies on the great circle through `S` and `t T + N`, whose unit normal is
/// `n = (t (S x T) + S x N) / sqrt(1 + t^2)`: the circle comes no closer to
/// `r` than cosine `sqrt(1 - (r.n)^2)`, so a row can reach the cap only if
/// `(r.n)^2 <= 1 - k^2`, a quadratic condition on `t`. With `S x T = -N`
/// and `S x N = T` on every face (a right-handed face frame seen from
/// inside), `r.n = (r_t - t r_n) / sqrt(1 + t^2)`.
pub(crate) fn face_rows(r_t: f64, r_n: f64, k: f64, size: usize) -> Columns {
    if k <= 0.0 {
        return Columns::All;
    }
    let cap_radius = k.clamp(-1.0, 1.0).acos();
    let face_radius = (1.0f64 / 3.0).sqrt().acos();
    if cap_radius + face_radius < std::f64::consts::PI && r_n < (cap_radius + face_radius).cos() {
        return Columns::None;
    }
    // (r_t - t r_n)^2 <= m (1 + t^2), m = 1 - k^2:
    // (r_n^2 - m) t^2 - 2 r_t r_n t + r_t^2 - m <= 0.
    let m = 1.0 - k * k;
    let g = |t: f64| (r_t - t * r_n).powi(2) - m * (1.0 + t * t);
    interval_to_texels(
        feasible_interval(
            r_n * r_n - m,
            -2.0 * r_t * r_n,
            r_t * r_t - m,
            |t| g(t) <= 0.0,
            size,
        ),
        size,
    )
}

/// A cap holding a set of directions: its centre and its angular radius
/// as cosine and sine. The cap `{w : r.w >= cos a}` can reach the set only
/// if `angle(r, centre) <= a + radius` (triangle inequality on the sphere).
#[derive(Clone, Copy, Debug)]
pub(crate) struct BoundingCap {
    pub centre: glam::DVec3,
    pub cos_radius: f64,
    pub sin_radius: f64,
}

impl BoundingCap {
    /// The cap around `centre` (unit) holding every one of `points` (unit),
    /// widened by 1e-9 rad against rounding.
    pub(crate) fn around(
        centre: glam::DVec3,
        points: impl IntoIterator<Item = glam::DVec3>,
    ) -> BoundingCap {
        let cos_min = points
            .into_iter()
            .map(|p| p.dot(centre))
            .fold(1.0f64, f64::min);
        let radius = cos_min.clamp(-1.0, 1.0).acos() + 1e-9;
        BoundingCap {
            centre,
            cos_radius: radius.cos(),
            sin_radius: radius.sin(),
        }
    }

    /// Can the cap `{w : r.w >= k}` reach this set? `sin_k = sqrt(1 - k^2)`.
    #[inline]
    pub(crate) fn may_meet(&self, r: glam::DVec3, k: f64, sin_k: f64) -> bool {
        // cos(a + radius) = cos a cos radius - sin a sin radius, and the
        // sum of the angles stays below pi as long as that is decreasing:
        // when a + radius >= pi every direction can be reached.
        let cos_sum = k * self.cos_radius - sin_k * self.sin_radius;
        let sum_below_pi = k * self.sin_radius + sin_k * self.cos_radius > 0.0;
        !sum_below_pi || r.dot(self.centre) >= cos_sum
    }
}

/// Columns of a cube-face row of `size` texels whose centres can be in the
/// cap `c(s) = (p s + q) / sqrt(s^2 + cc) >= k` (`cc = 1 + t^2`, see the
/// module doc). For `k <= 0` the cap is not convex and the whole row is
/// returned.
pub(crate) fn face_row_columns(p: f64, q: f64, cc: f64, k: f64, size: usize) -> Columns {
    if k <= 0.0 {
        return Columns::All;
    }
    // (p s + q)^2 = k^2 (s^2 + cc): alpha s^2 + beta s + gamma = 0. A point
    // is inside when p s + q >= k sqrt(s^2 + cc), i.e. (k > 0) when
    // p s + q >= 0 and its square is at least k^2 (s^2 + cc).
    let inside = |s: f64| {
        let c = p * s + q;
        c >= 0.0 && c * c >= k * k * (s * s + cc)
    };
    let (alpha, beta, gamma) = (p * p - k * k, 2.0 * p * q, q * q - k * k * cc);
    if alpha < -1e-12 {
        // The common case (the row's direction S is outside the cone, |p| < k): the
        // squared condition holds between the two roots only, where p s + q
        // keeps one sign (it cannot vanish there); one test of that sign
        // replaces the general classification.
        let disc = beta * beta - 4.0 * alpha * gamma;
        if disc < 0.0 {
            return Columns::None;
        }
        let m = -0.5 * (beta + beta.signum() * disc.sqrt());
        let (r1, r2) = if m != 0.0 {
            (m / alpha, gamma / m)
        } else {
            (0.0, 0.0)
        };
        let (lo, hi) = (r1.min(r2), r1.max(r2));
        if p * 0.5 * (lo + hi) + q < 0.0 {
            return Columns::None;
        }
        let reach = 1.0 + 2.0 / size as f64;
        let (lo, hi) = (lo.max(-reach), hi.min(reach));
        return interval_to_texels((lo <= hi).then_some((lo, hi)), size);
    }
    interval_to_texels(feasible_interval(alpha, beta, gamma, inside, size), size)
}

/// The smallest interval of face coordinates, within one texel beyond the
/// face, that holds every piece of `[-reach, reach]` between consecutive
/// real roots of `alpha x^2 + beta x + gamma` where `inside` holds at the
/// piece's midpoint. When the set `inside` describes changes only at those
/// roots, this covers it.
fn feasible_interval(
    alpha: f64,
    beta: f64,
    gamma: f64,
    inside: impl Fn(f64) -> bool,
    size: usize,
) -> Option<(f64, f64)> {
    let reach = 1.0 + 2.0 / size as f64;
    let mut roots = [f64::NAN; 2];
    if alpha.abs() < 1e-12 {
        if beta != 0.0 {
            roots[0] = -gamma / beta;
        }
    } else {
        let disc = beta * beta - 4.0 * alpha * gamma;
        if disc >= 0.0 {
            // The cancellation-free pair of the quadratic formula.
            let m = -0.5 * (beta + beta.signum() * disc.sqrt());
            roots = if m != 0.0 {
                [m / alpha, gamma / m]
            } else {
                [0.0, 0.0]
            };
        }
    }
    roots.sort_by(f64::total_cmp);
    let mut breaks = [-reach; 4];
    let mut count = 1;
    for root in roots {
        if root.is_finite() && root > -reach && root < reach {
            breaks[count] = root;
            count += 1;
        }
    }
    breaks[count] = reach;
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for pair in breaks[..=count].windows(2) {
        if inside(0.5 * (pair[0] + pair[1])) {
            lo = lo.min(pair[0]);
            hi = hi.max(pair[1]);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The texels `0..size` whose centres lie in face-coordinate interval
/// `[lo, hi]`, widened by one texel on either side.
fn interval_to_texels(interval: Option<(f64, f64)>, size: usize) -> Columns {
    let Some((lo, hi)) = interval else {
        return Columns::None;
    };
    let n = size as f64;
    let texel = |s: f64| (s + 1.0) * 0.5 * n - 0.5;
    let first = (floor(texel(lo)) - 1).max(0);
    let last = (ceil(texel(hi)) + 1).min(size as i64 - 1);
    if first > last {
        Columns::None
    } else {
        Columns::Range(first, last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::Grid;
    use crate::sphere::Face;
    use glam::DVec3;
    use proptest::prelude::*;

    /// Is texel `(i, j)` of `grid` (equirect or cube-face-row coordinates)
    /// inside the spans the bounds give for axis `r` and cut-off `k`?
    fn covered(grid: Grid, index: usize, r: DVec3, k: f64) -> bool {
        match grid {
            Grid::Equirect { width, height } => {
                let (i, j) = (index % width, index / width);
                let cap = EquirectCap::new(r, k);
                if !cap.rows(height).contains(&j) {
                    return false;
                }
                let theta = PI * (j as f64 + 0.5) / height as f64;
                cap.columns(theta.cos(), theta.sin(), width)
                    .ranges(width)
                    .iter()
                    .any(|range| range.contains(&i))
            }
            Grid::Cube { size } => {
                let face = Face::ALL[index / (size * size)];
                let (i, j) = (index % size, (index / size) % size);
                let (sa, ta, na) = face.axes();
                let t = 2.0 * (j as f64 + 0.5) / size as f64 - 1.0;
                let rows = face_rows(r.dot(ta), r.dot(na), k, size);
                if !rows.ranges(size).iter().any(|range| range.contains(&j)) {
                    return false;
                }
                let row_cap = BoundingCap::around(
                    face.point_dir(0.0, 2.0 * (j as f64 + 0.5) / size as f64 - 1.0)
                        .normalize(),
                    (0..size).map(|i| crate::sphere::face_texel_dir(face, i, j, size)),
                );
                if !row_cap.may_meet(r, k, (1.0 - k * k).max(0.0).sqrt()) {
                    return false;
                }
                let cols =
                    face_row_columns(r.dot(sa), r.dot(ta) * t + r.dot(na), 1.0 + t * t, k, size);
                cols.ranges(size).iter().any(|range| range.contains(&i))
            }
        }
    }

    fn check_cover(grid: Grid, r: DVec3, cmin: f64) -> Result<(), TestCaseError> {
        let k = cmin - COS_MARGIN;
        for t in 0..grid.len() {
            let c = grid.texel_dir(t).dot(r);
            // Anything the f32 kernel could keep (c >= cmin - 5e-7) must be
            // covered.
            if c >= cmin - 5e-7 {
                prop_assert!(
                    covered(grid, t, r, k),
                    "{grid:?} texel {t} c = {c} cmin = {cmin} r = {r}"
                );
            }
        }
        Ok(())
    }

    fn axis() -> impl Strategy<Value = DVec3> {
        (-1.0f64..1.0, 0.0f64..(2.0 * PI)).prop_map(|(y, phi)| {
            let s = (1.0 - y * y).sqrt();
            DVec3::new(s * phi.cos(), y, s * phi.sin())
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn equirect_spans_hold_every_texel_in_the_cone(r in axis(), cmin in 0.0f64..0.9999) {
            check_cover(Grid::equirect(24), r, cmin)?;
        }

        #[test]
        fn cube_spans_hold_every_texel_in_the_cone(r in axis(), cmin in 0.0f64..0.9999) {
            check_cover(Grid::Cube { size: 12 }, r, cmin)?;
        }
    }

    #[test]
    fn cube_spans_on_the_hard_cases() {
        // Axes on face centres, edges and corners; cones from a sliver to
        // just under a hemisphere.
        let axes = [
            DVec3::X,
            DVec3::new(1.0, 1.0, 0.0).normalize(),
            DVec3::new(1.0, 1.0, 1.0).normalize(),
            DVec3::new(1.0, -1e-9, 0.3).normalize(),
        ];
        for r in axes {
            for cmin in [1e-5, 0.1, 0.5, 0.9, 0.99, 0.9999] {
                check_cover(Grid::Cube { size: 16 }, r, cmin).unwrap();
                check_cover(Grid::equirect(16), r, cmin).unwrap();
            }
        }
    }

    #[test]
    fn integer_floor_and_ceil() {
        for x in [-2.5, -2.0, -0.5, 0.0, 0.5, 1.0, 3.7, 1e9 + 0.5] {
            assert_eq!(
                (floor(x), ceil(x)),
                (x.floor() as i64, x.ceil() as i64),
                "{x}"
            );
        }
    }

    #[test]
    fn face_frames_are_right_handed_from_inside() {
        // face_rows relies on S x T = -N and S x N = T on every face.
        for face in Face::ALL {
            let (sa, ta, na) = face.axes();
            assert_eq!(sa.cross(ta), -na, "{face:?}");
            assert_eq!(sa.cross(na), ta, "{face:?}");
        }
    }

    #[test]
    fn spans_are_tight() {
        // At s = 80 (cmin = 0.866, a 30 deg cone, (1 - 0.866) / 2 = 6.7 %
        // of the sphere) the spans cover the cone plus a texel's border.
        let r = DVec3::new(0.3, 0.5, -0.8).normalize();
        for grid in [Grid::equirect(128), Grid::Cube { size: 64 }] {
            let k = 0.866 - COS_MARGIN;
            let inside: f64 = (0..grid.len())
                .filter(|&t| covered(grid, t, r, k))
                .map(|t| grid.texel_solid_angle(t))
                .sum();
            let frac = inside / (4.0 * PI);
            assert!(frac > 0.06 && frac < 0.09, "{grid:?}: {frac}");
        }
    }
}
