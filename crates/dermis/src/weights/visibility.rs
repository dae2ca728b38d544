//! Bone-heat visibility: does the open segment `p → q` from a vertex to its bone cross the
//! surface? The mesh's triangles go into the mesh layer's [`AabbTree`] (f32); each candidate
//! is tested exactly by Möller–Trumbore.

use glam::Vec3;

use crate::mesh::{Aabb, AabbTree};

/// The triangles that can occlude, with their box tree. Degenerate (zero-area) triangles are
/// left out: they cannot occlude.
#[derive(Debug, Clone)]
pub(crate) struct Occluders {
    tree: AabbTree<f32>,
    /// Triangle corners `[t]`, by tree item.
    tris: Vec<[Vec3; 3]>,
    /// Mesh vertex indices of each triangle `[t]`, by tree item.
    ids: Vec<[u32; 3]>,
}

impl Occluders {
    /// Builds the tree over the non-degenerate `faces` (`[m]`) of a validated mesh
    /// (`positions [n]`).
    pub fn build(positions: &[Vec3], faces: &[[u32; 3]]) -> Self {
        let ids: Vec<[u32; 3]> = faces
            .iter()
            .filter(|f| {
                let (a, b, c) = (positions[f[0] as usize], positions[f[1] as usize], positions[f[2] as usize]);
                (b - a).cross(c - a).length_squared() > 0.0
            })
            .copied()
            .collect();
        let tris: Vec<[Vec3; 3]> = ids.iter().map(|f| f.map(|v| positions[v as usize])).collect();
        let boxes = tris.iter().map(|t| Aabb::of_points(&t.map(|p| p.to_array()))).collect();
        Occluders { tree: AabbTree::build(boxes), tris, ids }
    }

    /// True when some triangle not touching vertex `skip` crosses the segment `p + t(q − p)`
    /// for `t` in `(t_min, 1)`.
    pub fn segment_blocked(&self, p: Vec3, q: Vec3, skip: u32, t_min: f32) -> bool {
        let d = q - p;
        self.tree.any_on_segment(p.to_array(), q.to_array(), |i| {
            !self.ids[i].contains(&skip) && matches!(intersect(p, d, &self.tris[i]), Some(t) if t > t_min && t < 1.0)
        })
    }
}

/// Möller–Trumbore: the parameter `t` at which `p + t·d` crosses the triangle, if it does.
#[inline]
fn intersect(p: Vec3, d: Vec3, tri: &[Vec3; 3]) -> Option<f32> {
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let h = d.cross(e2);
    let det = e1.dot(h);
    if det.abs() < 1e-12 * e1.length_squared().max(e2.length_squared()) * d.length().max(1e-30) {
        return None; // parallel
    }
    let f = 1.0 / det;
    let s = p - tri[0];
    let u = f * s.dot(h);
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = s.cross(e1);
    let v = f * d.dot(qv);
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(f * e2.dot(qv))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_wall_and_ignores_what_it_should() {
        // A square wall in the plane x = 1, two triangles.
        let p = vec![Vec3::new(1.0, -1.0, -1.0), Vec3::new(1.0, 1.0, -1.0), Vec3::new(1.0, 1.0, 1.0), Vec3::new(1.0, -1.0, 1.0), Vec3::ZERO];
        let f = vec![[0, 1, 2], [0, 2, 3], [4, 4, 4]];
        let occ = Occluders::build(&p, &f);
        assert!(occ.segment_blocked(Vec3::ZERO, Vec3::new(2.0, 0.1, 0.2), u32::MAX, 0.0));
        assert!(!occ.segment_blocked(Vec3::ZERO, Vec3::new(0.9, 0.0, 0.0), u32::MAX, 0.0));
        assert!(!occ.segment_blocked(Vec3::ZERO, Vec3::new(2.0, 3.0, 0.0), u32::MAX, 0.0));
        // Triangles touching the skipped vertex never block.
        assert!(!occ.segment_blocked(Vec3::ZERO, Vec3::new(2.0, 0.1, 0.2), 2, 0.0));
    }

    #[test]
    fn many_triangles_agree_with_brute_force() {
        // A bumpy grid; compare tree answers with testing every triangle.
        let n = 20;
        let mut p = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
                p.push(Vec3::new(x, y, 0.1 * (7.0 * x).sin() * (5.0 * y).cos()));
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
        let occ = Occluders::build(&p, &f);
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 33) as f32) / (1u64 << 31) as f32
        };
        for _ in 0..500 {
            let a = Vec3::new(rnd(), rnd(), rnd() * 0.6 - 0.3);
            let b = Vec3::new(rnd(), rnd(), rnd() * 0.6 - 0.3);
            let brute = f.iter().any(|t| {
                let tri = [p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]];
                matches!(intersect(a, b - a, &tri), Some(t) if t > 0.0 && t < 1.0)
            });
            assert_eq!(occ.segment_blocked(a, b, u32::MAX, 0.0), brute);
        }
    }
}
