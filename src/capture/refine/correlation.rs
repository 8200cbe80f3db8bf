//! How the frames' IMU priors err together: the covariance of their
//! smoothed orientations, from the log samples each one averages.
//!
//! Rules:
//! - A frame's prior is a weighted sum of log samples
//!   ([`crate::capture::orientation::ImuLog::smoothed_weights`]), so with
//!   white sample noise of variance `sigma^2` (each axis) two priors have
//!   covariance `sigma^2 C_kl`, `C_kl = sum_i w_ki w_li` over the samples
//!   they share. Frames that share no sample are independent.
//! - Frames linked by shared samples, transitively, form a **cluster**; `C`
//!   is block diagonal over clusters, and the solve's IMU terms are one
//!   joint term per cluster, `e_c^T (sigma^2 C_c)^-1 e_c`. The frames of a
//!   bracket, 40 ms apart in a 100 ms window, are one cluster with
//!   correlation about 0.6: counted as independent they would weigh the
//!   IMU three times and pass its error on to the drift test as three
//!   agreeing measurements.
//! - Frames at one time have equal priors and a singular `C_c`; each
//!   cluster's `C_c` is inverted with a ridge of [`RIDGE`] times its mean
//!   diagonal, so such priors are held equal to a few percent of their
//!   noise rather than infinitely.
//! - A cluster holds at most [`MAX_CLUSTER`] frames: a video-rate
//!   capture chains every frame to the next through shared samples, and
//!   one cluster of a thousand frames would cost a dense inverse of its
//!   size. A longer chain is cut into consecutive runs of that many frames
//!   (in frame order), and the correlation across a cut, between the last
//!   frames of one run and the first of the next, is left out: an
//!   approximation only where frames are closer than the smoothing window,
//!   and linear in the frames.
//! - [`PriorCorrelation::independent`] is `C = I`: each prior with the
//!   variance `sigma^2` of its own, the model before issue 20's review.
//! - **A log integrated from a gyroscope's rates**
//!   ([`PriorCorrelation::random_walk`]) does not carry white noise: each
//!   sample's rate error `n_k` is integrated into every later orientation,
//!   a random walk `W_i = sum_{k < i} n_k` from the log's first sample
//!   (where the start orientation fixes the world), and the reader's bias,
//!   the mean rate of the first `m` samples ([`crate::capture::device::bias`]),
//!   took `W_m / m` of it out of every step. Sample `i` errs by
//!   `e_i = W_i - (i / m) W_m`, in units of one step's noise `sigma` (each
//!   axis):
//!   `Cov(e_i, e_j) = min(i, j) - (j / m) min(i, m) - (i / m) min(j, m) +
//!   i j / m`, which is 0 at the end of the still interval (`i = m`, where
//!   the bias estimate has cancelled the walk) and grows on both sides,
//!   quadratically later (the bias estimate's error integrated). (The
//!   trapezoid rule's steps share each sample between two, which this
//!   leaves out: half a step's variance at each end, the walk's own
//!   [`WALK_RIDGE`].) Two priors then have `C_kl = sum_i sum_j w_ki w_lj
//!   Cov(e_i, e_j)`. Every frame is correlated with every other, so the
//!   clusters are the frames in time order cut into runs of
//!   [`MAX_CLUSTER`], as a long chain is; the correlation across a cut is
//!   left out, so a later run counts as its own measurement of the world,
//!   weighted by its own (larger) variance. Counted as white, a
//!   gyroscope's priors put the world at their mean over the whole log,
//!   off by about half the walk; modelled, the world is read where the
//!   log is exact, at the end of its still interval. A drift the solve
//!   fits on top ([`super::solve`]) is then a change of the bias after
//!   the still interval, beyond the estimate's own error.

/// The ridge added to a cluster's covariance, relative to its mean
/// diagonal.
pub const RIDGE: f64 = 1e-3;
/// The ridge of a gyroscope's clusters, in steps' variance (module rules).
pub const WALK_RIDGE: f64 = 0.5;
/// The most frames a cluster holds (module rules).
pub const MAX_CLUSTER: usize = 32;

/// The priors' correlation, cluster by cluster.
#[derive(Clone, Debug, PartialEq)]
pub struct PriorCorrelation {
    /// The clusters; a frame in none is a cluster of its own.
    clusters: Vec<Cluster>,
    /// Per frame, its cluster and its index in it.
    of_frame: Vec<(usize, usize)>,
}

#[derive(Clone, Debug, PartialEq)]
struct Cluster {
    /// Its frames, increasing.
    frames: Vec<usize>,
    /// `C_c`, row-major `m x m`.
    cov: Vec<f64>,
    /// `(C_c + ridge I)^-1`, row-major.
    info: Vec<f64>,
}

impl PriorCorrelation {
    /// Independent priors of unit relative variance (`C = I`).
    pub fn independent(n: usize) -> PriorCorrelation {
        PriorCorrelation {
            clusters: (0..n)
                .map(|k| Cluster {
                    frames: vec![k],
                    cov: vec![1.0],
                    info: vec![1.0],
                })
                .collect(),
            of_frame: (0..n).map(|k| (k, 0)).collect(),
        }
    }

    /// From each frame's sample weights (module rules).
    pub fn from_weights(weights: &[Vec<(usize, f64)>]) -> PriorCorrelation {
        let n = weights.len();
        // Union-find over frames sharing a sample.
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], mut k: usize) -> usize {
            while p[k] != k {
                p[k] = p[p[k]];
                k = p[k];
            }
            k
        }
        let mut by_sample: std::collections::BTreeMap<usize, usize> = Default::default();
        for (k, w) in weights.iter().enumerate() {
            for &(i, _) in w {
                if let Some(&other) = by_sample.get(&i) {
                    let (a, b) = (find(&mut parent, k), find(&mut parent, other));
                    if a != b {
                        parent[a.max(b)] = a.min(b);
                    }
                } else {
                    by_sample.insert(i, k);
                }
            }
        }
        let mut index_of_root = vec![usize::MAX; n];
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for k in 0..n {
            let r = find(&mut parent, k);
            if index_of_root[r] == usize::MAX || groups[index_of_root[r]].len() == MAX_CLUSTER {
                // A new cluster, or the chain goes on in a new run.
                index_of_root[r] = groups.len();
                groups.push(Vec::new());
            }
            groups[index_of_root[r]].push(k);
        }
        PriorCorrelation::of_groups(
            n,
            groups,
            |k, l| shared(&weights[k], &weights[l]),
            |mean_diag| RIDGE * mean_diag,
        )
    }

    /// From each frame's sample weights and time, the log's samples erring
    /// as a random walk from its first less the mean of its first `still`
    /// steps: an orientation integrated from a gyroscope's rates, its bias
    /// measured over `still` samples (module rules).
    pub fn random_walk(
        weights: &[Vec<(usize, f64)>],
        times: &[f64],
        still: usize,
    ) -> PriorCorrelation {
        let m = still.max(1) as f64;
        let n = weights.len();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| times[a].total_cmp(&times[b]).then(a.cmp(&b)));
        let groups: Vec<Vec<usize>> = order
            .chunks(MAX_CLUSTER)
            .map(|run| {
                let mut run = run.to_vec();
                run.sort_unstable();
                run
            })
            .collect();
        PriorCorrelation::of_groups(
            n,
            groups,
            |k, l| walked(&weights[k], &weights[l], m),
            |_| WALK_RIDGE,
        )
    }

    /// The clusters of `groups` (each one's frames increasing), `C_kl =
    /// cov(k, l)` within each, inverted with the ridge `ridge(mean
    /// diagonal)`.
    fn of_groups(
        n: usize,
        groups: Vec<Vec<usize>>,
        cov: impl Fn(usize, usize) -> f64,
        ridge: impl Fn(f64) -> f64,
    ) -> PriorCorrelation {
        let mut of_frame = vec![(0, 0); n];
        let mut clusters = Vec::with_capacity(groups.len());
        for (c, frames) in groups.into_iter().enumerate() {
            let m = frames.len();
            for (a, &k) in frames.iter().enumerate() {
                of_frame[k] = (c, a);
            }
            let mut cv = vec![0.0; m * m];
            for a in 0..m {
                for b in 0..m {
                    cv[a * m + b] = cov(frames[a], frames[b]);
                }
            }
            let mean_diag = (0..m).map(|a| cv[a * m + a]).sum::<f64>() / m as f64;
            let mut ridged = cv.clone();
            for a in 0..m {
                ridged[a * m + a] += ridge(mean_diag);
            }
            let info = invert_spd(&ridged, m);
            clusters.push(Cluster {
                frames,
                cov: cv,
                info,
            });
        }
        PriorCorrelation { clusters, of_frame }
    }

    /// The mean of the priors' variances `C_kk`.
    pub fn mean_variance(&self) -> f64 {
        let n = self.frames().max(1);
        (0..self.frames()).map(|k| self.cov(k, k)).sum::<f64>() / n as f64
    }

    /// The number of frames.
    pub fn frames(&self) -> usize {
        self.of_frame.len()
    }

    /// `C_kl`.
    pub fn cov(&self, k: usize, l: usize) -> f64 {
        let ((ck, ak), (cl, al)) = (self.of_frame[k], self.of_frame[l]);
        if ck != cl {
            return 0.0;
        }
        let c = &self.clusters[ck];
        c.cov[ak * c.frames.len() + al]
    }

    /// The clusters: each one's frames and its information `C_c^-1`
    /// (row-major, ridged).
    pub fn clusters(&self) -> impl Iterator<Item = (&[usize], &[f64])> {
        self.clusters
            .iter()
            .map(|c| (c.frames.as_slice(), c.info.as_slice()))
    }

    /// The frames that share a cluster with `k`, `k` left out.
    pub fn mates(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        let (c, _) = self.of_frame[k];
        self.clusters[c]
            .frames
            .iter()
            .copied()
            .filter(move |&l| l != k)
    }
}

/// `sum_i w_i w'_i` over the samples both weight lists name.
fn shared(a: &[(usize, f64)], b: &[(usize, f64)]) -> f64 {
    a.iter()
        .filter_map(|&(i, wa)| b.iter().find(|p| p.0 == i).map(|p| wa * p.1))
        .sum()
}

/// Two weighted sums' covariance when sample `i` errs by `W_i - (i / m)
/// W_m`, `W` a random walk of unit steps (module rules).
fn walked(a: &[(usize, f64)], b: &[(usize, f64)], m: f64) -> f64 {
    let c = |i: usize, j: usize| {
        let (i, j) = (i as f64, j as f64);
        i.min(j) - j / m * i.min(m) - i / m * j.min(m) + i * j / m
    };
    a.iter()
        .map(|&(i, wa)| wa * b.iter().map(|&(j, wb)| wb * c(i, j)).sum::<f64>())
        .sum()
}

/// The inverse of a symmetric positive definite `m x m` matrix (row-major)
/// by Gauss-Jordan elimination with the diagonal as pivot.
pub(crate) fn invert_spd(a: &[f64], m: usize) -> Vec<f64> {
    let mut a = a.to_vec();
    let mut inv = vec![0.0; m * m];
    for k in 0..m {
        inv[k * m + k] = 1.0;
    }
    for p in 0..m {
        let d = a[p * m + p];
        for c in 0..m {
            a[p * m + c] /= d;
            inv[p * m + c] /= d;
        }
        for r in 0..m {
            if r == p {
                continue;
            }
            let f = a[r * m + p];
            if f == 0.0 {
                continue;
            }
            for c in 0..m {
                a[r * m + c] -= f * a[p * m + c];
                inv[r * m + c] -= f * inv[p * m + c];
            }
        }
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three frames: 0 and 1 share two samples, 2 shares none. On paper:
    /// `C_00 = 0.5^2 + 0.5^2 = 0.5`, `C_01 = 0.5 * 0.25 + 0.5 * 0.25 =
    /// 0.25`, `C_11 = 4 * 0.25^2 = 0.25`, frame 2 alone with `C_22 = 1`.
    #[test]
    fn clusters_and_covariances_on_paper() {
        let w = vec![
            vec![(3, 0.5), (4, 0.5)],
            vec![(3, 0.25), (4, 0.25), (5, 0.25), (6, 0.25)],
            vec![(9, 1.0)],
        ];
        let c = PriorCorrelation::from_weights(&w);
        assert_eq!(c.clusters().count(), 2);
        assert!((c.cov(0, 0) - 0.5).abs() < 1e-15);
        assert!((c.cov(0, 1) - 0.25).abs() < 1e-15 && (c.cov(1, 0) - 0.25).abs() < 1e-15);
        assert!((c.cov(1, 1) - 0.25).abs() < 1e-15);
        assert_eq!(c.cov(0, 2), 0.0);
        assert_eq!(c.mates(0).collect::<Vec<_>>(), vec![1]);
        assert_eq!(c.mates(2).count(), 0);
        // The information is the ridged inverse: [[0.5, 0.25], [0.25,
        // 0.25]] + 0.000375 I, whose inverse times it is I.
        let (frames, info) = c.clusters().next().unwrap();
        assert_eq!(frames, &[0, 1]);
        let r = RIDGE * 0.375;
        let a = [0.5 + r, 0.25, 0.25, 0.25 + r];
        let det = a[0] * a[3] - a[1] * a[2];
        let want = [a[3] / det, -a[1] / det, -a[2] / det, a[0] / det];
        for (g, w) in info.iter().zip(want) {
            assert!(
                (g - w).abs() < 1e-9 * w.abs().max(1.0),
                "{info:?} vs {want:?}"
            );
        }
    }

    /// A random walk of unit steps less the mean of the first `m = 2`, on
    /// paper: `c(i, j) = (i - 2)(j - 2) / 2 + min(i, j) - 2` for `i, j >=
    /// 2`, so `c(2, j) = 0`, `c(3, 3) = 1.5`, `c(3, 4) = 2`, `c(3, 6) = 3`,
    /// `c(4, 4) = 4`, `c(4, 6) = 6`, `c(6, 6) = 12`. Frame 0 averages
    /// samples 2 and 6 equally, frame 1 is sample 4, frame 2 sample 3
    /// (times out of index order): `C_00 = 0.25 c(6, 6) = 3`, `C_01 = 0.5
    /// c(4, 6) = 3`, `C_02 = 0.5 c(3, 6) = 1.5`, `C_11 = 4`, `C_12 = 2`,
    /// `C_22 = 1.5`. Forty frames are cut into runs by time, not by index.
    #[test]
    fn a_random_walk_on_paper() {
        let w = vec![vec![(2, 0.5), (6, 0.5)], vec![(4, 1.0)], vec![(3, 1.0)]];
        let c = PriorCorrelation::random_walk(&w, &[0.04, 0.04, 0.03], 2);
        assert_eq!(c.clusters().count(), 1);
        let want = [[3.0, 3.0, 1.5], [3.0, 4.0, 2.0], [1.5, 2.0, 1.5]];
        for (k, row) in want.iter().enumerate() {
            for (l, &v) in row.iter().enumerate() {
                assert!(
                    (c.cov(k, l) - v).abs() < 1e-15,
                    "C_{k}{l} = {}",
                    c.cov(k, l)
                );
            }
        }
        assert!((c.mean_variance() - 8.5 / 3.0).abs() < 1e-15);
        // Times decreasing with the index: the first run is the 32 latest
        // frames by index, 8 to 39. With `m = 1`, `c(i, j) = (i - 1)(j -
        // 1) + min(i, j) - 1`.
        let w: Vec<Vec<(usize, f64)>> = (0..40).map(|k| vec![(400 - k, 1.0)]).collect();
        let t: Vec<f64> = (0..40).map(|k| 4.0 - 0.01 * k as f64).collect();
        let c = PriorCorrelation::random_walk(&w, &t, 1);
        assert_eq!(c.clusters().count(), 2);
        assert_eq!(c.clusters().next().unwrap().0, (8..40).collect::<Vec<_>>());
        assert_eq!(c.cov(8, 39), 391.0 * 360.0 + 360.0);
        assert_eq!(c.cov(0, 39), 0.0);
        assert_eq!(c.cov(0, 7), 399.0 * 392.0 + 392.0);
    }

    /// A video-rate chain of 1,000 frames 20 ms apart, each averaging the
    /// 11 samples around it (every frame shares samples with the next):
    /// runs of 32 frames, the correlation within a run kept and across a
    /// cut dropped, and built in well under a second.
    #[test]
    fn long_chains_are_cut_into_runs() {
        let w: Vec<Vec<(usize, f64)>> = (0..1000)
            .map(|k| (2 * k..2 * k + 11).map(|i| (i, 1.0 / 11.0)).collect())
            .collect();
        let start = std::time::Instant::now();
        let c = PriorCorrelation::from_weights(&w);
        assert!(start.elapsed().as_secs_f64() < 1.0);
        assert_eq!(c.clusters().count(), 1000usize.div_ceil(MAX_CLUSTER));
        assert!(c.clusters().all(|(f, _)| f.len() <= MAX_CLUSTER));
        // Frames 0 and 1 share 9 samples: 9/121. Frames 31 and 32 too, but
        // a cut lies between them.
        assert!((c.cov(0, 1) - 9.0 / 121.0).abs() < 1e-15);
        assert_eq!(c.cov(31, 32), 0.0);
        assert_eq!(c.mates(0).count(), MAX_CLUSTER - 1);
    }
}
