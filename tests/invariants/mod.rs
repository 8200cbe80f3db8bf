//! Properties every tool keeps, one file per property: output bytes that
//! do not depend on the thread count (CONVENTIONS section 8), and output
//! folders that change all at once or not at all.

mod all_or_nothing;
mod determinism;
