//! LBS over vertex groups whose joints fit in registers (AVX-512 hosts, positions only).
//!
//! The general LBS kernel reads each influence's 64-byte palette matrix from memory, then
//! transposes sixteen blended matrices to apply them: ten loads and four shuffles per vertex,
//! so it runs out of load slots before the memory bus is busy. Here the mesh is cut, once, into
//! *blocks*: runs of whole 16-vertex groups, inside one chunk of [`super::kernel::par_vertices`],
//! whose non-zero influences touch at most [`SLOTS`] joints. Per frame, each block gathers its
//! joints' twelve matrix entries into twelve pairs of 512-bit tables, and a vertex's influence
//! then picks its entry from the tables by a register permute with the joint's slot (0..32) as
//! the index: no palette loads, no transpose, and the output is formed row by row in
//! structure-of-arrays form. Blocks whose groups touch more joints, and the last few vertices
//! of a chunk, are skinned by the general kernel.
//!
//! The slots and weights are repacked per group, `[groups][⌈K/4⌉][16]` u32 (four slots of one
//! vertex per u32, a byte each) and `[groups][K][16]` in the layout's own precision, so a
//! group's data is one contiguous read and the kernel's loads need no shuffle. The slot of a
//! zero weight is 0 (any table entry, times zero).
//!
//! A mesh with at most 32 joints is all register blocks but for chunk tails.

use rayon::prelude::*;

use crate::skinning::kernel::{chunk_len, WeightsView};
use crate::skinning::layout::{JointIndex, WeightTable, WeightValue};

/// Vertices per group: one 512-bit register of f32.
pub(crate) const GROUP: usize = 16;
/// Joints one block may touch: the entries of a two-register permute table.
pub(crate) const SLOTS: usize = 32;

/// A run of vertices skinned one way.
#[derive(Debug, Clone)]
pub(crate) struct Block {
    /// First vertex.
    pub start: usize,
    /// Vertices (a multiple of [`GROUP`] for a register block).
    pub len: usize,
    /// For a register block, its first group and the palette offsets (joint × 16 floats) of
    /// its slots, unused slots repeating joint 0; `None` for the general kernel.
    pub registers: Option<(usize, [i32; SLOTS])>,
}

/// The blocks of a mesh and its repacked weights (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct Groups {
    /// Blocks in vertex order, covering every vertex once.
    pub blocks: Vec<Block>,
    /// Slots, `[groups][⌈K/4⌉][16]`.
    pub slots: Vec<u32>,
    /// Weights as bytes of the layout's weight type, `[groups][K][16]`.
    values: Vec<u8>,
    value_size: usize,
    k: usize,
}

impl Groups {
    /// Cuts an `n`-vertex mesh into blocks and repacks its weights; `num_joints` bounds the
    /// (validated) joint indices.
    pub(crate) fn new(view: &WeightsView<'_>, n: usize, num_joints: usize) -> Groups {
        match view {
            WeightsView::F32(t) => build(t, n, num_joints),
            WeightsView::U16(t) => build(t, n, num_joints),
            WeightsView::U8(t) => build(t, n, num_joints),
        }
    }

    /// The slots of group `g` onwards.
    pub(crate) fn slots(&self, g: usize) -> *const u32 {
        self.slots[g * self.k.div_ceil(4) * GROUP..].as_ptr()
    }

    /// The weights of group `g` onwards, as `W` (the layout's type, checked by size).
    pub(crate) fn values<W: WeightValue>(&self, g: usize) -> *const W {
        assert_eq!(std::mem::size_of::<W>(), self.value_size, "the weight layout the groups were built from");
        self.values[g * self.k * GROUP * self.value_size..].as_ptr() as *const W
    }

    /// The blocks that start inside `[start, end)` (a chunk's: blocks never straddle one).
    pub(crate) fn blocks_in(&self, start: usize, end: usize) -> &[Block] {
        let a = self.blocks.partition_point(|b| b.start < start);
        let b = self.blocks.partition_point(|b| b.start < end);
        &self.blocks[a..b]
    }

    /// Vertices in register blocks.
    pub(crate) fn covered(&self) -> usize {
        self.blocks.iter().filter(|b| b.registers.is_some()).map(|b| b.len).sum()
    }

    /// Bytes the kernel reads per vertex of a register block for the weights (slots + values).
    pub(crate) fn bytes_per_vertex(&self) -> usize {
        4 * self.k.div_ceil(4) + self.k * self.value_size
    }
}

/// The block being grown: its joints in slot order.
struct Open {
    joints: Vec<usize>,
    first_group: usize,
    start: usize,
}

/// Per-joint marks, reused across chunks: a joint's slot in the open block (or `u8::MAX`), and
/// the last group that listed it as new (`seen[j] == stamp`).
struct Marks {
    slot_of: Vec<u8>,
    seen: Vec<u32>,
    stamp: u32,
}

/// Builds the chunks in parallel (blocks never straddle a chunk), then joins them in order.
fn build<I: JointIndex, W: WeightValue>(t: &WeightTable<'_, I, W>, n: usize, num_joints: usize) -> Groups {
    let chunk = chunk_len(n);
    let value_size = std::mem::size_of::<W>();
    let parts: Vec<Groups> = (0..n.div_ceil(chunk))
        .into_par_iter()
        .map_init(
            || Marks { slot_of: vec![u8::MAX; num_joints], seen: vec![u32::MAX; num_joints], stamp: 0 },
            |marks, c| build_chunk(t, c * chunk, ((c + 1) * chunk).min(n), marks),
        )
        .collect();
    let mut groups = Groups { blocks: Vec::new(), slots: Vec::new(), values: Vec::new(), value_size, k: t.k };
    let mut num_groups = 0;
    for mut part in parts {
        for b in &mut part.blocks {
            if let Some((first, _)) = &mut b.registers {
                *first += num_groups;
            }
        }
        num_groups += part.slots.len() / (t.k.div_ceil(4) * GROUP);
        groups.blocks.append(&mut part.blocks);
        groups.slots.append(&mut part.slots);
        groups.values.append(&mut part.values);
    }
    groups
}

/// The blocks of the chunk `[cs, ce)`, groups numbered from 0.
fn build_chunk<I: JointIndex, W: WeightValue>(t: &WeightTable<'_, I, W>, cs: usize, ce: usize, marks: &mut Marks) -> Groups {
    let k = t.k;
    let words = k.div_ceil(4);
    let value_size = std::mem::size_of::<W>();
    let mut groups = Groups { blocks: Vec::new(), slots: Vec::new(), values: Vec::new(), value_size, k };
    let mut num_groups = 0;
    let mut open: Option<Open> = None;
    let mut v = cs;
    while v + GROUP <= ce {
        // The group's joints (non-zero weights) not yet in the open block.
        let fresh = |marks: &mut Marks| {
            marks.stamp = marks.stamp.wrapping_add(1);
            let mut new: Vec<usize> = Vec::new();
            for u in v..v + GROUP {
                for i in 0..k {
                    let j = t.indices[u * k + i].index();
                    if t.values[u * k + i].weight() != 0.0 && marks.slot_of[j] == u8::MAX && marks.seen[j] != marks.stamp {
                        marks.seen[j] = marks.stamp;
                        new.push(j);
                    }
                }
            }
            new
        };
        let mut new = fresh(marks);
        if open.as_ref().is_some_and(|o| o.joints.len() + new.len() > SLOTS) {
            close(&mut groups, open.take().unwrap(), v, &mut marks.slot_of);
            new = fresh(marks);
        }
        if new.len() > SLOTS {
            // Too many joints even alone: the general kernel.
            push_general(&mut groups, cs, v, GROUP);
            v += GROUP;
            continue;
        }
        let o = open.get_or_insert_with(|| Open { joints: Vec::new(), first_group: num_groups, start: v });
        for j in new {
            marks.slot_of[j] = o.joints.len() as u8;
            o.joints.push(j);
        }
        // Repack the group: slots, four to a u32, then weights, influence-major.
        for w in 0..words {
            for u in v..v + GROUP {
                let mut word = 0u32;
                for b in 0..4.min(k - 4 * w) {
                    let i = 4 * w + b;
                    let (j, wt) = (t.indices[u * k + i].index(), t.values[u * k + i]);
                    let slot = if wt.weight() != 0.0 { marks.slot_of[j] as u32 } else { 0 };
                    word |= slot << (8 * b);
                }
                groups.slots.push(word);
            }
        }
        for i in 0..k {
            for u in v..v + GROUP {
                let w = t.values[u * k + i];
                // SAFETY: `w` is a plain `Copy` number (f32, u16 or u8); its bytes are read.
                let bytes = unsafe { std::slice::from_raw_parts(&w as *const W as *const u8, value_size) };
                groups.values.extend_from_slice(bytes);
            }
        }
        num_groups += 1;
        v += GROUP;
    }
    if let Some(o) = open.take() {
        close(&mut groups, o, v, &mut marks.slot_of);
    }
    if v < ce {
        push_general(&mut groups, cs, v, ce - v);
    }
    groups
}

/// Sends `len` vertices from `start` to the general kernel, extending the general block just
/// before them if it is in the same chunk (which starts at `chunk_start`).
fn push_general(groups: &mut Groups, chunk_start: usize, start: usize, len: usize) {
    match groups.blocks.last_mut() {
        Some(b) if b.registers.is_none() && b.start >= chunk_start && b.start + b.len == start => b.len += len,
        _ => groups.blocks.push(Block { start, len, registers: None }),
    }
}

/// Ends the open block at vertex `end` and frees its slots.
fn close(groups: &mut Groups, o: Open, end: usize, slot_of: &mut [u8]) {
    let mut offsets = [0i32; SLOTS];
    for (s, &j) in o.joints.iter().enumerate() {
        offsets[s] = (j * 16) as i32;
        slot_of[j] = u8::MAX;
    }
    groups.blocks.push(Block { start: o.start, len: end - o.start, registers: Some((o.first_group, offsets)) });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skinning::layout::WeightTable;

    /// A strip of `n` vertices, vertex `v` weighted to joints `v / span` and the next.
    fn strip(n: usize, span: usize, joints: usize) -> (Vec<u16>, Vec<f32>) {
        let (mut idx, mut val) = (Vec::new(), Vec::new());
        for v in 0..n {
            let j = (v / span) % joints;
            idx.extend([j as u16, ((j + 1) % joints) as u16]);
            val.extend([0.75, 0.25]);
        }
        (idx, val)
    }

    #[test]
    fn blocks_cover_every_vertex_and_respect_the_slot_limit() {
        for (n, span, joints) in [(10_000usize, 7usize, 200usize), (5_003, 300, 40), (37, 1, 3), (4096 * 3 + 5, 1, 64)] {
            let (idx, val) = strip(n, span, joints);
            let t = WeightTable { k: 2, indices: &idx[..], values: &val[..] };
            let g = Groups::new(&WeightsView::F32(t), n, joints);
            let mut next = 0;
            let chunk = chunk_len(n);
            for b in &g.blocks {
                assert_eq!(b.start, next, "blocks are contiguous");
                assert_eq!(b.start / chunk, (b.start + b.len - 1) / chunk, "a block stays in its chunk");
                if let Some((first, offsets)) = &b.registers {
                    assert_eq!(b.len % GROUP, 0);
                    for v in b.start..b.start + b.len {
                        let (gi, lane) = (first + (v - b.start) / GROUP, (v - b.start) % GROUP);
                        for i in 0..2 {
                            let slot = (g.slots[gi * GROUP + lane] >> (8 * i)) & 0xFF;
                            assert!((slot as usize) < SLOTS);
                            assert_eq!(offsets[slot as usize], 16 * idx[v * 2 + i] as i32, "vertex {v} influence {i}");
                        }
                    }
                }
                next = b.start + b.len;
            }
            assert_eq!(next, n);
            // Every 16-vertex group here touches at most 17 joints, so only chunk tails are left.
            let tails: usize = g.blocks.iter().filter(|b| b.registers.is_none()).map(|b| b.len).sum();
            assert!(tails < GROUP * n.div_ceil(chunk), "{tails} vertices left to the general kernel");
            assert_eq!(g.covered() + tails, n);
        }
    }

    #[test]
    fn a_group_touching_too_many_joints_goes_to_the_general_kernel() {
        // Each of the first 32 vertices has three joints of its own: 48 in each of their groups.
        let n = 64;
        let idx: Vec<u16> = (0..n).flat_map(|v| if v < 32 { [3 * v, 3 * v + 1, 3 * v + 2] } else { [0, 1, 2] }).map(|j| j as u16).collect();
        let val: Vec<f32> = (0..n).flat_map(|_| [0.5f32, 0.25, 0.25]).collect();
        let t = WeightTable { k: 3, indices: &idx[..], values: &val[..] };
        let g = Groups::new(&WeightsView::F32(t), n, 96);
        assert!(g.blocks[0].registers.is_none() && g.blocks[0].len == 32, "{:?}", g.blocks);
        assert_eq!(g.covered(), 32);
        // Every group of this mesh is too wide (random joints), and chunks end in a tail of 8:
        // the general blocks stop at each chunk's end, not merging with the next chunk's.
        let n = 9_000;
        let mut r = 7u64;
        let idx: Vec<u16> = (0..3 * n).map(|_| { r = r.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); ((r >> 33) % 500) as u16 }).collect();
        let val: Vec<f32> = (0..n).flat_map(|_| [0.5f32, 0.25, 0.25]).collect();
        let t = WeightTable { k: 3, indices: &idx[..], values: &val[..] };
        let g = Groups::new(&WeightsView::F32(t), n, 500);
        let chunk = chunk_len(n);
        assert_eq!(chunk % GROUP, 8, "the case this checks");
        assert_eq!(g.covered(), 0);
        assert_eq!(g.blocks.len(), n.div_ceil(chunk));
        assert!(g.blocks.iter().all(|b| b.start % chunk == 0 && b.len <= chunk), "{:?}", g.blocks);
    }
}
