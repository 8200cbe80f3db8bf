//! Pictures that are not maps: a photograph to render over, a rendered
//! frame to write. Any size (no 2:1 or 4:3 rule), the same formats and
//! decoding rules as maps (PNG and JPEG sRGB-decoded to linear), the same
//! size limits and atomic writes.

use super::atomic::Staged;
use super::{encode, read_raster, Format, IoError, Limits, View, WriteOptions};
use crate::envmap::Rgb;
use std::path::Path;

/// A linear RGB picture, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width * height` pixels.
    pub pixels: Vec<Rgb>,
}

/// Reads the picture at `path` (the format from the extension), checked
/// against `limits` before allocating.
pub fn read_image(path: &Path, limits: &Limits) -> Result<Image, IoError> {
    if path.is_dir() {
        return Err(IoError::Open {
            path: path.to_path_buf(),
            source: std::io::Error::other("it is a folder, not a file"),
        });
    }
    let format = Format::from_path(path)?;
    let raster = read_raster(path, format, limits)?;
    Ok(Image {
        width: raster.width,
        height: raster.height,
        pixels: raster.texels,
    })
}

/// Writes every `(path, image)` or none: all are encoded and synced under
/// temporary names before the first is renamed into place. PNG is 8-bit
/// sRGB of the values clamped to `[0, 1]` (a linear value decoded from an
/// 8-bit sRGB file encodes back to its byte), EXR float32, HDR RGBE.
pub fn write_images(files: &[(&Path, &Image)]) -> Result<(), IoError> {
    let mut staged = Vec::with_capacity(files.len());
    for &(path, image) in files {
        let format = Format::from_path(path)?;
        if format == Format::Jpeg {
            return Err(IoError::unsupported(
                path,
                "writing JPEG (write .png or .exr)",
            ));
        }
        let mut s = Staged::create(path)?;
        let view = View {
            width: image.width,
            height: image.height,
            texels: &image.pixels,
        };
        encode(format, s.writer()?, view, &WriteOptions::default(), path)?;
        s.finish()?;
        staged.push(s);
    }
    for s in staged {
        s.commit()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_srgb_byte_survives_decode_and_encode() {
        // The composite relies on it: an untouched photo pixel is written
        // back as the byte it was read from.
        let dir = tempfile::tempdir().unwrap();
        let bytes: Vec<u8> = (0..=255u8).flat_map(|c| [c, 255 - c, c / 2]).collect();
        let src = dir.path().join("in.png");
        image::save_buffer(&src, &bytes, 256, 1, image::ExtendedColorType::Rgb8).unwrap();
        let img = read_image(&src, &Limits::default()).unwrap();
        assert_eq!((img.width, img.height), (256, 1));
        let out = dir.path().join("out.png");
        let exr = dir.path().join("out.exr");
        write_images(&[(&out, &img), (&exr, &img)]).unwrap();
        let back = image::open(&out).unwrap().into_rgb8().into_raw();
        assert_eq!(back, bytes);
        assert_eq!(read_image(&exr, &Limits::default()).unwrap(), img);
    }

    #[test]
    fn a_failed_write_leaves_neither_file() {
        let dir = tempfile::tempdir().unwrap();
        let img = Image {
            width: 1,
            height: 1,
            pixels: vec![[0.5; 3]],
        };
        let good = dir.path().join("a.png");
        let bad = dir.path().join("missing").join("b.exr");
        assert!(write_images(&[(&good, &img), (&bad, &img)]).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
