//! One Gauss-Newton problem: the terms of the solve, their Jacobians,
//! and the normal equations in envelope storage.
//!
//! Rules:
//! - **Image terms**, one per match of every kept edge: the world bearings
//!   should agree, `R_i a - R_j b = 0` (the ray residual of OpenCV's
//!   `BundleAdjusterRay`), with standard deviation `sigma_m` (radians)
//!   and Huber's weight (constant [`HUBER_K`]) against the odd bad match.
//! - **IMU terms**: the residual of each frame `e_k = log(P_k R_k^-1) - w
//!   t_k` for its (smoothed) IMU orientation `P_k` at time `t_k` (seconds
//!   from the log's first sample), one joint term per cluster of frames
//!   whose priors share log samples, `e_c^T (sigma_n^2 C_c)^-1 e_c`
//!   ([`correlation`]): `sigma_n` is the noise of one log sample
//!   (each axis) and `C_c` the priors' covariance in those units. The
//!   IMU's error is modelled as its drift, a gyroscope bias integrated
//!   from the start of the log (0 there, which fixes the world frame: the
//!   IMU's own at the start), plus the samples' noise (for a log
//!   integrated from a gyroscope's rates, their walk: [`correlation`]'s
//!   rules give `C_c` either way). A frame no pair
//!   matched is held by its IMU term: alone in its cluster it keeps its
//!   IMU orientation, less the drift when there is one; with bracket mates
//!   that matched, it follows them as far as their priors' correlation
//!   says (the conditional mean of its prior error given theirs).
//! - **Gravity terms**, one per frame with an accelerometer reading
//!   ([`gravity`]): the world's up seen in the frame's camera axes, `u_k`,
//!   turned by its orientation should be +Y, `R_k u_k - Y = 0`, with
//!   standard deviation `sigma_g` (radians; a 2-D error across up, as a
//!   match residual is across its bearing, whose along-up part is second
//!   order) and Huber's weight, for the frame read in a sharp turn. They
//!   fix each matched set's tilt, which the gyroscope's walk loses as the
//!   capture goes on, and leave its yaw to the IMU terms.
//! - The drift has a vague prior ([`DRIFT_PRIOR`]) so that a drift no
//!   frame constrains leaves the system definite.
//! - The system is solved by Gauss-Newton, its normal equations in
//!   envelope storage in reverse Cuthill-McKee order of the frames, the
//!   drift last ([`skyline`]), until no unknown moves more than
//!   [`STEP_TOLERANCE`] ([`MAX_STEPS`] at most).
//!
//! [`HUBER_K`]: super::HUBER_K
//! [`gravity`]: crate::capture::gravity
//! [`correlation`]: crate::capture::refine::correlation
//! [`skyline`]: crate::capture::refine::skyline

use super::HUBER_K;
use crate::capture::refine::correlation::PriorCorrelation;
use crate::capture::refine::matching::Edge;
use crate::capture::refine::skyline::{reverse_cuthill_mckee, Skyline};
use glam::{DMat3, DQuat, DVec3};

/// A vague prior on the drift rate (radians per second), only so that a
/// drift no frame constrains leaves the system definite.
const DRIFT_PRIOR: f64 = 1.0;
/// Gauss-Newton stops when no unknown moves more than this (radians).
const STEP_TOLERANCE: f64 = 1e-11;
/// Gauss-Newton steps at most.
const MAX_STEPS: usize = 20;

/// The unknowns: every frame's orientation and the drift rate.
pub(super) struct State {
    pub(super) q: Vec<DQuat>,
    pub(super) w: DVec3,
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
pub(super) fn log_diff(p: DQuat, r: DQuat) -> DVec3 {
    short_arc(p * r.inverse()).to_scaled_axis()
}

pub(super) fn skew(u: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, u.z, -u.y),
        DVec3::new(-u.z, 0.0, u.x),
        DVec3::new(u.y, -u.x, 0.0),
    )
}

/// One Gauss-Newton problem: the terms, their noise levels and the model.
pub(super) struct Gauss<'a> {
    pub(super) edges: &'a [Edge],
    pub(super) kept: &'a [bool],
    pub(super) priors: &'a [DQuat],
    pub(super) times: &'a [f64],
    pub(super) corr: &'a PriorCorrelation,
    pub(super) sigma_m: f64,
    pub(super) sigma_n: f64,
    pub(super) drift: bool,
    /// Per frame, the world's up in its camera axes (empty without an
    /// accelerometer).
    pub(super) ups: &'a [Option<DVec3>],
    pub(super) sigma_g: f64,
}

/// What a converged Gauss-Newton run leaves for the noise levels and the
/// drift test.
#[derive(Default)]
pub(super) struct Info {
    /// Per frame, the information block of its terms other than the
    /// IMU's: the image terms' and its gravity term's.
    pub(super) image: Vec<DMat3>,
    /// The drift's Mahalanobis distance squared from 0 (0 without drift).
    pub(super) drift_chi2: f64,
    /// The drift's standard error (0 without drift).
    pub(super) drift_se: f64,
}

impl Gauss<'_> {
    pub(super) fn imu_residual(&self, s: &State, k: usize) -> DVec3 {
        let e = log_diff(self.priors[k], s.q[k]);
        if self.drift {
            e - s.w * self.times[k]
        } else {
            e
        }
    }

    /// Iterates to convergence from `s`, updating it.
    pub(super) fn run(&self, s: &mut State) -> Info {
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
            self.add_gravity(s, &pos, &mut h, &mut g, &mut info.image);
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

    /// The world's up by frame `k`'s orientation, less +Y: its gravity
    /// term's residual, when it has one.
    pub(super) fn gravity_residual(&self, s: &State, k: usize) -> Option<DVec3> {
        let u = self.ups.get(k).copied().flatten()?;
        Some(s.q[k] * u - DVec3::Y)
    }

    /// The gravity terms: `r = R_k u_k - Y`, whose Jacobian in the
    /// frame's left update is `-[R_k u_k]x`, Huber-weighted at `sigma_g`.
    fn add_gravity(
        &self,
        s: &State,
        pos: &[usize],
        h: &mut Skyline,
        g: &mut [f64],
        image: &mut [DMat3],
    ) {
        let inv_var = 1.0 / (self.sigma_g * self.sigma_g);
        for k in 0..self.priors.len() {
            let Some(r) = self.gravity_residual(s, k) else {
                continue;
            };
            let len = r.length() / self.sigma_g;
            let huber = if len <= HUBER_K { 1.0 } else { HUBER_K / len };
            let w = huber * inv_var;
            let j = -skew(r + DVec3::Y);
            let hk = j.transpose() * j * w;
            image[k] += hk;
            add_block(h, pos[k], pos[k], &hk, true);
            add_vec(g, 3 * pos[k], j.transpose() * r * w);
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
