//! Which edges the solve keeps, and the matched sets they join.
//!
//! Rules:
//! - **Edges the IMU contradicts** leave first: an edge's rotation
//!   against the IMU's own relative rotation of its two frames (less the
//!   drift), whose chi-square over the IMU's relative noise and the edge's
//!   own covariance exceeds the [`DRIFT_CONFIDENCE`] quantile. The IMU's
//!   relative noise for this test is measured on the edges themselves
//!   (the median disagreement), not on the solution: a wrong edge bends
//!   the solution away from the IMU as a whole (half a ring turned by its
//!   error), which would widen a test read from the solution until it hid
//!   the edge. Each edge's expected disagreement is its own pair's: the
//!   IMU's relative rotation of two bracket mates, which share most of
//!   their samples, is far more precise than that of two frames a turn
//!   apart (see [`contradicted_edges`]). A wrong edge the IMU cannot tell
//!   from a right one is wrong by less than the IMU's own noise.
//! - **Edges that disagree** with the solution, fitting fewer than half
//!   of their matches within [`INLIER_PX`] pixels, are left out one at a
//!   time, the one whose matches the solution fits worst first (by their
//!   sum of squared residuals against the solution, less that against the
//!   edge's own rotation, [`disagreement`]), and the solve is repeated: a
//!   wrong pair bends the frames of every loop it closes, so that for a
//!   while good edges misfit too, but it misfits most.
//! - **Matched sets**: the frames the kept edges join, numbered in order
//!   of each set's first frame; a frame alone is in none.
//!
//! [`DRIFT_CONFIDENCE`]: super::DRIFT_CONFIDENCE
//! [`INLIER_PX`]: crate::capture::refine::matching::INLIER_PX

use super::scale::median;
use super::system::{log_diff, skew, Gauss, State};
use crate::capture::refine::matching::Edge;
use glam::{DMat3, DQuat, DVec3};

/// The chi-square quantile with 3 degrees of freedom at
/// [`super::DRIFT_CONFIDENCE`]: the contradicted-edge test, whose IMU
/// noise is a median over many edges.
const CHI2_3: f64 = 16.266;
/// The median of a chi with 3 degrees of freedom (the length of a 3-D
/// standard normal vector).
const CHI3_MEDIAN: f64 = 1.538_172_581_4;

/// Whether the solution fits at least half of the edge's matches within
/// `inlier` radians.
pub(super) fn fits(e: &Edge, s: &State, inlier: f64) -> bool {
    let (ri, rj) = (s.q[e.i], s.q[e.j]);
    let good = e
        .matches
        .iter()
        .filter(|m| (ri * m.a - rj * m.b).length() < inlier)
        .count();
    2 * good >= e.matches.len()
}

/// `sum J^T J` of an edge's rotation over its matches, `J = [R a]x`: its
/// information per unit match variance (the edge's own rotation
/// perturbed on the left, in camera `j`'s frame).
pub(super) fn shape(e: &Edge) -> DMat3 {
    e.matches
        .iter()
        .map(|m| {
            let j = skew(e.rotation * m.a);
            j.transpose() * j
        })
        .fold(DMat3::ZERO, |a, b| a + b)
}

/// The kept edges the IMU contradicts (module rules): each edge's
/// rotation against the IMU's relative rotation of its two frames, drift
/// removed, `r = log(R_edge R_imu^-1)`. The IMU's relative rotation of
/// frames `i, j` errs with variance `s^2 v_ij` (each axis), `v_ij = C_ii +
/// C_jj - 2 C_ij` from the priors' correlation: two frames of a bracket
/// share most of their samples and their relative rotation is nearly
/// exact, two frames of different turns are independent. The scale `s` is
/// measured on the edges themselves, robustly, as the median of `|r| /
/// sqrt(v_ij)` over the median of a chi with 3 degrees of freedom; an edge
/// leaves when `r^T (C_edge + s^2 v_ij I)^-1 r` exceeds the chi-square
/// quantile, `C_edge` its own covariance (`sigma_m^2` over its
/// information). With fewer than three edges a median says nothing and
/// none leaves.
pub(super) fn contradicted_edges(g: &Gauss, s: &State, shapes: &[DMat3]) -> Vec<usize> {
    let imu = |k: usize| {
        let p = g.priors[k];
        if g.drift {
            (DQuat::from_scaled_axis(-s.w * g.times[k]) * p).normalize()
        } else {
            p
        }
    };
    let kept: Vec<usize> = (0..g.edges.len()).filter(|&k| g.kept[k]).collect();
    if kept.len() < 3 {
        return Vec::new();
    }
    let r: Vec<DVec3> = kept
        .iter()
        .map(|&k| {
            let e = &g.edges[k];
            log_diff(e.rotation, imu(e.j).inverse() * imu(e.i))
        })
        .collect();
    let v: Vec<f64> = kept
        .iter()
        .map(|&k| {
            let (i, j) = (g.edges[k].i, g.edges[k].j);
            let v = g.corr.cov(i, i) + g.corr.cov(j, j) - 2.0 * g.corr.cov(i, j);
            v.max(RELATIVE_FLOOR * (g.corr.cov(i, i) + g.corr.cov(j, j)))
        })
        .collect();
    let mut lengths: Vec<f64> = r
        .iter()
        .zip(&v)
        .map(|(r, v)| r.length() / v.sqrt())
        .collect();
    let spread = median(&mut lengths).map_or(0.0, |m| m / CHI3_MEDIAN);
    kept.iter()
        .zip(&r)
        .zip(&v)
        .filter(|&((&k, r), &v)| {
            let imu_cov = DMat3::from_diagonal(DVec3::splat(spread * spread * v));
            let cov = (shapes[k] / (g.sigma_m * g.sigma_m)).inverse() + imu_cov;
            r.dot(cov.inverse() * *r) > CHI2_3
        })
        .map(|((&k, _), _)| k)
        .collect()
}

/// The smallest relative variance of two priors, relative to the sum of
/// theirs: two frames at one time share every sample, and their relative
/// rotation is then held to the images' precision rather than exactly.
const RELATIVE_FLOOR: f64 = 1e-3;

/// How much worse the solution fits an edge's matches than the edge's own
/// rotation does: the difference of their sums of squared residuals (in
/// units of the match variance, the edge's chi-square against the
/// solution, 3 degrees of freedom when the edge is right). A strong wrong
/// edge bends the frames around it until every edge of the loops it
/// closes misfits by about as much as it does, but its own misfit weighs
/// most, since it has the most matches behind it.
pub(super) fn disagreement(e: &Edge, s: &State) -> f64 {
    let (ri, rj) = (s.q[e.i], s.q[e.j]);
    e.matches
        .iter()
        .map(|m| (ri * m.a - rj * m.b).length_squared() - (e.rotation * m.a - m.b).length_squared())
        .sum()
}

/// The frames joined by kept edges: a set index per frame in a set of two
/// or more, in order of each set's first frame.
pub(super) fn matched_sets(n: usize, edges: &[Edge], kept: &[bool]) -> Vec<Option<usize>> {
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut k: usize) -> usize {
        while p[k] != k {
            p[k] = p[p[k]];
            k = p[k];
        }
        k
    }
    for (e, _) in edges.iter().zip(kept).filter(|(_, &k)| k) {
        let (a, b) = (find(&mut parent, e.i), find(&mut parent, e.j));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    let roots: Vec<usize> = (0..n).map(|k| find(&mut parent, k)).collect();
    let mut size = vec![0usize; n];
    for &r in &roots {
        size[r] += 1;
    }
    let mut index = vec![None; n];
    let mut next = 0;
    let mut out = vec![None; n];
    for k in 0..n {
        let r = roots[k];
        if size[r] < 2 {
            continue;
        }
        if index[r].is_none() {
            index[r] = Some(next);
            next += 1;
        }
        out[k] = index[r];
    }
    out
}
