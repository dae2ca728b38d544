//! Self-intersection of a triangle mesh: the mesh layer's bounding-box tree
//! ([`AabbTree`], f64) over the triangles, and the triangle–triangle test of Möller (1997),
//! "A fast triangle-triangle intersection test", *Journal of Graphics Tools* 2(2).
//!
//! Triangles are closed sets: touching counts as intersecting. Pairs that share a vertex are
//! never tested (neighbours always touch); on a clean, rigidly moved manifold mesh the count is
//! therefore 0.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::mesh_ops::d;
use crate::mesh::{Aabb, AabbTree};

/// The f64 box of a triangle.
fn triangle_box(t: &[DVec3; 3]) -> Aabb<f64> {
    Aabb::of_points(&t.map(|p| p.to_array()))
}

/// A mesh's triangles with their box tree, built once per pose and queried many times.
pub struct IntersectionTree<'a> {
    positions: &'a [Vec3],
    faces: &'a [[u32; 3]],
    tree: AabbTree<f64>,
    /// The face of each tree item.
    face_of: Vec<u32>,
}

impl<'a> IntersectionTree<'a> {
    /// Builds the tree over all `faces` (`[m]`) of `positions` (`[n]`). Positions and faces
    /// must be valid (see [`crate::mesh::validate()`]).
    pub fn new(positions: &'a [Vec3], faces: &'a [[u32; 3]]) -> Self {
        Self::over(positions, faces, (0..faces.len() as u32).collect())
    }

    /// Builds the tree over only the faces that can meet one of `query` (face indices): those
    /// whose box overlaps the box around all the query faces. Enough for
    /// [`IntersectionTree::count_self_intersections`] with the same (or a smaller) query, and
    /// much cheaper than [`IntersectionTree::new`] when the query is a small region of a large
    /// mesh.
    pub fn near(positions: &'a [Vec3], faces: &'a [[u32; 3]], query: &[u32]) -> Self {
        let tri = |f: u32| faces[f as usize].map(|v| d(positions[v as usize]));
        let around = query.iter().fold(Aabb::EMPTY, |b, &f| b.union(triangle_box(&tri(f))));
        let near = (0..faces.len() as u32).filter(|&f| triangle_box(&tri(f)).overlaps(&around)).collect();
        Self::over(positions, faces, near)
    }

    fn over(positions: &'a [Vec3], faces: &'a [[u32; 3]], face_of: Vec<u32>) -> Self {
        let boxes = face_of.iter().map(|&f| triangle_box(&faces[f as usize].map(|v| d(positions[v as usize])))).collect();
        IntersectionTree { positions, faces, tree: AabbTree::build(boxes), face_of }
    }

    fn triangle(&self, f: usize) -> [DVec3; 3] {
        self.faces[f].map(|v| d(self.positions[v as usize]))
    }

    /// Counts the intersecting triangle pairs `{a, b}` with `a` among `query` (face indices,
    /// each below `faces.len()`; all faces when `None`) and `b` any face in the tree, pairs
    /// sharing a vertex excluded, each unordered pair once.
    pub fn count_self_intersections(&self, query: Option<&[u32]>) -> usize {
        let m = self.faces.len();
        let mut in_query = vec![query.is_none(); m];
        if let Some(q) = query {
            for &f in q {
                in_query[f as usize] = true;
            }
        }
        let query_faces: Vec<u32> = (0..m as u32).filter(|&f| in_query[f as usize]).collect();
        query_faces
            .par_iter()
            .map(|&a| {
                let a = a as usize;
                let (ta, fa) = (self.triangle(a), self.faces[a]);
                let mut hits = 0usize;
                self.tree.for_each_overlap(&triangle_box(&ta), |item| {
                    let b = self.face_of[item] as usize;
                    // Each unordered pair once: when both are queried, only from the smaller.
                    if b == a || (in_query[b] && b < a) {
                        return;
                    }
                    let fb = self.faces[b];
                    if fa.iter().any(|v| fb.contains(v)) {
                        return;
                    }
                    if triangles_intersect(&ta, &self.triangle(b)) {
                        hits += 1;
                    }
                });
                hits
            })
            .sum()
    }
}

/// [`IntersectionTree::count_self_intersections`] on a freshly built tree.
///
/// # Shapes
/// - `positions`: `[n]`; `faces`: `[m]`, valid (see [`crate::mesh::validate()`]).
/// - `query`: face indices `< m`, or `None` for all faces.
pub fn count_self_intersections(positions: &[Vec3], faces: &[[u32; 3]], query: Option<&[u32]>) -> usize {
    match query {
        None => IntersectionTree::new(positions, faces).count_self_intersections(None),
        Some(q) => IntersectionTree::near(positions, faces, q).count_self_intersections(query),
    }
}

/// Möller's test: do the closed triangles `t` and `u` intersect?
///
/// Each triangle's vertices are classified by signed distance to the other's plane; if one
/// triangle lies strictly on one side, they are disjoint. Otherwise both cross the line where
/// the planes meet, each in an interval, and they intersect iff the intervals overlap.
/// Coplanar triangles are tested in 2D (edge crossings, then containment).
pub fn triangles_intersect(t: &[DVec3; 3], u: &[DVec3; 3]) -> bool {
    // Distances below this (relative to the pair's size) count as "on the plane".
    let scale = (t[1] - t[0]).length().max((t[2] - t[0]).length()).max((u[1] - u[0]).length()).max((u[2] - u[0]).length());
    let eps = 1e-12 * scale;

    let n2 = (u[1] - u[0]).cross(u[2] - u[0]);
    let n2 = if n2.length() > 0.0 { n2.normalize() } else { return false };
    let du = plane_distances(t, n2, u[0], eps);
    if same_side(du) {
        return false;
    }
    let n1 = (t[1] - t[0]).cross(t[2] - t[0]);
    let n1 = if n1.length() > 0.0 { n1.normalize() } else { return false };
    let dv = plane_distances(u, n1, t[0], eps);
    if same_side(dv) {
        return false;
    }
    if du == [0.0; 3] {
        return coplanar_intersect(t, u, n1);
    }
    // Project onto the largest axis of the intersection line's direction (Möller's shortcut:
    // same ordering as the projection onto the line itself).
    let dir = n1.cross(n2);
    let ax = dir.abs();
    let axis = if ax.x >= ax.y && ax.x >= ax.z {
        0
    } else if ax.y >= ax.z {
        1
    } else {
        2
    };
    let pt = [t[0][axis], t[1][axis], t[2][axis]];
    let pu = [u[0][axis], u[1][axis], u[2][axis]];
    let (Some(a), Some(b)) = (interval(pt, du), interval(pu, dv)) else {
        return coplanar_intersect(t, u, n1);
    };
    a.0 <= b.1 && b.0 <= a.1
}

/// Signed distances of `t`'s vertices to the plane through `p` with unit normal `n`, snapped
/// to 0 within `eps`.
fn plane_distances(t: &[DVec3; 3], n: DVec3, p: DVec3, eps: f64) -> [f64; 3] {
    t.map(|v| {
        let s = n.dot(v - p);
        if s.abs() <= eps {
            0.0
        } else {
            s
        }
    })
}

/// True when all three distances are non-zero and of one sign.
fn same_side(d: [f64; 3]) -> bool {
    (d[0] > 0.0 && d[1] > 0.0 && d[2] > 0.0) || (d[0] < 0.0 && d[1] < 0.0 && d[2] < 0.0)
}

/// The interval (sorted) where a triangle with projected vertices `p` and plane distances `d`
/// crosses the other plane; `None` when it lies in that plane. The vertex alone on its side
/// is `k`; the crossing points lie on its two edges.
fn interval(p: [f64; 3], d: [f64; 3]) -> Option<(f64, f64)> {
    let k = if d[0] * d[1] > 0.0 {
        2
    } else if d[0] * d[2] > 0.0 {
        1
    } else if d[1] * d[2] > 0.0 || d[0] != 0.0 {
        0
    } else if d[1] != 0.0 {
        1
    } else if d[2] != 0.0 {
        2
    } else {
        return None;
    };
    let (i, j) = ((k + 1) % 3, (k + 2) % 3);
    let cross = |o: usize| if d[k] == d[o] { p[o] } else { p[k] + (p[o] - p[k]) * d[k] / (d[k] - d[o]) };
    let (a, b) = (cross(i), cross(j));
    Some(if a <= b { (a, b) } else { (b, a) })
}

/// Coplanar triangles (normal `n`): drop the coordinate where `n` is largest, then test the
/// nine edge pairs for crossings and each triangle for containing a vertex of the other.
fn coplanar_intersect(t: &[DVec3; 3], u: &[DVec3; 3], n: DVec3) -> bool {
    let a = n.abs();
    let (i, j) = if a.x >= a.y && a.x >= a.z {
        (1, 2)
    } else if a.y >= a.z {
        (0, 2)
    } else {
        (0, 1)
    };
    let p = t.map(|v| [v[i], v[j]]);
    let q = u.map(|v| [v[i], v[j]]);
    for e in 0..3 {
        for f in 0..3 {
            if segments_intersect(p[e], p[(e + 1) % 3], q[f], q[(f + 1) % 3]) {
                return true;
            }
        }
    }
    point_in_triangle(p[0], &q) || point_in_triangle(q[0], &p)
}

fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Closed 2D segments `ab` and `cd` intersect.
fn segments_intersect(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (o1, o2, o3, o4) = (orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b));
    if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
        return true;
    }
    let on = |p: [f64; 2], q: [f64; 2], r: [f64; 2], o: f64| {
        o == 0.0 && r[0] >= p[0].min(q[0]) && r[0] <= p[0].max(q[0]) && r[1] >= p[1].min(q[1]) && r[1] <= p[1].max(q[1])
    };
    on(a, b, c, o1) || on(a, b, d, o2) || on(c, d, a, o3) || on(c, d, b, o4)
}

/// `p` lies in the closed 2D triangle `t` (either orientation).
fn point_in_triangle(p: [f64; 2], t: &[[f64; 2]; 3]) -> bool {
    let (a, b, c) = (orient(t[0], t[1], p), orient(t[1], t[2], p), orient(t[2], t[0], p));
    (a >= 0.0 && b >= 0.0 && c >= 0.0) || (a <= 0.0 && b <= 0.0 && c <= 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> [DVec3; 3] {
        [DVec3::from(a), DVec3::from(b), DVec3::from(c)]
    }

    #[test]
    fn crossing_triangles_intersect() {
        let t = tri([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]);
        // Pierces t's interior.
        let u = tri([0.5, 0.5, -1.0], [0.5, 0.5, 1.0], [1.5, 1.5, 1.0]);
        assert!(triangles_intersect(&t, &u));
        assert!(triangles_intersect(&u, &t));
    }

    #[test]
    fn separated_triangles_do_not() {
        let t = tri([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        // Above the plane.
        assert!(!triangles_intersect(&t, &tri([0.0, 0.0, 0.1], [1.0, 0.0, 0.2], [0.0, 1.0, 0.3])));
        // Crosses t's plane but outside t (the planes' line misses t's interval).
        assert!(!triangles_intersect(&t, &tri([2.0, 2.0, -1.0], [2.0, 2.0, 1.0], [3.0, 3.0, 0.0])));
        // Crosses the plane near t but beyond its hypotenuse.
        assert!(!triangles_intersect(&t, &tri([0.6, 0.6, -1.0], [0.6, 0.6, 1.0], [1.0, 1.0, 0.0])));
    }

    #[test]
    fn coplanar_cases() {
        let t = tri([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        assert!(triangles_intersect(&t, &tri([0.2, 0.2, 0.0], [2.0, 0.2, 0.0], [0.2, 2.0, 0.0])));
        // Contained.
        assert!(triangles_intersect(&t, &tri([0.1, 0.1, 0.0], [0.3, 0.1, 0.0], [0.1, 0.3, 0.0])));
        assert!(!triangles_intersect(&t, &tri([1.0, 1.0, 0.0], [2.0, 1.0, 0.0], [1.0, 2.0, 0.0])));
    }
}
