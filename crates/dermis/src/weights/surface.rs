//! Surface operators shared by the weight methods and the weight metrics: vertex areas, the
//! clamped cotangent Laplacian, mean edge length and midpoint subdivision. (Validation,
//! edges and connected pieces are the mesh layer's: [`crate::mesh`].)
//!
//! # The cotangent Laplacian used everywhere in dermis
//!
//! For an edge `(i, j)` with opposite angles `α` and `β` in its (one or two, or more on a
//! non-manifold edge) triangles,
//!
//! ```text
//! c_ij = ½ Σ_opposite-angles cot θ          (clamped: each cot to ≤ 1e4, c_ij to ≥ δ)
//! ```
//!
//! so that `E(w) = ½ Σ_edges c_ij (w_i − w_j)²` equals `½ ∫ |∇w|² dA` for a piecewise-linear
//! field on a non-obtuse mesh. Robustness choices (documented because they change numbers):
//!
//! * a zero-area (degenerate) triangle contributes no cotangent (its angles are undefined);
//! * each cotangent is clamped to at most `1e4` (needle triangles) and every edge weight to at
//!   least `δ = 1e-8 · mean |c|`, so obtuse angles never produce negative weights (the
//!   operator is an M-matrix and heat weights stay in [0, 1]) and a piece whose triangles are
//!   all degenerate stays connected;
//! * vertex areas are barycentric (a third of each incident triangle) and at least
//!   `1e-8 · mean area`, so no row of the system vanishes.

use glam::Vec3;

use crate::mesh::edges;

/// Connected pieces, now [`crate::mesh::connected_components`]; re-exported under the old name.
pub use crate::mesh::connected_components as components;

/// A symmetric sparse operator in coordinate form: off-diagonal edges `(i, j, c_ij)` with
/// `i < j`, each edge once, plus the per-vertex barycentric area.
#[derive(Debug, Clone)]
pub struct Laplacian {
    /// `(i, j, c_ij)` with `i < j`, sorted by `(i, j)`, `c_ij > 0`.
    pub edges: Vec<(u32, u32, f64)>,
    /// Barycentric vertex areas `[n]`, strictly positive.
    pub areas: Vec<f64>,
}

impl Laplacian {
    /// `½ Σ_edges c_ij (w_i − w_j)²` for a field `w` `[n]`.
    pub fn dirichlet_energy(&self, w: &[f64]) -> f64 {
        0.5 * self.edges.iter().map(|&(i, j, c)| c * (w[i as usize] - w[j as usize]).powi(2)).sum::<f64>()
    }
}

/// Cotangent of the angle at `o` in the triangle `(o, a, b)`; `None` when the triangle has no
/// area (its angles are undefined).
fn cot_at(o: Vec3, a: Vec3, b: Vec3) -> Option<f64> {
    let (u, v) = ((a - o).as_dvec3(), (b - o).as_dvec3());
    let cross = u.cross(v).length();
    let scale = u.length() * v.length();
    if !(cross > 1e-12 * scale) || scale == 0.0 {
        return None;
    }
    Some((u.dot(v) / cross).min(1e4))
}

/// Builds the clamped cotangent Laplacian described in the module docs. Expects a validated
/// mesh. Faces that repeat a vertex are skipped.
pub fn cotangent_laplacian(positions: &[Vec3], faces: &[[u32; 3]]) -> Laplacian {
    let n = positions.len();
    let mut raw: Vec<(u32, u32, f64)> = Vec::with_capacity(faces.len() * 3);
    let mut areas = vec![0.0f64; n];
    for f in faces {
        let [a, b, c] = *f;
        if a == b || b == c || a == c {
            continue;
        }
        let (pa, pb, pc) = (positions[a as usize], positions[b as usize], positions[c as usize]);
        let area = 0.5 * (pb - pa).as_dvec3().cross((pc - pa).as_dvec3()).length();
        for v in [a, b, c] {
            areas[v as usize] += area / 3.0;
        }
        // The cotangent at each corner weighs the opposite edge.
        for (o, i, j) in [(a, b, c), (b, c, a), (c, a, b)] {
            let cot = cot_at(positions[o as usize], positions[i as usize], positions[j as usize]).unwrap_or(0.0);
            raw.push((i.min(j), i.max(j), 0.5 * cot));
        }
    }
    raw.sort_unstable_by_key(|&(i, j, _)| (i, j));
    let mut edges: Vec<(u32, u32, f64)> = Vec::with_capacity(raw.len() / 2 + 1);
    for (i, j, c) in raw {
        match edges.last_mut() {
            Some(last) if last.0 == i && last.1 == j => last.2 += c,
            _ => edges.push((i, j, c)),
        }
    }
    let mean_abs = edges.iter().map(|e| e.2.abs()).sum::<f64>() / edges.len().max(1) as f64;
    let delta = if mean_abs > 0.0 { 1e-8 * mean_abs } else { 1e-8 };
    for e in &mut edges {
        e.2 = e.2.max(delta);
    }
    let positive: Vec<f64> = areas.iter().copied().filter(|&a| a > 0.0).collect();
    let mean_area = if positive.is_empty() { 1.0 } else { positive.iter().sum::<f64>() / positive.len() as f64 };
    for a in &mut areas {
        *a = a.max(1e-8 * mean_area);
    }
    Laplacian { edges, areas }
}

/// Mean length of the distinct edges of the faces (0 for a mesh without faces).
pub fn mean_edge_length(positions: &[Vec3], faces: &[[u32; 3]]) -> f64 {
    let edges = edges(faces);
    if edges.is_empty() {
        return 0.0;
    }
    edges.iter().map(|&[a, b]| (positions[a as usize] - positions[b as usize]).length() as f64).sum::<f64>() / edges.len() as f64
}

/// Midpoint subdivision: every triangle becomes four. The original vertices keep their
/// indices `0..n`; new vertices (one per distinct edge) follow. Faces that repeat a vertex
/// are kept as they are.
pub fn subdivide_midpoint(positions: &[Vec3], faces: &[[u32; 3]]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut out = positions.to_vec();
    let mut midpoint = std::collections::HashMap::<(u32, u32), u32>::with_capacity(faces.len() * 3 / 2);
    let mut mid = |a: u32, b: u32, out: &mut Vec<Vec3>| -> u32 {
        let key = (a.min(b), a.max(b));
        *midpoint.entry(key).or_insert_with(|| {
            out.push(0.5 * (positions[a as usize] + positions[b as usize]));
            (out.len() - 1) as u32
        })
    };
    let mut new_faces = Vec::with_capacity(faces.len() * 4);
    for &[a, b, c] in faces {
        if a == b || b == c || a == c {
            new_faces.push([a, b, c]);
            continue;
        }
        let (ab, bc, ca) = (mid(a, b, &mut out), mid(b, c, &mut out), mid(c, a, &mut out));
        new_faces.extend_from_slice(&[[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    (out, new_faces)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A unit square split into `n × n` cells of two right triangles each.
    pub fn grid(n: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                p.push(Vec3::new(i as f32 / n as f32, j as f32 / n as f32, 0.0));
            }
        }
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let mut f = Vec::new();
        for j in 0..n {
            for i in 0..n {
                f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        (p, f)
    }

    #[test]
    fn linear_field_energy_is_half_gradient_squared() {
        let (p, f) = grid(8);
        let lap = cotangent_laplacian(&p, &f);
        let w: Vec<f64> = p.iter().map(|q| 3.0 * q.x as f64 - q.y as f64).collect();
        // ½ ∫ |∇w|² over the unit square = ½ (9 + 1).
        assert!((lap.dirichlet_energy(&w) - 5.0).abs() < 1e-5, "{}", lap.dirichlet_energy(&w));
        let total: f64 = lap.areas.iter().sum();
        assert!((total - 1.0).abs() < 1e-6);
    }

    #[test]
    fn degenerate_faces_give_finite_positive_operator() {
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0), Vec3::Y];
        let f = vec![[0, 1, 2], [0, 0, 3], [0, 1, 3]];
        let lap = cotangent_laplacian(&p, &f);
        assert!(lap.edges.iter().all(|e| e.2.is_finite() && e.2 > 0.0));
        assert!(lap.areas.iter().all(|a| a.is_finite() && *a > 0.0));
    }

    #[test]
    fn components_and_subdivision() {
        let (p, f) = grid(2);
        let mut f2 = f.clone();
        let off = p.len() as u32;
        f2.extend(f.iter().map(|t| [t[0] + off, t[1] + off, t[2] + off]));
        let (_, count) = components(2 * p.len() + 1, &f2);
        assert_eq!(count, 3); // two grids and one lone vertex
        let (sp, sf) = subdivide_midpoint(&p, &f);
        assert_eq!(sf.len(), 4 * f.len());
        assert_eq!(sp.len(), grid(4).0.len());
        assert_eq!(&sp[..p.len()], &p[..]);
    }
}
