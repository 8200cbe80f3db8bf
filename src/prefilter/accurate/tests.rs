//! The accurate method's own checks: the texel radius per grid, the tiles'
//! cover of every texel their members can keep, the tile side's rule.

#[test]
fn the_texel_radius_is_kept_per_grid() {
    // On paper: a 1-texel cube face reaches from its centre to a
    // corner, acos(1 / sqrt 3); a 2 x 1 equirect texel from the
    // equator to the poles, pi / 2.
    let face = max_texel_radius(Grid::Cube { size: 1 });
    assert!(
        (face - (1.0f64 / 3.0).sqrt().acos()).abs() < 1e-12,
        "{face}"
    );
    let half = max_texel_radius(Grid::equirect(1));
    assert!((half - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{half}");
    // Asked again, in any order, each grid gets its own.
    for grid in [
        Grid::Cube { size: 8 },
        Grid::equirect(8),
        Grid::Cube { size: 1 },
        Grid::Cube { size: 8 },
    ] {
        assert_eq!(max_texel_radius(grid), texel_radius_over(grid));
    }
}

use super::source::{max_texel_radius, texel_radius_over};
use super::tile::GATHER_MARGIN;
use super::*;
use crate::envmap::EnvMap;
use proptest::prelude::*;
use std::collections::HashSet;

/// A texel's key: the bits of its stored direction (distinct texels of
/// these small grids have distinct directions).
fn key(source: &Source, t: usize) -> [u32; 3] {
    source.dir.each_ref().map(|v| v[t].to_bits())
}

/// The tile of `members` gathers every texel that the kernel could keep
/// for any of them, each once: with `cmin` the kernel keeps `c_f32 >=
/// cmin`, and `c_f32` is within 5e-7 of the exact cosine (bounds.rs),
/// so every texel with `c >= cmin - 5e-7` for some member must be in.
/// On a cube, where the cap (`k > 0`) meets each face row in one
/// interval, the runs are trimmed to it: no gathered centre lies
/// outside it by more than the margin. (An equirect span that bounds.rs
/// widens to the whole row keeps the row: conservative, a few texels
/// looser.)
fn check_tile(input: &EnvMap, members: &[DVec3], cmin: f64) -> Result<(), TestCaseError> {
    let cube = matches!(input.grid(), Grid::Cube { .. });
    let source = Source::new(input);
    let (centre, tile_cos) = tile_cap(members.iter().copied(), cmin - COS_MARGIN);
    let mut tile = Tile::default();
    tile.gather(&source, centre, tile_cos, false, &mut Vec::new());
    let mut gathered = HashSet::new();
    let mut count = tile.len;
    for i in 0..tile.len {
        gathered.insert(tile.dir.each_ref().map(|v| v[i].to_bits()));
        let d = DVec3::new(
            tile.dir[0][i] as f64,
            tile.dir[1][i] as f64,
            tile.dir[2][i] as f64,
        );
        if let Some(k) = tile_cos.filter(|&k| k > 0.0 && cube) {
            prop_assert!(d.dot(centre) >= k - 2.0 * GATHER_MARGIN, "untrimmed texel");
        }
    }
    for (span, _) in &tile.long {
        gathered.extend((span.first..span.first + span.len).map(|t| key(&source, t)));
        count += span.len;
    }
    prop_assert_eq!(gathered.len(), count, "a texel gathered twice");
    let grid = input.grid();
    for t in 0..grid.len() {
        let d = grid.texel_dir(t);
        if members.iter().any(|r| r.dot(d) >= cmin - 5e-7) {
            prop_assert!(
                gathered.contains(&key(&source, t)),
                "{grid:?} texel {t} missing, cmin = {cmin}, members {members:?}"
            );
        }
    }
    Ok(())
}

fn unit() -> impl Strategy<Value = DVec3> {
    (-1.0f64..1.0, 0.0f64..(2.0 * std::f64::consts::PI)).prop_map(|(y, phi)| {
        let s = (1.0 - y * y).sqrt();
        DVec3::new(s * phi.cos(), y, s * phi.sin())
    })
}

/// A tile: one direction and up to five more within `spread` of it.
fn members() -> impl Strategy<Value = Vec<DVec3>> {
    (unit(), 0.0f64..0.4, prop::collection::vec(unit(), 0..6)).prop_map(
        |(first, spread, others)| {
            std::iter::once(first)
                .chain(others.iter().map(|o| (first + *o * spread).normalize()))
                .collect()
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn cube_tiles_gather_every_texel_their_members_can_keep(
        tile in members(),
        cmin in 0.0f64..0.9999,
    ) {
        check_tile(&EnvMap::constant(Grid::Cube { size: 12 }, [1.0; 3]), &tile, cmin)?;
    }

    #[test]
    fn equirect_tiles_gather_every_texel_their_members_can_keep(
        tile in members(),
        cmin in 0.0f64..0.9999,
    ) {
        check_tile(&EnvMap::constant(Grid::equirect(24), [1.0; 3]), &tile, cmin)?;
    }
}

#[test]
fn tiles_gather_long_rows_in_place_and_short_ones_packed() {
    // A 1024 x 512 map's equator rows are long runs for a wide cap and
    // short ones for a narrow cap: both kinds, and the cover, hold.
    let input = EnvMap::constant(Grid::equirect(1024), [1.0; 3]);
    let source = Source::new(&input);
    let mut tile = Tile::default();
    for (cmin, long) in [(0.5, true), (0.999, false)] {
        let r = DVec3::new(1.0, 0.1, 0.2).normalize();
        let (centre, tile_cos) = tile_cap([r].into_iter(), cmin - COS_MARGIN);
        tile.gather(&source, centre, tile_cos, false, &mut Vec::new());
        assert_eq!(!tile.long.is_empty(), long, "cmin = {cmin}");
        assert!(long || tile.len > 0, "cmin = {cmin}");
        let held = tile.len + tile.long.iter().map(|(s, _)| s.len).sum::<usize>();
        let want = (0..input.grid().len())
            .filter(|&t| input.grid().texel_dir(t).dot(r) >= cmin - 5e-7)
            .count();
        // Trimmed to the cap: no more than its texels and the ones
        // within the margins of its edge.
        assert!(held >= want && held <= want + want / 50, "{held} vs {want}");
    }
}

#[test]
fn tile_sides_follow_the_cost_rule() {
    // The cmft ladder's top levels from a 256 cube: a narrow cone at the
    // input's own size takes large tiles (the gather dominates), and
    // so does a cap that is the whole sphere (no cost in widening it);
    // a cone much narrower than the output's texels (0.05 rad against
    // 0.25) takes tiles of one: two by two would widen it to 0.23 rad,
    // 20 times the texels.
    let input = Grid::Cube { size: 256 };
    let cone = |s: f64| Lobe::Phong { shininess: s }.cutoff_cos(1e-5).acos();
    assert!(tile_side(input, Grid::Cube { size: 256 }, cone(513.0)) >= 4);
    assert_eq!(
        tile_side(input, Grid::Cube { size: 8 }, std::f64::consts::PI),
        8
    );
    assert_eq!(tile_side(input, Grid::Cube { size: 8 }, 0.05), 1);
    // A side that leaves narrow tiles at the face's edges pays a whole
    // gather for each: cmft's s = 22.5 at 16 takes a side that divides
    // 16 (it took 3 before the rule counted them).
    let side = tile_side(input, Grid::Cube { size: 16 }, cone(22.53));
    assert_eq!(16 % side, 0, "side {side}");
}
