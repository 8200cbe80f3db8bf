//! False-colour images of the relative error of a candidate map, with a
//! legend: a colour bar and its scale in percent.
//!
//! Each texel shows `e = max_c |x - y| / max(|y|, floor)` (the per-texel
//! form of `max_rel`, same floor: [`MAX_REL_FLOOR`] times the reference's
//! solid-angle weighted mean) on a fixed logarithmic scale from
//! [`SCALE_MIN`] (0.01 %) to 1 (100 %), so that images of different
//! methods and probes compare by eye. Equirect maps are shown as they are,
//! cube maps after resampling to equirect; the image is scaled up by a
//! whole factor (nearest texel) to be at least [`MIN_WIDTH`] wide.
//!
//! ```text
//! +--------------------------------+
//! |          the error map         |
//! +--------------------------------+
//! [==========colour bar============]
//! 0.01%    0.1%    1%    10%   100%
//! ```

use super::MAX_REL_FLOOR;
use crate::envmap::{resample, EnvMap, Grid};

/// The smallest relative error shown (the bar's left end); 1 is its right
/// end. Smaller errors get the first colour.
pub const SCALE_MIN: f64 = 1e-4;

/// Images are scaled up by a whole factor to at least this width.
pub const MIN_WIDTH: usize = 512;

/// An 8-bit sRGB-encoded image (the colours are display values).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major pixels, top row first.
    pub pixels: Vec<[u8; 3]>,
}

/// Viridis sampled at 0, 1/4, 1/2, 3/4 and 1 (perceptually ordered, and
/// readable in grey and by colour-blind readers).
const STOPS: [[f64; 3]; 5] = [
    [68.0, 1.0, 84.0],
    [59.0, 82.0, 139.0],
    [33.0, 145.0, 140.0],
    [94.0, 201.0, 98.0],
    [253.0, 231.0, 37.0],
];

/// Gap between the map and the bar, bar height, gap before the labels.
const GAP: usize = 4;
const BAR: usize = 12;
/// Labels are drawn with 3 x 5 glyphs scaled by this factor.
pub(super) const GLYPH_SCALE: usize = 2;
pub(super) const GLYPH_W: usize = 3;
pub(super) const GLYPH_H: usize = 5;

pub(super) const BACKGROUND: [u8; 3] = [255, 255, 255];
const INK: [u8; 3] = [0, 0, 0];

/// The colour of relative error `e` on the legend's scale.
pub fn error_colour(e: f64) -> [u8; 3] {
    let decades = -SCALE_MIN.log10();
    let t = if e.is_nan() {
        1.0
    } else {
        ((e.max(SCALE_MIN).log10() + decades) / decades).clamp(0.0, 1.0)
    };
    let f = t * (STOPS.len() - 1) as f64;
    let i = (f.floor() as usize).min(STOPS.len() - 2);
    let w = f - i as f64;
    let mut out = [0u8; 3];
    for c in 0..3 {
        out[c] = (STOPS[i][c] * (1.0 - w) + STOPS[i + 1][c] * w).round() as u8;
    }
    out
}

/// The false-colour relative error of `candidate` against `reference`,
/// with its legend.
pub fn error_image(reference: &EnvMap, candidate: &EnvMap) -> Image {
    let reference = match reference.grid() {
        Grid::Equirect { .. } => reference.clone(),
        Grid::Cube { size } => resample(reference, Grid::equirect(2 * size)),
    };
    let grid = reference.grid();
    let cand = EnvMap::from_fn(grid, |d| candidate.sample(d));
    let (mut sum, mut weight) = (0.0f64, 0.0f64);
    for (t, y) in reference.texels().iter().enumerate() {
        let dw = grid.texel_solid_angle(t);
        sum += dw * y.iter().map(|&v| v as f64).sum::<f64>() / 3.0;
        weight += dw;
    }
    let floor = (MAX_REL_FLOOR * (sum / weight).abs()).max(f64::MIN_POSITIVE);
    let errors: Vec<f64> = reference
        .texels()
        .iter()
        .zip(cand.texels())
        .map(|(y, x)| {
            (0..3)
                .map(|c| (x[c] as f64 - y[c] as f64).abs() / (y[c] as f64).abs().max(floor))
                .fold(0.0, f64::max)
        })
        .collect();

    let (w0, h0) = (grid.row_len(), grid.rows());
    let k = MIN_WIDTH.div_ceil(w0).max(1);
    let width = w0 * k;
    let label_h = GLYPH_H * GLYPH_SCALE;
    let height = h0 * k + GAP + BAR + GAP + label_h + GAP;
    let mut image = Image {
        width,
        height,
        pixels: vec![BACKGROUND; width * height],
    };
    for y in 0..h0 * k {
        for x in 0..width {
            image.pixels[y * width + x] = error_colour(errors[(y / k) * w0 + x / k]);
        }
    }
    let bar_top = h0 * k + GAP;
    let decades = -SCALE_MIN.log10();
    for x in 0..width {
        let t = x as f64 / (width - 1).max(1) as f64;
        let colour = error_colour(10f64.powf((t - 1.0) * decades));
        for y in bar_top..bar_top + BAR {
            image.pixels[y * width + x] = colour;
        }
    }
    let labels_top = bar_top + BAR + GAP;
    let ticks = decades.round() as usize;
    for i in 0..=ticks {
        let label = percent_label(SCALE_MIN * 10f64.powi(i as i32));
        let text_w = label.len() * (GLYPH_W + 1) * GLYPH_SCALE;
        let centre = i * (width - 1) / ticks;
        let left = centre
            .saturating_sub(text_w / 2)
            .min(width - text_w.min(width));
        draw_text(&mut image, &label, left, labels_top);
    }
    image
}

/// `1e-4` as `0.01%`, `1` as `100%`.
fn percent_label(e: f64) -> String {
    let p = e * 100.0;
    let decimals = (-p.log10()).ceil().max(0.0) as usize;
    format!("{p:.decimals$}%")
}

/// 3 x 5 glyphs, one row per entry, the leftmost pixel in the high bit:
/// digits, `. % =` and the capitals of the method names; other
/// characters are blank.
fn glyph(c: char) -> [u8; GLYPH_H] {
    match c {
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b111, 0b001, 0b111, 0b100, 0b111],
        '3' => [0b111, 0b001, 0b111, 0b001, 0b111],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b111, 0b001, 0b111],
        '6' => [0b111, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b001, 0b001, 0b001],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b111],
        '.' => [0b000, 0b000, 0b000, 0b000, 0b010],
        '%' => [0b101, 0b001, 0b010, 0b100, 0b101],
        '=' => [0b000, 0b111, 0b000, 0b111, 0b000],
        'A' => [0b010, 0b101, 0b111, 0b101, 0b101],
        'C' => [0b011, 0b100, 0b100, 0b100, 0b011],
        'E' => [0b111, 0b100, 0b110, 0b100, 0b111],
        'H' => [0b101, 0b101, 0b111, 0b101, 0b101],
        'I' => [0b111, 0b010, 0b010, 0b010, 0b111],
        'M' => [0b101, 0b111, 0b111, 0b101, 0b101],
        'O' => [0b010, 0b101, 0b101, 0b101, 0b010],
        'P' => [0b110, 0b101, 0b110, 0b100, 0b100],
        'R' => [0b110, 0b101, 0b110, 0b101, 0b101],
        'S' => [0b011, 0b100, 0b010, 0b001, 0b110],
        'T' => [0b111, 0b010, 0b010, 0b010, 0b010],
        'U' => [0b101, 0b101, 0b101, 0b101, 0b111],
        _ => [0; GLYPH_H],
    }
}

/// Draws `text` in black with its top left corner at (`left`, `top`).
pub(super) fn draw_text(image: &mut Image, text: &str, left: usize, top: usize) {
    for (n, c) in text.chars().enumerate() {
        let rows = glyph(c.to_ascii_uppercase());
        let x0 = left + n * (GLYPH_W + 1) * GLYPH_SCALE;
        for (gy, bits) in rows.iter().enumerate() {
            for gx in 0..GLYPH_W {
                if bits >> (GLYPH_W - 1 - gx) & 1 == 0 {
                    continue;
                }
                for dy in 0..GLYPH_SCALE {
                    for dx in 0..GLYPH_SCALE {
                        let (x, y) = (x0 + gx * GLYPH_SCALE + dx, top + gy * GLYPH_SCALE + dy);
                        if x < image.width && y < image.height {
                            image.pixels[y * image.width + x] = INK;
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_ends_are_the_first_and_last_colours() {
        let first = STOPS[0].map(|v| v as u8);
        let last = STOPS[4].map(|v| v as u8);
        assert_eq!(error_colour(0.0), first);
        assert_eq!(error_colour(SCALE_MIN), first);
        assert_eq!(error_colour(1.0), last);
        assert_eq!(error_colour(5.0), last);
        // 1 % is half-way in decades: the middle stop.
        assert_eq!(error_colour(0.01), STOPS[2].map(|v| v as u8));
    }

    #[test]
    fn labels() {
        assert_eq!(percent_label(1e-4), "0.01%");
        assert_eq!(percent_label(0.1), "10%");
        assert_eq!(percent_label(1.0), "100%");
    }

    #[test]
    fn an_image_shows_where_the_error_is() {
        // 10 % off in the top row only: those pixels are coloured for 0.1,
        // the rest for no error; the legend follows below.
        let y = EnvMap::constant(Grid::equirect(4), [1.0, 1.0, 1.0]);
        let mut x = y.clone();
        for texel in &mut x.texels_mut()[..8] {
            *texel = [1.1, 1.0, 1.0];
        }
        let image = error_image(&y, &x);
        let k = MIN_WIDTH / 8;
        assert_eq!(image.width, 8 * k);
        assert_eq!(image.height, 4 * k + 3 * GAP + BAR + GLYPH_H * GLYPH_SCALE);
        let at = |x: usize, y: usize| image.pixels[y * image.width + x];
        assert_eq!(at(3, 0), error_colour(1.1f32 as f64 - 1.0));
        assert_eq!(at(3, k), error_colour(0.0));
        let bar = 4 * k + GAP + 1;
        assert_eq!(at(0, bar), error_colour(0.0));
        assert_eq!(at(image.width - 1, bar), error_colour(1.0));
    }
}
