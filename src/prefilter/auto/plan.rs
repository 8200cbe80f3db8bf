//! Auto's plan for the outputs of one run, and the `why` line each gets.
//!
//! Rules:
//!
//! - Every output is first estimated on its own ([`Estimate`]: accurate's
//!   and reduced's seconds, SH's fewest bands within the target and their
//!   reconstruction). Then every projection size `P` is priced as a whole
//!   run ([`Planner::run_with`]): the projection plus, per output, the
//!   faster of the direct method and (when `P` holds its bands) SH. The
//!   cheapest run wins, ties to fewer bands, and only if it beats the run
//!   without any projection ([`Planner::best_run`]).
//! - The `why` lines are part of the manifest: their wording and their
//!   numbers (two significant digits, [`expected_time`]) are fixed by the
//!   tests and the output hashes.

use super::cost::{
    accurate_seconds, fewest_bands, projection_thread_seconds, reduced_estimate, ReducedEstimate,
    MIPMAP_MEASURED_WORST, SH_RECONSTRUCT_RATE,
};
use super::{Choice, ShBands};
use crate::envmap::Grid;
use crate::prefilter::{Lobe, Method, Options};

/// See [`super::plan`].
pub(super) fn plan(
    input: Grid,
    outputs: &[(Lobe, Grid)],
    options: &Options,
    max_error: f64,
    threads: usize,
    projection_made: bool,
) -> Vec<Choice> {
    if max_error >= MIPMAP_MEASURED_WORST {
        return all_mipmap(outputs.len(), max_error);
    }
    let planner = Planner::new(input, outputs, options, max_error, threads, projection_made);
    let chosen = planner.best_run();
    planner
        .estimates
        .iter()
        .map(|e| planner.choice(e, chosen))
        .collect()
}

/// `x` as a percentage with three decimals, as the `why` lines print it.
fn percent(x: f64) -> String {
    format!("{:.3} %", 100.0 * x)
}

/// Every output on the mipmap method: the target allows its worst error.
fn all_mipmap(outputs: usize, max_error: f64) -> Vec<Choice> {
    let why = format!(
        "mipmap: the target {} allows its worst measured error {}",
        percent(max_error),
        percent(MIPMAP_MEASURED_WORST)
    );
    (0..outputs)
        .map(|_| Choice {
            method: Method::Mipmap,
            why: why.clone(),
            sh: None,
        })
        .collect()
}

/// One output's expected seconds (on the run's threads) and SH's bands.
struct Estimate {
    accurate_s: f64,
    /// The reduced method, where it is expected faster than accurate.
    reduced: Option<ReducedEstimate>,
    /// The fewest bands within the target ([`fewest_bands`]).
    bands: Option<usize>,
    /// SH's expected error on those bands (on `options.sh.bands` if none).
    sh_error: f64,
    /// SH's reconstruction on those bands.
    reconstruct_s: f64,
}

impl Estimate {
    /// The estimate for `lobe` on `output` from `input` on `threads`.
    fn new(
        input: Grid,
        (lobe, output): (Lobe, Grid),
        options: &Options,
        max_error: f64,
        threads: f64,
    ) -> Estimate {
        let (bands, sh_error) = fewest_bands(lobe, input, &options.sh, max_error);
        let coefficients = bands.map_or(0, |b| b * b) as f64;
        let accurate_s = accurate_seconds(input, lobe, output, options.bounds) / threads;
        let reduced = reduced_estimate(input, lobe, output, options.bounds, max_error)
            .map(|r| ReducedEstimate {
                seconds: r.seconds / threads,
                ..r
            })
            .filter(|r| r.seconds < accurate_s);
        Estimate {
            accurate_s,
            reduced,
            bands,
            sh_error,
            reconstruct_s: output.len() as f64 * coefficients / (SH_RECONSTRUCT_RATE * threads),
        }
    }

    /// The expected seconds without SH: the faster of accurate and
    /// reduced.
    fn direct_s(&self) -> f64 {
        self.reduced.map_or(self.accurate_s, |r| r.seconds)
    }

    /// The method [`Estimate::direct_s`] is of.
    fn direct_name(&self) -> &'static str {
        if self.reduced.is_some() {
            "reduced"
        } else {
            "accurate"
        }
    }

    /// Whether the output goes to SH when the projection has `bands`
    /// bands: they hold it within the target and its reconstruction is
    /// faster than accurate (or reduced).
    fn takes_sh(&self, bands: usize) -> bool {
        self.bands.is_some_and(|b| b <= bands) && self.reconstruct_s < self.direct_s()
    }
}

/// A run with its projection on `bands` bands, every output on the faster
/// of accurate and SH.
#[derive(Clone, Copy)]
struct Assignment {
    bands: usize,
    projection_s: f64,
    /// Expected seconds of the whole run.
    total_s: f64,
    /// Outputs on SH.
    taken: usize,
    /// What they save against accurate, the projection not counted.
    saved_s: f64,
}

/// What the plan of one run knows: its input, the bands it may project
/// on, and every output's [`Estimate`].
struct Planner {
    input: Grid,
    /// `options.sh.bands`, the most a projection may have.
    most: usize,
    max_error: f64,
    threads: f64,
    projection_made: bool,
    estimates: Vec<Estimate>,
}

impl Planner {
    fn new(
        input: Grid,
        outputs: &[(Lobe, Grid)],
        options: &Options,
        max_error: f64,
        threads: usize,
        projection_made: bool,
    ) -> Planner {
        let threads = threads.max(1) as f64;
        Planner {
            input,
            most: options.sh.bands,
            max_error,
            threads,
            projection_made,
            estimates: outputs
                .iter()
                .map(|&output| Estimate::new(input, output, options, max_error, threads))
                .collect(),
        }
    }

    /// The expected seconds of a projection on `bands` bands: nothing if
    /// the run makes one anyway.
    fn projection_s(&self, bands: usize) -> f64 {
        if self.projection_made {
            return 0.0;
        }
        projection_thread_seconds(self.input, bands) / self.threads
    }

    /// The run with a projection on `bands` bands.
    fn run_with(&self, bands: usize) -> Assignment {
        let mut run = Assignment {
            bands,
            projection_s: self.projection_s(bands),
            total_s: 0.0,
            taken: 0,
            saved_s: 0.0,
        };
        for e in &self.estimates {
            if e.takes_sh(bands) {
                run.taken += 1;
                run.saved_s += e.direct_s() - e.reconstruct_s;
                run.total_s += e.reconstruct_s;
            } else {
                run.total_s += e.direct_s();
            }
        }
        run.total_s += run.projection_s;
        run
    }

    /// The fastest run whose projection has at least `least` bands and
    /// serves some output (ascending, so ties keep the fewer bands): on
    /// `options.sh.bands` alone when the run makes its projection anyway.
    fn best_from(&self, least: usize) -> Option<Assignment> {
        let candidates = if self.projection_made {
            self.most..=self.most
        } else {
            1..=self.most
        };
        candidates
            .filter(|&bands| bands >= least)
            .map(|bands| self.run_with(bands))
            .filter(|run| run.taken > 0)
            .fold(None, |best: Option<Assignment>, run| match best {
                Some(b) if b.total_s <= run.total_s => Some(b),
                _ => Some(run),
            })
    }

    /// The run the plan takes: the fastest with a projection, if it beats
    /// every output on its direct method.
    fn best_run(&self) -> Option<Assignment> {
        let all_direct_s: f64 = self.estimates.iter().map(|e| e.direct_s()).sum();
        self.best_from(1).filter(|run| run.total_s < all_direct_s)
    }

    /// How a `why` names the run's projection.
    fn projection_text(&self, run: &Assignment) -> String {
        if self.projection_made {
            format!("the run's own projection ({} bands)", self.most)
        } else if run.taken > 1 {
            format!(
                "a projection on {} bands of {} shared by {} outputs",
                run.bands,
                expected_time(run.projection_s),
                run.taken
            )
        } else {
            format!(
                "a projection on {} bands of {}",
                run.bands,
                expected_time(run.projection_s)
            )
        }
    }

    /// The choice for the output `e` under the run `chosen`.
    fn choice(&self, e: &Estimate, chosen: Option<Assignment>) -> Choice {
        let Some(bands) = e.bands else {
            return self.direct(
                e,
                format!(
                    "sh ({} bands) could be off by {} > {}",
                    self.most,
                    percent(e.sh_error),
                    percent(self.max_error)
                ),
            );
        };
        match chosen {
            Some(run) if e.takes_sh(run.bands) => Choice {
                method: Method::Sh,
                why: format!(
                    "sh ({bands} bands): worst-case error {} <= {}, expected {} and {} against {} {}",
                    percent(e.sh_error),
                    percent(self.max_error),
                    expected_time(e.reconstruct_s),
                    self.projection_text(&run),
                    expected_time(e.direct_s()),
                    e.direct_name()
                ),
                sh: Some(ShBands {
                    bands,
                    projection: run.bands,
                }),
            },
            _ if e.reconstruct_s >= e.direct_s() => {
                // The projection counts unless the plan's serves it.
                let projection = match chosen {
                    Some(run) if run.bands >= bands => 0.0,
                    _ => self.projection_s(bands),
                };
                self.direct(
                    e,
                    format!(
                        "expected {}, faster than sh's {} on {bands} bands",
                        expected_time(e.direct_s()),
                        expected_time(e.reconstruct_s + projection)
                    ),
                )
            }
            _ => self.direct(e, self.why_not_sh(e, bands, chosen)),
        }
    }

    /// Why an output that SH would serve faster on `bands` bands is not on
    /// SH: the best run that projects on `bands` or more is slower.
    fn why_not_sh(&self, e: &Estimate, bands: usize, chosen: Option<Assignment>) -> String {
        let alternative = self.best_from(bands).expect("this output takes sh there");
        match chosen {
            None => format!(
                "expected {}; sh ({bands} bands) would save {} on {} output(s), less than {}",
                expected_time(e.direct_s()),
                expected_time(alternative.saved_s),
                alternative.taken,
                self.projection_text(&alternative)
            ),
            Some(run) => format!(
                "expected {}; sh needs {bands} bands, and projecting {} instead of {} would add {} to the run",
                expected_time(e.direct_s()),
                alternative.bands,
                run.bands,
                expected_time(alternative.total_s - run.total_s)
            ),
        }
    }

    /// Not SH: the faster of accurate and reduced, `why` saying why not
    /// SH after the method's name.
    fn direct(&self, e: &Estimate, why: String) -> Choice {
        match e.reduced {
            Some(r) => Choice {
                method: Method::Reduced,
                why: format!(
                    "reduced: expected {} against accurate's {} (level {} predicted {} <= {}); {why}",
                    expected_time(r.seconds),
                    expected_time(e.accurate_s),
                    r.level,
                    percent(r.error),
                    percent(self.max_error)
                ),
                sh: None,
            },
            None => Choice {
                method: Method::Accurate,
                why: format!("accurate: {why}"),
                sh: None,
            },
        }
    }
}

/// An expected time for a `why`: two significant digits, in ms below
/// 0.1 s. Two times then print alike only when they agree to two digits;
/// a fixed two decimals showed 31 ms and 34 ms both as "0.03 s".
pub(super) fn expected_time(seconds: f64) -> String {
    if two_digits(seconds) < 0.1 {
        format!("{} ms", two_digits_text(seconds * 1e3))
    } else {
        format!("{} s", two_digits_text(seconds))
    }
}

/// `x` rounded to two significant digits.
fn two_digits(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let scale = 10f64.powi(1 - x.log10().floor() as i32);
    (x * scale).round() / scale
}

/// `x` to two significant digits, with the decimals that takes (`0.031`,
/// `3.1`, `31`, `310`).
fn two_digits_text(x: f64) -> String {
    let rounded = two_digits(x);
    if !(rounded.is_finite() && rounded > 0.0) {
        return format!("{rounded}");
    }
    // From the rounded value: 99.6 rounds to 100, which needs no decimal.
    let decimals = (1 - rounded.log10().floor() as i32).max(0) as usize;
    format!("{rounded:.decimals$}")
}
