//! A symmetric positive definite system in envelope (skyline) storage,
//! solved by Cholesky, and the reverse Cuthill-McKee order that keeps its
//! envelope narrow.
//!
//! Rules:
//! - Row `i` stores its lower-triangle entries from column `first[i]` to
//!   the diagonal. Cholesky's fill stays inside that envelope (George and
//!   Liu 1981, section 4), so the factor overwrites the matrix and a
//!   capture's memory grows with frames times the widest overlap in the
//!   order, not with frames squared.
//! - Frames are ordered by reverse Cuthill-McKee over the matched pairs
//!   (breadth first from a frame of least degree, neighbours by increasing
//!   degree, then reversed; ties by index): a ring of views becomes a
//!   band.

/// The lower triangle of a symmetric matrix within an envelope.
#[derive(Clone, Debug)]
pub struct Skyline {
    first: Vec<usize>,
    start: Vec<usize>,
    data: Vec<f64>,
}

/// Cholesky met a pivot that is not positive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NotPositive {
    /// The row.
    pub row: usize,
}

impl Skyline {
    /// A zero matrix whose row `i` holds columns `first[i]..=i`.
    pub fn new(first: Vec<usize>) -> Skyline {
        let mut start = Vec::with_capacity(first.len() + 1);
        let mut total = 0;
        for (i, &f) in first.iter().enumerate() {
            assert!(f <= i, "row {i}'s envelope starts after its diagonal");
            start.push(total);
            total += i - f + 1;
        }
        start.push(total);
        Skyline {
            first,
            start,
            data: vec![0.0; total],
        }
    }

    /// The order of the matrix.
    pub fn len(&self) -> usize {
        self.first.len()
    }

    /// Whether the matrix is empty.
    pub fn is_empty(&self) -> bool {
        self.first.is_empty()
    }

    fn at(&self, r: usize, c: usize) -> usize {
        debug_assert!(c <= r && c >= self.first[r]);
        self.start[r] + c - self.first[r]
    }

    /// Adds `v` at `(r, c)` (and so at `(c, r)`); the entry must lie in the
    /// envelope.
    pub fn add(&mut self, r: usize, c: usize, v: f64) {
        let (r, c) = if r >= c { (r, c) } else { (c, r) };
        assert!(c >= self.first[r], "({r}, {c}) is outside the envelope");
        let k = self.at(r, c);
        self.data[k] += v;
    }

    /// Overwrites the matrix with its Cholesky factor `L` (`A = L L^T`).
    pub fn factor(&mut self) -> Result<(), NotPositive> {
        for i in 0..self.len() {
            let fi = self.first[i];
            for j in fi..i {
                let k0 = fi.max(self.first[j]);
                let (ri, rj) = (self.at(i, k0), self.at(j, k0));
                let dot: f64 = (0..j - k0)
                    .map(|k| self.data[ri + k] * self.data[rj + k])
                    .sum();
                let ij = self.at(i, j);
                let jj = self.at(j, j);
                self.data[ij] = (self.data[ij] - dot) / self.data[jj];
            }
            let ri = self.at(i, fi);
            let sq: f64 = (0..i - fi).map(|k| self.data[ri + k].powi(2)).sum();
            let ii = self.at(i, i);
            let d = self.data[ii] - sq;
            // Not positive, or NaN.
            if d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return Err(NotPositive { row: i });
            }
            self.data[ii] = d.sqrt();
        }
        Ok(())
    }

    /// Solves `L L^T x = b` in place with the factor.
    pub fn solve(&self, b: &mut [f64]) {
        let n = self.len();
        for i in 0..n {
            let fi = self.first[i];
            let ri = self.at(i, fi);
            let dot: f64 = (0..i - fi).map(|k| self.data[ri + k] * b[fi + k]).sum();
            b[i] = (b[i] - dot) / self.data[self.at(i, i)];
        }
        for i in (0..n).rev() {
            b[i] /= self.data[self.at(i, i)];
            let fi = self.first[i];
            let ri = self.at(i, fi);
            let bi = b[i];
            for k in 0..i - fi {
                b[fi + k] -= self.data[ri + k] * bi;
            }
        }
    }

    /// The factor's entry `L[r][c]` (0 outside the envelope).
    pub fn factor_entry(&self, r: usize, c: usize) -> f64 {
        if c > r || c < self.first[r] {
            0.0
        } else {
            self.data[self.at(r, c)]
        }
    }
}

/// Reverse Cuthill-McKee order of `n` nodes with adjacency `neighbours`
/// (module rules): `order[p]` is the node at position `p`.
pub fn reverse_cuthill_mckee(neighbours: &[Vec<usize>]) -> Vec<usize> {
    let n = neighbours.len();
    let degree = |k: usize| neighbours[k].len();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut by_degree: Vec<usize> = (0..n).collect();
    by_degree.sort_by_key(|&k| (degree(k), k));
    for &root in &by_degree {
        if seen[root] {
            continue;
        }
        seen[root] = true;
        let mut head = order.len();
        order.push(root);
        while head < order.len() {
            let k = order[head];
            head += 1;
            let mut next: Vec<usize> = neighbours[k]
                .iter()
                .copied()
                .filter(|&m| !seen[m])
                .collect();
            next.sort_by_key(|&m| (degree(m), m));
            next.dedup();
            for m in next {
                if !seen[m] {
                    seen[m] = true;
                    order.push(m);
                }
            }
        }
    }
    order.reverse();
    order
}

#[cfg(test)]
// The dense twin and the test matrices are index arithmetic on purpose.
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    /// A dense twin: Gaussian elimination with partial pivoting, written
    /// out for the test alone.
    fn dense_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
        let n = b.len();
        for c in 0..n {
            let p = (c..n)
                .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
                .unwrap();
            a.swap(c, p);
            b.swap(c, p);
            for r in c + 1..n {
                let f = a[r][c] / a[c][c];
                for k in c..n {
                    a[r][k] -= f * a[c][k];
                }
                b[r] -= f * b[c];
            }
        }
        let mut x = vec![0.0; n];
        for r in (0..n).rev() {
            let s: f64 = (r + 1..n).map(|k| a[r][k] * x[k]).sum();
            x[r] = (b[r] - s) / a[r][r];
        }
        x
    }

    /// A random symmetric positive definite matrix with a ragged envelope
    /// and a full last row (as the drift's rows are): the skyline solve
    /// agrees with the dense twin to 1e-10.
    #[test]
    fn skyline_cholesky_matches_dense_elimination() {
        let mut rng = crate::capture::simulate::Rng::new(11);
        let n = 40;
        let first: Vec<usize> = (0..n)
            .map(|i: usize| {
                if i == n - 1 {
                    0
                } else {
                    i.saturating_sub((rng.uniform() * 6.0) as usize)
                }
            })
            .collect();
        let mut dense = vec![vec![0.0; n]; n];
        let mut sky = Skyline::new(first.clone());
        for i in 0..n {
            for j in first[i]..i {
                let v = rng.uniform() - 0.5;
                dense[i][j] = v;
                dense[j][i] = v;
                sky.add(i, j, v);
            }
        }
        // Diagonal dominance makes it positive definite.
        for i in 0..n {
            let d = 1.0 + dense[i].iter().map(|v: &f64| v.abs()).sum::<f64>();
            dense[i][i] = d;
            sky.add(i, i, d);
        }
        let b: Vec<f64> = (0..n).map(|_| rng.uniform()).collect();
        let want = dense_solve(dense, b.clone());
        sky.factor().unwrap();
        let mut x = b;
        sky.solve(&mut x);
        for (g, w) in x.iter().zip(&want) {
            assert!((g - w).abs() < 1e-10, "{g} vs {w}");
        }
    }

    #[test]
    fn indefinite_is_refused() {
        let mut s = Skyline::new(vec![0, 0]);
        s.add(0, 0, 1.0);
        s.add(1, 0, 2.0);
        s.add(1, 1, 1.0);
        assert_eq!(s.factor(), Err(NotPositive { row: 1 }));
    }

    /// A ring of 8 nodes numbered 0, 4, 1, 5, ... around it has bandwidth
    /// 4 as numbered; reverse Cuthill-McKee gives a band of 2 (the least a
    /// ring allows), and every node once.
    #[test]
    fn rcm_turns_a_ring_into_a_band() {
        let around = [0usize, 4, 1, 5, 2, 6, 3, 7];
        let mut nb = vec![Vec::new(); 8];
        for k in 0..8 {
            let (a, b) = (around[k], around[(k + 1) % 8]);
            nb[a].push(b);
            nb[b].push(a);
        }
        let order = reverse_cuthill_mckee(&nb);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..8).collect::<Vec<_>>());
        let mut pos = [0usize; 8];
        for (p, &k) in order.iter().enumerate() {
            pos[k] = p;
        }
        let band = (0..8)
            .flat_map(|a| nb[a].iter().map(move |&b| (a, b)))
            .map(|(a, b)| pos[a].abs_diff(pos[b]))
            .max()
            .unwrap();
        assert_eq!(band, 2, "{order:?}");
    }
}
