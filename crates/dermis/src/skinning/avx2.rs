//! Hand-vectorised AVX2 + FMA (and AVX-512F) kernels for LBS, DQS (rigid frames) and CoR, which SBS
//! runs too (x86-64 only, chosen at run time by [`super::kernel::Isa`]; every other case runs the
//! portable kernels, which these must match to float rounding — the tests compare them on every
//! method and layout).
//!
//! # Why by hand
//! The portable kernels blend palette entries lane by lane and leave the rest to the compiler,
//! which vectorises the blend but not the gather of K palette entries, the point transform or
//! the normal, so they run far below memory bandwidth. Here each vertex is one short chain of
//! 128/256-bit operations, as in ozz-animation's SkinningJob:
//!
//! - an LBS palette entry (16 floats, column-major, 64-byte aligned) is two 256-bit registers,
//!   `[c0 | c1]` and `[c2 | c3]`; blending K of them is 2·K fused multiply-adds;
//! - the point is applied as `[c0 | c1]·[x x x x | y y y y] + [c2 | c3]·[z z z z | 1 1 1 1]`
//!   and the two halves added: three vector operations instead of twelve scalar ones;
//! - a dual quaternion (8 floats) is one 256-bit register; quaternions are 128-bit registers;
//! - DQS, CoR and LBS with normals, whose work is mostly after the blend, transpose eight
//!   blended vertices into one register per component and finish them together (see "eight
//!   vertices at a time");
//! - with AVX-512F, LBS and CoR blend each vertex's matrices in one 512-bit register (K
//!   fused multiply-adds) and transpose sixteen blends in registers ([`transpose16`]), so the
//!   point transform, the cofactor normal and CoR's rotation run over sixteen lanes;
//! - the hemisphere test of DQS and CoR is one table load per influence
//!   ([`aligned_offsets`]), and CoR's rotation rides in the spare lanes of its LBS matrix;
//! - quantised weights are widened to f32 a block at a time ([`f32_weights`]), and joint
//!   indices are read several per load where that is faster ([`joint_indices`]: the AVX-512
//!   loops, DQS and CoR), so the compact layouts cost little more work per vertex than f32 and
//!   move fewer bytes;
//! - the 8 or 16 blends of a block are written out (`each_lane!`) so that they, and every
//!   transpose stage after them, stay in registers;
//! - points are read and written 16 bytes at a time where the next vertex's slot exists (the
//!   4th lane is garbage that the next vertex overwrites), 12 bytes at the end of a chunk, so no
//!   thread writes outside its own chunk.
//!
//! # Why one long file
//! This file runs past the ~800 lines the crate's other files keep to, on purpose: its kernels
//! for LBS, DQS and CoR share one set of building blocks (the point loads and stores, the
//! weight widening, the hemisphere table, the 8- and 16-lane transposes, the `Lanes` algebra
//! that writes each formula once for 256- and 512-bit registers), all `#[inline(always)]` and
//! private, so that every kernel is compiled into one `#[target_feature]` function with nothing
//! of it left behind a call. Split per method, those blocks would have to become crate-visible
//! and the method files would each carry `unsafe` intrinsics code; kept here, `unsafe` SIMD
//! stays in one file that a reviewer reads against the portable kernels in the method files.
//!
//! # Safety
//! Every function is `unsafe`: the caller guarantees AVX2 and FMA (run-time detection), joint
//! indices below the palette length (validated by the skinner), and a [`Chunk`] of the
//! documented lengths (`pos`, `out_p` `[m]`, `idx`, `val` `[m·K]`, normals `[m]` or empty).

use std::any::TypeId;
use std::arch::x86_64::*;

use super::kernel::{Affine16, Chunk, Dq8, Stretch12, Q4};
use super::groups::{GROUP, SLOTS};
use crate::skinning::layout::{JointIndex, WeightValue};

// ---- small building blocks ----

/// `[x, y, z, ?]` from a point; reads 16 bytes, so `p + 1` must be readable.
#[inline(always)]
unsafe fn load4(p: *const [f32; 3]) -> __m128 {
    _mm_loadu_ps(p as *const f32)
}

/// `[x, y, z, 0]` from a point, reading exactly its 12 bytes.
#[inline(always)]
unsafe fn load3(p: *const [f32; 3]) -> __m128 {
    let f = p as *const f32;
    let xy = _mm_castpd_ps(_mm_load_sd(f as *const f64));
    _mm_insert_ps::<0x20>(xy, _mm_load_ss(f.add(2)))
}

/// The point `i` of `[m]`, 16-byte read except for the last one.
#[inline(always)]
unsafe fn point(p: *const [f32; 3], i: usize, m: usize) -> __m128 {
    if i + 1 < m {
        load4(p.add(i))
    } else {
        load3(p.add(i))
    }
}

/// Writes lanes 0..3 of `v` to slot `i` of `[m]`; a 16-byte store (lane 3 into slot `i + 1`,
/// which the next vertex overwrites) except for the last slot.
#[inline(always)]
unsafe fn store_point(out: *mut [f32; 3], i: usize, m: usize, v: __m128) {
    let f = out.add(i) as *mut f32;
    if i + 1 < m {
        _mm_storeu_ps(f, v);
    } else {
        _mm_store_sd(f as *mut f64, _mm_castps_pd(v));
        _mm_store_ss(f.add(2), _mm_movehl_ps(v, v));
    }
}

/// `[y, z, x, w]`.
#[inline(always)]
unsafe fn yzx(a: __m128) -> __m128 {
    _mm_shuffle_ps::<0b11_00_10_01>(a, a)
}

/// Cross product of lanes 0..3 (lane 3 of the result is 0 when both inputs' lane 3 agree).
#[inline(always)]
unsafe fn cross(a: __m128, b: __m128) -> __m128 {
    yzx(_mm_fmsub_ps(a, yzx(b), _mm_mul_ps(yzx(a), b)))
}

/// Dot product of lanes 0..3, in every lane.
#[inline(always)]
unsafe fn dot3(a: __m128, b: __m128) -> __m128 {
    _mm_dp_ps::<0x7F>(a, b)
}

/// Dot product of all four lanes, in every lane.
#[inline(always)]
unsafe fn dot4(a: __m128, b: __m128) -> __m128 {
    _mm_dp_ps::<0xFF>(a, b)
}

/// `v / |v|` over lanes 0..3 (zero stays finite).
#[inline(always)]
unsafe fn normalize3(v: __m128) -> __m128 {
    let len2 = _mm_max_ps(dot3(v, v), _mm_set1_ps(1e-30));
    _mm_div_ps(v, _mm_sqrt_ps(len2))
}

// Arrays are filled by plain loops, not `std::array::from_fn`: its closure is not always
// inlined, and a closure compiled outside these `target_feature` functions calls each
// intrinsic out of line, several times slower.

/// Vertices whose quantised weights are converted to f32 at a time (a multiple of 8, so the
/// eight-at-a-time loops only leave a tail at the end of a chunk).
const WEIGHT_BLOCK: usize = 64;

/// One block's weights as f32 (K ≤ 8), on the stack.
type WeightBuf = [f32; WEIGHT_BLOCK * 8];

/// Sixteen weights at `w` as f32 (u8/u16 unorm → f32 as [`WeightValue::weight`] does).
#[inline(always)]
unsafe fn weights16<W: WeightValue>(w: *const W) -> __m512 {
    let id = TypeId::of::<W>();
    if id == TypeId::of::<f32>() {
        _mm512_loadu_ps(w as *const f32)
    } else if id == TypeId::of::<u16>() {
        _mm512_mul_ps(_mm512_cvtepi32_ps(_mm512_cvtepu16_epi32(_mm256_loadu_si256(w as *const __m256i))), _mm512_set1_ps(1.0 / 65535.0))
    } else {
        _mm512_mul_ps(_mm512_cvtepi32_ps(_mm512_cvtepu8_epi32(_mm_loadu_si128(w as *const __m128i))), _mm512_set1_ps(1.0 / 255.0))
    }
}

/// The `count` weights at `val` as f32: `val` itself when they are f32, else converted into
/// `buf`, sixteen per vector with AVX-512F, else eight (u8/u16 unorm → f32, the same operations as
/// [`WeightValue::weight`], so bit for bit its result). The kernels then broadcast every
/// weight straight from memory, a load with no shuffle; converting one weight at a time cost
/// the quantised layouts more than the bytes they save. (The type tests are resolved at compile
/// time.)
#[inline(always)]
unsafe fn f32_weights<W: WeightValue, const WIDE: bool>(val: *const W, count: usize, buf: &mut WeightBuf) -> *const f32 {
    let id = TypeId::of::<W>();
    if id == TypeId::of::<f32>() {
        return val as *const f32;
    }
    let out = buf.as_mut_ptr();
    let mut i = 0;
    // Sixteen per vector with AVX-512F (callers enable it when `WIDE`).
    while WIDE && i + 16 <= count {
        _mm512_storeu_ps(out.add(i), weights16(val.add(i)));
        i += 16;
    }
    while i + 8 <= count {
        let x = if id == TypeId::of::<u16>() {
            let u = _mm256_cvtepu16_epi32(_mm_loadu_si128(val.add(i) as *const __m128i));
            _mm256_mul_ps(_mm256_cvtepi32_ps(u), _mm256_set1_ps(1.0 / 65535.0))
        } else {
            let u = _mm256_cvtepu8_epi32(_mm_loadl_epi64(val.add(i) as *const __m128i));
            _mm256_mul_ps(_mm256_cvtepi32_ps(u), _mm256_set1_ps(1.0 / 255.0))
        };
        _mm256_storeu_ps(out.add(i), x);
        i += 8;
    }
    for i in i..count {
        *out.add(i) = (*val.add(i)).weight();
    }
    out
}

/// The weight at `w` in all eight lanes.
#[inline(always)]
unsafe fn splat(w: *const f32) -> __m256 {
    _mm256_broadcast_ss(&*w)
}

/// Byte offsets of the K palette entries one vertex blends, each in the hemisphere of the
/// vertex's first rotation. The DQS and CoR palettes hold every joint twice, as is (entry `b`)
/// and with its rotation negated (entry `J + b`, the same rotation), so aligning a joint is
/// choosing its copy: `table` is the frame's `[J, J]` table of those choices as byte offsets
/// ([`super::kernel::hemisphere_offsets`]), one load per influence. When it is empty (many
/// joints) the sign of `dot(q_b, q_first)` is taken here from the rotations at `rot`
/// (`rot_stride` floats apart).
#[inline(always)]
unsafe fn aligned_offsets<const K: usize, I: JointIndex, const TABLE: bool>(
    idx: *const I,
    table: &[u32],
    num_joints: usize,
    rot: *const f32,
    rot_stride: usize,
    entry_bytes: usize,
) -> [usize; K] {
    let joints = joint_indices::<K, I>(idx);
    let mut off = [0usize; K];
    off[0] = joints[0] * entry_bytes;
    // Indexed loops, so that they are unrolled.
    if TABLE {
        let row = table.as_ptr().add(joints[0] * num_joints);
        for i in 1..K {
            off[i] = *row.add(joints[i]) as usize;
        }
    } else {
        let q0 = _mm_loadu_ps(rot.add(joints[0] * rot_stride));
        for i in 1..K {
            let b = joints[i];
            let flip = _mm_cvtss_f32(dot4(_mm_loadu_ps(rot.add(b * rot_stride)), q0)).is_sign_negative();
            off[i] = (b + if flip { num_joints } else { 0 }) * entry_bytes;
        }
    }
    off
}

/// `[e(0), e(1), …]` for the listed lanes, written out so that the values stay in registers.
/// (Filled by a loop, the blends lived on the stack, and so did every transpose stage after
/// them: about ten extra loads and stores per vertex.) Used inside the kernels, whose `K` it
/// passes to [`lane_boundary`] before each lane.
macro_rules! each_lane {
    (|$l:ident| $e:expr; $($i:literal)*) => {
        [$({
            let $l = $i;
            lane_boundary::<K>();
            $e
        }),*]
    };
}
/// `each_lane!` over lanes 0..8.
macro_rules! eight {
    (|$l:ident| $e:expr) => {
        each_lane!(|$l| $e; 0 1 2 3 4 5 6 7)
    };
}
/// `each_lane!` over lanes 0..16.
macro_rules! sixteen {
    (|$l:ident| $e:expr) => {
        each_lane!(|$l| $e; 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
    };
}

/// Between two vertices' blends when K > 4: an empty `asm!` that the compiler may not move
/// memory accesses across. Without it, for large K, it hoists every vertex's index and palette
/// loads above the first blend and then spills the registers holding them (hundreds of stack
/// accesses per sixteen vertices at K = 8). The CPU reorders the loads anyway.
#[inline(always)]
fn lane_boundary<const K: usize>() {
    if K > 4 {
        // SAFETY: an empty instruction sequence; it reads and writes nothing.
        unsafe { std::arch::asm!("", options(nostack, preserves_flags)) }
    }
}

// ---- eight vertices at a time (structure of arrays) ----
//
// DQS, CoR and LBS's cofactor normal do most of their work after the blend: normalise, two to
// four cross products. Done one vertex per 128-bit register that is mostly shuffles; done for
// eight vertices at once, with one register per component, it is plain multiply-adds. The
// blended values are transposed into that form ([`transpose8`]), and the points are read and
// written as three registers of eight xyz triples.

/// Eight points `[x, y, z]` from `p[0..8]` (reads exactly 96 bytes) as `(x, y, z)`, lane `j`
/// holding point `j`.
#[inline(always)]
unsafe fn load_points8(p: *const [f32; 3]) -> (__m256, __m256, __m256) {
    let f = p as *const f32;
    // m03 = x0 y0 z0 x1 | x4 y4 z4 x5,  m14 = y1 z1 x2 y2 | y5 z5 x6 y6,  m25 = z2 x3 y3 z3 | z6 x7 y7 z7
    let m03 = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(_mm_loadu_ps(f)), _mm_loadu_ps(f.add(12)));
    let m14 = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(_mm_loadu_ps(f.add(4))), _mm_loadu_ps(f.add(16)));
    let m25 = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(_mm_loadu_ps(f.add(8))), _mm_loadu_ps(f.add(20)));
    let xy = _mm256_shuffle_ps::<0b10_01_11_10>(m14, m25); // x2 y2 x3 y3
    let yz = _mm256_shuffle_ps::<0b01_00_10_01>(m03, m14); // y0 z0 y1 z1
    let x = _mm256_shuffle_ps::<0b10_00_11_00>(m03, xy); // x0 x1 x2 x3
    let y = _mm256_shuffle_ps::<0b11_01_10_00>(yz, xy); // y0 y1 y2 y3
    let z = _mm256_shuffle_ps::<0b11_00_11_01>(yz, m25); // z0 z1 z2 z3
    (x, y, z)
}

/// Writes eight points (lane `j` of `x`, `y`, `z` is point `j`) to `out[0..8]`, exactly 96 bytes.
#[inline(always)]
unsafe fn store_points8(out: *mut [f32; 3], x: __m256, y: __m256, z: __m256) {
    let f = out as *mut f32;
    let xy = _mm256_shuffle_ps::<0b10_00_10_00>(x, y); // x0 x2 y0 y2
    let yz = _mm256_shuffle_ps::<0b11_01_11_01>(y, z); // y1 y3 z1 z3
    let zx = _mm256_shuffle_ps::<0b11_01_10_00>(z, x); // z0 z2 x1 x3
    let m03 = _mm256_shuffle_ps::<0b10_00_10_00>(xy, zx); // x0 y0 z0 x1
    let m14 = _mm256_shuffle_ps::<0b11_01_10_00>(yz, xy); // y1 z1 x2 y2
    let m25 = _mm256_shuffle_ps::<0b11_01_11_01>(zx, yz); // z2 x3 y3 z3
    _mm_storeu_ps(f, _mm256_castps256_ps128(m03));
    _mm_storeu_ps(f.add(4), _mm256_castps256_ps128(m14));
    _mm_storeu_ps(f.add(8), _mm256_castps256_ps128(m25));
    _mm_storeu_ps(f.add(12), _mm256_extractf128_ps::<1>(m03));
    _mm_storeu_ps(f.add(16), _mm256_extractf128_ps::<1>(m14));
    _mm_storeu_ps(f.add(20), _mm256_extractf128_ps::<1>(m25));
}

/// Transposes four 4-lane rows per 128-bit half: on return `r[c]` lane `j` (`j < 4`) is lane
/// `c` of the input `r[j]`'s low half, and lane `4 + j` that of its high half.
#[inline(always)]
unsafe fn transpose4x2(r: &mut [__m256; 4]) {
    let t0 = _mm256_unpacklo_ps(r[0], r[1]); // a0 b0 a1 b1
    let t1 = _mm256_unpackhi_ps(r[0], r[1]); // a2 b2 a3 b3
    let t2 = _mm256_unpacklo_ps(r[2], r[3]); // c0 d0 c1 d1
    let t3 = _mm256_unpackhi_ps(r[2], r[3]); // c2 d2 c3 d3
    r[0] = _mm256_shuffle_ps::<0b01_00_01_00>(t0, t2);
    r[1] = _mm256_shuffle_ps::<0b11_10_11_10>(t0, t2);
    r[2] = _mm256_shuffle_ps::<0b01_00_01_00>(t1, t3);
    r[3] = _mm256_shuffle_ps::<0b11_10_11_10>(t1, t3);
}

/// An 8×8 transpose of eight vertices' blends (vertex `j` in `q[j]`): register `c` of the
/// result holds float `c` of every vertex, lane `j` vertex `j`. A dual quaternion `[r | d]`
/// becomes `[rx, ry, rz, rw, dx, dy, dz, dw]`; two LBS columns `[c0 | c1]` become
/// `[c0x, c0y, c0z, c0w, c1x, c1y, c1z, c1w]`.
#[inline(always)]
unsafe fn transpose8(q: &[__m256; 8]) -> [__m256; 8] {
    // Row j < 4: [r of vertex j | r of vertex j + 4], and the same for d.
    let mut r = [_mm256_setzero_ps(); 4];
    let mut d = [_mm256_setzero_ps(); 4];
    for j in 0..4 {
        r[j] = _mm256_permute2f128_ps::<0x20>(q[j], q[j + 4]);
        d[j] = _mm256_permute2f128_ps::<0x31>(q[j], q[j + 4]);
    }
    transpose4x2(&mut r);
    transpose4x2(&mut d);
    [r[0], r[1], r[2], r[3], d[0], d[1], d[2], d[3]]
}

/// Lane-wise f32 arithmetic on 8 (`__m256`) or 16 (`__m512`) lanes: what the SoA code needs.
trait Lanes: Copy {
    unsafe fn splat(x: f32) -> Self;
    unsafe fn add(self, b: Self) -> Self;
    unsafe fn sub(self, b: Self) -> Self;
    unsafe fn mul(self, b: Self) -> Self;
    /// `self · b + c`, fused.
    unsafe fn mul_add(self, b: Self, c: Self) -> Self;
    /// `self · b − c`, fused.
    unsafe fn mul_sub(self, b: Self, c: Self) -> Self;
    unsafe fn div(self, b: Self) -> Self;
    unsafe fn max(self, b: Self) -> Self;
    unsafe fn sqrt(self) -> Self;
    /// `self` with its sign flipped in the lanes where `d`'s sign bit is set.
    unsafe fn flip_sign(self, d: Self) -> Self;
}

macro_rules! impl_lanes {
    ($t:ty, $set1:ident, $add:ident, $sub:ident, $mul:ident, $fmadd:ident, $fmsub:ident, $div:ident, $max:ident, $sqrt:ident, $flip:ident) => {
        impl Lanes for $t {
            #[inline(always)]
            unsafe fn splat(x: f32) -> Self {
                $set1(x)
            }
            #[inline(always)]
            unsafe fn add(self, b: Self) -> Self {
                $add(self, b)
            }
            #[inline(always)]
            unsafe fn sub(self, b: Self) -> Self {
                $sub(self, b)
            }
            #[inline(always)]
            unsafe fn mul(self, b: Self) -> Self {
                $mul(self, b)
            }
            #[inline(always)]
            unsafe fn mul_add(self, b: Self, c: Self) -> Self {
                $fmadd(self, b, c)
            }
            #[inline(always)]
            unsafe fn mul_sub(self, b: Self, c: Self) -> Self {
                $fmsub(self, b, c)
            }
            #[inline(always)]
            unsafe fn div(self, b: Self) -> Self {
                $div(self, b)
            }
            #[inline(always)]
            unsafe fn max(self, b: Self) -> Self {
                $max(self, b)
            }
            #[inline(always)]
            unsafe fn sqrt(self) -> Self {
                $sqrt(self)
            }
            #[inline(always)]
            unsafe fn flip_sign(self, d: Self) -> Self {
                $flip(self, d)
            }
        }
    };
}
#[inline(always)]
unsafe fn flip_sign8(a: __m256, d: __m256) -> __m256 {
    _mm256_xor_ps(a, _mm256_and_ps(d, _mm256_set1_ps(-0.0)))
}
/// As [`flip_sign8`], in integer operations (float `and`/`xor` on 512 bits need AVX-512DQ).
#[inline(always)]
unsafe fn flip_sign16(a: __m512, d: __m512) -> __m512 {
    let sign = _mm512_and_si512(_mm512_castps_si512(d), _mm512_set1_epi32(i32::MIN));
    _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(a), sign))
}
impl_lanes!(__m256, _mm256_set1_ps, _mm256_add_ps, _mm256_sub_ps, _mm256_mul_ps, _mm256_fmadd_ps, _mm256_fmsub_ps, _mm256_div_ps, _mm256_max_ps, _mm256_sqrt_ps, flip_sign8);
impl_lanes!(__m512, _mm512_set1_ps, _mm512_add_ps, _mm512_sub_ps, _mm512_mul_ps, _mm512_fmadd_ps, _mm512_fmsub_ps, _mm512_div_ps, _mm512_max_ps, _mm512_sqrt_ps, flip_sign16);

/// Three lane-wise vectors: the SoA form of 8 or 16 3-vectors.
#[derive(Clone, Copy)]
struct V3<L> {
    x: L,
    y: L,
    z: L,
}

/// Eight 3-vectors (AVX2).
type V8 = V3<__m256>;
/// Sixteen 3-vectors (AVX-512).
type V16 = V3<__m512>;

impl<L: Lanes> V3<L> {
    #[inline(always)]
    unsafe fn cross(self, b: Self) -> Self {
        V3 { x: self.y.mul_sub(b.z, self.z.mul(b.y)), y: self.z.mul_sub(b.x, self.x.mul(b.z)), z: self.x.mul_sub(b.y, self.y.mul(b.x)) }
    }
    #[inline(always)]
    unsafe fn add(self, b: Self) -> Self {
        V3 { x: self.x.add(b.x), y: self.y.add(b.y), z: self.z.add(b.z) }
    }
    #[inline(always)]
    unsafe fn sub(self, b: Self) -> Self {
        V3 { x: self.x.sub(b.x), y: self.y.sub(b.y), z: self.z.sub(b.z) }
    }
    /// `s · self`.
    #[inline(always)]
    unsafe fn scale(self, s: L) -> Self {
        V3 { x: s.mul(self.x), y: s.mul(self.y), z: s.mul(self.z) }
    }
    /// `s · self + b`.
    #[inline(always)]
    unsafe fn mul_add(self, s: L, b: Self) -> Self {
        V3 { x: s.mul_add(self.x, b.x), y: s.mul_add(self.y, b.y), z: s.mul_add(self.z, b.z) }
    }
    /// `s · self − t · b`.
    #[inline(always)]
    unsafe fn mul_sub(self, s: L, b: Self, t: L) -> Self {
        V3 { x: s.mul_sub(self.x, t.mul(b.x)), y: s.mul_sub(self.y, t.mul(b.y)), z: s.mul_sub(self.z, t.mul(b.z)) }
    }
}

impl V8 {
    #[inline(always)]
    unsafe fn load(p: *const [f32; 3]) -> V8 {
        let (x, y, z) = load_points8(p);
        V3 { x, y, z }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut [f32; 3]) {
        store_points8(p, self.x, self.y, self.z)
    }
}

/// `2 / |q|²` of the four lane-wise components (zero stays finite).
#[inline(always)]
unsafe fn two_over_norm2<L: Lanes>(x: L, y: L, z: L, w: L) -> L {
    let n2 = x.mul_add(x, y.mul_add(y, z.mul_add(z, w.mul(w))));
    L::splat(2.0).div(n2.max(L::splat(1e-30)))
}

/// Rotation of `x` by the unnormalised quaternion `(u, w)` with `s = 2 / |q|²`:
/// `x + s·(u × (u × x) + w (u × x))`.
#[inline(always)]
unsafe fn rotate<L: Lanes>(u: V3<L>, w: L, s: L, x: V3<L>) -> V3<L> {
    let a = u.cross(x);
    a.mul_add(w, u.cross(a)).mul_add(s, x)
}

// ---- sixteen vertices at a time (AVX-512) ----

/// Index vectors of `_mm512_permutex2var_ps` (lanes 0..15 pick from the first table, 16..31
/// from the second), built at compile time.
type Perm = [i32; 16];

/// The two permutations of one stage of [`transpose16`]: the pair `(a, b)` of registers whose
/// index differs in bit `bit` swaps that bit with bit `bit` of the lane index. `lo` keeps the
/// lanes of `a` whose bit is 0 and takes those of `b` into the lanes whose bit is 1; `hi` the
/// other half.
const fn swap_stage(bit: u32) -> [Perm; 2] {
    let step = 1 << bit;
    let (mut lo, mut hi) = ([0; 16], [0; 16]);
    let mut i = 0;
    while i < 16 {
        if i & step == 0 {
            lo[i as usize] = i;
            hi[i as usize] = i + step;
        } else {
            lo[i as usize] = 16 + i - step;
            hi[i as usize] = 16 + i;
        }
        i += 1;
    }
    [lo, hi]
}
static TRANSPOSE16: [[Perm; 2]; 4] = [swap_stage(0), swap_stage(1), swap_stage(2), swap_stage(3)];

/// In-register 16×16 transpose: lane `l` of output `c` is lane `c` of input `l`.
/// Four stages of [`swap_stage`], 64 two-table permutes.
#[inline(always)]
unsafe fn transpose16(mut a: [__m512; 16]) -> [__m512; 16] {
    for (bit, [lo, hi]) in TRANSPOSE16.iter().enumerate() {
        let (lo, hi) = (perm(lo), perm(hi));
        let step = 1 << bit;
        for r in 0..16 {
            if r & step == 0 {
                let (x, y) = (a[r], a[r | step]);
                a[r] = _mm512_permutex2var_ps(x, lo, y);
                a[r | step] = _mm512_permutex2var_ps(x, hi, y);
            }
        }
    }
    a
}

/// The two permutes that gather component `k` of sixteen packed points `[x y z]·16` held in
/// three registers `(a, b, c)`: first from `(a, b)` (flat index `3j + k` when below 32), then
/// that result's lanes kept or replaced from `c`.
const fn gather_component(k: i32) -> [Perm; 2] {
    let (mut ab, mut c) = ([0; 16], [0; 16]);
    let mut j = 0;
    while j < 16 {
        let flat = 3 * j + k;
        if flat < 32 {
            ab[j as usize] = flat;
            c[j as usize] = j;
        } else {
            c[j as usize] = 16 + flat - 32;
        }
        j += 1;
    }
    [ab, c]
}
static LOAD16: [[Perm; 2]; 3] = [gather_component(0), gather_component(1), gather_component(2)];

/// The two permutes that build register `o` (flat floats `16o..16o+16`) of sixteen packed points
/// from `(x, y, z)`: first x or y of each slot from `(x, y)`, then the z slots from `z`.
const fn scatter_register(o: i32) -> [Perm; 2] {
    let (mut xy, mut z) = ([0; 16], [0; 16]);
    let mut t = 0;
    while t < 16 {
        let (j, k) = ((16 * o + t) / 3, (16 * o + t) % 3);
        xy[t as usize] = if k == 1 { 16 + j } else { j };
        z[t as usize] = if k == 2 { 16 + j } else { t };
        t += 1;
    }
    [xy, z]
}
static STORE16: [[Perm; 2]; 3] = [scatter_register(0), scatter_register(1), scatter_register(2)];

#[inline(always)]
unsafe fn perm(p: &Perm) -> __m512i {
    _mm512_loadu_si512(p.as_ptr() as *const _)
}

/// `permute(permute(a, p[0], b), p[1], c)`: lanes picked from `(a, b)`, then kept or taken from `c`.
#[inline(always)]
unsafe fn permute3(a: __m512, b: __m512, c: __m512, p: &[Perm; 2]) -> __m512 {
    _mm512_permutex2var_ps(_mm512_permutex2var_ps(a, perm(&p[0]), b), perm(&p[1]), c)
}

impl V16 {
    /// Sixteen points from `p[0..16]`, exactly 192 bytes read; lane `j` holds point `j`.
    #[inline(always)]
    unsafe fn load(p: *const [f32; 3]) -> V16 {
        let f = p as *const f32;
        let (a, b, c) = (_mm512_loadu_ps(f), _mm512_loadu_ps(f.add(16)), _mm512_loadu_ps(f.add(32)));
        V3 { x: permute3(a, b, c, &LOAD16[0]), y: permute3(a, b, c, &LOAD16[1]), z: permute3(a, b, c, &LOAD16[2]) }
    }
    /// Writes sixteen points (lane `j` is point `j`) to `p[0..16]`, exactly 192 bytes.
    #[inline(always)]
    unsafe fn store(self, p: *mut [f32; 3]) {
        let f = p as *mut f32;
        for (o, [xy, z]) in STORE16.iter().enumerate() {
            _mm512_storeu_ps(f.add(16 * o), permute3(self.x, self.y, self.z, &[*xy, *z]));
        }
    }
}

// ---- LBS ----

/// Blends the K palette matrices of one vertex: `([c0 | c1], [c2 | c3])`.
#[inline(always)]
unsafe fn blend_affine<const K: usize, I: JointIndex>(pal: *const Affine16, idx: *const I, w: *const f32) -> (__m256, __m256) {
    let (mut a01, mut a23) = (_mm256_setzero_ps(), _mm256_setzero_ps());
    for i in 0..K {
        let m = pal.add((*idx.add(i)).index()) as *const f32;
        let wi = splat(w.add(i));
        a01 = _mm256_fmadd_ps(wi, _mm256_load_ps(m), a01);
        a23 = _mm256_fmadd_ps(wi, _mm256_load_ps(m.add(8)), a23);
    }
    (a01, a23)
}

/// The blended affine matrix applied to the point `p = [x, y, z, ?]`.
#[inline(always)]
unsafe fn apply_affine(a01: __m256, a23: __m256, p: __m128) -> __m128 {
    let p8 = _mm256_castps128_ps256(p);
    let xy = _mm256_permutevar8x32_ps(p8, _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1));
    let z1 = _mm256_blend_ps::<0xF0>(_mm256_permutevar8x32_ps(p8, _mm256_set1_epi32(2)), _mm256_set1_ps(1.0));
    let r = _mm256_fmadd_ps(a23, z1, _mm256_mul_ps(a01, xy));
    _mm_add_ps(_mm256_castps256_ps128(r), _mm256_extractf128_ps::<1>(r))
}

/// `sign(det A) · cof(A) n`, normalised, for the upper 3×3 `A` of the blended matrix.
#[inline(always)]
unsafe fn cofactor_normal(a01: __m256, a23: __m256, n: __m128) -> __m128 {
    let (c0, c1, c2) = (_mm256_castps256_ps128(a01), _mm256_extractf128_ps::<1>(a01), _mm256_castps256_ps128(a23));
    let (a, b, c) = (cross(c1, c2), cross(c2, c0), cross(c0, c1));
    let det = dot3(c0, a);
    let r = _mm_fmadd_ps(c, _mm_permute_ps::<0xAA>(n), _mm_fmadd_ps(b, _mm_permute_ps::<0x55>(n), _mm_mul_ps(a, _mm_permute_ps::<0x00>(n))));
    normalize3(_mm_xor_ps(r, _mm_and_ps(det, _mm_set1_ps(-0.0))))
}

/// LBS over one chunk (see the module's safety contract).
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn lbs<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    palette: &[Affine16],
    c: Chunk<'_, I, W>,
) {
    let Chunk { pos, nrm, idx, val, out_p, out_n, .. } = c;
    lbs_body::<K, N, I, W, false>(palette, pos, nrm, idx, val, out_p, out_n)
}

/// LBS over one chunk with AVX-512F, sixteen vertices at a time (see [`lbs_body`]).
#[target_feature(enable = "avx512f,avx2,fma")]
pub(crate) unsafe fn lbs_avx512<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    palette: &[Affine16],
    c: Chunk<'_, I, W>,
) {
    let Chunk { pos, nrm, idx, val, out_p, out_n, .. } = c;
    lbs_body::<K, N, I, W, true>(palette, pos, nrm, idx, val, out_p, out_n)
}

/// The LBS loop; `WIDE` runs sixteen vertices at a time in 512-bit registers (callers enable
/// AVX-512F): each vertex's matrices blended in one register (K fused multiply-adds), the
/// sixteen blends transposed ([`transpose16`]) so the point transform and the cofactor normal
/// run over sixteen lanes. With AVX2, normals are done eight at a time the same way
/// ([`transpose8`]), positions alone one vertex at a time.
#[inline(always)]
unsafe fn lbs_body<const K: usize, const N: bool, I: JointIndex, W: WeightValue, const WIDE: bool>(
    palette: &[Affine16],
    pos: &[[f32; 3]],
    nrm: &[[f32; 3]],
    idx: &[I],
    val: &[W],
    out_p: &mut [[f32; 3]],
    out_n: &mut [[f32; 3]],
) {
    let m = pos.len();
    let (pal, idx, val) = (palette.as_ptr(), idx.as_ptr(), val.as_ptr());
    let mut buf: WeightBuf = [0.0; WEIGHT_BLOCK * 8];
    for v0 in (0..m).step_by(WEIGHT_BLOCK) {
        let v1 = (v0 + WEIGHT_BLOCK).min(m);
        let w = f32_weights::<W, WIDE>(val.add(v0 * K), (v1 - v0) * K, &mut buf);
        let mut v = v0;
        // Sixteen at a time: the point transform and the cofactor normal in SoA form.
        while WIDE && v + 16 <= v1 {
            let a = transpose16(sixteen!(|l| blend16(affine_entries::<K, I>(pal, idx.add((v + l) * K)), w.add((v + l - v0) * K))));
            let (c0, c1, c2, t) = (column16(&a, 0), column16(&a, 1), column16(&a, 2), column16(&a, 3));
            let p = V16::load(pos.as_ptr().add(v));
            c0.mul_add(p.x, c1.mul_add(p.y, c2.mul_add(p.z, t))).store(out_p.as_mut_ptr().add(v));
            if N {
                cofactor_normals(c0, c1, c2, V16::load(nrm.as_ptr().add(v))).store(out_n.as_mut_ptr().add(v));
            }
            v += 16;
        }
        // With normals, eight at a time with AVX2: the blends transposed, the point transform and
        // the cofactor normal in SoA form, as above. (One vertex per register, the normal's
        // cross products and square root cost twice the rest; without normals, the transpose
        // costs more than it saves.)
        while N && v + 8 <= v1 {
            let b = eight!(|l| blend_affine::<K, I>(pal, idx.add((v + l) * K), w.add((v + l - v0) * K)));
            let (c01, c23) = (transpose8(&b.map(|m| m.0)), transpose8(&b.map(|m| m.1)));
            let [c0, c1, c2, t] = columns8(&c01, &c23);
            let p = V8::load(pos.as_ptr().add(v));
            c0.mul_add(p.x, c1.mul_add(p.y, c2.mul_add(p.z, t))).store(out_p.as_mut_ptr().add(v));
            cofactor_normals(c0, c1, c2, V8::load(nrm.as_ptr().add(v))).store(out_n.as_mut_ptr().add(v));
            v += 8;
        }
        // The rest one at a time.
        for v in v..v1 {
            let (a01, a23) = blend_affine::<K, I>(pal, idx.add(v * K), w.add((v - v0) * K));
            store_point(out_p.as_mut_ptr(), v, m, apply_affine(a01, a23, point(pos.as_ptr(), v, m)));
            if N {
                store_point(out_n.as_mut_ptr(), v, m, cofactor_normal(a01, a23, point(nrm.as_ptr(), v, m)));
            }
        }
    }
}

/// LBS positions over one register block ([`super::groups`]): `pos`/`out` its `[16·g]`
/// vertices, `slots`/`values` its groups' repacked data, `offsets` its slots' palette offsets.
///
/// The block's tables hold, for matrix entry (row r, column c), that entry of each slot's
/// matrix (32 lanes in two registers). Per group, influence `i` of the sixteen vertices takes
/// its entry by one two-table permute with the slots as the index, times its weights; the
/// twelve blended entries then give the output rows `x, y, z` with no transpose.
#[target_feature(enable = "avx512f,avx2,fma")]
pub(crate) unsafe fn lbs_register_block<const K: usize, W: WeightValue>(
    palette: &[Affine16],
    offsets: &[i32; SLOTS],
    slots: *const u32,
    values: *const W,
    pos: &[[f32; 3]],
    out: &mut [[f32; 3]],
) {
    let base = palette.as_ptr() as *const f32;
    let (lo, hi) = (_mm512_loadu_si512(offsets.as_ptr() as *const _), _mm512_loadu_si512(offsets.as_ptr().add(16) as *const _));
    // Column-major palette entries: (row r, column c) is float 4c + r of a joint's 16.
    let mut table = [[_mm512_setzero_ps(); 2]; 12];
    for r in 0..3 {
        for c in 0..4 {
            let e = base.add(4 * c + r);
            table[4 * r + c] = [_mm512_i32gather_ps::<4>(lo, e), _mm512_i32gather_ps::<4>(hi, e)];
        }
    }
    let words = K.div_ceil(4);
    for g in 0..pos.len() / GROUP {
        let (s, w) = (slots.add(g * words * GROUP), values.add(g * K * GROUP));
        let mut wv = [_mm512_setzero_ps(); K];
        let mut sv = [_mm512_setzero_si512(); K];
        for i in 0..K {
            wv[i] = weights16::<W>(w.add(i * GROUP));
            // Slot i of each vertex is byte i % 4 of its word i / 4; the permute reads the low
            // five bits of each lane.
            let word = _mm512_loadu_si512(s.add(i / 4 * GROUP) as *const _);
            sv[i] = _mm512_srlv_epi32(word, _mm512_set1_epi32(8 * (i % 4) as i32));
        }
        let p = V16::load(pos.as_ptr().add(g * GROUP));
        let mut o = [_mm512_setzero_ps(); 3];
        for (r, o) in o.iter_mut().enumerate() {
            let mut acc = [_mm512_setzero_ps(); 4];
            for i in 0..K {
                for (c, acc) in acc.iter_mut().enumerate() {
                    let [a, b] = table[4 * r + c];
                    *acc = _mm512_fmadd_ps(wv[i], _mm512_permutex2var_ps(a, sv[i], b), *acc);
                }
            }
            *o = _mm512_fmadd_ps(acc[0], p.x, _mm512_fmadd_ps(acc[1], p.y, _mm512_fmadd_ps(acc[2], p.z, acc[3])));
        }
        V3 { x: o[0], y: o[1], z: o[2] }.store(out.as_mut_ptr().add(g * GROUP));
    }
}

/// Columns 0..3 (rows 0..3) of eight matrices from their transposed halves: `c01` is
/// [`transpose8`] of the `[c0 | c1]` registers, `c23` of the `[c2 | c3]` ones.
#[inline(always)]
fn columns8(c01: &[__m256; 8], c23: &[__m256; 8]) -> [V8; 4] {
    [
        V3 { x: c01[0], y: c01[1], z: c01[2] },
        V3 { x: c01[4], y: c01[5], z: c01[6] },
        V3 { x: c23[0], y: c23[1], z: c23[2] },
        V3 { x: c23[4], y: c23[5], z: c23[6] },
    ]
}

/// [`cofactor_normal`] of 8 or 16 matrices with columns `c0, c1, c2`, applied to the normals `n`.
#[inline(always)]
unsafe fn cofactor_normals<L: Lanes>(c0: V3<L>, c1: V3<L>, c2: V3<L>, n: V3<L>) -> V3<L> {
    let (a, b, c) = (c1.cross(c2), c2.cross(c0), c0.cross(c1));
    let det = c0.x.mul_add(a.x, c0.y.mul_add(a.y, c0.z.mul(a.z)));
    let r = a.mul_add(n.x, b.mul_add(n.y, c.scale(n.z)));
    let len2 = r.x.mul_add(r.x, r.y.mul_add(r.y, r.z.mul(r.z))).max(L::splat(1e-30));
    // 1 / |r| with the sign of det (its sign bit, as `f32::copysign`).
    r.scale(L::splat(1.0).div(len2.sqrt()).flip_sign(det))
}

/// The palette entries of one vertex's K joints.
#[inline(always)]
unsafe fn affine_entries<const K: usize, I: JointIndex>(pal: *const Affine16, idx: *const I) -> [*const f32; K] {
    joint_indices::<K, I>(idx).map(|j| pal.add(j) as *const f32)
}

/// One vertex's K joint indices, read in 8- and 4-byte words (eight u8 indices per load, four
/// u16, two u32) and split with shifts: the blend is bound by loads, and an index load per
/// influence is a third of them. Reads exactly the K indices' bytes.
#[inline(always)]
unsafe fn joint_indices<const K: usize, I: JointIndex>(idx: *const I) -> [usize; K] {
    let size = std::mem::size_of::<I>();
    let (bits, mask) = (8 * size as u32, u64::MAX >> (64 - 8 * size));
    let mut out = [0; K];
    let mut i = 0;
    while (K - i) * size >= 8 {
        let word = (idx.add(i) as *const u64).read_unaligned();
        for b in 0..8 / size {
            out[i + b] = ((word >> (bits * b as u32)) & mask) as usize;
        }
        i += 8 / size;
    }
    if (K - i) * size >= 4 {
        let word = (idx.add(i) as *const u32).read_unaligned() as u64;
        for b in 0..4 / size {
            out[i + b] = ((word >> (bits * b as u32)) & mask) as usize;
        }
        i += 4 / size;
    }
    for (i, o) in out.iter_mut().enumerate().skip(i) {
        *o = (*idx.add(i)).index();
    }
    out
}

/// The weighted sum of K 16-float palette entries (64-byte aligned) in one 512-bit register,
/// K fused multiply-adds: `[c0 | c1 | c2 | c3]` of an LBS matrix, with CoR's rotation in the
/// fourth lanes of a packed entry.
#[inline(always)]
unsafe fn blend16<const K: usize>(e: [*const f32; K], w: *const f32) -> __m512 {
    let mut a = _mm512_mul_ps(_mm512_set1_ps(*w), _mm512_load_ps(e[0]));
    // Indexed, so that the loop is unrolled: an iterator over `e` kept the pointers on the stack.
    for i in 1..K {
        a = _mm512_fmadd_ps(_mm512_set1_ps(*w.add(i)), _mm512_load_ps(e[i]), a);
    }
    a
}

/// Column `c` (rows 0..3) of sixteen matrices transposed by [`transpose16`]: lane `l` of
/// `a[4c + r]` is row `r` of column `c` of matrix `l`.
#[inline(always)]
fn column16(a: &[__m512; 16], c: usize) -> V16 {
    V3 { x: a[4 * c], y: a[4 * c + 1], z: a[4 * c + 2] }
}

// ---- DQS (rigid frames) ----

/// The blended dual quaternion `(r, d)` (not normalised) applied to the point `p`:
/// with `u`, `r_w` the vector and scalar parts of `r` and `s = 2 / |r|²`,
/// `v' = p + s·(u × a + r_w a − d_w u)` where `a = u × p + d_u` — the rotation by `r/|r|` and the
/// translation `2 (r_w d_u − d_w u + u × d_u) / |r|²` folded together (two cross products).
#[inline(always)]
unsafe fn apply_dq(u_yzx: __m128, r: __m128, rw: __m128, dw: __m128, d: __m128, s: __m128, p: __m128) -> __m128 {
    let a = _mm_add_ps(cross_yzx(r, u_yzx, p), d);
    let b = _mm_fmsub_ps(rw, a, _mm_mul_ps(dw, r));
    _mm_fmadd_ps(s, _mm_add_ps(cross_yzx(r, u_yzx, a), b), p)
}

/// `u × b` with `yzx(u)` computed once for several products.
#[inline(always)]
unsafe fn cross_yzx(u: __m128, u_yzx: __m128, b: __m128) -> __m128 {
    yzx(_mm_fmsub_ps(u, yzx(b), _mm_mul_ps(u_yzx, b)))
}

/// The hemisphere-aligned, weighted sum of one vertex's dual quaternions (not normalised);
/// `pal` holds `2J` entries (see [`aligned_offsets`]).
#[inline(always)]
unsafe fn blend_dq<const K: usize, I: JointIndex, const TABLE: bool>(pal: *const Dq8, num_joints: usize, table: &[u32], iv: *const I, wv: *const f32) -> __m256 {
    let off = aligned_offsets::<K, I, TABLE>(iv, table, num_joints, pal as *const f32, 8, std::mem::size_of::<Dq8>());
    let base = pal as *const u8;
    let mut acc = _mm256_mul_ps(splat(wv), _mm256_load_ps(base.add(off[0]) as *const f32));
    for i in 1..K {
        acc = _mm256_fmadd_ps(splat(wv.add(i)), _mm256_load_ps(base.add(off[i]) as *const f32), acc);
    }
    acc
}

/// DQS over one chunk, every joint rigid: `v' = R(r̂) v + t`, `n' = R(r̂) n`. `palette` holds
/// `2J` entries and `table` is as in [`aligned_offsets`]. Eight vertices at a time in SoA form,
/// the last `m mod 8` one by one.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn dqs<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    palette: &[Dq8],
    table: &[u32],
    c: Chunk<'_, I, W>,
) {
    let Chunk { pos, nrm, idx, val, out_p, out_n, .. } = c;
    if table.is_empty() {
        dqs_body::<K, N, I, W, false>(palette, table, pos, nrm, idx, val, out_p, out_n)
    } else {
        dqs_body::<K, N, I, W, true>(palette, table, pos, nrm, idx, val, out_p, out_n)
    }
}

/// The DQS loop; `TABLE` says whether `table` is there (the choice made once per chunk, so
/// that the unrolled blends have no branches).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn dqs_body<const K: usize, const N: bool, I: JointIndex, W: WeightValue, const TABLE: bool>(
    palette: &[Dq8],
    table: &[u32],
    pos: &[[f32; 3]],
    nrm: &[[f32; 3]],
    idx: &[I],
    val: &[W],
    out_p: &mut [[f32; 3]],
    out_n: &mut [[f32; 3]],
) {
    let m = pos.len();
    let j = palette.len() / 2;
    let (pal, idx, val) = (palette.as_ptr(), idx.as_ptr(), val.as_ptr());
    let mut buf: WeightBuf = [0.0; WEIGHT_BLOCK * 8];
    for v0 in (0..m).step_by(WEIGHT_BLOCK) {
        let v1 = (v0 + WEIGHT_BLOCK).min(m);
        let w = f32_weights::<W, false>(val.add(v0 * K), (v1 - v0) * K, &mut buf);
        let mut v = v0;
        while v + 8 <= v1 {
            let q = eight!(|l| blend_dq::<K, I, TABLE>(pal, j, table, idx.add((v + l) * K), w.add((v + l - v0) * K)));
            let [rx, ry, rz, rw, dx, dy, dz, dw] = transpose8(&q);
            let s = two_over_norm2(rx, ry, rz, rw);
            let u = V8 { x: rx, y: ry, z: rz };
            // v' = p + s·(u × a + r_w a − d_w u), a = u × p + d_u (as in `apply_dq`).
            let p = V8::load(pos.as_ptr().add(v));
            let a = u.cross(p).add(V8 { x: dx, y: dy, z: dz });
            u.cross(a).add(a.mul_sub(rw, u, dw)).mul_add(s, p).store(out_p.as_mut_ptr().add(v));
            if N {
                rotate(u, rw, s, V8::load(nrm.as_ptr().add(v))).store(out_n.as_mut_ptr().add(v));
            }
            v += 8;
        }
        for v in v..v1 {
            let acc = blend_dq::<K, I, TABLE>(pal, j, table, idx.add(v * K), w.add((v - v0) * K));
            let (r, d) = (_mm256_castps256_ps128(acc), _mm256_extractf128_ps::<1>(acc));
            let ws = _mm256_permute_ps::<0xFF>(acc);
            let (rw, dw) = (_mm256_castps256_ps128(ws), _mm256_extractf128_ps::<1>(ws));
            let s = _mm_div_ps(_mm_set1_ps(2.0), _mm_max_ps(dot4(r, r), _mm_set1_ps(1e-30)));
            let u_yzx = yzx(r);
            store_point(out_p.as_mut_ptr(), v, m, apply_dq(u_yzx, r, rw, dw, d, s, point(pos.as_ptr(), v, m)));
            if N {
                // The rotation alone: p + s·(u × (u × p) + r_w (u × p)).
                let n = point(nrm.as_ptr(), v, m);
                let a = cross_yzx(r, u_yzx, n);
                store_point(out_n.as_mut_ptr(), v, m, _mm_fmadd_ps(s, _mm_fmadd_ps(rw, a, cross_yzx(r, u_yzx, a)), n));
            }
        }
    }
}

// ---- DQS with scale or shear ----

/// DQS over one chunk where some joint scales or shears (the "preserve volume" split of
/// [`super::dqs`]): `v' = DQ(S̄ v)`, `n' = R(r̂) · normalize(cof(S̄) n)`, with `S̄ = Σ wᵢ Sᵢ`
/// from `stretch` `[J]` and the dual quaternions from `palette` `[2J]`, hemisphere-aligned as in
/// [`dqs`]. Eight vertices at a time (the blended stretches transposed like the dual
/// quaternions, so `S̄ v` and the cofactor normal run in SoA form), the last `m mod 8` one by one.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn dqs_stretch<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    palette: &[Dq8],
    table: &[u32],
    stretch: &[Stretch12],
    c: Chunk<'_, I, W>,
) {
    let Chunk { pos, nrm, idx, val, out_p, out_n, .. } = c;
    if table.is_empty() {
        dqs_stretch_body::<K, N, I, W, false>(palette, table, stretch, pos, nrm, idx, val, out_p, out_n)
    } else {
        dqs_stretch_body::<K, N, I, W, true>(palette, table, stretch, pos, nrm, idx, val, out_p, out_n)
    }
}

/// One vertex's blended stretch `S̄` (column-major, 12 lanes of which 9 are used): lanes 0..8
/// and 8..12.
#[inline(always)]
unsafe fn blend_stretch<const K: usize, I: JointIndex>(st: *const Stretch12, idx: *const I, w: *const f32) -> (__m256, __m128) {
    let (mut lo, mut hi) = (_mm256_setzero_ps(), _mm_setzero_ps());
    for i in 0..K {
        let s = st.add((*idx.add(i)).index()) as *const f32;
        let wi = splat(w.add(i));
        lo = _mm256_fmadd_ps(wi, _mm256_loadu_ps(s), lo);
        hi = _mm_fmadd_ps(_mm256_castps256_ps128(wi), _mm_load_ps(s.add(8)), hi);
    }
    (lo, hi)
}

/// Lane 0 of each of eight registers, in one.
#[inline(always)]
unsafe fn first_lanes8(h: &[__m128; 8]) -> __m256 {
    let four = |a, b, c, d| _mm_movelh_ps(_mm_unpacklo_ps(a, b), _mm_unpacklo_ps(c, d));
    _mm256_set_m128(four(h[4], h[5], h[6], h[7]), four(h[0], h[1], h[2], h[3]))
}

/// The DQS-with-stretch loop; `TABLE` as in [`dqs_body`].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn dqs_stretch_body<const K: usize, const N: bool, I: JointIndex, W: WeightValue, const TABLE: bool>(
    palette: &[Dq8],
    table: &[u32],
    stretch: &[Stretch12],
    pos: &[[f32; 3]],
    nrm: &[[f32; 3]],
    idx: &[I],
    val: &[W],
    out_p: &mut [[f32; 3]],
    out_n: &mut [[f32; 3]],
) {
    let m = pos.len();
    let j = palette.len() / 2;
    let (pal, st, idx, val) = (palette.as_ptr(), stretch.as_ptr(), idx.as_ptr(), val.as_ptr());
    let mut buf: WeightBuf = [0.0; WEIGHT_BLOCK * 8];
    for v0 in (0..m).step_by(WEIGHT_BLOCK) {
        let v1 = (v0 + WEIGHT_BLOCK).min(m);
        let w = f32_weights::<W, false>(val.add(v0 * K), (v1 - v0) * K, &mut buf);
        let mut v = v0;
        while v + 8 <= v1 {
            let q = eight!(|l| blend_dq::<K, I, TABLE>(pal, j, table, idx.add((v + l) * K), w.add((v + l - v0) * K)));
            let sb = eight!(|l| blend_stretch::<K, I>(st, idx.add((v + l) * K), w.add((v + l - v0) * K)));
            let [rx, ry, rz, rw, dx, dy, dz, dw] = transpose8(&q);
            let [s0, s1, s2, s3, s4, s5, s6, s7] = transpose8(&sb.map(|s| s.0));
            let s8 = first_lanes8(&sb.map(|s| s.1));
            let (c0, c1, c2) = (V8 { x: s0, y: s1, z: s2 }, V8 { x: s3, y: s4, z: s5 }, V8 { x: s6, y: s7, z: s8 });
            let s = two_over_norm2(rx, ry, rz, rw);
            let u = V8 { x: rx, y: ry, z: rz };
            let p = V8::load(pos.as_ptr().add(v));
            let p = c0.mul_add(p.x, c1.mul_add(p.y, c2.scale(p.z)));
            // The rigid part on the stretched point, as in `dqs_body`.
            let a = u.cross(p).add(V8 { x: dx, y: dy, z: dz });
            u.cross(a).add(a.mul_sub(rw, u, dw)).mul_add(s, p).store(out_p.as_mut_ptr().add(v));
            if N {
                rotate(u, rw, s, cofactor_normals(c0, c1, c2, V8::load(nrm.as_ptr().add(v)))).store(out_n.as_mut_ptr().add(v));
            }
            v += 8;
        }
        for v in v..v1 {
            let acc = blend_dq::<K, I, TABLE>(pal, j, table, idx.add(v * K), w.add((v - v0) * K));
            let (lo, hi) = blend_stretch::<K, I>(st, idx.add(v * K), w.add((v - v0) * K));
            // The columns of S̄ (lane 3 unused) as `[c0 | c1]`, `[c2 | 0]`: a matrix with no
            // translation for `apply_affine` and `cofactor_normal`.
            let (c0, upper) = (_mm256_castps256_ps128(lo), _mm256_extractf128_ps::<1>(lo));
            let c1 = _mm_castsi128_ps(_mm_alignr_epi8::<12>(_mm_castps_si128(upper), _mm_castps_si128(c0)));
            let c2 = _mm_shuffle_ps::<0b00_00_11_10>(upper, hi);
            let (a01, a23) = (_mm256_set_m128(c1, c0), _mm256_set_m128(_mm_setzero_ps(), c2));
            let p = apply_affine(a01, a23, point(pos.as_ptr(), v, m));
            let (r, d) = (_mm256_castps256_ps128(acc), _mm256_extractf128_ps::<1>(acc));
            let ws = _mm256_permute_ps::<0xFF>(acc);
            let (rw, dw) = (_mm256_castps256_ps128(ws), _mm256_extractf128_ps::<1>(ws));
            let s = _mm_div_ps(_mm_set1_ps(2.0), _mm_max_ps(dot4(r, r), _mm_set1_ps(1e-30)));
            let u_yzx = yzx(r);
            store_point(out_p.as_mut_ptr(), v, m, apply_dq(u_yzx, r, rw, dw, d, s, p));
            if N {
                let n = cofactor_normal(a01, a23, point(nrm.as_ptr(), v, m));
                let a = cross_yzx(r, u_yzx, n);
                store_point(out_n.as_mut_ptr(), v, m, _mm_fmadd_ps(s, _mm_fmadd_ps(rw, a, cross_yzx(r, u_yzx, a)), n));
            }
        }
    }
}

// ---- CoR ----

/// One vertex's blend of its packed palette entries (see [`cor`]), hemisphere-aligned:
/// `([c0 | c1], [c2 | c3])` of the blended LBS matrix, with the blended rotation (not
/// normalised) in the columns' fourth lanes.
#[inline(always)]
unsafe fn blend_cor<const K: usize, I: JointIndex, const TABLE: bool>(
    packed: *const Affine16,
    quats: *const Q4,
    num_joints: usize,
    table: &[u32],
    iv: *const I,
    wv: *const f32,
) -> (__m256, __m256) {
    let e = cor_entries::<K, I, TABLE>(packed, quats, num_joints, table, iv);
    let (mut a01, mut a23) = (_mm256_setzero_ps(), _mm256_setzero_ps());
    for (i, &e) in e.iter().enumerate() {
        let w = splat(wv.add(i));
        a01 = _mm256_fmadd_ps(w, _mm256_load_ps(e), a01);
        a23 = _mm256_fmadd_ps(w, _mm256_load_ps(e.add(8)), a23);
    }
    (a01, a23)
}

/// A [`blend_cor`] split into the rotation `q` and the centre of rotation `c` moved by the
/// blended matrix (lane 3 is not meaningful).
#[inline(always)]
unsafe fn rotation_and_moved_centre((a01, a23): (__m256, __m256), c: __m128) -> (__m128, __m128) {
    // The rotation is in the columns' fourth lanes: [c0.w, c1.w, c2.w, c3.w].
    let ws = _mm256_shuffle_ps::<0xFF>(a01, a23);
    let q = _mm_blend_ps::<0b1010>(_mm256_castps256_ps128(ws), _mm256_extractf128_ps::<1>(ws));
    (q, apply_affine(a01, a23, c))
}

/// The packed palette entry of each of one vertex's K influences, each in the hemisphere of its
/// first rotation (see [`cor`]).
#[inline(always)]
unsafe fn cor_entries<const K: usize, I: JointIndex, const TABLE: bool>(packed: *const Affine16, quats: *const Q4, num_joints: usize, table: &[u32], iv: *const I) -> [*const f32; K] {
    let off = aligned_offsets::<K, I, TABLE>(iv, table, num_joints, quats as *const f32, 4, std::mem::size_of::<Affine16>());
    off.map(|o| (packed as *const u8).add(o) as *const f32)
}

/// CoR over one chunk: `v' = R(q̂)(v − c) + (Σ wᵢ Eᵢ) c`, `n' = R(q̂) n`; `centres` `[m]`.
///
/// `packed` holds `2J` entries, each joint's LBS matrix (column-major) with its rotation
/// quaternion in the columns' fourth lanes (which an affine matrix spends on `0 0 0 1`), as is
/// and with the quaternion negated; so one blend of 16 lanes gives both the blended matrix and
/// the blended rotation. `quats` `[J]` and `table` are as in [`aligned_offsets`]. Eight vertices
/// at a time in SoA form for the rotation, the last `m mod 8` one by one.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn cor<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    packed: &[Affine16],
    quats: &[Q4],
    table: &[u32],
    centres: &[[f32; 3]],
    c: Chunk<'_, I, W>,
) {
    let Chunk { pos, nrm, idx, val, out_p, out_n, .. } = c;
    if table.is_empty() {
        cor_body::<K, N, I, W, false, false>(packed, quats, table, centres, pos, nrm, idx, val, out_p, out_n)
    } else {
        cor_body::<K, N, I, W, false, true>(packed, quats, table, centres, pos, nrm, idx, val, out_p, out_n)
    }
}

/// [`cor`] with AVX-512F, sixteen vertices at a time: each vertex's packed entries are blended
/// in one 512-bit register (K fused multiply-adds), the sixteen blends are transposed in
/// registers ([`transpose16`]) into one register per matrix element and rotation component,
/// and the centre transform, the normalisation and the rotation run over sixteen lanes.
#[target_feature(enable = "avx512f,avx2,fma")]
pub(crate) unsafe fn cor_avx512<const K: usize, const N: bool, I: JointIndex, W: WeightValue>(
    packed: &[Affine16],
    quats: &[Q4],
    table: &[u32],
    centres: &[[f32; 3]],
    c: Chunk<'_, I, W>,
) {
    let Chunk { pos, nrm, idx, val, out_p, out_n, .. } = c;
    if table.is_empty() {
        cor_body::<K, N, I, W, true, false>(packed, quats, table, centres, pos, nrm, idx, val, out_p, out_n)
    } else {
        cor_body::<K, N, I, W, true, true>(packed, quats, table, centres, pos, nrm, idx, val, out_p, out_n)
    }
}

/// The CoR loop; `WIDE` runs sixteen vertices at a time in 512-bit registers (callers enable
/// AVX-512F), else eight in 256-bit ones. `TABLE` says whether `table` is there (as in
/// [`dqs_body`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn cor_body<const K: usize, const N: bool, I: JointIndex, W: WeightValue, const WIDE: bool, const TABLE: bool>(
    packed: &[Affine16],
    quats: &[Q4],
    table: &[u32],
    centres: &[[f32; 3]],
    pos: &[[f32; 3]],
    nrm: &[[f32; 3]],
    idx: &[I],
    val: &[W],
    out_p: &mut [[f32; 3]],
    out_n: &mut [[f32; 3]],
) {
    let m = pos.len();
    let j = quats.len();
    let (pp, qp, idx, val, cp) = (packed.as_ptr(), quats.as_ptr(), idx.as_ptr(), val.as_ptr(), centres.as_ptr());
    let mut buf: WeightBuf = [0.0; WEIGHT_BLOCK * 8];
    for v0 in (0..m).step_by(WEIGHT_BLOCK) {
        let v1 = (v0 + WEIGHT_BLOCK).min(m);
        let w = f32_weights::<W, WIDE>(val.add(v0 * K), (v1 - v0) * K, &mut buf);
        let mut v = v0;
        while WIDE && v + 16 <= v1 {
            let a = transpose16(sixteen!(|l| blend16(cor_entries::<K, I, TABLE>(pp, qp, j, table, idx.add((v + l) * K)), w.add((v + l - v0) * K))));
            // Rows 3 (a[3], a[7], a[11], a[15]) are the rotation.
            let c = V16::load(cp.add(v));
            let moved = column16(&a, 0).mul_add(c.x, column16(&a, 1).mul_add(c.y, column16(&a, 2).mul_add(c.z, column16(&a, 3))));
            let (u, qw) = (V16 { x: a[3], y: a[7], z: a[11] }, a[15]);
            let s = two_over_norm2(u.x, u.y, u.z, qw);
            rotate(u, qw, s, V16::load(pos.as_ptr().add(v)).sub(c)).add(moved).store(out_p.as_mut_ptr().add(v));
            if N {
                rotate(u, qw, s, V16::load(nrm.as_ptr().add(v))).store(out_n.as_mut_ptr().add(v));
            }
            v += 16;
        }
        while v + 8 <= v1 {
            let b = eight!(|l| blend_cor::<K, I, TABLE>(pp, qp, j, table, idx.add((v + l) * K), w.add((v + l - v0) * K)));
            // [c0x, c0y, c0z, qx, c1x, c1y, c1z, qy] and [c2x, c2y, c2z, qz, tx, ty, tz, qw],
            // lane l of each register vertex v + l.
            let (c01, c23) = (transpose8(&b.map(|m| m.0)), transpose8(&b.map(|m| m.1)));
            let [c0, c1, c2, t] = columns8(&c01, &c23);
            let (u, qw) = (V8 { x: c01[3], y: c01[7], z: c23[3] }, c23[7]);
            let s = two_over_norm2(u.x, u.y, u.z, qw);
            let c = V8::load(cp.add(v));
            let moved = c0.mul_add(c.x, c1.mul_add(c.y, c2.mul_add(c.z, t)));
            rotate(u, qw, s, V8::load(pos.as_ptr().add(v)).sub(c)).add(moved).store(out_p.as_mut_ptr().add(v));
            if N {
                rotate(u, qw, s, V8::load(nrm.as_ptr().add(v))).store(out_n.as_mut_ptr().add(v));
            }
            v += 8;
        }
        for v in v..v1 {
            let c = point(cp, v, m);
            let (q, moved) = rotation_and_moved_centre(blend_cor::<K, I, TABLE>(pp, qp, j, table, idx.add(v * K), w.add((v - v0) * K)), c);
            let s = _mm_div_ps(_mm_set1_ps(2.0), _mm_max_ps(dot4(q, q), _mm_set1_ps(1e-30)));
            let (qw, q_yzx) = (_mm_permute_ps::<0xFF>(q), yzx(q));
            // Rotation of x by q/|q|: x + s·(u × (u × x) + q_w (u × x)).
            let rotate = |x: __m128| {
                let a = cross_yzx(q, q_yzx, x);
                _mm_fmadd_ps(s, _mm_fmadd_ps(qw, a, cross_yzx(q, q_yzx, a)), x)
            };
            store_point(out_p.as_mut_ptr(), v, m, _mm_add_ps(rotate(_mm_sub_ps(point(pos.as_ptr(), v, m), c)), moved));
            if N {
                store_point(out_n.as_mut_ptr(), v, m, rotate(point(nrm.as_ptr(), v, m)));
            }
        }
    }
}
