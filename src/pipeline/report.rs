//! What a running job tells its caller: progress, stages and warnings.

use crate::prefilter::Progress;

/// What a running job tells its caller; called from worker threads.
pub trait JobReport: Progress {
    /// An output of `rows` rows starts.
    fn output_started(&self, name: &str, rows: u64);
    /// A stage of `total` steps counted in `unit` (`frames`) starts; it
    /// ends with [`JobReport::output_finished`] as an output does. By
    /// default it is shown as an output of that many rows.
    fn stage_started(&self, name: &str, total: u64, unit: &'static str) {
        let _ = unit;
        self.output_started(name, total);
    }
    /// The output started last is done.
    fn output_finished(&self);
    /// A warning worth a line on stderr.
    fn warn(&self, message: &str);
}
