//! The glTF node hierarchy, checked and walked without recursion.
//!
//! The specification asks for "a set of disjoint strict trees": no node
//! lists itself as a child, no node has two parents, there is no cycle,
//! and a scene's roots are roots. Each rule is checked over every node of
//! the file before anything is walked, so that a hostile graph is refused
//! by name (`node 2 is a child of both node 0 and node 1`) instead of
//! overflowing the stack; then the chosen scene is walked with a stack of
//! its own, at most [`MAX_NODE_DEPTH`] levels deep.

use crate::mesh::{grouped, MeshError, MAX_NODE_DEPTH};
use glam::Mat4;
use std::path::Path;

/// A mesh drawn by a node (or, without a scene, by itself).
pub(crate) struct Instance {
    /// The mesh's index.
    pub(crate) mesh: usize,
    /// The node's world matrix.
    pub(crate) world: Mat4,
}

/// The most nodes of a cycle an error lists.
const MAX_LISTED: usize = 8;

/// Checks the hierarchy of `document` (of the file `path`).
fn check(document: &gltf::Document, path: &Path) -> Result<(), MeshError> {
    let refuse = |detail: String| MeshError::invalid(path, detail);
    let n = document.nodes().len();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for node in document.nodes() {
        let p = node.index();
        for child in node.children() {
            let c = child.index();
            if c == p {
                return Err(refuse(format!("node {p} lists itself as a child")));
            }
            match parent[c] {
                Some(q) if q == p => {
                    return Err(refuse(format!("node {p} lists node {c} twice as a child")))
                }
                Some(q) => {
                    return Err(refuse(format!(
                        "node {c} is a child of both node {q} and node {p}"
                    )))
                }
                None => parent[c] = Some(p),
            }
        }
    }
    // With one parent at most, a cycle is a walk up the parents that comes
    // back to where it started; each node is climbed through once.
    const UNSEEN: usize = usize::MAX;
    let mut seen_by = vec![UNSEEN; n];
    for start in 0..n {
        let mut k = start;
        while seen_by[k] == UNSEEN {
            seen_by[k] = start;
            match parent[k] {
                Some(p) => k = p,
                None => break,
            }
        }
        if seen_by[k] == start && parent[k].is_some() {
            let mut cycle = vec![k];
            let mut up = parent[k].expect("in a cycle");
            while up != k {
                cycle.push(up);
                up = parent[up].expect("in a cycle");
            }
            // Parents first, from the smallest index.
            cycle.reverse();
            let first = (0..cycle.len()).min_by_key(|&i| cycle[i]).unwrap_or(0);
            cycle.rotate_left(first);
            let mut listed: Vec<String> = cycle
                .iter()
                .take(MAX_LISTED)
                .map(|k| format!("node {k}"))
                .collect();
            listed.push(if cycle.len() > MAX_LISTED {
                "...".to_string()
            } else {
                format!("node {}", cycle[0])
            });
            return Err(refuse(format!(
                "the nodes form a cycle of children: {}",
                listed.join(" -> ")
            )));
        }
    }
    for scene in document.scenes() {
        let s = scene.index();
        let mut root_of = vec![false; n];
        for root in scene.nodes() {
            let r = root.index();
            if let Some(p) = parent[r] {
                return Err(refuse(format!(
                    "node {r} is a root of scene {s} and a child of node {p}"
                )));
            }
            if std::mem::replace(&mut root_of[r], true) {
                return Err(refuse(format!(
                    "node {r} is listed twice as a root of scene {s}"
                )));
            }
        }
    }
    Ok(())
}

/// Every mesh the default scene draws (else the first scene's; else every
/// mesh once, untransformed), with its node's world matrix.
pub(crate) fn instances(
    document: &gltf::Document,
    path: &Path,
) -> Result<Vec<Instance>, MeshError> {
    check(document, path)?;
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    let Some(scene) = scene else {
        return Ok(document
            .meshes()
            .map(|m| Instance {
                mesh: m.index(),
                world: Mat4::IDENTITY,
            })
            .collect());
    };
    let nodes: Vec<gltf::Node<'_>> = document.nodes().collect();
    let mut found = Vec::new();
    // (node, its level from 1 at the root, its parent's world matrix);
    // roots pushed last first, so that nodes come out in the file's order.
    let mut stack: Vec<(usize, usize, Mat4)> = scene
        .nodes()
        .map(|r| (r.index(), 1, Mat4::IDENTITY))
        .collect();
    stack.reverse();
    while let Some((k, level, parent)) = stack.pop() {
        if level > MAX_NODE_DEPTH {
            return Err(MeshError::limit(
                path,
                format!(
                    "node {k} is {} levels deep in scene {}, more than the {} a scene may nest",
                    grouped(level as u64),
                    scene.index(),
                    grouped(MAX_NODE_DEPTH as u64)
                ),
            ));
        }
        let node = &nodes[k];
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            found.push(Instance {
                mesh: mesh.index(),
                world,
            });
        }
        let first = stack.len();
        stack.extend(node.children().map(|c| (c.index(), level + 1, world)));
        stack[first..].reverse();
    }
    Ok(found)
}
