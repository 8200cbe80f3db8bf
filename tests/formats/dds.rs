//! DDS cube maps: written by the library, read back by the `ddsfile` crate
//! (not the library's reader), faces checked against CONVENTIONS section 3
//! written out here; cmft's own DDS read by the library.

use super::{check_faces, direction_chain, disk_world_dir, texel_format};
use glam::DVec3;
use lightprobe::envmap::EnvMap;
use lightprobe::io::{read_levels, read_map, write_levels, ReadOptions};

#[test]
fn dds_faces_levels_and_header_as_the_ddsfile_crate_reads_them() {
    let tmp = crate::common::tempdir();
    let (n, count) = (8, 4);
    let chain = direction_chain(n, count);
    for half in [false, true] {
        let path = tmp.path().join(format!("chain_{half}.dds"));
        write_levels(&chain, &path, texel_format(half), &[]).unwrap();
        let dds = ddsfile::Dds::read(std::fs::File::open(&path).unwrap()).unwrap();
        let format = if half {
            ddsfile::DxgiFormat::R16G16B16A16_Float
        } else {
            ddsfile::DxgiFormat::R32G32B32A32_Float
        };
        assert_eq!(dds.get_dxgi_format(), Some(format));
        let h10 = dds.header10.as_ref().expect("a DX10 header");
        assert!(h10.misc_flag.contains(ddsfile::MiscFlag::TEXTURECUBE));
        assert_eq!(h10.array_size, 1);
        assert!(dds.header.caps2.contains(ddsfile::Caps2::CUBEMAP));
        assert!(dds.header.caps2.contains(ddsfile::Caps2::CUBEMAP_ALLFACES));
        assert_eq!((dds.get_width(), dds.get_height()), (n as u32, n as u32));
        assert_eq!(dds.get_num_mipmap_levels(), count as u32);
        assert_eq!(dds.get_num_array_layers(), 6);
        let texel = if half { 8 } else { 16 };
        // Face after face, each face's levels inside it, largest first.
        let layers: Vec<&[u8]> = (0..6).map(|k| dds.get_data(k).unwrap()).collect();
        let mut within = 0;
        for m in 0..count {
            let side = (n >> m).max(1);
            let face_len = side * side * texel;
            let faces: Vec<&[u8]> = layers
                .iter()
                .map(|l| &l[within..within + face_len])
                .collect();
            check_faces(&faces, side, m, half);
            within += face_len;
        }
        assert_eq!(layers[0].len(), within);
        let back = read_levels(&path, &ReadOptions::default()).unwrap();
        assert_eq!(back.len(), count);
        if !half {
            assert_eq!(back, chain);
        }
    }
}

/// cmft's own DDS of the bundled probe (`tests/data/README.md`): a legacy
/// header, FourCC 113, seven box-filtered levels; level 0 read under the
/// face rule is the probe turned 90 degrees about +Y (median 1.1 %).
#[test]
fn cmft_dds_reads_as_the_probe_turned_about_y() {
    let root = crate::common::in_repo("");
    let path = root.join("tests/data/venice_cmft_cube64.dds");
    let levels = read_levels(&path, &ReadOptions::default()).unwrap();
    let sides: Vec<usize> = levels.iter().map(|l| l.grid().side()).collect();
    assert_eq!(sides, [64, 32, 16, 8, 4, 2, 1]);
    let probe = read_map(
        &root.join("samples/venice_sunset_1k.hdr"),
        &ReadOptions::default(),
    )
    .unwrap();
    let level0 = read_map(&path, &ReadOptions::default()).unwrap();
    assert_eq!(level0, levels[0]);
    let median = |turn: &dyn Fn(DVec3) -> DVec3| {
        let mut diffs = Vec::new();
        for k in 0..6 {
            for j in 0..64 {
                for i in 0..64 {
                    let w = disk_world_dir(k, i, j, 64);
                    let (x, y) = (level0.sample(w), probe.sample(turn(w)));
                    let num: f32 = (0..3).map(|c| (x[c] - y[c]).abs()).sum();
                    let den: f32 = (0..3).map(|c| y[c].abs()).sum();
                    diffs.push(num / den.max(1e-12));
                }
            }
        }
        diffs.sort_by(f32::total_cmp);
        diffs[diffs.len() / 2]
    };
    let rule = median(&|w| DVec3::new(w.z, w.y, -w.x));
    assert!(rule < 0.015, "{rule}");
    let opposite = median(&|w| DVec3::new(-w.z, w.y, w.x));
    assert!(opposite > 0.3, "{opposite}");
    // Each box-filtered level's mean is level 0's (solid angles aside, to
    // a percent): the levels are read in the right places.
    let mean =
        |m: &EnvMap| m.texels().iter().map(|t| t[1] as f64).sum::<f64>() / m.texels().len() as f64;
    for level in &levels[1..] {
        let ratio = mean(level) / mean(&levels[0]);
        assert!(
            (ratio - 1.0).abs() < 0.01,
            "{}: {ratio}",
            level.grid().side()
        );
    }
}
