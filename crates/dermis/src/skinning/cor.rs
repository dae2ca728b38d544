//! Skinning with optimized centres of rotation (Le & Hodgins 2016).
//!
//! # Precomputation (once per mesh)
//! Each vertex `i` gets a centre of rotation: the surface average of the triangles whose
//! weights are *similar* to the vertex's,
//!
//! ```text
//! p*ᵢ = Σₜ s(wᵢ, wₜ) aₜ cₜ / Σₜ s(wᵢ, wₜ) aₜ
//! s(wₚ, wᵥ) = Σ_{j≠k} wₚⱼ wₚₖ wᵥⱼ wᵥₖ exp(−(wₚⱼ wᵥₖ − wₚₖ wᵥⱼ)² / σ²)      (σ = 0.1)
//! ```
//!
//! with `aₜ` the area, `cₜ` the centroid and `wₜ` the mean of the vertex weights of triangle
//! `t`. Without faces every vertex is a sample of area 1.
//!
//! **Evaluating it fast.** `s` is a sum over the joint pairs the vertex and the sample share,
//! and each pair's term depends on the sample only through its two weights `(wₜⱼ, wₜₖ)`. So the
//! sums over samples split by pair: (1) for each joint pair, samples carrying both joints are
//! binned by those two weights (quantised to `round(w·Q)/Q`, Q = 64 by default; area,
//! area-weighted centroid and area-weighted mean weights per bin; Q = 0 keeps every distinct
//! value, exactly the definition); (2) a vertex visits only the bins of its own joint pairs; (3) the centre depends
//! on the vertex only through its weights, so vertices with equal (quantised) weights share one
//! computation. Terms with an exponent below −40 (factor < 4·10⁻¹⁸) are skipped. Cost:
//! O(vertex groups · bins per pair) instead of O(n · m), in parallel over groups. Vertices with
//! a single joint keep their rest position as centre (any centre gives the same rigid result),
//! as do vertices with no similar sample.
//!
//! # Per frame
//! `q = normalise(Σ sᵢ wᵢ qᵢ)` (hemisphere-aligned), `R = R(q)`, `t = LBS(p*) − R p*`:
//! `v' = R (v − p*) + (Σ wᵢ Eᵢ) p*`, `n' = R n`.

use std::borrow::Cow;
use std::collections::HashMap;

use glam::Mat4;
use rayon::prelude::*;

use super::kernel::{
    apply_affine, blend, dispatch, fill_affine, fill_quats, fill_splits, hemisphere_offsets, rotate, with_k, Affine16, Chunk, Inputs, Isa, Needs, Scratch, SkinMethod,
    WeightsView, Q4,
};
use crate::error::{Error, Result};
use crate::skinning::layout::{JointIndex, WeightValue};

/// Options of the centre-of-rotation precomputation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorOptions {
    /// Width σ of the similarity kernel (Le & Hodgins use 0.1).
    pub sigma: f64,
    /// Weight quantisation steps per unit used to bin triangles (0 = exact, no binning).
    pub quantization: u32,
}

impl Default for CorOptions {
    /// σ = 0.1 and Q = 64. Against the exact sum (Q = 0) on MakeHuman subdivided once (53,514
    /// vertices, painted weights, K = 8), Q = 64 moves centres by 0.06 mm median, 3.3 mm at the
    /// 99th percentile, 5.7 mm at most on a 1.67 m body, and is 4× faster; Q = 256 is within
    /// 0.7 mm (99th percentile) at 2.6× the time of Q = 64.
    fn default() -> Self {
        CorOptions { sigma: 0.1, quantization: 64 }
    }
}

/// A sparse weight vector: `(joint, weight)` sorted by joint, weights > 0.
type Sparse = Vec<(u32, f64)>;

fn vertex_sparse(view: &WeightsView<'_>, v: usize) -> Sparse {
    let mut s: Sparse = Vec::with_capacity(view.k());
    for i in 0..view.k() {
        let (j, w) = view.get(v, i);
        if w > 0.0 {
            match s.iter_mut().find(|e| e.0 == j as u32) {
                Some(e) => e.1 += w as f64,
                None => s.push((j as u32, w as f64)),
            }
        }
    }
    s.sort_by_key(|e| e.0);
    s
}

/// The similarity `s(wₚ, wᵥ)` of Le & Hodgins (Eq. 3), both sparse vectors sorted by joint,
/// straight from the definition (the reference the precomputation's faster form is tested
/// against).
pub fn similarity(wp: &[(u32, f64)], wv: &[(u32, f64)], sigma: f64) -> f64 {
    // Weight of the sample at each of the vertex's joints.
    let at = |j: u32| wv.binary_search_by_key(&j, |e| e.0).map_or(0.0, |i| wv[i].1);
    let inv_s2 = 1.0 / (sigma * sigma);
    let mut s = 0.0;
    for a in 0..wp.len() {
        let va = at(wp[a].0);
        if va == 0.0 {
            continue;
        }
        for b in a + 1..wp.len() {
            let vb = at(wp[b].0);
            if vb == 0.0 {
                continue;
            }
            let (pa, pb) = (wp[a].1, wp[b].1);
            let d = pa * vb - pb * va;
            s += 2.0 * pa * pb * va * vb * (-d * d * inv_s2).exp();
        }
    }
    s
}

/// The samples seen from one joint pair `(j, k)`: every sample carrying both joints, binned by
/// its two weights (quantised to `round(t·Q)/Q`, or exact when `Q = 0`), with the area and the
/// area-weighted centroid summed per bin, and `(t_j, t_k)` the bin's area-weighted mean weights.
#[derive(Default)]
struct PairBins {
    tj: Vec<f64>,
    tk: Vec<f64>,
    area: Vec<f64>,
    moment: Vec<[f64; 3]>,
}

/// Bins every sample under each joint pair it carries.
fn bin_samples(samples: impl Iterator<Item = (Sparse, f64, [f64; 3])>, quantization: u32) -> HashMap<(u32, u32), PairBins> {
    let q = quantization as f64;
    let snap = |x: f64| if quantization == 0 { x } else { (x * q).round() / q };
    let mut index: HashMap<(u32, u32, u64, u64), u32> = HashMap::new();
    let mut pairs: HashMap<(u32, u32), PairBins> = HashMap::new();
    for (w, area, centroid) in samples {
        if !(area > 0.0) || w.len() < 2 {
            continue; // degenerate, or one joint: similar to nothing
        }
        for a in 0..w.len() {
            for b in a + 1..w.len() {
                let (tj, tk) = (snap(w[a].1), snap(w[b].1));
                if tj == 0.0 || tk == 0.0 {
                    continue;
                }
                let bins = pairs.entry((w[a].0, w[b].0)).or_default();
                let id = *index.entry((w[a].0, w[b].0, tj.to_bits(), tk.to_bits())).or_insert_with(|| {
                    bins.tj.push(0.0);
                    bins.tk.push(0.0);
                    bins.area.push(0.0);
                    bins.moment.push([0.0; 3]);
                    (bins.area.len() - 1) as u32
                }) as usize;
                bins.tj[id] += area * w[a].1;
                bins.tk[id] += area * w[b].1;
                bins.area[id] += area;
                for d in 0..3 {
                    bins.moment[id][d] += area * centroid[d];
                }
            }
        }
    }
    // Each bin's weights: the area-weighted mean of its samples' (first-order exact in the bin).
    for bins in pairs.values_mut() {
        for i in 0..bins.area.len() {
            bins.tj[i] /= bins.area[i];
            bins.tk[i] /= bins.area[i];
        }
    }
    pairs
}

/// A vertex's joint pairs whose weight product is below this fraction of its largest one are
/// skipped: every term of such a pair carries the factor `wₚⱼ wₚₖ`, so they change the centre by
/// well under a millimetre on a human (measured against the exact sum) and cost most of the time
/// on painted weights that spread a vertex over eight joints.
const PAIR_PRUNE: f64 = 1e-2;

/// The largest `wⱼ wₖ` over a vertex's joint pairs.
fn strongest_pair(w: &[(u32, f64)]) -> f64 {
    let mut best = 0.0f64;
    for a in 0..w.len() {
        for b in a + 1..w.len() {
            best = best.max(w[a].1 * w[b].1);
        }
    }
    best
}

/// Distinct vertex weight vectors (two joints or more): `(groups, group_of)` with `groups[g]`
/// the weights of group `g` and `group_of[v]` the group of vertex `v` (`None`: one joint, whose
/// centre is its rest position). Vertex weights are kept exact — rounding them moves centres by
/// centimetres where they are sensitive — so only exact repeats share a group.
fn group_vertices(vw: &[Sparse]) -> (Vec<Sparse>, Vec<Option<u32>>) {
    let mut index: HashMap<Vec<(u32, u64)>, u32> = HashMap::new();
    let mut groups: Vec<Sparse> = Vec::new();
    let group_of = vw
        .iter()
        .map(|w| {
            if w.len() < 2 {
                return None;
            }
            let key = w.iter().map(|&(j, x)| (j, x.to_bits())).collect();
            Some(*index.entry(key).or_insert_with(|| {
                groups.push(w.clone());
                (groups.len() - 1) as u32
            }))
        })
        .collect();
    (groups, group_of)
}

/// Computes the per-vertex centres of rotation `[n]` (see the module docs).
///
/// - `positions`: rest positions `[n]`; `faces`: triangles `[m]` (indices `< n`), or `None` to
///   sample vertices; `weights`: any layout, K per vertex.
///
/// # Errors
/// [`Error::Invalid`] for a face index out of range or a non-positive `sigma`.
pub(crate) fn centres_of_rotation(positions: &[[f32; 3]], faces: Option<&[[u32; 3]]>, weights: &WeightsView<'_>, options: &CorOptions) -> Result<Vec<[f32; 3]>> {
    let n = positions.len();
    if !(options.sigma > 0.0) {
        return Err(Error::invalid("cor.sigma", format!("{} must be positive", options.sigma)));
    }
    let vw: Vec<Sparse> = (0..n).into_par_iter().map(|v| vertex_sparse(weights, v)).collect();
    let p64 = |i: usize| positions[i].map(|x| x as f64);
    let bins = match faces {
        Some(faces) => {
            if let Some((t, f)) = faces.iter().enumerate().find(|(_, f)| f.iter().any(|&i| i as usize >= n)) {
                return Err(Error::invalid(format!("faces[{t}]"), format!("{f:?} indexes a vertex beyond the {n} given")));
            }
            let samples = faces.iter().map(|f| {
                let [a, b, c] = f.map(|i| p64(i as usize));
                let (e1, e2) = ([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
                let cr = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
                let area = 0.5 * (cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]).sqrt();
                let centroid = [(a[0] + b[0] + c[0]) / 3.0, (a[1] + b[1] + c[1]) / 3.0, (a[2] + b[2] + c[2]) / 3.0];
                let mut w: Sparse = Vec::with_capacity(12);
                for &i in f {
                    for &(j, x) in &vw[i as usize] {
                        match w.iter_mut().find(|e| e.0 == j) {
                            Some(e) => e.1 += x / 3.0,
                            None => w.push((j, x / 3.0)),
                        }
                    }
                }
                w.sort_by_key(|e| e.0);
                (w, area, centroid)
            });
            bin_samples(samples, options.quantization)
        }
        None => bin_samples((0..n).map(|v| (vw[v].clone(), 1.0, p64(v))), options.quantization),
    };
    // Vertices with equal (quantised) weights have the same centre: compute it once per
    // distinct weight vector, as the samples are clustered.
    let (groups, group_of) = group_vertices(&vw);
    let inv_s2 = 1.0 / (options.sigma * options.sigma);
    let group_centres: Vec<Option<[f32; 3]>> = groups
        .par_iter()
        .with_min_len(16)
        .map(|w| {
            let (mut num, mut den) = ([0.0f64; 3], 0.0f64);
            let strongest = strongest_pair(w);
            for a in 0..w.len() {
                for b in a + 1..w.len() {
                    let (pa, pb) = (w[a].1, w[b].1);
                    if pa * pb < PAIR_PRUNE * strongest {
                        continue;
                    }
                    let Some(pair) = bins.get(&(w[a].0, w[b].0)) else { continue };
                    for i in 0..pair.area.len() {
                        let (ta, tb) = (pair.tj[i], pair.tk[i]);
                        let d = pa * tb - pb * ta;
                        let e = d * d * inv_s2;
                        if e < 40.0 {
                            // One unordered pair of Eq. 3's double sum (hence the 2).
                            let s = 2.0 * pa * pb * ta * tb * (-e).exp();
                            den += s * pair.area[i];
                            for c in 0..3 {
                                num[c] += s * pair.moment[i][c];
                            }
                        }
                    }
                }
            }
            (den > 1e-300).then(|| [(num[0] / den) as f32, (num[1] / den) as f32, (num[2] / den) as f32])
        })
        .collect();
    let centres = (0..n).map(|v| group_of[v].and_then(|g| group_centres[g as usize]).unwrap_or(positions[v])).collect();
    Ok(centres)
}

/// Public form of the precomputation for the standard weight layout.
///
/// # Errors
/// As [`crate::skinning::Skinner::new`] for bad shapes, plus bad faces.
pub fn compute_centres(positions: &[[f32; 3]], faces: Option<&[[u32; 3]]>, weights: &crate::mesh::Weights, options: &CorOptions) -> Result<Vec<[f32; 3]>> {
    weights.validate(super::kernel::MAX_JOINTS)?;
    if weights.num_vertices() != positions.len() {
        return Err(Error::invalid("weights", format!("weights for {} vertices, but the mesh has {}", weights.num_vertices(), positions.len())));
    }
    let indices = super::kernel::u16_indices(weights);
    let view = WeightsView::F32(crate::skinning::layout::WeightTable { k: weights.k, indices: &indices, values: &weights.values });
    centres_of_rotation(positions, faces, &view, options)
}

/// CoR's precomputation: the centre of rotation of every vertex `[n]`.
#[derive(Debug)]
pub(crate) struct Cor<'a> {
    centres: Cow<'a, [[f32; 3]]>,
}

impl<'a> Cor<'a> {
    /// With centres computed beforehand ([`compute_centres`]), checked by the caller.
    pub(crate) fn with_centres(centres: Cow<'a, [[f32; 3]]>) -> Self {
        Cor { centres }
    }
}

impl SkinMethod for Cor<'_> {
    fn prepare(inputs: &Inputs<'_>, _num_joints: usize, faces: Option<&[[u32; 3]]>) -> Result<Self> {
        Ok(Cor { centres: Cow::Owned(centres_of_rotation(inputs.positions, faces, &inputs.weights, &CorOptions::default())?) })
    }

    fn needs(&self) -> Needs {
        Needs::Rigid
    }

    fn skin_frame(&self, inputs: &Inputs<'_>, transforms: &[Mat4], scratch: &mut Scratch, out_positions: &mut [[f32; 3]], out_normals: Option<&mut [[f32; 3]]>) {
        fill_palettes(inputs, transforms, scratch);
        run(inputs, &scratch.quats, &scratch.affine, &scratch.cor_packed, &scratch.offsets, &self.centres, out_positions, out_normals);
    }

    fn centres(&self) -> Option<&[[f32; 3]]> {
        Some(&self.centres)
    }
}

/// The palettes of CoR's kernels, and of SBS's (which are CoR's): the LBS matrices `affine`
/// and rotations `quats` `[J]` for the portable kernel; for the vectorised ones, the packed
/// palette `[2J]` ([`fill_packed`]) and the frame's hemisphere table `offsets`
/// ([`super::kernel::hemisphere_offsets`]).
pub(crate) fn fill_palettes(inputs: &Inputs<'_>, transforms: &[Mat4], scratch: &mut Scratch) {
    fill_splits(transforms, &mut scratch.splits);
    fill_affine(transforms, &mut scratch.affine);
    fill_quats(&scratch.splits, &mut scratch.quats);
    if inputs.isa != Isa::Baseline {
        fill_packed(&scratch.affine, &scratch.quats, &mut scratch.cor_packed);
    }
    hemisphere_offsets(&scratch.quats, |q| q.0, std::mem::size_of::<Affine16>(), inputs.per_vertex_dots(), inputs.isa, &mut scratch.offsets);
}

/// Skins all vertices about their centres. The hand-vectorised kernel reads the packed palette `packed` `[2J]` ([`fill_packed`]) and
/// the frame's hemisphere table `offsets` ([`super::kernel::hemisphere_offsets`]); the portable
/// one reads `quats` and `affine` `[J]`.
#[allow(clippy::too_many_arguments)]
fn run(
    inputs: &Inputs<'_>,
    quats: &[Q4],
    affine: &[Affine16],
    packed: &[Affine16],
    offsets: &[u32],
    centres: &[[f32; 3]],
    out_positions: &mut [[f32; 3]],
    out_normals: Option<&mut [[f32; 3]]>,
) {
    match inputs.isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 | Isa::Avx512 => dispatch!(inputs, out_positions, out_normals, kernel_simd, (packed, quats, offsets, centres, inputs.isa)),
        Isa::Baseline => {
            let _ = (packed, offsets);
            dispatch!(inputs, out_positions, out_normals, kernel, (quats, affine, centres))
        }
    }
}

/// The packed CoR palette `[2J]` of the hand-vectorised kernel: each joint's LBS matrix
/// (column-major) with its rotation quaternion `xyzw` in the fourth lanes of the four columns,
/// which an affine matrix spends on `0 0 0 1`; then the same `J` entries with the quaternion
/// negated (see [`super::avx2::cor`]).
fn fill_packed(affine: &[Affine16], quats: &[Q4], out: &mut Vec<Affine16>) {
    out.clear();
    for sign in [1.0f32, -1.0] {
        out.extend(affine.iter().zip(quats).map(|(a, q)| {
            let mut e = a.0;
            for c in 0..4 {
                e[4 * c + 3] = sign * q.0[c];
            }
            Affine16(e)
        }));
    }
}

/// One chunk by the hand-vectorised kernel for `isa`: [`super::avx2::cor_avx512`] or
/// [`super::avx2::cor`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn kernel_simd<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (packed, quats, offsets, centres, isa): (&[Affine16], &[Q4], &[u32], &[[f32; 3]], Isa),
    c: Chunk<'_, I, W>,
) {
    let centres = &centres[c.start..c.start + c.pos.len()];
    // SAFETY: dispatched only for `Isa::Avx2` and `Isa::Avx512`, each detected at run time;
    // indices validated < J.
    unsafe {
        if isa == Isa::Avx512 {
            super::avx2::cor_avx512::<K, N, I, W>(packed, quats, offsets, centres, c)
        } else {
            super::avx2::cor::<K, N, I, W>(packed, quats, offsets, centres, c)
        }
    }
}

/// Hemisphere-aligned, normalised blend of the vertex's joint rotations.
#[inline(always)]
pub(crate) fn blend_rotation<const K: usize, I: JointIndex, W: WeightValue>(quats: &[Q4], idx: &[I], val: &[W]) -> [f32; 4] {
    // SAFETY: indices are validated against the joint count, which is the palette length.
    let pivot = unsafe { quats.get_unchecked(idx[0].index()) }.0;
    let mut acc = [0.0f32; 4];
    for i in 0..K {
        let q = unsafe { quats.get_unchecked(idx[i].index()) }.0;
        let w = val[i].weight().copysign(q[0] * pivot[0] + q[1] * pivot[1] + q[2] * pivot[2] + q[3] * pivot[3]);
        for l in 0..4 {
            acc[l] += w * q[l];
        }
    }
    let inv = 1.0 / (acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2] + acc[3] * acc[3]).max(1e-30).sqrt();
    [acc[0] * inv, acc[1] * inv, acc[2] * inv, acc[3] * inv]
}

/// `R(q)(p − c) + M c`: rotation by the blended quaternion about the LBS-moved centre.
#[inline(always)]
pub(crate) fn rotate_about(q: [f32; 4], m: &[f32; 16], c: [f32; 3], p: [f32; 3]) -> [f32; 3] {
    let moved = apply_affine(m, c);
    let r = rotate(q, [p[0] - c[0], p[1] - c[1], p[2] - c[2]]);
    [r[0] + moved[0], r[1] + moved[1], r[2] + moved[2]]
}

#[inline(always)]
fn kernel<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    (quats, affine, centres): (&[Q4], &[Affine16], &[[f32; 3]]),
    c: Chunk<'_, I, W>,
) {
    let Chunk { start, pos, nrm, idx, val, out_p, out_n } = c;
    let centres = &centres[start..start + pos.len()];
    let rows = pos.iter().zip(centres).zip(idx.chunks_exact(K)).zip(val.chunks_exact(K)).zip(out_p.iter_mut());
    if N {
        for (((((p, c), ic), wc), op), (n, on)) in rows.zip(nrm.iter().zip(out_n.iter_mut())) {
            let m = blend::<K, 16, I, W, Affine16>(affine, ic, wc, |a| &a.0);
            let q = blend_rotation::<K, I, W>(quats, ic, wc);
            *op = rotate_about(q, &m, *c, *p);
            *on = rotate(q, *n);
        }
    } else {
        for ((((p, c), ic), wc), op) in rows {
            let m = blend::<K, 16, I, W, Affine16>(affine, ic, wc, |a| &a.0);
            let q = blend_rotation::<K, I, W>(quats, ic, wc);
            *op = rotate_about(q, &m, *c, *p);
        }
    }
}
