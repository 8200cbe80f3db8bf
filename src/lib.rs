//! lightprobe: image-based lighting from real-world light.
//!
//! The library is the product; the binaries in `src/bin/` only parse
//! arguments, call it, show progress and map errors to exit codes.
//!
//! - [`numeric`]: the ground floor's maths: bit-exact elementary functions,
//!   fast approximations, Gauss-Legendre quadrature.
//! - [`progress`]: the one progress callback of long runs.
//! - [`sphere`]: directions, the equirect and cube grids, exact solid angles.
//! - [`envmap`]: the linear-RGB map types, bilinear lookups, resampling.
//! - [`io`]: reading and writing maps (`.hdr`, `.exr`, `.png`, `.jpg`),
//!   layouts on disk, atomic writes, the prefilter manifest.
//! - [`prefilter`]: irradiance and Phong reflection maps.
//! - [`capture`]: phone frames and an IMU log to an HDR map; the capture
//!   simulator.
//! - [`compare`]: solid-angle weighted errors of one map against another.
//! - [`mesh`]: triangle meshes from OBJ, PLY and glTF files, welded, with
//!   smooth normals, placed in the world.
//! - [`render`]: a software rasteriser that lights a mesh with the maps
//!   and composites it, with its shadow, into a photograph.
//! - [`simd`]: the instruction-set level the vector kernels run at,
//!   detected once (`LIGHTPROBE_SIMD` forces one); no level changes a byte.
//! - [`pipeline`]: each tool's job from a typed configuration, files in,
//!   files out; the binaries only parse arguments and show progress.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod capture;
pub mod compare;
pub mod envmap;
pub mod io;
pub mod mesh;
pub mod numeric;
pub mod pipeline;
pub mod prefilter;
pub mod progress;
pub mod render;
pub mod simd;
pub mod sphere;
pub mod sun;
