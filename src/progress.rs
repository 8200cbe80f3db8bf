//! The one progress callback of the library's long runs: a prefilter
//! run's output rows, a render's stages, the DFG table's rows.
//!
//! ```text
//!   stage("shadow", 480)  advance(16) advance(16) ... finish()
//!   stage("ao", 1024)     advance(1) ...            finish()
//! ```
//!
//! # Rules
//! - The library only calls it; what it shows (bars, lines, nothing) is
//!   the binaries' business (`indicatif` lives only there).
//! - It is called from worker threads, hence `Sync`, and in no fixed
//!   order across threads: an implementation sums what it is told and
//!   never feeds anything back into a result.
//! - A run that has one stage, known to its caller (a prefilter output of
//!   `Grid::rows` rows, a DFG table), only
//!   calls [`Progress::advance`]; the renderer announces each stage with
//!   [`Progress::stage`] and closes it with [`Progress::finish`], which
//!   do nothing unless implemented.

/// Told how far a run has got; called from worker threads.
pub trait Progress: Sync {
    /// A stage of `total` steps starts. Not called by runs of one stage.
    fn stage(&self, _name: &str, _total: u64) {}
    /// `steps` more are done: output rows for a prefilter run, the
    /// stage's own steps for a render.
    fn advance(&self, steps: u64);
    /// The stage started last is over. Not called by runs of one stage.
    fn finish(&self) {}
}

/// A [`Progress`] that ignores everything.
pub struct NoProgress;

impl Progress for NoProgress {
    fn advance(&self, _steps: u64) {}
}
