//! The global solve: every frame's orientation from all matched pairs at
//! once, with the IMU as a prior whose noise and drift the data measure.
//!
//! Rules:
//! - **Unknowns**: each frame's orientation `R_k` (updated on the left,
//!   `R_k <- exp(d_k) R_k`) and, under the drift model, the IMU's drift
//!   rate `w` (radians per second).
//! - **Image terms**, one per match of every kept edge: the world bearings
//!   should agree, `R_i a - R_j b = 0` (the ray residual of OpenCV's
//!   `BundleAdjusterRay`), with standard deviation `sigma_m` (radians)
//!   and Huber's weight (constant [`HUBER_K`]) against the odd bad match.
//! - **IMU terms**, one per frame: `log(P_k R_k^-1) - w t_k = 0` for the
//!   frame's (smoothed) IMU orientation `P_k` at time `t_k`, standard
//!   deviation `sigma_n`. The IMU's error is modelled as its drift, a
//!   gyroscope bias integrated from the start of the log (0 at `t = 0`,
//!   which fixes the world frame: the IMU's own at the start), plus noise.
//!   A frame no pair matched is held by its IMU term alone: it keeps its
//!   IMU orientation, less the drift when there is one.
//! - **Noise levels from the data.** `sigma_m` is the robust scale of the
//!   match residuals (their median over the Rayleigh median
//!   `sqrt(2 ln 2)`: a residual is a 2-D error across the bearing);
//!   `sigma_n` is a variance component (Foerstner 1979): the IMU terms'
//!   squared residuals over their redundancy, which per frame is
//!   `tr(I_k (I_k + I / sigma_n^2)^-1)` for the frame's image information
//!   `I_k`, less 3 per matched set of frames (its rotation as a whole is
//!   the IMU's to fix) and 3 for the drift. So a noisy IMU (large
//!   residuals) gives way to the images, and an exact one (residuals as
//!   small as the images' own error) keeps the frames where it put them.
//! - **Edges the IMU contradicts** leave first: an edge's rotation
//!   against the IMU's own relative rotation of its two frames (less the
//!   drift), whose chi-square over the IMU's relative noise and the edge's
//!   own covariance exceeds the [`DRIFT_CONFIDENCE`] quantile. The IMU's
//!   relative noise for this test is measured on the edges themselves
//!   (the median disagreement), not on the solution: a wrong edge bends
//!   the solution away from the IMU as a whole (half a ring turned by its
//!   error), which would widen a test read from the solution until it hid
//!   the edge. A wrong edge the IMU cannot tell from a right one is wrong
//!   by less than the IMU's own noise.
//! - **Edges that disagree** with the solution, fitting fewer than half
//!   of their matches within [`INLIER_PX`] pixels, are left out one at a
//!   time, the one whose matches the solution fits worst first (by their
//!   sum of squared residuals against the solution, less that against the
//!   edge's own rotation), and the solve is repeated: a wrong pair bends
//!   the frames of every loop it closes, so that for a while good edges
//!   misfit too, but it misfits most.
//! - **The drift model** is kept only when the data support it: the
//!   estimated `w` must differ from zero by more than chance, its
//!   Mahalanobis distance under its own covariance above the
//!   [`DRIFT_CONFIDENCE`] quantile of chi-square with 3 degrees of freedom.
//!   The covariance says at once how many frames constrain the drift, how
//!   spread they are in time and how consistent their residuals are.
//!   Otherwise the solve is repeated without it (an offset per matched
//!   set: **offset**); with no edge at all, nothing is corrected
//!   (**none**).
//! - The system is solved by Gauss-Newton, its normal equations in
//!   envelope storage in reverse Cuthill-McKee order of the frames, the
//!   drift last ([`super::skyline`]).

use super::matching::{Edge, INLIER_PX};
use super::skyline::{reverse_cuthill_mckee, Skyline};
use glam::{DMat3, DQuat, DVec3};

/// Huber's constant, in standard deviations (95 % efficiency under
/// Gaussian errors).
pub const HUBER_K: f64 = 1.345;
/// The confidence at which the drift must differ from zero.
pub const DRIFT_CONFIDENCE: f64 = 0.999;
/// The chi-square quantile with 3 degrees of freedom at
/// [`DRIFT_CONFIDENCE`].
const CHI2_3: f64 = 16.266;
/// The IMU's noise assumed before the data say otherwise, radians (a
/// third of the search window, 1.5 degrees).
pub const INITIAL_IMU_NOISE: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// A vague prior on the drift rate (radians per second), only so that a
/// drift no frame constrains leaves the system definite.
const DRIFT_PRIOR: f64 = 1.0;
/// Smallest noise either level may reach, radians (0.2 millionths of a
/// degree, far under any camera's pixel): an exact input would otherwise
/// weigh its terms infinitely.
const NOISE_FLOOR: f64 = 1e-6;
/// Gauss-Newton stops when no unknown moves more than this (radians).
const STEP_TOLERANCE: f64 = 1e-11;
const MAX_STEPS: usize = 20;
const MAX_ROUNDS: usize = 30;
/// The median of a chi with 3 degrees of freedom (the length of a 3-D
/// standard normal vector).
const CHI3_MEDIAN: f64 = 1.538_172_581_4;
/// The Rayleigh median over its scale, `sqrt(2 ln 2)`.
const RAYLEIGH_MEDIAN: f64 = 1.177_410_022_515_474_7;

/// What the solve did with the IMU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Model {
    /// A drift rate was estimated and removed.
    Drift {
        /// Radians per second.
        rate: DVec3,
        /// Standard error of each component, radians per second (the root
        /// of the covariance's mean eigenvalue).
        standard_error: f64,
        /// Its Mahalanobis distance squared from zero.
        chi2: f64,
    },
    /// The drift was not significant (its chi-square given): each matched
    /// set takes the IMU's mean orientation.
    Offset {
        /// The drift's Mahalanobis distance squared, under the threshold.
        chi2: f64,
    },
    /// No frame matched another: the IMU orientations stand.
    None,
}

/// The solve's result.
#[derive(Clone, Debug)]
pub struct Solution {
    /// Every frame's orientation.
    pub q: Vec<DQuat>,
    /// The IMU model used.
    pub model: Model,
    /// Match noise, radians.
    pub sigma_match: f64,
    /// IMU noise, radians.
    pub sigma_imu: f64,
    /// Per edge, whether the solution kept it.
    pub kept: Vec<bool>,
    /// Per frame, the matched set it belongs to (`None` alone).
    pub set: Vec<Option<usize>>,
}

/// Solves for every frame's orientation (module rules). `priors` are the
/// IMU orientations, `times` the frame times, `focal` the focal length in
/// pixels.
pub fn solve(edges: &[Edge], priors: &[DQuat], times: &[f64], focal: f64) -> Solution {
    let n = priors.len();
    let mut state = State {
        q: priors.to_vec(),
        w: DVec3::ZERO,
    };
    if edges.is_empty() {
        return Solution {
            q: state.q,
            model: Model::None,
            sigma_match: f64::NAN,
            sigma_imu: f64::NAN,
            kept: Vec::new(),
            set: vec![None; n],
        };
    }
    let inlier = INLIER_PX / focal;
    let shapes: Vec<DMat3> = edges.iter().map(shape).collect();
    let mut sigma_m = own_scale(edges);
    let mut sigma_n = INITIAL_IMU_NOISE;
    let mut kept = vec![true; edges.len()];
    let mut drift = true;
    let mut last = Info::default();
    // The drift's chi-square when it was tested.
    let mut tested = 0.0;
    loop {
        let mut rounds = 0;
        while rounds < MAX_ROUNDS {
            let sets = matched_sets(n, edges, &kept);
            let system = Gauss {
                edges,
                kept: &kept,
                priors,
                times,
                sigma_m,
                sigma_n,
                drift,
            };
            last = system.run(&mut state);
            // Edges the IMU contradicts leave, and the solve runs again.
            let contradicted = contradicted_edges(&system, &state, &shapes);
            let new_m = match_scale(edges, &kept, &state).unwrap_or(sigma_m);
            let new_n = imu_scale(&system, &state, &last, &sets).unwrap_or(sigma_n);
            if !contradicted.is_empty() {
                for k in contradicted {
                    kept[k] = false;
                }
                continue;
            }
            // Of the edges the solution does not fit, the one that
            // disagrees most leaves, and the solve runs again.
            let worst = (0..edges.len())
                .filter(|&k| kept[k] && !fits(&edges[k], &state, inlier))
                .max_by(|&a, &b| {
                    disagreement(&edges[a], &state).total_cmp(&disagreement(&edges[b], &state))
                });
            if let Some(k) = worst {
                kept[k] = false;
                continue;
            }
            rounds += 1;
            let settled = (new_m - sigma_m).abs() <= 1e-3 * sigma_m
                && (new_n - sigma_n).abs() <= 1e-3 * sigma_n;
            sigma_m = new_m.max(NOISE_FLOOR);
            sigma_n = new_n.max(NOISE_FLOOR);
            if settled {
                break;
            }
        }
        if drift {
            tested = last.drift_chi2;
        }
        if drift && tested < CHI2_3 {
            drift = false;
            state.w = DVec3::ZERO;
            continue;
        }
        break;
    }
    let sets = matched_sets(n, edges, &kept);
    let any_set = sets.iter().any(Option::is_some);
    let model = if !any_set {
        Model::None
    } else if drift {
        Model::Drift {
            rate: state.w,
            standard_error: last.drift_se,
            chi2: last.drift_chi2,
        }
    } else {
        Model::Offset { chi2: tested }
    };
    if !any_set {
        state.q = priors.to_vec();
    }
    Solution {
        q: state.q,
        model,
        sigma_match: sigma_m,
        sigma_imu: sigma_n,
        kept,
        set: sets,
    }
}

struct State {
    q: Vec<DQuat>,
    w: DVec3,
}

/// The same rotation with `w >= 0`, whose log is the short rotation vector.
fn short_arc(q: DQuat) -> DQuat {
    if q.w < 0.0 {
        -q
    } else {
        q
    }
}

/// `log(p r^-1)`.
fn log_diff(p: DQuat, r: DQuat) -> DVec3 {
    short_arc(p * r.inverse()).to_scaled_axis()
}

fn skew(u: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, u.z, -u.y),
        DVec3::new(-u.z, 0.0, u.x),
        DVec3::new(u.y, -u.x, 0.0),
    )
}

/// Whether the solution fits at least half of the edge's matches within
/// `inlier` radians.
fn fits(e: &Edge, s: &State, inlier: f64) -> bool {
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
fn shape(e: &Edge) -> DMat3 {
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
/// removed, `r = log(R_edge R_imu^-1)`; the IMU's relative noise `s` (each
/// axis) is measured on the edges themselves, robustly, as the median
/// `|r|` over the median of a chi with 3 degrees of freedom; an edge leaves
/// when `r^T (C_edge + s^2 I)^-1 r` exceeds the chi-square quantile, `C_edge`
/// its own covariance (`sigma_m^2` over its information). With fewer than
/// three edges a median says nothing and none leaves.
fn contradicted_edges(g: &Gauss, s: &State, shapes: &[DMat3]) -> Vec<usize> {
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
    let mut lengths: Vec<f64> = r.iter().map(|v| v.length()).collect();
    let spread = median(&mut lengths).map_or(0.0, |m| m / CHI3_MEDIAN);
    let imu_cov = DMat3::from_diagonal(DVec3::splat(spread * spread));
    kept.iter()
        .zip(&r)
        .filter(|&(&k, r)| {
            let cov = (shapes[k] / (g.sigma_m * g.sigma_m)).inverse() + imu_cov;
            r.dot(cov.inverse() * *r) > CHI2_3
        })
        .map(|(&k, _)| k)
        .collect()
}

/// How much worse the solution fits an edge's matches than the edge's own
/// rotation does: the difference of their sums of squared residuals (in
/// units of the match variance, the edge's chi-square against the
/// solution, 3 degrees of freedom when the edge is right). A strong wrong
/// edge bends the frames around it until every edge of the loops it
/// closes misfits by about as much as it does, but its own misfit weighs
/// most, since it has the most matches behind it.
fn disagreement(e: &Edge, s: &State) -> f64 {
    let (ri, rj) = (s.q[e.i], s.q[e.j]);
    e.matches
        .iter()
        .map(|m| (ri * m.a - rj * m.b).length_squared() - (e.rotation * m.a - m.b).length_squared())
        .sum()
}

/// The match noise under each edge's own rotation: the starting `sigma_m`.
fn own_scale(edges: &[Edge]) -> f64 {
    let mut r: Vec<f64> = edges
        .iter()
        .flat_map(|e| e.matches.iter().map(|m| (e.rotation * m.a - m.b).length()))
        .collect();
    median(&mut r).map_or(1e-3, |m| (m / RAYLEIGH_MEDIAN).max(NOISE_FLOOR))
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// The robust scale of the kept edges' match residuals.
fn match_scale(edges: &[Edge], kept: &[bool], s: &State) -> Option<f64> {
    let mut r: Vec<f64> = edges
        .iter()
        .zip(kept)
        .filter(|(_, &k)| k)
        .flat_map(|(e, _)| {
            let (ri, rj) = (s.q[e.i], s.q[e.j]);
            e.matches
                .iter()
                .map(move |m| (ri * m.a - rj * m.b).length())
        })
        .collect();
    median(&mut r).map(|m| m / RAYLEIGH_MEDIAN)
}

/// The IMU's variance component (module rules), or `None` when its
/// redundancy is too small to say.
fn imu_scale(g: &Gauss, s: &State, info: &Info, sets: &[Option<usize>]) -> Option<f64> {
    let omega = 1.0 / (g.sigma_n * g.sigma_n);
    let (mut sum, mut redundancy) = (0.0, 0.0);
    for k in 0..g.priors.len() {
        let e = g.imu_residual(s, k);
        sum += e.length_squared();
        let img = info.image[k];
        let total = img + DMat3::from_diagonal(DVec3::splat(omega));
        redundancy += (img * total.inverse())
            .to_cols_array()
            .iter()
            .step_by(4)
            .sum::<f64>();
    }
    let count = sets.iter().flatten().max().map_or(0, |m| m + 1);
    redundancy -= 3.0 * count as f64;
    if g.drift {
        redundancy -= 3.0;
    }
    (redundancy >= 1.0).then(|| (sum / redundancy).sqrt())
}

/// The frames joined by kept edges: a set index per frame in a set of two
/// or more, in order of each set's first frame.
fn matched_sets(n: usize, edges: &[Edge], kept: &[bool]) -> Vec<Option<usize>> {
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

/// One Gauss-Newton problem: the terms, their noise levels and the model.
struct Gauss<'a> {
    edges: &'a [Edge],
    kept: &'a [bool],
    priors: &'a [DQuat],
    times: &'a [f64],
    sigma_m: f64,
    sigma_n: f64,
    drift: bool,
}

/// What a converged Gauss-Newton run leaves for the noise levels and the
/// drift test.
#[derive(Default)]
struct Info {
    /// Per frame, the image terms' information block.
    image: Vec<DMat3>,
    /// The drift's Mahalanobis distance squared from 0 (0 without drift).
    drift_chi2: f64,
    /// The drift's standard error (0 without drift).
    drift_se: f64,
}

impl Gauss<'_> {
    fn imu_residual(&self, s: &State, k: usize) -> DVec3 {
        let e = log_diff(self.priors[k], s.q[k]);
        if self.drift {
            e - s.w * self.times[k]
        } else {
            e
        }
    }

    /// Iterates to convergence from `s`, updating it.
    fn run(&self, s: &mut State) -> Info {
        let n = self.priors.len();
        let mut neighbours = vec![Vec::new(); n];
        for (e, _) in self.edges.iter().zip(self.kept).filter(|(_, &k)| k) {
            neighbours[e.i].push(e.j);
            neighbours[e.j].push(e.i);
        }
        let order = reverse_cuthill_mckee(&neighbours);
        let mut pos = vec![0usize; n];
        for (p, &k) in order.iter().enumerate() {
            pos[k] = p;
        }
        let unknowns = 3 * n + if self.drift { 3 } else { 0 };
        let mut first = vec![0usize; unknowns];
        for k in 0..n {
            let lowest = neighbours[k]
                .iter()
                .map(|&m| pos[m])
                .fold(pos[k], usize::min);
            for a in 0..3 {
                first[3 * pos[k] + a] = 3 * lowest;
            }
        }
        let mut info = Info {
            image: vec![DMat3::ZERO; n],
            drift_chi2: 0.0,
            drift_se: 0.0,
        };
        for _ in 0..MAX_STEPS {
            let mut h = Skyline::new(first.clone());
            let mut g = vec![0.0; unknowns];
            info.image = vec![DMat3::ZERO; n];
            self.add_images(s, &pos, &mut h, &mut g, &mut info.image);
            self.add_imu(s, &pos, n, &mut h, &mut g);
            if h.factor().is_err() {
                break;
            }
            let mut step: Vec<f64> = g.iter().map(|v| -v).collect();
            h.solve(&mut step);
            let mut largest = 0.0f64;
            for (q, &p) in s.q.iter_mut().zip(&pos) {
                let d = DVec3::new(step[3 * p], step[3 * p + 1], step[3 * p + 2]);
                largest = largest.max(d.length());
                *q = (DQuat::from_scaled_axis(d) * *q).normalize();
            }
            if self.drift {
                let d = DVec3::new(step[3 * n], step[3 * n + 1], step[3 * n + 2]);
                largest = largest.max(d.length());
                s.w += d;
                // The drift's covariance is the inverse of its Schur
                // complement, whose factor is the trailing block of L.
                let l = DMat3::from_cols_array_2d(&std::array::from_fn(|c| {
                    std::array::from_fn(|r| h.factor_entry(3 * n + r, 3 * n + c))
                }));
                let schur = l * l.transpose();
                info.drift_chi2 = s.w.dot(schur * s.w);
                let cov = schur.inverse();
                info.drift_se = ((cov.x_axis.x + cov.y_axis.y + cov.z_axis.z) / 3.0).sqrt();
            }
            if largest < STEP_TOLERANCE {
                break;
            }
        }
        info
    }

    fn add_images(
        &self,
        s: &State,
        pos: &[usize],
        h: &mut Skyline,
        g: &mut [f64],
        image: &mut [DMat3],
    ) {
        let inv_var = 1.0 / (self.sigma_m * self.sigma_m);
        for (e, _) in self.edges.iter().zip(self.kept).filter(|(_, &k)| k) {
            let (ri, rj) = (s.q[e.i], s.q[e.j]);
            let (mut hii, mut hjj, mut hij) = (DMat3::ZERO, DMat3::ZERO, DMat3::ZERO);
            let (mut gi, mut gj) = (DVec3::ZERO, DVec3::ZERO);
            for m in &e.matches {
                let (u, v) = (ri * m.a, rj * m.b);
                let r = u - v;
                let len = r.length() / self.sigma_m;
                let huber = if len <= HUBER_K { 1.0 } else { HUBER_K / len };
                let w = huber * inv_var;
                let (ji, jj) = (-skew(u), skew(v));
                hii += ji.transpose() * ji * w;
                hjj += jj.transpose() * jj * w;
                hij += ji.transpose() * jj * w;
                gi += ji.transpose() * r * w;
                gj += jj.transpose() * r * w;
            }
            image[e.i] += hii;
            image[e.j] += hjj;
            add_block(h, pos[e.i], pos[e.i], &hii, true);
            add_block(h, pos[e.j], pos[e.j], &hjj, true);
            add_block(h, pos[e.i], pos[e.j], &hij, false);
            add_vec(g, 3 * pos[e.i], gi);
            add_vec(g, 3 * pos[e.j], gj);
        }
    }

    fn add_imu(&self, s: &State, pos: &[usize], n: usize, h: &mut Skyline, g: &mut [f64]) {
        let omega = 1.0 / (self.sigma_n * self.sigma_n);
        for (k, &at) in pos.iter().enumerate().take(n) {
            let e = self.imu_residual(s, k);
            let p = 3 * at;
            for a in 0..3 {
                h.add(p + a, p + a, omega);
            }
            // J_k = -I: the gradient J^T e omega.
            add_vec(g, p, -e * omega);
            if self.drift {
                let t = self.times[k];
                let wr = 3 * n;
                for a in 0..3 {
                    h.add(wr + a, wr + a, omega * t * t);
                    // J_w^T J_k = (-t I)(-I).
                    h.add(wr + a, p + a, omega * t);
                }
                add_vec(g, wr, -e * omega * t);
            }
        }
        if self.drift {
            let wr = 3 * n;
            for a in 0..3 {
                h.add(wr + a, wr + a, 1.0 / (DRIFT_PRIOR * DRIFT_PRIOR));
            }
            add_vec(g, wr, s.w / (DRIFT_PRIOR * DRIFT_PRIOR));
        }
    }
}

/// Adds block `m` at block row `bi`, block column `bj` (and its transpose
/// at `(bj, bi)`); a diagonal block adds its lower triangle once.
fn add_block(h: &mut Skyline, bi: usize, bj: usize, m: &DMat3, diagonal: bool) {
    for r in 0..3 {
        for c in 0..3 {
            if diagonal && c > r {
                continue;
            }
            h.add(3 * bi + r, 3 * bj + c, m.col(c)[r]);
        }
    }
}

fn add_vec(g: &mut [f64], at: usize, v: DVec3) {
    g[at] += v.x;
    g[at + 1] += v.y;
    g[at + 2] += v.z;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::orientation::angle_between_deg;
    use crate::capture::refine::matching::Match;
    use crate::capture::simulate::{look, Rng};

    const FOCAL: f64 = 500.0;

    /// A ring of `n` views 30 degrees apart, one second apart, and the
    /// edges between neighbours (the ring closed): each with 40 bearings
    /// spread over the overlap, matched exactly, plus `noise` radians of
    /// error on `b`.
    fn ring(n: usize, noise: f64, rng: &mut Rng) -> (Vec<DQuat>, Vec<f64>, Vec<Edge>) {
        let truth: Vec<DQuat> = (0..n).map(|k| look(30.0 * k as f64, 5.0)).collect();
        let times: Vec<f64> = (0..n).map(|k| k as f64).collect();
        let mut edges = Vec::new();
        for i in 0..n {
            let j = (i + 1) % n;
            let (a_side, b_side) = (i.min(j), i.max(j));
            let r = truth[b_side].inverse() * truth[a_side];
            let matches = (0..40)
                .map(|_| {
                    // Bearings in camera a_side within about 25 degrees of
                    // its axis, toward its neighbour.
                    let a = DVec3::new(0.6 * rng.uniform() - 0.3, 0.5 * rng.uniform() - 0.25, -1.0)
                        .normalize();
                    let b = (r * a + DVec3::new(rng.normal(), rng.normal(), rng.normal()) * noise)
                        .normalize();
                    Match { a, b }
                })
                .collect();
            edges.push(Edge {
                i: a_side,
                j: b_side,
                matches,
                rotation: r,
            });
        }
        (truth, times, edges)
    }

    /// Exact matches and an IMU whose only error is a linear drift
    /// `exp(w t)`: on paper the solve recovers the truth and `w` exactly
    /// (every residual can be 0), and the drift is significant. Measured to
    /// 1e-7 degrees and 1e-9 radians per second.
    #[test]
    fn a_pure_drift_is_removed_exactly() {
        let mut rng = Rng::new(1);
        let (truth, times, edges) = ring(12, 0.0, &mut rng);
        let w = DVec3::new(0.002, -0.001, 0.003);
        let priors: Vec<DQuat> = truth
            .iter()
            .zip(&times)
            .map(|(q, &t)| DQuat::from_scaled_axis(w * t) * *q)
            .collect();
        let s = solve(&edges, &priors, &times, FOCAL);
        for (q, t) in s.q.iter().zip(&truth) {
            assert!(
                angle_between_deg(*q, *t) < 1e-7,
                "{}",
                angle_between_deg(*q, *t)
            );
        }
        match s.model {
            Model::Drift { rate, .. } => assert!((rate - w).length() < 1e-9, "{rate}"),
            other => panic!("{other:?}"),
        }
        assert!(s.kept.iter().all(|&k| k) && s.set.iter().all(|s| *s == Some(0)));
    }

    /// An exact IMU and matches with 0.2 pixels of noise: the IMU's
    /// residuals are as small as the matches' own error, the measured IMU
    /// noise falls towards 0, and the IMU keeps every frame where it put
    /// it, at least five times tighter than the same matches place the
    /// frames under an IMU of 1 degree noise (there the images decide,
    /// and each frame is off by their own error; measured relative to the
    /// truth after the set's best rotation, which only the IMU fixes).
    #[test]
    fn an_exact_imu_keeps_the_frames() {
        let mut rng = Rng::new(2);
        let (truth, times, edges) = ring(12, 0.2 / FOCAL, &mut rng);
        let exact = solve(&edges, &truth, &times, FOCAL);
        let moved = exact
            .q
            .iter()
            .zip(&truth)
            .map(|(q, t)| angle_between_deg(*q, *t))
            .fold(0.0, f64::max);
        let sigma = 1f64.to_radians() / 3f64.sqrt();
        let noisy: Vec<DQuat> = truth
            .iter()
            .map(|q| {
                DQuat::from_scaled_axis(
                    DVec3::new(rng.normal(), rng.normal(), rng.normal()) * sigma,
                ) * *q
            })
            .collect();
        let images = solve(&edges, &noisy, &times, FOCAL);
        // The set's best rotation onto the truth: the chordal mean of
        // q_true q^-1.
        let mut acc = glam::DVec4::ZERO;
        for (q, t) in images.q.iter().zip(&truth) {
            let d = *t * q.inverse();
            let v = glam::DVec4::new(d.x, d.y, d.z, d.w);
            acc += if v.dot(acc) < 0.0 { -v } else { v };
        }
        let acc = acc.normalize();
        let g = DQuat::from_xyzw(acc.x, acc.y, acc.z, acc.w);
        let own = images
            .q
            .iter()
            .zip(&truth)
            .map(|(q, t)| angle_between_deg(g * *q, *t))
            .fold(0.0, f64::max);
        let pixel = (1.0 / FOCAL).to_degrees();
        assert!(
            moved < own / 5.0,
            "moved {} px, images alone {} px",
            moved / pixel,
            own / pixel
        );
    }

    /// No edge: nothing is measured and the priors stand.
    #[test]
    fn no_edge_no_change() {
        let priors = vec![look(0.0, 0.0), look(50.0, 10.0)];
        let s = solve(&[], &priors, &[0.0, 1.0], FOCAL);
        assert_eq!(s.q, priors);
        assert_eq!(s.model, Model::None);
        assert_eq!(s.set, vec![None, None]);
    }

    /// IMU noise of 0.3 degrees and no drift, over twelve frames: the
    /// drift the data show is chance, and the model is an offset. A wrong
    /// edge (frames 0 and 6, which face away from each other, "matched" by
    /// a rotation 2 degrees off the truth, with more matches than any good
    /// edge) is left out, and the frames stay within the matches' and the
    /// IMU's noise of the truth: the set's rotation is the mean of 12 IMU
    /// errors of 0.3 degrees (0.09 each axis over sqrt 12 = 0.05 degrees
    /// RMS a component), so 0.25 degrees is about 3 standard deviations of
    /// the angle.
    #[test]
    fn a_wrong_edge_is_left_out_and_chance_drift_is_an_offset() {
        let mut rng = Rng::new(3);
        let (truth, times, mut edges) = ring(12, 0.1 / FOCAL, &mut rng);
        let sigma = 0.3f64.to_radians() / 3f64.sqrt();
        let priors: Vec<DQuat> = truth
            .iter()
            .map(|q| {
                DQuat::from_scaled_axis(
                    DVec3::new(rng.normal(), rng.normal(), rng.normal()) * sigma,
                ) * *q
            })
            .collect();
        let wrong = DQuat::from_rotation_x(2f64.to_radians()) * (truth[6].inverse() * truth[0]);
        let matches = (0..80)
            .map(|k| {
                let a = DVec3::new(0.01 * k as f64 - 0.4, 0.1, -1.0).normalize();
                Match { a, b: wrong * a }
            })
            .collect();
        edges.push(Edge {
            i: 0,
            j: 6,
            matches,
            rotation: wrong,
        });
        let s = solve(&edges, &priors, &times, FOCAL);
        assert!(!s.kept[12], "the wrong edge was kept");
        assert!(s.kept[..12].iter().all(|&k| k));
        assert!(matches!(s.model, Model::Offset { .. }), "{:?}", s.model);
        for (q, t) in s.q.iter().zip(&truth) {
            assert!(
                angle_between_deg(*q, *t) < 0.25,
                "{}",
                angle_between_deg(*q, *t)
            );
        }
    }
}
