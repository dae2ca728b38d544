//! One axis-aligned bounding-box tree, in f32 or f64 ([`Real`]), over any items that have a
//! box: the triangles that may occlude a bone (bone-heat visibility, f32) and the triangles
//! that may cross each other (the self-intersection measure, f64).
//!
//! (Not to be confused with the BVH motion-capture format of [`crate::motion`]: this is a
//! spatial index.)
//!
//! Built top-down: each node splits its items at the median of their box centres along the
//! longest axis of the centres' extent; leaves hold up to four items. The nodes live in one
//! flat array in depth-first order (the left child follows its parent), and queries walk it
//! with an explicit stack of 64 entries: depth is capped at 48 (the median split halves the
//! count each level, so only pathological inputs reach the cap, and become large leaves).
//!
//! Which items a query reports depends only on the boxes, never on the tree's shape or the
//! traversal order; callers that sum over them therefore get the same totals whatever the
//! build order.

use std::cmp::Ordering;
use std::fmt::Debug;
use std::ops::{Add, Mul, Sub};

/// The scalar of an [`AabbTree`]: `f32` or `f64`.
pub trait Real: Copy + PartialOrd + Debug + Send + Sync + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + 'static {
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// ½.
    const HALF: Self;
    /// +∞.
    const INFINITY: Self;
    /// −∞.
    const NEG_INFINITY: Self;
    /// `if self < other { self } else { other }` (glam's `min`: a NaN in `self` gives `other`,
    /// in `other` gives NaN).
    fn min(self, other: Self) -> Self;
    /// `if self > other { self } else { other }` (glam's `max`).
    fn max(self, other: Self) -> Self;
    /// IEEE `minNum` (`f32::min`): a NaN loses.
    fn min_num(self, other: Self) -> Self;
    /// IEEE `maxNum` (`f32::max`): a NaN loses.
    fn max_num(self, other: Self) -> Self;
    /// `1 / self`.
    fn recip(self) -> Self;
    /// IEEE total order.
    fn total_cmp(&self, other: &Self) -> Ordering;
}

macro_rules! impl_real {
    ($t:ty) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const HALF: Self = 0.5;
            const INFINITY: Self = <$t>::INFINITY;
            const NEG_INFINITY: Self = <$t>::NEG_INFINITY;
            #[inline]
            fn min(self, other: Self) -> Self {
                if self < other {
                    self
                } else {
                    other
                }
            }
            #[inline]
            fn max(self, other: Self) -> Self {
                if self > other {
                    self
                } else {
                    other
                }
            }
            #[inline]
            fn min_num(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            #[inline]
            fn max_num(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline]
            fn recip(self) -> Self {
                1.0 / self
            }
            #[inline]
            fn total_cmp(&self, other: &Self) -> Ordering {
                <$t>::total_cmp(self, other)
            }
        }
    };
}
impl_real!(f32);
impl_real!(f64);

/// A closed axis-aligned box `[min, max]` (per coordinate `x, y, z`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb<S: Real> {
    /// Lower corner.
    pub min: [S; 3],
    /// Upper corner.
    pub max: [S; 3],
}

impl<S: Real> Aabb<S> {
    /// The empty box (the identity of [`Aabb::union`]).
    pub const EMPTY: Self = Aabb { min: [S::INFINITY; 3], max: [S::NEG_INFINITY; 3] };

    /// The box of a point.
    pub fn point(p: [S; 3]) -> Self {
        Aabb { min: p, max: p }
    }

    /// The smallest box holding `points` ([`Aabb::EMPTY`] for none); a triangle's box is
    /// `Aabb::of_points(&[a, b, c])`.
    pub fn of_points(points: &[[S; 3]]) -> Self {
        points.iter().fold(Self::EMPTY, |b, &p| b.union(Self::point(p)))
    }

    /// The smallest box holding `self` and `b`.
    pub fn union(self, b: Self) -> Self {
        Aabb { min: zip(self.min, b.min, S::min), max: zip(self.max, b.max, S::max) }
    }

    /// True when the boxes overlap or touch.
    pub fn overlaps(&self, b: &Self) -> bool {
        (0..3).all(|k| self.min[k] <= b.max[k] && b.min[k] <= self.max[k])
    }

    /// The centre `(min + max) / 2`.
    pub fn centre(&self) -> [S; 3] {
        zip(self.min, self.max, |a, b| S::HALF * (a + b))
    }

    /// Slab test: does the segment `p + t·d`, `t ∈ [0, 1]`, meet the box? `inv_d` is `1 / d`
    /// per coordinate (±∞ where `d` is 0). A NaN from `0 · ∞` on a slab boundary is dropped
    /// by the final clamps to `[0, 1]` where it reaches them.
    #[inline]
    pub fn hit_by_segment(&self, p: [S; 3], inv_d: [S; 3]) -> bool {
        let t1 = zip(zip(self.min, p, |a, b| a - b), inv_d, |a, b| a * b);
        let t2 = zip(zip(self.max, p, |a, b| a - b), inv_d, |a, b| a * b);
        let near = zip(t1, t2, S::min);
        let far = zip(t1, t2, S::max);
        let t_min = near[0].max(near[1].max(near[2])).max_num(S::ZERO);
        let t_max = far[0].min(far[1].min(far[2])).min_num(S::ONE);
        t_min <= t_max
    }
}

#[inline]
fn zip<S: Copy>(a: [S; 3], b: [S; 3], f: impl Fn(S, S) -> S) -> [S; 3] {
    [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2])]
}

/// Items per leaf: small enough that leaves are cheap, large enough to keep the tree shallow.
const LEAF_SIZE: usize = 4;
/// Depth cap; with it the query stack (64) cannot overflow (module docs).
const MAX_DEPTH: usize = 48;

#[derive(Debug, Clone, Copy)]
struct Node<S: Real> {
    bounds: Aabb<S>,
    /// Leaf: first slot in `order`; inner: index of the right child (the left is `self + 1`).
    start_or_right: u32,
    /// Items in a leaf, 0 for an inner node.
    count: u32,
}

/// A bounding-box tree over `[k]` items, item `i` having the box `boxes[i]`.
#[derive(Debug, Clone)]
pub struct AabbTree<S: Real> {
    nodes: Vec<Node<S>>,
    /// Item indices in leaf order.
    order: Vec<u32>,
    /// The item boxes `[k]`, by item index.
    boxes: Vec<Aabb<S>>,
}

impl<S: Real> AabbTree<S> {
    /// Builds the tree over `boxes` (`[k]`; item `i` is `boxes[i]`). Boxes must be finite.
    pub fn build(boxes: Vec<Aabb<S>>) -> Self {
        let mut order: Vec<u32> = (0..boxes.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * boxes.len() / LEAF_SIZE + 2);
        if !boxes.is_empty() {
            build_node(&boxes, &mut order, 0, &mut nodes, 0);
        }
        AabbTree { nodes, order, boxes }
    }

    /// Number of items.
    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    /// True when the tree holds no item.
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// Calls `visit(i)` for every item `i` whose box overlaps (or touches) `query`, each once.
    pub fn for_each_overlap(&self, query: &Aabb<S>, mut visit: impl FnMut(usize)) {
        self.walk(
            |b| b.overlaps(query),
            |i| {
                if self.boxes[i].overlaps(query) {
                    visit(i);
                }
                false
            },
        );
    }

    /// Walks the items whose leaf box the segment `p → q` (`t ∈ [0, 1]`) meets, calling
    /// `hit(i)` on each until one returns true; returns whether one did. Items are offered
    /// by leaf (their own boxes are not tested): `hit` does the exact test.
    pub fn any_on_segment(&self, p: [S; 3], q: [S; 3], hit: impl FnMut(usize) -> bool) -> bool {
        let inv_d = zip(q, p, |a, b| a - b).map(S::recip);
        self.walk(|b| b.hit_by_segment(p, inv_d), hit)
    }

    /// Depth-first walk: descends into nodes whose box passes `enter`, offers every item of
    /// an entered leaf to `item`, stops as soon as `item` returns true (and returns true).
    fn walk(&self, enter: impl Fn(&Aabb<S>) -> bool, mut item: impl FnMut(usize) -> bool) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let mut stack = [0u32; 64];
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let ni = stack[top];
            let node = &self.nodes[ni as usize];
            if !enter(&node.bounds) {
                continue;
            }
            if node.count > 0 {
                let start = node.start_or_right as usize;
                for &i in &self.order[start..start + node.count as usize] {
                    if item(i as usize) {
                        return true;
                    }
                }
            } else {
                // Depth ≤ MAX_DEPTH keeps the stack within 64 entries.
                stack[top] = node.start_or_right;
                stack[top + 1] = ni + 1;
                top += 2;
            }
        }
        false
    }
}

/// Builds the node over `order[..]` (slots from `offset` in the whole order) and returns its
/// index.
fn build_node<S: Real>(boxes: &[Aabb<S>], order: &mut [u32], offset: usize, nodes: &mut Vec<Node<S>>, depth: usize) -> u32 {
    let bounds = order.iter().fold(Aabb::EMPTY, |b, &i| b.union(boxes[i as usize]));
    let index = nodes.len() as u32;
    nodes.push(Node { bounds, start_or_right: offset as u32, count: order.len() as u32 });
    let centres = order.iter().fold(Aabb::EMPTY, |b, &i| b.union(Aabb::point(boxes[i as usize].centre())));
    let extent = zip(centres.max, centres.min, |a, b| a - b);
    if order.len() <= LEAF_SIZE || depth >= MAX_DEPTH || extent[0].max(extent[1].max(extent[2])) <= S::ZERO {
        return index;
    }
    let axis = if extent[0] >= extent[1] && extent[0] >= extent[2] {
        0
    } else if extent[1] >= extent[2] {
        1
    } else {
        2
    };
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| boxes[a as usize].centre()[axis].total_cmp(&boxes[b as usize].centre()[axis]));
    let (lo, hi) = order.split_at_mut(mid);
    build_node(boxes, lo, offset, nodes, depth + 1);
    let right = build_node(boxes, hi, offset + mid, nodes, depth + 1);
    let node = &mut nodes[index as usize];
    node.start_or_right = right;
    node.count = 0;
    index
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_boxes_on_a_line<S: Real + From<f32>>(k: usize) -> Vec<Aabb<S>> {
        (0..k)
            .map(|i| {
                let x = S::from(i as f32 * 2.0);
                Aabb { min: [x, S::ZERO, S::ZERO], max: [x + S::ONE, S::ONE, S::ONE] }
            })
            .collect()
    }

    #[test]
    fn finds_exactly_the_overlapping_boxes() {
        // 1000 unit boxes on a line; the query touches boxes 10..=12.
        let tree = AabbTree::<f64>::build(unit_boxes_on_a_line(1000));
        let mut hits = Vec::new();
        let q = Aabb { min: [20.5, 0.5, 0.5], max: [24.0, 0.6, 0.6] };
        tree.for_each_overlap(&q, |i| hits.push(i));
        hits.sort();
        assert_eq!(hits, vec![10, 11, 12]);
        assert_eq!(tree.len(), 1000);
    }

    #[test]
    fn segments_offer_the_leaves_they_cross() {
        let tree = AabbTree::<f32>::build(unit_boxes_on_a_line(300));
        // Along the line through every box: each item is offered once.
        let mut seen = vec![0; 300];
        assert!(!tree.any_on_segment([-1.0, 0.5, 0.5], [700.0, 0.5, 0.5], |i| {
            seen[i] += 1;
            false
        }));
        assert!(seen.iter().all(|&c| c == 1));
        // Above every box: nothing.
        assert!(!tree.any_on_segment([-1.0, 2.0, 0.5], [700.0, 2.0, 0.5], |_| true));
        // Stops at the first hit.
        assert!(tree.any_on_segment([40.5, 0.5, -1.0], [40.5, 0.5, 2.0], |i| i == 20));
    }

    #[test]
    fn identical_boxes_make_one_leaf_and_empty_trees_answer_nothing() {
        let b = Aabb::<f64>::of_points(&[[0.0; 3], [1.0; 3]]);
        let tree = AabbTree::build(vec![b; 100]);
        let mut count = 0;
        tree.for_each_overlap(&b, |_| count += 1);
        assert_eq!(count, 100);
        let empty = AabbTree::<f32>::build(Vec::new());
        assert!(empty.is_empty() && !empty.any_on_segment([0.0; 3], [1.0; 3], |_| true));
    }
}
