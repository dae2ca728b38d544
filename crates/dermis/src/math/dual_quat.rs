//! Unit dual quaternions: rigid transforms that blend without collapsing (Kavan et al. 2008).
//!
//! A dual quaternion is `σ = r + ε d` with `ε² = 0`. A *unit* dual quaternion has `|r| = 1` and
//! `r·d = 0` and represents the rigid transform "rotate by `r`, then translate by `t`" with
//!
//! ```text
//! d = ½ (t, 0) r          t = 2 d r*          (quaternion products; r* the conjugate)
//! ```
//!
//! Products compose transforms like matrices: `(a b)` applied to `p` is `a(b(p))`.
//! [`DualQuat`] is the f32 type of the skinning hot loops; [`DDualQuat`] the f64 twin used in
//! precomputation and tests. Both are written by hand here (glam has no dual quaternion).

use glam::{DMat3, DMat4, DQuat, DVec3, DVec4, Mat3, Mat4, Quat, Vec3, Vec4};

macro_rules! dual_quat {
    ($name:ident, $t:ty, $quat:ty, $vec3:ty, $vec4:ty, $mat3:ty, $mat4:ty, $doc:literal) => {
        #[doc = $doc]
        ///
        /// The real part `real` is the rotation, the dual part `dual` encodes the translation.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $name {
            /// Real part `r`: the rotation (unit length for a unit dual quaternion).
            pub real: $quat,
            /// Dual part `d = ½ t r`: orthogonal to `real` for a unit dual quaternion.
            pub dual: $quat,
        }

        impl $name {
            /// The identity transform.
            pub const IDENTITY: Self = Self { real: <$quat>::IDENTITY, dual: <$quat>::from_xyzw(0.0, 0.0, 0.0, 0.0) };

            /// From raw parts, with no normalisation.
            #[must_use]
            pub const fn from_parts(real: $quat, dual: $quat) -> Self {
                Self { real, dual }
            }

            /// "Rotate by `rotation` (unit), then translate by `translation`".
            #[must_use]
            pub fn from_rotation_translation(rotation: $quat, translation: $vec3) -> Self {
                let t = <$quat>::from_xyzw(translation.x, translation.y, translation.z, 0.0);
                Self { real: rotation, dual: (t * rotation) * 0.5 }
            }

            /// A pure translation.
            #[must_use]
            pub fn from_translation(translation: $vec3) -> Self {
                Self::from_rotation_translation(<$quat>::IDENTITY, translation)
            }

            /// A pure rotation about the origin.
            #[must_use]
            pub fn from_rotation(rotation: $quat) -> Self {
                Self::from_rotation_translation(rotation, <$vec3>::ZERO)
            }

            /// From a rigid 4×4 matrix (rotation + translation, last row `0 0 0 1`).
            ///
            /// # Preconditions
            /// The upper 3×3 block must be a rotation; any scale or shear is not represented
            /// (use [`crate::math::rigid`] to split a general matrix first).
            #[must_use]
            pub fn from_mat4(m: &$mat4) -> Self {
                let rotation = <$quat>::from_mat3(&<$mat3>::from_mat4(*m)).normalize();
                Self::from_rotation_translation(rotation, m.w_axis.truncate())
            }

            /// The rotation part `r`.
            #[must_use]
            pub fn rotation(&self) -> $quat {
                self.real
            }

            /// The translation `t = 2 d r*` (vector part).
            #[must_use]
            pub fn translation(&self) -> $vec3 {
                let t = (self.dual * self.real.conjugate()) * 2.0;
                <$vec3>::new(t.x, t.y, t.z)
            }

            /// The rigid 4×4 matrix of a unit dual quaternion.
            #[must_use]
            pub fn to_mat4(&self) -> $mat4 {
                <$mat4>::from_rotation_translation(self.real, self.translation())
            }

            /// Quaternion conjugate of both parts, `r* + ε d*`: the inverse of a unit dual
            /// quaternion.
            #[must_use]
            pub fn conjugate(&self) -> Self {
                Self { real: self.real.conjugate(), dual: self.dual.conjugate() }
            }

            /// Dual-number conjugate, `r − ε d`.
            #[must_use]
            pub fn dual_conjugate(&self) -> Self {
                Self { real: self.real, dual: -self.dual }
            }

            /// Both conjugates at once, `r* − ε d*` (the form that acts on points as
            /// `σ p σ̄*`).
            #[must_use]
            pub fn full_conjugate(&self) -> Self {
                Self { real: self.real.conjugate(), dual: -self.dual.conjugate() }
            }

            /// The inverse transform (for a unit dual quaternion, the quaternion conjugate).
            #[must_use]
            pub fn inverse(&self) -> Self {
                self.conjugate()
            }

            /// `|r|`, the norm that normalisation divides by.
            #[must_use]
            pub fn norm(&self) -> $t {
                self.real.length()
            }

            /// Projects onto the unit dual quaternions: `r /= |r|`, `d /= |r|`, then removes
            /// the component of `d` along `r` so that `r·d = 0`.
            ///
            /// # Preconditions
            /// `|r| > 0`; a zero real part yields non-finite values.
            #[must_use]
            pub fn normalize(&self) -> Self {
                let inv = 1.0 / self.real.length();
                let r = self.real * inv;
                let d = self.dual * inv;
                Self { real: r, dual: d - r * r.dot(d) }
            }

            /// Dual quaternion product: the transform `self ∘ rhs` (apply `rhs` first).
            #[must_use]
            pub fn mul_dual_quat(&self, rhs: &Self) -> Self {
                Self { real: self.real * rhs.real, dual: self.real * rhs.dual + self.dual * rhs.real }
            }

            /// Weighted blend with hemisphere alignment (Kavan et al. 2008, "DLB"): every
            /// item whose real part lies in the opposite hemisphere of the first item's is
            /// negated (it is the same transform), then the weighted sum is normalised.
            ///
            /// Returns the identity when `items` is empty or the weighted sum has zero real part.
            #[must_use]
            pub fn blend(items: &[(Self, $t)]) -> Self {
                let Some((pivot, _)) = items.first() else { return Self::IDENTITY };
                let zero = <$quat>::from_xyzw(0.0, 0.0, 0.0, 0.0);
                let (mut r, mut d) = (zero, zero);
                for (q, w) in items {
                    let s = if q.real.dot(pivot.real) < 0.0 { -*w } else { *w };
                    r += q.real * s;
                    d += q.dual * s;
                }
                if r.length_squared() == 0.0 {
                    return Self::IDENTITY;
                }
                Self { real: r, dual: d }.normalize()
            }

            /// Applies the transform to a point: `R p + t`.
            #[must_use]
            pub fn transform_point3(&self, p: $vec3) -> $vec3 {
                self.real * p + self.translation()
            }

            /// Applies the rotation only, to a direction (or normal).
            #[must_use]
            pub fn transform_vector3(&self, v: $vec3) -> $vec3 {
                self.real * v
            }

            /// The 8 coefficients `[r.x, r.y, r.z, r.w, d.x, d.y, d.z, d.w]`.
            #[must_use]
            pub fn to_array(&self) -> [$t; 8] {
                let (r, d) = (<$vec4>::from(self.real), <$vec4>::from(self.dual));
                [r.x, r.y, r.z, r.w, d.x, d.y, d.z, d.w]
            }

            /// True when every coefficient is finite.
            #[must_use]
            pub fn is_finite(&self) -> bool {
                self.real.is_finite() && self.dual.is_finite()
            }

            /// True when `|r| = 1` and `r·d = 0` within `tolerance`.
            #[must_use]
            pub fn is_normalized(&self, tolerance: $t) -> bool {
                (self.real.length() - 1.0).abs() <= tolerance && self.real.dot(self.dual).abs() <= tolerance
            }
        }

        impl Default for $name {
            fn default() -> Self {
                Self::IDENTITY
            }
        }

        impl core::ops::Mul for $name {
            type Output = Self;
            fn mul(self, rhs: Self) -> Self {
                self.mul_dual_quat(&rhs)
            }
        }
    };
}

dual_quat!(DualQuat, f32, Quat, Vec3, Vec4, Mat3, Mat4, "A dual quaternion, f32.");
dual_quat!(DDualQuat, f64, DQuat, DVec3, DVec4, DMat3, DMat4, "A dual quaternion, f64.");

impl DDualQuat {
    /// Narrows to f32.
    #[must_use]
    pub fn as_dual_quat(&self) -> DualQuat {
        DualQuat { real: self.real.as_quat(), dual: self.dual.as_quat() }
    }
}

impl DualQuat {
    /// Widens to f64.
    #[must_use]
    pub fn as_ddual_quat(&self) -> DDualQuat {
        DDualQuat { real: self.real.as_dquat(), dual: self.dual.as_dquat() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random rigid transform.
    fn rigid(seed: u64) -> DMat4 {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let axis = DVec3::new(next(), next(), next()).normalize();
        let angle = next() * 3.1;
        let t = DVec3::new(next(), next(), next()) * 3.0;
        DMat4::from_rotation_translation(DQuat::from_axis_angle(axis, angle), t)
    }

    fn close_m(a: &DMat4, b: &DMat4, tol: f64) -> bool {
        a.abs_diff_eq(*b, tol)
    }

    #[test]
    fn matrix_round_trip() {
        for seed in 0..50 {
            let m = rigid(seed);
            let q = DDualQuat::from_mat4(&m);
            assert!(q.is_normalized(1e-12), "seed {seed}");
            assert!(close_m(&q.to_mat4(), &m, 1e-12), "seed {seed}");
        }
    }

    #[test]
    fn composition_matches_matrix_product() {
        for seed in 0..50 {
            let (a, b) = (rigid(seed), rigid(seed + 1000));
            let qa = DDualQuat::from_mat4(&a);
            let qb = DDualQuat::from_mat4(&b);
            assert!(close_m(&(qa * qb).to_mat4(), &(a * b), 1e-12), "seed {seed}");
            let p = DVec3::new(0.3, -1.2, 2.0);
            assert!((qa * qb).transform_point3(p).abs_diff_eq(a.transform_point3(b.transform_point3(p)), 1e-12));
        }
    }

    #[test]
    fn inverse_and_conjugates() {
        let m = rigid(7);
        let q = DDualQuat::from_mat4(&m);
        assert!(close_m(&(q * q.inverse()).to_mat4(), &DMat4::IDENTITY, 1e-12));
        assert!(close_m(&q.inverse().to_mat4(), &m.inverse(), 1e-12));
        // Acting on a point as σ (1 + ε p) σ̄* reproduces the matrix.
        let p = DVec3::new(1.0, 2.0, -0.5);
        let pq = DDualQuat::from_parts(DQuat::IDENTITY, DQuat::from_xyzw(p.x, p.y, p.z, 0.0));
        let moved = q * pq * q.full_conjugate();
        let got = DVec3::new(moved.dual.x, moved.dual.y, moved.dual.z);
        assert!(got.abs_diff_eq(m.transform_point3(p), 1e-12));
        assert_eq!(q.dual_conjugate().dual, -q.dual);
    }

    #[test]
    fn pure_translation_and_rotation() {
        let t = DVec3::new(1.0, -2.0, 0.5);
        let q = DDualQuat::from_translation(t);
        assert_eq!(q.real, DQuat::IDENTITY);
        assert!(q.translation().abs_diff_eq(t, 1e-15));
        assert!(q.transform_point3(DVec3::ONE).abs_diff_eq(DVec3::ONE + t, 1e-15));
        assert!(q.transform_vector3(DVec3::X).abs_diff_eq(DVec3::X, 1e-15));

        let r = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let q = DDualQuat::from_rotation(r);
        assert!(q.translation().abs_diff_eq(DVec3::ZERO, 1e-15));
        assert!(q.transform_point3(DVec3::X).abs_diff_eq(DVec3::Y, 1e-15));
        assert!(q.transform_vector3(DVec3::Y).abs_diff_eq(-DVec3::X, 1e-15));
    }

    #[test]
    fn normalize_projects_onto_unit() {
        let q = DDualQuat::from_mat4(&rigid(3));
        let skewed = DDualQuat::from_parts(q.real * 2.5, q.dual * 2.5 + q.real * 0.3);
        let n = skewed.normalize();
        assert!(n.is_normalized(1e-12));
        assert!(n.real.abs_diff_eq(q.real, 1e-12));
    }

    #[test]
    fn blend_aligns_hemispheres() {
        // q and −q are the same transform; a naive sum would cancel to zero.
        let q = DDualQuat::from_mat4(&rigid(11));
        let neg = DDualQuat::from_parts(-q.real, -q.dual);
        let b = DDualQuat::blend(&[(q, 0.5), (neg, 0.5)]);
        assert!(close_m(&b.to_mat4(), &q.to_mat4(), 1e-12));
        // Blending two rotations about one axis gives the mid rotation (screw interpolation).
        let a = DDualQuat::from_rotation(DQuat::from_rotation_y(0.0));
        let c = DDualQuat::from_rotation(DQuat::from_rotation_y(1.0));
        let mid = DDualQuat::blend(&[(a, 0.5), (c, 0.5)]);
        assert!(mid.real.abs_diff_eq(DQuat::from_rotation_y(0.5), 1e-12));
        assert_eq!(DDualQuat::blend(&[]), DDualQuat::IDENTITY);
    }

    #[test]
    fn f32_matches_f64() {
        let m = rigid(5);
        let q64 = DDualQuat::from_mat4(&m);
        let q32 = DualQuat::from_mat4(&m.as_mat4());
        let p = Vec3::new(0.2, 0.4, -0.7);
        assert!(q32.transform_point3(p).abs_diff_eq(q64.transform_point3(p.as_dvec3()).as_vec3(), 1e-5));
        assert!(q64.as_dual_quat().to_mat4().abs_diff_eq(m.as_mat4(), 1e-5));
        assert_eq!(q32.as_ddual_quat().as_dual_quat(), q32);
        assert_eq!(q32.to_array()[3], q32.real.w);
    }
}
