//! Prefiltered environment maps: irradiance and Phong reflection maps.
//!
//! Every method has the one signature of [`prefilter`]: an input map, a
//! [`Lobe`], the output [`Grid`] and the method's [`Options`] give a map on
//! that grid, so the binary dispatches on the method and the tests compare
//! any method with the accurate one.

mod accurate;
mod auto;
mod bounds;
mod kernel;
mod lobe;
mod mipmap;
mod sh;

pub use auto::{
    choose, Choice, ACCURATE_RATE, MIPMAP_MEASURED_WORST, SH_PROJECT_RATE, SH_RECONSTRUCT_RATE,
};
pub use lobe::Lobe;
pub use mipmap::{mipmap_level, prefilter_lobes_with_pyramid, prefilter_with_pyramid};
pub use sh::{
    sh_project, sh_truncation_error, ParseShWindowError, ShCoefficients, ShOptions, ShWindow,
    DEFAULT_SH_BANDS, DEFAULT_SLOAN_GAMMA, WINDOW_MIN_TRUNCATION,
};

use crate::envmap::{EnvMap, Grid};

/// How a map is prefiltered.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Every input texel with its exact solid angle (the reference).
    Accurate,
    /// Spherical harmonics: project, scale each band by the lobe's kernel,
    /// reconstruct (THEORY section 4; [`ShOptions`]).
    Sh,
    /// Per output, the fastest method expected to stay within
    /// [`Options::max_error`] (see [`choose`] for the rule).
    Auto,
    /// One trilinear lookup per texel in a box-filtered pyramid (fast,
    /// inaccurate; THEORY section 5).
    Mipmap,
}

impl Method {
    /// The name the CLI and the manifest use.
    pub fn name(self) -> &'static str {
        match self {
            Method::Accurate => "accurate",
            Method::Sh => "sh",
            Method::Auto => "auto",
            Method::Mipmap => "mipmap",
        }
    }
}

/// The accurate method's bounds optimisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bounds {
    /// Skip input texels whose lobe weight `c^e` is below this tolerance
    /// (in both sums). The result differs from [`Bounds::Off`] by at most
    /// about `2 eps max(L)` (THEORY section 3).
    Tolerance(f64),
    /// Sum over every texel.
    Off,
}

/// The default bounds tolerance.
pub const DEFAULT_BOUNDS_TOLERANCE: f64 = 1e-5;

/// Settings shared by every method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// The method.
    pub method: Method,
    /// Bounds of the accurate method.
    pub bounds: Bounds,
    /// Settings of the SH method.
    pub sh: ShOptions,
    /// The error target of [`Method::Auto`]: relative RMSE against the
    /// accurate method.
    pub max_error: f64,
}

/// The default error target of [`Method::Auto`], 1 %.
pub const DEFAULT_MAX_ERROR: f64 = 0.01;

impl Default for Options {
    fn default() -> Options {
        Options {
            method: Method::Accurate,
            bounds: Bounds::Tolerance(DEFAULT_BOUNDS_TOLERANCE),
            sh: ShOptions::default(),
            max_error: DEFAULT_MAX_ERROR,
        }
    }
}

/// Work counters of one prefilter run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Lobe evaluations done (input texels looked at over all output texels).
    pub evaluated: u64,
    /// Of those, how many were inside the lobe's cone (weight kept).
    pub in_cone: u64,
    /// Output texels whose bounded cone held no input texel centre (their
    /// value is the unbounded sum, which tends to the nearest texel).
    pub empty_cones: u64,
    /// Output texels summed in `f64` relative to the nearest texel, because
    /// the lobe is so narrow next to the input's texels that `f32` weights
    /// could underflow, or because the cone was empty.
    pub f64_texels: u64,
}

impl Stats {
    fn plus(&self, other: &Stats) -> Stats {
        Stats {
            evaluated: self.evaluated + other.evaluated,
            in_cone: self.in_cone + other.in_cone,
            empty_cones: self.empty_cones + other.empty_cones,
            f64_texels: self.f64_texels + other.f64_texels,
        }
    }
}

/// Told how far a run has got; called from worker threads.
pub trait Progress: Sync {
    /// `rows` more output rows are done (of [`Grid::rows`]).
    fn advance(&self, rows: u64);
}

/// A [`Progress`] that ignores everything.
pub struct NoProgress;

impl Progress for NoProgress {
    fn advance(&self, _rows: u64) {}
}

/// A prefiltered map and what it cost.
#[derive(Clone, Debug)]
pub struct Filtered {
    /// The map, on the requested grid.
    pub map: EnvMap,
    /// Work counters.
    pub stats: Stats,
    /// The method that made the map (never [`Method::Auto`]).
    pub method: Method,
    /// Under [`Method::Auto`], why that method was chosen.
    pub why: Option<String>,
}

/// `input` filtered with `lobe` onto `grid`.
pub fn prefilter(
    input: &EnvMap,
    lobe: Lobe,
    grid: Grid,
    options: &Options,
    progress: &dyn Progress,
) -> Filtered {
    match options.method {
        Method::Accurate => {
            let source = accurate::Source::new(input);
            let (map, stats) = accurate::filter(&source, lobe, grid, options.bounds, progress);
            Filtered {
                map,
                stats,
                method: Method::Accurate,
                why: None,
            }
        }
        Method::Sh => Filtered {
            map: sh::filter(input, lobe, grid, &options.sh, progress),
            stats: Stats::default(),
            method: Method::Sh,
            why: None,
        },
        Method::Auto => {
            let threads = rayon::current_num_threads();
            let choice = choose(
                input.grid(),
                lobe,
                grid,
                options,
                options.max_error,
                threads,
            );
            let chosen = Options {
                method: choice.method,
                ..*options
            };
            Filtered {
                why: Some(choice.why),
                ..prefilter(input, lobe, grid, &chosen, progress)
            }
        }
        Method::Mipmap => mipmap::filter(input, lobe, grid, progress),
    }
}
