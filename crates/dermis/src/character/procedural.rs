//! The built-in procedural character: a smooth, watertight humanoid that needs no files.
//!
//! # The skeleton
//! 31 joints named exactly like the bones of a CMU Acclaim ASF skeleton (`root`, `lhipjoint`,
//! `lfemur`, …, `rthumb`), so CMU motions map onto it by name. Proportions follow the CMU
//! subjects, scaled to a 1.75 m tall adult. Conventions: metres, Y up, the character faces +Z,
//! its left is +X, the soles touch the floor `y = 0`.
//!
//! The rest pose is a **T-pose** (the CMU ASF rest pose): arms straight out along ±X, legs
//! straight down. Every joint sits at the *start* of the bone it is named after (the ASF
//! convention: `lfemur` is the hip, `ltibia` the knee, `lradius` the elbow) and every rest
//! rotation is the identity, so joint frames are aligned with the world axes.
//!
//! # The surface
//! A signed distance field `f(p)` is built as a smooth union (polynomial smooth-min) of rounded
//! cones and ellipsoids placed along the skeleton: pelvis, belly, chest, shoulders, neck, head,
//! upper and lower arms, hands, thumbs, thighs, shins and feet. It is sampled on a regular grid
//! of [`VOXEL`] metres and polygonised by naive surface nets (the `fast-surface-nets` crate), which
//! gives one shared vertex per surface cell, hence a closed mesh with no duplicated vertices.
//! Each vertex is then pulled onto the exact zero set by two Newton steps
//! `p ← p − f(p) ∇f / |∇f|²`, and its normal is the normalised gradient `∇f`.
//!
//! The result (tested): about 16k vertices, every edge shared by exactly two triangles, one
//! connected component of genus 0 (Euler characteristic 2), outward-facing triangles.
//! No weights are authored: weights come from the weight methods.

use glam::{DMat4, DVec3, Vec3};
use rayon::prelude::*;

use crate::character::{Character, Mesh};
use crate::skeleton::Skeleton;

/// Grid spacing of the polygonisation, metres.
pub const VOXEL: f64 = 0.01;

/// One joint of the procedural skeleton: name, parent name, world rest position (metres).
type JointSpec = (&'static str, Option<&'static str>, [f64; 3]);

/// Joint table of the left side and the centre line; the right side mirrors the `l…` joints.
const JOINTS: &[JointSpec] = &[
    ("root", None, [0.0, 0.98, 0.0]),
    ("lhipjoint", Some("root"), [0.0, 0.98, 0.0]),
    ("lfemur", Some("lhipjoint"), [0.092, 0.905, 0.0]),
    ("ltibia", Some("lfemur"), [0.10, 0.49, 0.0]),
    ("lfoot", Some("ltibia"), [0.10, 0.085, -0.01]),
    ("ltoes", Some("lfoot"), [0.10, 0.03, 0.125]),
    ("lowerback", Some("root"), [0.0, 0.98, 0.0]),
    ("upperback", Some("lowerback"), [0.0, 1.11, -0.01]),
    ("thorax", Some("upperback"), [0.0, 1.24, -0.01]),
    ("lowerneck", Some("thorax"), [0.0, 1.41, -0.01]),
    ("upperneck", Some("lowerneck"), [0.0, 1.49, 0.0]),
    ("head", Some("upperneck"), [0.0, 1.57, 0.01]),
    ("lclavicle", Some("thorax"), [0.0, 1.41, -0.01]),
    ("lhumerus", Some("lclavicle"), [0.185, 1.45, -0.01]),
    ("lradius", Some("lhumerus"), [0.465, 1.45, -0.01]),
    ("lwrist", Some("lradius"), [0.715, 1.45, -0.01]),
    ("lhand", Some("lwrist"), [0.755, 1.45, -0.01]),
    ("lfingers", Some("lhand"), [0.825, 1.45, -0.01]),
    ("lthumb", Some("lwrist"), [0.745, 1.44, 0.02]),
];

/// The procedural character's skeleton (31 CMU-named joints, T-pose; see the module docs).
pub fn procedural_skeleton() -> Skeleton {
    // Expand the table: centre joints once, each `l…` joint also mirrored as `r…`, in an order
    // where parents come first (the table itself is parent-first).
    let mut names: Vec<String> = Vec::new();
    let mut parents: Vec<Option<usize>> = Vec::new();
    let mut positions: Vec<DVec3> = Vec::new();
    let mut push = |name: String, parent: Option<String>, pos: DVec3, names: &mut Vec<String>| {
        let parent_index = parent.map(|p| names.iter().position(|n| *n == p).expect("joint table lists parents first"));
        names.push(name);
        parents.push(parent_index);
        positions.push(pos);
    };
    // Left side first (with the spine between), then the right side, mirroring every `l…` joint.
    for &(name, parent, p) in JOINTS {
        push(name.to_string(), parent.map(str::to_string), DVec3::from(p), &mut names);
    }
    for &(name, parent, p) in JOINTS {
        if let Some(rest) = name.strip_prefix('l').filter(|_| is_sided(name)) {
            let parent = parent.map(|q| if is_sided(q) { format!("r{}", &q[1..]) } else { q.to_string() });
            push(format!("r{rest}"), parent, DVec3::new(-p[0], p[1], p[2]), &mut names);
        }
    }
    let rest_local = (0..names.len())
        .map(|j| match parents[j] {
            Some(p) => DMat4::from_translation(positions[j] - positions[p]),
            None => DMat4::from_translation(positions[j]),
        })
        .collect();
    Skeleton::new(names, parents, rest_local).expect("the procedural skeleton satisfies the skeleton contract")
}

/// True for the left-side joints of the table (those mirrored to the right).
fn is_sided(name: &str) -> bool {
    name.starts_with('l') && name != "lowerback" && name != "lowerneck"
}

/// The procedural character: the [`procedural_skeleton`] with its smooth, watertight skin
/// (see the module docs). Deterministic: every call returns the same mesh, bit for bit.
pub fn procedural_character() -> Character {
    let skeleton = procedural_skeleton();
    let mesh = polygonise_body();
    let inverse_bind = skeleton.rest_world().iter().map(|m| m.inverse()).collect();
    Character::new("procedural", mesh, skeleton, inverse_bind, None)
}

/// A rounded cone (a capsule whose radius varies linearly from `ra` at `a` to `rb` at `b`) or
/// an ellipsoid, with the smoothing radius used when it joins the union.
#[derive(Clone, Copy)]
enum Part {
    Cone { a: DVec3, b: DVec3, ra: f64, rb: f64, blend: f64 },
    Ellipsoid { centre: DVec3, radii: DVec3, blend: f64 },
}

impl Part {
    /// Signed distance (exact for spheres and capsules, a close bound for the others; both
    /// are smooth, which is all the surface needs).
    fn distance(&self, p: DVec3) -> f64 {
        match *self {
            Part::Cone { a, b, ra, rb, .. } => {
                let ab = b - a;
                let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                (p - (a + ab * t)).length() - (ra + (rb - ra) * t)
            }
            Part::Ellipsoid { centre, radii, .. } => {
                // Quilez's ellipsoid bound: k0 (k0 - 1) / k1.
                let q = p - centre;
                let k0 = (q / radii).length();
                let k1 = (q / (radii * radii)).length();
                if k1 == 0.0 {
                    -radii.min_element()
                } else {
                    k0 * (k0 - 1.0) / k1
                }
            }
        }
    }

    fn blend(&self) -> f64 {
        match *self {
            Part::Cone { blend, .. } | Part::Ellipsoid { blend, .. } => blend,
        }
    }
}

/// Polynomial smooth minimum with blending radius `k` (equals `min` once `|a - b| >= k`).
fn smooth_min(a: f64, b: f64, k: f64) -> f64 {
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// The body's parts, left and right.
fn body_parts() -> Vec<Part> {
    let v = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
    let cone = |a: DVec3, b: DVec3, ra: f64, rb: f64, blend: f64| Part::Cone { a, b, ra, rb, blend };
    let ell = |centre: DVec3, radii: DVec3, blend: f64| Part::Ellipsoid { centre, radii, blend };
    let mut parts = vec![
        ell(v(0.0, 0.93, -0.005), v(0.165, 0.11, 0.115), 0.05),  // pelvis
        ell(v(0.0, 1.10, 0.0), v(0.145, 0.15, 0.105), 0.06),     // belly
        ell(v(0.0, 1.28, -0.005), v(0.17, 0.14, 0.115), 0.06),   // chest
        cone(v(-0.13, 1.405, -0.01), v(0.13, 1.405, -0.01), 0.06, 0.06, 0.05), // shoulder line
        cone(v(0.0, 1.37, -0.01), v(0.0, 1.58, 0.0), 0.056, 0.05, 0.04), // neck
        ell(v(0.0, 1.655, 0.015), v(0.08, 0.10, 0.095), 0.04),   // head
    ];
    for s in [1.0, -1.0] {
        parts.extend([
            cone(v(s * 0.16, 1.44, -0.01), v(s * 0.465, 1.45, -0.01), 0.054, 0.04, 0.04), // upper arm
            cone(v(s * 0.465, 1.45, -0.01), v(s * 0.715, 1.45, -0.01), 0.04, 0.03, 0.02), // forearm
            ell(v(s * 0.80, 1.45, -0.01), v(0.085, 0.024, 0.045), 0.025),                  // hand
            cone(v(s * 0.735, 1.445, 0.015), v(s * 0.79, 1.44, 0.06), 0.016, 0.012, 0.015), // thumb
            cone(v(s * 0.09, 0.93, 0.0), v(s * 0.10, 0.49, 0.0), 0.085, 0.055, 0.05),      // thigh
            cone(v(s * 0.10, 0.49, 0.0), v(s * 0.10, 0.09, -0.01), 0.055, 0.038, 0.03),    // shin
            cone(v(s * 0.10, 0.04, -0.035), v(s * 0.10, 0.03, 0.15), 0.04, 0.03, 0.03),    // foot
        ]);
    }
    parts
}

/// The body's signed distance at `p` (negative inside).
fn body_sdf(parts: &[Part], p: DVec3) -> f64 {
    let mut d = parts[0].distance(p);
    for part in &parts[1..] {
        d = smooth_min(d, part.distance(p), part.blend());
    }
    d
}

/// Forward-difference gradient of the body's distance field at `p`, given `f = f(p)`.
/// (Three evaluations; with a 1e-6 m step in f64 the error is far below the mesh's f32.)
fn body_gradient(parts: &[Part], p: DVec3, f: f64) -> DVec3 {
    const H: f64 = 1e-6;
    DVec3::new(
        body_sdf(parts, p + DVec3::X * H) - f,
        body_sdf(parts, p + DVec3::Y * H) - f,
        body_sdf(parts, p + DVec3::Z * H) - f,
    ) / H
}

/// Samples the field on the grid, runs surface nets, projects the vertices onto the surface.
fn polygonise_body() -> Mesh {
    use fast_surface_nets::ndshape::RuntimeShape;
    use fast_surface_nets::{surface_nets, SurfaceNetsBuffer};

    let parts = body_parts();
    // The grid covers the body with at least two empty cells on every side, so the surface never
    // touches the boundary (that is what makes the mesh closed).
    // The origin is offset by fractions of a cell so that no sample lands exactly on the round
    // numbers the parts are placed at (a zero sample would give two cells the same vertex);
    // x stays at half cells, which keeps the grid, hence the mesh, mirror-symmetric.
    let lo = DVec3::new(-0.955, -0.0263, -0.1659);
    let hi = DVec3::new(0.955, 1.80, 0.23);
    let dims = ((hi - lo) / VOXEL).ceil().as_uvec3() + 1;
    let shape = RuntimeShape::<u32, 3>::new([dims.x, dims.y, dims.z]);

    let sdf = sample_field(&parts, lo, [dims.x as usize, dims.y as usize, dims.z as usize], true);

    let mut buffer = SurfaceNetsBuffer::default();
    surface_nets(&sdf, &shape, [0; 3], [dims.x - 1, dims.y - 1, dims.z - 1], &mut buffer);

    // Grid coordinates → metres, then two Newton steps onto the zero set; normal = ∇f.
    let projected: Vec<(Vec3, Vec3)> = buffer
        .positions
        .par_iter()
        .map(|g| {
            let mut p = lo + DVec3::new(g[0] as f64, g[1] as f64, g[2] as f64) * VOXEL;
            let mut f = body_sdf(&parts, p);
            let mut grad = body_gradient(&parts, p, f);
            for _ in 0..2 {
                let g2 = grad.length_squared();
                let step = grad * (f / g2.max(1e-12));
                // A step longer than a cell would mean the field is badly behaved here;
                // keep the surface-nets position rather than risk folding a triangle.
                if g2 <= 1e-12 || step.length() >= VOXEL {
                    break;
                }
                p -= step;
                f = body_sdf(&parts, p);
                grad = body_gradient(&parts, p, f);
            }
            let n = grad.normalize_or(DVec3::Y);
            (p.as_vec3(), n.as_vec3())
        })
        .collect();
    let (positions, normals): (Vec<Vec3>, Vec<Vec3>) = projected.into_iter().unzip();

    let mut faces: Vec<[u32; 3]> = buffer.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    // Counter-clockwise seen from outside means a positive enclosed volume; flip if the
    // polygoniser's winding is the other way round.
    if signed_volume(&positions, &faces) < 0.0 {
        for f in &mut faces {
            f.swap(1, 2);
        }
    }
    Mesh { positions, normals, uvs: None, colors: None, faces }
}

/// Cells per side of the blocks [`sample_field`] skips when they are far from the surface.
const BLOCK: usize = 4;

/// Samples the field at `lo + (x, y, z) · VOXEL` for the grid `dims`, x fastest, then y, then z
/// (the order `ndshape::RuntimeShape::linearize` uses).
///
/// With `cull`, the field is first evaluated once per block of `BLOCK³` samples, at its centre
/// `c`; where `|f(c)|` exceeds twice the distance from `c` to the block's farthest sample plus
/// two cells, the block cannot hold the surface (the field changes by at most about one metre
/// per metre), so every sample takes `f(c)`: the sign is right and surface nets reads values only
/// in cells the surface crosses. Away from the body that skips most of the work; a test checks
/// the culled mesh equals the fully sampled one.
fn sample_field(parts: &[Part], lo: DVec3, dims: [usize; 3], cull: bool) -> Vec<f32> {
    let [nx, ny, nz] = dims;
    let mut sdf = vec![0f32; nx * ny * nz];
    let half_diagonal = 3f64.sqrt() * (BLOCK as f64 - 1.0) * 0.5 * VOXEL;
    let margin = 2.0 * half_diagonal + 2.0 * VOXEL;
    // One slab of BLOCK z-layers per task.
    sdf.par_chunks_mut(nx * ny * BLOCK).enumerate().for_each(|(bz, slab)| {
        let z0 = bz * BLOCK;
        let layers = slab.len() / (nx * ny);
        for by in (0..ny).step_by(BLOCK) {
            for bx in (0..nx).step_by(BLOCK) {
                let (xs, ys) = (bx..(bx + BLOCK).min(nx), by..(by + BLOCK).min(ny));
                let centre = lo + DVec3::new(bx as f64, by as f64, z0 as f64) * VOXEL + DVec3::splat((BLOCK as f64 - 1.0) * 0.5 * VOXEL);
                let far = if cull {
                    let d = body_sdf(parts, centre);
                    (d.abs() > margin).then_some(d as f32)
                } else {
                    None
                };
                for dz in 0..layers {
                    for y in ys.clone() {
                        for x in xs.clone() {
                            slab[(dz * ny + y) * nx + x] = match far {
                                Some(d) => d,
                                None => body_sdf(parts, lo + DVec3::new(x as f64, y as f64, (z0 + dz) as f64) * VOXEL) as f32,
                            };
                        }
                    }
                }
            }
        }
    });
    sdf
}

/// Volume enclosed by a closed triangle mesh (positive when the faces wind counter-clockwise
/// seen from outside), by the divergence theorem: Σ a · (b × c) / 6.
pub(crate) fn signed_volume(positions: &[Vec3], faces: &[[u32; 3]]) -> f64 {
    faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| positions[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// How many triangles use each undirected edge, and whether each directed edge is used once.
    fn edge_counts(faces: &[[u32; 3]]) -> (HashMap<(u32, u32), usize>, HashMap<(u32, u32), usize>) {
        let mut undirected = HashMap::new();
        let mut directed = HashMap::new();
        for f in faces {
            for i in 0..3 {
                let (a, b) = (f[i], f[(i + 1) % 3]);
                *undirected.entry((a.min(b), a.max(b))).or_insert(0) += 1;
                *directed.entry((a, b)).or_insert(0) += 1;
            }
        }
        (undirected, directed)
    }

    #[test]
    fn skeleton_has_the_cmu_names_in_a_t_pose() {
        let s = procedural_skeleton();
        assert_eq!(s.len(), 31);
        for name in ["root", "lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes", "rtoes", "lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head", "lclavicle", "lhumerus", "lradius", "lwrist", "lhand", "lfingers", "lthumb", "rthumb"] {
            assert!(s.index_of(name).is_some(), "missing joint {name}");
        }
        let p = s.rest_positions();
        let at = |n: &str| p[s.index_of(n).unwrap()];
        // T-pose: shoulder, elbow and wrist at one height; left arm along +X.
        assert!((at("lradius").y - at("lhumerus").y).abs() < 1e-12 && (at("lwrist").y - at("lhumerus").y).abs() < 1e-12);
        assert!(at("lwrist").x > at("lradius").x && at("lradius").x > at("lhumerus").x);
        // Mirror symmetry.
        for (j, name) in s.names.iter().enumerate() {
            if let Some(rest) = name.strip_prefix('r').filter(|_| name != "root") {
                let l = at(&format!("l{rest}"));
                assert!((p[j] - DVec3::new(-l.x, l.y, l.z)).length() < 1e-12, "{name}");
            }
        }
        // CMU-like proportions: femur and tibia about 0.41 m each.
        assert!(((at("ltibia") - at("lfemur")).length() - 0.415).abs() < 0.02);
        assert!(((at("lfoot") - at("ltibia")).length() - 0.405).abs() < 0.02);
    }

    #[test]
    fn surface_is_a_closed_oriented_genus_zero_manifold() {
        let c = procedural_character();
        let m = &c.mesh;
        let n = m.positions.len();
        assert!((10_000..=30_000).contains(&n), "{n} vertices");
        assert_eq!(m.normals.len(), n);
        let (undirected, directed) = edge_counts(&m.faces);
        let bad: Vec<_> = undirected.iter().filter(|(_, &c)| c != 2).take(5).collect();
        assert!(bad.is_empty(), "edges not shared by exactly two triangles: {bad:?}");
        // Consistent orientation: each directed edge once (its twin runs the other way).
        assert!(directed.values().all(|&c| c == 1), "inconsistently oriented triangles");
        // Euler characteristic V - E + F = 2: one closed component of genus 0.
        let chi = n as i64 - undirected.len() as i64 + m.faces.len() as i64;
        assert_eq!(chi, 2, "Euler characteristic");
        // Vertex manifold: the triangles around each vertex form a single fan. With consistent
        // orientation each face (v, a, b) links a -> b; following the links from any neighbour
        // must visit every incident face before returning.
        let mut fan: Vec<Vec<(u32, u32)>> = vec![Vec::new(); n];
        for f in &m.faces {
            for i in 0..3 {
                fan[f[i] as usize].push((f[(i + 1) % 3], f[(i + 2) % 3]));
            }
        }
        for (v, links) in fan.iter().enumerate() {
            assert!(links.len() >= 3, "vertex {v} is used by {} faces", links.len());
            let next: HashMap<u32, u32> = links.iter().copied().collect();
            let start = links[0].0;
            let (mut at, mut steps) = (start, 0);
            loop {
                at = next[&at];
                steps += 1;
                if at == start || steps > links.len() {
                    break;
                }
            }
            assert_eq!(steps, links.len(), "vertex {v}: its triangles form more than one fan");
        }
        // Outward orientation and a human-sized volume (about 0.06-0.08 m³ for 1.75 m).
        let vol = signed_volume(&m.positions, &m.faces);
        assert!((0.04..0.1).contains(&vol), "volume {vol}");
    }

    #[test]
    fn surface_fits_the_skeleton_and_the_floor() {
        let c = procedural_character();
        let (lo, hi) = c.mesh.positions.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        assert!((hi.y - 1.75).abs() < 0.02, "height {}", hi.y);
        assert!(lo.y.abs() < 0.005, "soles at y = {}", lo.y);
        assert!((hi.x + lo.x).abs() < 1e-3, "left/right extent {} {}", lo.x, hi.x);
        assert!(hi.x > 0.85 && hi.x < 0.95, "arm span half {}", hi.x);
        // Vertices lie on the zero set, normals are unit and point outward (along +∇f).
        let parts = body_parts();
        for (p, nrm) in c.mesh.positions.iter().zip(&c.mesh.normals) {
            let d = body_sdf(&parts, p.as_dvec3());
            assert!(d.abs() < 1e-3, "vertex {p} off the surface by {d}");
            assert!((nrm.length() - 1.0).abs() < 1e-5);
            let outside = body_sdf(&parts, (*p + *nrm * 0.002).as_dvec3());
            assert!(outside > d, "normal at {p} points inward");
        }
        // Triangles are not degenerate and agree with the vertex normals (no fold-overs).
        for f in &c.mesh.faces {
            let [a, b, cc] = f.map(|i| c.mesh.positions[i as usize]);
            let fnrm = (b - a).cross(cc - a);
            assert!(fnrm.length() > 1e-9, "degenerate face {f:?}");
            let vn = f.iter().map(|&i| c.mesh.normals[i as usize]).sum::<Vec3>();
            assert!(fnrm.dot(vn) > 0.0, "face {f:?} folds against the surface normal");
        }
        // Every joint lies inside the body.
        for (name, p) in c.skeleton.names.iter().zip(c.skeleton.rest_positions()) {
            assert!(body_sdf(&parts, p) < 0.0, "joint {name} at {p} is outside the skin");
        }
    }

    #[test]
    fn culling_far_blocks_changes_no_sign_near_the_surface() {
        // Where the culled field differs from the full one, both must have the same sign and be
        // more than a cell away from the surface, so surface nets gives the same mesh.
        let parts = body_parts();
        let lo = DVec3::new(-0.955, -0.0263, -0.1659);
        let dims = [192, 184, 40];
        let culled = sample_field(&parts, lo, dims, true);
        let full = sample_field(&parts, lo, dims, false);
        let mut skipped = 0;
        for (c, f) in culled.iter().zip(&full) {
            if c != f {
                skipped += 1;
                assert!(c.signum() == f.signum() && f.abs() > 2.0 * VOXEL as f32, "culled {c}, exact {f}");
            }
        }
        assert!(skipped > full.len() / 2, "culling skipped only {skipped} of {} samples", full.len());
    }

    #[test]
    fn is_deterministic() {
        let a = procedural_character();
        let b = procedural_character();
        assert_eq!(a.mesh, b.mesh);
    }

    #[test]
    fn inverse_bind_undoes_the_rest_pose() {
        let c = procedural_character();
        for (w, ib) in c.skeleton.rest_world().iter().zip(&c.inverse_bind) {
            assert!((*w * *ib).abs_diff_eq(DMat4::IDENTITY, 1e-12));
        }
    }
}
