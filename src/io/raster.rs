//! A decoded image before its layout is interpreted.

use crate::envmap::Rgb;

/// Linear RGB pixels, row-major, row 0 at the top; `texels.len()` is
/// `width * height`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Raster {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) texels: Vec<Rgb>,
}

impl Raster {
    /// A black image; the caller has checked the size against the limits.
    pub(crate) fn black(width: usize, height: usize) -> Raster {
        Raster {
            width,
            height,
            texels: vec![[0.0; 3]; width * height],
        }
    }

    /// A borrowed view for the encoders.
    pub(crate) fn view(&self) -> View<'_> {
        View {
            width: self.width,
            height: self.height,
            texels: &self.texels,
        }
    }
}

/// Borrowed pixels to encode: row-major, row 0 at the top,
/// `texels.len() == width * height`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct View<'a> {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) texels: &'a [Rgb],
}

impl View<'_> {
    /// Row `j`.
    pub(crate) fn row(&self, j: usize) -> &[Rgb] {
        &self.texels[j * self.width..(j + 1) * self.width]
    }
}
