//! The global solve: every frame's orientation from all matched pairs at
//! once, with the IMU as a prior whose noise and drift the data measure.
//!
//! Rules:
//! - **Unknowns**: each frame's orientation `R_k` (updated on the left,
//!   `R_k <- exp(d_k) R_k`) and, under the drift model, the IMU's drift
//!   rate `w` (radians per second).
//! - **The terms** and their Gauss-Newton solve are [`system`]'s: one
//!   image term per match of every kept edge (Huber-weighted ray
//!   residuals), one IMU term per cluster of frames whose priors share log
//!   samples, and with an accelerometer one gravity term per frame (its
//!   reading of up); a frame no pair matched is held by its IMU term (and
//!   its gravity term).
//! - **Noise levels from the data** ([`scale`]): the match noise
//!   `sigma_m` is the robust scale of the match residuals, the IMU noise
//!   `sigma_n` a variance component (Foerstner 1979), the gravity noise
//!   `sigma_g` the robust scale of the gravity residuals in matched sets.
//!   So a noisy IMU gives way to the images, and an exact one keeps the
//!   frames where it put them; an accelerometer shaken by the sweep gives
//!   way to the gyroscope, and a steady one fixes every set's tilt.
//! - **Which edges stay** ([`edges`]): edges the IMU contradicts leave
//!   first, all at once; then edges that disagree with the solution leave
//!   one at a time, the worst first. The solve is repeated after each.
//! - **Rounds**: solve, drop edges (and solve again), else measure both
//!   noise levels and solve again under them, until they move by no more
//!   than a thousandth ([`MAX_ROUNDS`] at most); the gravity noise starts
//!   at [`INITIAL_GRAVITY_NOISE`]. A round that drops an
//!   edge does not count.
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

mod edges;
mod scale;
mod system;
#[cfg(test)]
mod tests;

use super::correlation::PriorCorrelation;
use super::matching::{Edge, INLIER_PX};
use crate::capture::stats::f_quantile;
use edges::{contradicted_edges, disagreement, fits, matched_sets, shape};
use glam::{DMat3, DQuat, DVec3};
use scale::{gravity_scale, imu_scale, match_scale, own_scale};
use system::{Gauss, Info, State};

/// Huber's constant, in standard deviations of each axis: a match
/// residual is a 2-D error across the bearing, whose length under Gaussian
/// noise is Rayleigh, and 95 % of good matches fall within `sqrt(-2 ln
/// 0.05)` = 2.448 and keep their full weight.
pub const HUBER_K: f64 = 2.448;
/// The confidence at which the drift must differ from zero.
pub const DRIFT_CONFIDENCE: f64 = 0.999;
/// The IMU's noise assumed before the data say otherwise, radians (a
/// third of the search window, 1.5 degrees).
pub const INITIAL_IMU_NOISE: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// The accelerometer's noise as a measurement of up assumed before the
/// data say otherwise, radians (as the IMU's, [`INITIAL_IMU_NOISE`]).
pub const INITIAL_GRAVITY_NOISE: f64 = INITIAL_IMU_NOISE;
/// Smallest noise any level may reach, radians (0.2 millionths of a
/// degree, far under any camera's pixel): an exact input would otherwise
/// weigh its terms infinitely.
const NOISE_FLOOR: f64 = 1e-6;
/// Rounds of noise-level updates at most (module rules).
const MAX_ROUNDS: usize = 30;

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
    /// set takes the IMU's mean orientation (its tilt weighed with the
    /// accelerometer's, when there is one).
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
    /// The accelerometer's noise as a measurement of up, radians, when a
    /// frame of a matched set had a reading to measure it on (otherwise
    /// any gravity terms kept [`INITIAL_GRAVITY_NOISE`]).
    pub sigma_gravity: Option<f64>,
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
    solve_with(edges, priors, times, focal, corr, INITIAL_IMU_NOISE, &[])
}

/// [`solve`] with the priors' noise starting at `initial_noise` radians
/// (a panoramic head's stated `pose_sigma_deg`) rather than
/// [`INITIAL_IMU_NOISE`] (the rounds measure it either way), and each
/// frame's up in its camera axes from an accelerometer, `ups` (empty
/// without one): the gravity terms.
pub fn solve_with(
    edges: &[Edge],
    priors: &[DQuat],
    times: &[f64],
    focal: f64,
    corr: &PriorCorrelation,
    initial_noise: f64,
    ups: &[Option<DVec3>],
) -> Solution {
    let n = priors.len();
    if edges.is_empty() {
        return Solution {
            q: priors.to_vec(),
            model: Model::None,
            sigma_match: f64::NAN,
            sigma_imu: f64::NAN,
            sigma_gravity: None,
            kept: Vec::new(),
            set: vec![None; n],
        };
    }
    let mut search = Search {
        edges,
        priors,
        times,
        corr,
        inlier: INLIER_PX / focal,
        shapes: edges.iter().map(shape).collect(),
        state: State {
            q: priors.to_vec(),
            w: DVec3::ZERO,
        },
        sigma_m: own_scale(edges),
        sigma_n: initial_noise,
        ups,
        sigma_g: INITIAL_GRAVITY_NOISE,
        gravity_measured: false,
        kept: vec![true; edges.len()],
        last: Info::default(),
        redundancy: 0.0,
    };
    let mut drift = true;
    // The drift's chi-square when it was tested, and the IMU terms'
    // redundancy then.
    let mut tested = 0.0;
    let mut tested_redundancy = 0.0;
    loop {
        search.settle(drift);
        if drift {
            tested = search.last.drift_chi2;
            tested_redundancy = search.redundancy;
        }
        if drift && !drift_significant(tested, search.redundancy) {
            drift = false;
            search.state.w = DVec3::ZERO;
            continue;
        }
        break;
    }
    let Search {
        mut state,
        last,
        kept,
        sigma_m,
        sigma_n,
        sigma_g,
        gravity_measured,
        redundancy,
        ..
    } = search;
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
        sigma_gravity: gravity_measured.then_some(sigma_g),
        kept,
        set: sets,
    }
}

/// The solve's rounds under one model (module rules): what stays from
/// round to round.
struct Search<'a> {
    edges: &'a [Edge],
    priors: &'a [DQuat],
    times: &'a [f64],
    corr: &'a PriorCorrelation,
    /// [`INLIER_PX`] in radians.
    inlier: f64,
    /// Per edge, its information per unit match variance ([`shape`]).
    shapes: Vec<DMat3>,
    state: State,
    sigma_m: f64,
    sigma_n: f64,
    ups: &'a [Option<DVec3>],
    sigma_g: f64,
    /// Whether a round has measured `sigma_g`.
    gravity_measured: bool,
    kept: Vec<bool>,
    /// The last Gauss-Newton run's information.
    last: Info,
    /// The IMU terms' redundancy the last round measured (0 when too
    /// small to say).
    redundancy: f64,
}

impl Search<'_> {
    /// Rounds with or without the drift until the noise levels settle or
    /// [`MAX_ROUNDS`] have passed; edges leave on the way.
    fn settle(&mut self, drift: bool) {
        let edges = self.edges;
        let mut rounds = 0;
        while rounds < MAX_ROUNDS {
            let sets = matched_sets(self.priors.len(), edges, &self.kept);
            let system = Gauss {
                edges,
                kept: &self.kept,
                priors: self.priors,
                times: self.times,
                corr: self.corr,
                sigma_m: self.sigma_m,
                sigma_n: self.sigma_n,
                drift,
                ups: self.ups,
                sigma_g: self.sigma_g,
            };
            self.last = system.run(&mut self.state);
            // Edges the IMU contradicts leave, and the solve runs again.
            let contradicted = contradicted_edges(&system, &self.state, &self.shapes);
            let new_m = match_scale(edges, &self.kept, &self.state).unwrap_or(self.sigma_m);
            let (new_n, nu) = match imu_scale(&system, &self.state, &self.last, &sets) {
                Some((scale, nu)) => (scale, nu),
                None => (self.sigma_n, 0.0),
            };
            self.redundancy = nu;
            let measured_g = gravity_scale(&system, &self.state, &sets);
            let new_g = measured_g.unwrap_or(self.sigma_g);
            if !contradicted.is_empty() {
                for k in contradicted {
                    self.kept[k] = false;
                }
                continue;
            }
            // Of the edges the solution does not fit, the one that
            // disagrees most leaves, and the solve runs again.
            let state = &self.state;
            let worst = (0..edges.len())
                .filter(|&k| self.kept[k] && !fits(&edges[k], state, self.inlier))
                .max_by(|&a, &b| {
                    disagreement(&edges[a], state).total_cmp(&disagreement(&edges[b], state))
                });
            if let Some(k) = worst {
                self.kept[k] = false;
                continue;
            }
            rounds += 1;
            let settled = (new_m - self.sigma_m).abs() <= 1e-3 * self.sigma_m
                && (new_n - self.sigma_n).abs() <= 1e-3 * self.sigma_n
                && (new_g - self.sigma_g).abs() <= 1e-3 * self.sigma_g;
            self.sigma_m = new_m.max(NOISE_FLOOR);
            self.sigma_n = new_n.max(NOISE_FLOOR);
            self.sigma_g = new_g.max(NOISE_FLOOR);
            self.gravity_measured |= measured_g.is_some();
            if settled {
                break;
            }
        }
    }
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
