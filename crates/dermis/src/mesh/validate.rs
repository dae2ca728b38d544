//! The one check of a triangle mesh, run before every hot loop so that the loops need not.
//!
//! The contract every dermis stage shares: at least one vertex, every position finite, every
//! face index below the vertex count. Faces that repeat a vertex are a per-caller policy
//! ([`DegenerateFaces`]): the weight methods accept them (they only change the clamped
//! cotangent weights), the deformation measures reject them (a repeated vertex has no
//! triangle plane, and such a pair would always count as touching).
//!
//! Errors name the element: `mesh.faces[12, 1]: index 9 is not a vertex (there are 8)`,
//! `rest.positions[3]: position [NaN, 0, 0] is not finite`.

use glam::Vec3;

use crate::error::{Error, Result};

/// What [`validate`] does with a face that repeats a vertex (`[a, a, b]`). Zero-area faces
/// with three distinct vertices are always accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DegenerateFaces {
    /// Accept them (the weight methods: they skip or clamp such faces).
    Allow,
    /// Reject them, naming the face (the deformation measures).
    Reject,
}

/// Checks a mesh against the shared contract (module docs).
///
/// # Shapes
/// - `positions`: `[n]`, `n ≥ 1`, finite.
/// - `faces`: `[m]`, each index `< n`.
///
/// `what` prefixes the element names in errors (`what.positions[i]`, `what.faces[f, c]`).
///
/// # Errors
/// [`Error::Invalid`] naming the first offending element: an empty mesh, a non-finite
/// position, an index out of range, or (with [`DegenerateFaces::Reject`]) a face repeating a
/// vertex.
pub fn validate(positions: &[Vec3], faces: &[[u32; 3]], degenerate: DegenerateFaces, what: &str) -> Result<()> {
    if positions.is_empty() {
        return Err(Error::invalid(format!("{what}.positions"), "the mesh has no vertices"));
    }
    validate_positions(positions, positions.len(), &format!("{what}.positions"))?;
    let n = positions.len();
    for (f, face) in faces.iter().enumerate() {
        for (c, &v) in face.iter().enumerate() {
            if v as usize >= n {
                return Err(Error::invalid(format!("{what}.faces[{f}, {c}]"), format!("index {v} is not a vertex (there are {n})")));
            }
        }
        if degenerate == DegenerateFaces::Reject && (face[0] == face[1] || face[1] == face[2] || face[0] == face[2]) {
            return Err(Error::invalid(format!("{what}.faces[{f}]"), format!("triangle {face:?} repeats a vertex")));
        }
    }
    Ok(())
}

/// Checks that `positions` holds exactly `n` finite points (a posed copy of an `n`-vertex
/// mesh, say).
///
/// # Shapes
/// - `positions`: `[n]`.
///
/// `what` names the array in errors (`what[i]`).
///
/// # Errors
/// [`Error::Invalid`] on a length other than `n` or a non-finite position.
pub fn validate_positions(positions: &[Vec3], n: usize, what: &str) -> Result<()> {
    if positions.len() != n {
        return Err(Error::invalid(what, format!("{} positions, expected {n} (one per rest vertex)", positions.len())));
    }
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid(format!("{what}[{i}]"), format!("position {} is not finite", positions[i])));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangle() -> Vec<Vec3> {
        vec![Vec3::ZERO, Vec3::X, Vec3::Y]
    }

    #[test]
    fn accepts_a_valid_mesh() {
        validate(&triangle(), &[[0, 1, 2]], DegenerateFaces::Reject, "mesh").unwrap();
        validate(&triangle(), &[], DegenerateFaces::Reject, "mesh").unwrap();
    }

    #[test]
    fn rejects_an_empty_mesh() {
        let e = validate(&[], &[], DegenerateFaces::Allow, "mesh").unwrap_err().to_string();
        assert!(e.contains("mesh.positions") && e.contains("no vertices"), "{e}");
    }

    #[test]
    fn names_the_index_out_of_range() {
        let e = validate(&triangle(), &[[0, 1, 2], [0, 1, 9]], DegenerateFaces::Allow, "mesh").unwrap_err().to_string();
        assert_eq!(e, "mesh.faces[1, 2]: index 9 is not a vertex (there are 3)");
    }

    #[test]
    fn names_the_non_finite_position() {
        let mut p = triangle();
        p[1].y = f32::NAN;
        let e = validate(&p, &[], DegenerateFaces::Allow, "rest").unwrap_err().to_string();
        assert!(e.starts_with("rest.positions[1]: "), "{e}");
    }

    #[test]
    fn repeated_vertices_follow_the_policy() {
        validate(&triangle(), &[[0, 0, 2]], DegenerateFaces::Allow, "mesh").unwrap();
        let e = validate(&triangle(), &[[0, 1, 2], [0, 1, 1]], DegenerateFaces::Reject, "rest").unwrap_err().to_string();
        assert!(e.starts_with("rest.faces[1]: ") && e.contains("repeats"), "{e}");
    }

    #[test]
    fn positions_must_match_the_count() {
        let e = validate_positions(&triangle(), 4, "posed").unwrap_err().to_string();
        assert!(e.contains("expected 4"), "{e}");
        let e = validate_positions(&[Vec3::ZERO, Vec3::INFINITY], 2, "posed").unwrap_err().to_string();
        assert!(e.starts_with("posed[1]: "), "{e}");
    }
}
