//! The ground floor's numerics: maths with no maps, no grids and no
//! files, used by the modules above (sphere, envmap, mesh, prefilter,
//! render).
//!
//! - [`exact`]: elementary functions (`sin_cos`, `atan2`, `exp2`, `ln`,
//!   `powf`, the sRGB curves) that give the same bits on every machine,
//!   for whatever must be byte-identical everywhere (the render, the
//!   mesh's normals and placement).
//! - [`fast`]: approximations with a stated error for inner loops
//!   (the pyramid's `atan2`).
//! - [`quadrature`]: the Gauss-Legendre rule and its error bound.
//!
//! # Rules
//! Nothing here imports another module of the crate: this is the bottom
//! of the house (`tests/layering` checks it). Every function is tested
//! here against results known on paper or against libm.

pub mod exact;
pub mod fast;
pub mod quadrature;
