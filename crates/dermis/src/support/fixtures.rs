//! Procedural test and benchmark subjects with known answers: the two-bone cylinder (the
//! classic skinning test limb) and a UV sphere. (Formerly `metrics::fixtures`.)

use glam::{DMat4, DVec3, Vec3};

use crate::error::{Error, Result};
use crate::mesh::{Mesh, Weights};
use crate::skeleton::Skeleton;

/// Shape of a [`two_bone_cylinder`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderSpec {
    /// Total length along +X, metres; the joint sits at `length / 2`.
    pub length: f32,
    /// Radius, metres.
    pub radius: f32,
    /// Segments along the axis (rings of vertices: `rings + 1`); even, so that one ring lies
    /// exactly on the joint.
    pub rings: usize,
    /// Vertices around each ring, ≥ 3.
    pub sectors: usize,
    /// Width of the band over which the weight moves from the first bone to the second,
    /// metres, centred on the joint; `0 < blend_width ≤ length`.
    pub blend_width: f32,
}

impl Default for CylinderSpec {
    /// A forearm-sized limb: 0.5 m long, 5 cm radius, 40 × 32 segments, 10 cm blend band.
    fn default() -> Self {
        CylinderSpec { length: 0.5, radius: 0.05, rings: 40, sectors: 32, blend_width: 0.1 }
    }
}

/// A skinned two-bone cylinder: mesh, weights and skeleton.
#[derive(Debug, Clone)]
pub struct Cylinder {
    /// Closed, watertight, outward-oriented mesh with radial normals (caps: ±X at the centres).
    pub mesh: Mesh,
    /// Two influences per vertex: joint 0 (`bone0`) and joint 1 (`bone1`).
    pub weights: Weights,
    /// Three joints in a chain along +X: `bone0` at the origin, `bone1` at the joint
    /// (`length / 2`), `tip` at the far end (a leaf that drives no vertex).
    pub skeleton: Skeleton,
}

/// Builds a closed cylinder along +X from `x = 0` to `x = length`, bound to a three-joint chain.
///
/// Vertices: `rings + 1` rings of `sectors` vertices (`x = length · r / rings`,
/// `(y, z) = radius · (cos θ, sin θ)`, `θ = 2π s / sectors`), then the two cap centres. Faces:
/// two triangles per side quad, a fan per cap, counter-clockwise seen from outside.
///
/// Weights: with `t = clamp((x − (length − blend_width)/2) / blend_width, 0, 1)`, the weight on
/// `bone1` is the smoothstep `w = 3t² − 2t³` and on `bone0` it is `1 − w`; the joint ring gets
/// exactly 0.5/0.5.
pub fn two_bone_cylinder(spec: &CylinderSpec) -> Result<Cylinder> {
    let CylinderSpec { length, radius, rings, sectors, blend_width } = *spec;
    if !(length.is_finite() && length > 0.0 && radius.is_finite() && radius > 0.0) {
        return Err(Error::invalid("cylinder", format!("length {length} and radius {radius} must be finite and positive")));
    }
    if rings < 2 || rings % 2 != 0 || rings > 100_000 {
        return Err(Error::invalid("cylinder.rings", format!("{rings}: need an even count in 2..=100000 (a ring on the joint)")));
    }
    if !(3..=100_000).contains(&sectors) {
        return Err(Error::invalid("cylinder.sectors", format!("{sectors}: need 3..=100000")));
    }
    if !(blend_width.is_finite() && blend_width > 0.0 && blend_width <= length) {
        return Err(Error::invalid("cylinder.blend_width", format!("{blend_width}: need 0 < blend_width <= length ({length})")));
    }
    let ring_count = rings + 1;
    let n = ring_count * sectors + 2;
    let mut positions = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    for r in 0..ring_count {
        let x = length * r as f32 / rings as f32;
        for s in 0..sectors {
            let theta = std::f32::consts::TAU * s as f32 / sectors as f32;
            let (sin, cos) = theta.sin_cos();
            positions.push(Vec3::new(x, radius * cos, radius * sin));
            normals.push(Vec3::new(0.0, cos, sin));
        }
    }
    let (start_cap, end_cap) = ((n - 2) as u32, (n - 1) as u32);
    positions.push(Vec3::ZERO);
    normals.push(-Vec3::X);
    positions.push(Vec3::new(length, 0.0, 0.0));
    normals.push(Vec3::X);

    let at = |r: usize, s: usize| (r * sectors + s % sectors) as u32;
    let mut faces = Vec::with_capacity(2 * rings * sectors + 2 * sectors);
    for r in 0..rings {
        for s in 0..sectors {
            // a → b runs along +X, a → d along +θ; (+θ) × (+X) points outward.
            let (a, b, c, d) = (at(r, s), at(r + 1, s), at(r + 1, s + 1), at(r, s + 1));
            faces.push([a, c, b]);
            faces.push([a, d, c]);
        }
    }
    for s in 0..sectors {
        faces.push([start_cap, at(0, s + 1), at(0, s)]);
        faces.push([end_cap, at(rings, s), at(rings, s + 1)]);
    }

    let blend_start = 0.5 * (length - blend_width);
    let mut indices = Vec::with_capacity(2 * n);
    let mut values = Vec::with_capacity(2 * n);
    for p in &positions {
        let t = ((p.x - blend_start) / blend_width).clamp(0.0, 1.0);
        let w = t * t * (3.0 - 2.0 * t);
        indices.extend([0u32, 1]);
        values.extend([1.0 - w, w]);
    }
    let weights = Weights::new(2, indices, values, 3)?;
    let half = DVec3::new(0.5 * length as f64, 0.0, 0.0);
    let skeleton = Skeleton::new(
        vec!["bone0".into(), "bone1".into(), "tip".into()],
        vec![None, Some(0), Some(1)],
        vec![DMat4::IDENTITY, DMat4::from_translation(half), DMat4::from_translation(half)],
    )?;
    Ok(Cylinder { mesh: Mesh { positions, normals, uvs: None, colors: None, faces }, weights, skeleton })
}

/// A closed UV sphere of `radius` about `centre`: `stacks − 1` rings of `sectors` vertices plus
/// two poles, outward-oriented. `stacks ≥ 2`, `sectors ≥ 3`.
pub fn uv_sphere(centre: Vec3, radius: f32, stacks: usize, sectors: usize) -> Result<(Vec<Vec3>, Vec<[u32; 3]>)> {
    if stacks < 2 || sectors < 3 || stacks > 100_000 || sectors > 100_000 {
        return Err(Error::invalid("sphere", format!("stacks {stacks} (need 2..=100000) and sectors {sectors} (need 3..=100000)")));
    }
    let mut p = vec![centre + Vec3::new(0.0, radius, 0.0)];
    for i in 1..stacks {
        let phi = std::f32::consts::PI * i as f32 / stacks as f32;
        for s in 0..sectors {
            let theta = std::f32::consts::TAU * s as f32 / sectors as f32;
            p.push(centre + radius * Vec3::new(phi.sin() * theta.cos(), phi.cos(), phi.sin() * theta.sin()));
        }
    }
    p.push(centre - Vec3::new(0.0, radius, 0.0));
    let south = (p.len() - 1) as u32;
    let ring = |i: usize, s: usize| (1 + (i - 1) * sectors + s % sectors) as u32;
    let mut f = Vec::new();
    for s in 0..sectors {
        f.push([0, ring(1, s + 1), ring(1, s)]);
        f.push([south, ring(stacks - 1, s), ring(stacks - 1, s + 1)]);
    }
    for i in 1..stacks - 1 {
        for s in 0..sectors {
            let (a, b, c, d) = (ring(i, s), ring(i, s + 1), ring(i + 1, s + 1), ring(i + 1, s));
            f.push([a, b, c]);
            f.push([a, c, d]);
        }
    }
    Ok((p, f))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::edges;
    use crate::metrics::mesh_ops::signed_volume;

    /// Every edge of a closed manifold mesh is used by exactly two faces, once each way.
    fn is_watertight(faces: &[[u32; 3]]) -> bool {
        let mut directed = std::collections::HashMap::new();
        for f in faces {
            for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
                *directed.entry((a, b)).or_insert(0) += 1;
            }
        }
        directed.iter().all(|(&(a, b), &c)| c == 1 && directed.get(&(b, a)) == Some(&1))
    }

    #[test]
    fn cylinder_is_closed_outward_and_weighted() {
        let spec = CylinderSpec::default();
        let c = two_bone_cylinder(&spec).unwrap();
        let m = &c.mesh;
        assert_eq!(m.positions.len(), 41 * 32 + 2);
        assert!(is_watertight(&m.faces));
        // Euler characteristic of a sphere.
        let (v, e, f) = (m.positions.len() as i64, edges(&m.faces).len() as i64, m.faces.len() as i64);
        assert_eq!(v - e + f, 2);
        // Positive volume close to π r² L (a polygon of 32 sides: r² · 32/2 · sin(2π/32)).
        let vol = signed_volume(&m.positions, &m.faces, DVec3::ZERO);
        let polygon = 0.05f64.powi(2) * 16.0 * (std::f64::consts::TAU / 32.0).sin();
        assert!((vol - polygon * 0.5).abs() < 1e-6, "{vol}");
        // Weights sum to 1, are monotone in x and exactly 0.5 on the joint ring.
        for v in 0..m.positions.len() {
            let (_, w) = c.weights.vertex(v);
            assert!((w[0] + w[1] - 1.0).abs() < 1e-6);
        }
        let (_, w) = c.weights.vertex(20 * 32);
        assert!((w[1] - 0.5).abs() < 1e-6);
        assert_eq!(c.weights.vertex(0).1[1], 0.0);
        assert_eq!(c.weights.vertex(40 * 32).1[1], 1.0);
        let joints = c.skeleton.rest_positions();
        assert!((joints[1] - DVec3::new(0.25, 0.0, 0.0)).length() < 1e-12);
        assert!((joints[2] - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn cylinder_rejects_bad_specs() {
        for spec in [
            CylinderSpec { rings: 3, ..Default::default() },
            CylinderSpec { sectors: 2, ..Default::default() },
            CylinderSpec { radius: f32::NAN, ..Default::default() },
            CylinderSpec { blend_width: 0.0, ..Default::default() },
            CylinderSpec { rings: usize::MAX - 1, ..Default::default() },
        ] {
            assert!(two_bone_cylinder(&spec).is_err(), "{spec:?}");
        }
    }

    #[test]
    fn sphere_is_closed_and_outward() {
        let (p, f) = uv_sphere(Vec3::new(1.0, 2.0, 3.0), 2.0, 24, 32).unwrap();
        assert!(is_watertight(&f));
        let vol = signed_volume(&p, &f, DVec3::ZERO);
        let ball = 4.0 / 3.0 * std::f64::consts::PI * 8.0;
        assert!(vol > 0.95 * ball && vol < ball, "{vol} vs {ball}");
    }
}
