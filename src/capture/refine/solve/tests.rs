//! Unit tests of the global solve: identities that hold on paper (a pure
//! drift removed exactly, no edge no change) and the statistical
//! behaviour of the tests on simulated rings (false drifts, wrong edges).

use super::*;
use crate::capture::orientation::angle_between_deg;
use crate::capture::refine::matching::Match;
use crate::capture::simulate::{look, Rng};

const FOCAL: f64 = 500.0;

/// A bearing in camera space within about 25 degrees of its axis, toward
/// the next view of a ring.
fn bearing(rng: &mut Rng) -> DVec3 {
    DVec3::new(0.6 * rng.uniform() - 0.3, 0.5 * rng.uniform() - 0.25, -1.0).normalize()
}

/// `truth` each turned by a random rotation of `sigma` radians each axis.
fn perturbed(truth: &[DQuat], sigma: f64, rng: &mut Rng) -> Vec<DQuat> {
    truth
        .iter()
        .map(|q| DQuat::from_scaled_axis(rng.normal3() * sigma) * *q)
        .collect()
}

/// [`solve`] with priors that err independently.
fn solve_independent(edges: &[Edge], priors: &[DQuat], times: &[f64]) -> Solution {
    let corr = PriorCorrelation::independent(priors.len());
    solve(edges, priors, times, FOCAL, &corr)
}

/// A ring of `n` views 30 degrees apart, one second apart, and the
/// edges between neighbours (the ring closed): each with 40 bearings
/// spread over the overlap, matched exactly, plus `noise` radians of
/// error on `b`.
fn ring(n: usize, noise: f64, rng: &mut Rng) -> (Vec<DQuat>, Vec<f64>, Vec<Edge>) {
    let truth: Vec<DQuat> = (0..n).map(|k| look(30.0 * k as f64, 5.0)).collect();
    let times: Vec<f64> = (0..n).map(|k| k as f64).collect();
    let mut edges = Vec::new();
    for i in 0..n {
        let j = (i + 1) % n;
        let (a_side, b_side) = (i.min(j), i.max(j));
        let r = truth[b_side].inverse() * truth[a_side];
        let matches = (0..40)
            .map(|_| {
                let a = bearing(rng);
                let b = (r * a + rng.normal3() * noise).normalize();
                Match { a, b }
            })
            .collect();
        edges.push(Edge {
            i: a_side,
            j: b_side,
            matches,
            rotation: r,
        });
    }
    (truth, times, edges)
}

/// Exact matches and an IMU whose only error is a linear drift
/// `exp(w t)`: on paper the solve recovers the truth and `w` exactly
/// (every residual can be 0), and the drift is significant. Measured to
/// 1e-7 degrees and 1e-9 radians per second.
#[test]
fn a_pure_drift_is_removed_exactly() {
    let mut rng = Rng::new(1);
    let (truth, times, edges) = ring(12, 0.0, &mut rng);
    let w = DVec3::new(0.002, -0.001, 0.003);
    let priors: Vec<DQuat> = truth
        .iter()
        .zip(&times)
        .map(|(q, &t)| DQuat::from_scaled_axis(w * t) * *q)
        .collect();
    let s = solve_independent(&edges, &priors, &times);
    for (q, t) in s.q.iter().zip(&truth) {
        assert!(
            angle_between_deg(*q, *t) < 1e-7,
            "{}",
            angle_between_deg(*q, *t)
        );
    }
    match s.model {
        Model::Drift { rate, .. } => assert!((rate - w).length() < 1e-9, "{rate}"),
        other => panic!("{other:?}"),
    }
    assert!(s.kept.iter().all(|&k| k) && s.set.iter().all(|s| *s == Some(0)));
}

/// An exact IMU and matches with 0.2 pixels of noise: the IMU's
/// residuals are as small as the matches' own error, the measured IMU
/// noise falls towards 0, and the IMU keeps every frame where it put
/// it, at least five times tighter than the same matches place the
/// frames under an IMU of 1 degree noise (there the images decide,
/// and each frame is off by their own error; measured relative to the
/// truth after the set's best rotation, which only the IMU fixes).
#[test]
fn an_exact_imu_keeps_the_frames() {
    let mut rng = Rng::new(2);
    let (truth, times, edges) = ring(12, 0.2 / FOCAL, &mut rng);
    let exact = solve_independent(&edges, &truth, &times);
    let moved = exact
        .q
        .iter()
        .zip(&truth)
        .map(|(q, t)| angle_between_deg(*q, *t))
        .fold(0.0, f64::max);
    let sigma = 1f64.to_radians() / 3f64.sqrt();
    let noisy = perturbed(&truth, sigma, &mut rng);
    let images = solve_independent(&edges, &noisy, &times);
    // The set's best rotation onto the truth: the chordal mean of
    // q_true q^-1.
    let mut acc = glam::DVec4::ZERO;
    for (q, t) in images.q.iter().zip(&truth) {
        let d = *t * q.inverse();
        let v = glam::DVec4::new(d.x, d.y, d.z, d.w);
        acc += if v.dot(acc) < 0.0 { -v } else { v };
    }
    let acc = acc.normalize();
    let g = DQuat::from_xyzw(acc.x, acc.y, acc.z, acc.w);
    let own = images
        .q
        .iter()
        .zip(&truth)
        .map(|(q, t)| angle_between_deg(g * *q, *t))
        .fold(0.0, f64::max);
    let pixel = (1.0 / FOCAL).to_degrees();
    assert!(
        moved < own / 5.0,
        "moved {} px, images alone {} px",
        moved / pixel,
        own / pixel
    );
}

/// No edge: nothing is measured and the priors stand.
#[test]
fn no_edge_no_change() {
    let priors = vec![look(0.0, 0.0), look(50.0, 10.0)];
    let s = solve_independent(&[], &priors, &[0.0, 1.0]);
    assert_eq!(s.q, priors);
    assert_eq!(s.model, Model::None);
    assert_eq!(s.set, vec![None, None]);
}

/// IMU noise of 0.3 degrees and no drift, over twelve frames: the
/// drift the data show is chance, and the model is an offset. A wrong
/// edge (frames 0 and 6, which face away from each other, "matched" by
/// a rotation 2 degrees off the truth, with more matches than any good
/// edge) is left out, and the frames stay within the matches' and the
/// IMU's noise of the truth: the set's rotation is the mean of 12 IMU
/// errors of 0.3 degrees (0.09 each axis over sqrt 12 = 0.05 degrees
/// RMS a component), so 0.25 degrees is about 3 standard deviations of
/// the angle.
#[test]
fn a_wrong_edge_is_left_out_and_chance_drift_is_an_offset() {
    let mut rng = Rng::new(3);
    let (truth, times, mut edges) = ring(12, 0.1 / FOCAL, &mut rng);
    let sigma = 0.3f64.to_radians() / 3f64.sqrt();
    let priors = perturbed(&truth, sigma, &mut rng);
    let wrong = DQuat::from_rotation_x(2f64.to_radians()) * (truth[6].inverse() * truth[0]);
    let matches = (0..80)
        .map(|k| {
            let a = DVec3::new(0.01 * k as f64 - 0.4, 0.1, -1.0).normalize();
            Match { a, b: wrong * a }
        })
        .collect();
    edges.push(Edge {
        i: 0,
        j: 6,
        matches,
        rotation: wrong,
    });
    let s = solve_independent(&edges, &priors, &times);
    assert!(!s.kept[12], "the wrong edge was kept");
    assert!(s.kept[..12].iter().all(|&k| k));
    assert!(matches!(s.model, Model::Offset { .. }), "{:?}", s.model);
    for (q, t) in s.q.iter().zip(&truth) {
        assert!(
            angle_between_deg(*q, *t) < 0.25,
            "{}",
            angle_between_deg(*q, *t)
        );
    }
}

/// A bracketed ring: 12 views one second apart, three frames each at
/// +0, +40 and +80 ms, their priors smoothed from a 100 Hz log with
/// white noise (`sigma` each axis a sample) and no drift, exactly as
/// capture-merge forms them. Bracket mates are matched to each other
/// and the first frames of neighbouring views to each other. Returns,
/// per frame, the truth, the prior and its sample weights, and the
/// edges.
#[allow(clippy::type_complexity)]
fn bracketed_ring(
    sigma: f64,
    rng: &mut Rng,
) -> (
    Vec<DQuat>,
    Vec<DQuat>,
    Vec<Vec<(usize, f64)>>,
    Vec<f64>,
    Vec<Edge>,
) {
    use crate::capture::orientation::{ImuLog, SMOOTH_HALF_S};
    let views = 12;
    let view = |k: usize| look(30.0 * k as f64, 5.0);
    let samples: Vec<f64> = (0..views * 100).map(|i| i as f64 / 100.0).collect();
    let log_q: Vec<DQuat> = samples
        .iter()
        .map(|&t| {
            let n = rng.normal3() * sigma;
            DQuat::from_scaled_axis(n) * view((t + 0.5) as usize % views)
        })
        .collect();
    let log = ImuLog::new(samples, log_q);
    let (mut truth, mut priors, mut weights, mut times) = (vec![], vec![], vec![], vec![]);
    for k in 0..views {
        for b in 0..3 {
            let t = k as f64 + 0.04 * b as f64;
            truth.push(view(k));
            priors.push(log.smoothed_at(t, SMOOTH_HALF_S).unwrap());
            weights.push(log.smoothed_weights(t, SMOOTH_HALF_S).unwrap());
            times.push(t);
        }
    }
    let mut edges = Vec::new();
    let mut edge = |i: usize, j: usize, rng: &mut Rng| {
        let r = truth[j].inverse() * truth[i];
        let matches = (0..40)
            .map(|_| {
                let a = bearing(rng);
                let noise = rng.normal3() * 0.1 / FOCAL;
                Match {
                    a,
                    b: (r * a + noise).normalize(),
                }
            })
            .collect();
        edges.push(Edge {
            i,
            j,
            matches,
            rotation: r,
        });
    };
    for k in 0..views {
        edge(3 * k, 3 * k + 1, rng);
        edge(3 * k + 1, 3 * k + 2, rng);
        let next = 3 * ((k + 1) % views);
        edge((3 * k).min(next), (3 * k).max(next), rng);
    }
    (truth, priors, weights, times, edges)
}

/// Over 20 bracketed rings without drift, the drift test at 99.9 %
/// should fire about 0.02 times; with the priors' correlation modelled
/// it fires at most once, and no frame ends further from the truth
/// than its prior by more than a tenth of the IMU's sample noise.
/// Counted as independent, the bracket's three priors are three
/// agreeing measurements of one error: the drift's chi-square
/// inflates and the test fires on chance (the count printed beside).
#[test]
fn correlated_bracket_priors_without_drift_are_an_offset() {
    let sigma = 0.5f64.to_radians() / 3f64.sqrt();
    let (mut drifts, mut drifts_independent) = (0, 0);
    let mut worst = f64::NEG_INFINITY;
    for seed in 1..=20 {
        let mut rng = Rng::new(100 + seed);
        let (truth, priors, weights, times, edges) = bracketed_ring(sigma, &mut rng);
        let corr = PriorCorrelation::from_weights(&weights);
        let s = solve(&edges, &priors, &times, FOCAL, &corr);
        if matches!(s.model, Model::Drift { .. }) {
            drifts += 1;
        }
        for ((q, p), t) in s.q.iter().zip(&priors).zip(&truth) {
            worst = worst.max(angle_between_deg(*q, *t) - angle_between_deg(*p, *t));
        }
        if matches!(
            solve_independent(&edges, &priors, &times).model,
            Model::Drift { .. }
        ) {
            drifts_independent += 1;
        }
    }
    println!(
        "20 rings without drift: drift found {drifts} times (independent priors: {drifts_independent}); worst loss against the prior {worst:+.4} deg"
    );
    assert!(drifts <= 1, "{drifts} false drifts");
    assert!(worst <= 0.1 * 0.5, "{worst} deg");
}

/// The IMU's relative rotation of two bracket mates is nearly exact
/// (they share most samples), of two views a second apart it errs by
/// the whole prior noise: the contradicted-edge test weighs each edge
/// by its own pair's relative variance. Over 10 bracketed rings a
/// bracket edge whose rotation is 0.5 degrees wrong (a repeated texture
/// matched one period off) leaves every time, though 0.5 degrees is
/// within 4 standard deviations of a cross edge's IMU rotation (0.12
/// degrees each axis here), and of the 360 good edges at most 1 %
/// leave (each test runs at 99.9 %, and a good edge may also leave
/// with a wrong one whose loops it closes).
#[test]
fn contradicted_edges_are_judged_by_their_pairs_relative_noise() {
    let sigma = 0.5f64.to_radians() / 3f64.sqrt();
    let (mut good_left, mut good) = (0, 0);
    for seed in 1..=10 {
        let mut rng = Rng::new(200 + seed);
        let (_, priors, weights, times, mut edges) = bracketed_ring(sigma, &mut rng);
        let corr = PriorCorrelation::from_weights(&weights);
        let s = solve(&edges, &priors, &times, FOCAL, &corr);
        good_left += s.kept.iter().filter(|&&k| !k).count();
        good += edges.len();
        // Edge 3 joins frames 3 and 4, mates of view 1.
        let wrong = DQuat::from_rotation_y(0.5f64.to_radians()) * edges[3].rotation;
        for m in &mut edges[3].matches {
            m.b = wrong * m.a;
        }
        edges[3].rotation = wrong;
        let s = solve(&edges, &priors, &times, FOCAL, &corr);
        assert!(!s.kept[3], "seed {seed}: the wrong bracket edge was kept");
        good_left += s
            .kept
            .iter()
            .enumerate()
            .filter(|&(k, &kept)| k != 3 && !kept)
            .count();
        good += edges.len() - 1;
    }
    println!("good edges left out: {good_left} of {good}");
    assert!(good_left * 100 <= good, "{good_left} of {good}");
}

/// A gyroscope's priors err as a random walk less the still interval's
/// mean (`PriorCorrelation::random_walk`): a frame taken as the still
/// interval ends is exact whatever the walk, since the bias estimate took
/// exactly the walk so far out of every step. With the frames' relative
/// orientations fixed exactly by the images, only the world is left to
/// the IMU terms, so on paper it is the truth's, and the bias estimate's
/// error (the ramp `(i / m) W_m`, up to 12 steps of the walk here) is no
/// drift. Over ten walks the solve keeps the offset model and lands
/// within 2 of the log's steps (the ridge's half step of slack at frame
/// 0); priors counted as white put the world at the fit's intercept over
/// the whole ring, many steps away.
#[test]
fn a_gyroscope_s_world_is_read_where_its_log_is_exact() {
    // One log step's noise, radians; frame k at sample 100 (k + 1) of a
    // 100 Hz log, the bias the mean of its first 100 samples.
    let step = 1e-5;
    let mut white_off = f64::INFINITY;
    for seed in 1..=10 {
        let mut rng = Rng::new(300 + seed);
        let (truth, ring_times, edges) = ring(12, 0.0, &mut rng);
        let times: Vec<f64> = ring_times.iter().map(|t| t + 1.0).collect();
        let weights: Vec<Vec<(usize, f64)>> = (0..12).map(|k| vec![(100 * (k + 1), 1.0)]).collect();
        // W at samples 100, 200, ...: 100 steps between frames.
        let mut walk = DVec3::ZERO;
        let w_at: Vec<DVec3> = (0..12)
            .map(|_| {
                walk += rng.normal3() * (10.0 * step);
                walk
            })
            .collect();
        let errors: Vec<DVec3> = (0..12)
            .map(|k| w_at[k] - (k + 1) as f64 * w_at[0])
            .collect();
        let priors: Vec<DQuat> = truth
            .iter()
            .zip(&errors)
            .map(|(q, e)| DQuat::from_scaled_axis(*e) * *q)
            .collect();
        let corr = PriorCorrelation::random_walk(&weights, &times, 100);
        let s = solve(&edges, &priors, &times, FOCAL, &corr);
        assert!(
            matches!(s.model, Model::Offset { .. }),
            "seed {seed}: {:?}",
            s.model
        );
        for (q, t) in s.q.iter().zip(&truth) {
            let x = (*q * t.inverse()).to_scaled_axis().length() / step;
            assert!(x < 2.0, "seed {seed}: the world {x:.3} steps off");
        }
        let white = solve_independent(&edges, &priors, &times);
        let x = (white.q[0] * truth[0].inverse()).to_scaled_axis().length() / step;
        white_off = white_off.min(x);
    }
    println!("white priors: the world at least {white_off:.1} steps off");
    assert!(white_off > 5.0, "{white_off}");
}

/// The angle between the world's up and where frame orientation `q` puts
/// the up that `truth` sees, degrees: `q`'s tilt error.
fn tilt_deg(q: DQuat, truth: DQuat) -> f64 {
    (q * (truth.inverse() * DVec3::Y))
        .angle_between(DVec3::Y)
        .to_degrees()
}

/// [`solve_with`] from [`INITIAL_IMU_NOISE`] with readings of up `ups`.
fn solve_gravity(
    edges: &[Edge],
    priors: &[DQuat],
    times: &[f64],
    corr: &PriorCorrelation,
    ups: &[Option<DVec3>],
) -> Solution {
    solve_with(edges, priors, times, FOCAL, corr, INITIAL_IMU_NOISE, ups)
}

/// On paper: exact matches fix the ring as a whole up to one rotation
/// `S`; an IMU whose world is tilted 1 degree about +X and turned 2 about
/// +Y (every prior `A q_k`, `A = R_y(2) R_x(1)`) says `S = A`, and exact
/// readings of up say `S Y = Y`, a rotation about +Y. The IMU terms'
/// residuals are then all `log(A S^-1)`, least for `S = R_y(2)` (the
/// rotation about +Y nearest `A`: by a one-dimensional minimisation, 2
/// degrees to 1e-12). So with gravity terms every frame's tilt is gone
/// (under 1e-4 degrees) and its yaw is 2 degrees (within 1e-4); without
/// them the ring keeps the IMU's whole degree of tilt. The
/// accelerometer's measured noise falls to the floor.
#[test]
fn gravity_fixes_a_set_s_tilt_and_leaves_its_yaw() {
    let mut rng = Rng::new(7);
    let (truth, times, edges) = ring(12, 0.0, &mut rng);
    let a = DQuat::from_rotation_y(2f64.to_radians()) * DQuat::from_rotation_x(1f64.to_radians());
    let priors: Vec<DQuat> = truth.iter().map(|q| a * *q).collect();
    let corr = PriorCorrelation::independent(priors.len());
    let ups: Vec<Option<DVec3>> = truth.iter().map(|q| Some(q.inverse() * DVec3::Y)).collect();
    let with = solve_gravity(&edges, &priors, &times, &corr, &ups);
    let without = solve(&edges, &priors, &times, FOCAL, &corr);
    for ((q, w), t) in with.q.iter().zip(&without.q).zip(&truth) {
        assert!(tilt_deg(*q, *t) < 1e-4, "tilt {}", tilt_deg(*q, *t));
        let yaw = (*q * t.inverse()).to_scaled_axis().y.to_degrees();
        assert!((yaw - 2.0).abs() < 1e-4, "yaw {yaw}");
        assert!(
            (tilt_deg(*w, *t) - 1.0).abs() < 1e-3,
            "{}",
            tilt_deg(*w, *t)
        );
    }
    assert!(with.sigma_gravity.unwrap() < 1e-4f64.to_radians());
    assert!(without.sigma_gravity.is_none());
}

/// The horizontal part (x and z) of the world's up as orientation `q`
/// puts the up that `truth` sees, radians: `q`'s tilt error as a vector.
fn tilt_vec(q: DQuat, truth: DQuat) -> glam::DVec2 {
    let v = q * (truth.inverse() * DVec3::Y);
    glam::DVec2::new(v.x, v.z)
}

/// Priors with 1 degree of independent noise (0.577 each axis) and
/// readings of up with `sigma` radians of noise on each axis across up
/// (0.3 degrees), 48 frames linked by their matches.
/// - A reading's residual length is Rayleigh with scale `sigma`, so the
///   solve's measured noise (their median over the Rayleigh median) is
///   `sigma` within a quarter, on each of five seeds.
/// - On paper the matches fix the set up to one rotation, whose tilt the
///   two kinds of term measure independently: the readings call for the
///   tilt `g`, minus their mean error (each `q_k u_k - Y` under the
///   truth: a set turned by `S` reads `S (Y + e)`, which is up when `S`
///   tilts by `-e`), with variance `sigma^2 / 48`, the priors' mean tilt error `i` with `0.577^2 / 48` each axis;
///   least squares gives their weighted mean. The solution's mean tilt
///   error is that within 0.02 degrees (the matches' own noise, 0.2
///   pixels, bends the chain of frames by a few hundredths), where the
///   priors alone (`i`) or the readings alone (`g`) are further off on
///   some seed.
#[test]
fn gravity_noise_is_measured_and_weighed_against_the_imu() {
    let sigma = 0.3f64.to_radians();
    let sigma_n = 1f64.to_radians() / 3f64.sqrt();
    let (mut worst, mut imu_worst, mut readings_worst) = (0.0f64, 0.0f64, 0.0f64);
    for seed in 1..=5 {
        let mut rng = Rng::new(100 + seed);
        // Four turns of the ring: 48 frames.
        let (truth, times, edges) = ring(48, 0.2 / FOCAL, &mut rng);
        let n = truth.len() as f64;
        let priors = perturbed(&truth, sigma_n, &mut rng);
        let ups: Vec<Option<DVec3>> = truth
            .iter()
            .map(|q| {
                let u = q.inverse() * DVec3::Y;
                let e = rng.normal3() * sigma;
                Some((u + (e - u * e.dot(u))).normalize())
            })
            .collect();
        let corr = PriorCorrelation::independent(truth.len());
        let s = solve_gravity(&edges, &priors, &times, &corr, &ups);
        let measured = s.sigma_gravity.unwrap();
        assert!(
            (measured / sigma - 1.0).abs() < 0.25,
            "seed {seed}: {} degrees",
            measured.to_degrees()
        );
        let mean = |v: Vec<glam::DVec2>| v.iter().sum::<glam::DVec2>() / n;
        let g = mean(
            truth
                .iter()
                .zip(&ups)
                .map(|(t, u)| {
                    let v = *t * u.unwrap();
                    -glam::DVec2::new(v.x, v.z)
                })
                .collect(),
        );
        let i = mean(
            priors
                .iter()
                .zip(&truth)
                .map(|(p, t)| tilt_vec(*p, *t))
                .collect(),
        );
        let (wg, wi) = (1.0 / (sigma * sigma), 1.0 / (sigma_n * sigma_n));
        let want = (g * wg + i * wi) / (wg + wi);
        let got = mean(
            s.q.iter()
                .zip(&truth)
                .map(|(q, t)| tilt_vec(*q, *t))
                .collect(),
        );
        worst = worst.max((got - want).length().to_degrees());
        imu_worst = imu_worst.max((got - i).length().to_degrees());
        readings_worst = readings_worst.max((got - g).length().to_degrees());
    }
    println!("weighted mean within {worst:.4} deg; priors alone {imu_worst:.4}, readings alone {readings_worst:.4}");
    assert!(worst < 0.02, "{worst}");
    assert!(
        imu_worst > 0.02 && readings_worst > 0.02,
        "{imu_worst} {readings_worst}"
    );
}

/// The gravity noise is reported only when measured: a reading on a
/// frame no edge links leaves nothing to measure it on (`None`, its term
/// weighed at the assumed noise), while the same reading on a linked frame
/// gives a measurement.
#[test]
fn gravity_noise_is_reported_only_when_measured() {
    let mut rng = Rng::new(13);
    let (mut truth, mut times, edges) = ring(12, 0.0, &mut rng);
    truth.push(look(0.0, 80.0));
    times.push(12.0);
    let priors = perturbed(&truth, 0.01, &mut rng);
    let corr = PriorCorrelation::independent(truth.len());
    let mut ups = vec![None; truth.len()];
    ups[12] = Some(truth[12].inverse() * DVec3::Y);
    let alone = solve_gravity(&edges, &priors, &times, &corr, &ups);
    assert_eq!(alone.set[12], None);
    assert!(alone.sigma_gravity.is_none(), "{:?}", alone.sigma_gravity);
    ups[3] = Some(truth[3].inverse() * DVec3::Y);
    let linked = solve_gravity(&edges, &priors, &times, &corr, &ups);
    assert!(linked.sigma_gravity.is_some());
}
