//! How right the numbers of everything but the prefilter's methods are,
//! one file (or folder) per part of the library: the sphere's geometry,
//! compare's metrics, render's picture, capture's calibration, merge and
//! refinement; each against results derived on paper or by an independent
//! implementation. The methods have `methods/`.

mod capture;
mod metrics;
mod render;
mod sphere;
mod sun;
