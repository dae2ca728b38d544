//! Weight layouts the kernels read: the standard [`Weights`] (f32 weight per slot, its u32
//! joint indices read as the skinner's u16 copy) and a compact quantised layout
//! ([`CompactWeights`]) that moves fewer bytes per vertex.
//!
//! Bytes read per vertex for the weights, `K` influences:
//!
//! | layout | index | weight | bytes/vertex (K = 4) |
//! |---|---|---|---|
//! | [`Weights`] | u16 (the skinner's copy) | f32 | 24 |
//! | [`CompactWeights::U16`] | u16 | u16 (unorm, 1/65535) | 16 |
//! | [`CompactWeights::U8`] | u8 (≤ 256 joints) | u8 (unorm, 1/255) | 8 |
//!
//! Quantisation keeps each vertex's weights summing to exactly 1 in integer units
//! (largest-remainder rounding), so LBS stays affine-invariant.

use crate::error::{Error, Result};
use crate::mesh::Weights;

/// A joint-index type a kernel can read (u8, u16, u32).
pub trait JointIndex: Copy + Send + Sync + 'static {
    /// The index as `usize`.
    fn index(self) -> usize;
}

/// A weight type a kernel can read: f32 as is, or an unsigned normalised integer.
pub trait WeightValue: Copy + Send + Sync + 'static {
    /// The weight as f32.
    fn weight(self) -> f32;
}

impl JointIndex for u8 {
    #[inline(always)]
    fn index(self) -> usize {
        self as usize
    }
}
impl JointIndex for u16 {
    #[inline(always)]
    fn index(self) -> usize {
        self as usize
    }
}
impl JointIndex for u32 {
    #[inline(always)]
    fn index(self) -> usize {
        self as usize
    }
}
impl WeightValue for f32 {
    #[inline(always)]
    fn weight(self) -> f32 {
        self
    }
}
impl WeightValue for u8 {
    #[inline(always)]
    fn weight(self) -> f32 {
        self as f32 * (1.0 / 255.0)
    }
}
impl WeightValue for u16 {
    #[inline(always)]
    fn weight(self) -> f32 {
        self as f32 * (1.0 / 65535.0)
    }
}

/// A borrowed fixed-K weight table: `indices[v*k + i]`, `values[v*k + i]`.
#[derive(Debug, Clone, Copy)]
pub struct WeightTable<'a, I, W> {
    /// Influences per vertex.
    pub k: usize,
    /// Joint indices `[n·k]`.
    pub indices: &'a [I],
    /// Weights `[n·k]`.
    pub values: &'a [W],
}

impl<I: JointIndex, W: WeightValue> WeightTable<'_, I, W> {
    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.values.len() / self.k
    }

    /// Joint and weight of slot `i` of vertex `v`.
    pub fn get(&self, v: usize, i: usize) -> (usize, f32) {
        (self.indices[v * self.k + i].index(), self.values[v * self.k + i].weight())
    }
}

/// Quantised weights: `u8` or `u16` joint indices and unsigned-normalised weights.
#[derive(Debug, Clone, PartialEq)]
pub enum CompactWeights {
    /// u8 indices (at most 256 joints) and u8 weights (steps of 1/255).
    U8 {
        /// Influences per vertex.
        k: usize,
        /// Joint indices `[n·k]`.
        indices: Vec<u8>,
        /// Weights `[n·k]`, `w = q / 255`.
        values: Vec<u8>,
    },
    /// u16 indices (at most 65536 joints) and u16 weights (steps of 1/65535).
    U16 {
        /// Influences per vertex.
        k: usize,
        /// Joint indices `[n·k]`.
        indices: Vec<u16>,
        /// Weights `[n·k]`, `w = q / 65535`.
        values: Vec<u16>,
    },
}

/// Which compact layout to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    /// u8 indices and weights.
    U8,
    /// u16 indices and weights.
    U16,
}

/// Largest-remainder quantisation of one vertex's weights to integers summing to `max`.
fn quantize_vertex(values: &[f32], max: u32, out: &mut [u32]) {
    let sum: f64 = values.iter().map(|&w| w as f64).sum();
    let mut rem = Vec::with_capacity(values.len());
    let mut total = 0u32;
    for (i, &w) in values.iter().enumerate() {
        let exact = if sum > 0.0 { w as f64 / sum * max as f64 } else { 0.0 };
        let q = exact.floor() as u32;
        out[i] = q;
        total += q;
        rem.push((exact - q as f64, i));
    }
    // Hand the missing units to the largest remainders (ties: earlier slot first).
    rem.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    for &(_, i) in rem.iter().take(max.saturating_sub(total) as usize) {
        out[i] += 1;
    }
}

impl CompactWeights {
    /// Quantises standard weights. Each vertex's weights are normalised to sum to one.
    ///
    /// # Errors
    /// [`Error::Invalid`] when a joint index does not fit the chosen index type, or when
    /// `weights` breaks its own contract.
    pub fn quantize(weights: &Weights, precision: Precision) -> Result<Self> {
        weights.validate(u32::MAX as usize)?;
        let (max_joint, max_q) = match precision {
            Precision::U8 => (u8::MAX as u32, u8::MAX as u32),
            Precision::U16 => (u16::MAX as u32, u16::MAX as u32),
        };
        if let Some(pos) = weights.indices.iter().position(|&j| j > max_joint) {
            return Err(Error::invalid(
                format!("weights.indices[{}, {}]", pos / weights.k, pos % weights.k),
                format!("joint {} does not fit the {:?} compact layout (at most {} joints)", weights.indices[pos], precision, max_joint + 1),
            ));
        }
        let k = weights.k;
        let mut q = vec![0u32; weights.values.len()];
        for (vals, out) in weights.values.chunks_exact(k).zip(q.chunks_exact_mut(k)) {
            quantize_vertex(vals, max_q, out);
        }
        Ok(match precision {
            Precision::U8 => CompactWeights::U8 {
                k,
                indices: weights.indices.iter().map(|&j| j as u8).collect(),
                values: q.iter().map(|&x| x as u8).collect(),
            },
            Precision::U16 => CompactWeights::U16 {
                k,
                indices: weights.indices.iter().map(|&j| j as u16).collect(),
                values: q.iter().map(|&x| x as u16).collect(),
            },
        })
    }

    /// Influences per vertex.
    pub fn k(&self) -> usize {
        match self {
            CompactWeights::U8 { k, .. } | CompactWeights::U16 { k, .. } => *k,
        }
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        match self {
            CompactWeights::U8 { k, values, .. } => values.len() / k,
            CompactWeights::U16 { k, values, .. } => values.len() / k,
        }
    }

    /// Back to standard weights (for precomputations and tests).
    pub fn dequantize(&self) -> Weights {
        match self {
            CompactWeights::U8 { k, indices, values } => Weights {
                k: *k,
                indices: indices.iter().map(|&j| j as u32).collect(),
                values: values.iter().map(|&q| q.weight()).collect(),
            },
            CompactWeights::U16 { k, indices, values } => Weights {
                k: *k,
                indices: indices.iter().map(|&j| j as u32).collect(),
                values: values.iter().map(|&q| q.weight()).collect(),
            },
        }
    }

    /// Bytes of weight data per vertex.
    pub fn bytes_per_vertex(&self) -> usize {
        match self {
            CompactWeights::U8 { k, .. } => 2 * k,
            CompactWeights::U16 { k, .. } => 4 * k,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantised_weights_sum_to_one_exactly() {
        let w = Weights::new(3, vec![0, 1, 2, 3, 4, 0], vec![0.3333, 0.3333, 0.3334, 0.9, 0.1, 0.0], 5).unwrap();
        for p in [Precision::U8, Precision::U16] {
            let c = CompactWeights::quantize(&w, p).unwrap();
            match &c {
                CompactWeights::U8 { values, .. } => {
                    assert_eq!(values.chunks(3).map(|v| v.iter().map(|&x| x as u32).sum::<u32>()).collect::<Vec<_>>(), vec![255, 255])
                }
                CompactWeights::U16 { values, .. } => {
                    assert_eq!(values.chunks(3).map(|v| v.iter().map(|&x| x as u32).sum::<u32>()).collect::<Vec<_>>(), vec![65535, 65535])
                }
            }
            let back = c.dequantize();
            for (a, b) in back.values.iter().zip(&w.values) {
                assert!((a - b).abs() <= 1.0 / 255.0, "{a} vs {b}");
            }
            assert_eq!(back.indices, w.indices);
            assert_eq!(c.num_vertices(), 2);
        }
    }

    #[test]
    fn u8_refuses_large_joint_indices() {
        let w = Weights::new(1, vec![300], vec![1.0], 400).unwrap();
        let err = CompactWeights::quantize(&w, Precision::U8).unwrap_err().to_string();
        assert!(err.contains("weights.indices[0, 0]"), "{err}");
        assert!(CompactWeights::quantize(&w, Precision::U16).is_ok());
    }
}
