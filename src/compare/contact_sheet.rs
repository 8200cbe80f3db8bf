//! The contact sheet of a study: one row per method, one column per
//! shininess, each cell the tone-mapped map, rows and columns labelled.
//!
//! ```text
//!            S=1      S=10     S=80
//! ACCURATE [map]    [map]    [map]
//! MIPMAP   [map]    [map]    [map]
//! SH       [map]    [map]    [map]
//! ```
//!
//! Each map is looked up at the centres of a `2 CELL x CELL` equirect grid
//! and shown as Reinhard `v / (1 + v)` of `v = EXPOSURE_MEAN * L / m`,
//! sRGB-encoded, with `m` the solid-angle weighted mean of the column's
//! first map (the reference): one exposure per column, so that the cells
//! of a column compare by eye.

use super::error_image::{draw_text, Image, BACKGROUND, GLYPH_H, GLYPH_SCALE, GLYPH_W};
use crate::envmap::{EnvMap, Grid};

/// Height of a cell's map in pixels (its width is twice that).
pub const CELL: usize = 96;

/// A column's reference mean is shown at this value before tone mapping.
const EXPOSURE_MEAN: f64 = 0.5;

/// Space around cells and labels, in pixels.
const PAD: usize = 6;

/// The contact sheet of `rows` (a label and one map per column, in the
/// order of `columns`). Missing maps leave their cell blank.
pub fn contact_sheet(columns: &[String], rows: &[(String, Vec<EnvMap>)]) -> Image {
    let scales: Vec<f64> = (0..columns.len())
        .map(|j| column_scale(rows.first().and_then(|(_, maps)| maps.get(j))))
        .collect();
    let rows: Vec<(String, Vec<Option<Image>>)> = rows
        .iter()
        .map(|(label, maps)| {
            let cells = maps
                .iter()
                .zip(&scales)
                .map(|(map, &scale)| Some(cell(map, scale)))
                .collect();
            (label.clone(), cells)
        })
        .collect();
    contact_sheet_of_cells(columns, &rows)
}

/// The cells of one column: each map of `maps` tone-mapped at the
/// exposure the first one (the reference) sets, `2 CELL x CELL` pixels
/// each. A column's cells depend on that column's maps alone, so shards
/// of a study make them where the maps are ([`contact_sheet_of_cells`]
/// lays them out).
pub fn sheet_cells(maps: &[EnvMap]) -> Vec<Image> {
    let scale = column_scale(maps.first());
    maps.iter().map(|map| cell(map, scale)).collect()
}

/// The exposure of a column whose reference is `reference`.
fn column_scale(reference: Option<&EnvMap>) -> f64 {
    reference.map_or(1.0, |m| EXPOSURE_MEAN / mean(m).max(f64::MIN_POSITIVE))
}

/// `map` looked up on the cell's grid and shown at `scale`.
fn cell(map: &EnvMap, scale: f64) -> Image {
    let cell = EnvMap::from_fn(Grid::equirect(CELL), |d| map.sample(d));
    Image {
        width: 2 * CELL,
        height: CELL,
        pixels: cell
            .texels()
            .iter()
            .map(|texel| texel.map(|v| display(v as f64 * scale)))
            .collect(),
    }
}

/// The contact sheet of `rows` of cells made by [`sheet_cells`] (a label
/// and one cell per column, in the order of `columns`). Missing cells, or
/// cells of another size, are left blank.
pub fn contact_sheet_of_cells(columns: &[String], rows: &[(String, Vec<Option<Image>>)]) -> Image {
    let label_h = GLYPH_H * GLYPH_SCALE;
    let text_w = |t: &str| t.chars().count() * (GLYPH_W + 1) * GLYPH_SCALE;
    let left = rows.iter().map(|(l, _)| text_w(l)).max().unwrap_or(0) + 2 * PAD;
    let (cell_w, cell_h) = (2 * CELL, CELL);
    let top = label_h + 2 * PAD;
    let width = left + columns.len() * (cell_w + PAD);
    let height = top + rows.len() * (cell_h + PAD);
    let mut image = Image {
        width,
        height,
        pixels: vec![BACKGROUND; width * height],
    };
    for (j, title) in columns.iter().enumerate() {
        draw_text(&mut image, title, left + j * (cell_w + PAD), PAD);
    }
    for (i, (label, cells)) in rows.iter().enumerate() {
        let y0 = top + i * (cell_h + PAD);
        draw_text(&mut image, label, PAD, y0 + (cell_h - label_h) / 2);
        for (j, cell) in cells.iter().enumerate().take(columns.len()) {
            let Some(cell) = cell
                .as_ref()
                .filter(|c| (c.width, c.height) == (cell_w, cell_h))
            else {
                continue;
            };
            let x0 = left + j * (cell_w + PAD);
            for (t, pixel) in cell.pixels.iter().enumerate() {
                let (x, y) = (t % cell_w, t / cell_w);
                image.pixels[(y0 + y) * width + x0 + x] = *pixel;
            }
        }
    }
    image
}

/// The solid-angle weighted mean of all three channels.
fn mean(map: &EnvMap) -> f64 {
    let grid = map.grid();
    let (mut sum, mut weight) = (0.0, 0.0);
    for (t, texel) in map.texels().iter().enumerate() {
        let dw = grid.texel_solid_angle(t);
        sum += dw * texel.iter().map(|&v| v as f64).sum::<f64>() / 3.0;
        weight += dw;
    }
    sum / weight
}

/// Reinhard, then the exact sRGB encoding, to 8 bits.
fn display(v: f64) -> u8 {
    let v = if v.is_finite() { v.max(0.0) } else { 0.0 };
    let t = v / (1.0 + v);
    let s = if t <= 0.003_130_8 {
        12.92 * t
    } else {
        1.055 * t.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round().clamp(0.0, 255.0) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_placed_and_exposed_per_column() {
        // Two columns; the reference of each shows at EXPOSURE_MEAN,
        // 0.5 / 1.5 = 1/3 after Reinhard; a map twice as bright shows 1 / 2.
        let one = EnvMap::constant(Grid::equirect(4), [2.0; 3]);
        let two = EnvMap::constant(Grid::equirect(4), [4.0; 3]);
        let rows = vec![
            ("accurate".to_string(), vec![one.clone(), two.clone()]),
            ("mipmap".to_string(), vec![two.clone(), two]),
        ];
        let sheet = contact_sheet(&["s=1".into(), "s=10".into()], &rows);
        let left = "accurate".len() * (GLYPH_W + 1) * GLYPH_SCALE + 2 * PAD;
        let top = GLYPH_H * GLYPH_SCALE + 2 * PAD;
        assert_eq!(sheet.width, left + 2 * (2 * CELL + PAD));
        assert_eq!(sheet.height, top + 2 * (CELL + PAD));
        let at = |x: usize, y: usize| sheet.pixels[y * sheet.width + x][0];
        assert_eq!(at(left + 5, top + 5), display(0.5));
        assert_eq!(at(left + 2 * CELL + PAD + 5, top + 5), display(0.5));
        assert_eq!(at(left + 5, top + CELL + PAD + 5), display(1.0));
        assert_ne!(display(0.5), display(1.0));
        // Between cells: background.
        assert_eq!(at(left + 2 * CELL + 1, top + 5), BACKGROUND[0]);
    }
}
