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
//! `SAH_DEPTH + log2(triangles)` or the
//! build quadratic (exponentially spaced coordinates peel one triangle
//! per binned split). Queries ask only "is anything
//! hit within `(t_min, t_max)`", the cheapest question: traversal stops at
//! the first hit.
//!
//! Rays traverse a four-wide copy of the tree: each [`Wide`] node holds
//! the binary nodes up to two levels below one binary node, their boxes
//! unchanged, tested in one vector operation, the nearest entered first.
//! The answers are those of the binary tree by a rule of the rounding: a
//! slab test computes `(lo - o) * inv` and `(hi - o) * inv` with each
//! step rounded, and rounding is monotone, so a box inside another gives
//! an interval inside the other's; a box that passes has ancestors that
//! pass, and a leaf is reached in either tree exactly when its own box
//! passes. Folding levels changes which boxes are tested, never which
//! leaves are reached. Triangles are intersected with Moller and Trumbore's
//! test, double-sided, a leaf's four at a time ([`Quad`]: each lane with
//! [`hit`]'s operations in its order, so each answers as `hit` does). The
//! traversal stack never drops an entry (past its array it spills into a
//! vector). The build is sequential and the tree depends only
//! on the mesh, so every query answers the same on any thread.
//!
//! The renderer asks its geometry one thing, through [`Occluder`]; this
//! hierarchy is the implementation it uses. `cargo bench --bench bvh`
//! measures it against the maintained crates on the dragon's own rays:
//! faster on both ray sets, slower to build (figures in
//! `docs/performance.md`).

use glam::{Vec3, Vec4};

/// Largest leaf.
const LEAF_SIZE: usize = 4;
/// Centroid bins per axis for the SAH.
const BINS: usize = 12;
/// Entries of the traversal stack kept in registers' reach; a deeper
/// stack (each node pops one and pushes at most four) goes on in a
/// vector, so no subtree is ever skipped.
const STACK: usize = 32;
/// Below this depth nodes are split at the median (module rules).
const SAH_DEPTH: usize = 24;

/// Marks an inner node in [`Node::count`] and an inner lane in
/// [`Wide::count`].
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
    /// Leaf: triangle count (> 0); inner: [`INNER`].
    count: u32,
}

/// The hierarchy and the triangles' corners in its leaf order.
#[derive(Clone, Debug)]
pub struct Bvh {
    /// The four-wide tree; the root is node 0 (none for no triangles).
    wide: Vec<Wide>,
    /// The leaves' triangles, four to a [`Quad`].
    quads: Vec<Quad>,
    /// The binary root's box (every leaf a ray reaches has boxes inside
    /// it that passed, so by the module's rounding rule a ray that fails
    /// this box's slab test reaches none); `None` for no triangles.
    bounds: Option<[Vec3; 2]>,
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

    /// A box `[lo, hi]` holding every triangle, if the geometry knows
    /// one, such that a ray missing it by more than `f32` rounding is
    /// never occluded (for [`Bvh`]: its root box, which every ray that
    /// reaches a leaf passes; the shadow's "Culling" says by how much a
    /// ray must miss it). Callers may then skip such rays. `None` by
    /// default: every ray must be asked.
    fn bounds(&self) -> Option<[Vec3; 2]> {
        None
    }
}

impl Occluder for Bvh {
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        Bvh::occluded(self, ray, t_min, t_max)
    }

    fn bounds(&self) -> Option<[Vec3; 2]> {
        self.bounds
    }
}

impl Bvh {
    /// The hierarchy of `triangles` over `positions`.
    pub fn new(positions: &[Vec3], triangles: &[[u32; 3]]) -> Bvh {
        let corners = corners_of(positions, triangles);
        let (nodes, order) = binary(&corners);
        let tris = in_leaf_order(&corners, &order);
        let mut tree = Bvh {
            wide: Vec::with_capacity(nodes.len() / 2 + 1),
            quads: Vec::with_capacity(tris.len() / 2 + 1),
            bounds: nodes.first().map(|root| [root.lo, root.hi]),
        };
        if !nodes.is_empty() {
            collapse(&nodes, &tris, 0, &mut tree);
        }
        tree
    }

    /// Whether the ray passes the slab test of a lane of the root, over
    /// `t >= 0`: the first step of [`Bvh::occluded`], whose answer is false
    /// without it (for the shadow's culling tests).
    #[cfg(test)]
    pub(crate) fn enters_root(&self, ray: &Ray) -> bool {
        let inv = inverse(ray.dir);
        self.wide
            .first()
            .is_some_and(|root| slab4(root, ray.origin, inv, 0.0, f32::INFINITY).1 != 0)
    }

    /// True when the ray hits a triangle at some `t` in `(t_min, t_max)`.
    pub fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        if self.wide.is_empty() {
            return false;
        }
        let inv = inverse(ray.dir);
        // The stack starts holding the root, wide node 0.
        let mut stack = [0u32; STACK];
        let mut top = 1;
        let mut spill = Vec::new();
        loop {
            // The newest entry: the spill holds only entries pushed while
            // the array was full.
            let here = match spill.pop() {
                Some(here) => here,
                None if top > 0 => {
                    top -= 1;
                    stack[top]
                }
                None => break,
            };
            let node = &self.wide[here as usize];
            let (near, pass) = slab4(node, ray.origin, inv, t_min, t_max);
            // Leaves at once; inner lanes pushed farthest first, so that
            // the nearest is popped first: an occluder near the origin
            // ends the query early.
            let mut inner = [(0.0f32, 0u32); 4];
            let mut n = 0;
            let mut lanes = pass;
            while lanes != 0 {
                let l = lanes.trailing_zeros() as usize;
                lanes &= lanes - 1;
                if node.count[l] == INNER {
                    inner[n] = (near[l], node.child[l]);
                    n += 1;
                } else {
                    let first = node.child[l] as usize;
                    for quad in &self.quads[first..first + node.count[l] as usize] {
                        if quad.hit(ray, t_min, t_max) {
                            return true;
                        }
                    }
                }
            }
            let inner = &mut inner[..n];
            for i in 1..inner.len() {
                let mut j = i;
                while j > 0 && inner[j - 1].0 < inner[j].0 {
                    inner.swap(j - 1, j);
                    j -= 1;
                }
            }
            for &(_, child) in inner.iter() {
                if top < STACK {
                    stack[top] = child;
                    top += 1;
                } else {
                    spill.push(child);
                }
            }
        }
        false
    }
}

/// A ray direction's reciprocal for the slab test, components smaller
/// than [`TINY_DIR`] replaced by it (signed) first.
fn inverse(dir: Vec3) -> Vec3 {
    let safe = |d: f32| {
        if d.abs() < TINY_DIR {
            TINY_DIR.copysign(d)
        } else {
            d
        }
    };
    Vec3::new(safe(dir.x), safe(dir.y), safe(dir.z)).recip()
}

/// Four children of a node of the wide tree, by component: lane `l`'s
/// box is `lo[axis][l]..hi[axis][l]`, a binary node's box unchanged. An
/// empty lane is a leaf of no quads (its box, zero, may pass; it holds
/// nothing to hit). 128 bytes, two cache lines.
#[derive(Clone, Copy, Debug)]
#[repr(align(64))]
struct Wide {
    lo: [Vec4; 3],
    hi: [Vec4; 3],
    /// Inner lane: the child's index in the wide tree; leaf: its first
    /// [`Quad`].
    child: [u32; 4],
    /// [`INNER`] for an inner lane, a leaf's count of quads otherwise.
    count: [u32; 4],
}

/// Each triangle's three corners.
fn corners_of(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<[Vec3; 3]> {
    triangles
        .iter()
        .map(|t| t.map(|i| positions[i as usize]))
        .collect()
}

/// The triangles in `order` as corner 0, edge 1, edge 2.
fn in_leaf_order(corners: &[[Vec3; 3]], order: &[u32]) -> Vec<[Vec3; 3]> {
    order
        .iter()
        .map(|&t| {
            let c = corners[t as usize];
            [c[0], c[1] - c[0], c[2] - c[0]]
        })
        .collect()
}

/// The binary tree of `corners` (root first; none for no triangles) and
/// the triangles' order in its leaves.
fn binary(corners: &[[Vec3; 3]]) -> (Vec<Node>, Vec<u32>) {
    let mut order: Vec<u32> = (0..corners.len() as u32).collect();
    let centroids: Vec<Vec3> = corners.iter().map(|c| (c[0] + c[1] + c[2]) / 3.0).collect();
    let boxes: Vec<(Vec3, Vec3)> = corners.iter().map(|c| grow(EMPTY, c)).collect();
    let mut nodes = Vec::with_capacity(2 * corners.len() / LEAF_SIZE + 1);
    if !corners.is_empty() {
        let all = bounds_of(&boxes, &order);
        build(&boxes, &centroids, &mut order, 0, 0, all, &mut nodes);
    }
    (nodes, order)
}

/// Folds the binary subtree of `nodes[here]` into wide nodes, appending
/// them; returns the index of the first. Its lanes start as `here` alone
/// and the inner lane of the largest area is replaced by its two
/// children while there are fewer than four (a leaf root stays one
/// lane).
fn collapse(nodes: &[Node], tris: &[[Vec3; 3]], here: usize, tree: &mut Bvh) -> u32 {
    let mut lanes = vec![here];
    while lanes.len() < 4 {
        let widest = lanes
            .iter()
            .enumerate()
            .filter(|(_, &k)| nodes[k].count & INNER != 0)
            .max_by(|(_, &a), (_, &b)| {
                area(nodes[a].lo, nodes[a].hi).total_cmp(&area(nodes[b].lo, nodes[b].hi))
            })
            .map(|(i, _)| i);
        let Some(i) = widest else { break };
        let k = lanes.remove(i);
        lanes.extend([k + 1, nodes[k].index as usize]);
    }
    let me = tree.wide.len();
    tree.wide.push(Wide {
        lo: [Vec4::ZERO; 3],
        hi: [Vec4::ZERO; 3],
        child: [0; 4],
        count: [0; 4],
    });
    for (l, &k) in lanes.iter().enumerate() {
        let node = nodes[k];
        let (child, count) = if node.count & INNER != 0 {
            (collapse(nodes, tris, k, tree), INNER)
        } else {
            let first = tree.quads.len();
            let leaf = &tris[node.index as usize..][..node.count as usize];
            tree.quads.extend(leaf.chunks(4).map(Quad::new));
            (first as u32, (tree.quads.len() - first) as u32)
        };
        let w = &mut tree.wide[me];
        for axis in 0..3 {
            w.lo[axis][l] = node.lo[axis];
            w.hi[axis][l] = node.hi[axis];
        }
        w.child[l] = child;
        w.count[l] = count;
    }
    me as u32
}

/// Builds the subtree over `order[..]` (whose triangles start at `first`
/// in leaf order, their boxes `bounds`), appending its nodes; returns
/// nothing, the root is the first node appended.
fn build(
    boxes: &[(Vec3, Vec3)],
    centroids: &[Vec3],
    order: &mut [u32],
    first: usize,
    depth: usize,
    (lo, hi): (Vec3, Vec3),
    nodes: &mut Vec<Node>,
) {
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
        sah_split(boxes, centroids, order, (lo, hi))
    } else {
        median_split(centroids, order).map(|split| (split, None))
    };
    let Some((split, sides)) = split else {
        return;
    };
    let (left, right) = order.split_at_mut(split);
    let [left_box, right_box] =
        sides.unwrap_or_else(|| [bounds_of(boxes, left), bounds_of(boxes, right)]);
    build(boxes, centroids, left, first, depth + 1, left_box, nodes);
    let right_index = nodes.len() as u32;
    build(
        boxes,
        centroids,
        right,
        first + split,
        depth + 1,
        right_box,
        nodes,
    );
    nodes[me].index = right_index;
    nodes[me].count = INNER;
}

/// The box of the triangles `order` (their boxes' union).
fn bounds_of(boxes: &[(Vec3, Vec3)], order: &[u32]) -> (Vec3, Vec3) {
    order
        .iter()
        .fold(EMPTY, |b, &t| union(b, boxes[t as usize]))
}

/// A box `(lo, hi)`.
type Aabb = (Vec3, Vec3);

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

/// Partitions `order` (of box `all`) by the best binned SAH plane and
/// returns the size of the left part with, when the plane came from the
/// bins, the two parts' boxes (the unions of their bins' boxes, so the
/// same numbers as folding each part's triangles: a minimum or maximum of
/// the same values in any order); `None` when a leaf is cheaper (or
/// centroids coincide).
fn sah_split(
    boxes: &[(Vec3, Vec3)],
    centroids: &[Vec3],
    order: &mut [u32],
    all: (Vec3, Vec3),
) -> Option<(usize, Option<[Aabb; 2]>)> {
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
    let mut bins = [[EMPTY; BINS]; 3];
    for axis in 0..3 {
        if !extent[axis].is_finite() || extent[axis] <= 0.0 {
            continue;
        }
        let mut count = [0usize; BINS];
        let boxes_of = &mut bins[axis];
        for &t in order.iter() {
            let b = bin_of(t, axis);
            count[b] += 1;
            boxes_of[b] = union(boxes_of[b], boxes[t as usize]);
        }
        // Left sides swept left to right, right sides right to left.
        let mut left = [(0.0f64, 0usize); BINS];
        let (mut acc, mut n) = (EMPTY, 0);
        for b in 0..BINS - 1 {
            acc = union(acc, boxes_of[b]);
            n += count[b];
            left[b] = (area(acc.0, acc.1), n);
        }
        let (mut acc, mut n) = (EMPTY, 0);
        for b in (1..BINS).rev() {
            acc = union(acc, boxes_of[b]);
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
        return median_split(centroids, order).map(|split| (split, None));
    }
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
    let side =
        |range: std::ops::Range<usize>| bins[axis][range].iter().fold(EMPTY, |a, &b| union(a, b));
    (split > 0 && split < order.len())
        .then(|| (split, Some([side(0..first_right), side(first_right..BINS)])))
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
fn median_split(centroids: &[Vec3], order: &mut [u32]) -> Option<usize> {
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
    Some(mid)
}

/// The slab test of a wide node's lanes against the ray `origin + t dir`
/// (`inv` its direction's reciprocal), clipped to `(t_min, t_max)`: each
/// lane's entry `t` and the mask of the lanes that pass. No NaN arises
/// ([`TINY_DIR`] keeps `inv` finite), and on
/// numbers that are never NaN `Vec4`'s `min` and `max` (`a < b ? a : b`
/// on x86, `f32::min` elsewhere) agree on every platform up to the sign
/// of a zero, which no comparison sees.
fn slab4(node: &Wide, origin: Vec3, inv: Vec3, t_min: f32, t_max: f32) -> ([f32; 4], u32) {
    let mut near = Vec4::splat(t_min);
    let mut far = Vec4::splat(t_max);
    for axis in 0..3 {
        let (o, i) = (Vec4::splat(origin[axis]), Vec4::splat(inv[axis]));
        let t0 = (node.lo[axis] - o) * i;
        let t1 = (node.hi[axis] - o) * i;
        near = t0.min(t1).max(near);
        far = t0.max(t1).min(far);
    }
    (near.to_array(), near.cmple(far).bitmask())
}

/// Up to four triangles of a leaf by component (corner 0, edge 1, edge
/// 2, each `[x, y, z]` over the lanes), tested together. An empty lane is
/// all zeros, whose determinant is 0 (or NaN): never hit.
#[derive(Clone, Copy, Debug)]
struct Quad {
    a: [Vec4; 3],
    e1: [Vec4; 3],
    e2: [Vec4; 3],
}

impl Quad {
    fn new(tris: &[[Vec3; 3]]) -> Quad {
        let lanes = |part: usize| {
            std::array::from_fn(|axis| {
                Vec4::from_array(std::array::from_fn(|l| {
                    tris.get(l).map_or(0.0, |t| t[part][axis])
                }))
            })
        };
        Quad {
            a: lanes(0),
            e1: lanes(1),
            e2: lanes(2),
        }
    }

    /// [`hit`] for each lane: the same operations in the same order on
    /// the same numbers (`cross` and `dot` written out as glam's `Vec3`
    /// computes them; no fused multiply-add), and the same comparisons,
    /// so each lane answers as `hit` does on its triangle.
    fn hit(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        type V = [Vec4; 3];
        let cross = |a: V, b: V| -> V {
            [
                a[1] * b[2] - b[1] * a[2],
                a[2] * b[0] - b[2] * a[0],
                a[0] * b[1] - b[0] * a[1],
            ]
        };
        let dot = |a: V, b: V| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let dir = [ray.dir.x, ray.dir.y, ray.dir.z].map(Vec4::splat);
        let origin = [ray.origin.x, ray.origin.y, ray.origin.z].map(Vec4::splat);
        let p = cross(dir, self.e2);
        let det = dot(self.e1, p);
        let inv = Vec4::ONE / det;
        let s = [0, 1, 2].map(|axis| origin[axis] - self.a[axis]);
        let u = dot(s, p) * inv;
        let q = cross(s, self.e1);
        let v = dot(dir, q) * inv;
        let t = dot(self.e2, q) * inv;
        let ok = det.cmpne(Vec4::ZERO)
            & det.abs().cmplt(Vec4::INFINITY)
            & u.cmpge(Vec4::ZERO)
            & u.cmple(Vec4::ONE)
            & !v.cmplt(Vec4::ZERO)
            & !(u + v).cmpgt(Vec4::ONE)
            & t.cmpgt(Vec4::splat(t_min))
            & t.cmplt(Vec4::splat(t_max));
        ok.any()
    }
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

    /// A fixed linear congruential sequence in `[0, 1)`.
    fn lcg(mut state: u64) -> impl FnMut() -> f32 {
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as f32) / (1u64 << 31) as f32
        }
    }

    /// `n` random triangles of corners within `size / 2` of centres in
    /// `[0, 10)^3`.
    fn cloud(next: &mut impl FnMut() -> f32, n: u32, size: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for t in 0..n {
            let c = Vec3::new(next(), next(), next()) * 10.0;
            for _ in 0..3 {
                positions.push(c + (Vec3::new(next(), next(), next()) - 0.5) * size);
            }
            triangles.push([3 * t, 3 * t + 1, 3 * t + 2]);
        }
        (positions, triangles)
    }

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
        let mut next = lcg(12345);
        let (positions, triangles) = cloud(&mut next, 500, 1.0);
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

    #[test]
    fn four_triangles_at_once_answer_as_each_one_alone() {
        // Rays aimed at corners, at points of the edges (u = 0, v = 0,
        // u + v = 1, where the comparisons decide), inside and just
        // outside, at triangles of every shape including slivers and
        // degenerate ones, and quads of one to four triangles: the lane
        // test against `hit` on each triangle, ray by ray.
        let mut next = lcg(99);
        let (mut hits, mut rays) = (0, 0);
        for case in 0..4000usize {
            let count = 1 + case % 4;
            let tris: Vec<[Vec3; 3]> = (0..count)
                .map(|k| {
                    let a = Vec3::new(next(), next(), next()) * 4.0;
                    let e1 = Vec3::new(next(), next(), next()) - 0.5;
                    let e2 = match (case + k) % 5 {
                        0 => e1 * 2.0, // degenerate: det = 0
                        1 => e1 + Vec3::splat(1e-6),
                        _ => Vec3::new(next(), next(), next()) - 0.5,
                    };
                    [a, e1, e2]
                })
                .collect();
            let quad = Quad::new(&tris);
            let t = tris[case % count];
            let x = next();
            let aim = match case % 6 {
                0 => t[0],
                1 => t[0] + t[1] * x,
                2 => t[0] + t[2] * x,
                3 => t[0] + t[1] * x + t[2] * (1.0 - x),
                4 => t[0] + (t[1] + t[2]) * 0.3,
                _ => t[0] + t[1] * 0.7 + t[2] * 0.31,
            };
            let origin = Vec3::new(next(), next(), next()) * 8.0 - 2.0;
            for (dir, t_max) in [
                (aim - origin, 1.0),
                (aim - origin, 0.999_999),
                ((aim - origin) * 0.5, f32::INFINITY),
            ] {
                let ray = Ray { origin, dir };
                let want = tris.iter().any(|tri| hit(tri, &ray, 0.0, t_max));
                assert_eq!(
                    quad.hit(&ray, 0.0, t_max),
                    want,
                    "case {case}: {ray:?}, t_max {t_max}"
                );
                hits += usize::from(want);
                rays += 1;
            }
        }
        assert!(hits > rays / 5 && hits < rays * 4 / 5, "{hits} of {rays}");
    }

    #[test]
    fn a_ray_through_every_box_finds_the_one_triangle_it_meets() {
        // Clusters of 40 triangles at x = 1.5^k (k < 60), each triangle
        // inside [x, x + 1] x [0, 1] x [0, 1], and a ray along +x at
        // y = 0.3, z = 0.6: inside every box, outside every triangle
        // (u = -0.3 on paper). The binned SAH peels the farthest clusters
        // one by one, so the tree is a long chain with whole clusters
        // beside it, the traversal visits all of it, nearest first, and
        // its stack grows past the array on the way down (three clusters
        // a wide level). One small wall across the ray at x = 1.5^3 + 0.5,
        // pushed deep on that way, is the only thing it can hit: a
        // traversal that dropped what did not fit would miss it.
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        fn add(positions: &mut Vec<Vec3>, triangles: &mut Vec<[u32; 3]>, c: [Vec3; 3]) {
            let base = positions.len() as u32;
            positions.extend(c);
            triangles.push([base, base + 1, base + 2]);
        }
        for k in 0..60 {
            for j in 0..40 {
                let x = 1.5f32.powi(k) + j as f32 * 0.02;
                add(
                    &mut positions,
                    &mut triangles,
                    [
                        Vec3::new(x, 0.0, 0.0),
                        Vec3::new(x + 1.0, 1.0, 0.0),
                        Vec3::new(x, 1.0, 1.0),
                    ],
                );
            }
        }
        let ray = Ray {
            origin: Vec3::new(-1.0, 0.3, 0.6),
            dir: Vec3::X,
        };
        let open = Bvh::new(&positions, &triangles);
        assert!(!open.occluded(&ray, 0.0, f32::INFINITY));
        assert!(!brute(&positions, &triangles, &ray, f32::INFINITY));
        let w = 1.5f32.powi(3) + 0.5;
        add(
            &mut positions,
            &mut triangles,
            [
                Vec3::new(w, 0.2, 0.5),
                Vec3::new(w, 0.4, 0.5),
                Vec3::new(w, 0.3, 0.7),
            ],
        );
        let walled = Bvh::new(&positions, &triangles);
        assert!(brute(&positions, &triangles, &ray, f32::INFINITY));
        assert!(walled.occluded(&ray, 0.0, f32::INFINITY));
        // The wall is w + 1 away; nothing before it.
        assert!(!walled.occluded(&ray, 0.0, w + 0.99));
    }

    /// The depth of the binary tree below node `k`.
    fn depth(nodes: &[Node], k: usize) -> usize {
        let node = &nodes[k];
        if node.count & INNER == 0 {
            1
        } else {
            1 + depth(nodes, k + 1).max(depth(nodes, node.index as usize))
        }
    }

    /// The binary tree's own traversal, the slower twin of the wide one:
    /// every node's box tested alone, with the slab test written out
    /// (`(lo - o) * inv`, `(hi - o) * inv` per axis, rounded per step).
    fn binary_occluded(nodes: &[Node], tris: &[[Vec3; 3]], ray: &Ray, t_max: f32) -> bool {
        let inv = Vec3::new(
            1.0 / if ray.dir.x.abs() < TINY_DIR {
                TINY_DIR.copysign(ray.dir.x)
            } else {
                ray.dir.x
            },
            1.0 / if ray.dir.y.abs() < TINY_DIR {
                TINY_DIR.copysign(ray.dir.y)
            } else {
                ray.dir.y
            },
            1.0 / if ray.dir.z.abs() < TINY_DIR {
                TINY_DIR.copysign(ray.dir.z)
            } else {
                ray.dir.z
            },
        );
        let passes = |node: &Node| {
            let (mut near, mut far) = (0.0f32, t_max);
            for a in 0..3 {
                let t0 = (node.lo[a] - ray.origin[a]) * inv[a];
                let t1 = (node.hi[a] - ray.origin[a]) * inv[a];
                near = near.max(t0.min(t1));
                far = far.min(t0.max(t1));
            }
            near <= far
        };
        let mut stack = vec![0usize];
        while let Some(k) = stack.pop() {
            let node = &nodes[k];
            if !passes(node) {
                continue;
            }
            if node.count & INNER == 0 {
                let first = node.index as usize;
                if tris[first..first + node.count as usize]
                    .iter()
                    .any(|t| hit(t, ray, 0.0, t_max))
                {
                    return true;
                }
            } else {
                stack.extend([k + 1, node.index as usize]);
            }
        }
        false
    }

    #[test]
    fn the_wide_tree_answers_as_the_binary_tree_even_on_rays_aimed_at_corners_and_edges() {
        // Rays aimed exactly at triangle corners, edge midpoints and box
        // corners of the cloud, where the rounding of the slab test
        // decides: the wide tree tests other boxes than the binary tree
        // does, and must reach the same leaves (module documentation).
        let mut next = lcg(4242);
        let (positions, triangles) = cloud(&mut next, 2000, 0.6);
        let bvh = Bvh::new(&positions, &triangles);
        let corners = corners_of(&positions, &triangles);
        let (nodes, order) = binary(&corners);
        let tris = in_leaf_order(&corners, &order);
        let mut hits = 0;
        for k in 0..6000usize {
            let origin = Vec3::new(next(), next(), next()) * 14.0 - 2.0;
            let t = &corners[k % corners.len()];
            let node = &nodes[k % nodes.len()];
            let aim = match k % 4 {
                0 => t[k % 3],
                1 => (t[0] + t[1]) * 0.5,
                2 => node.lo,
                _ => Vec3::new(node.lo.x, node.hi.y, node.lo.z),
            };
            for (dir, t_max) in [
                (aim - origin, 1.0),
                ((aim - origin).normalize(), f32::INFINITY),
            ] {
                let ray = Ray { origin, dir };
                let want = binary_occluded(&nodes, &tris, &ray, t_max);
                assert_eq!(
                    bvh.occluded(&ray, 0.0, t_max),
                    want,
                    "ray {k}: {ray:?}, t_max {t_max}"
                );
                hits += usize::from(want);
            }
        }
        assert!(hits > 1000 && hits < 11000, "{hits}");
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
            let d = depth(&binary(&corners_of(&positions, &triangles)).0, 0);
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
