//! Spherical blend skinning (Kavan & Žára 2005, "Spherical blend skinning: a real-time
//! deformation of articulated models").
//!
//! The rotations of a vertex's joints are blended as quaternions (hemisphere-aligned, normalised
//! — the paper's fast "QLERP"), about a centre of rotation `r_c` that depends only on the *set*
//! of joints influencing the vertex. For a set `B`, `r_c` is the least-squares point that all
//! its joints move alike:
//!
//! ```text
//! r_c = argmin_r Σ_{a<b ∈ B} |(A_a − A_b) r − (t_b − t_a)|²  (+ λ|r − r₀|², λ = 10⁻⁶ tr N + 10⁻¹²)
//! v'  = R(q)(v − r_c) + (Σ wᵢ Eᵢ) r_c,      n' = R(q) n
//! ```
//!
//! `E = [A | t]`. The tiny Tikhonov term towards `r₀` (the rest centroid of the set's vertices)
//! settles the sets whose joints all rotate alike, where every centre gives the same result.
//! The bone sets are found once per mesh; the centres once per frame, one small 3×3 solve per
//! set (sets are few: hundreds, not vertices).
//!
//! Per vertex, this is CoR's formula with the set's centre for the vertex's own, so the
//! hand-vectorised kernels are CoR's (`avx2::cor`), fed the set centres a block of
//! vertices at a time.

use std::collections::HashMap;

use glam::{DMat3, DVec3, Mat4};
use rayon::prelude::*;

use super::cor::{blend_rotation, rotate_about};
use super::kernel::{blend, dispatch, with_k, rotate, Affine16, Chunk, Inputs, Isa, Needs, Scratch, SkinMethod, WeightsView, Q4};
use crate::error::Result;
use crate::skinning::layout::{JointIndex, WeightValue};

/// The distinct influence sets of a mesh.
#[derive(Debug, Clone)]
struct BoneSets {
    /// Set of each vertex `[n]`.
    set_of_vertex: Vec<u32>,
    /// Joints of each set, CSR: `joints[offsets[s]..offsets[s+1]]`, ascending.
    offsets: Vec<u32>,
    joints: Vec<u32>,
    /// Rest centroid of each set's vertices.
    rest_centroid: Vec<DVec3>,
}

impl BoneSets {
    /// Groups vertices by the set of joints with non-zero weight.
    pub(crate) fn new(positions: &[[f32; 3]], weights: &WeightsView<'_>) -> Self {
        let mut index: HashMap<Vec<u32>, u32> = HashMap::new();
        let mut s = BoneSets { set_of_vertex: Vec::with_capacity(positions.len()), offsets: vec![0], joints: Vec::new(), rest_centroid: Vec::new() };
        let mut counts: Vec<f64> = Vec::new();
        let mut key = Vec::with_capacity(weights.k());
        for (v, p) in positions.iter().enumerate() {
            key.clear();
            key.extend((0..weights.k()).filter_map(|i| {
                let (j, w) = weights.get(v, i);
                (w > 0.0).then_some(j as u32)
            }));
            key.sort_unstable();
            key.dedup();
            let id = *index.entry(key.clone()).or_insert_with(|| {
                s.joints.extend_from_slice(&key);
                s.offsets.push(s.joints.len() as u32);
                s.rest_centroid.push(DVec3::ZERO);
                counts.push(0.0);
                (counts.len() - 1) as u32
            });
            s.set_of_vertex.push(id);
            s.rest_centroid[id as usize] += DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            counts[id as usize] += 1.0;
        }
        for (c, n) in s.rest_centroid.iter_mut().zip(&counts) {
            *c /= *n;
        }
        s
    }

    /// Number of distinct sets.
    #[allow(dead_code)]
    pub(crate) fn len(&self) -> usize {
        self.rest_centroid.len()
    }

    /// The centre of rotation of every set for this frame's transforms `[J]`.
    pub(crate) fn centres(&self, transforms: &[Mat4], out: &mut Vec<[f32; 3]>) {
        let solve = |s: usize| -> [f32; 3] {
            let js = &self.joints[self.offsets[s] as usize..self.offsets[s + 1] as usize];
            let (mut n, mut rhs) = (DMat3::ZERO, DVec3::ZERO);
            for (ai, &a) in js.iter().enumerate() {
                for &b in &js[ai + 1..] {
                    let (ma, mb) = (transforms[a as usize].as_dmat4(), transforms[b as usize].as_dmat4());
                    let d = DMat3::from_mat4(ma) - DMat3::from_mat4(mb);
                    let e = mb.w_axis.truncate() - ma.w_axis.truncate();
                    n += d.transpose() * d;
                    rhs += d.transpose() * e;
                }
            }
            let lambda = 1e-6 * (n.x_axis.x + n.y_axis.y + n.z_axis.z) + 1e-12;
            let r0 = self.rest_centroid[s];
            let c = (n + DMat3::from_diagonal(DVec3::splat(lambda))).inverse() * (rhs + r0 * lambda);
            c.as_vec3().to_array()
        };
        out.clear();
        out.par_extend((0..self.len()).into_par_iter().with_min_len(32).map(solve));
    }
}

/// SBS's precomputation: the mesh's bone sets.
#[derive(Debug)]
pub(crate) struct Sbs {
    sets: BoneSets,
}

impl SkinMethod for Sbs {
    fn prepare(inputs: &Inputs<'_>, _num_joints: usize, _faces: Option<&[[u32; 3]]>) -> Result<Self> {
        Ok(Sbs { sets: BoneSets::new(inputs.positions, &inputs.weights) })
    }

    fn needs(&self) -> Needs {
        Needs::Rigid
    }

    /// CoR's palettes (the vectorised kernel is CoR's, with each vertex's centre its set's) and
    /// this frame's set centres.
    fn skin_frame(&self, inputs: &Inputs<'_>, transforms: &[Mat4], scratch: &mut Scratch, out_positions: &mut [[f32; 3]], out_normals: Option<&mut [[f32; 3]]>) {
        super::cor::fill_palettes(inputs, transforms, scratch);
        self.sets.centres(transforms, &mut scratch.set_centres);
        let palettes = Palettes { quats: &scratch.quats, affine: &scratch.affine, packed: &scratch.cor_packed, offsets: &scratch.offsets };
        run(inputs, &self.sets, palettes, &scratch.set_centres, out_positions, out_normals);
    }
}

/// The frame's palettes: `quats` and `affine` `[J]` for the portable kernel; CoR's `packed`
/// palette `[2J]` ([`super::cor::fill_palettes`]) and hemisphere table `offsets`
/// ([`super::kernel::hemisphere_offsets`]) for the hand-vectorised one.
#[derive(Clone, Copy)]
struct Palettes<'a> {
    pub quats: &'a [Q4],
    pub affine: &'a [Affine16],
    pub packed: &'a [Affine16],
    pub offsets: &'a [u32],
}

/// Skins all vertices about their set's centre, `set_centres` `[sets]` ([`BoneSets::centres`]).
fn run(
    inputs: &Inputs<'_>,
    sets: &BoneSets,
    palettes: Palettes<'_>,
    set_centres: &[[f32; 3]],
    out_positions: &mut [[f32; 3]],
    out_normals: Option<&mut [[f32; 3]]>,
) {
    let set_of_vertex = &sets.set_of_vertex[..];
    let Palettes { quats, affine, packed, offsets } = palettes;
    match inputs.isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 | Isa::Avx512 => {
            dispatch!(inputs, out_positions, out_normals, kernel_simd, (packed, quats, offsets, set_of_vertex, set_centres, inputs.isa))
        }
        Isa::Baseline => {
            let _ = (packed, offsets);
            dispatch!(inputs, out_positions, out_normals, kernel, (quats, affine, set_of_vertex, set_centres))
        }
    }
}

/// Vertices whose centres [`kernel_simd`] gathers at a time (3 KiB, so they stay in L1; a
/// multiple of 8, so CoR's eight-at-a-time loop leaves a tail only at the end of a chunk).
const CENTRE_BLOCK: usize = 256;

/// One chunk by CoR's hand-vectorised kernel: each block's set centres are gathered into a
/// per-vertex array, which the kernel reads as its centres of rotation.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn kernel_simd<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (packed, quats, offsets, set_of_vertex, set_centres, isa): (&[Affine16], &[Q4], &[u32], &[u32], &[[f32; 3]], Isa),
    mut c: Chunk<'_, I, W>,
) {
    let sets = &set_of_vertex[c.start..c.start + c.pos.len()];
    let mut centres = [[0.0f32; 3]; CENTRE_BLOCK];
    for b0 in (0..c.pos.len()).step_by(CENTRE_BLOCK) {
        let b1 = (b0 + CENTRE_BLOCK).min(c.pos.len());
        for (centre, s) in centres.iter_mut().zip(&sets[b0..b1]) {
            // SAFETY: set ids are built with the centres table, one entry per set.
            *centre = unsafe { *set_centres.get_unchecked(*s as usize) };
        }
        // The block's centres are gathered from index 0, so CoR's kernel reads them from 0.
        let block = Chunk { start: 0, ..c.block::<K, N>(b0..b1) };
        super::cor::kernel_simd::<K, N, I, W>((packed, quats, offsets, &centres[..b1 - b0], isa), block);
    }
}

#[inline(always)]
fn kernel<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (quats, affine, set_of_vertex, set_centres): (&[Q4], &[Affine16], &[u32], &[[f32; 3]]),
    c: Chunk<'_, I, W>,
) {
    let Chunk { start, pos, nrm, idx, val, out_p, out_n } = c;
    let sets = &set_of_vertex[start..start + pos.len()];
    // SAFETY: set ids are built with the centres table, one entry per set.
    let centre = |s: &u32| unsafe { *set_centres.get_unchecked(*s as usize) };
    let rows = pos.iter().zip(sets).zip(idx.chunks_exact(K)).zip(val.chunks_exact(K)).zip(out_p.iter_mut());
    if N {
        for (((((p, s), ic), wc), op), (n, on)) in rows.zip(nrm.iter().zip(out_n.iter_mut())) {
            let m = blend::<K, 16, I, W, Affine16>(affine, ic, wc, |a| &a.0);
            let q = blend_rotation::<K, I, W>(quats, ic, wc);
            *op = rotate_about(q, &m, centre(s), *p);
            *on = rotate(q, *n);
        }
    } else {
        for ((((p, s), ic), wc), op) in rows {
            let m = blend::<K, 16, I, W, Affine16>(affine, ic, wc, |a| &a.0);
            let q = blend_rotation::<K, I, W>(quats, ic, wc);
            *op = rotate_about(q, &m, centre(s), *p);
        }
    }
}
