//! The crossovers of a study that the thesis talks about, per probe:
//! where SH stops being within 1 % of the accurate method, and where the
//! accurate method becomes faster than SH.
//!
//! Lobes are taken from broad to sharp: increasing shininess `s` (Phong),
//! decreasing roughness (GGX; roughness 0, a delta that every method
//! returns exactly, is left out). Over that order, with `y` a quantity that
//! is "good" at or below a threshold `t`:
//!
//! - the crossing is between the sharpest tested lobe `p_i` that is good
//!   and the next tested one `p_{i+1}` (not good, by the choice of `i`);
//!   there is none in the tested range when no lobe is good or the
//!   sharpest is;
//! - between them the crossing is interpolated linearly in `ln y` against
//!   `ln p`:
//!
//!   ```text
//!   ln p* = ln p_i + (ln t - ln y_i) (ln p_{i+1} - ln p_i) / (ln y_{i+1} - ln y_i)
//!   ```
//!
//!   (none when `y_i` is 0: its logarithm is not finite).
//!
//! Error: `y` is SH's pooled relative RMSE against accurate, `t` is
//! [`ERROR_TARGET`] (1 %). Time: `y` is SH's seconds over accurate's (the
//! medians), `t` is 1, so past the crossing accurate is faster; accurate's
//! seconds come from its own row, else from SH's row as `seconds *
//! speedup`.

use super::Row;

/// The error the thesis calls accurate enough: 1 % relative RMSE.
pub const ERROR_TARGET: f64 = 0.01;

/// A tested lobe parameter and the quantity measured there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Shininess or roughness.
    pub parameter: f64,
    /// The quantity (an error, or a ratio of seconds).
    pub value: f64,
}

/// Where a quantity crosses its threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// The sharpest tested lobe at or below the threshold.
    pub last_good: Sample,
    /// The next tested lobe, above it.
    pub first_bad: Sample,
    /// The crossing interpolated in log-log between them.
    pub interpolated: Option<f64>,
}

/// A probe's two crossovers (`None`: none in the tested range).
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeCrossovers {
    /// The probe.
    pub probe: String,
    /// Whether the study has SH rows for the probe at all.
    pub has_sh: bool,
    /// Where SH leaves 1 %.
    pub error: Option<Crossing>,
    /// Where accurate becomes faster than SH.
    pub time: Option<Crossing>,
}

/// The crossing of `samples` (broad to sharp) over `threshold`.
pub fn crossing(samples: &[Sample], threshold: f64) -> Option<Crossing> {
    let i = samples.iter().rposition(|s| s.value <= threshold)?;
    let (a, b) = (samples[i], *samples.get(i + 1)?);
    let ln = f64::ln;
    let slope = (ln(b.parameter) - ln(a.parameter)) / (ln(b.value) - ln(a.value));
    let at = ln(a.parameter) + (ln(threshold) - ln(a.value)) * slope;
    Some(Crossing {
        last_good: a,
        first_bad: b,
        interpolated: at.is_finite().then(|| at.exp()),
    })
}

/// Each probe's crossovers, probes in the order of their first row.
/// `ggx` says the parameter is a roughness (else a shininess).
pub fn crossovers(rows: &[Row], ggx: bool) -> Vec<ProbeCrossovers> {
    let mut probes: Vec<&str> = Vec::new();
    for row in rows {
        if let Some(p) = row.probe.as_deref() {
            if !probes.contains(&p) {
                probes.push(p);
            }
        }
    }
    probes
        .into_iter()
        .map(|probe| {
            let of = |method: &str| -> Vec<&Row> {
                let mut mine: Vec<&Row> = rows
                    .iter()
                    .filter(|r| r.probe.as_deref() == Some(probe))
                    .filter(|r| r.method.as_deref() == Some(method))
                    .filter(|r| parameter(r, ggx).is_some_and(|p| p > 0.0))
                    .collect();
                // Broad to sharp.
                mine.sort_by(|a, b| {
                    let (pa, pb) = (parameter(a, ggx).unwrap(), parameter(b, ggx).unwrap());
                    if ggx {
                        pb.total_cmp(&pa)
                    } else {
                        pa.total_cmp(&pb)
                    }
                });
                mine
            };
            let sh = of("sh");
            let accurate = of("accurate");
            let errors: Vec<Sample> = sh
                .iter()
                .map(|r| Sample {
                    parameter: parameter(r, ggx).unwrap(),
                    value: r.pooled.rel_rmse,
                })
                .collect();
            let ratios: Vec<Sample> = sh
                .iter()
                .filter_map(|r| {
                    let p = parameter(r, ggx)?;
                    let sh_seconds = r.seconds?;
                    let accurate_seconds = accurate
                        .iter()
                        .find(|a| parameter(a, ggx) == Some(p))
                        .and_then(|a| a.seconds)
                        .or_else(|| Some(sh_seconds * r.speedup?))?;
                    Some(Sample {
                        parameter: p,
                        value: sh_seconds / accurate_seconds,
                    })
                })
                .collect();
            ProbeCrossovers {
                probe: probe.to_string(),
                has_sh: !sh.is_empty(),
                error: crossing(&errors, ERROR_TARGET),
                time: crossing(&ratios, 1.0),
            }
        })
        .collect()
}

/// A row's lobe parameter: its roughness (`ggx`) or its shininess.
pub fn parameter(row: &Row, ggx: bool) -> Option<f64> {
    if ggx {
        row.roughness
    } else {
        row.shininess
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(points: &[(f64, f64)]) -> Vec<Sample> {
        points
            .iter()
            .map(|&(parameter, value)| Sample { parameter, value })
            .collect()
    }

    #[test]
    fn the_crossing_is_interpolated_in_log_log() {
        // 0.1 % at s = 10, 10 % at s = 1000: ln y is linear in ln s with
        // slope 1, so 1 % is at s = 100 exactly.
        let c = crossing(&samples(&[(1.0, 1e-4), (10.0, 1e-3), (1000.0, 0.1)]), 0.01).unwrap();
        assert_eq!(c.last_good.parameter, 10.0);
        assert_eq!(c.first_bad.parameter, 1000.0);
        assert!((c.interpolated.unwrap() - 100.0).abs() < 1e-9);
    }

    #[test]
    fn none_when_all_good_or_none_good() {
        assert_eq!(
            crossing(&samples(&[(1.0, 0.001), (2.0, 0.002)]), 0.01),
            None
        );
        assert_eq!(crossing(&samples(&[(1.0, 0.1), (2.0, 0.2)]), 0.01), None);
        assert_eq!(crossing(&[], 0.01), None);
    }

    #[test]
    fn the_last_good_lobe_is_the_sharpest_good_one() {
        // Good, bad, good, bad: the crossing is after the third.
        let c = crossing(
            &samples(&[(1.0, 0.001), (2.0, 0.05), (4.0, 0.005), (8.0, 0.02)]),
            0.01,
        )
        .unwrap();
        assert_eq!((c.last_good.parameter, c.first_bad.parameter), (4.0, 8.0));
        // ln p* = ln 4 + (ln 0.01 - ln 0.005) ln 2 / (ln 0.02 - ln 0.005)
        //       = ln 4 + ln 2 * ln 2 / ln 4 = ln 4 + ln 2 / 2: p* = 4 sqrt 2.
        assert!((c.interpolated.unwrap() - 4.0 * 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn a_zero_error_has_no_interpolation() {
        let c = crossing(&samples(&[(1.0, 0.0), (2.0, 0.5)]), 0.01).unwrap();
        assert_eq!(c.interpolated, None);
    }
}
