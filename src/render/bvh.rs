//! A bounding volume hierarchy over the mesh's triangles, for occlusion
//! rays (ambient occlusion and the shadow on the ground).
//!
//! Built top-down with the surface area heuristic over binned centroids
//! (Wald 2007), at most [`LEAF_SIZE`] triangles a leaf, nodes in one flat
//! array (a node's left child follows it). Bins and costs are computed in
//! `f64`, so a mesh of denormal or vast coordinates bins as any other; a
//! node whose boxes all have zero area (no cost to compare) and every
//! node deeper than [`SAH_DEPTH`] are split at the median centroid of
//! their widest axis instead, so no input makes the tree deeper than
//! `SAH_DEPTH + log2(triangles)` (under the traversal's [`STACK`]) or the
//! build quadratic (exponentially spaced coordinates peel one triangle
//! per binned split). Queries ask only "is anything
//! hit within `(t_min, t_max)`", the cheapest question: traversal stops at
//! the first hit. Triangles are intersected with Moller and Trumbore's
//! test, double-sided. The build is sequential and the tree depends only
//! on the mesh, so every query answers the same on any thread.
//!
//! The renderer asks its geometry one thing, through [`Occluder`]; this
//! hierarchy is the implementation it uses. `cargo bench --bench bvh`
//! measures it against the maintained crates on the dragon's own rays:
//! faster on the shadow rays, slower to build, and on AO rays tied with or
//! slower than `obvhs` (figures and the decision in the README).

use glam::Vec3;

/// Largest leaf.
const LEAF_SIZE: usize = 4;
/// Centroid bins per axis for the SAH.
const BINS: usize = 12;
/// Deepest traversal stack: the tree is at most [`SAH_DEPTH`] plus 27
/// levels deep for the renderer's 2^27 triangles.
const STACK: usize = 64;
/// Below this depth nodes are split at the median (module rules).
const SAH_DEPTH: usize = 24;

/// Marks an inner node in [`Node::count`]; the low bits hold its split
/// axis.
const INNER: u32 = 1 << 31;
/// Direction components smaller than this are replaced by it (signed), so
/// that the slab test never computes `0 * inf`.
const TINY_DIR: f32 = 1e-30;

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: Vec3,
    hi: Vec3,
    /// Leaf: first triangle; inner: index of the right child.
    index: u32,
    /// Leaf: triangle count (> 0); inner: [`INNER`] | split axis.
    count: u32,
}

/// The hierarchy and the triangles' corners in its leaf order.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    /// Per triangle: corner 0, edge 1, edge 2.
    tris: Vec<[Vec3; 3]>,
}

/// A ray `origin + t dir`.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    /// Start.
    pub origin: Vec3,
    /// Direction (need not be unit; `t` is in its units).
    pub dir: Vec3,
}

/// The one question ambient occlusion and the shadow ask of the mesh.
pub trait Occluder: Sync {
    /// True when the ray hits the geometry at some `t` in `(t_min, t_max)`.
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool;
}

impl Occluder for Bvh {
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        Bvh::occluded(self, ray, t_min, t_max)
    }
}

impl Bvh {
    /// The hierarchy of `triangles` over `positions`.
    pub fn new(positions: &[Vec3], triangles: &[[u32; 3]]) -> Bvh {
        let corners: Vec<[Vec3; 3]> = triangles
            .iter()
            .map(|t| t.map(|i| positions[i as usize]))
            .collect();
        let mut order: Vec<u32> = (0..corners.len() as u32).collect();
        let centroids: Vec<Vec3> = corners.iter().map(|c| (c[0] + c[1] + c[2]) / 3.0).collect();
        let mut nodes = Vec::with_capacity(2 * corners.len() / LEAF_SIZE + 1);
        if !corners.is_empty() {
            build(&corners, &centroids, &mut order, 0, 0, &mut nodes);
        }
        let tris = order
            .iter()
            .map(|&t| {
                let c = corners[t as usize];
                [c[0], c[1] - c[0], c[2] - c[0]]
            })
            .collect();
        Bvh { nodes, tris }
    }

    /// True when the ray hits a triangle at some `t` in `(t_min, t_max)`.
    pub fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let safe = |d: f32| {
            if d.abs() < TINY_DIR {
                TINY_DIR.copysign(d)
            } else {
                d
            }
        };
        let inv = Vec3::new(safe(ray.dir.x), safe(ray.dir.y), safe(ray.dir.z)).recip();
        let mut stack = [0u32; STACK];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let here = stack[top];
            let node = &self.nodes[here as usize];
            if !slab(node, ray.origin, inv, t_min, t_max) {
                continue;
            }
            if node.count & INNER == 0 {
                let first = node.index as usize;
                for tri in &self.tris[first..first + node.count as usize] {
                    if hit(tri, ray, t_min, t_max) {
                        return true;
                    }
                }
            } else if top + 2 <= STACK {
                // The child on the ray's side of the split first (popped
                // first): an occluder near the origin ends the query early.
                let axis = (node.count & !INNER) as usize;
                let (left, right) = (here + 1, node.index);
                let (first, second) = if ray.dir[axis] >= 0.0 {
                    (left, right)
                } else {
                    (right, left)
                };
                stack[top] = second;
                stack[top + 1] = first;
                top += 2;
            }
        }
        false
    }
}

/// Builds the subtree over `order[..]` (whose triangles start at `first`
/// in leaf order), appending its nodes; returns nothing, the root is the
/// first node appended.
fn build(
    corners: &[[Vec3; 3]],
    centroids: &[Vec3],
    order: &mut [u32],
    first: usize,
    depth: usize,
    nodes: &mut Vec<Node>,
) {
    let (lo, hi) = order
        .iter()
        .fold(EMPTY, |b, &t| grow(b, &corners[t as usize]));
    let me = nodes.len();
    nodes.push(Node {
        lo,
        hi,
        index: first as u32,
        count: order.len() as u32,
    });
    if order.len() <= LEAF_SIZE {
        return;
    }
    let split = if depth < SAH_DEPTH {
        sah_split(corners, centroids, order)
    } else {
        median_split(centroids, order)
    };
    let Some((split, axis)) = split else {
        return;
    };
    let (left, right) = order.split_at_mut(split);
    build(corners, centroids, left, first, depth + 1, nodes);
    let right_index = nodes.len() as u32;
    build(corners, centroids, right, first + split, depth + 1, nodes);
    nodes[me].index = right_index;
    nodes[me].count = INNER | axis as u32;
}

/// An empty box, the identity of [`grow`].
const EMPTY: (Vec3, Vec3) = (Vec3::INFINITY, Vec3::NEG_INFINITY);

fn grow(b: (Vec3, Vec3), c: &[Vec3; 3]) -> (Vec3, Vec3) {
    (
        b.0.min(c[0]).min(c[1]).min(c[2]),
        b.1.max(c[0]).max(c[1]).max(c[2]),
    )
}

fn union(a: (Vec3, Vec3), b: (Vec3, Vec3)) -> (Vec3, Vec3) {
    (a.0.min(b.0), a.1.max(b.1))
}

/// Partitions `order` by the best binned SAH plane and returns the size of
/// the left part and the axis, or `None` when a leaf is cheaper (or
/// centroids coincide).
fn sah_split(
    corners: &[[Vec3; 3]],
    centroids: &[Vec3],
    order: &mut [u32],
) -> Option<(usize, usize)> {
    let (clo, chi) = order.iter().fold(EMPTY, |(lo, hi), &t| {
        (lo.min(centroids[t as usize]), hi.max(centroids[t as usize]))
    });
    let extent = chi.as_dvec3() - clo.as_dvec3();
    let bin_of = |t: u32, axis: usize| {
        let scale = BINS as f64 / extent[axis];
        let offset = f64::from(centroids[t as usize][axis]) - f64::from(clo[axis]);
        ((offset * scale) as usize).min(BINS - 1)
    };
    // (cost, axis, first bin of the right side)
    let mut best: Option<(f64, usize, usize)> = None;
    for axis in 0..3 {
        if !extent[axis].is_finite() || extent[axis] <= 0.0 {
            continue;
        }
        let mut count = [0usize; BINS];
        let mut boxes = [EMPTY; BINS];
        for &t in order.iter() {
            let b = bin_of(t, axis);
            count[b] += 1;
            boxes[b] = grow(boxes[b], &corners[t as usize]);
        }
        // Left sides swept left to right, right sides right to left.
        let mut left = [(0.0f64, 0usize); BINS];
        let (mut acc, mut n) = (EMPTY, 0);
        for b in 0..BINS - 1 {
            acc = union(acc, boxes[b]);
            n += count[b];
            left[b] = (area(acc.0, acc.1), n);
        }
        let (mut acc, mut n) = (EMPTY, 0);
        for b in (1..BINS).rev() {
            acc = union(acc, boxes[b]);
            n += count[b];
            let (left_area, left_count) = left[b - 1];
            if left_count == 0 || n == 0 {
                continue;
            }
            let cost = left_area * left_count as f64 + area(acc.0, acc.1) * n as f64;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, b));
            }
        }
    }
    let (cost, axis, first_right) = best?;
    if cost == 0.0 {
        // Every box flat: the heuristic cannot tell splits apart.
        return median_split(centroids, order);
    }
    let all = order
        .iter()
        .fold(EMPTY, |b, &t| grow(b, &corners[t as usize]));
    // A leaf costs its area times its count (in the same units as the
    // split's cost, traversal taken as free): small nodes may stay leaves.
    if cost >= area(all.0, all.1) * order.len() as f64 && order.len() <= 4 * LEAF_SIZE {
        return None;
    }
    let mut split = 0;
    for k in 0..order.len() {
        if bin_of(order[k], axis) < first_right {
            order.swap(k, split);
            split += 1;
        }
    }
    (split > 0 && split < order.len()).then_some((split, axis))
}

/// Half a box's surface area, in `f64` (a box of denormal sides has a
/// non-zero one).
fn area(lo: Vec3, hi: Vec3) -> f64 {
    let d = (hi.as_dvec3() - lo.as_dvec3()).max(glam::DVec3::ZERO);
    d.x * d.y + d.y * d.z + d.z * d.x
}

/// Splits `order` in halves at the median centroid of the axis along which
/// the centroids spread most (ties by triangle index, so the tree depends
/// only on the mesh); `None` when they all coincide.
fn median_split(centroids: &[Vec3], order: &mut [u32]) -> Option<(usize, usize)> {
    let (clo, chi) = order.iter().fold(EMPTY, |(lo, hi), &t| {
        (lo.min(centroids[t as usize]), hi.max(centroids[t as usize]))
    });
    let extent = chi.as_dvec3() - clo.as_dvec3();
    let axis = (0..3)
        .filter(|&a| extent[a].is_finite() && extent[a] > 0.0)
        .max_by(|&a, &b| extent[a].total_cmp(&extent[b]))?;
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| {
        centroids[a as usize][axis]
            .total_cmp(&centroids[b as usize][axis])
            .then(a.cmp(&b))
    });
    Some((mid, axis))
}

/// `min` and `max` without NaN handling (no NaN reaches them: see
/// [`TINY_DIR`]), which the compiler turns into single instructions.
fn lo(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

fn hi(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

fn slab(node: &Node, origin: Vec3, inv: Vec3, t_min: f32, t_max: f32) -> bool {
    let t0 = (node.lo - origin) * inv;
    let t1 = (node.hi - origin) * inv;
    let near = hi(
        hi(lo(t0.x, t1.x), lo(t0.y, t1.y)),
        hi(lo(t0.z, t1.z), t_min),
    );
    let far = lo(
        lo(hi(t0.x, t1.x), hi(t0.y, t1.y)),
        lo(hi(t0.z, t1.z), t_max),
    );
    near <= far
}

/// Moller-Trumbore, both sides, on a triangle given as corner 0, edge 1
/// and edge 2: true when the ray meets it at some `t` in `(t_min, t_max)`.
pub fn hit(tri: &[Vec3; 3], ray: &Ray, t_min: f32, t_max: f32) -> bool {
    let [a, e1, e2] = *tri;
    let p = ray.dir.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return false;
    }
    let inv = 1.0 / det;
    let s = ray.origin - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(e1);
    let v = ray.dir.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let t = e2.dot(q) * inv;
    t > t_min && t < t_max
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The slow twin: every triangle tested.
    fn brute(positions: &[Vec3], triangles: &[[u32; 3]], ray: &Ray, t_max: f32) -> bool {
        triangles.iter().any(|t| {
            let c = t.map(|i| positions[i as usize]);
            hit(&[c[0], c[1] - c[0], c[2] - c[0]], ray, 0.0, t_max)
        })
    }

    #[test]
    fn the_tree_answers_as_testing_every_triangle_does() {
        // A cloud of small random triangles (a fixed linear congruential
        // sequence), and random rays through it.
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as f32) / (1u64 << 31) as f32
        };
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for t in 0..500u32 {
            let c = Vec3::new(next(), next(), next()) * 10.0;
            for _ in 0..3 {
                positions.push(c + Vec3::new(next(), next(), next()) - 0.5);
            }
            triangles.push([3 * t, 3 * t + 1, 3 * t + 2]);
        }
        let bvh = Bvh::new(&positions, &triangles);
        let mut hits = 0;
        for _ in 0..2000 {
            let ray = Ray {
                origin: Vec3::new(next(), next(), next()) * 12.0 - 1.0,
                dir: (Vec3::new(next(), next(), next()) - 0.5).normalize(),
            };
            let t_max = next() * 8.0;
            let want = brute(&positions, &triangles, &ray, t_max);
            assert_eq!(bvh.occluded(&ray, 0.0, t_max), want);
            hits += usize::from(want);
        }
        // Both answers occur, so the comparison means something.
        assert!(hits > 100 && hits < 1900, "{hits}");
    }

    /// The depth of the tree below node `k`.
    fn depth(bvh: &Bvh, k: usize) -> usize {
        let node = &bvh.nodes[k];
        if node.count & INNER == 0 {
            1
        } else {
            1 + depth(bvh, k + 1).max(depth(bvh, node.index as usize))
        }
    }

    /// Coordinates that defeat binning in `f32`: a strip of 20,000 tiny
    /// triangles at denormal scale (positions read from index data, as a
    /// mangled glTF gives), and 100 triangles at each of 200 exponentially
    /// spaced places (`1.5^k`), where each binned split peels one place. Built
    /// quadratically and 20,000 deep, they took seconds and overflowed the
    /// traversal's stack (which then skipped subtrees); now each tree is at
    /// most `SAH_DEPTH + log2(20,000 / 4) + 1` = 38 deep on paper, built
    /// fast, and answers as testing every triangle does.
    #[test]
    fn degenerate_coordinates_keep_the_tree_shallow() {
        let n = 20_000u32;
        let scale = [1e-41f32, 1e-3];
        for (case, place) in [
            (0, Box::new(|k: u32| k as f32) as Box<dyn Fn(u32) -> f32>),
            (1, Box::new(|k: u32| 1.5f32.powi((k % 200) as i32))),
        ] {
            let s = scale[case];
            let mut positions = Vec::new();
            let mut triangles = Vec::new();
            for k in 0..n {
                let x = place(k) * s;
                positions.push(Vec3::new(x, 0.0, 0.0));
                positions.push(Vec3::new(x + s, s, 0.0));
                positions.push(Vec3::new(x, s, s));
                triangles.push([3 * k, 3 * k + 1, 3 * k + 2]);
            }
            let start = std::time::Instant::now();
            let bvh = Bvh::new(&positions, &triangles);
            let built = start.elapsed();
            let d = depth(&bvh, 0);
            println!("case {case}: depth {d}, built in {built:?}");
            assert!(d <= SAH_DEPTH + 14, "case {case}: depth {d}");
            // Rays across the strip, against the slow twin.
            for k in (0..n).step_by(997) {
                let x = place(k) * s + 0.25 * s;
                let ray = Ray {
                    origin: Vec3::new(x, 0.4 * s, -1.0),
                    dir: Vec3::Z,
                };
                let want = brute(&positions, &triangles, &ray, 2.0);
                assert_eq!(bvh.occluded(&ray, 0.0, 2.0), want, "case {case}, k {k}");
            }
        }
    }
}
