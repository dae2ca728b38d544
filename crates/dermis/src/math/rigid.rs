//! Rigid parts of general affine transforms, for the skinning methods that blend rotations.
//!
//! A skinning matrix `M = [A | t]` may carry scale or shear in `A`. The polar decomposition
//! `A = R S` (R a rotation, S symmetric positive definite) splits it into
//!
//! ```text
//! M = [R | t] · [S | 0]        "stretch about the rest-space origin, then move rigidly"
//! ```
//!
//! which is what dual-quaternion skinning with volume preservation needs: the rigid factor
//! becomes a dual quaternion, the stretch is blended linearly.

use glam::{DMat3, DMat4, DQuat, DVec3};

/// `M = [R | t] · [S | 0]`: the rigid factor and the stretch of an affine transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidSplit {
    /// The rotation `R` as a unit quaternion.
    pub rotation: DQuat,
    /// The translation `t` (the matrix's last column).
    pub translation: DVec3,
    /// The symmetric stretch `S` (identity for a rigid matrix).
    pub stretch: DMat3,
}

impl RigidSplit {
    /// True when the stretch is the identity within `tolerance` (max absolute element error).
    #[must_use]
    pub fn is_rigid(&self, tolerance: f64) -> bool {
        max_abs_diff(&self.stretch, &DMat3::IDENTITY) <= tolerance
    }
}

fn max_abs_diff(a: &DMat3, b: &DMat3) -> f64 {
    let d = *a - *b;
    d.x_axis.abs().max(d.y_axis.abs()).max(d.z_axis.abs()).max_element()
}

/// Polar decomposition `A = R S` of a 3×3 matrix with positive determinant.
///
/// Scaled Newton iteration `R ← ½(γR + γ⁻¹R⁻ᵀ)` (Higham 1986), which converges quadratically
/// for any non-singular `A`. Returns `None` when `A` is non-finite, singular or a reflection
/// (`det A ≤ 0`): no rotation represents a mirror.
#[must_use]
pub fn polar_decompose(a: &DMat3) -> Option<(DMat3, DMat3)> {
    if !a.is_finite() {
        return None;
    }
    let det = a.determinant();
    let scale = a.x_axis.length_squared() + a.y_axis.length_squared() + a.z_axis.length_squared();
    if !(det > 1e-12 * scale.powf(1.5)) {
        return None;
    }
    let mut r = *a;
    for _ in 0..64 {
        let inv_t = r.inverse().transpose();
        let frob = |m: &DMat3| (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt();
        let gamma = (frob(&inv_t) / frob(&r)).sqrt();
        let next = (r * gamma + inv_t * (1.0 / gamma)) * 0.5;
        let converged = max_abs_diff(&next, &r) <= 1e-15;
        r = next;
        if converged {
            break;
        }
    }
    // S = Rᵀ A, symmetrised to remove round-off.
    let s = r.transpose() * *a;
    let s = (s + s.transpose()) * 0.5;
    Some((r, s))
}

/// `|AᵀA − I|` below which [`split_rigid`] takes `A` as a rotation as it stands (single-precision
/// rotations are orthogonal to about 1e-7).
const NEAR_ORTHOGONAL: f64 = 1e-6;

/// Splits an affine 4×4 transform into its rigid factor and stretch (see the module docs).
///
/// Returns `None` for a non-finite, singular, mirroring or projective matrix (last row not
/// `0 0 0 1`).
#[must_use]
pub fn split_rigid(m: &DMat4) -> Option<RigidSplit> {
    let row3 = m.row(3);
    if (row3 - glam::DVec4::W).abs().max_element() > 1e-9 {
        return None;
    }
    let a = DMat3::from_mat4(*m);
    let translation = m.w_axis.truncate();
    // Fast path for the common case, a rotation up to float round-off (AᵀA = I, det A > 0):
    // its nearest rotation is itself, so the Newton iteration is skipped. Skinning calls this
    // for every joint of every frame.
    if a.is_finite() && max_abs_diff(&(a.transpose() * a), &DMat3::IDENTITY) <= NEAR_ORTHOGONAL && a.determinant() > 0.0 {
        let rotation = DQuat::from_mat3(&a).normalize();
        let s = DMat3::from_quat(rotation).transpose() * a;
        return Some(RigidSplit { rotation, translation, stretch: (s + s.transpose()) * 0.5 });
    }
    let (r, stretch) = polar_decompose(&a)?;
    let rotation = DQuat::from_mat3(&r).normalize();
    Some(RigidSplit { rotation, translation, stretch })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_matrix_has_identity_stretch() {
        let q = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -1.0).normalize(), 2.0);
        let m = DMat4::from_rotation_translation(q, DVec3::new(1.0, 2.0, 3.0));
        let s = split_rigid(&m).unwrap();
        assert!(s.is_rigid(1e-12));
        assert!(s.rotation.abs_diff_eq(q, 1e-12) || s.rotation.abs_diff_eq(-q, 1e-12));
        assert_eq!(s.translation, DVec3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn near_rotations_take_the_fast_path_with_the_newton_result() {
        for i in 0..64 {
            let t = f64::from(i);
            let axis = DVec3::new(t.sin(), (1.3 * t).cos(), 0.5 + (0.7 * t).sin()).normalize();
            // Rounded to f32, as skinning matrices arrive: orthogonal to ~1e-7 only.
            let m = glam::Mat4::from_rotation_translation(glam::Quat::from_axis_angle(axis.as_vec3(), (0.37 * t) as f32), glam::Vec3::X).as_dmat4();
            let fast = split_rigid(&m).unwrap();
            let (r, s) = polar_decompose(&DMat3::from_mat4(m)).unwrap();
            assert!(DMat3::from_quat(fast.rotation).abs_diff_eq(r, 1e-6), "{i}");
            assert!(fast.stretch.abs_diff_eq(s, 1e-6), "{i}");
            assert!(fast.is_rigid(1e-6));
        }
    }

    #[test]
    fn recovers_rotation_and_stretch() {
        let q = DQuat::from_rotation_x(0.7);
        let stretch = DMat3::from_cols_array(&[2.0, 0.3, 0.0, 0.3, 1.0, 0.1, 0.0, 0.1, 0.5]);
        let a = DMat3::from_quat(q) * stretch;
        let (r, s) = polar_decompose(&a).unwrap();
        assert!(r.abs_diff_eq(DMat3::from_quat(q), 1e-12));
        assert!(s.abs_diff_eq(stretch, 1e-12));
        assert!(!split_rigid(&DMat4::from_mat3(a)).unwrap().is_rigid(1e-6));
    }

    #[test]
    fn refuses_mirrors_and_singular_matrices() {
        assert!(polar_decompose(&DMat3::from_diagonal(DVec3::new(-1.0, 1.0, 1.0))).is_none());
        assert!(polar_decompose(&DMat3::from_diagonal(DVec3::new(1.0, 0.0, 1.0))).is_none());
        assert!(polar_decompose(&DMat3::from_diagonal(DVec3::new(f64::NAN, 1.0, 1.0))).is_none());
        let mut projective = DMat4::IDENTITY;
        projective.x_axis.w = 0.5;
        assert!(split_rigid(&projective).is_none());
    }
}
