//! Area-weighted vertex normals: the one routine every reader and generator uses.

use glam::{DVec3, Vec3};

/// Area-weighted unit vertex normals of a triangle mesh.
///
/// Each face adds its unnormalised cross product `(b − a) × (c − a)` (twice its area,
/// pointing outward for counter-clockwise faces) to its three vertices; sums are in f64.
/// Vertices no face touches, or whose faces cancel, get +Y so that every normal is a unit
/// vector.
///
/// # Shapes
/// - `positions`: `[n]`.
/// - `faces`: `[m]`, indices `< n` (see [`super::validate()`]).
/// - returns `[n]` unit vectors.
///
/// # Panics
/// On a face index `≥ n`.
pub fn vertex_normals(positions: &[Vec3], faces: &[[u32; 3]]) -> Vec<Vec3> {
    let mut out = Vec::new();
    vertex_normals_into(positions, faces, &mut out);
    out
}

/// [`vertex_normals`] into a caller-owned buffer (cleared and resized to `[n]`), so that a
/// per-frame caller does not allocate.
pub fn vertex_normals_into(positions: &[Vec3], faces: &[[u32; 3]], out: &mut Vec<Vec3>) {
    let mut acc = vec![DVec3::ZERO; positions.len()];
    for f in faces {
        let [a, b, c] = f.map(|i| positions[i as usize].as_dvec3());
        let n = (b - a).cross(c - a);
        for &i in f {
            acc[i as usize] += n;
        }
    }
    out.clear();
    out.extend(acc.iter().map(|n| if n.length_squared() > 0.0 { n.normalize().as_vec3() } else { Vec3::Y }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_faces_up_and_a_lone_vertex_gets_y() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 0.0, 1.0), Vec3::Z, Vec3::splat(5.0)];
        // Counter-clockwise seen from -Y: the normals point to -Y.
        let n = vertex_normals(&p, &[[0, 1, 2], [0, 2, 3]]);
        for v in &n[..4] {
            assert!((*v + Vec3::Y).length() < 1e-6, "{v}");
        }
        assert_eq!(n[4], Vec3::Y);
    }
}
