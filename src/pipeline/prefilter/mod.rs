//! The `prefilter` tool's job: a probe in; irradiance and reflection maps,
//! their manifest and the side files out, all or nothing.
//!
//! - [`job`]: the job, in types that hold only valid runs;
//! - [`validate`]: loose settings ([`PrefilterRequest`]) to a job, or the
//!   first rule they break ([`InvalidJob`]);
//! - [`run`]: reading, checking and filtering, then the commit;
//! - `outputs`, `files`, `manifest`: each output and its entry, the files
//!   read and written, the manifest;
//! - `sun`: `--sun auto`'s light taken out and its files;
//! - `gltf`: `--gltf-ibl`'s document and face images.

mod files;
mod gltf;
mod job;
mod manifest;
mod outputs;
mod run;
mod sun;
mod validate;

pub use job::{
    BrdfLut, ChainLadder, Gloss, LobeKind, LobeParam, MipChain, PrefilterJob, Reflections, Texels,
    Typed, TypedError, DEFAULT_CHAIN_SIZE, DEFAULT_GLOSS, DEFAULT_ROUGHNESS, DEFAULT_SHININESS,
};
pub use run::{run_prefilter, JobError};
pub use validate::{chain_order, check_lobe_lists, ChainRequest, InvalidJob, PrefilterRequest};
