//! EXR files read and written by the `exr` crate directly, not the
//! library's reader and writer, so that a test of the library's files
//! cannot pass through a mistake shared by both.

use std::path::Path;

/// An RGB image as the `exr` crate reads it: row-major texels.
pub struct RgbImage {
    /// Width in texels.
    pub width: usize,
    /// Height in texels.
    pub height: usize,
    /// Row-major texels.
    pub texels: Vec<[f32; 3]>,
}

impl RgbImage {
    /// The texel at column `x`, row `y`.
    pub fn at(&self, x: usize, y: usize) -> [f32; 3] {
        self.texels[y * self.width + x]
    }
}

/// The first RGB(A) layer of the EXR at `path` (alpha dropped); panics
/// with the path on failure.
pub fn read_exr_rgb(path: &Path) -> RgbImage {
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |size, _| RgbImage {
            width: size.width(),
            height: size.height(),
            texels: vec![[0.0; 3]; size.width() * size.height()],
        },
        |img: &mut RgbImage, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let w = img.width;
            img.texels[pos.y() * w + pos.x()] = [r, g, b];
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    image.layer_data.channel_data.pixels
}

/// Writes a float RGB EXR of `width x height` whose texel `(x, y)` is
/// `f(x, y)`.
pub fn write_exr_rgb(
    path: &Path,
    width: usize,
    height: usize,
    f: impl Fn(usize, usize) -> [f32; 3] + Sync,
) {
    exr::prelude::write_rgb_file(path, width, height, |x, y| {
        let [r, g, b] = f(x, y);
        (r, g, b)
    })
    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

/// The sample types of the first part's channels, in the file's order
/// (alphabetical: B, G, R), from the headers alone.
pub fn exr_sample_types(path: &Path) -> Vec<exr::meta::attribute::SampleType> {
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    meta.headers[0]
        .channels
        .list
        .iter()
        .map(|c| c.sample_type)
        .collect()
}
