//! Linear blend skinning (the paper's Eq. 9; Magnenat-Thalmann et al. 1988):
//!
//! ```text
//! v' = (Σᵢ wᵢ Eᵢ) v        n' ∝ sign(det A) · cof(A) n,   A = upper 3×3 of Σᵢ wᵢ Eᵢ
//! ```
//!
//! Normals use the cofactor matrix `cof(A) = det(A) · A⁻ᵀ`, i.e. the exact inverse-transpose of
//! the blended matrix up to a positive scale (the sign of `det A` is restored), then are
//! renormalised. This is correct for any blended matrix, including non-uniform scale, and
//! costs three cross products instead of an inverse.
//!
//! Kernel: per vertex, the K palette matrices (16 floats, column-major) are blended lane by lane
//! — contiguous float arithmetic the compiler turns into 8-wide vector ops — then applied.
//! The hand-vectorised kernels are in `avx2.rs`; on AVX-512 hosts, positions-only LBS runs
//! most vertices through register tables instead (`groups.rs`).

use glam::Mat4;

use super::groups::Groups;
use super::kernel::{apply_affine, blend, cross, dispatch, fill_affine, normalize3, with_k, Affine16, Chunk, Inputs, Isa, Needs, Scratch, SkinMethod};
use crate::error::Result;
use crate::skinning::layout::{JointIndex, WeightValue};

/// LBS's precomputation: the register blocks ([`super::groups`]), built on AVX-512 hosts for
/// positions only.
#[derive(Debug)]
pub(crate) struct Lbs {
    groups: Option<Groups>,
}

impl SkinMethod for Lbs {
    fn prepare(inputs: &Inputs<'_>, num_joints: usize, _faces: Option<&[[u32; 3]]>) -> Result<Self> {
        #[cfg(target_arch = "x86_64")]
        if inputs.isa == Isa::Avx512 && inputs.normals.is_none() {
            return Ok(Lbs { groups: Some(Groups::new(&inputs.weights, inputs.positions.len(), num_joints)) });
        }
        let _ = (inputs, num_joints);
        Ok(Lbs { groups: None })
    }

    fn needs(&self) -> Needs {
        Needs::Affine
    }

    fn skin_frame(&self, inputs: &Inputs<'_>, transforms: &[Mat4], scratch: &mut Scratch, out_positions: &mut [[f32; 3]], out_normals: Option<&mut [[f32; 3]]>) {
        fill_affine(transforms, &mut scratch.affine);
        run(inputs, &scratch.affine, self.groups.as_ref(), out_positions, out_normals);
    }

    fn register_tables(&self, isa: Isa) -> Option<(usize, usize)> {
        match (isa, &self.groups) {
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, Some(g)) => Some((g.covered(), g.bytes_per_vertex())),
            _ => None,
        }
    }
}

/// Skins all vertices with the LBS palette `[J]`.
/// `groups`, built for AVX-512 hosts without normals, sends most vertices to the register-table
/// kernel ([`super::groups`]).
fn run(inputs: &Inputs<'_>, palette: &[Affine16], groups: Option<&Groups>, out_positions: &mut [[f32; 3]], out_normals: Option<&mut [[f32; 3]]>) {
    match inputs.isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 | Isa::Avx512 => dispatch!(inputs, out_positions, out_normals, kernel_simd, (palette, inputs.isa, groups)),
        Isa::Baseline => dispatch!(inputs, out_positions, out_normals, kernel, (palette)),
    }
}

/// One chunk by the hand-vectorised kernel for `isa`: [`super::avx2::lbs_avx512`] or
/// [`super::avx2::lbs`], and with `groups` (positions only, AVX-512) its register blocks by
/// [`super::avx2::lbs_register_block`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn kernel_simd<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (palette, isa, groups): (&[Affine16], Isa, Option<&Groups>),
    mut c: Chunk<'_, I, W>,
) {
    // SAFETY: dispatched only for `Isa::Avx2` and `Isa::Avx512`, each detected at run time;
    // indices validated < J.
    unsafe {
        if let (Isa::Avx512, Some(groups), false) = (isa, groups, N) {
            for b in groups.blocks_in(c.start, c.start + c.pos.len()) {
                let r = b.start - c.start..b.start - c.start + b.len;
                match &b.registers {
                    Some((first, offsets)) => super::avx2::lbs_register_block::<K, W>(palette, offsets, groups.slots(*first), groups.values::<W>(*first), &c.pos[r.clone()], &mut c.out_p[r]),
                    None => super::avx2::lbs_avx512::<K, N, I, W>(palette, c.block::<K, N>(r)),
                }
            }
        } else if isa == Isa::Avx512 {
            super::avx2::lbs_avx512::<K, N, I, W>(palette, c)
        } else {
            super::avx2::lbs::<K, N, I, W>(palette, c)
        }
    }
}

/// Normal by the cofactor of the blended 3×3 (see the module docs).
#[inline(always)]
pub(crate) fn cofactor_normal(m: &[f32; 16], n: [f32; 3]) -> [f32; 3] {
    let (c0, c1, c2) = ([m[0], m[1], m[2]], [m[4], m[5], m[6]], [m[8], m[9], m[10]]);
    let (a, b, c) = (cross(c1, c2), cross(c2, c0), cross(c0, c1));
    let det = c0[0] * a[0] + c0[1] * a[1] + c0[2] * a[2];
    let s = 1.0f32.copysign(det);
    normalize3([
        s * (a[0] * n[0] + b[0] * n[1] + c[0] * n[2]),
        s * (a[1] * n[0] + b[1] * n[1] + c[1] * n[2]),
        s * (a[2] * n[0] + b[2] * n[1] + c[2] * n[2]),
    ])
}

/// One chunk by the portable kernel.
#[inline(always)]
fn kernel<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (palette,): (&[Affine16],),
    c: Chunk<'_, I, W>,
) {
    let Chunk { pos, nrm, idx, val, out_p, out_n, .. } = c;
    let rows = pos.iter().zip(idx.chunks_exact(K)).zip(val.chunks_exact(K)).zip(out_p.iter_mut());
    if N {
        for ((((p, ic), wc), op), (n, on)) in rows.zip(nrm.iter().zip(out_n.iter_mut())) {
            let m = blend::<K, 16, I, W, Affine16>(palette, ic, wc, |a| &a.0);
            *op = apply_affine(&m, *p);
            *on = cofactor_normal(&m, *n);
        }
    } else {
        for (((p, ic), wc), op) in rows {
            let m = blend::<K, 16, I, W, Affine16>(palette, ic, wc, |a| &a.0);
            *op = apply_affine(&m, *p);
        }
    }
}
