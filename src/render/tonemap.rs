//! Tone maps for the object's radiance (never for the photograph, which is
//! already display-referred). Each maps a linear value to `[0, 1]`.

/// How the object's exposed radiance becomes a display value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ToneMap {
    /// Clamp to `[0, 1]`.
    None,
    /// Reinhard et al. 2002, `x / (1 + x)`.
    Reinhard,
    /// Narkowicz's 2015 fit of the ACES filmic curve,
    /// `x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)`, clamped.
    Aces,
}

impl ToneMap {
    /// The display value of `x` (NaN and negatives give 0).
    pub fn apply(self, x: f32) -> f32 {
        if x.is_nan() || x <= 0.0 {
            return 0.0;
        }
        let y = match self {
            ToneMap::None => x,
            ToneMap::Reinhard => x / (1.0 + x),
            ToneMap::Aces => (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14),
        };
        y.clamp(0.0, 1.0)
    }

    /// The flag's name.
    pub fn name(self) -> &'static str {
        match self {
            ToneMap::None => "none",
            ToneMap::Reinhard => "reinhard",
            ToneMap::Aces => "aces",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        assert_eq!(ToneMap::None.apply(0.25), 0.25);
        assert_eq!(ToneMap::None.apply(3.0), 1.0);
        assert_eq!(ToneMap::Reinhard.apply(1.0), 0.5);
        // ACES at 1: 2.54 / 3.16.
        assert!((ToneMap::Aces.apply(1.0) - 2.54 / 3.16).abs() < 1e-6);
        for t in [ToneMap::None, ToneMap::Reinhard, ToneMap::Aces] {
            assert_eq!(t.apply(f32::NAN), 0.0);
            assert_eq!(t.apply(-1.0), 0.0);
        }
    }
}
