//! Weight quality measures (the paper's Fig. 7–9, defined so anyone can recompute them).
//!
//! # Smoothness
//!
//! With the clamped cotangent edge weights `c_e` of [`surface`](super::surface) and the weight
//! fields `w_j` of every joint,
//!
//! ```text
//! S = 1 − Σ_j Σ_e c_e (w_j(a) − w_j(b))²  /  Σ_j Σ_e c_e (w_j(a)² + w_j(b)²)      e = (a, b)
//! ```
//!
//! The numerator is twice the Dirichlet energy `Σ_j ½∫|∇w_j|²`; the denominator is the same sum
//! for a field whose neighbours never agree. `S = 1` for constant fields, `S = 0` for a one-ring
//! checkerboard on a bipartite mesh (every edge joins a 1 to a 0), `S ∈ [0, 1]` for non-negative
//! weights. Reported as %.
//!
//! # Stability
//!
//! The method is run again on a perturbed copy of the mesh whose first `n` vertices are the
//! original ones, and the weights of those vertices are compared:
//!
//! ```text
//! Δ = (1/n) Σ_v Σ_j |w_j(v) − w'_j(v)|        ∈ [0, 2];   Δ% = 100 · Δ / 2
//! ```
//!
//! (`Δ%` is the share of each vertex's weight that moved to other joints). Two perturbations:
//! **subdivision** (midpoint: each triangle into four, the new vertices at edge midpoints, so
//! the shape is unchanged) and **jitter** (every vertex moved by `0.005 ×` the mean edge length
//! in a direction drawn with a fixed seed).
//!
//! # Agreement with painted weights
//!
//! Every `(vertex, joint)` pair is a sample (`n · J` samples, joints restricted to a subset if
//! asked), labelled positive when the painted weight is `> 0.05`, scored by the method's weight
//! (0 when the joint is not among the vertex's influences).
//!
//! * **ROC AUC**, exact and tie-aware: `AUC = (1/(P·N)) Σ_groups N_g · (P_above + ½ P_g)` over
//!   the groups of equal score, best first (the Mann–Whitney statistic).
//! * **ROC curve** `(fpr, tpr)` and **precision–recall curve** at every distinct score.
//! * **Average precision** `AP = Σ_k (R_k − R_{k−1}) · P_k` over the same thresholds (the
//!   step-wise definition scikit-learn uses).
//! * **Mean L1 error** per vertex `(1/n) Σ_v Σ_j |w_j(v) − r_j(v)|`, the painted weights `r`
//!   normalised to sum 1 per vertex; in `[0, 2]`.
//! * **Dominant-bone agreement**: the share of vertices whose largest weight is on the same
//!   joint in both (ties go to the lower joint index).

use glam::Vec3;

use crate::error::{Error, Result};
use crate::mesh::{validate, DegenerateFaces, Mesh};
use crate::skeleton::Skeleton;
use crate::weights::post::Influences;
use crate::weights::surface::{cotangent_laplacian, mean_edge_length, subdivide_midpoint};
use crate::weights::{compute_weights, Method, WeightOptions, Weights};

fn check_vertices(w: &Weights, n: usize, what: &str) -> Result<()> {
    if w.num_vertices() != n {
        return Err(Error::invalid(what, format!("weights cover {} vertices, the mesh has {n}", w.num_vertices())));
    }
    Ok(())
}

/// Sparse rows with repeated joints merged and zero weights dropped.
fn rows(w: &Weights) -> Influences {
    Influences::from_weights(w)
}

/// Weight smoothness `S ∈ [0, 1]` (module docs) of `weights` on the mesh.
pub fn smoothness(positions: &[Vec3], faces: &[[u32; 3]], weights: &Weights) -> Result<f64> {
    validate(positions, faces, DegenerateFaces::Allow, "mesh")?;
    check_vertices(weights, positions.len(), "smoothness")?;
    let lap = cotangent_laplacian(positions, faces);
    let r = rows(weights);
    let sq: Vec<f64> = (0..r.num_vertices()).map(|v| r.vertex(v).1.iter().map(|&x| (x as f64).powi(2)).sum()).collect();
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for &(a, b, c) in &lap.edges {
        let (ja, wa) = r.vertex(a as usize);
        let (jb, wb) = r.vertex(b as usize);
        let mut dot = 0.0f64;
        for (x, &j) in ja.iter().enumerate() {
            if let Some(y) = jb.iter().position(|&k| k == j) {
                dot += wa[x] as f64 * wb[y] as f64;
            }
        }
        let s = sq[a as usize] + sq[b as usize];
        num += c * (s - 2.0 * dot);
        den += c * s;
    }
    Ok(if den > 0.0 { (1.0 - num / den).clamp(0.0, 1.0) } else { 1.0 })
}

/// `(Δ, Δ%)` between two weightings of the same first `n` vertices (module docs).
pub fn weight_difference(a: &Weights, b: &Weights, n: usize) -> Result<(f64, f64)> {
    if a.num_vertices() < n || b.num_vertices() < n {
        return Err(Error::invalid("weight difference", format!("need {n} vertices, got {} and {}", a.num_vertices(), b.num_vertices())));
    }
    if n == 0 {
        return Ok((0.0, 0.0));
    }
    let (ra, rb) = (rows(a), rows(b));
    let mut total = 0.0f64;
    for v in 0..n {
        let (ja, wa) = ra.vertex(v);
        let (jb, wb) = rb.vertex(v);
        let mut d = 0.0f64;
        for (x, &j) in ja.iter().enumerate() {
            let other = jb.iter().position(|&k| k == j).map_or(0.0, |y| wb[y] as f64);
            d += (wa[x] as f64 - other).abs();
        }
        for (y, &j) in jb.iter().enumerate() {
            if !ja.contains(&j) {
                d += wb[y] as f64;
            }
        }
        total += d;
    }
    let mad = total / n as f64;
    Ok((mad, 100.0 * mad / 2.0))
}

/// Vertices moved by `fraction ×` the mean edge length, each in a pseudo-random direction
/// (uniform on the sphere, splitmix64 seeded by `seed`).
pub fn jitter(positions: &[Vec3], faces: &[[u32; 3]], fraction: f64, seed: u64) -> Vec<Vec3> {
    let step = (fraction * mean_edge_length(positions, faces)) as f32;
    let mut state = seed;
    let mut next = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    positions
        .iter()
        .map(|&p| {
            let z = 2.0 * next() - 1.0;
            let phi = 2.0 * std::f64::consts::PI * next();
            let r = (1.0 - z * z).max(0.0).sqrt();
            p + step * Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32)
        })
        .collect()
}

/// Stability of an automatic method (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stability {
    /// `Δ` after one midpoint subdivision.
    pub subdivision: f64,
    /// `Δ%` after one midpoint subdivision.
    pub subdivision_percent: f64,
    /// `Δ` after a 0.5%-of-mean-edge jitter.
    pub jitter: f64,
    /// `Δ%` after the jitter.
    pub jitter_percent: f64,
}

/// Runs `method` on the mesh, on its midpoint subdivision and on a jittered copy (seed 1), and
/// compares the original vertices' weights. Bones from the skeleton's rest pose.
pub fn stability(mesh: &Mesh, skeleton: &Skeleton, method: Method, options: &WeightOptions) -> Result<Stability> {
    stability_with(mesh, &|m: &Mesh| compute_weights(m, skeleton, method, options))
}

/// [`stability`] for any weighting function `run(mesh) → weights`.
pub fn stability_with(mesh: &Mesh, run: &dyn Fn(&Mesh) -> Result<Weights>) -> Result<Stability> {
    let n = mesh.positions.len();
    let base = run(mesh)?;
    let (sp, sf) = subdivide_midpoint(&mesh.positions, &mesh.faces);
    let sub = run(&Mesh { positions: sp, faces: sf, ..Default::default() })?;
    let jp = jitter(&mesh.positions, &mesh.faces, 0.005, 1);
    let jit = run(&Mesh { positions: jp, faces: mesh.faces.clone(), ..Default::default() })?;
    let (subdivision, subdivision_percent) = weight_difference(&base, &sub, n)?;
    let (jitter, jitter_percent) = weight_difference(&base, &jit, n)?;
    Ok(Stability { subdivision, subdivision_percent, jitter, jitter_percent })
}

/// Agreement of a method's weights with painted ones (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Agreement {
    /// ROC AUC, exact and tie-aware.
    pub auc: f64,
    /// Average precision.
    pub average_precision: f64,
    /// Precision at each threshold, highest score first (the last threshold is 0: every sample).
    pub precision: Vec<f64>,
    /// Recall at each threshold.
    pub recall: Vec<f64>,
    /// False-positive rate at each threshold.
    pub fpr: Vec<f64>,
    /// True-positive rate at each threshold.
    pub tpr: Vec<f64>,
    /// Mean L1 error per vertex, `[0, 2]`.
    pub l1: f64,
    /// Share of vertices with the same dominant joint, `[0, 1]`.
    pub dominant_agreement: f64,
    /// Positive samples (painted `> label_threshold`).
    pub positives: usize,
    /// All samples.
    pub samples: usize,
}

/// Compares `weights` with the painted `reference` over `vertices` (all when `None`) and
/// `joints` (all `num_joints` when `None`); `label_threshold` is 0.05 in the issue.
///
/// With a joint subset, only those joints' samples are counted for the curves; the L1 error and
/// the dominant joint are taken over the subset after renormalising both weightings on it
/// (vertices where either has no weight in the subset are skipped for those two).
pub fn agreement(weights: &Weights, reference: &Weights, num_joints: usize, vertices: Option<&[usize]>, joints: Option<&[usize]>, label_threshold: f32) -> Result<Agreement> {
    if weights.num_vertices() != reference.num_vertices() {
        return Err(Error::invalid("agreement", format!("weights cover {} vertices, the reference {}", weights.num_vertices(), reference.num_vertices())));
    }
    weights.validate(num_joints)?;
    reference.validate(num_joints)?;
    let all: Vec<usize>;
    let vertices = match vertices {
        Some(v) => {
            if let Some(&bad) = v.iter().find(|&&x| x >= weights.num_vertices()) {
                return Err(Error::invalid("agreement vertices", format!("vertex {bad} does not exist")));
            }
            v
        }
        None => {
            all = (0..weights.num_vertices()).collect();
            &all
        }
    };
    let mut in_set = vec![joints.is_none(); num_joints];
    if let Some(js) = joints {
        for &j in js {
            if j >= num_joints {
                return Err(Error::invalid("agreement joints", format!("joint {j} does not exist")));
            }
            in_set[j] = true;
        }
    }
    let joint_count = in_set.iter().filter(|&&b| b).count();
    let (rw, rr) = (rows(weights), rows(reference));
    // Explicit samples: (score, positive). Every other sample has score 0 and is negative.
    let mut explicit: Vec<(f32, bool)> = Vec::new();
    let (mut l1_total, mut l1_count, mut dom_equal) = (0.0f64, 0usize, 0usize);
    for &v in vertices {
        let (jw, ww) = rw.vertex(v);
        let (jr, wr) = rr.vertex(v);
        for (x, &j) in jw.iter().enumerate() {
            if in_set[j as usize] {
                let r = jr.iter().position(|&k| k == j).map_or(0.0, |y| wr[y]);
                explicit.push((ww[x], r > label_threshold));
            }
        }
        for (y, &j) in jr.iter().enumerate() {
            if in_set[j as usize] && wr[y] > label_threshold && !jw.contains(&j) {
                explicit.push((0.0, true));
            }
        }
        let sw: f64 = jw.iter().zip(ww).filter(|(j, _)| in_set[**j as usize]).map(|(_, &x)| x as f64).sum();
        let sr: f64 = jr.iter().zip(wr).filter(|(j, _)| in_set[**j as usize]).map(|(_, &x)| x as f64).sum();
        if sw > 0.0 && sr > 0.0 {
            let mut d = 0.0f64;
            for (x, &j) in jw.iter().enumerate().filter(|(_, j)| in_set[**j as usize]) {
                let r = jr.iter().position(|&k| k == j).map_or(0.0, |y| wr[y] as f64 / sr);
                d += (ww[x] as f64 / sw - r).abs();
            }
            for (y, &j) in jr.iter().enumerate().filter(|(_, j)| in_set[**j as usize]) {
                if !jw.contains(&j) {
                    d += wr[y] as f64 / sr;
                }
            }
            l1_total += d;
            l1_count += 1;
            if dominant(jw, ww, &in_set) == dominant(jr, wr, &in_set) {
                dom_equal += 1;
            }
        }
    }
    let samples = vertices.len() * joint_count;
    let positives = explicit.iter().filter(|s| s.1).count();
    let negatives = samples - positives;
    if positives == 0 || negatives == 0 {
        return Err(Error::invalid("agreement", format!("{positives} positive and {negatives} negative samples: AUC is undefined")));
    }
    let implicit_negatives = samples - explicit.len();
    explicit.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
    let (p, nn) = (positives as f64, negatives as f64);
    let (mut tp, mut fp) = (0usize, 0usize);
    let mut auc = 0.0f64;
    let mut ap = 0.0f64;
    let (mut precision, mut recall, mut fpr, mut tpr) = (vec![], vec![], vec![], vec![]);
    let mut last_recall = 0.0f64;
    let mut i = 0;
    while i < explicit.len() {
        let score = explicit[i].0;
        let (mut gp, mut gn) = (0usize, 0usize);
        while i < explicit.len() && explicit[i].0 == score {
            if explicit[i].1 {
                gp += 1;
            } else {
                gn += 1;
            }
            i += 1;
        }
        if score == 0.0 {
            gn += implicit_negatives;
        }
        auc += gn as f64 * (tp as f64 + 0.5 * gp as f64);
        tp += gp;
        fp += gn;
        let (prec, rec) = (tp as f64 / (tp + fp) as f64, tp as f64 / p);
        ap += (rec - last_recall) * prec;
        last_recall = rec;
        precision.push(prec);
        recall.push(rec);
        fpr.push(fp as f64 / nn);
        tpr.push(rec);
    }
    if fp < negatives {
        // The zero-score group held only implicit negatives.
        let gn = negatives - fp;
        auc += gn as f64 * tp as f64;
        fp += gn;
        precision.push(tp as f64 / (tp + fp) as f64);
        recall.push(tp as f64 / p);
        fpr.push(1.0);
        tpr.push(tp as f64 / p);
    }
    Ok(Agreement {
        auc: auc / (p * nn),
        average_precision: ap,
        precision,
        recall,
        fpr,
        tpr,
        l1: if l1_count > 0 { l1_total / l1_count as f64 } else { 0.0 },
        dominant_agreement: if l1_count > 0 { dom_equal as f64 / l1_count as f64 } else { 0.0 },
        positives,
        samples,
    })
}

fn dominant(js: &[u32], ws: &[f32], in_set: &[bool]) -> Option<u32> {
    let mut best: Option<(u32, f32)> = None;
    for (&j, &w) in js.iter().zip(ws) {
        if !in_set[j as usize] {
            continue;
        }
        best = match best {
            Some((bj, bw)) if bw > w || (bw == w && bj < j) => Some((bj, bw)),
            _ => Some((j, w)),
        };
    }
    best.map(|b| b.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::weights::surface::tests::grid;

    fn one_joint(values: impl Iterator<Item = (u32, f32)>) -> Weights {
        let (i, v): (Vec<u32>, Vec<f32>) = values.unzip();
        Weights { k: 1, indices: i, values: v }
    }

    #[test]
    fn smoothness_of_analytic_fields() {
        let n = 10;
        let (p, f) = grid(n);
        let constant = one_joint(p.iter().map(|_| (0, 1.0)));
        assert_eq!(smoothness(&p, &f, &constant).unwrap(), 1.0);
        // Checkerboard by grid parity: the right-triangle diagonals join equal colours and have
        // zero cotangent weight, so every weighted edge joins a 1 to a 0.
        let checker = one_joint((0..p.len()).map(|v| ((v % (n + 1) + v / (n + 1)) as u32 % 2, 1.0)));
        assert!(smoothness(&p, &f, &checker).unwrap() < 1e-6);
        // A linear ramp w = x in joint 0, 1 − x in joint 1: closed form.
        let ramp = Weights {
            k: 2,
            indices: p.iter().flat_map(|_| [0u32, 1]).collect(),
            values: p.iter().flat_map(|q| [q.x, 1.0 - q.x]).collect(),
        };
        let lap = cotangent_laplacian(&p, &f);
        let (mut num, mut den) = (0.0, 0.0);
        for &(a, b, c) in &lap.edges {
            let (xa, xb) = (p[a as usize].x as f64, p[b as usize].x as f64);
            num += c * 2.0 * (xa - xb).powi(2);
            den += c * (xa * xa + (1.0 - xa).powi(2) + xb * xb + (1.0 - xb).powi(2));
        }
        // 2·Σ c (Δx)² = 2 · 2 · ½∫|∇x|² = 2 for the two fields together.
        assert!((num - 2.0).abs() < 1e-4);
        assert!((smoothness(&p, &f, &ramp).unwrap() - (1.0 - num / den)).abs() < 1e-9);
    }

    #[test]
    fn auc_matches_brute_force_pairs_with_ties() {
        // 3 vertices × 3 joints; reference labels and scores with ties at 0.5 and 0.
        let w = Weights { k: 2, indices: vec![0, 1, 1, 2, 0, 2], values: vec![0.5, 0.5, 1.0, 0.0, 0.7, 0.3] };
        let r = Weights { k: 2, indices: vec![0, 2, 1, 0, 2, 0], values: vec![0.9, 0.1, 1.0, 0.0, 1.0, 0.0] };
        let a = agreement(&w, &r, 3, None, None, 0.05).unwrap();
        // Dense scores / labels.
        let score = [[0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.7, 0.0, 0.3]];
        let label = [[true, false, true], [false, true, false], [false, false, true]];
        let (mut pos, mut neg) = (vec![], vec![]);
        for v in 0..3 {
            for j in 0..3 {
                if label[v][j] { pos.push(score[v][j]) } else { neg.push(score[v][j]) }
            }
        }
        let mut s = 0.0;
        for &x in &pos {
            for &y in &neg {
                s += if x > y { 1.0 } else if x == y { 0.5 } else { 0.0 };
            }
        }
        let brute = s / (pos.len() * neg.len()) as f64;
        assert!((a.auc - brute).abs() < 1e-12, "{} vs {brute}", a.auc);
        assert_eq!((a.positives, a.samples), (4, 9));
        // Thresholds 1.0, 0.7, 0.5, 0.3, 0: precisions 1, 1/2, 2/4, 3/5, 4/9, recalls ¼,¼,½,¾,1.
        let ap = 0.25 * 1.0 + 0.0 + 0.25 * 0.5 + 0.25 * 0.6 + 0.25 * (4.0 / 9.0);
        assert!((a.average_precision - ap).abs() < 1e-12, "{}", a.average_precision);
        assert_eq!(*a.fpr.last().unwrap(), 1.0);
        // L1: v0 |0.5-0.9|+|0.5-0|+|0-0.1| = 1.0; v1 0; v2 |0.7-0|+|0.3-1| = 1.4.
        assert!((a.l1 - 2.4 / 3.0).abs() < 1e-6);
        assert!((a.dominant_agreement - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn perfect_scores_give_auc_one() {
        let w = Weights { k: 1, indices: vec![0, 1, 2], values: vec![1.0; 3] };
        let a = agreement(&w, &w, 3, None, None, 0.05).unwrap();
        assert_eq!(a.auc, 1.0);
        assert!((a.average_precision - 1.0).abs() < 1e-12);
        assert_eq!(a.l1, 0.0);
    }

    #[test]
    fn difference_and_jitter() {
        let a = Weights { k: 2, indices: vec![0, 1], values: vec![0.75, 0.25] };
        let b = Weights { k: 2, indices: vec![1, 2], values: vec![0.5, 0.5] };
        let (mad, pct) = weight_difference(&a, &b, 1).unwrap();
        assert!((mad - 1.5).abs() < 1e-6 && (pct - 75.0).abs() < 1e-4);
        let (p, f) = grid(4);
        let j = jitter(&p, &f, 0.005, 1);
        let e = mean_edge_length(&p, &f) as f32 * 0.005;
        assert!(p.iter().zip(&j).all(|(a, b)| ((*a - *b).length() - e).abs() < 1e-6));
        assert_eq!(j, jitter(&p, &f, 0.005, 1));
    }
}
