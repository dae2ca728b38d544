//! The plain skin-weight data type: per vertex, a fixed number `k` of (joint, weight)
//! influences. It sits at the bottom layer because characters store painted weights and
//! every stage above (weight methods, skinning, metrics) reads it; the methods that compute
//! weights live in [`crate::weights`].

use crate::error::{Error, Result};

/// Sparse skin weights with a fixed number `k` of influences per vertex.
///
/// `indices[v*k + i]` is the joint of the `i`-th influence of vertex `v`, `values[v*k + i]` its
/// weight. Unused slots hold joint 0 with weight 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    /// Influences per vertex, 1..=8.
    pub k: usize,
    /// Joint indices `[n·k]`.
    pub indices: Vec<u32>,
    /// Weights `[n·k]`.
    pub values: Vec<f32>,
}

/// The largest number of influences per vertex dermis supports.
pub const MAX_INFLUENCES: usize = 8;

impl Weights {
    /// Fixed-K weights from per-vertex lists of `(joint, weight)` (as a file's skin stores
    /// them): a joint listed twice is summed, the largest [`MAX_INFLUENCES`] are kept in
    /// decreasing order (ties by joint), each row normalised to sum 1; `k` is the longest row.
    /// Every row must have a positive sum; the result is checked as [`Weights::new`] checks.
    pub fn from_influences(mut lists: Vec<Vec<(u32, f32)>>, num_joints: usize) -> Result<Self> {
        for list in &mut lists {
            list.sort_by_key(|p| p.0);
            list.dedup_by(|b, a| {
                if a.0 == b.0 {
                    a.1 += b.1;
                    true
                } else {
                    false
                }
            });
            list.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            list.truncate(MAX_INFLUENCES);
        }
        let k = lists.iter().map(Vec::len).max().unwrap_or(1).max(1);
        let mut indices = vec![0u32; lists.len() * k];
        let mut values = vec![0f32; lists.len() * k];
        for (v, list) in lists.iter().enumerate() {
            let sum: f32 = list.iter().map(|p| p.1).sum();
            if !(sum > 0.0 && sum.is_finite()) {
                return Err(Error::invalid(format!("weights[{v}]"), format!("the influences sum to {sum}")));
            }
            for (s, &(j, w)) in list.iter().enumerate() {
                indices[v * k + s] = j;
                values[v * k + s] = w / sum;
            }
        }
        Weights::new(k, indices, values, num_joints)
    }

    /// Builds weights, checking shapes, that every value is finite and non-negative and that
    /// every index is below `num_joints`.
    pub fn new(k: usize, indices: Vec<u32>, values: Vec<f32>, num_joints: usize) -> Result<Self> {
        let w = Weights { k, indices, values };
        w.validate(num_joints)?;
        Ok(w)
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.values.len().checked_div(self.k).unwrap_or(0)
    }

    /// Checks the contract documented on the type.
    pub fn validate(&self, num_joints: usize) -> Result<()> {
        if self.k == 0 || self.k > MAX_INFLUENCES {
            return Err(Error::invalid("weights", format!("k = {} influences per vertex; dermis supports 1 to {MAX_INFLUENCES}", self.k)));
        }
        if self.indices.len() != self.values.len() || !self.values.len().is_multiple_of(self.k) {
            return Err(Error::invalid(
                "weights",
                format!("{} indices and {} values do not form [n, {}] arrays", self.indices.len(), self.values.len(), self.k),
            ));
        }
        for (i, (&j, &w)) in self.indices.iter().zip(&self.values).enumerate() {
            let (v, slot) = (i / self.k, i % self.k);
            if !w.is_finite() || w < 0.0 {
                return Err(Error::invalid(format!("weights.values[{v}, {slot}]"), format!("weight {w} is not a finite non-negative number")));
            }
            if j as usize >= num_joints {
                return Err(Error::invalid(format!("weights.indices[{v}, {slot}]"), format!("joint {j} does not exist (the skeleton has {num_joints})")));
            }
        }
        Ok(())
    }

    /// The weights of vertex `v`: `(indices, values)`, each of length `k`.
    pub fn vertex(&self, v: usize) -> (&[u32], &[f32]) {
        let r = v * self.k..(v + 1) * self.k;
        (&self.indices[r.clone()], &self.values[r])
    }
}
