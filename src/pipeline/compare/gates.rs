//! The gates that fail a pipeline when its maps drift: the worst row over
//! `--max-rel-rmse` / `--max-abs`, both on the pooled RGB metrics.

use crate::compare::Row;

/// Upper limits on the pooled RGB metrics of every row.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Gates {
    /// `--max-rel-rmse`: largest relative RMSE allowed.
    pub max_rel_rmse: Option<f64>,
    /// `--max-abs`: largest absolute error allowed.
    pub max_abs: Option<f64>,
}

/// The row that exceeds a gate by the largest factor.
#[derive(Clone, Debug, PartialEq)]
pub struct Exceeded {
    /// The row's label and candidate.
    pub output: String,
    /// `rel_rmse` or `max_abs`.
    pub metric: &'static str,
    /// Its value.
    pub value: f64,
    /// The gate.
    pub limit: f64,
    /// Rows over a gate, this one included.
    pub count: usize,
}

impl std::fmt::Display for Exceeded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "over threshold: {}: {} {} > {} ({} output{} over)",
            self.output,
            self.metric,
            self.value,
            self.limit,
            self.count,
            if self.count == 1 { "" } else { "s" }
        )
    }
}

/// The worst row over a gate, if any: the largest `value / limit` over
/// both gates. A NaN metric counts as over.
pub fn check_gates(rows: &[Row], gates: &Gates) -> Option<Exceeded> {
    let mut worst: Option<(f64, Exceeded)> = None;
    let mut count = 0;
    for row in rows {
        let mut over_here = false;
        for (metric, value, limit) in [
            ("rel_rmse", row.pooled.rel_rmse, gates.max_rel_rmse),
            ("max_abs", row.pooled.max_abs, gates.max_abs),
        ] {
            let Some(limit) = limit else { continue };
            if value > limit || value.is_nan() {
                over_here = true;
                let factor = if value.is_nan() {
                    f64::INFINITY
                } else {
                    value / limit
                };
                if worst.as_ref().is_none_or(|(f, _)| factor > *f) {
                    let output = match (&row.kind, &row.method) {
                        (_, Some(method)) => format!(
                            "{} {method} {}",
                            row.probe.as_deref().unwrap_or(""),
                            row.parameter().unwrap_or_default()
                        ),
                        (Some(_), None) => format!("{} ({})", row.label(), row.candidate),
                        (None, None) => row.candidate.clone(),
                    };
                    worst = Some((
                        factor,
                        Exceeded {
                            output,
                            metric,
                            value,
                            limit,
                            count: 0,
                        },
                    ));
                }
            }
        }
        count += usize::from(over_here);
    }
    worst.map(|(_, e)| Exceeded { count, ..e })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compare::compare_maps;
    use crate::envmap::{EnvMap, Grid};

    fn row(name: &str, scale: f32) -> Row {
        let y = EnvMap::constant(Grid::equirect(2), [1.0; 3]);
        let x = EnvMap::constant(Grid::equirect(2), [scale; 3]);
        Row::new("ref".into(), name.into(), &compare_maps(&y, &x))
    }

    #[test]
    fn the_worst_row_over_either_gate_is_named() {
        // a: 20 % off, b: 50 % off. With rel_rmse <= 0.1 and max_abs <= 0.4,
        // b is over both, worst by 0.5 / 0.1 = 5 against a's 0.2 / 0.1 = 2.
        let rows = [row("a", 1.2), row("b", 1.5), row("c", 1.0)];
        let gates = Gates {
            max_rel_rmse: Some(0.1),
            max_abs: Some(0.4),
        };
        let worst = check_gates(&rows, &gates).unwrap();
        assert_eq!((worst.output.as_str(), worst.metric), ("b", "rel_rmse"));
        assert_eq!(worst.count, 2);
        assert!(worst
            .to_string()
            .starts_with("over threshold: b: rel_rmse 0.5"));
        assert_eq!(check_gates(&rows, &Gates::default()), None);
        let loose = Gates {
            max_rel_rmse: Some(0.5),
            max_abs: None,
        };
        assert_eq!(check_gates(&rows, &loose), None);
    }
}
