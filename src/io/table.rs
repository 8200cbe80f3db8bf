//! Data tables written as images (the split-sum BRDF table): values are
//! stored as they are, with no transfer curve, unlike maps and previews.
//!
//! | extension | written |
//! |---|---|
//! | `.exr` | RGBA float32, ZIP, row 0 at the top |
//! | `.png` | RGBA 16-bit, code `round(65535 v)` of `v` clamped to `[0, 1]`, no sRGB curve |
//!
//! Anything else is [`IoError::Unsupported`]. Writes are atomic
//! ([`write_atomic`]): a failure leaves an existing file as it was.

use super::{write_atomic, Format, IoError};
use image::{codecs::png::PngEncoder, ExtendedColorType, ImageEncoder};
use std::path::Path;

/// Largest 16-bit code.
const CODE_MAX: f32 = 65535.0;

/// Writes `texels` (`width * height` RGBA values, row-major, row 0 at the
/// top) to `path`, the format from the extension (see the module
/// documentation).
pub fn write_table(
    path: &Path,
    width: usize,
    height: usize,
    texels: &[[f32; 4]],
) -> Result<(), IoError> {
    assert_eq!(texels.len(), width * height, "one RGBA value per texel");
    let format = Format::from_path(path)?;
    match format {
        Format::Exr => write_atomic(path, |w| {
            use exr::prelude::*;
            let channels = SpecificChannels::rgba(|p: Vec2<usize>| {
                let t = texels[p.y() * width + p.x()];
                (t[0], t[1], t[2], t[3])
            });
            let encoding = Encoding {
                compression: Compression::ZIP16,
                blocks: Blocks::ScanLines,
                line_order: LineOrder::Increasing,
            };
            let layer = Layer::new(
                (width, height),
                LayerAttributes::default(),
                encoding,
                channels,
            );
            Image::from_layer(layer)
                .write()
                .to_buffered(w)
                .map_err(|e| match e {
                    Error::Io(e) => IoError::write(path, e),
                    other => IoError::write(path, std::io::Error::other(other.to_string())),
                })
        }),
        Format::Png => {
            let (Ok(w), Ok(h)) = (u32::try_from(width), u32::try_from(height)) else {
                return Err(IoError::unsupported(path, "a table too large for PNG"));
            };
            let bytes: Vec<u8> = texels
                .iter()
                .flatten()
                .flat_map(|&v| unorm16(v).to_ne_bytes())
                .collect();
            write_atomic(path, |out| {
                PngEncoder::new(out)
                    .write_image(&bytes, w, h, ExtendedColorType::Rgba16)
                    .map_err(|e| match e {
                        image::ImageError::IoError(e) => IoError::write(path, e),
                        other => IoError::write(path, std::io::Error::other(other.to_string())),
                    })
            })
        }
        _ => Err(IoError::unsupported(
            path,
            "a table is written as .exr or .png",
        )),
    }
}

/// The 16-bit code of `v` clamped to `[0, 1]` (NaN is 0).
fn unorm16(v: f32) -> u16 {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    (v * CODE_MAX).round() as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_codes_are_linear_and_exr_exact() {
        let dir = tempfile::tempdir().unwrap();
        let texels = vec![
            [0.0, 1.0, 0.5, 1.0],
            [0.25, 2.0, -1.0, f32::NAN],
            [1.0 / 65535.0, 0.4 / 65535.0, 0.6 / 65535.0, 0.75],
        ];
        let png = dir.path().join("t.png");
        write_table(&png, 3, 1, &texels).unwrap();
        let back = image::open(&png).unwrap();
        assert_eq!(back.color(), image::ColorType::Rgba16);
        let codes = back.into_rgba16().into_raw();
        // 0.5 -> 32767.5 rounds to 32768; 0.25 -> 16383.75 -> 16384.
        assert_eq!(
            codes,
            [0, 65535, 32768, 65535, 16384, 65535, 0, 0, 1, 0, 1, 49151]
        );
        let exr_path = dir.path().join("t.exr");
        write_table(&exr_path, 3, 1, &texels[..3]).unwrap();
        let img = exr::prelude::read_first_rgba_layer_from_file(
            &exr_path,
            |size, _| vec![[0f32; 4]; size.width() * size.height()],
            |px: &mut Vec<[f32; 4]>, p, (r, g, b, a): (f32, f32, f32, f32)| {
                px[p.x()] = [r, g, b, a];
            },
        )
        .unwrap();
        let px = &img.layer_data.channel_data.pixels;
        assert_eq!(px[0], texels[0]);
        assert_eq!(px[2], texels[2]);
        assert!(matches!(
            write_table(&dir.path().join("t.hdr"), 3, 1, &texels),
            Err(IoError::Unsupported { .. })
        ));
    }
}
