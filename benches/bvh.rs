//! `cargo bench --bench bvh`: our bounding volume hierarchy
//! (`src/render/bvh.rs`) against the maintained crates `bvh` (0.13) and
//! `obvhs` (0.4, its compressed wide CWBVH), as issue 10 asks before it
//! allows our own.
//!
//! The scene is `scripts/bench_render.sh`'s: the 100k-vertex dragon
//! (`../shared/data/meshes/dragon_vrip_res2_bin.ply`) placed with `--fit`,
//! 1280 x 720 from `--eye 0,1.2,3`, under `samples/venice_sunset_1k.hdr`,
//! at the default quality (32 AO rays per vertex out to the bounding
//! radius, 64 shadow directions per ground pixel). Every hierarchy
//! answers the renderer's own queries: `occlusion::per_vertex` and
//! `shadow::ratios` run unchanged over each, through the [`Occluder`]
//! interface, with the same triangle test ([`bvh::hit`], double-sided
//! Moller-Trumbore), so only the hierarchy and its traversal differ, and
//! the bench checks that every answer is the same as ours.
//!
//! Per hierarchy: the build (best of [`BUILDS`]), then the AO and the
//! shadow rays (best of [`RUNS`]), on all cores, in rays per second; the
//! rounds interleave the hierarchies, so that the load of a shared
//! machine weighs on all of them alike. `-- NAME` keeps ours and the
//! crates whose name contains NAME.
//! Without `../shared/data` it prints a skip message and exits.

use lightprobe::envmap::Grid;
use lightprobe::io::{read_map, ReadOptions};
use lightprobe::mesh::{self, Placement};
use lightprobe::render::bvh::{self, Bvh, Occluder, Ray};
use lightprobe::render::sampling::EnvSampler;
use lightprobe::render::{occlusion, shading, shadow, Camera, PLANE_LIFT};
use std::path::Path;
use std::time::{Duration, Instant};

/// Builds timed per hierarchy (the best is reported).
const BUILDS: usize = 3;
/// Runs of each ray set (the best is reported).
const RUNS: usize = 3;
const AO_RAYS: u32 = 32;
const SHADOW_SAMPLES: u32 = 64;

/// Triangles as the renderer's test wants them: corner 0, edge 1, edge 2.
fn edges(positions: &[glam::Vec3], triangles: &[[u32; 3]]) -> Vec<[glam::Vec3; 3]> {
    triangles
        .iter()
        .map(|t| {
            let c = t.map(|i| positions[i as usize]);
            [c[0], c[1] - c[0], c[2] - c[0]]
        })
        .collect()
}

/// A triangle for the `bvh` crate: its index, its bounds and the node
/// that holds it.
struct Shape {
    index: usize,
    lo: [f32; 3],
    hi: [f32; 3],
    node: usize,
}

impl ::bvh::aabb::Bounded<f32, 3> for Shape {
    fn aabb(&self) -> ::bvh::aabb::Aabb<f32, 3> {
        ::bvh::aabb::Aabb::with_bounds(self.lo.into(), self.hi.into())
    }
}

impl ::bvh::bounding_hierarchy::BHShape<f32, 3> for Shape {
    fn set_bh_node_index(&mut self, index: usize) {
        self.node = index;
    }
    fn bh_node_index(&self) -> usize {
        self.node
    }
}

/// The `bvh` crate's hierarchy, queried with its own (SIMD) ray-box test
/// over the infinite ray, the candidates tested with our triangle test.
struct CrateBvh {
    tree: ::bvh::bvh::Bvh<f32, 3>,
    shapes: Vec<Shape>,
    tris: Vec<[glam::Vec3; 3]>,
}

impl CrateBvh {
    fn new(positions: &[glam::Vec3], triangles: &[[u32; 3]]) -> CrateBvh {
        use ::bvh::bounding_hierarchy::BoundingHierarchy;
        let mut shapes: Vec<Shape> = triangles
            .iter()
            .enumerate()
            .map(|(index, t)| {
                let c = t.map(|i| positions[i as usize]);
                let (lo, hi) = (c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2]));
                Shape {
                    index,
                    lo: lo.to_array(),
                    hi: hi.to_array(),
                    node: 0,
                }
            })
            .collect();
        let tree = ::bvh::bvh::Bvh::build_par(&mut shapes);
        CrateBvh {
            tree,
            shapes,
            tris: edges(positions, triangles),
        }
    }
}

impl Occluder for CrateBvh {
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        // The crate normalises the direction; the renderer's are unit, so
        // `t` keeps its meaning.
        let r = ::bvh::ray::Ray::new(ray.origin.to_array().into(), ray.dir.to_array().into());
        self.tree
            .traverse_iterator(&r, &self.shapes)
            .any(|s| bvh::hit(&self.tris[s.index], ray, t_min, t_max))
    }
}

/// `obvhs`'s CWBVH (8-wide, compressed nodes, SIMD node tests), built by
/// its PLOC builder with the named preset and queried with its any-hit
/// traversal, the ray's `(t_min, t_max)` passed in.
struct CrateCwBvh {
    tree: obvhs::cwbvh::CwBvh,
    /// Our triangles in the order of the tree's primitive indices.
    tris: Vec<[glam::Vec3; 3]>,
}

impl CrateCwBvh {
    fn new(
        positions: &[glam::Vec3],
        triangles: &[[u32; 3]],
        params: obvhs::BvhBuildParams,
    ) -> CrateCwBvh {
        let tris: Vec<obvhs::triangle::Triangle> = triangles
            .iter()
            .map(|t| {
                let c = t.map(|i| positions[i as usize].to_array());
                obvhs::triangle::Triangle {
                    v0: c[0].into(),
                    v1: c[1].into(),
                    v2: c[2].into(),
                }
            })
            .collect();
        let tree =
            obvhs::cwbvh::builder::build_cwbvh_from_tris(&tris, params, &mut Duration::default());
        let ours = edges(positions, triangles);
        let tris = tree
            .primitive_indices
            .iter()
            .map(|&i| ours[i as usize])
            .collect();
        CrateCwBvh { tree, tris }
    }
}

impl Occluder for CrateCwBvh {
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        let r = obvhs::ray::Ray::new(
            ray.origin.to_array().into(),
            ray.dir.to_array().into(),
            t_min,
            t_max,
        );
        !self.tree.ray_traverse_miss(r, |_, id| {
            if bvh::hit(&self.tris[id], ray, t_min, t_max) {
                t_min
            } else {
                f32::INFINITY
            }
        })
    }
}

/// The scene's inputs.
struct Scene {
    mesh: mesh::Mesh,
    radius: f32,
    camera: Camera,
    sampler: EnvSampler,
    ground_y: f64,
}

/// One hierarchy's figures (best times over the runs).
struct Row {
    name: String,
    build: f64,
    ao: f64,
    shadow: f64,
    ao_rays: u64,
    shadow_rays: u64,
    /// Vertices whose occlusion differs from ours.
    ao_mismatches: usize,
    /// Pixels whose shadow ratio differs from ours.
    shadow_mismatches: usize,
}

/// A hierarchy under test, type-erased so that the runs can interleave.
type Query<'a> = Box<dyn Occluder + 'a>;

fn timed<T>(f: impl FnOnce() -> T) -> (f64, T) {
    let clock = Instant::now();
    let v = f();
    (clock.elapsed().as_secs_f64(), v)
}

/// One pass over the ray sets: seconds and per-vertex occlusion, seconds
/// and per-pixel shadow ratios with the rays traced.
type Traced = ((f64, Vec<f32>), (f64, (Vec<[f32; 3]>, u64)));

/// AO per vertex and shadow ratios per pixel over `occ`, each timed.
fn trace(scene: &Scene, occ: &dyn Occluder) -> Traced {
    let m = &scene.mesh;
    let ao = timed(|| {
        occlusion::per_vertex(
            occ,
            &m.positions,
            &m.normals,
            None,
            AO_RAYS,
            scene.radius,
            scene.radius,
            &|_| {},
        )
    });
    let catcher = shadow::Catcher::new(
        occ,
        &scene.sampler,
        shading::turn(0.0),
        scene.ground_y,
        SHADOW_SAMPLES,
        PLANE_LIFT * f64::from(scene.radius),
    );
    let shadow = timed(|| shadow::ratios(&scene.camera, &catcher, &|_| {}));
    (ao, shadow)
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let filter = args.iter().find(|a| !a.starts_with("--")).cloned();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dragon = root.join("../shared/data/meshes/dragon_vrip_res2_bin.ply");
    if !dragon.is_file() {
        println!(
            "skipped: ../shared/data absent ({} not found)",
            dragon.display()
        );
        return;
    }
    let mesh = mesh::load(&dragon)
        .expect("the dragon loads")
        .placed(&Placement::Fit {
            rotate_deg: glam::Vec3::ZERO,
            target: glam::Vec3::ZERO,
        });
    let (_, radius) = mesh.bounding_sphere();
    let ground_y = f64::from(mesh.bounds().0.y);
    let env = read_map(
        &root.join("samples/venice_sunset_1k.hdr"),
        &ReadOptions::default(),
    )
    .expect("the bundled probe reads");
    assert!(matches!(env.grid(), Grid::Equirect { .. }));
    let sampler = EnvSampler::new(&env).expect("the probe has a sky");
    let camera = Camera::look_at(
        glam::DVec3::new(0.0, 1.2, 3.0),
        glam::DVec3::ZERO,
        glam::DVec3::Y,
        40.0,
        1280,
        720,
    )
    .expect("a valid camera");
    let scene = Scene {
        mesh,
        radius,
        camera,
        sampler,
        ground_y,
    };
    let (p, t) = (&scene.mesh.positions, &scene.mesh.triangles);
    println!(
        "threads: {}, dragon: {} vertices, {} triangles; AO {} rays a vertex, shadow {} a ground pixel\n",
        rayon::current_num_threads(),
        p.len(),
        t.len(),
        AO_RAYS,
        SHADOW_SAMPLES
    );
    let wanted = |name: &str| filter.as_deref().is_none_or(|f| name.contains(f));
    type Build<'a> = Box<dyn Fn() -> Query<'a> + 'a>;
    let mut candidates: Vec<(&str, Build)> = vec![(
        "ours (binned SAH, 4 a leaf, sequential build)",
        Box::new(|| Box::new(Bvh::new(p, t))),
    )];
    if wanted("bvh 0.13") {
        candidates.push((
            "bvh 0.13 (build_par, SIMD ray)",
            Box::new(|| Box::new(CrateBvh::new(p, t))),
        ));
    }
    for (name, params) in [
        (
            "obvhs 0.4 CWBVH fast_build",
            obvhs::BvhBuildParams::fast_build(),
        ),
        (
            "obvhs 0.4 CWBVH medium_build",
            obvhs::BvhBuildParams::medium_build(),
        ),
    ] {
        if wanted(name) {
            candidates.push((
                name,
                Box::new(move || Box::new(CrateCwBvh::new(p, t, params))),
            ));
        }
    }
    // Builds, then the ray sets, each round over every hierarchy in turn,
    // so that a change of the machine's load falls on all of them.
    let mut rows: Vec<Row> = candidates
        .iter()
        .map(|(name, _)| Row {
            name: name.to_string(),
            build: f64::INFINITY,
            ao: f64::INFINITY,
            shadow: f64::INFINITY,
            ao_rays: p.len() as u64 * u64::from(AO_RAYS),
            shadow_rays: 0,
            ao_mismatches: 0,
            shadow_mismatches: 0,
        })
        .collect();
    let mut trees: Vec<Option<Query>> = candidates.iter().map(|_| None).collect();
    for _ in 0..BUILDS {
        for (k, (_, build)) in candidates.iter().enumerate() {
            let (s, tree) = timed(build);
            rows[k].build = rows[k].build.min(s);
            trees[k] = Some(tree);
        }
    }
    let mut reference: Option<(Vec<f32>, Vec<[f32; 3]>)> = None;
    for _ in 0..RUNS {
        for (k, tree) in trees.iter().enumerate() {
            let tree = tree.as_deref().expect("built above");
            let ((ao_s, ao), (shadow_s, (ratios, rays))) = trace(&scene, tree);
            let row = &mut rows[k];
            row.ao = row.ao.min(ao_s);
            row.shadow = row.shadow.min(shadow_s);
            row.shadow_rays = rays;
            match &reference {
                None => reference = Some((ao, ratios)),
                Some((a, r)) => {
                    row.ao_mismatches = a.iter().zip(&ao).filter(|(x, y)| x != y).count();
                    row.shadow_mismatches = r.iter().zip(&ratios).filter(|(x, y)| x != y).count();
                }
            }
        }
    }
    println!(
        "| hierarchy | build ms | AO s | AO M rays/s | shadow s | shadow M rays/s | vertices, pixels unlike ours |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for r in &rows {
        println!(
            "| {} | {:.0} | {:.3} | {:.2} | {:.3} | {:.2} | {}, {} |",
            r.name,
            r.build * 1e3,
            r.ao,
            r.ao_rays as f64 / r.ao / 1e6,
            r.shadow,
            r.shadow_rays as f64 / r.shadow / 1e6,
            r.ao_mismatches,
            r.shadow_mismatches
        );
    }
    let ours = &rows[0];
    println!("\nratios to ours (> 1: ours is faster or builds faster)");
    println!("| hierarchy | build | AO | shadow |");
    println!("|---|---:|---:|---:|");
    for r in &rows[1..] {
        println!(
            "| {} | {:.2} | {:.2} | {:.2} |",
            r.name,
            r.build / ours.build,
            r.ao / ours.ao,
            r.shadow / ours.shadow
        );
    }
}
