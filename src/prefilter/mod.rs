//! Prefiltered environment maps: irradiance and Phong reflection maps.
//!
//! Every method has the one signature of [`prefilter`]: an input map, a
//! [`Lobe`], the output [`Grid`] and the method's [`Options`] give a map on
//! that grid, so the binary dispatches on the method and the tests compare
//! any method with the accurate one. [`Prepared`] runs several outputs of one
//! input, deriving what a method needs from the input only once.

mod accurate;
mod auto;
mod bounds;
mod dfg;
mod ggx;
mod lobe;
mod mipmap;
mod quadrature;
mod reduced;
mod sh;

pub use auto::{
    accurate_expected_seconds, choose, expected_sh_error, midpoint_error, plan, Choice, ShBands,
    ACCURATE_F64_RATE, ACCURATE_GGX_RATE, ACCURATE_RATE, ACCURATE_REAL_RATE, MIPMAP_MEASURED_WORST,
    SH_CUBE_PROJECT_RATE, SH_PROJECT_RATE, SH_RECONSTRUCT_RATE,
};
pub use dfg::{dfg, dfg_table, DfgTable, DFG_DEFAULT_SIZE, DFG_STATED_ERROR};
pub use ggx::lobe_integral as ggx_lobe_integral;
pub use lobe::Lobe;
pub use mipmap::{mipmap_level, prefilter_lobes_with_pyramid, prefilter_with_pyramid};
pub use reduced::{check_grid, check_is_coarser, lobe_width, ReducedLevel};
pub use sh::{
    babylon_harmonics, babylon_irradiance_json, babylon_json, babylon_polynomial,
    babylon_polynomial_from_harmonics, BABYLON_POLYNOMIAL_TERMS,
};
pub use sh::{
    filament_coefficients, filament_json, three_coefficients, three_json, unity_coefficients,
    unity_json, ShEngine,
};
pub use sh::{
    sh_project, sh_truncation_error, sh_truncation_errors, ParseShWindowError, ShCoefficients,
    ShOptions, ShWindow, DEFAULT_SH_BANDS, DEFAULT_SLOAN_GAMMA, WINDOW_MIN_TRUNCATION,
};

use crate::envmap::{EnvMap, Grid, Pyramid};
use std::fmt;
use std::sync::OnceLock;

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
    /// The accurate sums over the coarsest level of the input's pyramid
    /// whose error, measured against the accurate method on a check
    /// lattice, is within [`Options::max_error`] (`reduced.rs`); the
    /// accurate method itself where no level is.
    Reduced,
}

impl Method {
    /// The name the CLI and the manifest use.
    pub fn name(self) -> &'static str {
        match self {
            Method::Accurate => "accurate",
            Method::Sh => "sh",
            Method::Auto => "auto",
            Method::Mipmap => "mipmap",
            Method::Reduced => "reduced",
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
    /// The error target of [`Method::Auto`] and [`Method::Reduced`]:
    /// relative RMSE against the accurate method.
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

/// The library's progress callback (at its old path here): a run calls
/// [`Progress::advance`] with output rows done (of [`Grid::rows`]).
pub use crate::progress::{NoProgress, Progress};

/// A prefiltered map and what it cost.
#[derive(Clone, Debug)]
pub struct Filtered {
    /// The map, on the requested grid.
    pub map: EnvMap,
    /// Work counters.
    pub stats: Stats,
    /// The method that made the map (never [`Method::Auto`]).
    pub method: Method,
    /// Under [`Method::Auto`], why that method was chosen (with the
    /// reduced method's own note when it ran); under [`Method::Reduced`]
    /// the level and its check, or why it declined; for a delta lobe, so.
    pub why: Option<Why>,
    /// For an SH map, the settings it was made with: the options' under
    /// [`Method::Sh`]; under [`Method::Auto`] the output's own bands
    /// ([`ShBands::bands`], the fewest within the target) with the
    /// options' window.
    pub sh: Option<ShOptions>,
    /// For a reduced map, the level it was summed from and its check.
    pub reduced: Option<ReducedLevel>,
}

/// Why an output was made the way it was: the manifest's `why`, as the
/// parts it is made of; [`fmt::Display`] writes the manifest's words.
#[derive(Clone, Debug, PartialEq)]
pub enum Why {
    /// A delta lobe (GGX at roughness 0): the input resampled.
    Delta,
    /// The reduced method ran on `level`, measured within `max_error`.
    Reduced {
        /// The level and its check.
        level: ReducedLevel,
        /// The error target it was measured against.
        max_error: f64,
    },
    /// The reduced method declined, for this reason; accurate ran.
    Declined(String),
    /// Auto's reason for its choice, then the chosen method's own note.
    Auto {
        /// Auto's reason ([`Choice::why`]).
        reason: String,
        /// The chosen method's note, when it has one (reduced's).
        then: Option<Box<Why>>,
    },
}

impl fmt::Display for Why {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Why::Delta => f.write_str("roughness 0: a delta lobe, the input resampled"),
            Why::Reduced { level, max_error } => f.write_str(&level.note(*max_error)),
            Why::Declined(reason) => write!(f, "accurate: reduced declined, {reason}"),
            Why::Auto { reason, then: None } => f.write_str(reason),
            Why::Auto {
                reason,
                then: Some(own),
            } => write!(f, "{reason}; {own}"),
        }
    }
}

/// `input` filtered with `lobe` onto `grid`: one output through a fresh
/// [`Prepared`].
pub fn prefilter(
    input: &EnvMap,
    lobe: Lobe,
    grid: Grid,
    options: &Options,
    progress: &dyn Progress,
) -> Filtered {
    Prepared::new(input, options).filter(lobe, grid, progress)
}

/// An input made ready to be prefiltered with one set of [`Options`] into
/// several outputs: what a method derives from the input alone (the
/// accurate method's texel arrays, the SH projection, the mipmap pyramid,
/// the reduced method's sources of its levels)
/// is derived once, by the first output that needs it, and shared by the
/// others. The maps are the same as [`prefilter`]'s, bit for bit, for the
/// same method; under [`Method::Auto`] an SH output's map is
/// `sh_project(input, P).prefix(B)` filtered on `B` bands, where its
/// choice's [`ShBands`] give `P` (planned for all outputs together, see
/// [`Prepared::plan`]) and `B`.
pub struct Prepared<'a> {
    input: &'a EnvMap,
    options: Options,
    source: OnceLock<accurate::Source<'a>>,
    projection: OnceLock<ShCoefficients>,
    /// Auto's projection, on the bands its plan chose.
    auto_projection: OnceLock<ShCoefficients>,
    pyramid: OnceLock<Pyramid>,
    /// The reduced method's accurate sources of the pyramid's levels
    /// (level `j` at index `j - 1`), each made on first use.
    levels: OnceLock<Vec<OnceLock<accurate::Source<'static>>>>,
    /// Auto's choices for the outputs given to [`Prepared::plan`].
    plan: OnceLock<Vec<((Lobe, Grid), auto::Choice)>>,
}

impl<'a> Prepared<'a> {
    /// `input`, to be filtered with `options`; derives nothing yet.
    pub fn new(input: &'a EnvMap, options: &Options) -> Prepared<'a> {
        Prepared {
            input,
            options: *options,
            source: OnceLock::new(),
            projection: OnceLock::new(),
            auto_projection: OnceLock::new(),
            pyramid: OnceLock::new(),
            levels: OnceLock::new(),
            plan: OnceLock::new(),
        }
    }

    /// Under [`Method::Auto`], chooses the methods of all of `outputs` at
    /// once ([`auto::plan`]: the SH outputs share one projection, on the
    /// bands the plan chooses, or on the options' bands at no cost if
    /// [`Prepared::sh_projection`] was already made), for
    /// [`Prepared::filter`] to use when it is asked for one of them; an
    /// output not in the plan is chosen alone. Only the first plan counts;
    /// under the other methods it does nothing.
    pub fn plan(&self, outputs: &[(Lobe, Grid)]) {
        if self.options.method != Method::Auto {
            return;
        }
        let outputs: Vec<(Lobe, Grid)> = outputs
            .iter()
            .copied()
            .filter(|(lobe, _)| !lobe.is_delta())
            .collect();
        let choices = auto::plan(
            self.input.grid(),
            &outputs,
            &self.options,
            self.options.max_error,
            rayon::current_num_threads(),
            self.projection.get().is_some(),
        );
        let _ = self.plan.set(outputs.into_iter().zip(choices).collect());
    }

    /// The planned choice for `lobe` on `grid`, if there is one.
    fn planned(&self, lobe: Lobe, grid: Grid) -> Option<auto::Choice> {
        self.plan
            .get()?
            .iter()
            .find(|(output, _)| *output == (lobe, grid))
            .map(|(_, choice)| choice.clone())
    }

    /// The input.
    pub fn input(&self) -> &'a EnvMap {
        self.input
    }

    /// The input's SH projection on the options' bands (computed on first
    /// use, then shared with the SH outputs).
    pub fn sh_projection(&self) -> &ShCoefficients {
        self.projection
            .get_or_init(|| sh_project(self.input, self.options.sh.bands))
    }

    /// The input filtered with `lobe` onto `grid` by the options' method.
    ///
    /// A delta lobe (GGX at roughness 0) gives the input resampled onto
    /// `grid` (`envmap::resample`) whatever the method: the limit of
    /// every method's sum as the lobe narrows. Its [`Filtered::method`] is
    /// the options' method (accurate under auto) and `why` says so.
    pub fn filter(&self, lobe: Lobe, grid: Grid, progress: &dyn Progress) -> Filtered {
        let options = &self.options;
        if lobe.is_delta() {
            progress.advance(grid.rows() as u64);
            return Filtered {
                map: crate::envmap::resample(self.input, grid),
                stats: Stats::default(),
                method: match options.method {
                    Method::Auto => Method::Accurate,
                    method => method,
                },
                why: Some(Why::Delta),
                sh: None,
                reduced: None,
            };
        }
        match options.method {
            Method::Auto => {
                let choice = self.planned(lobe, grid).unwrap_or_else(|| {
                    choose(
                        self.input.grid(),
                        lobe,
                        grid,
                        options,
                        options.max_error,
                        rayon::current_num_threads(),
                    )
                });
                let filtered = match choice.sh {
                    Some(bands) => self.filter_auto_sh(lobe, grid, bands, progress),
                    None => self.filter_by(choice.method, lobe, grid, progress),
                };
                // The chosen method's own note (the reduced method's
                // measurement) follows auto's reason.
                Filtered {
                    why: Some(Why::Auto {
                        reason: choice.why,
                        then: filtered.why.map(Box::new),
                    }),
                    ..filtered
                }
            }
            method => self.filter_by(method, lobe, grid, progress),
        }
    }

    /// [`Prepared::filter`] by `method`, which is not [`Method::Auto`].
    fn filter_by(
        &self,
        method: Method,
        lobe: Lobe,
        grid: Grid,
        progress: &dyn Progress,
    ) -> Filtered {
        let (map, stats) = match method {
            Method::Accurate => {
                let source = self
                    .source
                    .get_or_init(|| accurate::Source::new(self.input));
                accurate::filter(source, lobe, grid, self.options.bounds, progress)
            }
            Method::Sh => {
                let map = sh::filter(self.sh_projection(), lobe, grid, &self.options.sh, progress);
                return Filtered {
                    map,
                    stats: Stats::default(),
                    method,
                    why: None,
                    sh: Some(self.options.sh),
                    reduced: None,
                };
            }
            Method::Mipmap => {
                let pyramid = self.pyramid.get_or_init(|| Pyramid::new(self.input));
                return prefilter_with_pyramid(pyramid, lobe, grid, progress);
            }
            Method::Reduced => return self.filter_reduced(lobe, grid, progress),
            Method::Auto => unreachable!("auto has chosen a method"),
        };
        Filtered {
            map,
            stats,
            method,
            why: None,
            sh: None,
            reduced: None,
        }
    }

    /// The reduced method ([`reduced::filter`]) on the pyramid's levels,
    /// or the accurate method where it declines (its `why` says why).
    fn filter_reduced(&self, lobe: Lobe, grid: Grid, progress: &dyn Progress) -> Filtered {
        let pyramid = self.pyramid.get_or_init(|| Pyramid::new(self.input));
        let levels = self.levels.get_or_init(|| {
            (1..pyramid.level_count())
                .map(|_| OnceLock::new())
                .collect()
        });
        let level =
            |j: usize| levels[j - 1].get_or_init(|| accurate::Source::owned(pyramid.level(j)));
        let full = self
            .source
            .get_or_init(|| accurate::Source::new(self.input));
        let max_error = self.options.max_error;
        let outcome = reduced::filter(
            full,
            level,
            pyramid.level_count(),
            lobe,
            grid,
            self.options.bounds,
            max_error,
            progress,
        );
        match outcome {
            reduced::Outcome::Reduced(map, stats, level) => Filtered {
                map,
                stats,
                method: Method::Reduced,
                why: Some(Why::Reduced { level, max_error }),
                sh: None,
                reduced: Some(level),
            },
            reduced::Outcome::Declined(reason) => Filtered {
                why: Some(Why::Declined(reason)),
                ..self.filter_by(Method::Accurate, lobe, grid, progress)
            },
        }
    }

    /// Auto's SH for `lobe` on `grid`: the projection on
    /// `bands.projection` bands (the options' own if that is the one
    /// already made, else auto's, made on first use; an output chosen
    /// outside the plan for another count gets its own), filtered on its
    /// first `bands.bands`.
    fn filter_auto_sh(
        &self,
        lobe: Lobe,
        grid: Grid,
        bands: ShBands,
        progress: &dyn Progress,
    ) -> Filtered {
        let on_count = |p: &ShCoefficients| p.bands == bands.projection;
        let own;
        let projection = match self.projection.get().filter(|p| on_count(p)) {
            Some(p) => p,
            None => {
                let p = self
                    .auto_projection
                    .get_or_init(|| sh_project(self.input, bands.projection));
                if on_count(p) {
                    p
                } else {
                    own = sh_project(self.input, bands.projection);
                    &own
                }
            }
        };
        let sh = ShOptions {
            bands: bands.bands,
            ..self.options.sh
        };
        Filtered {
            map: sh::filter(&projection.prefix(bands.bands), lobe, grid, &sh, progress),
            stats: Stats::default(),
            method: Method::Sh,
            why: None,
            sh: Some(sh),
            reduced: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prepared_outputs_equal_separate_runs_bit_for_bit() {
        // Several outputs through one Prepared (sharing its texel arrays,
        // projection or pyramid) against each method's own entry point on
        // state derived afresh, for every method; auto with a target that
        // sends the lobes to different methods.
        let input = EnvMap::from_fn(Grid::equirect(16), |d| {
            let sun = d.dot(glam::DVec3::new(0.6, 0.8, 0.0)).max(0.0).powi(40);
            [(0.2 + 50.0 * sun) as f32, (0.3 + d.y.abs()) as f32, 0.1]
        });
        let lobes = [
            Lobe::Irradiance,
            Lobe::Phong { shininess: 10.0 },
            Lobe::Phong { shininess: 2000.0 },
        ];
        for method in [
            Method::Accurate,
            Method::Sh,
            Method::Mipmap,
            Method::Reduced,
            Method::Auto,
        ] {
            let options = Options {
                method,
                sh: ShOptions {
                    bands: 9,
                    ..ShOptions::default()
                },
                // 9 bands and 32 x 16 texels: SH's expected error is 2.2 %
                // for irradiance, 3.7 % at s = 10 (truncation and the
                // midpoint term) and far more at s = 2000.
                max_error: 0.05,
                ..Options::default()
            };
            let prepared = Prepared::new(&input, &options);
            // Each method's own entry point, on state derived afresh; auto's
            // SH on the projection and bands it chose.
            let alone = |filtered: &Filtered, lobe: Lobe, grid: Grid| -> (EnvMap, Stats) {
                match filtered.method {
                    Method::Accurate => {
                        let source = accurate::Source::new(&input);
                        accurate::filter(&source, lobe, grid, options.bounds, &NoProgress)
                    }
                    Method::Sh => {
                        let (projection, sh) = match method {
                            Method::Auto => {
                                let threads = rayon::current_num_threads();
                                let choice =
                                    choose(input.grid(), lobe, grid, &options, 0.05, threads);
                                let bands = choice.sh.expect("sh has bands");
                                let sh = ShOptions {
                                    bands: bands.bands,
                                    ..options.sh
                                };
                                let p = sh_project(&input, bands.projection).prefix(bands.bands);
                                (p, sh)
                            }
                            _ => (sh_project(&input, options.sh.bands), options.sh),
                        };
                        assert_eq!(filtered.sh, Some(sh));
                        let map = sh::filter(&projection, lobe, grid, &sh, &NoProgress);
                        (map, Stats::default())
                    }
                    Method::Mipmap => {
                        let pyramid = Pyramid::new(&input);
                        let f = prefilter_with_pyramid(&pyramid, lobe, grid, &NoProgress);
                        (f.map, f.stats)
                    }
                    Method::Reduced => {
                        let level = filtered.reduced.expect("a reduced map names its level");
                        let map = Pyramid::new(&input).level(level.level);
                        let source = accurate::Source::owned(map);
                        accurate::filter(&source, lobe, grid, options.bounds, &NoProgress)
                    }
                    Method::Auto => unreachable!("auto names another method"),
                }
            };
            let mut methods = Vec::new();
            for grid in [Grid::Cube { size: 4 }, Grid::equirect(6)] {
                for lobe in lobes {
                    let shared = prepared.filter(lobe, grid, &NoProgress);
                    let (map, stats) = alone(&shared, lobe, grid);
                    assert_eq!(shared.map, map, "{method:?} {lobe:?} {grid:?}");
                    assert_eq!(shared.stats, stats);
                    if method == Method::Auto {
                        let threads = rayon::current_num_threads();
                        let choice = choose(input.grid(), lobe, grid, &options, 0.05, threads);
                        assert_eq!(
                            (shared.method, shared.why.map(|w| w.to_string())),
                            (choice.method, Some(choice.why))
                        );
                    } else if method == Method::Reduced {
                        // Reduced, or accurate where it declined; either
                        // way with its note.
                        assert!(matches!(shared.method, Method::Reduced | Method::Accurate));
                        assert!(shared.why.is_some());
                    } else {
                        assert_eq!((shared.method, shared.why), (method, None));
                    }
                    methods.push(shared.method);
                }
            }
            if method == Method::Auto {
                assert!(methods.contains(&Method::Sh) && methods.contains(&Method::Accurate));
            }
        }
        let sh = Options {
            method: Method::Sh,
            ..Options::default()
        };
        let prepared = Prepared::new(&input, &sh);
        assert_eq!(
            prepared.sh_projection(),
            &sh_project(&input, DEFAULT_SH_BANDS)
        );
    }

    #[test]
    fn planned_sh_outputs_share_one_projection_on_the_plans_bands() {
        // A plan sends outputs to SH on different band counts; they all
        // read one projection on the plan's count, each its own prefix.
        let input = EnvMap::from_fn(Grid::equirect(32), |d| {
            let sun = d.dot(glam::DVec3::new(0.6, 0.8, 0.0)).max(0.0).powi(40);
            [(0.2 + 50.0 * sun) as f32, (0.3 + d.y.abs()) as f32, 0.1]
        });
        let options = Options {
            method: Method::Auto,
            sh: ShOptions {
                bands: 20,
                ..ShOptions::default()
            },
            max_error: 0.05,
            ..Options::default()
        };
        let outputs = [
            (Lobe::Irradiance, Grid::equirect(64)),
            (Lobe::Phong { shininess: 30.0 }, Grid::Cube { size: 48 }),
        ];
        let prepared = Prepared::new(&input, &options);
        prepared.plan(&outputs);
        let filtered: Vec<Filtered> = outputs
            .iter()
            .map(|&(lobe, grid)| prepared.filter(lobe, grid, &NoProgress))
            .collect();
        let bands: Vec<usize> = filtered.iter().map(|f| f.sh.unwrap().bands).collect();
        assert!(bands[0] < bands[1] && bands[1] < 20, "{bands:?}");
        let projection = prepared.auto_projection.get().expect("auto projected");
        assert_eq!(projection.bands, bands[1]);
        assert!(prepared.projection.get().is_none());
        for (f, &(lobe, grid)) in filtered.iter().zip(&outputs) {
            assert_eq!(f.method, Method::Sh);
            let sh = f.sh.unwrap();
            let own = sh_project(&input, projection.bands).prefix(sh.bands);
            assert_eq!(f.map, sh::filter(&own, lobe, grid, &sh, &NoProgress));
            let why = f.why.as_ref().unwrap().to_string();
            assert!(
                why.starts_with(&format!("sh ({} bands)", sh.bands)),
                "{why}"
            );
            assert!(
                why.contains(&format!("a projection on {} bands", bands[1])),
                "{why}"
            );
        }
        // They read that one projection and make no other: given another
        // map's projection on those bands, a fresh Prepared filters that
        // map instead.
        let other = EnvMap::from_fn(input.grid(), |d| {
            [(1.0 + d.x) as f32, 0.5, (2.0 - d.z) as f32]
        });
        let seeded = Prepared::new(&input, &options);
        seeded.plan(&outputs);
        let planted = sh_project(&other, projection.bands);
        assert!(seeded.auto_projection.set(planted.clone()).is_ok());
        for (f, &(lobe, grid)) in filtered.iter().zip(&outputs) {
            let sh = f.sh.unwrap();
            let got = seeded.filter(lobe, grid, &NoProgress).map;
            let want = sh::filter(&planted.prefix(sh.bands), lobe, grid, &sh, &NoProgress);
            assert_eq!(got, want, "{lobe:?}");
            assert_ne!(got, f.map);
        }
    }
}
