//! The contract shared by every skinning method, and the machinery that runs the kernels:
//! validation, per-frame palettes, vertex-chunk parallelism, instruction-set dispatch, and the
//! batch and streaming entry points.
//!
//! # Inputs
//! - rest positions `[n]` (`[f32; 3]` each, interleaved like a numpy `[n, 3]` array) and
//!   optional rest normals `[n]` (unit length);
//! - weights with a fixed `K` (1..=8) influences per vertex, each vertex's weights summing to 1
//!   (within 1e-3): [`Weights`] or the quantised [`CompactWeights`];
//! - per frame, the skinning transforms `[J]` (`Mat4`, `posed_world[j] · inverse_bind[j]`).
//!
//! Everything is validated once, up front ([`Skinner::new`] for the mesh and weights, every
//! frame's transforms before its output is written), so the kernels that follow have no error
//! paths, no allocation and no bounds checks on joint lookups.

use std::borrow::Cow;

use glam::{DMat4, Mat4};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::math::rigid::{split_rigid, RigidSplit};
use crate::skinning::layout::{CompactWeights, WeightTable};
use crate::weights::{Weights, MAX_INFLUENCES};

use super::groups::Groups;
use super::{cor, dqs, lbs, sbs};

/// A skinning method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// Linear blend skinning (the paper's Eq. 9): `v' = Σ wᵢ Eᵢ v`.
    Lbs,
    /// Dual-quaternion skinning (Kavan et al. 2008), volume-preserving for scale/shear.
    Dqs,
    /// Spherical blend skinning (Kavan & Žára 2005): rotations blended about a per-bone-set
    /// centre found by least squares.
    Sbs,
    /// Optimized centres of rotation (Le & Hodgins 2016).
    Cor,
}

impl Method {
    /// All methods, in the order benchmarks list them.
    pub const ALL: [Method; 4] = [Method::Lbs, Method::Dqs, Method::Sbs, Method::Cor];

    /// The lower-case name used by the CLI and Python (`"lbs"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Method::Lbs => "lbs",
            Method::Dqs => "dqs",
            Method::Sbs => "sbs",
            Method::Cor => "cor",
        }
    }

    /// Parses a name as [`Method::name`] writes it.
    pub fn parse(name: &str) -> Result<Self> {
        Method::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| Error::invalid("method", format!("'{name}' is not a skinning method; expected one of lbs, dqs, sbs, cor")))
    }
}

/// The weights a [`Skinner`] reads: standard or compact, borrowed or owned.
#[derive(Debug, Clone)]
pub enum SkinWeights<'a> {
    /// f32 weights. The skinner keeps its own u16 copy of the u32 joint indices, as ozz and
    /// glTF (`JOINTS_n`) store them, so that its kernels read 6 bytes per influence, not 8.
    Standard(Cow<'a, Weights>),
    /// Quantised u8/u16 layout.
    Compact(Cow<'a, CompactWeights>),
}

impl SkinWeights<'_> {
    fn k(&self) -> usize {
        match self {
            SkinWeights::Standard(w) => w.k,
            SkinWeights::Compact(w) => w.k(),
        }
    }

    /// Bytes of weight data the kernels read per vertex (indices + values).
    pub fn bytes_per_vertex(&self) -> usize {
        match self {
            SkinWeights::Standard(w) => 6 * w.k,
            SkinWeights::Compact(w) => w.bytes_per_vertex(),
        }
    }

    /// The kernels' view; `indices16` is the u16 copy of the standard layout's indices.
    fn view<'s>(&'s self, indices16: &'s [u16]) -> WeightsView<'s> {
        match self {
            SkinWeights::Standard(w) => WeightsView::F32(WeightTable { k: w.k, indices: indices16, values: &w.values }),
            SkinWeights::Compact(c) => match &**c {
                CompactWeights::U8 { k, indices, values } => WeightsView::U8(WeightTable { k: *k, indices, values }),
                CompactWeights::U16 { k, indices, values } => WeightsView::U16(WeightTable { k: *k, indices, values }),
            },
        }
    }
}

impl<'a> From<&'a Weights> for SkinWeights<'a> {
    fn from(w: &'a Weights) -> Self {
        SkinWeights::Standard(Cow::Borrowed(w))
    }
}

impl<'a> From<&'a CompactWeights> for SkinWeights<'a> {
    fn from(w: &'a CompactWeights) -> Self {
        SkinWeights::Compact(Cow::Borrowed(w))
    }
}

/// A typed view of the weight table, one variant per layout.
#[derive(Clone, Copy)]
pub(crate) enum WeightsView<'a> {
    F32(WeightTable<'a, u16, f32>),
    U16(WeightTable<'a, u16, u16>),
    U8(WeightTable<'a, u8, u8>),
}

impl WeightsView<'_> {
    /// Joint and weight of slot `i` of vertex `v` (precomputations only, not hot loops).
    pub(crate) fn get(&self, v: usize, i: usize) -> (usize, f32) {
        match self {
            WeightsView::F32(t) => t.get(v, i),
            WeightsView::U16(t) => t.get(v, i),
            WeightsView::U8(t) => t.get(v, i),
        }
    }
    pub(crate) fn k(&self) -> usize {
        match self {
            WeightsView::F32(t) => t.k,
            WeightsView::U16(t) => t.k,
            WeightsView::U8(t) => t.k,
        }
    }
}

/// A 4×4 column-major affine matrix, cache-line aligned (the LBS palette entry).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
pub(crate) struct Affine16(pub [f32; 16]);

/// A dual quaternion `[r.xyzw, d.xyzw]` (the DQS palette entry).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub(crate) struct Dq8(pub [f32; 8]);

/// A quaternion `xyzw` (the SBS/CoR rotation palette entry).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(16))]
pub(crate) struct Q4(pub [f32; 4]);

/// A symmetric 3×3 stretch, column-major in the first 9 lanes (DQS with scale).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(16))]
pub(crate) struct Stretch12(pub [f32; 12]);

/// Per-frame buffers (palettes), reused across frames so that streaming allocates nothing
/// per frame once they have grown to size.
#[derive(Debug, Default)]
pub struct Scratch {
    pub(crate) affine: Vec<Affine16>,
    pub(crate) dq: Vec<Dq8>,
    pub(crate) stretch: Vec<Stretch12>,
    pub(crate) quats: Vec<Q4>,
    pub(crate) splits: Vec<RigidSplit>,
    pub(crate) set_centres: Vec<[f32; 3]>,
    pub(crate) offsets: Vec<u32>,
    pub(crate) cor_packed: Vec<Affine16>,
}

/// The instruction set the kernels were compiled for at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Isa {
    /// x86-64 with AVX2 (+FMA): 8-wide float vectors.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// x86-64 with AVX-512F as well: LBS and CoR blend a whole 4×4 matrix per instruction and
    /// finish sixteen vertices at a time (SBS runs CoR's kernels; DQS its AVX2 one, and the
    /// portable one for frames with scale).
    #[cfg(target_arch = "x86_64")]
    Avx512,
    /// Whatever the build target guarantees (SSE2 on x86-64).
    Baseline,
}

impl Isa {
    fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::env::var_os("DERMIS_BASELINE_SIMD").is_none() && is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return if is_x86_feature_detected!("avx512f") { Isa::Avx512 } else { Isa::Avx2 };
            }
        }
        Isa::Baseline
    }
}

/// Calls the kernel `f(extra, start, pos, nrm, idx, val, out_pos, out_nrm)` compiled for the
/// chosen instruction set: `f` (an `#[inline(always)]` fn item) is inlined into a wrapper with
/// the target features enabled, so its loops are vectorised for them.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_isa<E, I, W, F>(isa: Isa, f: F, extra: E, start: usize, pos: &[[f32; 3]], nrm: &[[f32; 3]], idx: &[I], val: &[W], op: &mut [[f32; 3]], on: &mut [[f32; 3]])
where
    F: Fn(E, usize, &[[f32; 3]], &[[f32; 3]], &[I], &[W], &mut [[f32; 3]], &mut [[f32; 3]]),
{
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2,fma")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn avx2<E, I, W, F>(f: F, extra: E, start: usize, pos: &[[f32; 3]], nrm: &[[f32; 3]], idx: &[I], val: &[W], op: &mut [[f32; 3]], on: &mut [[f32; 3]])
        where
            F: Fn(E, usize, &[[f32; 3]], &[[f32; 3]], &[I], &[W], &mut [[f32; 3]], &mut [[f32; 3]]),
        {
            f(extra, start, pos, nrm, idx, val, op, on)
        }
        if isa != Isa::Baseline {
            // SAFETY: `Isa::Avx2` and `Isa::Avx512` are only chosen after run-time detection of
            // AVX2 and FMA.
            return unsafe { avx2(f, extra, start, pos, nrm, idx, val, op, on) };
        }
    }
    let _ = isa;
    f(extra, start, pos, nrm, idx, val, op, on)
}

/// Vertices per parallel task on large meshes: big enough to amortise scheduling, small enough
/// to balance.
pub(crate) const CHUNK: usize = 4096;
/// The fewest vertices per task on small meshes.
const MIN_CHUNK: usize = 1024;

/// Vertices per task for an `n`-vertex mesh: [`CHUNK`], or on meshes under eight of those,
/// an eighth of the mesh (a multiple of 8, at least [`MIN_CHUNK`]), so that a small mesh still
/// splits evenly over the threads (three 4096-vertex tasks on two threads leave one waiting on
/// the other for a third of the frame). It depends on `n` alone, so every thread count
/// skins the same chunks and gives the same result.
pub(crate) fn chunk_len(n: usize) -> usize {
    n.div_ceil(8).next_multiple_of(8).clamp(MIN_CHUNK, CHUNK)
}

/// Rest data and weights, validated, plus the inputs each kernel reads.
pub(crate) struct Inputs<'s> {
    pub positions: &'s [[f32; 3]],
    pub normals: Option<&'s [[f32; 3]]>,
    pub weights: WeightsView<'s>,
    pub isa: Isa,
}

thread_local! {
    /// Set by [`on_this_thread`].
    static ON_THIS_THREAD: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Work below which handing it to a thread pool costs more than it saves, in vertices
/// skinned (vertices × frames). Waking a pool's sleeping worker and waiting for it takes tens
/// of microseconds, as long as one thread takes to skin about 10,000 vertices, so a frame this
/// small is no faster on two threads than on one, and can be slower. Frames under it, asked
/// for from a thread outside any rayon pool, are skinned on that thread.
pub const HANDOFF_VERTICES: usize = 16_384;

/// Runs `f` with every skinning kernel called inside it on the calling thread, without rayon.
///
/// For one-thread use, and for work under [`HANDOFF_VERTICES`]: handing each frame to a
/// pool's worker and waiting for it costs tens of microseconds, as much as skinning a
/// 10k-vertex frame. Precomputations (centres of rotation) still run on the current rayon pool.
pub fn on_this_thread<R>(f: impl FnOnce() -> R) -> R {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            ON_THIS_THREAD.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(ON_THIS_THREAD.with(|c| c.replace(true)));
    f()
}

/// Splits the outputs into chunks and runs `f(start, out_positions, out_normals)` on the
/// current rayon pool (in order on the calling thread inside [`on_this_thread`], and for
/// frames under [`HANDOFF_VERTICES`] asked for from outside any pool).
/// `out_normals` is empty when normals are not skinned.
pub(crate) fn par_vertices(
    out_positions: &mut [[f32; 3]],
    out_normals: Option<&mut [[f32; 3]]>,
    f: impl Fn(usize, &mut [[f32; 3]], &mut [[f32; 3]]) + Sync,
) {
    let chunk = chunk_len(out_positions.len());
    let small = out_positions.len() < HANDOFF_VERTICES && rayon::current_thread_index().is_none();
    if small || ON_THIS_THREAD.with(|c| c.get()) {
        match out_normals {
            Some(on) => out_positions.chunks_mut(chunk).zip(on.chunks_mut(chunk)).enumerate().for_each(|(c, (op, on))| f(c * chunk, op, on)),
            None => out_positions.chunks_mut(chunk).enumerate().for_each(|(c, op)| f(c * chunk, op, &mut [])),
        }
        return;
    }
    match out_normals {
        Some(on) => out_positions
            .par_chunks_mut(chunk)
            .zip(on.par_chunks_mut(chunk))
            .enumerate()
            .for_each(|(c, (op, on))| f(c * chunk, op, on)),
        None => out_positions.par_chunks_mut(chunk).enumerate().for_each(|(c, op)| f(c * chunk, op, &mut [])),
    }
}

/// Maps a run-time `K` to a const generic.
macro_rules! with_k {
    ($k:expr, $K:ident => $body:expr) => {
        match $k {
            1 => { const $K: usize = 1; $body }
            2 => { const $K: usize = 2; $body }
            3 => { const $K: usize = 3; $body }
            4 => { const $K: usize = 4; $body }
            5 => { const $K: usize = 5; $body }
            6 => { const $K: usize = 6; $body }
            7 => { const $K: usize = 7; $body }
            8 => { const $K: usize = 8; $body }
            _ => unreachable!("K validated to 1..=8"),
        }
    };
}

/// Runs `kernel::<K, NORMALS, I, W>((extra…,), start, pos, nrm, idx, val, out_pos, out_nrm)` over
/// every vertex chunk, monomorphised on K, normals and weight layout, in the detected ISA.
macro_rules! dispatch {
    ($inp:expr, $out_p:expr, $out_n:expr, $kernel:ident, ($($extra:expr),*)) => {{
        let inp: &$crate::skinning::engine::Inputs<'_> = $inp;
        match inp.weights {
            $crate::skinning::engine::WeightsView::F32(t) => dispatch!(@layout inp, t, $out_p, $out_n, $kernel, ($($extra),*)),
            $crate::skinning::engine::WeightsView::U16(t) => dispatch!(@layout inp, t, $out_p, $out_n, $kernel, ($($extra),*)),
            $crate::skinning::engine::WeightsView::U8(t) => dispatch!(@layout inp, t, $out_p, $out_n, $kernel, ($($extra),*)),
        }
    }};
    (@layout $inp:ident, $t:ident, $out_p:expr, $out_n:expr, $kernel:ident, ($($extra:expr),*)) => {{
        let normals = $inp.normals;
        with_k!($t.k, K => {
            if let Some(nr) = normals {
                $crate::skinning::engine::par_vertices($out_p, $out_n, |start, op, on| {
                    let m = op.len();
                    let (pos, nrm) = (&$inp.positions[start..start + m], &nr[start..start + m]);
                    let (idx, val) = (&$t.indices[start * K..(start + m) * K], &$t.values[start * K..(start + m) * K]);
                    $crate::skinning::engine::run_isa($inp.isa, $kernel::<K, true, _, _>, ($($extra,)*), start, pos, nrm, idx, val, op, on)
                })
            } else {
                $crate::skinning::engine::par_vertices($out_p, None, |start, op, on| {
                    let m = op.len();
                    let pos = &$inp.positions[start..start + m];
                    let (idx, val) = (&$t.indices[start * K..(start + m) * K], &$t.values[start * K..(start + m) * K]);
                    $crate::skinning::engine::run_isa($inp.isa, $kernel::<K, false, _, _>, ($($extra,)*), start, pos, &[], idx, val, op, on)
                })
            }
        })
    }};
}
pub(crate) use dispatch;
pub(crate) use with_k;

/// The most joints a skinner takes: joint indices are u16 in every layout the kernels read.
pub const MAX_JOINTS: usize = 1 << 16;

/// The joint indices of `weights` as u16, as the kernels read them. Lossless for weights
/// validated against at most [`MAX_JOINTS`] joints.
pub(crate) fn u16_indices(weights: &Weights) -> Vec<u16> {
    weights.indices.iter().map(|&j| j as u16).collect()
}

/// Tolerance on `|S − I|` below which DQS treats a transform as rigid (fast path).
const DQS_RIGID_TOLERANCE: f64 = 1e-5;
/// Tolerance on `|S − I|` above which SBS and CoR refuse a transform as non-rigid.
const ROTATION_METHODS_TOLERANCE: f64 = 1e-3;

/// Method-specific precomputed data.
#[derive(Debug, Clone)]
enum Prepared<'a> {
    /// Register blocks, on AVX-512 hosts without normals.
    Lbs(Option<Groups>),
    Dqs,
    Sbs(sbs::BoneSets),
    Cor(Cow<'a, [[f32; 3]]>),
}

/// A validated mesh + weights + method, ready to skin any number of frames.
///
/// ```
/// use dermis::skinning::{Method, Skinner};
/// use dermis::weights::Weights;
/// use glam::Mat4;
/// let rest = [[0.0f32, 1.0, 0.0], [1.0, 0.0, 0.0]];
/// let weights = Weights::new(1, vec![0, 1], vec![1.0, 1.0], 2).unwrap();
/// let skinner = Skinner::new(&rest, None, (&weights).into(), 2, Method::Dqs, None).unwrap();
/// let palette = [Mat4::IDENTITY, Mat4::from_translation(glam::Vec3::Z)];
/// let mut out = vec![[0.0f32; 3]; 2];
/// skinner.skin_frame(&palette, &mut Default::default(), &mut out, None).unwrap();
/// assert_eq!(out, vec![[0.0, 1.0, 0.0], [1.0, 0.0, 1.0]]);
/// ```
#[derive(Debug, Clone)]
pub struct Skinner<'a> {
    positions: Cow<'a, [[f32; 3]]>,
    normals: Option<Cow<'a, [[f32; 3]]>>,
    weights: SkinWeights<'a>,
    /// The standard layout's joint indices as u16 (empty for the compact layouts).
    indices16: Vec<u16>,
    num_joints: usize,
    method: Method,
    prepared: Prepared<'a>,
    isa: Isa,
}

/// Checks every element of an `[n]` array of 3-vectors is finite, naming the first bad one.
fn check_finite3(values: &[[f32; 3]], what: &str) -> Result<()> {
    match values.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        Some(i) => Err(Error::invalid(format!("{what}[{i}]"), format!("{:?} is not finite", values[i]))),
        None => Ok(()),
    }
}

/// Checks each vertex's weights sum to one (within 1e-3).
fn check_weight_sums(view: &WeightsView<'_>, n: usize) -> Result<()> {
    let k = view.k();
    for v in 0..n {
        let sum: f32 = (0..k).map(|i| view.get(v, i).1).sum();
        if (sum - 1.0).abs() > 1e-3 {
            return Err(Error::invalid(
                format!("weights.values[{v}]"),
                format!("the weights of vertex {v} sum to {sum}, not 1 (normalise them first)"),
            ));
        }
    }
    Ok(())
}

impl<'a> Skinner<'a> {
    /// Validates the rest mesh and weights and precomputes what `method` needs.
    ///
    /// - `positions`: rest positions `[n]`; `normals`: rest normals `[n]`, if normals are to be
    ///   skinned too.
    /// - `weights`: `[n]` vertices × K influences, indices `< num_joints`, sums 1.
    /// - `faces`: triangles `[m]`, used by [`Method::Cor`] to integrate weight similarity over
    ///   the surface; without them CoR samples the vertices (each counting equally).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the first bad element.
    pub fn new(
        positions: impl Into<Cow<'a, [[f32; 3]]>>,
        normals: Option<Cow<'a, [[f32; 3]]>>,
        weights: SkinWeights<'a>,
        num_joints: usize,
        method: Method,
        faces: Option<&[[u32; 3]]>,
    ) -> Result<Self> {
        let mut s = Self::validated(positions.into(), normals, weights, num_joints, method)?;
        s.prepared = match method {
            Method::Lbs => Prepared::Lbs(s.register_blocks()),
            Method::Dqs => Prepared::Dqs,
            Method::Sbs => Prepared::Sbs(sbs::BoneSets::new(&s.positions, &s.weights.view(&s.indices16))),
            Method::Cor => Prepared::Cor(Cow::Owned(cor::centres_of_rotation(
                &s.positions,
                faces,
                &s.weights.view(&s.indices16),
                &cor::CorOptions::default(),
            )?)),
        };
        Ok(s)
    }

    /// A [`Method::Cor`] skinner with centres of rotation computed beforehand (by
    /// [`cor::compute_centres`]), e.g. cached with the character.
    pub fn with_centres(
        positions: impl Into<Cow<'a, [[f32; 3]]>>,
        normals: Option<Cow<'a, [[f32; 3]]>>,
        weights: SkinWeights<'a>,
        num_joints: usize,
        centres: Cow<'a, [[f32; 3]]>,
    ) -> Result<Self> {
        let mut s = Self::validated(positions.into(), normals, weights, num_joints, Method::Cor)?;
        if centres.len() != s.positions.len() {
            return Err(Error::invalid("centres", format!("{} centres for {} vertices", centres.len(), s.positions.len())));
        }
        check_finite3(&centres, "centres")?;
        s.prepared = Prepared::Cor(centres);
        Ok(s)
    }

    fn validated(
        positions: Cow<'a, [[f32; 3]]>,
        normals: Option<Cow<'a, [[f32; 3]]>>,
        weights: SkinWeights<'a>,
        num_joints: usize,
        method: Method,
    ) -> Result<Self> {
        let n = positions.len();
        check_finite3(&positions, "vertices")?;
        if let Some(nr) = &normals {
            if nr.len() != n {
                return Err(Error::invalid("normals", format!("{} normals for {n} vertices", nr.len())));
            }
            check_finite3(nr, "normals")?;
        }
        if num_joints == 0 {
            return Err(Error::invalid("transforms", "no joints: a skinning palette needs at least one transform"));
        }
        if num_joints > MAX_JOINTS {
            return Err(Error::invalid(
                "transforms",
                format!("{num_joints} joints; the skinning kernels index joints with u16 (as glTF's JOINTS_n do), so at most {MAX_JOINTS}"),
            ));
        }
        let k = weights.k();
        if k == 0 || k > MAX_INFLUENCES {
            return Err(Error::invalid("weights", format!("k = {k} influences per vertex; dermis supports 1 to {MAX_INFLUENCES}")));
        }
        match &weights {
            SkinWeights::Standard(w) => w.validate(num_joints)?,
            SkinWeights::Compact(c) => c.dequantize().validate(num_joints)?,
        }
        let indices16 = match &weights {
            SkinWeights::Standard(w) => u16_indices(w),
            SkinWeights::Compact(_) => Vec::new(),
        };
        let view = weights.view(&indices16);
        let nw = match view {
            WeightsView::F32(t) => t.num_vertices(),
            WeightsView::U16(t) => t.num_vertices(),
            WeightsView::U8(t) => t.num_vertices(),
        };
        if nw != n {
            return Err(Error::invalid("weights", format!("weights for {nw} vertices, but the mesh has {n}")));
        }
        check_weight_sums(&view, n)?;
        Ok(Skinner { positions, normals, weights, indices16, num_joints, method, prepared: Prepared::Lbs(None), isa: Isa::detect() })
    }

    /// Number of vertices `n`.
    pub fn num_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Number of joints `J` every frame's palette must have.
    pub fn num_joints(&self) -> usize {
        self.num_joints
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// True when normals are skinned along with positions.
    pub fn has_normals(&self) -> bool {
        self.normals.is_some()
    }

    /// The weights.
    pub fn weights(&self) -> &SkinWeights<'a> {
        &self.weights
    }

    /// Vertices that LBS skins by its register-table kernel: those in 16-vertex groups whose
    /// block of joints fits 32 table slots (the table is a pair of 512-bit registers per matrix
    /// entry, indexed by a permute). Zero without AVX-512, with normals, or for other methods;
    /// the rest go to the general kernel.
    pub fn register_table_vertices(&self) -> usize {
        self.register_groups().map_or(0, Groups::covered)
    }

    /// Bytes of weight data (indices + values) the kernels read per vertex and frame, averaged
    /// over the mesh: the layout's [`SkinWeights::bytes_per_vertex`], except that the register
    /// blocks read their own slots (a byte per influence, padded to 4) and the layout's values.
    pub fn weight_bytes_per_vertex(&self) -> f64 {
        let layout = self.weights.bytes_per_vertex() as f64;
        match self.register_groups() {
            Some(g) => {
                let (n, covered) = (self.num_vertices().max(1) as f64, g.covered() as f64);
                (covered * g.bytes_per_vertex() as f64 + (n - covered) * layout) / n
            }
            None => layout,
        }
    }

    /// The register blocks the kernels use (LBS, positions only, AVX-512).
    fn register_groups(&self) -> Option<&Groups> {
        match &self.prepared {
            #[cfg(target_arch = "x86_64")]
            Prepared::Lbs(Some(g)) if self.isa == Isa::Avx512 => Some(g),
            _ => None,
        }
    }

    /// The per-vertex centres of rotation, for [`Method::Cor`].
    pub fn centres(&self) -> Option<&[[f32; 3]]> {
        match &self.prepared {
            Prepared::Cor(c) => Some(c),
            _ => None,
        }
    }

    /// LBS's register blocks ([`groups`](super::groups)), for positions only on AVX-512 hosts.
    fn register_blocks(&self) -> Option<Groups> {
        #[cfg(target_arch = "x86_64")]
        if self.isa == Isa::Avx512 && self.normals.is_none() {
            return Some(Groups::new(&self.weights.view(&self.indices16), self.num_vertices(), self.num_joints));
        }
        None
    }

    /// Hemisphere dot products one frame takes without a sign table: `n · (K − 1)`.
    fn per_vertex_dots(&self) -> usize {
        self.num_vertices() * (self.weights.k() - 1)
    }

    /// Forces the portable (non-AVX2) kernels, for A/B measurements and tests.
    pub fn force_baseline_simd(&mut self) {
        self.isa = Isa::Baseline;
    }

    /// Forces the AVX2 kernels where AVX-512 was detected, for A/B measurements and tests.
    pub fn force_avx2_simd(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if self.isa == Isa::Avx512 {
            self.isa = Isa::Avx2;
        }
    }

    /// Checks frame `frame`'s transforms `[J]`; errors name `transforms[frame, j]`.
    pub fn validate_frame(&self, frame: usize, transforms: &[Mat4]) -> Result<()> {
        if transforms.len() != self.num_joints {
            return Err(Error::invalid(format!("transforms[{frame}]"), format!("{} transforms, expected one per joint ({})", transforms.len(), self.num_joints)));
        }
        for (j, m) in transforms.iter().enumerate() {
            let ctx = || format!("transforms[{frame}, {j}]");
            if !m.is_finite() {
                return Err(Error::invalid(ctx(), "the matrix has a non-finite element"));
            }
            if (m.row(3) - glam::Vec4::W).abs().max_element() > 1e-5 {
                return Err(Error::invalid(ctx(), format!("last row {:?} is not [0, 0, 0, 1]: not an affine transform", m.row(3))));
            }
            if self.method != Method::Lbs {
                let split = split_rigid(&m.as_dmat4()).ok_or_else(|| {
                    Error::invalid(ctx(), format!("the matrix is singular or a mirror; method '{}' needs a rotation", self.method.name()))
                })?;
                if matches!(self.method, Method::Sbs | Method::Cor) && !split.is_rigid(ROTATION_METHODS_TOLERANCE) {
                    return Err(Error::invalid(
                        ctx(),
                        format!(
                            "the matrix has scale or shear; method '{}' needs rigid transforms (use 'dqs', which preserves volume under scale, or 'lbs')",
                            self.method.name()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    fn check_outputs(&self, frames: usize, out_positions: &[[f32; 3]], out_normals: Option<&[[f32; 3]]>) -> Result<()> {
        let want = frames * self.num_vertices();
        if out_positions.len() != want {
            return Err(Error::invalid("out_positions", format!("{} slots, expected frames × vertices = {want}", out_positions.len())));
        }
        match (out_normals, self.has_normals()) {
            (Some(o), true) if o.len() != want => Err(Error::invalid("out_normals", format!("{} slots, expected {want}", o.len()))),
            (None, true) => Err(Error::invalid("out_normals", "the skinner has rest normals: pass an output buffer for them")),
            (Some(_), false) => Err(Error::invalid("out_normals", "no rest normals were given, so there are no normals to skin")),
            _ => Ok(()),
        }
    }

    /// Skins one frame: `transforms [J]` → `out_positions [n]` (and `out_normals [n]` when the
    /// skinner has normals). Nothing is written when validation fails.
    pub fn skin_frame(
        &self,
        transforms: &[Mat4],
        scratch: &mut Scratch,
        out_positions: &mut [[f32; 3]],
        out_normals: Option<&mut [[f32; 3]]>,
    ) -> Result<()> {
        self.check_outputs(1, out_positions, out_normals.as_deref())?;
        self.validate_frame(0, transforms)?;
        self.run_frame(transforms, scratch, out_positions, out_normals);
        Ok(())
    }

    /// Skins `F` frames at once: `transforms [F·J]` (frame-major) → `out_positions [F·n]`
    /// (and `out_normals [F·n]`). Every frame is validated before anything is written. Meshes
    /// under [`HANDOFF_VERTICES`] are skinned a frame per task, in parallel; larger ones a frame
    /// at a time, each split over the threads.
    pub fn skin_batch(&self, transforms: &[Mat4], out_positions: &mut [[f32; 3]], mut out_normals: Option<&mut [[f32; 3]]>) -> Result<()> {
        let j = self.num_joints;
        if !transforms.len().is_multiple_of(j) {
            return Err(Error::invalid("transforms", format!("{} matrices do not form [F, {j}] frames", transforms.len())));
        }
        let frames = transforms.len() / j;
        self.check_outputs(frames, out_positions, out_normals.as_deref())?;
        for (f, palette) in transforms.chunks_exact(j).enumerate() {
            self.validate_frame(f, palette)?;
        }
        let n = self.num_vertices();
        // Frames too small to split over threads (see `HANDOFF_VERTICES`) are spread instead:
        // one task per frame, each skinned whole on its thread. The chunks within a frame are
        // the same either way, and so is the result.
        if n > 0 && n < HANDOFF_VERTICES && frames > 1 && !ON_THIS_THREAD.with(|c| c.get()) {
            let palettes = transforms.par_chunks_exact(j);
            let run = |scratch: &mut Scratch, palette: &[Mat4], op: &mut [[f32; 3]], on: Option<&mut [[f32; 3]]>| {
                on_this_thread(|| self.run_frame(palette, scratch, op, on))
            };
            match out_normals {
                Some(on) => palettes
                    .zip(out_positions.par_chunks_mut(n).zip(on.par_chunks_mut(n)))
                    .for_each_init(Scratch::default, |scratch, (palette, (op, on))| run(scratch, palette, op, Some(on))),
                None => palettes.zip(out_positions.par_chunks_mut(n)).for_each_init(Scratch::default, |scratch, (palette, op)| run(scratch, palette, op, None)),
            }
            return Ok(());
        }
        let mut scratch = Scratch::default();
        for (f, palette) in transforms.chunks_exact(j).enumerate() {
            let op = &mut out_positions[f * n..(f + 1) * n];
            let on = out_normals.as_deref_mut().map(|o| &mut o[f * n..(f + 1) * n]);
            self.run_frame(palette, &mut scratch, op, on);
        }
        Ok(())
    }

    /// Streams frames: skins each palette `[J]` from `frames` into one reused buffer and hands
    /// it to `sink(frame_index, positions [n], normals [n] or None)`, so a long clip never sits
    /// in memory. Stops at the first error (a bad frame or an error returned by `sink`); frames
    /// before it have been delivered, the bad one is not.
    pub fn skin_stream<'t, I, S>(&self, frames: I, mut sink: S) -> Result<()>
    where
        I: IntoIterator<Item = &'t [Mat4]>,
        S: FnMut(usize, &[[f32; 3]], Option<&[[f32; 3]]>) -> Result<()>,
    {
        let n = self.num_vertices();
        let mut positions = vec![[0.0f32; 3]; n];
        let mut normals = self.has_normals().then(|| vec![[0.0f32; 3]; n]);
        let mut scratch = Scratch::default();
        for (f, palette) in frames.into_iter().enumerate() {
            self.validate_frame(f, palette)?;
            self.run_frame(palette, &mut scratch, &mut positions, normals.as_deref_mut());
            sink(f, &positions, normals.as_deref())?;
        }
        Ok(())
    }

    /// Fills the palettes for one validated frame and runs the method's kernel.
    fn run_frame(&self, transforms: &[Mat4], scratch: &mut Scratch, out_positions: &mut [[f32; 3]], out_normals: Option<&mut [[f32; 3]]>) {
        let inputs = Inputs {
            positions: &self.positions,
            normals: self.normals.as_deref(),
            weights: self.weights.view(&self.indices16),
            isa: self.isa,
        };
        if self.method != Method::Lbs {
            scratch.splits.clear();
            scratch.splits.extend(transforms.iter().map(|m| split_rigid(&m.as_dmat4()).expect("validated")));
        }
        match &self.prepared {
            Prepared::Lbs(groups) => {
                fill_affine(transforms, &mut scratch.affine);
                lbs::run(&inputs, &scratch.affine, groups.as_ref(), out_positions, out_normals);
            }
            Prepared::Dqs => {
                let rigid = scratch.splits.iter().all(|s| s.is_rigid(DQS_RIGID_TOLERANCE));
                dqs::fill_palette(&scratch.splits, &mut scratch.dq, if rigid { None } else { Some(&mut scratch.stretch) });
                if self.isa != Isa::Baseline {
                    let first = scratch.dq.len();
                    scratch.dq.extend_from_within(..);
                    scratch.dq[first..].iter_mut().for_each(|d| d.0 = d.0.map(|x| -x));
                }
                hemisphere_offsets(&scratch.dq[..self.num_joints], |d| [d.0[0], d.0[1], d.0[2], d.0[3]], std::mem::size_of::<Dq8>(), self.per_vertex_dots(), self.isa, &mut scratch.offsets);
                if rigid {
                    dqs::run_rigid(&inputs, &scratch.dq, &scratch.offsets, out_positions, out_normals);
                } else {
                    dqs::run_stretch(&inputs, &scratch.dq, &scratch.offsets, &scratch.stretch, out_positions, out_normals);
                }
            }
            Prepared::Sbs(sets) => {
                fill_affine(transforms, &mut scratch.affine);
                fill_quats(&scratch.splits, &mut scratch.quats);
                sets.centres(transforms, &mut scratch.set_centres);
                // The vectorised kernel is CoR's, with each vertex's centre its set's.
                if self.isa != Isa::Baseline {
                    cor::fill_packed(&scratch.affine, &scratch.quats, &mut scratch.cor_packed);
                }
                hemisphere_offsets(&scratch.quats, |q| q.0, std::mem::size_of::<Affine16>(), self.per_vertex_dots(), self.isa, &mut scratch.offsets);
                let palettes = sbs::Palettes { quats: &scratch.quats, affine: &scratch.affine, packed: &scratch.cor_packed, offsets: &scratch.offsets };
                sbs::run(&inputs, sets, palettes, &scratch.set_centres, out_positions, out_normals);
            }
            Prepared::Cor(centres) => {
                fill_affine(transforms, &mut scratch.affine);
                fill_quats(&scratch.splits, &mut scratch.quats);
                if self.isa != Isa::Baseline {
                    cor::fill_packed(&scratch.affine, &scratch.quats, &mut scratch.cor_packed);
                }
                hemisphere_offsets(&scratch.quats, |q| q.0, std::mem::size_of::<Affine16>(), self.per_vertex_dots(), self.isa, &mut scratch.offsets);
                cor::run(&inputs, &scratch.quats, &scratch.affine, &scratch.cor_packed, &scratch.offsets, centres, out_positions, out_normals);
            }
        }
    }
}

/// Joints up to which [`hemisphere_offsets`] builds its `[J, J]` table (256 KiB at most).
const MAX_SIGN_TABLE_JOINTS: usize = 256;

/// The frame's hemisphere table for the hand-vectorised DQS and CoR kernels, whose palettes
/// hold each joint twice: entry `b` as is and entry `J + b` with its rotation negated (the same
/// rotation, the other hemisphere). `out[a·J + b]` is the byte offset (`entry_bytes` per entry)
/// of the copy of joint `b` in the hemisphere of joint `a`: entry `J + b` when `dot(q_b, q_a)`
/// is negative (its sign bit, exactly the per-vertex test), else entry `b`. So a vertex whose
/// first joint is `a` aligns each other joint with one load instead of a dot product.
/// `palette` is the `J` joints, read through `rotation`. Left empty (the kernels then take
/// the dots per vertex) for the portable kernels, above [`MAX_SIGN_TABLE_JOINTS`] joints, and
/// when its `J²` dot products would outnumber the `per_vertex_dots` it saves.
pub(crate) fn hemisphere_offsets<P>(palette: &[P], rotation: impl Fn(&P) -> [f32; 4], entry_bytes: usize, per_vertex_dots: usize, isa: Isa, out: &mut Vec<u32>) {
    out.clear();
    let j = palette.len();
    if isa == Isa::Baseline || j > MAX_SIGN_TABLE_JOINTS || j * j > per_vertex_dots {
        return;
    }
    for a in palette.iter().map(&rotation) {
        out.extend(palette.iter().map(&rotation).enumerate().map(|(b, q)| {
            let flip = (q[0] * a[0] + q[1] * a[1] + q[2] * a[2] + q[3] * a[3]).is_sign_negative();
            ((b + if flip { j } else { 0 }) * entry_bytes) as u32
        }));
    }
}

/// The LBS palette: each matrix as 16 column-major floats.
fn fill_affine(transforms: &[Mat4], out: &mut Vec<Affine16>) {
    out.clear();
    out.extend(transforms.iter().map(|m| Affine16(m.to_cols_array())));
}

/// The rotation palette of SBS and CoR: each transform's rotation as a quaternion.
fn fill_quats(splits: &[RigidSplit], out: &mut Vec<Q4>) {
    out.clear();
    out.extend(splits.iter().map(|s| Q4(s.rotation.as_quat().to_array())));
}

/// f64 transforms (e.g. from forward kinematics) → the f32 palettes the kernels read.
pub fn transforms_to_f32(transforms: &[DMat4]) -> Vec<Mat4> {
    transforms.iter().map(|m| m.as_mat4()).collect()
}

/// Skinning transforms `[F·J]` = `world[f·J + j] · inverse_bind[j]`, narrowed to f32.
///
/// # Errors
/// [`Error::Invalid`] when `world` is not a whole number of `[J]` frames.
pub fn skinning_transforms(world: &[DMat4], inverse_bind: &[DMat4]) -> Result<Vec<Mat4>> {
    let j = inverse_bind.len();
    if j == 0 || !world.len().is_multiple_of(j) {
        return Err(Error::invalid("world", format!("{} world transforms do not form frames of {j} joints", world.len())));
    }
    Ok(world.iter().enumerate().map(|(i, w)| (*w * inverse_bind[i % j]).as_mat4()).collect())
}

// ---- small f32 helpers shared by the kernels (always inlined into them) ----

#[inline(always)]
pub(crate) fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline(always)]
pub(crate) fn normalize3(v: [f32; 3]) -> [f32; 3] {
    let inv = 1.0 / (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).max(1e-30).sqrt();
    [v[0] * inv, v[1] * inv, v[2] * inv]
}

/// Rotates `v` by the unit quaternion `q = (x, y, z, w)`: `v + w t + u × t`, `t = 2 u × v`.
#[inline(always)]
pub(crate) fn rotate(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let u = [q[0], q[1], q[2]];
    let t = cross(u, v);
    let t = [2.0 * t[0], 2.0 * t[1], 2.0 * t[2]];
    let c = cross(u, t);
    [v[0] + q[3] * t[0] + c[0], v[1] + q[3] * t[1] + c[1], v[2] + q[3] * t[2] + c[2]]
}

/// `Σ wᵢ · palette[jᵢ]` over the K influences of one vertex, lane by lane.
///
/// # Safety (internal)
/// Joint indices were validated `< J` and every palette has `J` entries.
#[inline(always)]
pub(crate) fn blend<const K: usize, const L: usize, I, W, P>(palette: &[P], idx: &[I], val: &[W], lanes: impl Fn(&P) -> &[f32; L]) -> [f32; L]
where
    I: crate::skinning::layout::JointIndex,
    W: crate::skinning::layout::WeightValue,
{
    let mut acc = [0.0f32; L];
    for i in 0..K {
        let w = val[i].weight();
        debug_assert!(idx[i].index() < palette.len());
        // SAFETY: indices are validated against the joint count, which is the palette length.
        let m = lanes(unsafe { palette.get_unchecked(idx[i].index()) });
        for l in 0..L {
            acc[l] += w * m[l];
        }
    }
    acc
}

/// The blended affine matrix (column-major 4×4) applied to a point.
#[inline(always)]
pub(crate) fn apply_affine(m: &[f32; 16], p: [f32; 3]) -> [f32; 3] {
    [
        m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12],
        m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13],
        m[2] * p[0] + m[6] * p[1] + m[10] * p[2] + m[14],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_split_small_meshes_evenly() {
        for n in [1, 7, 1000, 5000, 10_000, 12_293, 30_000, 32_768, 100_000, 1_000_000] {
            let c = chunk_len(n);
            assert!(c.is_multiple_of(8) && (MIN_CHUNK..=CHUNK).contains(&c), "n={n}: {c}");
            assert!(n.div_ceil(c) <= 8 || c == CHUNK, "n={n}: {} chunks of {c}", n.div_ceil(c));
        }
        assert_eq!(chunk_len(10_000), 1256);
        assert_eq!(chunk_len(1_000_000), CHUNK);
    }
}
