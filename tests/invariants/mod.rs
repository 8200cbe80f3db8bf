//! Properties every tool keeps, one file per property: output bytes that
//! do not depend on the thread count (CONVENTIONS section 8), output
//! folders that change all at once or not at all, and a library whose
//! modules only ever refer to the floors below them.

mod all_or_nothing;
mod determinism;
mod layering;
mod simd_levels;
