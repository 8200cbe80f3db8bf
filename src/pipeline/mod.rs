//! The library side of each tool: a typed job, files in, files out.
//!
//! A binary parses and range-checks its arguments, builds one of these
//! jobs and runs it; everything a tool does besides showing progress and
//! mapping errors to exit codes lives here, so it can be tested without a
//! process.

mod capture;
mod compare;
mod prefilter;
mod render_job;
mod report;
mod roughness_ladder;
mod staging;
mod values;

pub use capture::{
    load_capture, load_capture_with, read_response_file, run_calibrate, run_merge, run_simulate,
    CalibrateJob, CaptureJobError, LoadedCapture, MergeJob, MergeOutcome, Refine, ResponseSource,
    SimulateJob, TimeOffset, COVERAGE_SATURATED, COVERAGE_SEEN, COVERAGE_UNSEEN,
};
pub use compare::{
    check_gates, compare_dirs, compare_files, merge_study, replot, run_study, CompareError,
    Exceeded, Gates, MergeError, Merged, StudyJob,
};
pub use prefilter::{
    chain_order, check_lobe_lists, run_prefilter, BrdfLut, ChainLadder, ChainRequest, Gloss,
    InvalidJob, JobError, LobeKind, LobeParam, MipChain, PrefilterJob, PrefilterRequest,
    Reflections, Texels, Typed, TypedError, DEFAULT_CHAIN_SIZE, DEFAULT_GLOSS, DEFAULT_ROUGHNESS,
    DEFAULT_SHININESS,
};
pub use render_job::{
    rgb, run_render, MapSource, MapUsed, RenderError, RenderJob, RenderSummary, SunChoice, SunUsed,
};
pub use report::JobReport;
pub use roughness_ladder::{
    babylon_lod_roughness, gltf_lod_scale, ParseLadderError, RoughnessLadder,
};

/// The count of NaN or infinite texels of `map` and where the first one is
/// (`column 3, row 7`), or `None` when every texel is finite: what every
/// job refuses before it filters.
fn non_finite(map: &crate::envmap::EnvMap) -> Option<(usize, String)> {
    let found = crate::envmap::check_radiance(map);
    found.first_non_finite.map(|first| {
        (
            found.non_finite,
            crate::envmap::describe_texel(map.grid(), first),
        )
    })
}

/// `n` texels in words, with the verb that agrees: `texels(1, ["is",
/// "are"])` is "1 texel is", `texels(3, ["has", "have"])` "3 texels have";
/// empty verbs give "1 texel", "3 texels".
fn texels(n: usize, [one, many]: [&str; 2]) -> String {
    let (noun, verb) = if n == 1 {
        ("texel", one)
    } else {
        ("texels", many)
    };
    format!("{n} {noun} {verb}").trim_end().to_string()
}

#[cfg(test)]
mod tests {
    #[test]
    fn texel_counts_agree_with_their_verbs() {
        assert_eq!(super::texels(1, ["is", "are"]), "1 texel is");
        assert_eq!(super::texels(0, ["is", "are"]), "0 texels are");
        assert_eq!(super::texels(3, ["has", "have"]), "3 texels have");
        assert_eq!(super::texels(1, ["", ""]), "1 texel");
    }
}
