//! Input hygiene: radiance that is not a finite, non-negative number.
//!
//! Real probes carry NaN, infinities and negative values (resampling
//! ringing, broken merges). They are found once, at the boundary, and either
//! refused or replaced, so the algorithms never see them.

use super::{EnvMap, Grid};

/// What [`check_radiance`] found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RadianceReport {
    /// Texels with a NaN or infinite channel.
    pub non_finite: usize,
    /// The first of those, in grid order.
    pub first_non_finite: Option<usize>,
    /// Texels with a negative (finite) channel.
    pub negative: usize,
    /// The first of those, in grid order.
    pub first_negative: Option<usize>,
}

/// Counts the texels that are not finite, non-negative radiance.
pub fn check_radiance(map: &EnvMap) -> RadianceReport {
    let mut report = RadianceReport::default();
    for (t, texel) in map.texels().iter().enumerate() {
        if texel.iter().any(|v| !v.is_finite()) {
            report.non_finite += 1;
            report.first_non_finite.get_or_insert(t);
        } else if texel.iter().any(|&v| v < 0.0) {
            report.negative += 1;
            report.first_negative.get_or_insert(t);
        }
    }
    report
}

/// Replaces every NaN, infinite or negative channel by 0; returns how many
/// texels changed.
pub fn sanitize(map: &mut EnvMap) -> usize {
    let mut changed = 0;
    for texel in map.texels_mut() {
        let before = *texel;
        for v in texel.iter_mut() {
            if !v.is_finite() || *v < 0.0 {
                *v = 0.0;
            }
        }
        changed += usize::from(
            before
                .iter()
                .zip(texel.iter())
                .any(|(a, b)| a.to_bits() != b.to_bits()),
        );
    }
    changed
}

/// Where texel `index` of `grid` is, for a message: `column 3, row 7` or
/// `face -Y, column 3, row 7`.
pub fn describe_texel(grid: Grid, index: usize) -> String {
    match grid {
        Grid::Equirect { width, .. } => format!("column {}, row {}", index % width, index / width),
        Grid::Cube { size } => {
            let face = ["+X", "-X", "+Y", "-Y", "+Z", "-Z"][index / (size * size)];
            format!(
                "face {face}, column {}, row {}",
                index % size,
                (index / size) % size
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_and_replaces_bad_values() {
        let mut texels = vec![[1.0f32, 2.0, 3.0]; 8];
        texels[5] = [f32::NAN, 0.0, 0.0];
        texels[6] = [0.0, f32::INFINITY, 0.0];
        texels[2] = [0.0, 0.0, -3.9e3];
        let mut map = EnvMap::new(Grid::equirect(2), texels).unwrap();
        let report = check_radiance(&map);
        assert_eq!(
            report,
            RadianceReport {
                non_finite: 2,
                first_non_finite: Some(5),
                negative: 1,
                first_negative: Some(2),
            }
        );
        assert_eq!(describe_texel(map.grid(), 5), "column 1, row 1");
        assert_eq!(sanitize(&mut map), 3);
        assert_eq!(check_radiance(&map), RadianceReport::default());
        assert_eq!(map.texels()[5], [0.0, 0.0, 0.0]);
        assert_eq!(map.texels()[0], [1.0, 2.0, 3.0]);
        assert_eq!(
            describe_texel(Grid::Cube { size: 2 }, 13),
            "face -Y, column 1, row 0"
        );
    }
}
