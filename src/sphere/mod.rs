//! Directions on the unit sphere and the two texel grids of CONVENTIONS.md
//! sections 1-3: pure math, no pixels and no files.
//!
//! The world is right-handed with **+Y up**. Every grid here maps a texel to
//! the direction through its centre, maps a direction back to continuous
//! texel coordinates, and gives each texel its *exact* solid angle (in
//! steradians), so that image-wide sums over a grid are integrals over the
//! sphere with no midpoint-rule error.
//!
//! [`sh`] is the real spherical-harmonic basis: index, sign convention,
//! recurrences (a public module, so that its documentation of the sign
//! convention is part of the API).
//!
//! [`equirect_exact`] is the equirect grid again with the machine-independent
//! trigonometry of [`crate::numeric::exact`], for the renderer.

mod cube;
mod equirect;
pub mod sh;

pub(crate) use cube::texel_centre;
pub use cube::{cube_texel_solid_angle, face_texel_dir, Face, FaceCoord};
pub use equirect::exact as equirect_exact;
pub use equirect::{
    equirect_dir_to_uv, equirect_row_solid_angle, equirect_texel_dir, equirect_uv_to_dir,
};
