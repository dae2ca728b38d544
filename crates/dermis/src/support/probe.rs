//! A memory-bandwidth probe (STREAM-style copy and triad), so that skinning throughput can be
//! read as a fraction of what the machine can move, measured in the same process.
//!
//! Byte accounting follows STREAM: copy `a[i] = b[i]` moves 8 bytes per f32 element (one read,
//! one write), triad `a[i] = b[i] + s·c[i]` moves 12 (two reads, one write); write-allocate
//! traffic is not counted. Runs on the current rayon pool (install a pool to pick the threads).

use rayon::prelude::*;
use std::time::Instant;

/// Median GB/s (10⁹ bytes per second) of the copy and triad kernels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bandwidth {
    /// `a = b`.
    pub copy_gbps: f64,
    /// `a = b + s·c`.
    pub triad_gbps: f64,
}

const CHUNK: usize = 1 << 16;

/// Measures copy and triad over three arrays of `len` f32 each, `repeats` times (median).
/// `len` should exceed the last-level cache several times (e.g. 32 Mi elements = 128 MiB).
pub fn measure(len: usize, repeats: usize) -> Bandwidth {
    let mut a = vec![0.0f32; len];
    let b: Vec<f32> = (0..len).map(|i| i as f32).collect();
    let c = vec![1.5f32; len];
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (mut copies, mut triads) = (Vec::new(), Vec::new());
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        copy(&mut a, &b);
        copies.push(8.0 * len as f64 / t.elapsed().as_secs_f64() / 1e9);
        let t = Instant::now();
        triad(&mut a, &b, &c);
        triads.push(12.0 * len as f64 / t.elapsed().as_secs_f64() / 1e9);
    }
    std::hint::black_box(&a);
    Bandwidth { copy_gbps: median(copies), triad_gbps: median(triads) }
}

/// STREAM copy `a = b` (8 bytes per element), on the current rayon pool.
pub fn copy(a: &mut [f32], b: &[f32]) {
    a.par_chunks_mut(CHUNK).zip(b.par_chunks(CHUNK)).for_each(|(a, b)| a.copy_from_slice(b));
}

/// STREAM triad `a = b + 3·c` (12 bytes per element), on the current rayon pool.
pub fn triad(a: &mut [f32], b: &[f32], c: &[f32]) {
    a.par_chunks_mut(CHUNK).zip(b.par_chunks(CHUNK).zip(c.par_chunks(CHUNK))).for_each(|(a, (b, c))| {
        for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
            *a = b + 3.0 * c;
        }
    });
}

/// Bytes one skinned vertex moves: rest position in (12), skinned position out (12), the
/// weights (`weight_bytes`), and 24 more with normals (in and out). The palette is per frame
/// and cache-resident, so it is not counted.
pub fn bytes_per_vertex(weight_bytes: usize, normals: bool) -> usize {
    24 + weight_bytes + if normals { 24 } else { 0 }
}
