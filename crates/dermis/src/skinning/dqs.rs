//! Dual-quaternion skinning (the paper's Eq. 10–15; Kavan et al. 2008, "DLB"):
//!
//! ```text
//! σ = Σᵢ sᵢ wᵢ σᵢ,  sᵢ = sign(rᵢ · r₀)     (hemisphere alignment to the vertex's first influence)
//! σ̂ = σ / |r|,     v' = R(r̂) v + t(σ̂),   n' = R(r̂) n
//! ```
//!
//! # Scale and shear: volume preservation
//! Each skinning matrix is split `M = [R | t] · [S | 0]` ([`crate::math::rigid`]). When every
//! joint of a frame is rigid (`|S − I| ≤ 1e-5`) the fast kernel above runs. Otherwise the
//! kernel first applies the linearly blended stretch `S̄ = Σ wᵢ Sᵢ` (and `cof(S̄)` to normals),
//! then the blended dual quaternion, as Blender's "Preserve Volume" does — except that the
//! stretch acts about the rest-space origin (the only pivot a bare skinning matrix defines),
//! where Blender uses each bone's head. Mirrors and singular matrices are refused.
//!
//! Normals are rotated, not renormalised, on the rigid path (rotation keeps unit length).

use glam::Mat4;

use super::kernel::{blend, cross, dispatch, fill_splits, hemisphere_offsets, normalize3, rotate, with_k, Chunk, Dq8, Inputs, Isa, Needs, Scratch, SkinMethod, Stretch12};
use crate::error::Result;
use crate::math::rigid::RigidSplit;
use crate::math::DDualQuat;
use crate::skinning::layout::{JointIndex, WeightValue};

/// Tolerance on `|S − I|` below which DQS treats a transform as rigid (fast path).
const DQS_RIGID_TOLERANCE: f64 = 1e-5;

/// DQS: nothing to precompute per mesh.
#[derive(Debug)]
pub(crate) struct Dqs;

impl SkinMethod for Dqs {
    fn prepare(_inputs: &Inputs<'_>, _num_joints: usize, _faces: Option<&[[u32; 3]]>) -> Result<Self> {
        Ok(Dqs)
    }

    fn needs(&self) -> Needs {
        Needs::Rotation
    }

    /// The dual-quaternion palette (with the stretch palette when a joint scales or shears),
    /// for the vectorised kernels doubled with each rotation negated and with the frame's
    /// hemisphere table; then the rigid or the stretch kernels.
    fn skin_frame(&self, inputs: &Inputs<'_>, transforms: &[Mat4], scratch: &mut Scratch, out_positions: &mut [[f32; 3]], out_normals: Option<&mut [[f32; 3]]>) {
        fill_splits(transforms, &mut scratch.splits);
        let rigid = scratch.splits.iter().all(|s| s.is_rigid(DQS_RIGID_TOLERANCE));
        fill_palette(&scratch.splits, &mut scratch.dq, if rigid { None } else { Some(&mut scratch.stretch) });
        let j = scratch.dq.len();
        if inputs.isa != Isa::Baseline {
            scratch.dq.extend_from_within(..);
            scratch.dq[j..].iter_mut().for_each(|d| d.0 = d.0.map(|x| -x));
        }
        hemisphere_offsets(&scratch.dq[..j], |d| [d.0[0], d.0[1], d.0[2], d.0[3]], std::mem::size_of::<Dq8>(), inputs.per_vertex_dots(), inputs.isa, &mut scratch.offsets);
        if rigid {
            run_rigid(inputs, &scratch.dq, &scratch.offsets, out_positions, out_normals);
        } else {
            run_stretch(inputs, &scratch.dq, &scratch.offsets, &scratch.stretch, out_positions, out_normals);
        }
    }
}

/// Fills the dual-quaternion palette (and the stretch palette when `stretch` is given).
fn fill_palette(splits: &[RigidSplit], dq: &mut Vec<Dq8>, stretch: Option<&mut Vec<Stretch12>>) {
    dq.clear();
    dq.extend(splits.iter().map(|s| Dq8(DDualQuat::from_rotation_translation(s.rotation, s.translation).as_dual_quat().to_array())));
    if let Some(st) = stretch {
        st.clear();
        st.extend(splits.iter().map(|s| {
            let mut l = [0.0f32; 12];
            l[..9].copy_from_slice(&s.stretch.as_mat3().to_cols_array());
            Stretch12(l)
        }));
    }
}

/// Rigid frames.
/// The hand-vectorised kernel reads `dq` `[2J]` (each joint also with its rotation negated) and
/// the frame's hemisphere table `offsets` ([`super::kernel::hemisphere_offsets`]); the portable
/// one reads the first `J` entries.
fn run_rigid(inputs: &Inputs<'_>, dq: &[Dq8], offsets: &[u32], out_positions: &mut [[f32; 3]], out_normals: Option<&mut [[f32; 3]]>) {
    match inputs.isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 | Isa::Avx512 => dispatch!(inputs, out_positions, out_normals, kernel_rigid_avx2, (dq, offsets)),
        Isa::Baseline => {
            let _ = offsets;
            dispatch!(inputs, out_positions, out_normals, kernel_rigid, (dq))
        }
    }
}

/// One chunk by the hand-vectorised kernel ([`super::avx2::dqs`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn kernel_rigid_avx2<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (dq, offsets): (&[Dq8], &[u32]),
    c: Chunk<'_, I, W>,
) {
    // SAFETY: dispatched only for `Isa::Avx2`/`Avx512` (detected at run time); indices validated < J.
    unsafe { super::avx2::dqs::<K, N, I, W>(dq, offsets, c) }
}

/// Frames where some joint scales or shears; `dq` and `offsets` as in [`run_rigid`], and
/// `stretch` `[J]`.
fn run_stretch(
    inputs: &Inputs<'_>,
    dq: &[Dq8],
    offsets: &[u32],
    stretch: &[Stretch12],
    out_positions: &mut [[f32; 3]],
    out_normals: Option<&mut [[f32; 3]]>,
) {
    match inputs.isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 | Isa::Avx512 => dispatch!(inputs, out_positions, out_normals, kernel_stretch_avx2, (dq, offsets, stretch)),
        Isa::Baseline => {
            let _ = offsets;
            dispatch!(inputs, out_positions, out_normals, kernel_stretch, (dq, stretch))
        }
    }
}

/// One chunk by the hand-vectorised kernel ([`super::avx2::dqs_stretch`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn kernel_stretch_avx2<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (dq, offsets, stretch): (&[Dq8], &[u32], &[Stretch12]),
    c: Chunk<'_, I, W>,
) {
    // SAFETY: dispatched only for `Isa::Avx2`/`Avx512` (detected at run time); indices validated < J.
    unsafe { super::avx2::dqs_stretch::<K, N, I, W>(dq, offsets, stretch, c) }
}

/// The hemisphere-aligned, weighted sum of the vertex's dual quaternions.
#[inline(always)]
fn blend_aligned<const K: usize, I: JointIndex, W: WeightValue>(dq: &[Dq8], idx: &[I], val: &[W]) -> [f32; 8] {
    // SAFETY: indices are validated against the joint count, which is the palette length.
    let pivot = unsafe { dq.get_unchecked(idx[0].index()) }.0;
    let mut acc = [0.0f32; 8];
    for i in 0..K {
        let q = unsafe { dq.get_unchecked(idx[i].index()) }.0;
        let d = q[0] * pivot[0] + q[1] * pivot[1] + q[2] * pivot[2] + q[3] * pivot[3];
        let w = val[i].weight().copysign(d);
        for l in 0..8 {
            acc[l] += w * q[l];
        }
    }
    acc
}

/// Normalises a blended dual quaternion and returns (unit rotation, translation).
#[inline(always)]
fn rotation_translation(acc: [f32; 8]) -> ([f32; 4], [f32; 3]) {
    let n2 = acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2] + acc[3] * acc[3];
    let inv = 1.0 / n2.max(1e-30).sqrt();
    let r = [acc[0] * inv, acc[1] * inv, acc[2] * inv, acc[3] * inv];
    let d = [acc[4] * inv, acc[5] * inv, acc[6] * inv, acc[7] * inv];
    // t = 2 (r_w d_v − d_w r_v + r_v × d_v): the vector part of 2 d r*.
    let c = cross([r[0], r[1], r[2]], [d[0], d[1], d[2]]);
    let t = [
        2.0 * (r[3] * d[0] - d[3] * r[0] + c[0]),
        2.0 * (r[3] * d[1] - d[3] * r[1] + c[1]),
        2.0 * (r[3] * d[2] - d[3] * r[2] + c[2]),
    ];
    (r, t)
}

#[inline(always)]
fn add3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
fn kernel_rigid<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (dq,): (&[Dq8],),
    c: Chunk<'_, I, W>,
) {
    let Chunk { pos, nrm, idx, val, out_p, out_n, .. } = c;
    let rows = pos.iter().zip(idx.chunks_exact(K)).zip(val.chunks_exact(K)).zip(out_p.iter_mut());
    if N {
        for ((((p, ic), wc), op), (n, on)) in rows.zip(nrm.iter().zip(out_n.iter_mut())) {
            let (r, t) = rotation_translation(blend_aligned::<K, I, W>(dq, ic, wc));
            *op = add3(rotate(r, *p), t);
            *on = rotate(r, *n);
        }
    } else {
        for (((p, ic), wc), op) in rows {
            let (r, t) = rotation_translation(blend_aligned::<K, I, W>(dq, ic, wc));
            *op = add3(rotate(r, *p), t);
        }
    }
}

/// `S p` for a column-major 3×3 in the first 9 lanes.
#[inline(always)]
fn mul3(s: &[f32; 12], p: [f32; 3]) -> [f32; 3] {
    [
        s[0] * p[0] + s[3] * p[1] + s[6] * p[2],
        s[1] * p[0] + s[4] * p[1] + s[7] * p[2],
        s[2] * p[0] + s[5] * p[1] + s[8] * p[2],
    ]
}

/// `cof(S) n` (S is a convex blend of positive-definite matrices, so det S > 0).
#[inline(always)]
fn cof3(s: &[f32; 12], n: [f32; 3]) -> [f32; 3] {
    let (c0, c1, c2) = ([s[0], s[1], s[2]], [s[3], s[4], s[5]], [s[6], s[7], s[8]]);
    let (a, b, c) = (cross(c1, c2), cross(c2, c0), cross(c0, c1));
    [a[0] * n[0] + b[0] * n[1] + c[0] * n[2], a[1] * n[0] + b[1] * n[1] + c[1] * n[2], a[2] * n[0] + b[2] * n[1] + c[2] * n[2]]
}

#[inline(always)]
fn kernel_stretch<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (dq, stretch): (&[Dq8], &[Stretch12]),
    c: Chunk<'_, I, W>,
) {
    let Chunk { pos, nrm, idx, val, out_p, out_n, .. } = c;
    let rows = pos.iter().zip(idx.chunks_exact(K)).zip(val.chunks_exact(K)).zip(out_p.iter_mut());
    if N {
        for ((((p, ic), wc), op), (n, on)) in rows.zip(nrm.iter().zip(out_n.iter_mut())) {
            let s = blend::<K, 12, I, W, Stretch12>(stretch, ic, wc, |a| &a.0);
            let (r, t) = rotation_translation(blend_aligned::<K, I, W>(dq, ic, wc));
            *op = add3(rotate(r, mul3(&s, *p)), t);
            *on = normalize3(rotate(r, cof3(&s, *n)));
        }
    } else {
        for (((p, ic), wc), op) in rows {
            let s = blend::<K, 12, I, W, Stretch12>(stretch, ic, wc, |a| &a.0);
            let (r, t) = rotation_translation(blend_aligned::<K, I, W>(dq, ic, wc));
            *op = add3(rotate(r, mul3(&s, *p)), t);
        }
    }
}
