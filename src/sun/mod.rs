//! The sun as a light (issue 25): found in a map, measured, taken out of
//! it, and handed to engines and the renderer as one directional light of
//! its true energy and size.
//!
//! - [`find`]: the sun's region; [`fill`]: the region filled and the
//!   light measured; [`export`]: the light for glTF and three.js.
//! - The light itself, [`Sun`], is `sun.json`'s record
//!   ([`crate::io::sun`]).

pub mod export;
pub mod fill;
pub mod find;

pub use crate::io::sun::{luminance, Sun, LUMINANCE, SUN_FILE};
