//! Orientation refinement: the IMU's orientation of every frame corrected
//! by matching overlapping frames to each other and solving for all
//! orientations at once (THEORY section 7; issue 20).
//!
//! The stages, one file each:
//! - [`features`]: per frame, the green channel's log intensity where the
//!   code is usable (neither black nor clipped) and corners spread over
//!   the frame.
//! - [`matching`]: every pair of frames whose fields can overlap, each
//!   corner of one searched for in the other around where the current
//!   orientations put it (normalised cross-correlation in log intensity,
//!   so exposures compare), and the pair's rotation by RANSAC. A pair with
//!   enough inliers is an edge.
//! - [`solve`]: all orientations from all edges together, with each
//!   frame's IMU orientation as a prior whose noise and drift the data
//!   measure, as the best stitchers do (OpenCV's `BundleAdjusterRay`,
//!   Hugin's optimiser), so that one bad pair cannot drag the rest and a
//!   frame that matched nothing keeps its IMU orientation (or follows the
//!   bracket mates its IMU error is shared with).
//! - [`correlation`]: how the frames' smoothed IMU priors err together,
//!   from the log samples each one averages.
//! - [`skyline`]: the solver's linear algebra.
//!
//! Rules:
//! - Matching starts from the IMU's orientations, smoothed
//!   ([`super::orientation`]), and searches [`SEARCH_DEG`] around them; a
//!   panoramic head's poses ([`Priors::Head`]) take the IMU's place, with
//!   a search as wide as their stated trust calls for, each bracket's
//!   frames sharing one prior (one head setting), and no time model (a
//!   head does not drift: the solve's drift has nothing to fit and it
//!   reports an offset per matched set).
//! - With a lens, every bearing goes through the lens model
//!   ([`crate::capture::camera::Camera::point_dir`] and `project`), so
//!   matching and the solve work on true directions; pixels outside a
//!   fisheye's image circle are unusable.
//!   After each solve, pairs that did not match are tried again where the
//!   solution moved their predicted rotation by more than a pixel (the
//!   IMU's drift between two passes of a ring can exceed the window; the
//!   solve, having measured the drift, predicts them better), at most
//!   [`MAX_ROUNDS`] passes in all.
//! - With a gyroscope's accelerometer, every frame the device was still
//!   for also carries its reading of up ([`super::gravity`]): the solve's
//!   gravity terms give each matched set its tilt, the IMU its yaw.
//! - What it does with the IMU is reported ([`Model`]): its drift removed
//!   (when the data show it beyond chance), an offset per matched set
//!   (when they do not), or nothing (when no pair matched).
//! - The solve's IMU terms are the log smoothed around each frame's time
//!   (a better measurement of the same orientation where the log carries
//!   white noise), and a frame no pair links takes that orientation, less
//!   the drift when there is one. When no pair matched at all, nothing
//!   was measured and every frame keeps the log's own orientation at its
//!   time (CONVENTIONS section 6): a capture without texture is left
//!   exactly as the IMU placed it.
//! - Every stage visits frames and pairs in a fixed order and
//!   parallelises only over independent items, so the orientations are the
//!   same bits for any thread count.
//!
//! The first version of this module refined frames one after another
//! against a running merge and fitted the drift to the frames it
//! accepted. On a clean bracketed capture it accepted two frames, fitted
//! a drift to them (all within 80 ms), and its test of each later frame
//! against that drift rejected every correct match, while the drift it
//! removed from the rejected frames turned them 16 to 57 degrees off.

pub mod clock;
pub mod correlation;
pub mod features;
pub mod matching;
pub mod skyline;
pub mod solve;

use super::camera::Camera;
use super::clip::Clip;
use super::orientation::angle_between_deg;
use super::response::InverseResponse;
use super::Frame;
use correlation::PriorCorrelation;
use features::Prepared;
use glam::{DQuat, DVec3};
use matching::{candidate_pairs, match_pair};
pub use matching::{kabsch, Edge, Match};
use rayon::prelude::*;
pub use solve::Model;

/// Half-width of the search window, degrees.
pub const SEARCH_DEG: f64 = 1.5;
/// Matching passes at most.
pub const MAX_ROUNDS: usize = 3;

/// One frame as refinement takes it.
#[derive(Clone, Copy, Debug)]
pub struct RefineFrame<'a> {
    /// The codes.
    pub frame: &'a Frame,
    /// Its IMU orientation (camera to world): the slerp of the log at its
    /// time.
    pub imu: DQuat,
    /// The same, smoothed ([`super::orientation::ImuLog::smoothed_at`]):
    /// the solve's IMU term.
    pub prior: DQuat,
    /// Its time in seconds since the IMU log's first sample (the drift
    /// model's origin).
    pub t: f64,
    /// Its green channel's noise, codes ([`super::noise`]).
    pub noise: f64,
    /// The log samples `prior` averages, with their weights
    /// ([`super::orientation::ImuLog::smoothed_weights`]): how its error is
    /// shared with other frames'.
    pub weights: &'a [(usize, f64)],
    /// The world's up in its camera axes, from an accelerometer
    /// ([`super::gravity`]): the solve's gravity term, when there is one.
    pub up: Option<DVec3>,
}

/// The refined orientation of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refined {
    /// The orientation used.
    pub q: DQuat,
    /// Matches over the kept edges this frame is part of.
    pub inliers: usize,
    /// Kept edges this frame is part of.
    pub edges: usize,
    /// Whether a kept edge joins it to another frame.
    pub linked: bool,
    /// The matched set it belongs to (frames joined by kept edges), when
    /// linked.
    pub set: Option<usize>,
    /// Why it is not linked.
    pub unlinked: Option<Unlinked>,
}

/// Why a frame matched no other frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unlinked {
    /// No corner of its own (whatever pairs it was in): a featureless,
    /// clipped or black frame.
    NoCorners,
    /// No overlapping frame gave enough inliers.
    NoMatch,
    /// Its pairs disagreed with the solution and were left out.
    Inconsistent,
}

impl Unlinked {
    /// What the report says.
    pub fn describe(self) -> &'static str {
        match self {
            Unlinked::NoCorners => "no corners (featureless, clipped or black)",
            Unlinked::NoMatch => "no overlapping frame matched",
            Unlinked::Inconsistent => "its matches disagreed with the other frames'",
        }
    }
}

/// The refinement of a whole capture.
#[derive(Clone, Debug)]
pub struct Refinement {
    /// Per frame, in capture order.
    pub frames: Vec<Refined>,
    /// What was done with the IMU.
    pub model: Model,
    /// Frame pairs tried (that could overlap).
    pub pairs: usize,
    /// Pairs that matched.
    pub edges: usize,
    /// Of those, kept by the solve.
    pub kept: usize,
    /// Matched sets of two or more frames.
    pub sets: usize,
    /// Matching passes run (0 when no pair of frames could overlap).
    pub rounds: usize,
    /// The match noise, pixels.
    pub match_noise_px: f64,
    /// The IMU's noise as measured, degrees (for [`Priors::Gyroscope`],
    /// one log step's).
    pub imu_noise_deg: f64,
    /// Where the priors came from.
    pub priors: Priors,
    /// The accelerometer's noise as a measurement of up, degrees, as the
    /// solve measured it (`None` when no frame of a matched set had a
    /// reading to measure it on).
    pub gravity_noise_deg: Option<f64>,
    /// Frames with an accelerometer reading (the solve's gravity terms).
    pub gravity_frames: usize,
}

/// Where the frames' priors come from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Priors {
    /// An IMU log, smoothed: the search is [`SEARCH_DEG`] wide and the
    /// solve starts from [`solve::INITIAL_IMU_NOISE`].
    Imu,
    /// An orientation log integrated from a gyroscope's rates, its bias
    /// the mean of its first `still_samples` rates: as [`Priors::Imu`],
    /// but its errors a random walk from the log's start less that mean
    /// ([`PriorCorrelation::random_walk`]), and the solve starts from the
    /// step noise that gives the priors [`solve::INITIAL_IMU_NOISE`] on
    /// average. The measured noise is then one step's.
    Gyroscope {
        /// How many samples the bias averages.
        still_samples: usize,
    },
    /// A panoramic head's settings, trusted to `sigma_deg` (RMS angle):
    /// the search reaches [`HEAD_SEARCH_SIGMAS`] times the pair's relative
    /// error `sqrt(2) sigma` (at least [`SEARCH_DEG`]) and the solve starts
    /// from `sigma`.
    Head {
        /// The largest `pose_sigma_deg` of the capture.
        sigma_deg: f64,
    },
}

/// How many standard deviations of a head pair's relative error the
/// search covers.
pub const HEAD_SEARCH_SIGMAS: f64 = 3.0;

impl Priors {
    /// The search's half-width, degrees.
    pub fn search_deg(self) -> f64 {
        match self {
            Priors::Imu | Priors::Gyroscope { .. } => SEARCH_DEG,
            Priors::Head { sigma_deg } => {
                SEARCH_DEG.max(HEAD_SEARCH_SIGMAS * std::f64::consts::SQRT_2 * sigma_deg)
            }
        }
    }
}

/// Refines every frame's orientation (module rules).
pub fn refine(
    frames: &[RefineFrame],
    camera: &Camera,
    response: &InverseResponse,
    clip: &Clip,
    priors_from: Priors,
) -> Refinement {
    let outside = features::outside_mask(camera);
    let prepared: Vec<Prepared> = frames
        .par_iter()
        .map(|f| Prepared::new(f.frame, outside.as_deref(), response, clip, f.noise))
        .collect();
    let priors: Vec<DQuat> = frames.iter().map(|f| f.prior).collect();
    let times: Vec<f64> = frames.iter().map(|f| f.t).collect();
    let weights: Vec<Vec<(usize, f64)>> = frames.iter().map(|f| f.weights.to_vec()).collect();
    let ups: Vec<Option<DVec3>> = frames.iter().map(|f| f.up).collect();
    let corr = match priors_from {
        Priors::Gyroscope { still_samples } => {
            PriorCorrelation::random_walk(&weights, &times, still_samples)
        }
        Priors::Imu | Priors::Head { .. } => PriorCorrelation::from_weights(&weights),
    };
    let focal = camera.fx.max(camera.fy);
    let search = ((priors_from.search_deg().to_radians() * focal).ceil() as usize).max(2);
    let initial_noise = match priors_from {
        Priors::Imu => solve::INITIAL_IMU_NOISE,
        Priors::Gyroscope { .. } => solve::INITIAL_IMU_NOISE / corr.mean_variance().sqrt().max(1.0),
        Priors::Head { sigma_deg } => sigma_deg.to_radians(),
    };
    let pixel_deg = (1.0 / focal).to_degrees();
    let pairs = candidate_pairs(&priors, camera);
    let mut tried: Vec<Option<DQuat>> = vec![None; pairs.len()];
    let mut found: Vec<Option<Edge>> = vec![None; pairs.len()];
    let mut q = priors.clone();
    let mut last: Option<(Vec<usize>, solve::Solution)> = None;
    let mut rounds = 0;
    for _ in 0..MAX_ROUNDS {
        let predicted = |p: usize| {
            let (i, j) = pairs[p];
            (q[j].inverse() * q[i]).normalize()
        };
        let todo: Vec<usize> = (0..pairs.len())
            .filter(|&p| {
                found[p].is_none()
                    && tried[p].is_none_or(|r| angle_between_deg(r, predicted(p)) > pixel_deg)
            })
            .collect();
        if todo.is_empty() {
            break;
        }
        rounds += 1;
        let results: Vec<(usize, DQuat, Option<Edge>)> = todo
            .par_iter()
            .map(|&p| {
                let (i, j) = pairs[p];
                let r = predicted(p);
                let e = match_pair((i, &prepared[i]), (j, &prepared[j]), r, camera, search);
                (p, r, e)
            })
            .collect();
        let new = results.iter().filter(|r| r.2.is_some()).count();
        for (p, r, e) in results {
            tried[p] = Some(r);
            found[p] = e;
        }
        if new == 0 && last.is_some() {
            break;
        }
        let index: Vec<usize> = (0..pairs.len()).filter(|&p| found[p].is_some()).collect();
        let edges: Vec<Edge> = index.iter().filter_map(|&p| found[p].clone()).collect();
        let solution =
            solve::solve_with(&edges, &priors, &times, focal, &corr, initial_noise, &ups);
        q = solution.q.clone();
        last = Some((index, solution));
    }
    let edges: Vec<&Edge> = found.iter().flatten().collect();
    let mut solution = match last {
        Some((_, s)) => s,
        None => solve::solve_with(&[], &priors, &times, focal, &corr, initial_noise, &ups),
    };
    if solution.model == Model::None {
        solution.q = frames.iter().map(|f| f.imu).collect();
    }
    let mut out: Vec<Refined> = solution
        .q
        .iter()
        .map(|&q| Refined {
            q,
            inliers: 0,
            edges: 0,
            linked: false,
            set: None,
            unlinked: None,
        })
        .collect();
    let mut dropped = vec![false; frames.len()];
    for (e, &kept) in edges.iter().zip(&solution.kept) {
        for k in [e.i, e.j] {
            if kept {
                out[k].edges += 1;
                out[k].inliers += e.matches.len();
            } else {
                dropped[k] = true;
            }
        }
    }
    for (k, r) in out.iter_mut().enumerate() {
        r.linked = solution.set[k].is_some();
        r.set = solution.set[k];
        if !r.linked {
            r.unlinked = Some(if dropped[k] {
                Unlinked::Inconsistent
            } else if prepared[k].corners.is_empty() {
                Unlinked::NoCorners
            } else {
                Unlinked::NoMatch
            });
        }
    }
    Refinement {
        frames: out,
        model: solution.model,
        pairs: pairs.len(),
        edges: edges.len(),
        kept: solution.kept.iter().filter(|&&k| k).count(),
        sets: solution.set.iter().flatten().max().map_or(0, |m| m + 1),
        rounds,
        match_noise_px: solution.sigma_match * focal,
        imu_noise_deg: solution.sigma_imu.to_degrees(),
        priors: priors_from,
        gravity_noise_deg: solution.sigma_gravity.map(f64::to_degrees),
        gravity_frames: ups.iter().flatten().count(),
    }
}
