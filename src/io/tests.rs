//! Tests of the whole read/write path: layouts through real files, atomic
//! writes of the tools' outputs, and the shared probe collection.

use super::atomic::leftovers;
use super::layout::CROSS_CELLS;
use super::*;
use crate::envmap::Rgb;

/// A cube map whose texel (i, j) of face k holds (k + 1, i, j + 0.5):
/// every texel distinct, so any misplacement shows.
fn marked_cube(n: usize) -> EnvMap {
    let texels = (0..6 * n * n)
        .map(|t| {
            let (k, i, j) = (t / (n * n), t % n, (t / n) % n);
            [k as f32 + 1.0, i as f32, j as f32 + 0.5]
        })
        .collect();
    EnvMap::new(Grid::Cube { size: n }, texels).unwrap()
}

fn equirect(width: usize, f: impl Fn(usize) -> Rgb) -> EnvMap {
    let grid = Grid::Equirect {
        width,
        height: width / 2,
    };
    EnvMap::new(grid, (0..grid.len()).map(f).collect()).unwrap()
}

#[test]
fn a_cube_written_as_a_cross_reads_back_identical() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cross.exr");
    let n = 5;
    let cube = marked_cube(n);
    let opts = WriteOptions {
        layout: Layout::Cross,
        ..WriteOptions::default()
    };
    assert_eq!(write_map(&cube, &path, &opts).unwrap(), vec![path.clone()]);

    // Each disk face's texel (1, 2) sits in its cell of the diagram and,
    // under the mirror in x of CONVENTIONS section 3, holds memory texel
    // (n - 2, 2) of the face named second (+X and -X trade places).
    let raw = read_raster(&path, Format::Exr, &Limits::default()).unwrap();
    assert_eq!((raw.width, raw.height), (4 * n, 3 * n));
    for (face, from, col, row) in CROSS_CELLS {
        let (i, j) = (1, 2);
        let got = raw.texels[(row * n + j) * 4 * n + col * n + i];
        let want = [from.index() as f32 + 1.0, (n - 1 - i) as f32, 2.5];
        assert_eq!(got, want, "{face:?}");
    }
    // An unused cell is black.
    assert_eq!(raw.texels[n * 4 * n - 1], [0.0; 3]);

    let back = read_map(&path, &ReadOptions::default()).unwrap();
    assert_eq!(back, cube);
    let explicit = ReadOptions {
        layout: Some(Layout::Cross),
        ..ReadOptions::default()
    };
    assert_eq!(read_map(&path, &explicit).unwrap(), cube);
    let wrong = ReadOptions {
        layout: Some(Layout::Equirect),
        ..ReadOptions::default()
    };
    assert!(matches!(
        read_map(&path, &wrong),
        Err(IoError::Layout { .. })
    ));
}

#[test]
fn faces_round_trip_through_six_files() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("env.exr");
    let cube = marked_cube(4);
    let opts = WriteOptions {
        layout: Layout::Faces,
        ..WriteOptions::default()
    };
    let written = write_map(&cube, &base, &opts).unwrap();
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "env_px.exr",
            "env_nx.exr",
            "env_py.exr",
            "env_ny.exr",
            "env_pz.exr",
            "env_nz.exr"
        ]
    );
    assert!(!base.exists());
    assert!(leftovers(dir.path()).is_empty());
    // Face 3 (-Y) is the file with suffix _ny, mirrored in x: its texel
    // (0, 0) is memory texel (3, 0) of -Y; _px holds memory -X.
    let ny = read_raster(&written[3], Format::Exr, &Limits::default()).unwrap();
    assert_eq!(ny.texels[0], [4.0, 3.0, 0.5]);
    let px = read_raster(&written[0], Format::Exr, &Limits::default()).unwrap();
    assert_eq!(px.texels[1], [2.0, 2.0, 0.5]);

    let faces = ReadOptions {
        layout: Some(Layout::Faces),
        ..ReadOptions::default()
    };
    assert_eq!(read_map(&base, &faces).unwrap(), cube);
    assert_eq!(read_map(&written[4], &faces).unwrap(), cube);
    // Without a layout, any one face's name finds the six.
    for face in &written {
        assert_eq!(read_map(face, &ReadOptions::default()).unwrap(), cube);
    }
    // A square image named otherwise is still no layout.
    let square = dir.path().join("square.exr");
    std::fs::copy(&written[0], &square).unwrap();
    let e = read_map(&square, &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, IoError::Layout { .. }), "{e}");
}

#[test]
fn bad_face_sets_name_the_bad_file() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("f.hdr");
    let opts = WriteOptions {
        layout: Layout::Faces,
        ..WriteOptions::default()
    };
    let paths = write_map(&marked_cube(4), &base, &opts).unwrap();
    let faces = ReadOptions {
        layout: Some(Layout::Faces),
        ..ReadOptions::default()
    };

    // A face of another size.
    let other = equirect(8, |_| [1.0; 3]);
    let eq = WriteOptions::default();
    write_map(&other, &dir.path().join("tmp.hdr"), &eq).unwrap();
    std::fs::rename(dir.path().join("tmp.hdr"), &paths[2]).unwrap();
    let e = read_map(&base, &faces).unwrap_err();
    assert!(matches!(e, IoError::Layout { .. }), "{e}");
    assert_eq!(e.path(), paths[2]);
    assert!(e.to_string().contains("face is 8x4, not square"), "{e}");

    // A missing face.
    std::fs::remove_file(&paths[2]).unwrap();
    let e = read_map(&base, &faces).unwrap_err();
    assert!(matches!(e, IoError::Open { .. }), "{e}");
    assert_eq!(e.path(), paths[2]);

    // Square but a different size.
    write_map(&marked_cube(3), &dir.path().join("small.hdr"), &opts).unwrap();
    std::fs::rename(dir.path().join("small_py.hdr"), &paths[2]).unwrap();
    let e = read_map(&base, &faces).unwrap_err();
    assert!(e.to_string().contains("face is 3x3 but"), "{e}");
    assert_eq!(e.path(), paths[2]);
}

#[test]
fn layouts_are_detected_from_the_aspect() {
    let dir = tempfile::tempdir().unwrap();
    let lim = Limits::default();
    let write_raw = |name: &str, w: usize, h: usize| {
        let path = dir.path().join(name);
        let texels = vec![[0.5f32; 3]; w * h];
        let view = View {
            width: w,
            height: h,
            texels: &texels,
        };
        write_atomic(&path, |f| {
            hdr::encode(f, view).map_err(|e| IoError::write(&path, e))
        })
        .unwrap();
        path
    };
    let odd = write_raw("probe.hdr", 1000, 512);
    let e = read_map(&odd, &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, IoError::Layout { .. }), "{e}");
    assert_eq!(
        e.to_string(),
        format!(
            "{}: 1000x512 fits no layout: equirect is 2:1, a horizontal cross 4:3, \
             a vertical cross 3:4, a strip 6:1 or 1:6, and the file is not a square face \
             named *_px ... *_nz",
            odd.display()
        )
    );
    let eq = read_map(&write_raw("eq.hdr", 64, 32), &ReadOptions::default()).unwrap();
    assert_eq!(
        eq.grid(),
        Grid::Equirect {
            width: 64,
            height: 32
        }
    );
    let cross_path = write_raw("cross.hdr", 64, 48);
    let cube = read_map(&cross_path, &ReadOptions::default()).unwrap();
    assert_eq!(cube.grid(), Grid::Cube { size: 16 });
    let forced = ReadOptions {
        layout: Some(Layout::Equirect),
        limits: lim,
    };
    let e = read_map(&cross_path, &forced).unwrap_err();
    assert!(
        e.to_string()
            .ends_with("width 64 and height 48 are not 2N x N (equirect)"),
        "{e}"
    );
}

#[test]
fn grids_are_converted_to_the_layout_written() {
    let dir = tempfile::tempdir().unwrap();
    let cube = EnvMap::constant(Grid::Cube { size: 6 }, [0.25, 0.5, 2.0]);
    let path = dir.path().join("eq.exr");
    write_map(&cube, &path, &WriteOptions::default()).unwrap();
    let eq = read_map(&path, &ReadOptions::default()).unwrap();
    // Height 2N for a cube of N; a constant map stays constant.
    assert_eq!(
        eq.grid(),
        Grid::Equirect {
            width: 24,
            height: 12
        }
    );
    assert!(eq.texels().iter().all(|t| *t == [0.25, 0.5, 2.0]));

    let eq = EnvMap::constant(Grid::equirect(10), [1.0, 2.0, 3.0]);
    let path = dir.path().join("cross.exr");
    let cross = WriteOptions {
        layout: Layout::Cross,
        ..WriteOptions::default()
    };
    write_map(&eq, &path, &cross).unwrap();
    let cube = read_map(&path, &ReadOptions::default()).unwrap();
    assert_eq!(cube.grid(), Grid::Cube { size: 5 });
    assert!(cube.texels().iter().all(|t| *t == [1.0, 2.0, 3.0]));
}

#[test]
fn formats_round_trip_through_write_map_and_read_map() {
    let dir = tempfile::tempdir().unwrap();
    let map = equirect(32, |t| [t as f32 * 0.01, 1.0, 0.001 * (t % 13) as f32]);

    let exr = dir.path().join("m.exr");
    write_map(&map, &exr, &WriteOptions::default()).unwrap();
    assert_eq!(read_map(&exr, &ReadOptions::default()).unwrap(), map);

    let half = WriteOptions {
        half: true,
        ..WriteOptions::default()
    };
    let exr16 = dir.path().join("m16.EXR");
    write_map(&map, &exr16, &half).unwrap();
    let back = read_map(&exr16, &ReadOptions::default()).unwrap();
    for (a, b) in map.texels().iter().zip(back.texels()) {
        for c in 0..3 {
            // f16 rounding: 2^-11 relative, or an absolute 2^-25 (half the
            // smallest subnormal step) near zero.
            assert!((a[c] - b[c]).abs() <= a[c].abs() * 2f32.powi(-11) + 2f32.powi(-25));
        }
    }
    assert!(std::fs::metadata(&exr16).unwrap().len() < std::fs::metadata(&exr).unwrap().len());

    let hdr = dir.path().join("m.hdr");
    write_map(&map, &hdr, &WriteOptions::default()).unwrap();
    let back = read_map(&hdr, &ReadOptions::default()).unwrap();
    for (a, b) in map.texels().iter().zip(back.texels()) {
        let max = a[0].max(a[1]).max(a[2]);
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() <= max / 256.0, "{a:?} {b:?}");
        }
    }

    // A preview: exact sRGB codes come back as themselves.
    let code = |k: usize| ldr::srgb_to_linear(k as f64 / 255.0) as f32;
    let coded = equirect(32, |t| [code(t % 256), code(255 - t % 256), code(128)]);
    let png = dir.path().join("m.png");
    write_map(&coded, &png, &WriteOptions::default()).unwrap();
    assert_eq!(read_map(&png, &ReadOptions::default()).unwrap(), coded);
    assert!(leftovers(dir.path()).is_empty());
}

#[test]
fn jpeg_is_not_written_and_nothing_appears() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.jpg");
    let e = write_map(
        &EnvMap::constant(Grid::equirect(2), [1.0; 3]),
        &path,
        &WriteOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
    assert!(!path.exists());
    let e = write_map(
        &EnvMap::constant(Grid::equirect(2), [1.0; 3]),
        &dir.path().join("x.tga"),
        &WriteOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, IoError::Extension { .. }), "{e}");
}

#[test]
fn unwritable_targets_fail_cleanly() {
    // Tests may run as root, which permissions do not stop: use a folder
    // that is a regular file, and one that does not exist.
    let dir = tempfile::tempdir().unwrap();
    let map = EnvMap::constant(Grid::equirect(4), [1.0; 3]);
    let file = dir.path().join("not-a-folder");
    std::fs::write(&file, b"x").unwrap();
    for layout in [Layout::Equirect, Layout::Cross, Layout::Faces] {
        let opts = WriteOptions {
            layout,
            ..WriteOptions::default()
        };
        for target in [
            file.join("irradiance.exr"),
            dir.path().join("missing/irradiance.exr"),
        ] {
            let e = write_map(&map, &target, &opts).unwrap_err();
            assert!(matches!(e, IoError::Write { .. }), "{e}");
            let named = if layout == Layout::Faces {
                face_paths(&target)[0].clone()
            } else {
                target.clone()
            };
            assert!(
                e.to_string()
                    .starts_with(&format!("{}: cannot write: ", named.display())),
                "{e}"
            );
        }
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn a_face_that_cannot_be_renamed_leaves_no_temporaries() {
    // The -Z target is a non-empty folder, so its rename fails; the faces
    // renamed before it are in place (documented), the rest are cleaned up.
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("s.hdr");
    let blocker = face_paths(&base)[5].clone();
    std::fs::create_dir(&blocker).unwrap();
    std::fs::write(blocker.join("keep"), b"k").unwrap();
    let opts = WriteOptions {
        layout: Layout::Faces,
        ..WriteOptions::default()
    };
    let e = write_map(&marked_cube(2), &base, &opts).unwrap_err();
    assert!(matches!(e, IoError::Write { .. }), "{e}");
    assert_eq!(e.path(), blocker);
    assert!(leftovers(dir.path()).is_empty());
    assert_eq!(std::fs::read(blocker.join("keep")).unwrap(), b"k");
}

#[test]
fn open_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.hdr");
    let e = read_map(&missing, &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, IoError::Open { .. }), "{e}");
    assert!(
        e.to_string()
            .starts_with(&format!("{}: cannot open: ", missing.display())),
        "{e}"
    );
    let folder = dir.path().join("folder.exr");
    std::fs::create_dir(&folder).unwrap();
    assert!(matches!(
        read_map(&folder, &ReadOptions::default()),
        Err(IoError::Open { .. })
    ));
    let empty = dir.path().join("empty.hdr");
    std::fs::write(&empty, b"").unwrap();
    let e = read_map(&empty, &ReadOptions::default()).unwrap_err();
    assert_eq!(e.to_string(), format!("{}: empty file", empty.display()));
}

/// The project's shared test data, or `None` (with the reason printed)
/// when this checkout has none.
fn shared_data() -> Option<PathBuf> {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data"));
    if dir.join("probes").is_dir() {
        Some(dir)
    } else {
        eprintln!("skipped: ../shared/data absent ({})", dir.display());
        None
    }
}

fn all_finite(map: &EnvMap) -> bool {
    map.texels().iter().flatten().all(|v| v.is_finite())
}

#[test]
fn shared_radiance_probes_read() {
    let Some(data) = shared_data() else { return };
    let names = [
        "venice_sunset",
        "lebombo",
        "studio_small_03",
        "forest_slope",
        "potsdamer_platz",
        "rooitou_park",
    ];
    for name in names {
        let path = data.join(format!("probes/polyhaven_1k/{name}_1k.hdr"));
        let before = std::fs::metadata(&path).unwrap().modified().unwrap();
        let map = read_map(&path, &ReadOptions::default()).unwrap();
        assert_eq!(
            map.grid(),
            Grid::Equirect {
                width: 1024,
                height: 512
            },
            "{name}"
        );
        assert!(all_finite(&map), "{name}");
        assert!(map.texels().iter().flatten().all(|v| *v >= 0.0), "{name}");
        assert_eq!(
            std::fs::metadata(&path).unwrap().modified().unwrap(),
            before
        );
    }
    // rooitou_park: the hard sun of the manifest, peak about 6.5e4.
    let sun = read_map(
        &data.join("probes/polyhaven_1k/rooitou_park_1k.hdr"),
        &ReadOptions::default(),
    )
    .unwrap();
    let peak = sun.texels().iter().flatten().fold(0.0f32, |a, &b| a.max(b));
    assert!((3e4..1.3e5).contains(&peak), "peak {peak}");
    for name in ["ennis", "grace", "pisa", "uffizi", "wells"] {
        let path = data.join(format!("probes/probulator_256/{name}.hdr"));
        let map = read_map(&path, &ReadOptions::default()).unwrap();
        assert_eq!(map.grid(), Grid::equirect(128), "{name}");
        assert!(all_finite(&map), "{name}");
    }
}

#[test]
fn shared_exr_probes_read() {
    let Some(data) = shared_data() else { return };
    for name in ["sunset", "courtyard", "forest", "studio"] {
        let path = data.join(format!("probes/blender_world_1k/{name}.exr"));
        let map = read_map(&path, &ReadOptions::default()).unwrap();
        assert_eq!(map.grid(), Grid::equirect(512), "{name}");
        assert!(all_finite(&map), "{name}");
    }
    // The pmndrs copies hold large negative pixels: passed through as is.
    for name in ["park", "esplanade", "sky"] {
        let path = data.join(format!("probes/pmndrs_512/{name}.exr"));
        let map = read_map(&path, &ReadOptions::default()).unwrap();
        assert_eq!(map.grid(), Grid::equirect(256), "{name}");
    }
    let park = read_map(
        &data.join("probes/pmndrs_512/park.exr"),
        &ReadOptions::default(),
    )
    .unwrap();
    let min = park
        .texels()
        .iter()
        .flatten()
        .fold(0.0f32, |a, &b| a.min(b));
    assert!(min < 0.0, "park.exr min {min}");
}

#[test]
fn dwab_decodes_close_to_the_reference_decoder() {
    // MANIFEST: blender_world_1k/studio.exr is the reference OpenEXR
    // decoder's output for dwab/studio_dwab.exr, rewritten losslessly; the
    // exr crate's DWAB decoder differs by at most about 0.44, with a mean
    // absolute difference of about 6e-7.
    // Both files are bundled in tests/data.
    let data = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data"));
    let opts = ReadOptions::default();
    let dwab = read_map(&data.join("studio_dwab.exr"), &opts).unwrap();
    let zip = read_map(&data.join("studio.exr"), &opts).unwrap();
    assert_eq!(dwab.grid(), zip.grid());
    let (mut max, mut sum) = (0.0f64, 0.0f64);
    for (a, b) in dwab.texels().iter().zip(zip.texels()) {
        for c in 0..3 {
            let d = (f64::from(a[c]) - f64::from(b[c])).abs();
            max = max.max(d);
            sum += d;
        }
    }
    let mean = sum / (3 * dwab.texels().len()) as f64;
    eprintln!("DWAB vs reference: max {max:.4}, mean {mean:.3e}");
    assert!(max <= 0.44, "max abs difference {max}");
    assert!(mean <= 1e-6, "mean abs difference {mean}");
}

#[test]
fn the_hdr_and_exr_sunsets_agree() {
    // MANIFEST: blender_world_1k/sunset.exr is the scene of
    // venice_sunset_1k.hdr, so our RGBE reader (orientation, runs, decode
    // rule) is checked against an independent EXR path. Measured: totals
    // within 0.5 %, median per-channel relative difference 0.46 % (the
    // EXR's maker decoded RGBE without the + 0.5, biasing it low), and the
    // image flipped upside down differs over 100 times more.
    // Both files are bundled (samples/ and tests/data).
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let o = ReadOptions::default();
    let hdr = read_map(&root.join("samples/venice_sunset_1k.hdr"), &o).unwrap();
    let exr = read_map(&root.join("tests/data/sunset.exr"), &o).unwrap();
    assert_eq!(hdr.grid(), exr.grid());
    let (w, h) = (hdr.grid().row_len(), hdr.grid().rows());
    let (mut total_hdr, mut total_exr) = (0.0f64, 0.0f64);
    let (mut same, mut flipped) = (0.0f64, 0.0f64);
    let mut rel = Vec::new();
    for j in 0..h {
        for i in 0..w {
            let (a, b) = (hdr.texels()[j * w + i], exr.texels()[j * w + i]);
            let b_flipped = exr.texels()[(h - 1 - j) * w + i];
            for c in 0..3 {
                let (a, b) = (f64::from(a[c]), f64::from(b[c]));
                total_hdr += a;
                total_exr += b;
                same += (a - b).abs();
                flipped += (a - f64::from(b_flipped[c])).abs();
                if b > 0.01 {
                    rel.push((a - b) / b);
                }
            }
        }
    }
    rel.sort_by(f64::total_cmp);
    let median = rel[rel.len() / 2];
    assert!(
        (total_hdr / total_exr - 1.0).abs() < 0.01,
        "{total_hdr} vs {total_exr}"
    );
    assert!(median.abs() < 0.01, "median relative difference {median}");
    assert!(flipped > 50.0 * same, "{same} vs flipped {flipped}");
}

#[test]
fn bounded_reads_refuse_devices_and_files_past_their_limit() {
    let dir = tempfile::tempdir().unwrap();
    let small = dir.path().join("small.csv");
    std::fs::write(&small, b"0123456789").unwrap();
    // Exactly at the limit reads; one byte under it is refused from the size.
    assert_eq!(read_bounded(&small, 10, "a log").unwrap(), b"0123456789");
    let err = read_bounded(&small, 9, "a log").unwrap_err();
    assert!(
        matches!(
            err,
            IoError::TooLarge {
                size: 10,
                limit: 9,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(
        err.to_string(),
        format!(
            "{}: 10 bytes, more than the 9 a log can take",
            small.display()
        )
    );
    #[cfg(unix)]
    {
        // A device would be read until memory ran out; it is refused unread.
        let err = read_bounded(Path::new("/dev/zero"), 1 << 20, "a log").unwrap_err();
        assert_eq!(
            err.to_string(),
            "/dev/zero: not a regular file (a character device)"
        );
        let link = dir.path().join("zero.bin");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        assert!(matches!(
            read_bounded(&link, 1 << 20, "a log"),
            Err(IoError::NotAFile { .. })
        ));
        // Every reader of the module shares the rule.
        let hdr = dir.path().join("zero.hdr");
        std::os::unix::fs::symlink("/dev/zero", &hdr).unwrap();
        let err = read_image(&hdr, &Limits::default()).unwrap_err();
        assert!(matches!(err, IoError::NotAFile { .. }), "{err}");
        // A FIFO without a writer: opening it to read would wait forever,
        // so it is refused from the path, unopened (this test would hang).
        let fifo = dir.path().join("pipe.json");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success());
        if made {
            let err = read_bounded(&fifo, 1 << 20, "a log").unwrap_err();
            assert_eq!(
                err.to_string(),
                format!("{}: not a regular file (a pipe)", fifo.display())
            );
        }
    }
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, [b'{', 0xff, b'}']).unwrap();
    assert!(read_text_bounded(&bad, 100, "a document")
        .unwrap_err()
        .to_string()
        .contains("not UTF-8"));
}

/// A panic inside a guarded image or EXR decoder is one line of error
/// naming the file and prints nothing, even with backtraces asked for
/// (run again as a child process, where the printing can be seen).
#[test]
fn a_panic_in_a_map_decoder_is_one_line_and_prints_nothing() {
    const CHILD: &str = "LIGHTPROBE_IO_GUARD_CHILD";
    let name = "io::tests::a_panic_in_a_map_decoder_is_one_line_and_prints_nothing";
    if std::env::var_os(CHILD).is_some() {
        let e = guard_decoder::<()>(Path::new("x.exr"), || panic!("bad\nchunk"));
        eprintln!("RESULT {}", e.unwrap_err());
        return;
    }
    let result = guard::child_result(name, CHILD);
    assert!(
        result.starts_with("x.exr: corrupt: the decoder failed") && result.contains("bad chunk"),
        "{result}"
    );
}
