//! How right each prefilter method is, one file per method: against the
//! slow `f64` twin, results derived on paper, white furnaces, and the other
//! methods on real probes (THEORY sections 4 and 5, docs/GGX.md). The GGX
//! lobe, across the methods, has a folder of its own.

mod accurate;
mod auto;
pub(crate) mod ggx;
pub(crate) mod mipmap;
mod reduced;
pub(crate) mod sh;
