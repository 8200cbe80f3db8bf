//! What callers choose: layouts, formats, size limits, read and write options.

use super::IoError;
use std::path::Path;

/// On-disk layout of a map.
///
/// See the [module documentation](super) for the cross diagram and the
/// face file names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// One `2H x H` equirectangular image (CONVENTIONS section 2).
    Equirect,
    /// One `4N x 3N` horizontal cross of unrotated faces, unused cells black.
    Cross,
    /// One `3N x 4N` vertical cross: the horizontal cross with -Z below -Y,
    /// turned 180 degrees (cmft's `vcross`).
    VCross,
    /// One `6N x N` strip, faces left to right in order (cmft's `hstrip`).
    HStrip,
    /// One `N x 6N` strip, faces top to bottom in order (cmft's `vstrip`).
    VStrip,
    /// Six `N x N` files with suffixes `_px _nx _py _ny _pz _nz`.
    Faces,
    /// One cube map in a GPU container (`.ktx2`, `.dds`): six faces, and
    /// their levels, in one file. The only layout of those formats.
    Cube,
}

impl Layout {
    /// Every layout, in the order of [`Layout::name`]'s list.
    pub const ALL: [Layout; 7] = [
        Layout::Equirect,
        Layout::Cross,
        Layout::VCross,
        Layout::HStrip,
        Layout::VStrip,
        Layout::Faces,
        Layout::Cube,
    ];

    /// The layout called `name` ([`Layout::name`]), if any.
    pub fn from_name(name: &str) -> Option<Layout> {
        Layout::ALL.into_iter().find(|l| l.name() == name)
    }

    /// The size of one written image of a map of side `n` (an equirect
    /// map's height, a cube's face): `2n x n`, `4n x 3n`, `3n x 4n`,
    /// `6n x n`, `n x 6n`, or a face's `n x n` (faces, containers).
    pub fn image_size(self, n: usize) -> (usize, usize) {
        match self {
            Layout::Equirect => (2 * n, n),
            Layout::Cross => (4 * n, 3 * n),
            Layout::VCross => (3 * n, 4 * n),
            Layout::HStrip => (6 * n, n),
            Layout::VStrip => (n, 6 * n),
            Layout::Faces | Layout::Cube => (n, n),
        }
    }

    /// The layout's name in manifests and on the command line:
    /// `equirect`, `cross`, `vcross`, `hstrip`, `vstrip`, `faces`, `cube`.
    pub fn name(self) -> &'static str {
        match self {
            Layout::Equirect => "equirect",
            Layout::Cross => "cross",
            Layout::VCross => "vcross",
            Layout::HStrip => "hstrip",
            Layout::VStrip => "vstrip",
            Layout::Faces => "faces",
            Layout::Cube => "cube",
        }
    }
}

/// File format, chosen by the extension (case-insensitive): .hdr .exr .png
/// .jpg/.jpeg .ktx2 .dds .env
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Radiance RGBE (`.hdr`), read and written.
    Hdr,
    /// OpenEXR (`.exr`), read and written.
    Exr,
    /// 8- or 16-bit sRGB PNG (`.png`), read; written as an 8-bit preview.
    Png,
    /// sRGB JPEG (`.jpg`, `.jpeg`), read only.
    Jpeg,
    /// KTX 2.0 (`.ktx2`) float cube map with its levels, read and written.
    Ktx2,
    /// DirectDraw Surface (`.dds`) float cube map with its levels, read
    /// and written.
    Dds,
    /// Babylon.js's `.env` (version 2): a cube chain of RGBD PNGs and an
    /// irradiance polynomial, written only.
    Env,
}

impl Format {
    /// The format the extension of `path` names, ignoring case;
    /// [`IoError::Extension`] for any other extension or none.
    pub fn from_path(path: &Path) -> Result<Format, IoError> {
        let ext = path.extension().map(|e| e.to_string_lossy().into_owned());
        let format = match ext.as_deref().map(str::to_ascii_lowercase).as_deref() {
            Some("hdr") => Some(Format::Hdr),
            Some("exr") => Some(Format::Exr),
            Some("png") => Some(Format::Png),
            Some("jpg" | "jpeg") => Some(Format::Jpeg),
            Some("ktx2") => Some(Format::Ktx2),
            Some("dds") => Some(Format::Dds),
            Some("env") => Some(Format::Env),
            _ => None,
        };
        format.ok_or_else(|| IoError::Extension {
            path: path.to_path_buf(),
            extension: ext,
        })
    }

    /// Whether the format is a GPU container, whose one layout is
    /// [`Layout::Cube`].
    pub fn is_container(self) -> bool {
        matches!(self, Format::Ktx2 | Format::Dds)
    }

    /// The usual extension, without the dot: `hdr`, `exr`, `png`, `jpg`,
    /// `ktx2`, `dds`, `env` (fit for [`Path::with_extension`]).
    pub fn extension(self) -> &'static str {
        match self {
            Format::Hdr => "hdr",
            Format::Exr => "exr",
            Format::Png => "png",
            Format::Jpeg => "jpg",
            Format::Ktx2 => "ktx2",
            Format::Dds => "dds",
            Format::Env => "env",
        }
    }
}

/// Largest image a reader accepts, checked against the file's header
/// before any pixel memory is allocated (per file: each of six faces is
/// checked on its own).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Largest width in pixels.
    pub max_width: usize,
    /// Largest height in pixels.
    pub max_height: usize,
    /// Largest `width * height`.
    pub max_pixels: usize,
}

impl Default for Limits {
    /// 65536 x 65536 and 2^28 pixels (3 GiB of `f32` RGB).
    fn default() -> Limits {
        Limits {
            max_width: 65536,
            max_height: 65536,
            max_pixels: 1 << 28,
        }
    }
}

impl Limits {
    /// [`IoError::Limits`] when a `width x height` image is too large.
    pub(crate) fn check(&self, path: &Path, width: usize, height: usize) -> Result<(), IoError> {
        let pixels = width.checked_mul(height);
        let fits = width <= self.max_width
            && height <= self.max_height
            && pixels.is_some_and(|p| p <= self.max_pixels);
        if fits {
            Ok(())
        } else {
            Err(IoError::Limits {
                path: path.to_path_buf(),
                width,
                height,
                max_width: self.max_width,
                max_height: self.max_height,
                max_pixels: self.max_pixels,
            })
        }
    }
}

/// How to read a map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// The layout on disk; `None` detects it from the image's aspect
    /// (2:1 equirect, 4:3 and 3:4 crosses, 6:1 and 1:6 strips; containers
    /// by their extension). Faces are never detected.
    pub layout: Option<Layout>,
    /// Size limits, checked before allocating.
    pub limits: Limits,
}

/// How to write a map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WriteOptions {
    /// The layout on disk; the map is resampled when its grid differs.
    pub layout: Layout,
    /// EXR, KTX2 and DDS: 16-bit half floats instead of 32-bit floats.
    pub half: bool,
    /// KTX2 and DDS: how a texel is stored, before `half`; `None` leaves
    /// it to `half` (`Rgba16F` or `Rgba32F`).
    pub encoding: Option<super::TexelFormat>,
    /// PNG only: the preview shows the map scaled by `2^exposure_ev`.
    pub exposure_ev: f32,
    /// EXR only: how the scan lines are compressed (both lossless).
    pub exr_compression: ExrCompression,
    /// KTX2 only: each level a Zstandard frame at this level
    /// (`supercompressionScheme` 2); `None` writes the levels
    /// uncompressed. Any other format refuses it.
    pub zstd: Option<super::ZstdLevel>,
}

/// How an EXR's scan lines are compressed; all are lossless and read by
/// every OpenEXR reader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExrCompression {
    /// Zlib over 16 lines, what OpenEXR itself writes by default: every
    /// map's.
    Zip,
    /// Wavelet and Huffman over 32 lines: the cheapest coder that
    /// compresses float32 (`venice_sunset_1k` as float32, one thread,
    /// medians of 9: 53 ms and 1.50 MB, against ZIP's 126 ms and 1.67
    /// MB); prefilter's `residual.exr` when it is float32.
    Piz,
    /// Run lengths of the bytes' differences, one line a block: the
    /// cheapest to write, and it compresses halves (`venice_sunset_1k`
    /// as halves: 22 ms and 2.08 MB, PIZ 37 ms and 1.05 MB, ZIP 108 ms
    /// and 1.12 MB) but not float32, whose low bytes do not repeat (the
    /// lines are then stored as they are: 20 ms and 6.3 MB); prefilter's
    /// `residual.exr` when it is halves, a copy of the input that only
    /// adds to the job's time.
    Rle,
}

impl WriteOptions {
    /// How a container stores a texel under these options.
    pub fn texel_format(&self) -> super::TexelFormat {
        match (self.encoding, self.half) {
            (Some(encoding), _) => encoding,
            (None, true) => super::TexelFormat::Rgba16F,
            (None, false) => super::TexelFormat::Rgba32F,
        }
    }
}

impl Default for WriteOptions {
    /// Equirect, float32, no exposure change.
    fn default() -> WriteOptions {
        WriteOptions {
            layout: Layout::Equirect,
            half: false,
            encoding: None,
            exposure_ev: 0.0,
            exr_compression: ExrCompression::Zip,
            zstd: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extensions_choose_the_format_ignoring_case() {
        let cases = [
            ("a.hdr", Format::Hdr),
            ("dir/b.HDR", Format::Hdr),
            ("c.Exr", Format::Exr),
            ("d.png", Format::Png),
            ("e.jpg", Format::Jpeg),
            ("f.JPEG", Format::Jpeg),
            ("g.KTX2", Format::Ktx2),
            ("h.dds", Format::Dds),
        ];
        for (p, want) in cases {
            assert_eq!(Format::from_path(Path::new(p)).unwrap(), want, "{p}");
        }
        let err = Format::from_path(Path::new("x.tga")).unwrap_err();
        assert_eq!(
            err.to_string(),
            "x.tga: unknown extension .tga (expected .hdr, .exr, .png, .jpg, .ktx2, .dds)"
        );
        assert!(matches!(
            Format::from_path(Path::new("noext")),
            Err(IoError::Extension {
                extension: None,
                ..
            })
        ));
        for f in [
            Format::Hdr,
            Format::Exr,
            Format::Png,
            Format::Jpeg,
            Format::Ktx2,
            Format::Dds,
        ] {
            let p = Path::new("x").with_extension(f.extension());
            assert_eq!(Format::from_path(&p).unwrap(), f);
        }
    }

    #[test]
    fn limits_refuse_each_bound_and_overflow() {
        let l = Limits {
            max_width: 100,
            max_height: 50,
            max_pixels: 1000,
        };
        let p = Path::new("x.hdr");
        assert!(l.check(p, 100, 10).is_ok());
        assert!(l.check(p, 101, 1).is_err());
        assert!(l.check(p, 1, 51).is_err());
        assert!(l.check(p, 40, 40).is_err());
        let huge = Limits {
            max_width: usize::MAX,
            max_height: usize::MAX,
            max_pixels: usize::MAX,
        };
        assert!(huge.check(p, usize::MAX, 2).is_err());
    }
}
