//! The inverse response recovered from a capture itself: pixels of
//! differently exposed frames that land on the same direction once
//! placed are Debevec-Malik observations of one scene point.
//!
//! Rules:
//! - Scene points are the texel centres of a coarse equirect grid of
//!   [`SAMPLE_GRID_HEIGHT`] rows (deterministic). Each frame that sees a
//!   point contributes the code of the pixel nearest to where it lands,
//!   but only if the pixel's 3 x 3 neighbourhood is flat (every channel
//!   within [`FLAT_CODES`] codes): near an edge a small placement error
//!   would pair different scene points.
//! - A point counts when at least two of its observations differ in
//!   exposure by more than a third of a stop; everything else adds no
//!   information about the curve's shape.

use super::camera::Camera;
use super::merge::{locate, Placed};
use super::response::{solve_debevec_malik, InverseResponse, Observation};
use crate::sphere::equirect_texel_dir;

/// Rows of the grid of scene points (columns: twice as many).
pub const SAMPLE_GRID_HEIGHT: usize = 96;
/// Largest code spread in a pixel's 3 x 3 neighbourhood for it to be used.
pub const FLAT_CODES: u8 = 6;
/// Smallest exposure ratio (ln) between two observations of a point.
const MIN_LN_RATIO: f64 = 0.23;

/// What recovery found.
#[derive(Clone, Debug)]
pub struct Recovered {
    /// The response.
    pub response: InverseResponse,
    /// Rows made monotone per channel.
    pub monotone_fixes: [usize; 3],
    /// Scene points used.
    pub samples: usize,
}

fn flat(frame: &super::Frame, x: usize, y: usize) -> bool {
    if x == 0 || y == 0 || x + 1 >= frame.width || y + 1 >= frame.height {
        return false;
    }
    let mut lo = [255u8; 3];
    let mut hi = [0u8; 3];
    for yy in y - 1..=y + 1 {
        for xx in x - 1..=x + 1 {
            let p = frame.pixel(xx, yy);
            for c in 0..3 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
    }
    (0..3).all(|c| hi[c] - lo[c] <= FLAT_CODES)
}

/// Recovers the response from placed frames, or `None` when no scene
/// point is seen at two exposures.
pub fn recover_response(frames: &[Placed<'_>], camera: &Camera, lambda: f64) -> Option<Recovered> {
    let (w, h) = (2 * SAMPLE_GRID_HEIGHT, SAMPLE_GRID_HEIGHT);
    let inv: Vec<_> = frames.iter().map(|f| f.q.inverse()).collect();
    let mut obs = Vec::new();
    let mut samples = 0;
    let mut point = Vec::new();
    for j in 0..h {
        for i in 0..w {
            let d = equirect_texel_dir(i, j, w, h);
            point.clear();
            for (f, q_inv) in frames.iter().zip(&inv) {
                let Some((x, y, _)) = locate(camera, *q_inv, d, 1.0) else {
                    continue;
                };
                let (px, py) = (x.floor() as usize, y.floor() as usize);
                if px >= camera.width || py >= camera.height || !flat(f.frame, px, py) {
                    continue;
                }
                point.push((f.frame.pixel(px, py), f.ln_t));
            }
            let lo = point.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
            let hi = point.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
            if point.len() < 2 || hi - lo < MIN_LN_RATIO {
                continue;
            }
            for &(codes, ln_t) in &point {
                obs.push(Observation {
                    sample: samples,
                    codes,
                    ln_t,
                });
            }
            samples += 1;
        }
    }
    if samples == 0 {
        return None;
    }
    let (response, monotone_fixes) = solve_debevec_malik(&obs, samples, lambda);
    Some(Recovered {
        response,
        monotone_fixes,
        samples,
    })
}
