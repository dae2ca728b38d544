//! Mesh operations the measures share: signed volumes, triangle areas, the normalised uniform
//! Laplacian and percentiles. Validation, edge lists and one-ring adjacency are the mesh
//! layer's ([`crate::mesh`]), re-exported here under their old paths.
//!
//! Everything is computed in f64 from the f32 positions, so that a measure's own rounding stays
//! far below the differences it reports.

use glam::{DVec3, Vec3};

pub use crate::mesh::{edges, validate_positions, Adjacency};

/// `p` as f64.
#[inline]
pub fn d(p: Vec3) -> DVec3 {
    p.as_dvec3()
}

/// Signed volume of the cones from `centre` to the triangles `faces`:
///
/// ```text
/// V = 1/6 · Σ_f (p0 − c) · ((p1 − c) × (p2 − c))
/// ```
///
/// For a closed, outward-oriented (counter-clockwise seen from outside) mesh this is the
/// enclosed volume whatever `c` is; for an open patch it is the volume swept from `c`.
pub fn signed_volume<'a>(positions: &[Vec3], faces: impl IntoIterator<Item = &'a [u32; 3]>, centre: DVec3) -> f64 {
    let mut six_v = 0.0;
    for f in faces {
        let a = d(positions[f[0] as usize]) - centre;
        let b = d(positions[f[1] as usize]) - centre;
        let c = d(positions[f[2] as usize]) - centre;
        six_v += a.dot(b.cross(c));
    }
    six_v / 6.0
}

/// Area of the triangle `a, b, c`: `|(b − a) × (c − a)| / 2`.
#[inline]
pub fn triangle_area(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    0.5 * (b - a).cross(c - a).length()
}

/// The normalised uniform Laplacian of vertex `v` (dimensionless):
///
/// ```text
/// δ_v = p_v − (1/|N(v)|) Σ_{u∈N(v)} p_u         (uniform Laplacian)
/// ℓ_v = (1/|N(v)|) Σ_{u∈N(v)} |p_u − p_v|        (mean incident edge length)
/// κ_v = |δ_v| / ℓ_v
/// ```
///
/// κ is invariant under rigid motions and uniform scaling; it is 0 on a flat, evenly spaced
/// patch and grows with bending and crumpling. Returns 0 for an isolated vertex or one whose
/// edges all have zero length.
pub fn normalised_laplacian(positions: &[Vec3], adjacency: &Adjacency, v: usize) -> f64 {
    let ring = adjacency.of(v);
    if ring.is_empty() {
        return 0.0;
    }
    let p = d(positions[v]);
    let mut mean = DVec3::ZERO;
    let mut edge = 0.0;
    for &u in ring {
        let q = d(positions[u as usize]);
        mean += q;
        edge += (q - p).length();
    }
    let k = ring.len() as f64;
    let (delta, ell) = (p - mean / k, edge / k);
    if ell > 0.0 {
        delta.length() / ell
    } else {
        0.0
    }
}

/// The `q`-quantile (0 ≤ q ≤ 1) of `values` by the nearest-rank rule: the
/// `⌈q · N⌉`-th smallest value (the smallest for q = 0). NaN when `values` is empty.
/// Reorders `values`.
pub fn percentile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let rank = ((q * values.len() as f64).ceil() as usize).clamp(1, values.len());
    let (_, nth, _) = values.select_nth_unstable_by(rank - 1, |a, b| a.total_cmp(b));
    *nth
}

/// Mean of `values`; NaN when empty.
pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_tetrahedron_volume() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
        // Outward-oriented faces of the corner tetrahedron.
        let faces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        for c in [DVec3::ZERO, DVec3::new(5.0, -3.0, 2.0)] {
            assert!((signed_volume(&p, &faces, c) - 1.0 / 6.0).abs() < 1e-12);
        }
    }

    #[test]
    fn percentile_nearest_rank() {
        let mut v: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(percentile(&mut v, 0.95), 19.0);
        assert_eq!(percentile(&mut v, 1.0), 20.0);
        assert_eq!(percentile(&mut v, 0.0), 1.0);
        assert!(percentile(&mut [], 0.5).is_nan());
    }

    #[test]
    fn laplacian_of_flat_fan_is_zero() {
        // A vertex at the centre of a regular hexagon.
        let mut p = vec![Vec3::ZERO];
        for i in 0..6 {
            let a = i as f32 * std::f32::consts::TAU / 6.0;
            p.push(Vec3::new(a.cos(), a.sin(), 0.0));
        }
        let faces: Vec<[u32; 3]> = (0..6).map(|i| [0, 1 + i, 1 + (i + 1) % 6]).collect();
        let adj = Adjacency::from_edges(p.len(), &edges(&faces));
        assert!(normalised_laplacian(&p, &adj, 0) < 1e-7);
        // Lift the centre: δ = h, ℓ = sqrt(1 + h²).
        p[0].z = 0.5;
        let want = 0.5 / (1.0f64 + 0.25).sqrt();
        assert!((normalised_laplacian(&p, &adj, 0) - want).abs() < 1e-6);
    }
}
