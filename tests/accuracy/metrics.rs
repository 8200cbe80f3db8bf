//! `compare`'s metrics (THEORY section 8, `src/envmap/metric.rs`) against
//! values worked out on paper for tiny coloured maps: every metric, every
//! channel, the luminance row, the PSNR definitions and the `max_rel`
//! floor. Grey constant maps cannot tell channels or luminance weights
//! apart; these maps can.
//!
//! The grid is the 6 x 3 equirect map, chosen because its solid angles are
//! simple fractions of the sphere (CONVENTIONS section 2,
//! `dOmega_j = (2 pi / W) (cos(pi j / H) - cos(pi (j + 1) / H))`, W = 6,
//! H = 3): rows 0 and 2 have `(pi / 3) (1 - 1/2) = pi / 6` a texel, row 1
//! `(pi / 3) (1/2 + 1/2) = pi / 3`. As fractions of `4 pi`: a texel of
//! row 0 or 2 weighs 1/24, a texel of row 1 weighs 1/12 (6 (1 + 2 + 1) / 24
//! = 1, the whole sphere).

use lightprobe::compare::{compare_maps, Metrics};
use lightprobe::envmap::{EnvMap, Grid, Rgb};

/// The 6 x 3 grid of the module doc.
const GRID: Grid = Grid::Equirect {
    width: 6,
    height: 3,
};

/// Rec. 709 luminance, written here from the standard (ITU-R BT.709-6,
/// item 3.2), not taken from the library.
fn luminance(rgb: [f64; 3]) -> f64 {
    0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
}

/// Reinhard's `v / (1 + v)`, clamped at 0 as THEORY section 8 states.
fn tone(v: f64) -> f64 {
    v.max(0.0) / (1.0 + v.max(0.0))
}

/// `ln(1 + v)`, clamped at 0.
fn log1(v: f64) -> f64 {
    v.max(0.0).ln_1p()
}

/// A map of `base` everywhere but at `(i, j) -> value` for each override.
fn map(base: Rgb, overrides: &[((usize, usize), Rgb)]) -> EnvMap {
    let mut texels = vec![base; 18];
    for &((i, j), value) in overrides {
        texels[j * 6 + i] = value;
    }
    EnvMap::new(GRID, texels).expect("an 18-texel map is valid")
}

/// Within 1e-12 relative (or absolute near 0): the maps' values are exact
/// in f32 and the sums are f64 over 18 texels, so only the solid angles'
/// own rounding (1e-16) is left.
fn close(got: f64, want: f64, what: &str) {
    if !want.is_finite() {
        assert_eq!(got, want, "{what}");
        return;
    }
    assert!(
        (got - want).abs() <= 1e-12 * want.abs().max(1e-3),
        "{what}: {got} vs {want} on paper"
    );
}

fn close_db(got: Option<f64>, want: Option<f64>, what: &str) {
    match (got, want) {
        (Some(g), Some(w)) => close(g, w, what),
        _ => assert_eq!(got, want, "{what}"),
    }
}

/// Compares every field of `got` with the paper values `want`.
fn assert_metrics(got: &Metrics, want: &Metrics, what: &str) {
    close(got.rmse, want.rmse, &format!("{what} rmse"));
    close(got.rel_rmse, want.rel_rmse, &format!("{what} rel_rmse"));
    close(got.bias, want.bias, &format!("{what} bias"));
    close(got.max_abs, want.max_abs, &format!("{what} max_abs"));
    close(got.max_rel, want.max_rel, &format!("{what} max_rel"));
    close_db(got.psnr_db, want.psnr_db, &format!("{what} psnr_db"));
    close_db(
        got.psnr_log_db,
        want.psnr_log_db,
        &format!("{what} psnr_log_db"),
    );
}

/// Metrics from per-texel errors that the caller lists by weight: each
/// entry is `(fraction of the sphere, x, y)` for the texels that differ,
/// with `ref_mean` and `ref_mean_square` the reference's weighted mean and
/// mean square over the whole sphere (channels pooled where the caller
/// pools them), `n` the number of channels pooled, `max_ref` the largest
/// reference value, `floor_mean` the mean the floor is taken from.
///
/// This is THEORY section 8 written out: rmse = sqrt(sum f d^2 / n),
/// rel_rmse = sqrt(sum f d^2 / (n ref_mean_square)), bias = sum f d / n,
/// max_rel = max |d| / max(|y|, 0.01 |mean|), psnr = 10 log10(peak^2 / mse)
/// on tone-mapped (peak 1) and log values (peak ln(1 + max y)).
struct Paper {
    n: f64,
    ref_mean_square: f64,
    max_ref: f64,
    floor_mean: f64,
    /// `(fraction, x, y)` of every texel (and channel) that differs.
    diffs: Vec<(f64, f64, f64)>,
}

impl Paper {
    fn metrics(&self) -> Metrics {
        let sum = |f: &dyn Fn(f64, f64) -> f64| -> f64 {
            self.diffs.iter().map(|&(w, x, y)| w * f(x, y)).sum::<f64>() / self.n
        };
        let mse = sum(&|x, y| (x - y).powi(2));
        let tone_mse = sum(&|x, y| (tone(x) - tone(y)).powi(2));
        let log_mse = sum(&|x, y| (log1(x) - log1(y)).powi(2));
        let floor = 0.01 * self.floor_mean.abs();
        let psnr = |mse: f64, peak: f64| (mse > 0.0).then(|| 10.0 * (peak * peak / mse).log10());
        Metrics {
            rmse: mse.sqrt(),
            rel_rmse: if self.ref_mean_square > 0.0 {
                (mse / self.ref_mean_square).sqrt()
            } else if mse == 0.0 {
                0.0
            } else {
                f64::INFINITY
            },
            bias: sum(&|x, y| x - y),
            max_abs: self
                .diffs
                .iter()
                .fold(0.0, |m, &(_, x, y)| f64::max(m, (x - y).abs())),
            max_rel: self.diffs.iter().fold(0.0, |m, &(_, x, y)| {
                f64::max(m, (x - y).abs() / y.abs().max(floor))
            }),
            psnr_db: psnr(tone_mse, 1.0),
            psnr_log_db: psnr(log_mse, log1(self.max_ref)),
        }
    }
}

#[test]
fn a_coloured_map_on_paper() {
    // Reference y = (1, 2, 4) everywhere. The candidate differs at two
    // texels: (2, 1) of the wide middle row (weight 1/12) is (2, 2, 4), an
    // error of +1 in red only; (4, 0) of the top row (weight 1/24) is
    // (1, 2, 1), an error of -3 in blue only. So, by hand:
    //   red:   rmse = sqrt(1/12), rel_rmse = sqrt(1/12) / 1, bias = 1/12,
    //          max_abs = 1, max_rel = 1;
    //          psnr: tone 2/3 - 1/2 = 1/6, mse (1/36)/12 = 1/432, so
    //          10 log10(432) = 26.35 dB (20 log10 would say 52.7).
    //   green: all zero, no PSNR (identical).
    //   blue:  rmse = sqrt(9/24), rel_rmse = sqrt((9/24) / 16), bias = -1/8,
    //          max_abs = 3, max_rel = 3/4.
    //   pooled (3 channels): mse = (1/12 + 9/24) / 3 = 11/72, mean square
    //          of y = (1 + 4 + 16) / 3 = 7, bias = (1/12 - 3/24) / 3 = -1/72,
    //          max_abs = 3, max_rel = 1 (the floor, 0.01 * 7/3, is far
    //          below every y), log peak ln(1 + 4).
    //   luminance: y = 0.2126 + 1.4304 + 0.2888 = 1.9318 everywhere; the
    //          errors are +0.2126 (weight 1/12) and -3 * 0.0722 = -0.2166
    //          (weight 1/24). With R and B weights swapped they would be
    //          +0.0722 and -0.6378.
    let y = map([1.0, 2.0, 4.0], &[]);
    let x = map(
        [1.0, 2.0, 4.0],
        &[((2, 1), [2.0, 2.0, 4.0]), ((4, 0), [1.0, 2.0, 1.0])],
    );
    let c = compare_maps(&y, &x);

    let red = Paper {
        n: 1.0,
        ref_mean_square: 1.0,
        max_ref: 1.0,
        floor_mean: 1.0,
        diffs: vec![(1.0 / 12.0, 2.0, 1.0)],
    };
    let blue = Paper {
        n: 1.0,
        ref_mean_square: 16.0,
        max_ref: 4.0,
        floor_mean: 4.0,
        diffs: vec![(1.0 / 24.0, 1.0, 4.0)],
    };
    let green = Paper {
        n: 1.0,
        ref_mean_square: 4.0,
        max_ref: 2.0,
        floor_mean: 2.0,
        diffs: vec![],
    };
    let pooled = Paper {
        n: 3.0,
        ref_mean_square: 7.0,
        max_ref: 4.0,
        floor_mean: 7.0 / 3.0,
        diffs: vec![(1.0 / 12.0, 2.0, 1.0), (1.0 / 24.0, 1.0, 4.0)],
    };
    let ly = luminance([1.0, 2.0, 4.0]);
    let lum = Paper {
        n: 1.0,
        ref_mean_square: ly * ly,
        max_ref: ly,
        floor_mean: ly,
        diffs: vec![
            (1.0 / 12.0, luminance([2.0, 2.0, 4.0]), ly),
            (1.0 / 24.0, luminance([1.0, 2.0, 1.0]), ly),
        ],
    };

    // The hand values above, spelled out once, so that the Paper helper
    // is itself checked against the arithmetic in the comment.
    let r = red.metrics();
    close(r.rmse, (1.0f64 / 12.0).sqrt(), "paper red rmse");
    close(r.psnr_db.unwrap(), 10.0 * 432f64.log10(), "paper red psnr");
    close(pooled.metrics().rmse, (11.0f64 / 72.0).sqrt(), "paper rmse");
    close(pooled.metrics().bias, -1.0 / 72.0, "paper bias");
    close(
        lum.metrics().bias,
        0.2126 / 12.0 - 0.2166 / 24.0,
        "paper lum",
    );

    assert_metrics(&c.channels[0], &red.metrics(), "red");
    assert_metrics(&c.channels[1], &green.metrics(), "green");
    assert_metrics(&c.channels[2], &blue.metrics(), "blue");
    assert_metrics(&c.pooled, &pooled.metrics(), "pooled");
    assert_metrics(&c.luminance, &lum.metrics(), "luminance");
    // PSNR is 10 log10 of a ratio of powers: 26.35 dB, not 52.7.
    assert!((c.channels[0].psnr_db.unwrap() - 26.354).abs() < 1e-3);
}

#[test]
fn the_max_rel_floor_on_paper() {
    // Reference (1, 1, -2) everywhere but texel (0, 1) of the middle row
    // (weight 1/12), where it is black, (0, 0, 0); the candidate there is
    // (0.25, -0.5, 0.25). Every relative error divides by
    // max(|y|, 0.01 |mean y|):
    //   red:   mean 11/12, floor 0.01 * 11/12, max_rel = 0.25 / that
    //          = 300 / 11 = 27.27;
    //   green: the same floor, max_rel = 0.5 * 1200 / 11 = 54.55;
    //   blue:  mean -2 * 11/12, whose magnitude gives the floor 0.01 * 11/6:
    //          max_rel = 0.25 * 600 / 11 = 13.64 (a floor taken without
    //          the magnitude would be negative, and 0.25 / 0 huge);
    //   pooled: mean (1 + 1 - 2) 11/12 / 3 = 0, so the floor is 0 and the
    //          black texel's errors divide by the smallest positive f64.
    // The green candidate is negative: tone and log clamp it to 0, the
    // reference's 0 too, so green shows no PSNR difference at all though
    // its rmse is 0.5 sqrt(1/12).
    let base = [1.0, 1.0, -2.0];
    let y = map(base, &[((0, 1), [0.0, 0.0, 0.0])]);
    let x = map(base, &[((0, 1), [0.25, -0.5, 0.25])]);
    let c = compare_maps(&y, &x);
    let w = 1.0 / 12.0;
    let channel = |ref_mean_square: f64, max_ref: f64, mean: f64, x: f64| Paper {
        n: 1.0,
        ref_mean_square,
        max_ref,
        floor_mean: mean,
        diffs: vec![(w, x, 0.0)],
    };
    let red = channel(11.0 / 12.0, 1.0, 11.0 / 12.0, 0.25);
    let green = channel(11.0 / 12.0, 1.0, 11.0 / 12.0, -0.5);
    let blue = channel(4.0 * 11.0 / 12.0, 0.0, -2.0 * 11.0 / 12.0, 0.25);
    close(red.metrics().max_rel, 300.0 / 11.0, "paper red max_rel");
    close(green.metrics().max_rel, 600.0 / 11.0, "paper green max_rel");
    close(blue.metrics().max_rel, 150.0 / 11.0, "paper blue max_rel");
    assert_eq!(green.metrics().psnr_db, None);
    assert_metrics(&c.channels[0], &red.metrics(), "red");
    assert_metrics(&c.channels[1], &green.metrics(), "green");
    assert_metrics(&c.channels[2], &blue.metrics(), "blue");

    // Pooled: floor 0, so max_rel = 0.5 / f64::MIN_POSITIVE (the library's
    // guard against 0 / 0), finite.
    assert_eq!(c.pooled.max_rel, 0.5 / f64::MIN_POSITIVE);
    close(
        c.pooled.rmse,
        ((0.0625 + 0.25 + 0.0625) * w / 3.0).sqrt(),
        "pooled rmse",
    );
    close(c.pooled.bias, (0.25 - 0.5 + 0.25) * w / 3.0, "pooled bias");

    // Luminance: y = 0.2126 + 0.7152 - 0.1444 = 0.7834 off the black
    // texel; there x = 0.2126 * 0.25 - 0.7152 * 0.5 + 0.0722 * 0.25.
    let ly = luminance(base.map(f64::from));
    let lum = Paper {
        n: 1.0,
        ref_mean_square: ly * ly * 11.0 / 12.0,
        max_ref: ly,
        floor_mean: ly * 11.0 / 12.0,
        diffs: vec![(w, luminance([0.25, -0.5, 0.25]), 0.0)],
    };
    assert_metrics(&c.luminance, &lum.metrics(), "luminance");
}

#[test]
fn black_references_on_paper() {
    // A black reference: no mean square, so rel_rmse is 0 for a black
    // candidate and infinite for any other; max_rel's floor is 0 and
    // divides by the smallest positive f64 instead; the log peak is
    // ln(1 + 0) = 0, so psnr_log is -infinity for a candidate that differs.
    let y = map([0.0; 3], &[]);
    let same = compare_maps(&y, &y);
    assert_eq!(same.pooled.rel_rmse, 0.0);
    assert_eq!(same.pooled.max_rel, 0.0);
    assert_eq!((same.pooled.psnr_db, same.pooled.psnr_log_db), (None, None));
    let x = map([0.0; 3], &[((3, 2), [1.0, 0.0, 0.0])]);
    let c = compare_maps(&y, &x);
    let red = &c.channels[0];
    assert_eq!(red.rel_rmse, f64::INFINITY);
    assert_eq!(red.max_rel, 1.0 / f64::MIN_POSITIVE);
    close(red.rmse, (1.0f64 / 24.0).sqrt(), "red rmse");
    // tone(1) = 1/2: mse 1/96, 10 log10(96) dB.
    close(red.psnr_db.unwrap(), 10.0 * 96f64.log10(), "red psnr");
    assert_eq!(red.psnr_log_db, Some(f64::NEG_INFINITY));
    assert_eq!(c.channels[1].rel_rmse, 0.0);
}

#[test]
fn a_candidate_on_another_grid_is_looked_up_at_the_reference_centres() {
    // A constant candidate on a one-texel cube, looked up bilinearly at
    // the 6 x 3 map's centres, is that constant: every error is 1, so
    // rmse = max_abs = bias = 1 and rel_rmse = 1 / 2 against a reference
    // of 2. (Reading its six texels as if they were the reference's
    // eighteen could not work.)
    let y = map([2.0; 3], &[]);
    let x = EnvMap::constant(Grid::Cube { size: 1 }, [3.0; 3]);
    let c = compare_maps(&y, &x);
    for m in [c.pooled, c.channels[0], c.channels[2]] {
        close(m.rmse, 1.0, "rmse");
        close(m.bias, 1.0, "bias");
        close(m.rel_rmse, 0.5, "rel_rmse");
        close(m.max_rel, 0.5, "max_rel");
    }
    // tone(3) - tone(2) = 3/4 - 2/3 = 1/12: psnr 10 log10(144).
    close(c.pooled.psnr_db.unwrap(), 10.0 * 144f64.log10(), "psnr");
    // ln 4 - ln 3 against the peak ln 3.
    let log_psnr = 10.0 * (3f64.ln().powi(2) / (4f64 / 3.0).ln().powi(2)).log10();
    close(c.pooled.psnr_log_db.unwrap(), log_psnr, "psnr_log");
}
