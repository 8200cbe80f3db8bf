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
//! - **IMU terms**: the residual of each frame `e_k = log(P_k R_k^-1) - w
//!   t_k` for its (smoothed) IMU orientation `P_k` at time `t_k` (seconds
//!   from the log's first sample), one joint term per cluster of frames
//!   whose priors share log samples, `e_c^T (sigma_n^2 C_c)^-1 e_c`
//!   ([`super::correlation`]): `sigma_n` is the noise of one log sample
//!   (each axis) and `C_c` the priors' covariance in those units. The
//!   IMU's error is modelled as its drift, a gyroscope bias integrated
//!   from the start of the log (0 there, which fixes the world frame: the
//!   IMU's own at the start), plus the samples' noise. A frame no pair
//!   matched is held by its IMU term: alone in its cluster it keeps its
//!   IMU orientation, less the drift when there is one; with bracket mates
//!   that matched, it follows them as far as their priors' correlation
//!   says (the conditional mean of its prior error given theirs).
//! - **Noise levels from the data.** `sigma_m` is the robust scale of the
//!   match residuals (their median over the Rayleigh median
//!   `sqrt(2 ln 2)`: a residual is a 2-D error across the bearing);
//!   `sigma_n` is a variance component (Foerstner 1979): the IMU terms'
//!   whitened squared residuals over their redundancy, which per cluster
//!   is `tr(N_c^-1 I_c)` for its frames' image information `I_c` and `N_c
//!   = I_c + C_c^-1 / sigma_n^2` (per frame `tr(I_k (I_k + I /
//!   sigma_n^2)^-1)` when the priors are independent), less 3 per matched
//!   set of frames (its rotation as a whole is the IMU's to fix) and 3 for
//!   the drift. So a noisy IMU (large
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
//!   the edge. Each edge's expected disagreement is its own pair's: the
//!   IMU's relative rotation of two bracket mates, which share most of
//!   their samples, is far more precise than that of two frames a turn
//!   apart (see [`contradicted_edges`]). A wrong edge the IMU cannot tell
//!   from a right one is wrong by less than the IMU's own noise.
//! - **Edges that disagree** with the solution, fitting fewer than half
//!   of their matches within [`INLIER_PX`] pixels, are left out one at a
//!   time, the one whose matches the solution fits worst first (by their
//!   sum of squared residuals against the solution, less that against the
//!   edge's own rotation), and the solve is repeated: a wrong pair bends
//!   the frames of every loop it closes, so that for a while good edges
//!   misfit too, but it misfits most.
//! - **The drift model** is kept only when the data support it: the
//!   estimated `w` must differ from zero by more than chance, its
//!   Mahalanobis distance squared under its own covariance, over 3, above
//!   the [`DRIFT_CONFIDENCE`] quantile of Fisher's F with 3 and the IMU
//!   terms' redundancy as degrees of freedom (the covariance rests on a
//!   measured `sigma_n`; the test tends to chi-square's as the redundancy
//!   grows).
//!   The covariance says at once how many frames constrain the drift, how
//!   spread they are in time and how consistent their residuals are.
//!   Otherwise the solve is repeated without it (an offset per matched
//!   set: **offset**); with no edge at all, nothing is corrected
//!   (**none**).
//! - The system is solved by Gauss-Newton, its normal equations in
//!   envelope storage in reverse Cuthill-McKee order of the frames, the
//!   drift last ([`super::skyline`]).

use super::correlation::{invert_spd, PriorCorrelation};
use super::matching::{Edge, INLIER_PX};
use super::skyline::{reverse_cuthill_mckee, Skyline};
use crate::capture::stats::f_quantile;
use glam::{DMat3, DQuat, DVec3};

/// Huber's constant, in standard deviations of each axis: a match
/// residual is a 2-D error across the bearing, whose length under Gaussian
/// noise is Rayleigh, and 95 % of good matches fall within `sqrt(-2 ln
/// 0.05)` = 2.448 and keep their full weight.
pub const HUBER_K: f64 = 2.448;
/// The confidence at which the drift must differ from zero.
pub const DRIFT_CONFIDENCE: f64 = 0.999;
/// The chi-square quantile with 3 degrees of freedom at
/// [`DRIFT_CONFIDENCE`]: the contradicted-edge test, whose IMU noise is a
/// median over many edges.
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
        /// The IMU terms' redundancy, the F test's second degrees of
        /// freedom.
        redundancy: f64,
    },
    /// The drift was not significant (its chi-square given): each matched
    /// set takes the IMU's mean orientation.
    Offset {
        /// The drift's Mahalanobis distance squared, under the threshold.
        chi2: f64,
        /// The IMU terms' redundancy when it was tested.
        redundancy: f64,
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
/// IMU orientations, `times` the frame times (seconds from the log's
/// start), `focal` the focal length in pixels, `corr` how the priors err
/// together ([`PriorCorrelation`]).
pub fn solve(
    edges: &[Edge],
    priors: &[DQuat],
    times: &[f64],
    focal: f64,
    corr: &PriorCorrelation,
) -> Solution {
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
    // The drift's chi-square when it was tested, and the IMU terms'
    // redundancy then.
    let mut tested = 0.0;
    let mut redundancy = 0.0;
    let mut tested_redundancy = 0.0;
    loop {
        let mut rounds = 0;
        while rounds < MAX_ROUNDS {
            let sets = matched_sets(n, edges, &kept);
            let system = Gauss {
                edges,
                kept: &kept,
                priors,
                times,
                corr,
                sigma_m,
                sigma_n,
                drift,
            };
            last = system.run(&mut state);
            // Edges the IMU contradicts leave, and the solve runs again.
            let contradicted = contradicted_edges(&system, &state, &shapes);
            let new_m = match_scale(edges, &kept, &state).unwrap_or(sigma_m);
            let (new_n, nu) = match imu_scale(&system, &state, &last, &sets) {
                Some((scale, nu)) => (scale, nu),
                None => (sigma_n, 0.0),
            };
            redundancy = nu;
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
            tested_redundancy = redundancy;
        }
        if drift && !drift_significant(tested, redundancy) {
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
            redundancy,
        }
    } else {
        Model::Offset {
            chi2: tested,
            redundancy: tested_redundancy,
        }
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

/// The least `chi2` a drift needs to be significant with `redundancy`
/// degrees of freedom in the IMU's noise ([`drift_significant`]).
pub fn drift_threshold(redundancy: f64) -> f64 {
    3.0 * f_quantile(DRIFT_CONFIDENCE, 3.0, redundancy)
}

/// Whether a drift with Mahalanobis distance squared `chi2` (under the
/// IMU noise the data measured with `redundancy` degrees of freedom)
/// differs from zero at [`DRIFT_CONFIDENCE`]: `chi2 / 3` against the F
/// quantile with 3 and `redundancy` degrees of freedom, since the noise
/// is itself estimated (chi-square's quantile over 3 as the redundancy
/// grows; none below one degree of freedom, where nothing is measured).
fn drift_significant(chi2: f64, redundancy: f64) -> bool {
    if redundancy < 1.0 {
        return false;
    }
    chi2 > drift_threshold(redundancy)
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

/// The IMU's variance component (module rules) and its redundancy, or
/// `None` when the redundancy is too small to say. The squared residuals
/// are whitened cluster by cluster, `e_c^T C_c^-1 e_c`, and a cluster's
/// redundancy is `tr(N_c^-1 I_c)` for its frames' image information `I_c`
/// (block diagonal) and `N_c = I_c + C_c^-1 / sigma_n^2`: per frame
/// `tr(I_k (I_k + I / sigma_n^2)^-1)` when the priors are independent.
fn imu_scale(g: &Gauss, s: &State, info: &Info, sets: &[Option<usize>]) -> Option<(f64, f64)> {
    let omega = 1.0 / (g.sigma_n * g.sigma_n);
    let (mut sum, mut redundancy) = (0.0, 0.0);
    for (frames, cinfo) in g.corr.clusters() {
        let m = frames.len();
        let e: Vec<DVec3> = frames.iter().map(|&k| g.imu_residual(s, k)).collect();
        for a in 0..m {
            for b in 0..m {
                sum += cinfo[a * m + b] * e[a].dot(e[b]);
            }
        }
        // N_c, 3m x 3m, row-major.
        let d = 3 * m;
        let mut normal = vec![0.0; d * d];
        for a in 0..m {
            let img = info.image[frames[a]];
            for r in 0..3 {
                for c in 0..3 {
                    normal[(3 * a + r) * d + 3 * a + c] += img.col(c)[r];
                }
            }
            for b in 0..m {
                for r in 0..3 {
                    normal[(3 * a + r) * d + 3 * b + r] += omega * cinfo[a * m + b];
                }
            }
        }
        let inverse = invert_spd(&normal, d);
        // tr(N^-1 I_c): I_c is block diagonal.
        for a in 0..m {
            let img = info.image[frames[a]];
            for r in 0..3 {
                for c in 0..3 {
                    redundancy += inverse[(3 * a + r) * d + 3 * a + c] * img.col(r)[c];
                }
            }
        }
    }
    let count = sets.iter().flatten().max().map_or(0, |m| m + 1);
    redundancy -= 3.0 * count as f64;
    if g.drift {
        redundancy -= 3.0;
    }
    (redundancy >= 1.0).then(|| ((sum / redundancy).sqrt(), redundancy))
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
    corr: &'a PriorCorrelation,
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
        // The IMU terms of a cluster join its frames too.
        for (k, list) in neighbours.iter_mut().enumerate() {
            list.extend(self.corr.mates(k));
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

    /// The IMU terms, one joint term per cluster of correlated priors:
    /// `e_c^T (sigma_n^2 C_c)^-1 e_c` with `e_k` the frame's residual, whose
    /// Jacobian is `-I` in its own orientation and `-t_k I` in the drift.
    fn add_imu(&self, s: &State, pos: &[usize], n: usize, h: &mut Skyline, g: &mut [f64]) {
        let omega = 1.0 / (self.sigma_n * self.sigma_n);
        let wr = 3 * n;
        for (frames, cinfo) in self.corr.clusters() {
            let m = frames.len();
            let e: Vec<DVec3> = frames.iter().map(|&k| self.imu_residual(s, k)).collect();
            for a in 0..m {
                let (ka, pa) = (frames[a], 3 * pos[frames[a]]);
                // (C^-1 e)_a, and its weight on the drift.
                let mut pe = DVec3::ZERO;
                let mut pt = 0.0;
                for b in 0..m {
                    let l = omega * cinfo[a * m + b];
                    pe += e[b] * l;
                    pt += l * self.times[frames[b]];
                    let pb = 3 * pos[frames[b]];
                    // Lower triangle of the frame blocks: (-I) l (-I).
                    if pb <= pa {
                        for x in 0..3 {
                            h.add(pa + x, pb + x, l);
                        }
                    }
                }
                add_vec(g, pa, -pe);
                if self.drift {
                    let t = self.times[ka];
                    for x in 0..3 {
                        // J_w^T P J_a: sum_b (-t_b) l_ba (-1).
                        h.add(wr + x, pa + x, pt);
                        h.add(wr + x, wr + x, pt * t);
                    }
                    add_vec(g, wr, -pe * t);
                }
            }
        }
        if self.drift {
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
        let s = solve(
            &edges,
            &priors,
            &times,
            FOCAL,
            &PriorCorrelation::independent(priors.len()),
        );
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
        let exact = solve(
            &edges,
            &truth,
            &times,
            FOCAL,
            &PriorCorrelation::independent(truth.len()),
        );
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
        let images = solve(
            &edges,
            &noisy,
            &times,
            FOCAL,
            &PriorCorrelation::independent(noisy.len()),
        );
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
        let s = solve(
            &[],
            &priors,
            &[0.0, 1.0],
            FOCAL,
            &PriorCorrelation::independent(priors.len()),
        );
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
        let s = solve(
            &edges,
            &priors,
            &times,
            FOCAL,
            &PriorCorrelation::independent(priors.len()),
        );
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

    /// A bracketed ring: 12 views one second apart, three frames each at
    /// +0, +40 and +80 ms, their priors smoothed from a 100 Hz log with
    /// white noise (`sigma` each axis a sample) and no drift, exactly as
    /// capture-merge forms them. Bracket mates are matched to each other
    /// and the first frames of neighbouring views to each other. Returns,
    /// per frame, the truth, the prior and its sample weights, and the
    /// edges.
    #[allow(clippy::type_complexity)]
    fn bracketed_ring(
        sigma: f64,
        rng: &mut Rng,
    ) -> (
        Vec<DQuat>,
        Vec<DQuat>,
        Vec<Vec<(usize, f64)>>,
        Vec<f64>,
        Vec<Edge>,
    ) {
        use crate::capture::orientation::{ImuLog, SMOOTH_HALF_S};
        let views = 12;
        let view = |k: usize| look(30.0 * k as f64, 5.0);
        let samples: Vec<f64> = (0..views * 100).map(|i| i as f64 / 100.0).collect();
        let log_q: Vec<DQuat> = samples
            .iter()
            .map(|&t| {
                let n = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * sigma;
                DQuat::from_scaled_axis(n) * view((t + 0.5) as usize % views)
            })
            .collect();
        let log = ImuLog::new(samples, log_q);
        let (mut truth, mut priors, mut weights, mut times) = (vec![], vec![], vec![], vec![]);
        for k in 0..views {
            for b in 0..3 {
                let t = k as f64 + 0.04 * b as f64;
                truth.push(view(k));
                priors.push(log.smoothed_at(t, SMOOTH_HALF_S).unwrap());
                weights.push(log.smoothed_weights(t, SMOOTH_HALF_S).unwrap());
                times.push(t);
            }
        }
        let mut edges = Vec::new();
        let mut edge = |i: usize, j: usize, rng: &mut Rng| {
            let r = truth[j].inverse() * truth[i];
            let matches = (0..40)
                .map(|_| {
                    let a = DVec3::new(0.6 * rng.uniform() - 0.3, 0.5 * rng.uniform() - 0.25, -1.0)
                        .normalize();
                    let noise = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.1 / FOCAL;
                    Match {
                        a,
                        b: (r * a + noise).normalize(),
                    }
                })
                .collect();
            edges.push(Edge {
                i,
                j,
                matches,
                rotation: r,
            });
        };
        for k in 0..views {
            edge(3 * k, 3 * k + 1, rng);
            edge(3 * k + 1, 3 * k + 2, rng);
            let next = 3 * ((k + 1) % views);
            edge((3 * k).min(next), (3 * k).max(next), rng);
        }
        (truth, priors, weights, times, edges)
    }

    /// Over 20 bracketed rings without drift, the drift test at 99.9 %
    /// should fire about 0.02 times; with the priors' correlation modelled
    /// it fires at most once, and no frame ends further from the truth
    /// than its prior by more than a tenth of the IMU's sample noise.
    /// Counted as independent, the bracket's three priors are three
    /// agreeing measurements of one error: the drift's chi-square
    /// inflates and the test fires on chance (the count printed beside).
    #[test]
    fn correlated_bracket_priors_without_drift_are_an_offset() {
        let sigma = 0.5f64.to_radians() / 3f64.sqrt();
        let (mut drifts, mut drifts_independent) = (0, 0);
        let mut worst = f64::NEG_INFINITY;
        for seed in 1..=20 {
            let mut rng = Rng::new(100 + seed);
            let (truth, priors, weights, times, edges) = bracketed_ring(sigma, &mut rng);
            let corr = PriorCorrelation::from_weights(&weights);
            let s = solve(&edges, &priors, &times, FOCAL, &corr);
            if matches!(s.model, Model::Drift { .. }) {
                drifts += 1;
            }
            for ((q, p), t) in s.q.iter().zip(&priors).zip(&truth) {
                worst = worst.max(angle_between_deg(*q, *t) - angle_between_deg(*p, *t));
            }
            let independent = PriorCorrelation::independent(priors.len());
            if matches!(
                solve(&edges, &priors, &times, FOCAL, &independent).model,
                Model::Drift { .. }
            ) {
                drifts_independent += 1;
            }
        }
        println!(
            "20 rings without drift: drift found {drifts} times (independent priors: {drifts_independent}); worst loss against the prior {worst:+.4} deg"
        );
        assert!(drifts <= 1, "{drifts} false drifts");
        assert!(worst <= 0.1 * 0.5, "{worst} deg");
    }

    /// The IMU's relative rotation of two bracket mates is nearly exact
    /// (they share most samples), of two views a second apart it errs by
    /// the whole prior noise: the contradicted-edge test weighs each edge
    /// by its own pair's relative variance. Over 10 bracketed rings a
    /// bracket edge whose rotation is 0.5 degrees wrong (a repeated texture
    /// matched one period off) leaves every time, though 0.5 degrees is
    /// within 4 standard deviations of a cross edge's IMU rotation (0.12
    /// degrees each axis here), and of the 360 good edges at most 1 %
    /// leave (each test runs at 99.9 %, and a good edge may also leave
    /// with a wrong one whose loops it closes).
    #[test]
    fn contradicted_edges_are_judged_by_their_pairs_relative_noise() {
        let sigma = 0.5f64.to_radians() / 3f64.sqrt();
        let (mut good_left, mut good) = (0, 0);
        for seed in 1..=10 {
            let mut rng = Rng::new(200 + seed);
            let (_, priors, weights, times, mut edges) = bracketed_ring(sigma, &mut rng);
            let corr = PriorCorrelation::from_weights(&weights);
            let s = solve(&edges, &priors, &times, FOCAL, &corr);
            good_left += s.kept.iter().filter(|&&k| !k).count();
            good += edges.len();
            // Edge 3 joins frames 3 and 4, mates of view 1.
            let wrong = DQuat::from_rotation_y(0.5f64.to_radians()) * edges[3].rotation;
            for m in &mut edges[3].matches {
                m.b = wrong * m.a;
            }
            edges[3].rotation = wrong;
            let s = solve(&edges, &priors, &times, FOCAL, &corr);
            assert!(!s.kept[3], "seed {seed}: the wrong bracket edge was kept");
            good_left += s
                .kept
                .iter()
                .enumerate()
                .filter(|&(k, &kept)| k != 3 && !kept)
                .count();
            good += edges.len() - 1;
        }
        println!("good edges left out: {good_left} of {good}");
        assert!(good_left * 100 <= good, "{good_left} of {good}");
    }
}
