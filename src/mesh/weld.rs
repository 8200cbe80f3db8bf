//! Welding: vertices at the same position become one, so that normals
//! average across seams a file left open (the teapot's patches, a cube's
//! split corners).
//!
//! Positions are compared exactly (bit for bit, with `-0.0 == 0.0`): a
//! tolerance would join vertices a model keeps apart on purpose, and files
//! with split seams repeat the same coordinates.

use glam::Vec3;
use std::collections::HashMap;

/// A welded mesh: unique positions in first-seen order, and the triangles
/// re-indexed onto them.
#[derive(Clone, Debug, PartialEq)]
pub struct Welded {
    /// Unique positions.
    pub positions: Vec<Vec3>,
    /// Triangles over `positions`.
    pub triangles: Vec<[u32; 3]>,
}

fn key(p: Vec3) -> [u32; 3] {
    // `+ 0.0` turns -0.0 into 0.0.
    (p + Vec3::ZERO).to_array().map(|c| (c + 0.0).to_bits())
}

/// Merges equal positions. Vertices no triangle uses are dropped.
pub fn weld(positions: &[Vec3], triangles: &[[u32; 3]]) -> Welded {
    let mut index: HashMap<[u32; 3], u32> = HashMap::with_capacity(positions.len());
    let mut remap = vec![u32::MAX; positions.len()];
    let mut unique = Vec::new();
    let mut id = |v: u32| -> u32 {
        let slot = &mut remap[v as usize];
        if *slot == u32::MAX {
            let p = positions[v as usize];
            *slot = *index.entry(key(p)).or_insert_with(|| {
                unique.push(p);
                (unique.len() - 1) as u32
            });
        }
        *slot
    };
    let triangles = triangles.iter().map(|t| t.map(&mut id)).collect();
    Welded {
        positions: unique,
        triangles,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_positions_become_one_vertex_and_unused_ones_go() {
        // Two triangles of a square, split along the diagonal, stored with
        // six vertices (two pairs repeated) and one stray vertex.
        let p = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-0.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(9.0, 9.0, 9.0),
        ];
        let w = weld(&p, &[[0, 1, 2], [3, 4, 5]]);
        assert_eq!(w.positions.len(), 4);
        assert_eq!(w.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }
}
