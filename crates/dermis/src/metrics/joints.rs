//! Where the measures look: the region of a joint, and the joints of interest of a humanoid.
//!
//! A *joint* here is the articulation between a parent bone and a child bone. dermis names bones
//! by the skeleton joint that drives them (skinning weights index joints), so a joint is the pair
//! `(parent, child)` of skeleton joints with `parents[child] == Some(parent)`, and its centre is
//! the origin of `child` (where the child bone starts).

use crate::error::{Error, Result};
use crate::skeleton::Skeleton;
use crate::mesh::Weights;

/// The vertices around one joint.
///
/// A vertex belongs to the region of `(parent, child)` when its two largest weights (ties broken
/// by slot order) are on `parent` and `child`, in either order, and the second is `> 0`: the
/// blend zone of the two bones.
#[derive(Debug, Clone, PartialEq)]
pub struct JointRegion {
    /// The parent bone (skeleton joint index).
    pub parent: usize,
    /// The child bone; the joint centre is its origin.
    pub child: usize,
    /// Region vertices, ascending.
    pub vertices: Vec<u32>,
    /// For each region vertex, true when its weight on `child` is at least its weight on
    /// `parent` (the vertex follows the child bone more).
    pub child_side: Vec<bool>,
}

/// The two largest weights of vertex `v`: `((joint, weight), (joint, weight))`, largest first.
fn top_two(weights: &Weights, v: usize) -> ((u32, f32), (u32, f32)) {
    let (idx, val) = weights.vertex(v);
    let mut first = (0u32, f32::NEG_INFINITY);
    let mut second = (0u32, f32::NEG_INFINITY);
    for (&j, &w) in idx.iter().zip(val) {
        if w > first.1 {
            second = first;
            first = (j, w);
        } else if w > second.1 {
            second = (j, w);
        }
    }
    (first, second)
}

/// The region of the joint `(parent, child)` (see [`JointRegion`]). Weights must be valid.
pub fn joint_region(weights: &Weights, parent: usize, child: usize) -> JointRegion {
    let mut region = JointRegion { parent, child, vertices: Vec::new(), child_side: Vec::new() };
    for v in 0..weights.num_vertices() {
        let ((a, wa), (b, wb)) = top_two(weights, v);
        if wb <= 0.0 {
            continue;
        }
        let (a, b) = (a as usize, b as usize);
        if (a == parent && b == child) || (a == child && b == parent) {
            region.vertices.push(v as u32);
            let w_child = if a == child { wa } else { wb };
            let w_parent = if a == parent { wa } else { wb };
            region.child_side.push(w_child >= w_parent);
        }
    }
    region
}

/// The regions of every joint of `skeleton` (every non-root joint with its parent) that has at
/// least one vertex, in joint order. Errors when `weights` index a joint the skeleton lacks.
pub fn joint_regions(weights: &Weights, skeleton: &Skeleton) -> Result<Vec<JointRegion>> {
    weights.validate(skeleton.len())?;
    // One pass over the vertices: bucket them by their (unordered) top-two joint pair.
    let mut buckets: std::collections::HashMap<(usize, usize), Vec<u32>> = std::collections::HashMap::new();
    for v in 0..weights.num_vertices() {
        let ((a, _), (b, wb)) = top_two(weights, v);
        if wb > 0.0 {
            let (a, b) = (a as usize, b as usize);
            buckets.entry((a.min(b), a.max(b))).or_default().push(v as u32);
        }
    }
    let mut regions = Vec::new();
    for (child, parent) in skeleton.parents.iter().enumerate() {
        let Some(parent) = *parent else { continue };
        if let Some(vertices) = buckets.remove(&(parent.min(child), parent.max(child))) {
            let child_side = vertices
                .iter()
                .map(|&v| {
                    let (idx, val) = weights.vertex(v as usize);
                    let on = |j: usize| idx.iter().zip(val).filter(|(&i, _)| i as usize == j).map(|(_, &w)| w).sum::<f32>();
                    on(child) >= on(parent)
                })
                .collect();
            regions.push(JointRegion { parent, child, vertices, child_side });
        }
    }
    Ok(regions)
}

/// Checks that `(parent, child)` is a joint of `skeleton`; `context` names it in errors.
pub fn validate_joint(skeleton: &Skeleton, parent: usize, child: usize, context: &str) -> Result<()> {
    if child >= skeleton.len() || parent >= skeleton.len() {
        return Err(Error::invalid(context, format!("joint pair ({parent}, {child}) is out of range (the skeleton has {})", skeleton.len())));
    }
    if skeleton.parents[child] != Some(parent) {
        return Err(Error::invalid(
            context,
            format!("'{}' is not the parent of '{}'; a joint is a (parent, child) pair", skeleton.names[parent], skeleton.names[child]),
        ));
    }
    Ok(())
}

/// The kinds of joint that show skinning artefacts on a humanoid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JointKind {
    /// Thigh → shin.
    Knee,
    /// Upper arm → forearm.
    Elbow,
    /// Clavicle (or spine) → upper arm: the armpit.
    Shoulder,
    /// Forearm → forearm twist bone, or forearm → hand where the rig has no twist bone: the
    /// candy-wrapper site.
    ForearmTwist,
}

impl JointKind {
    /// Lower-case name: `knee`, `elbow`, `shoulder`, `forearm_twist`.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Knee => "knee",
            JointKind::Elbow => "elbow",
            JointKind::Shoulder => "shoulder",
            JointKind::ForearmTwist => "forearm_twist",
        }
    }
}

/// Body side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The character's left.
    Left,
    /// The character's right.
    Right,
}

/// A joint found by [`joints_of_interest`].
#[derive(Debug, Clone, PartialEq)]
pub struct JointOfInterest {
    /// e.g. `left_elbow`.
    pub label: String,
    /// What it is.
    pub kind: JointKind,
    /// Which side.
    pub side: Side,
    /// The parent bone (skeleton joint index).
    pub parent: usize,
    /// The child bone; the joint centre is its origin.
    pub child: usize,
}

/// Limb segments recognised from joint names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Segment {
    Clavicle,
    UpperArm,
    LowerArm,
    Hand,
    Thigh,
    Shin,
}

/// Splits a joint name into its side and the rest (lower case, namespace such as
/// `mixamorig:` dropped). Recognises `Left…`/`Right…`, `….L`/`…_R`, `…_l_…` and the CMU
/// one-letter prefix (`lfemur`), the last only when the rest is a known segment word.
fn split_side(name: &str) -> Option<(Side, String)> {
    let lower = name.to_lowercase();
    let base = lower.rsplit(':').next().unwrap_or(&lower).to_string();
    for (word, side) in [("left", Side::Left), ("right", Side::Right)] {
        if let Some(rest) = base.strip_prefix(word) {
            return Some((side, rest.to_string()));
        }
    }
    for (tag, side) in [('l', Side::Left), ('r', Side::Right)] {
        for sep in ['.', '_'] {
            let suffix = format!("{sep}{tag}");
            if let Some(rest) = base.strip_suffix(&suffix) {
                return Some((side, rest.to_string()));
            }
            let infix = format!("{sep}{tag}{sep}");
            if let Some(at) = base.find(&infix) {
                return Some((side, format!("{}{}", &base[..at], &base[at + infix.len()..])));
            }
        }
    }
    let mut chars = base.chars();
    let side = match chars.next()? {
        'l' => Side::Left,
        'r' => Side::Right,
        _ => return None,
    };
    let rest: String = chars.collect();
    let word: String = rest.chars().filter(|c| c.is_ascii_alphabetic()).collect();
    const CMU: [&str; 7] = ["clavicle", "humerus", "radius", "wrist", "hand", "femur", "tibia"];
    CMU.contains(&word.as_str()).then_some((side, rest))
}

/// The segment a (side-stripped) joint name starts, by the naming conventions of CMU ASF
/// (`humerus`), CMU BVH (`Shoulder`, `Elbow`), MakeHuman (`upperarm01`), Mixamo (`Arm`,
/// `ForeArm`) and CesiumMan (`arm_joint` chains, by rank). "Shoulder" starts the upper arm
/// (CMU BVH) unless the rig names its upper arm otherwise (Mixamo, MakeHuman: then it is the
/// clavicle), as `shoulder_is_clavicle` says.
fn segment_of(rest: &str, shoulder_is_clavicle: bool, chain_rank: Option<usize>) -> Option<Segment> {
    let word: String = rest.chars().filter(|c| c.is_ascii_alphabetic()).collect();
    if word.contains("armjoint") {
        return [Segment::UpperArm, Segment::LowerArm, Segment::Hand].get(chain_rank?).copied();
    }
    if word.contains("legjoint") {
        return [Segment::Thigh, Segment::Shin].get(chain_rank?).copied();
    }
    Some(match word.as_str() {
        "clavicle" | "collar" => Segment::Clavicle,
        "shoulder" if shoulder_is_clavicle => Segment::Clavicle,
        "humerus" | "upperarm" | "arm" | "shoulder" => Segment::UpperArm,
        "radius" | "lowerarm" | "forearm" | "elbow" => Segment::LowerArm,
        "wrist" | "hand" => Segment::Hand,
        "femur" | "upperleg" | "upleg" | "thigh" | "hip" => Segment::Thigh,
        "tibia" | "lowerleg" | "leg" | "knee" | "shin" | "calf" => Segment::Shin,
        _ => return None,
    })
}

/// Finds the knees, elbows, shoulders and forearm-twist joints of a humanoid skeleton by joint
/// names (CMU ASF `lfemur`/`ltibia`, `lhumerus`/`lradius`; CMU BVH `LeftHip`/`LeftKnee`;
/// MakeHuman `upperleg02.L`/`lowerleg01.L`, `upperarm02.L`/`lowerarm01.L`; Mixamo
/// `mixamorig:LeftUpLeg`/`LeftLeg`, `LeftArm`/`LeftForeArm`; CesiumMan `leg_joint_L_1`…,
/// `Skeleton_arm_joint_L__4_`…, ranked along the chain).
///
/// A joint `(parent, child)` is a knee when the parent is a thigh and the child a shin, an elbow
/// for upper arm → forearm, a shoulder for a non-upper-arm → upper arm, a forearm twist for
/// forearm → forearm (a twist bone); forearm → hand counts as the twist site only on sides that
/// have no twist bone. Unknown skeletons give an empty list.
pub fn joints_of_interest(skeleton: &Skeleton) -> Vec<JointOfInterest> {
    let sides: Vec<Option<(Side, String)>> = skeleton.names.iter().map(|n| split_side(n)).collect();
    let shoulder_is_clavicle = sides.iter().flatten().any(|(_, rest)| {
        let word: String = rest.chars().filter(|c| c.is_ascii_alphabetic()).collect();
        matches!(word.as_str(), "arm" | "upperarm" | "humerus")
    });
    // Rank of each joint along a CesiumMan-style chain: how many ancestors share its side and
    // chain word.
    let chain_word = |j: usize| -> Option<(Side, &'static str)> {
        let (side, rest) = sides[j].as_ref()?;
        let w: String = rest.chars().filter(|c| c.is_ascii_alphabetic()).collect();
        if w.contains("armjoint") {
            Some((*side, "arm"))
        } else if w.contains("legjoint") {
            Some((*side, "leg"))
        } else {
            None
        }
    };
    let rank: Vec<Option<usize>> = (0..skeleton.len())
        .map(|j| {
            let key = chain_word(j)?;
            let mut r = 0;
            let mut a = skeleton.parents[j];
            while let Some(p) = a {
                if chain_word(p) == Some(key) {
                    r += 1;
                }
                a = skeleton.parents[p];
            }
            Some(r)
        })
        .collect();
    let segment: Vec<Option<(Side, Segment)>> = (0..skeleton.len())
        .map(|j| {
            let (side, rest) = sides[j].as_ref()?;
            Some((*side, segment_of(rest, shoulder_is_clavicle, rank[j])?))
        })
        .collect();

    let mut found = Vec::new();
    for (child, parent) in skeleton.parents.iter().enumerate() {
        let Some(parent) = *parent else { continue };
        let Some((side, seg)) = segment[child] else { continue };
        let parent_seg = segment[parent].filter(|(s, _)| *s == side).map(|(_, g)| g);
        let kind = match (parent_seg, seg) {
            (Some(Segment::Thigh), Segment::Shin) => JointKind::Knee,
            (Some(Segment::UpperArm), Segment::LowerArm) => JointKind::Elbow,
            (Some(Segment::LowerArm), Segment::LowerArm) => JointKind::ForearmTwist,
            (Some(Segment::LowerArm), Segment::Hand) => JointKind::ForearmTwist,
            (p, Segment::UpperArm) if p != Some(Segment::UpperArm) => JointKind::Shoulder,
            _ => continue,
        };
        found.push(JointOfInterest { label: String::new(), kind, side, parent, child });
    }
    // A side with a forearm twist bone uses it, not the wrist.
    let has_twist_bone = |side: Side| {
        found.iter().any(|j| j.side == side && j.kind == JointKind::ForearmTwist && segment[j.child].map(|s| s.1) == Some(Segment::LowerArm))
    };
    let twist_left = has_twist_bone(Side::Left);
    let twist_right = has_twist_bone(Side::Right);
    found.retain(|j| {
        let wrist = j.kind == JointKind::ForearmTwist && segment[j.child].map(|s| s.1) == Some(Segment::Hand);
        !(wrist && if j.side == Side::Left { twist_left } else { twist_right })
    });
    // CMU ASF has both `lwrist` and `lhand` as hand segments: keep the first (forearm → wrist),
    // which the retain above already did, since lhand's parent is a hand. Label the rest.
    for j in &mut found {
        let side = if j.side == Side::Left { "left" } else { "right" };
        j.label = format!("{side}_{}", j.kind.as_str());
    }
    // Make labels unique (e.g. two shoulders found on an unusual rig): suffix the repeats.
    let mut seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for j in &mut found {
        let count = seen.entry(j.label.clone()).or_insert(0);
        *count += 1;
        if *count > 1 {
            j.label = format!("{}_{}", j.label, count);
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat4;

    fn skel(names: &[&str], parents: &[Option<usize>]) -> Skeleton {
        Skeleton::new(names.iter().map(|s| s.to_string()).collect(), parents.to_vec(), vec![DMat4::IDENTITY; names.len()]).unwrap()
    }

    fn kinds(s: &Skeleton) -> Vec<(String, String, String)> {
        let mut v: Vec<_> = joints_of_interest(s)
            .into_iter()
            .map(|j| (j.label, s.names[j.parent].clone(), s.names[j.child].clone()))
            .collect();
        v.sort();
        v
    }

    fn t(a: &str, b: &str, c: &str) -> (String, String, String) {
        (a.into(), b.into(), c.into())
    }

    #[test]
    fn cmu_asf_names() {
        let s = skel(
            &["root", "lfemur", "ltibia", "lfoot", "thorax", "lclavicle", "lhumerus", "lradius", "lwrist", "lhand"],
            &[None, Some(0), Some(1), Some(2), Some(0), Some(4), Some(5), Some(6), Some(7), Some(8)],
        );
        assert_eq!(
            kinds(&s),
            vec![
                t("left_elbow", "lhumerus", "lradius"),
                t("left_forearm_twist", "lradius", "lwrist"),
                t("left_knee", "lfemur", "ltibia"),
                t("left_shoulder", "lclavicle", "lhumerus"),
            ]
        );
    }

    #[test]
    fn cmu_bvh_names() {
        let s = skel(
            &["Hips", "RHipJoint", "RightHip", "RightKnee", "RightAnkle", "Chest", "RightCollar", "RightShoulder", "RightElbow", "RightWrist"],
            &[None, Some(0), Some(1), Some(2), Some(3), Some(0), Some(5), Some(6), Some(7), Some(8)],
        );
        assert_eq!(
            kinds(&s),
            vec![
                t("right_elbow", "RightShoulder", "RightElbow"),
                t("right_forearm_twist", "RightElbow", "RightWrist"),
                t("right_knee", "RightHip", "RightKnee"),
                t("right_shoulder", "RightCollar", "RightShoulder"),
            ]
        );
    }

    #[test]
    fn makehuman_names_prefer_the_twist_bone() {
        let s = skel(
            &["root", "upperleg01.L", "upperleg02.L", "lowerleg01.L", "spine", "shoulder01.L", "upperarm01.L", "upperarm02.L", "lowerarm01.L", "lowerarm02.L", "wrist.L"],
            &[None, Some(0), Some(1), Some(2), Some(0), Some(4), Some(5), Some(6), Some(7), Some(8), Some(9)],
        );
        assert_eq!(
            kinds(&s),
            vec![
                t("left_elbow", "upperarm02.L", "lowerarm01.L"),
                t("left_forearm_twist", "lowerarm01.L", "lowerarm02.L"),
                t("left_knee", "upperleg02.L", "lowerleg01.L"),
                t("left_shoulder", "shoulder01.L", "upperarm01.L"),
            ]
        );
    }

    #[test]
    fn mixamo_names() {
        let s = skel(
            &["mixamorig:Hips", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg", "mixamorig:Spine", "mixamorig:LeftShoulder", "mixamorig:LeftArm", "mixamorig:LeftForeArm", "mixamorig:LeftHand"],
            &[None, Some(0), Some(1), Some(0), Some(3), Some(4), Some(5), Some(6)],
        );
        assert_eq!(
            kinds(&s),
            vec![
                t("left_elbow", "mixamorig:LeftArm", "mixamorig:LeftForeArm"),
                t("left_forearm_twist", "mixamorig:LeftForeArm", "mixamorig:LeftHand"),
                t("left_knee", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg"),
                t("left_shoulder", "mixamorig:LeftShoulder", "mixamorig:LeftArm"),
            ]
        );
    }

    #[test]
    fn cesium_man_names_by_chain_rank() {
        let s = skel(
            &["Skeleton_torso_joint_1", "leg_joint_L_1", "leg_joint_L_2", "leg_joint_L_3", "torso_joint_3", "Skeleton_arm_joint_L__4_", "Skeleton_arm_joint_L__3_", "Skeleton_arm_joint_L__2_"],
            &[None, Some(0), Some(1), Some(2), Some(0), Some(4), Some(5), Some(6)],
        );
        assert_eq!(
            kinds(&s),
            vec![
                t("left_elbow", "Skeleton_arm_joint_L__4_", "Skeleton_arm_joint_L__3_"),
                t("left_forearm_twist", "Skeleton_arm_joint_L__3_", "Skeleton_arm_joint_L__2_"),
                t("left_knee", "leg_joint_L_1", "leg_joint_L_2"),
                t("left_shoulder", "torso_joint_3", "Skeleton_arm_joint_L__4_"),
            ]
        );
    }

    #[test]
    fn regions_are_the_blend_zones() {
        let s = skel(&["a", "b", "c"], &[None, Some(0), Some(1)]);
        // v0: only a; v1: a/b; v2: b/a (b larger); v3: b/c; v4: a/c (not a joint).
        let w = Weights::new(2, vec![0, 0, 0, 1, 1, 0, 1, 2, 0, 2], vec![1.0, 0.0, 0.7, 0.3, 0.6, 0.4, 0.5, 0.5, 0.5, 0.5], 3).unwrap();
        let r = joint_regions(&w, &s).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!((r[0].parent, r[0].child, r[0].vertices.clone(), r[0].child_side.clone()), (0, 1, vec![1, 2], vec![false, true]));
        assert_eq!((r[1].parent, r[1].child, r[1].vertices.clone()), (1, 2, vec![3]));
        assert_eq!(joint_region(&w, 0, 1), r[0]);
        assert!(validate_joint(&s, 0, 2, "joints[0]").unwrap_err().to_string().contains("not the parent"));
    }
}
