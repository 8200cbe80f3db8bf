//! Reading and writing environment maps: every file format and on-disk
//! layout becomes one [`EnvMap`] (linear RGB `f32`) here, at the boundary,
//! and nothing outside this module sees a file (CONVENTIONS section 5).
//!
//! # Formats
//! The extension chooses the format, ignoring case ([`Format::from_path`]):
//!
//! | extension | read | write |
//! |---|---|---|
//! | `.hdr` | Radiance RGBE: flat, old- and new-style run-length; `-Y` and `+Y` | new-style run-length, `-Y H +X W` |
//! | `.exr` | first layer with `R, G, B` (else `Y` as grey); half, float, uint; every compression `exr` decodes | RGB, float32 or half, ZIP (PIZ or RLE on request: `WriteOptions::exr_compression`) |
//! | `.png` | 8/16-bit sRGB, grey or colour, alpha ignored | 8-bit sRGB preview, `2^exposure_ev`, clamped |
//! | `.jpg` `.jpeg` | 8-bit sRGB | refused |
//! | `.env` | refused | Babylon.js's `.env` (version 2): a cube chain down to 1 x 1 as RGBD PNGs and the irradiance polynomial, by [`write_env`] only (`babylon_env.rs`, `rgbd.rs`) |
//!
//! Data tables that are not maps (the BRDF table) are written by
//! [`write_table`], linear, as `.exr` or 16-bit `.png` (`table.rs`).
//!
//! Decisions callers must know (details in the format's file):
//! - RGBE decodes with Radiance's own rule, `(m + 0.5) 2^(e - 136)`, and
//!   the values are divided by the product of the header's `EXPOSURE`s.
//! - PNG and JPEG are decoded with the exact piecewise sRGB curve.
//! - Values are passed through as found: NaN, infinities and negatives
//!   are not checked here. Written RGBE clamps negatives and NaN to 0; a
//!   preview maps NaN to 0 and clamps to `[0, 1]`.
//!
//! # Layouts
//! [`Layout::Equirect`]: one `2H x H` image (CONVENTIONS section 2).
//! [`Layout::Cross`]: one `4N x 3N` image of unrotated `N x N` faces,
//! unused cells black:
//! ```text
//!          +----+
//!          | +Y |
//!     +----+----+----+----+
//!     | -X | +Z | +X | -Z |
//!     +----+----+----+----+
//!          | -Y |
//!          +----+
//! ```
//! [`Layout::Faces`]: six `N x N` files named by [`face_paths`]
//! (`name_px.exr`, `name_nx.exr`, `name_py.exr`, `name_ny.exr`,
//! `name_pz.exr`, `name_nz.exr`); a reader accepts the base path or any of
//! the six.
//!
//! [`Layout::VCross`] (`3N x 4N`, -Z below -Y turned 180 degrees, as cmft
//! writes it), [`Layout::HStrip`] (`6N x N`) and [`Layout::VStrip`]
//! (`N x 6N`), faces in order: see `layout.rs` for the diagrams.
//! [`Layout::Cube`]: one `.ktx2` or `.dds` file with every level.
//!
//! Every cube layout on disk follows the left-handed face rule of
//! CONVENTIONS section 3, as cmft, three.js and the GL specification read
//! cube files: a texel of face `k` holds the world direction
//! `(-d_x, d_y, d_z)` of the face table's `d`, so `name_px` shows the
//! world's -X side. The conversion is made here, in both directions
//! (`layout.rs`), and the in-memory grid never sees it; a manifest records
//! it as [`CUBE_RULE`].
//!
//! Reading detects the layout from the aspect when none is given (2:1
//! equirect, 4:3 and 3:4 crosses, 6:1 and 1:6 strips; anything else is an
//! [`IoError::Layout`]); faces are never detected. Writing converts a map whose grid does not match the
//! layout with [`crate::envmap::resample`]: a cube of face `N` becomes a
//! `4N x 2N` equirect map (height `2N`, which keeps the texel size near
//! the cube's at the equator), and an equirect map of height `H` becomes a
//! cube of face `H / 2` (at least 1).
//!
//! # Safety of files
//! - Reading never modifies anything. Sizes are checked against [`Limits`]
//!   from the header, before pixel memory is allocated; no input bytes
//!   make a reader panic (a panic inside the `exr` or `image` decoders is
//!   caught and reported as [`IoError::Decode`]).
//! - Every write goes through [`write_atomic`]: a temporary beside the
//!   target, fsynced, then renamed. For the faces layout all six
//!   temporaries are written and synced before the first rename, so an
//!   encoding or disk error leaves no face behind; only a failure between
//!   renames (rare: same directory) can leave some faces new and some old.
//!
//! # Errors
//! One enum, [`IoError`], split by cause; every message is one line that
//! starts with the file's path.

mod atomic;
mod babylon_env;
pub mod bc6h;
mod container;
mod dds;
mod error;
mod exif;
mod frames;
pub mod gltf_ibl;
pub(crate) mod guard;
mod hdr;
mod image;
mod ktx2;
mod layout;
mod ldr;
mod manifest;
mod openexr;
mod options;
pub mod r11g11b10;
mod raster;
pub mod rgbd;
pub mod sun;
mod table;

pub use atomic::write_atomic;
pub use babylon_env::{
    babylon_faces, env_level_count, write_env, ENV_LOD_GENERATION_SCALE, ENV_MAGIC, ENV_VERSION,
};
pub use bc6h::Bc6hQuality;
pub use container::{level_side, RangeLoss, TexelFormat};
pub use error::IoError;
pub use exif::{read_exif, upright, upright_dims, FrameExif};
pub use frames::{open_frame, read_frame, write_frame, Frame8, FrameFile};
pub use image::{read_image, write_images, Image};
pub use ktx2::{ZstdLevel, ZstdLevelError};
pub use layout::{face_paths, faces_base};
pub use manifest::{
    BrdfLutParams, ChainLevel, ChainParams, InputGrid, LobeName, Manifest, ManifestGltfIbl,
    ManifestOutput, ManifestSun, OutputKind, OutputLayout, OutputMethod, Params, PrefilterParams,
    ReducedProvenance, RunMethod, ShExportFiles, ShProvenance, ShSettings,
};
pub use openexr::{is_half, round_to_half};
pub use options::{ExrCompression, Format, Layout, Limits, ReadOptions, WriteOptions};
pub use table::write_table;

use crate::envmap::{resample, EnvMap, Grid};

/// The face rule of every cube file this crate writes and reads (see the
/// module documentation), as `manifest.json` records it in `cube_rule`:
/// the left-handed table, a texel holding the world direction mirrored in x.
pub const CUBE_RULE: &str = "lh-mirror-x";
use atomic::Staged;
use raster::{Raster, View};
use std::borrow::Cow;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Reads the map at `path`: the format from the extension, the layout from
/// `opts.layout` (detected from the aspect when `None`), sizes checked
/// against `opts.limits` before allocating.
///
/// For [`Layout::Faces`], `path` is the base path or any one of the six
/// face paths; all six must exist, be square and have one size.
pub fn read_map(path: &Path, opts: &ReadOptions) -> Result<EnvMap, IoError> {
    read_map_and_layout(path, opts).map(|(map, _)| map)
}

/// [`read_map`], with the layout the map was read in: [`Layout::Cube`]
/// for a container, the faces layout for a face-named square image or
/// when asked, else the one the image's aspect (or `opts.layout`) gives.
pub fn read_map_and_layout(path: &Path, opts: &ReadOptions) -> Result<(EnvMap, Layout), IoError> {
    if path.is_dir() {
        return Err(IoError::Open {
            path: path.to_path_buf(),
            source: std::io::Error::other("it is a folder, not a file"),
        });
    }
    let format = Format::from_path(path)?;
    if format.is_container() {
        let mut levels = read_levels(path, opts)?;
        return Ok((levels.swap_remove(0), Layout::Cube));
    }
    if opts.layout == Some(Layout::Cube) {
        return Err(IoError::layout(
            path,
            "the cube layout is that of .ktx2 and .dds files".to_string(),
        ));
    }
    if opts.layout == Some(Layout::Faces) {
        let paths = face_paths(&layout::faces_base(path));
        let mut faces = Vec::with_capacity(paths.len());
        for p in &paths {
            faces.push(read_raster(p, format, &opts.limits)?);
        }
        return Ok((layout::cube_from_faces(&paths, faces)?, Layout::Faces));
    }
    let raster = read_raster(path, format, &opts.limits)?;
    if opts.layout.is_none() && raster.width == raster.height && layout::faces_base(path) != path {
        // A square image named as one of six faces (`name_pz.exr`): the
        // cube of all six, as if the faces layout had been given.
        let faces = ReadOptions {
            layout: Some(Layout::Faces),
            ..*opts
        };
        return read_map_and_layout(path, &faces);
    }
    let layout = layout::single_file_layout(path, raster.width, raster.height, opts.layout)?;
    let map = match layout {
        Layout::Equirect | Layout::Faces | Layout::Cube => {
            layout::equirect_from_raster(path, raster)?
        }
        arranged => layout::cube_from_arranged(arranged, path, &raster)?,
    };
    Ok((map, layout))
}

/// Every level of the map at `path`, largest first: a `.ktx2` or `.dds`
/// cube map's whole chain, or the one map of any other file.
pub fn read_levels(path: &Path, opts: &ReadOptions) -> Result<Vec<EnvMap>, IoError> {
    let format = Format::from_path(path)?;
    if !format.is_container() {
        return Ok(vec![read_map(path, opts)?]);
    }
    if let Some(other) = opts.layout.filter(|&l| l != Layout::Cube) {
        return Err(IoError::layout(
            path,
            format!(
                "a .{} file holds a cube map, not the {other:?} layout",
                format.extension()
            ),
        ));
    }
    if path.is_dir() {
        return Err(IoError::Open {
            path: path.to_path_buf(),
            source: std::io::Error::other("it is a folder, not a file"),
        });
    }
    match format {
        Format::Ktx2 => ktx2::read(path, &opts.limits),
        _ => dds::read(path, &opts.limits),
    }
}

/// Writes the cube-map chain `levels` (level `m` a cube of side
/// `max(1, N >> m)`) into one `.ktx2` or `.dds` file at `path`, texels as
/// `texel` says (every encoding in both containers); `keys` go into a KTX2 file's
/// key-value data (keys that sort after `KTXwriter`, which names this
/// tool). Atomic, as every write.
pub fn write_levels(
    levels: &[EnvMap],
    path: &Path,
    texel: TexelFormat,
    keys: &[(String, String)],
) -> Result<PathBuf, IoError> {
    let opts = WriteOptions {
        layout: Layout::Cube,
        encoding: Some(texel),
        ..WriteOptions::default()
    };
    write_levels_with(levels, path, &opts, keys)
}

/// [`write_levels`] with the container's options of `opts`: its texels
/// ([`WriteOptions::texel_format`]) and, for KTX2, its Zstandard level
/// ([`WriteOptions::zstd`]; a `.dds` file refuses one). The layout,
/// exposure and EXR compression do not apply to a chain.
pub fn write_levels_with(
    levels: &[EnvMap],
    path: &Path,
    opts: &WriteOptions,
    keys: &[(String, String)],
) -> Result<PathBuf, IoError> {
    let format = Format::from_path(path)?;
    check_zstd(path, format, opts)?;
    let texel = opts.texel_format();
    match format {
        Format::Ktx2 => write_atomic(path, |w| {
            ktx2::encode(w, path, levels, texel, opts.zstd, keys)
        })?,
        Format::Dds => write_atomic(path, |w| dds::encode(w, path, levels, texel))?,
        _ => {
            return Err(IoError::unsupported(
                path,
                "a chain of levels goes into a .ktx2 or .dds file",
            ))
        }
    }
    Ok(path.to_path_buf())
}

/// Zstandard supercompression is KTX2's: any other format refuses a
/// level.
fn check_zstd(path: &Path, format: Format, opts: &WriteOptions) -> Result<(), IoError> {
    match opts.zstd {
        Some(level) if format != Format::Ktx2 => Err(IoError::unsupported(
            path,
            format!(
                "Zstandard supercompression (level {level}) is a KTX2 scheme; a .{} file has none",
                format.extension()
            ),
        )),
        _ => Ok(()),
    }
}

/// Writes `map` in `layout`, returns the paths written (one file, or six for Faces).
///
/// The extension of `path` chooses the format (`.jpg` is refused); for
/// [`Layout::Faces`], `path` is the base of [`face_paths`]. The map is
/// resampled when its grid does not match the layout (see the module
/// documentation). `opts.half` only affects EXR, `opts.exposure_ev` only
/// PNG; `opts.zstd` supercompresses a KTX2 file's levels and any other
/// format refuses it.
pub fn write_map(map: &EnvMap, path: &Path, opts: &WriteOptions) -> Result<Vec<PathBuf>, IoError> {
    let format = Format::from_path(path)?;
    if format == Format::Jpeg {
        return Err(IoError::unsupported(
            path,
            "writing JPEG (write .exr or .hdr, or .png for a preview)",
        ));
    }
    check_zstd(path, format, opts)?;
    if format.is_container() != (opts.layout == Layout::Cube) {
        let why = if format.is_container() {
            format!(
                "a .{} file holds a cube map (the cube layout), not the {:?} layout",
                format.extension(),
                opts.layout
            )
        } else {
            "the cube layout is that of .ktx2 and .dds files".to_string()
        };
        return Err(IoError::unsupported(path, why));
    }
    match opts.layout {
        Layout::Cube => {
            let map = as_cube(map);
            write_levels_with(std::slice::from_ref(&*map), path, opts, &[])?;
            Ok(vec![path.to_path_buf()])
        }
        Layout::Equirect => {
            let map = as_equirect(map);
            let view = View {
                width: map.grid().row_len(),
                height: map.grid().rows(),
                texels: map.texels(),
            };
            write_atomic(path, |w| encode(format, w, view, opts, path))?;
            Ok(vec![path.to_path_buf()])
        }
        arranged @ (Layout::Cross | Layout::VCross | Layout::HStrip | Layout::VStrip) => {
            let map = as_cube(map);
            let image = layout::arranged_from_cube(arranged, map.grid().side(), map.texels());
            write_atomic(path, |w| encode(format, w, image.view(), opts, path))?;
            Ok(vec![path.to_path_buf()])
        }
        Layout::Faces => {
            let map = as_cube(map);
            let n = map.grid().side();
            let disk = layout::mirrored_in_x(n, map.texels());
            let paths = face_paths(path);
            let mut staged = Vec::with_capacity(paths.len());
            for (k, p) in paths.iter().enumerate() {
                let mut s = Staged::create(p)?;
                encode(format, s.writer()?, layout::face_view(n, &disk, k), opts, p)?;
                s.finish()?;
                staged.push(s);
            }
            // Dropping the rest on an error removes their temporaries.
            for s in staged {
                s.commit()?;
            }
            Ok(paths.to_vec())
        }
    }
}

/// `map` on an equirect grid: itself, or a cube of face `N` resampled to
/// height `2N`.
fn as_equirect(map: &EnvMap) -> Cow<'_, EnvMap> {
    match map.grid() {
        Grid::Equirect { .. } => Cow::Borrowed(map),
        Grid::Cube { size } => Cow::Owned(resample(map, Grid::equirect(2 * size))),
    }
}

/// `map` on a cube grid: itself, or an equirect map of height `H`
/// resampled to faces of `H / 2` (at least 1).
fn as_cube(map: &EnvMap) -> Cow<'_, EnvMap> {
    match map.grid() {
        Grid::Cube { .. } => Cow::Borrowed(map),
        Grid::Equirect { height, .. } => Cow::Owned(resample(
            map,
            Grid::Cube {
                size: (height / 2).max(1),
            },
        )),
    }
}

/// One image file, decoded to linear RGB, layout not yet interpreted.
fn read_raster(path: &Path, format: Format, limits: &Limits) -> Result<Raster, IoError> {
    match format {
        Format::Hdr => hdr::read(path, limits),
        Format::Exr => openexr::read(path, limits),
        Format::Png => ldr::read(path, ldr::Ldr::Png, limits),
        Format::Jpeg => ldr::read(path, ldr::Ldr::Jpeg, limits),
        Format::Env => Err(IoError::unsupported(path, "reading Babylon.js .env files")),
        Format::Ktx2 | Format::Dds => unreachable!("containers are read as levels"),
    }
}

/// Encodes one image; errors name `path`, the target.
fn encode(
    format: Format,
    w: &mut BufWriter<File>,
    img: View<'_>,
    opts: &WriteOptions,
    path: &Path,
) -> Result<(), IoError> {
    match format {
        Format::Hdr => hdr::encode(w, img).map_err(|e| IoError::write(path, e)),
        Format::Exr => openexr::encode(w, img, opts.half, opts.exr_compression, path),
        Format::Png => ldr::encode_png(w, img, opts.exposure_ev, path),
        Format::Jpeg => Err(IoError::unsupported(path, "writing JPEG")),
        Format::Env => Err(IoError::unsupported(
            path,
            "a .env file holds a whole chain of levels and its irradiance (write_env)",
        )),
        Format::Ktx2 | Format::Dds => unreachable!("containers are written as levels"),
    }
}

/// Opens a file to read: [`IoError::Open`] if it cannot be opened or is a
/// directory, [`IoError::NotAFile`] if it is a device, a pipe or a socket,
/// [`IoError::Empty`] if it has no bytes.
///
/// The kind of file is asked of the path before it is opened, because
/// opening a FIFO for reading waits for a writer (a tool would hang), and
/// asked again of the open file, which may not be the one the path named
/// a moment before.
pub(crate) fn open_for_read(path: &Path) -> Result<File, IoError> {
    let open_error = |source| IoError::Open {
        path: path.to_path_buf(),
        source,
    };
    let check = |meta: &std::fs::Metadata| {
        if meta.is_dir() {
            return Err(open_error(std::io::Error::from(
                std::io::ErrorKind::IsADirectory,
            )));
        }
        if !meta.is_file() {
            return Err(IoError::NotAFile {
                path: path.to_path_buf(),
                kind: file_kind(meta),
            });
        }
        Ok(())
    };
    check(&std::fs::metadata(path).map_err(open_error)?)?;
    let file = File::open(path).map_err(open_error)?;
    let meta = file.metadata().map_err(|e| IoError::read(path, e))?;
    check(&meta)?;
    if meta.len() == 0 {
        return Err(IoError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(file)
}

/// What a path that is not a regular file names, for [`IoError::NotAFile`].
fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a pipe";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    let _ = meta;
    "not a file"
}

/// Reads a whole small file (a JSON document, a log, a mesh buffer) that
/// should hold at most `limit` bytes: a regular file, not empty, refused
/// from its size before reading when it is larger, and never read past
/// `limit + 1` bytes should it grow while read. `what` names what it should
/// hold, for the error.
pub fn read_bounded(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, IoError> {
    use std::io::Read;
    let file = open_for_read(path)?;
    let size = file.metadata().map_err(|e| IoError::read(path, e))?.len();
    let too_large = |size| IoError::TooLarge {
        path: path.to_path_buf(),
        size,
        limit,
        what,
    };
    if size > limit {
        return Err(too_large(size));
    }
    let mut data = Vec::with_capacity(size as usize);
    file.take(limit + 1)
        .read_to_end(&mut data)
        .map_err(|e| IoError::read(path, e))?;
    if data.len() as u64 > limit {
        return Err(too_large(data.len() as u64));
    }
    Ok(data)
}

/// [`read_bounded`] for a text file: its bytes must be UTF-8.
pub fn read_text_bounded(path: &Path, limit: u64, what: &'static str) -> Result<String, IoError> {
    String::from_utf8(read_bounded(path, limit, what)?).map_err(|e| {
        IoError::decode(
            path,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// Runs a third-party decoder so that a panic on malformed bytes becomes
/// one line of error instead of ending the program, and prints nothing
/// ([`guard::quietly`]).
fn guard_decoder<T>(path: &Path, f: impl FnOnce() -> Result<T, IoError>) -> Result<T, IoError> {
    guard::quietly(f).unwrap_or_else(|said| {
        Err(IoError::decode(
            path,
            format!("the decoder failed on malformed data (a bug in the decoder: {said})"),
        ))
    })
}

#[cfg(test)]
mod tests;
