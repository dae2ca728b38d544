//! Joint roles from structure: which joint of any humanoid skeleton is the pelvis, a thigh, a
//! forearm, … found from the hierarchy and the rest pose, with names as evidence.
//!
//! [`infer_roles`] works on any skeleton (a character's or a motion's; Y- or Z-up; facing any
//! way; any naming) in five steps:
//!
//! 1. **Controls and tips.** Joints that move no skin (when weights are known) and joints named
//!    as controls (`ik_*`, `PoleTarget`, `ctrl`) are left out, with their subtrees; leaves that
//!    only mark where a bone ends (`Head_end`, `HeadTop_End`, or weightless leaves under a
//!    weighted joint) are *tips*: they end bones but take no role.
//! 2. **Limb pairs.** Sibling subtrees that mirror each other (every joint of one has a joint
//!    of the other at its mirror image, within 15% of the limb's reach) are symmetric pairs;
//!    the outermost pairs whose chains are long (≥ 2 joints, ≥ 15% of the skeleton's size) are
//!    limbs.
//! 3. **Legs, arms, spine.** For every ordered choice of two limb pairs (legs `L`, arms `U`),
//!    the spine axis `u` runs from the joint `L` hangs from to the joint `U` hangs from. Legs
//!    point away from the arms along `u` (score −cos of their ends against `u`, ≈ 1 for legs,
//!    ≈ 0 for a quadruped's legs under a horizontal spine), and arms do not point up along it
//!    (ears, antennae do). The best choice wins; none scoring above 0.5, or a third pair that
//!    hangs like legs, refuses the skeleton: not a biped. The pelvis is the lowest common
//!    ancestor of the two attachment joints; the spine is the path from it to the arms'
//!    attachment (the chest); the neck and head continue from the chest along `u`.
//! 4. **Facing and sides.** Up is `u`; forward is the horizontal axis perpendicular to the
//!    mirror plane, its sign voted by the toes (they point forward), the knees (they sit in
//!    front of the hip–ankle line), pole targets (in front of the knees), face joints (in front
//!    of the head) and, weakest, the names' sides. Left is `up × forward`; each pair's member on
//!    that side is the left limb, whatever its name says (a contradicting name is noted).
//! 5. **Limb segments.** Along each leg chain, every split into (hip bones, thigh, shin, foot,
//!    toe) is scored: hip bones drop little, the thigh goes down, thigh and shin are about as
//!    long (`|ln(L₁/L₂)|`), joints inside a segment lie on it (twist joints), the first real
//!    bend is the knee, the ankle is the first joint near the floor, names agree. An IK foot
//!    parented elsewhere (to the root) is found near the shin's end. Arms likewise: (clavicle,
//!    upper arm, forearm, hand), the hand before the fingers branch and as long as 35–100% of
//!    the forearm. Fingers are the hand's branches: the thumb leaves the hand's axis most, the
//!    others are ordered along forward (index first).
//!
//! A VRM humanoid map, where a file has one, is taken as the truth for the roles it names.
//!
//! Every role carries a confidence in `[0, 1]` and its evidence, in words.

use std::collections::HashSet;
use std::fmt;

use glam::DVec3;

use super::names::{read_name, Finger, NameInfo, Word};
pub use super::names::Side;
use super::Skeleton;
use crate::error::{Error, Result};

/// What a joint does in a humanoid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// The joint the legs and the spine hang from; it carries the root motion.
    Pelvis,
    /// Spine joints from the pelvis up to the chest, numbered from 1.
    Spine(u8),
    /// The spine joint the arms hang from.
    Chest,
    /// Neck joints from the chest up, numbered from 1.
    Neck(u8),
    /// The head.
    Head,
    /// A pelvis-side bone between the pelvis and the thigh (CMU `lhipjoint`).
    Hip(Side),
    /// Thigh (upper leg): starts at the hip socket.
    Thigh(Side),
    /// Shin (lower leg): starts at the knee.
    Shin(Side),
    /// Foot: starts at the ankle.
    Foot(Side),
    /// Toes: start at the ball of the foot.
    Toe(Side),
    /// Clavicle (collar bone).
    Clavicle(Side),
    /// Upper arm: starts at the shoulder.
    UpperArm(Side),
    /// Forearm: starts at the elbow.
    Forearm(Side),
    /// Hand: starts at the wrist.
    Hand(Side),
    /// A finger joint, numbered from 1 at the hand.
    Finger(Side, Finger, u8),
}

impl Role {
    /// The side of a limb role.
    pub fn side(self) -> Option<Side> {
        use Role::*;
        match self {
            Hip(s) | Thigh(s) | Shin(s) | Foot(s) | Toe(s) | Clavicle(s) | UpperArm(s) | Forearm(s) | Hand(s) | Finger(s, _, _) => Some(s),
            _ => None,
        }
    }

    /// Parses [`Role`]'s display form (`thigh.L`, `spine.2`, `finger.index.1.R`).
    pub fn parse(text: &str) -> Option<Role> {
        let all = ROLE_NAMES;
        let parts: Vec<&str> = text.split('.').collect();
        let side = |s: &str| match s {
            "L" => Some(Side::Left),
            "R" => Some(Side::Right),
            _ => None,
        };
        let number = |s: &str| s.parse::<u8>().ok().filter(|&n| n >= 1);
        match parts.as_slice() {
            ["pelvis"] => Some(Role::Pelvis),
            ["chest"] => Some(Role::Chest),
            ["head"] => Some(Role::Head),
            ["spine", n] => number(n).map(Role::Spine),
            ["neck", n] => number(n).map(Role::Neck),
            ["finger", f, n, s] => {
                let finger = [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Pinky].into_iter().find(|x| x.as_str() == *f)?;
                Some(Role::Finger(side(s)?, finger, number(n)?))
            }
            [name, s] => {
                let s = side(s)?;
                let i = all.iter().position(|n| n == name)?;
                Some([Role::Hip, Role::Thigh, Role::Shin, Role::Foot, Role::Toe, Role::Clavicle, Role::UpperArm, Role::Forearm, Role::Hand][i](s))
            }
            _ => None,
        }
    }
}

/// Display names of the side roles, in [`Role`] order.
const ROLE_NAMES: &[&str] = &["hip", "thigh", "shin", "foot", "toe", "clavicle", "upper_arm", "forearm", "hand"];

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use Role::*;
        let side = |name: &str, s: &Side| format!("{name}.{}", s.letter());
        let text = match self {
            Pelvis => "pelvis".to_string(),
            Spine(i) => format!("spine.{i}"),
            Chest => "chest".to_string(),
            Neck(i) => format!("neck.{i}"),
            Head => "head".to_string(),
            Hip(s) => side(ROLE_NAMES[0], s),
            Thigh(s) => side(ROLE_NAMES[1], s),
            Shin(s) => side(ROLE_NAMES[2], s),
            Foot(s) => side(ROLE_NAMES[3], s),
            Toe(s) => side(ROLE_NAMES[4], s),
            Clavicle(s) => side(ROLE_NAMES[5], s),
            UpperArm(s) => side(ROLE_NAMES[6], s),
            Forearm(s) => side(ROLE_NAMES[7], s),
            Hand(s) => side(ROLE_NAMES[8], s),
            Finger(s, finger, i) => format!("finger.{}.{i}.{}", finger.as_str(), s.letter()),
        };
        f.write_str(&text)
    }
}

/// One joint's role, how sure the inference is (0..=1) and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Assigned {
    /// The role.
    pub role: Role,
    /// The joint (skeleton index).
    pub joint: usize,
    /// Confidence in `[0, 1]`.
    pub confidence: f64,
    /// The evidence, in words.
    pub evidence: String,
}

/// The roles found on one skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct Roles {
    /// One entry per role found, in role order; a joint has at most one role.
    pub assigned: Vec<Assigned>,
    /// Up in the skeleton's rest pose (its world axes; unit).
    pub up: DVec3,
    /// The way the skeleton faces in its rest pose (unit, perpendicular to `up`).
    pub forward: DVec3,
    /// Joints recognised as control, IK or pole bones (left alone).
    pub controls: Vec<usize>,
    /// What was missing or contradictory (no neck, names that say the other side, …).
    pub notes: Vec<String>,
}

impl Roles {
    /// The joint with `role`.
    pub fn joint(&self, role: Role) -> Option<usize> {
        self.assigned.iter().find(|a| a.role == role).map(|a| a.joint)
    }

    /// The role of `joint`.
    pub fn role_of(&self, joint: usize) -> Option<Role> {
        self.assigned.iter().find(|a| a.joint == joint).map(|a| a.role)
    }

    /// The entry of `role`.
    pub fn get(&self, role: Role) -> Option<&Assigned> {
        self.assigned.iter().find(|a| a.role == role)
    }
}

/// What the skeleton's file knows besides the hierarchy.
#[derive(Debug, Clone, Copy, Default)]
pub struct RoleHints<'a> {
    /// Joints that carry skin weight `[J]` (a character); `None` for a motion's skeleton.
    pub deforming: Option<&'a [bool]>,
    /// A humanoid map from the file (VRM): `(VRM bone name, joint name)`.
    pub humanoid: &'a [(String, String)],
}

/// Shortest limb chain, as a share of the skeleton's size (short legs of IK rigs end at the
/// knee: 7% on a character with long ears).
const LIMB_LENGTH: f64 = 0.04;
/// Share of the limb's reach within which a mirrored joint counts as matched.
const MIRROR_TOLERANCE: f64 = 0.15;
/// Leg score (−cos between the legs and the spine axis) a biped needs.
const BIPED_SCORE: f64 = 0.5;

/// The skeleton as the inference reads it.
struct Rig<'a> {
    sk: &'a Skeleton,
    p: Vec<DVec3>,
    children: Vec<Vec<usize>>,
    names: Vec<NameInfo>,
    /// Takes part in the structure: neither control nor tip.
    active: Vec<bool>,
    tip: Vec<bool>,
    control: Vec<bool>,
    size: f64,
}

impl<'a> Rig<'a> {
    fn new(sk: &'a Skeleton, hints: &RoleHints) -> Rig<'a> {
        let n = sk.len();
        let p = sk.rest_positions();
        let children = sk.children();
        let names: Vec<NameInfo> = sk.names.iter().map(|s| read_name(s)).collect();
        let mut control = vec![false; n];
        let mut tip = vec![false; n];
        match hints.deforming.filter(|d| d.len() == n && d.iter().any(|&x| x)) {
            Some(deforming) => {
                let mut moves_skin = deforming.to_vec();
                for j in (0..n).rev() {
                    if let Some(q) = sk.parents[j] {
                        moves_skin[q] |= moves_skin[j];
                    }
                }
                for j in 0..n {
                    let parent_deforms = sk.parents[j].is_some_and(|q| deforming[q]);
                    if children[j].is_empty() && !deforming[j] && parent_deforms {
                        tip[j] = true;
                    } else if !moves_skin[j] {
                        control[j] = true;
                    }
                }
            }
            None => {
                for j in 0..n {
                    control[j] = names[j].control || sk.parents[j].is_some_and(|q| control[q]);
                    tip[j] = !control[j] && children[j].is_empty() && names[j].tip;
                }
            }
        }
        let active: Vec<bool> = (0..n).map(|j| !control[j] && !tip[j]).collect();
        let (lo, hi) = p.iter().zip(&active).filter(|(_, &a)| a).fold((DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)), |(lo, hi), (q, _)| (lo.min(*q), hi.max(*q)));
        let size = if lo.x <= hi.x { (hi - lo).max_element().max(1e-12) } else { 1.0 };
        Rig { sk, p, children, names, active, tip, control, size }
    }

    fn active_children(&self, j: usize) -> impl Iterator<Item = usize> + '_ {
        self.children[j].iter().copied().filter(|&k| self.active[k])
    }

    /// Active joints of the subtree of `j`, `j` first.
    fn subtree(&self, j: usize) -> Vec<usize> {
        let mut out = vec![j];
        let mut i = 0;
        while i < out.len() {
            let x = out[i];
            out.extend(self.active_children(x));
            i += 1;
        }
        out
    }

    fn is_ancestor(&self, a: usize, mut b: usize) -> bool {
        while let Some(q) = self.sk.parents[b] {
            if q == a {
                return true;
            }
            b = q;
        }
        false
    }

    fn lca(&self, a: usize, b: usize) -> Option<usize> {
        let mut seen = HashSet::new();
        let mut x = Some(a);
        while let Some(j) = x {
            seen.insert(j);
            x = self.sk.parents[j];
        }
        let mut y = Some(b);
        while let Some(j) = y {
            if seen.contains(&j) {
                return Some(j);
            }
            y = self.sk.parents[j];
        }
        None
    }

    /// Path from `a` down to its descendant `b`, both included.
    fn path(&self, a: usize, b: usize) -> Vec<usize> {
        let mut out = vec![b];
        let mut x = b;
        while x != a {
            match self.sk.parents[x] {
                Some(q) => {
                    out.push(q);
                    x = q;
                }
                None => break,
            }
        }
        out.reverse();
        out
    }

    /// The main path from `a`: at each joint the active child whose subtree scores best by
    /// `key` (highest), until a leaf.
    fn main_path(&self, a: usize, key: &dyn Fn(usize) -> f64) -> Vec<usize> {
        let mut out = vec![a];
        let mut x = a;
        loop {
            let best = self.active_children(x).map(|k| (k, self.subtree(k).into_iter().map(key).fold(f64::MIN, f64::max))).max_by(|a, b| a.1.total_cmp(&b.1));
            match best {
                Some((k, _)) => {
                    out.push(k);
                    x = k;
                }
                None => return out,
            }
        }
    }

    /// `path` with each joint dropped that sits at its successor's position (an offset or
    /// helper joint: the successor is the real articulation).
    fn collapse(&self, path: &[usize]) -> Vec<usize> {
        let eps = 1e-4 * self.size;
        let mut out: Vec<usize> = Vec::new();
        for (i, &j) in path.iter().enumerate() {
            if i + 1 < path.len() && (self.p[path[i + 1]] - self.p[j]).length() < eps {
                continue;
            }
            out.push(j);
        }
        out
    }

    fn centroid(&self, joints: &[usize]) -> DVec3 {
        joints.iter().map(|&j| self.p[j]).sum::<DVec3>() / joints.len().max(1) as f64
    }
}

/// A pair of mirrored sibling subtrees.
#[derive(Debug, Clone)]
struct Pair {
    parent: usize,
    members: [usize; 2],
    /// Unit normal of the mirror plane, from member 1 towards member 0.
    normal: DVec3,
    /// Mean mirror mismatch over the limb's reach.
    asymmetry: f64,
    /// Path length of the longer member's main chain.
    length: f64,
    /// Active joints of each member's chain.
    chain_joints: usize,
}

fn mirror(q: DVec3, mid: DVec3, n: DVec3) -> DVec3 {
    q - 2.0 * (q - mid).dot(n) * n
}

/// Step 2: mirrored sibling subtrees, outermost first.
fn symmetric_pairs(rig: &Rig) -> Vec<Pair> {
    let n = rig.sk.len();
    let mut pairs = Vec::new();
    for c in 0..n {
        let kids: Vec<usize> = rig.active_children(c).collect();
        for (i, &a) in kids.iter().enumerate() {
            for &b in &kids[i + 1..] {
                let (sa, sb) = (rig.subtree(a), rig.subtree(b));
                let (na, nb) = (sa.len(), sb.len());
                if na.abs_diff(nb) > 1.max(na.max(nb) / 4) {
                    continue;
                }
                let reach = |s: &[usize]| s.iter().map(|&j| (rig.p[j] - rig.p[c]).length()).fold(0.0, f64::max);
                let r = reach(&sa).max(reach(&sb));
                if r < 0.02 * rig.size {
                    continue;
                }
                let (ca, cb) = (rig.centroid(&sa), rig.centroid(&sb));
                if (ca - cb).length() < 1e-3 * rig.size {
                    continue;
                }
                let normal = (ca - cb).normalize();
                let mid = (ca + cb) / 2.0;
                let mismatch = |from: &[usize], to: &[usize]| {
                    from.iter().map(|&x| to.iter().map(|&y| (mirror(rig.p[x], mid, normal) - rig.p[y]).length()).fold(f64::MAX, f64::min)).sum::<f64>() / from.len() as f64
                };
                let asymmetry = mismatch(&sa, &sb).max(mismatch(&sb, &sa)) / r;
                if asymmetry > MIRROR_TOLERANCE {
                    continue;
                }
                let chain = |m: usize| rig.main_path(m, &|j| (rig.p[j] - rig.p[c]).length());
                let (pa, pb) = (chain(a), chain(b));
                let len = |path: &[usize]| path.windows(2).map(|w| (rig.p[w[1]] - rig.p[w[0]]).length()).sum::<f64>();
                pairs.push(Pair { parent: c, members: [a, b], normal, asymmetry, length: len(&pa).max(len(&pb)), chain_joints: pa.len().min(pb.len()) });
            }
        }
    }
    // Each limb in one pair, its best mirror (eight spider legs mirror each other pairwise).
    pairs.sort_by(|a, b| a.asymmetry.total_cmp(&b.asymmetry));
    let mut paired = HashSet::new();
    pairs.retain(|q| !paired.contains(&q.members[0]) && !paired.contains(&q.members[1]) && paired.insert(q.members[0]) && paired.insert(q.members[1]));
    // Outermost only: drop pairs inside a member of another pair (fingers, toes).
    let inside: Vec<bool> = pairs.iter().map(|q| pairs.iter().any(|o| o.members.iter().any(|&m| m == q.parent || rig.is_ancestor(m, q.parent)))).collect();
    pairs.into_iter().zip(inside).filter(|(_, i)| !i).map(|(p, _)| p).collect()
}

/// Step 3's choice: which pair are the legs, which the arms.
struct BodyPlan {
    legs: usize,
    arms: usize,
    up: DVec3,
    score: f64,
}

fn chain_end(rig: &Rig, member: usize, from: DVec3) -> DVec3 {
    let path = rig.main_path(member, &|j| (rig.p[j] - from).length());
    rig.p[*path.last().unwrap()]
}

/// Where a limb's chain leaves the body: its first joint away from the attachment (CMU's
/// `lhipjoint` sits on the root; the hip socket is its child).
fn limb_start(rig: &Rig, member: usize) -> DVec3 {
    let eps = 1e-4 * rig.size;
    let mut x = member;
    while let Some(parent) = rig.sk.parents[x] {
        if (rig.p[x] - rig.p[parent]).length() > eps {
            break;
        }
        match rig.active_children(x).next() {
            Some(k) if rig.active_children(x).count() == 1 => x = k,
            _ => break,
        }
    }
    rig.p[x]
}

/// Midpoint of a pair's limb starts.
fn pair_start(rig: &Rig, q: &Pair) -> DVec3 {
    (limb_start(rig, q.members[0]) + limb_start(rig, q.members[1])) / 2.0
}

/// How much the limb pair `q` points along `u` from its attachment (cos, mean of members).
fn pointing(rig: &Rig, q: &Pair, u: DVec3) -> f64 {
    q.members
        .iter()
        .map(|&m| {
            let from = limb_start(rig, m);
            let d = chain_end(rig, m, from) - from;
            if d.length() > 0.0 {
                d.normalize().dot(u)
            } else {
                0.0
            }
        })
        .sum::<f64>()
        / 2.0
}

fn word_share(rig: &Rig, q: &Pair, words: &[Word]) -> f64 {
    let s = rig.subtree(q.members[0]);
    s.iter().filter(|&&j| rig.names[j].word.is_some_and(|w| words.contains(&w))).count() as f64 / s.len() as f64
}

const LEG_WORDS: &[Word] = &[Word::Thigh, Word::Shin, Word::Foot, Word::Toe, Word::Hip];
const ARM_WORDS: &[Word] = &[Word::Clavicle, Word::Shoulder, Word::UpperArm, Word::Forearm, Word::Hand];

fn body_plan(rig: &Rig, limbs: &[Pair]) -> std::result::Result<BodyPlan, String> {
    let mut best: Option<BodyPlan> = None;
    for (li, l) in limbs.iter().enumerate() {
        for (ui, a) in limbs.iter().enumerate() {
            let axis = pair_start(rig, a) - pair_start(rig, l);
            if li == ui || axis.length() < 0.05 * rig.size {
                continue;
            }
            let u = axis.normalize();
            let legs = -pointing(rig, l, u);
            let arms_up = pointing(rig, a, u);
            let names = 0.2 * (word_share(rig, l, LEG_WORDS) + word_share(rig, a, ARM_WORDS) - word_share(rig, l, ARM_WORDS) - word_share(rig, a, LEG_WORDS));
            // Rigs hang the spine from the pelvis: the arms' attachment below the legs' one.
            let order = match rig.lca(l.parent, a.parent) {
                Some(x) if x != a.parent => 0.3,
                _ => 0.0,
            };
            // Arms are about as long as legs; eyes and ears are not.
            let short = if a.length < 0.4 * l.length { 1.0 } else { 0.0 };
            let score = legs - 2.0 * (arms_up - 0.5).max(0.0) + names + order - short;
            if best.as_ref().is_none_or(|b| score > b.score) {
                best = Some(BodyPlan { legs: li, arms: ui, up: u, score });
            }
        }
    }
    let describe = |q: &Pair| format!("'{}'/'{}'", rig.sk.names[q.members[0]], rig.sk.names[q.members[1]]);
    let found = format!("{} limb chains in {} mirrored pair{} ({})", 2 * limbs.len(), limbs.len(), if limbs.len() == 1 { "" } else { "s" }, limbs.iter().map(describe).collect::<Vec<_>>().join(", "));
    let Some(plan) = best else {
        return Err(if limbs.len() < 2 { format!("found {found}: a biped has two legs and two arms") } else { format!("found {found}, all hanging from one joint: no spine between legs and arms") });
    };
    let legs_score = -pointing(rig, &limbs[plan.legs], plan.up);
    if legs_score < BIPED_SCORE {
        return Err(format!(
            "found {found}; the best legs {} hang across the spine (cos {:.2} with it), not along it: a horizontal spine, not a biped",
            describe(&limbs[plan.legs]),
            -legs_score
        ));
    }
    // A third pair hanging like the legs, as long: more than two legs.
    let leg_like = limbs.iter().enumerate().filter(|&(i, q)| i != plan.arms && -pointing(rig, q, plan.up) > BIPED_SCORE && q.length > 0.5 * limbs[plan.legs].length).count();
    if leg_like > 1 {
        return Err(format!("found {found}; {} pairs hang like legs ({} legs): not a biped", leg_like, 2 * leg_like));
    }
    Ok(plan)
}

/// Step 4's result: which way the skeleton faces, how sure the votes are (0.5..=1), and which
/// evidence voted for it.
struct Facing {
    forward: DVec3,
    confidence: f64,
    evidence: String,
}

/// Infers the roles of `skeleton`'s joints (module docs). Errors with a `RetargetError` when
/// the skeleton is not a biped, saying what was found.
pub fn infer_roles(skeleton: &Skeleton, hints: &RoleHints) -> Result<Roles> {
    if !hints.humanoid.is_empty() {
        if let Some(roles) = roles_from_humanoid(skeleton, hints) {
            return Ok(roles);
        }
    }
    let rig = Rig::new(skeleton, hints);
    let pairs = symmetric_pairs(&rig);
    let limbs: Vec<Pair> = pairs.iter().filter(|q| q.chain_joints >= 2 && q.length >= LIMB_LENGTH * rig.size).cloned().collect();
    let plan = body_plan(&rig, &limbs).map_err(|why| Error::retarget(format!("{why} (pass a joint map with --map to retarget it anyway)")))?;
    let (legs, arms) = (&limbs[plan.legs], &limbs[plan.arms]);
    // Up: the legs' direction (feet to hips) weighs more than the spine's, which leans in
    // many rest poses.
    let legs_up = legs.members.iter().map(|&m| {
        let from = limb_start(&rig, m);
        (from - chain_end(&rig, m, from)).normalize_or_zero()
    }).sum::<DVec3>().normalize_or_zero();
    let up = (plan.up * 0.5 + legs_up).normalize_or(plan.up);
    let mut roles = Roles { assigned: Vec::new(), up, forward: DVec3::ZERO, controls: (0..skeleton.len()).filter(|&j| rig.control[j]).collect(), notes: Vec::new() };
    let mut taken = vec![false; skeleton.len()];
    let mut assign = |roles: &mut Roles, role: Role, joint: usize, confidence: f64, evidence: String| {
        if !taken[joint] {
            taken[joint] = true;
            roles.assigned.push(Assigned { role, joint, confidence: confidence.clamp(0.0, 1.0), evidence });
        }
    };
    let structure = (plan.score.min(1.2) / 1.2).clamp(0.3, 1.0);

    // The centre line.
    let pelvis = rig.lca(legs.parent, arms.parent).unwrap_or(legs.parent);
    let pelvis_name_ok = matches!(rig.names[pelvis].word, Some(Word::Pelvis));
    assign(&mut roles, Role::Pelvis, pelvis, structure, format!("legs {} and spine meet here{}", pair_text(&rig, legs), if pelvis_name_ok { "; name agrees" } else { "" }));
    let spine = if rig.is_ancestor(pelvis, arms.parent) { rig.path(pelvis, arms.parent)[1..].to_vec() } else { Vec::new() };
    let chest = arms.parent;
    if let Some((&last, rest)) = spine.split_last() {
        for (i, &j) in rest.iter().enumerate() {
            assign(&mut roles, Role::Spine(i as u8 + 1), j, structure, format!("spine joint {} of {} between pelvis and chest", i + 1, rest.len()));
        }
        assign(&mut roles, Role::Chest, last, structure, format!("the arms {} hang from it", pair_text(&rig, arms)));
    } else {
        roles.notes.push("no spine joint between the pelvis and the arms".into());
    }
    let neck_head = neck_chain(&rig, chest, arms, &spine, up);
    match neck_head.split_last() {
        Some((&head, neck)) => {
            for (i, &j) in neck.iter().enumerate() {
                assign(&mut roles, Role::Neck(i as u8 + 1), j, structure, format!("neck joint {} of {} above the chest", i + 1, neck.len()));
            }
            if neck.is_empty() {
                roles.notes.push("no neck: the head hangs from the chest".into());
            }
            assign(&mut roles, Role::Head, head, structure, "top of the chain up from the chest".to_string());
        }
        None => roles.notes.push("no head: nothing goes up from the chest".into()),
    }

    // Facing and sides.
    let lateral = {
        let mut n = legs.normal + arms.normal * legs.normal.dot(arms.normal).signum();
        n -= up * n.dot(up);
        n.normalize_or_zero()
    };
    let leg_chains: Vec<(usize, Vec<usize>)> = legs.members.iter().map(|&m| (m, leg_path(&rig, m, up))).collect();
    let facing = facing(&rig, &leg_chains, legs, arms, lateral, up, neck_head.last().copied());
    roles.forward = facing.forward;
    let left = up.cross(facing.forward);
    let side_of = |q: &Pair, m: usize| {
        let other = if q.members[0] == m { q.members[1] } else { q.members[0] };
        if (rig.centroid(&rig.subtree(m)) - rig.centroid(&rig.subtree(other))).dot(left) > 0.0 {
            Side::Left
        } else {
            Side::Right
        }
    };
    for q in [legs, arms] {
        for &m in &q.members {
            let s = side_of(q, m);
            if let Some(named) = rig.names[m].side {
                if named != s {
                    roles.notes.push(format!("'{}' is named {} but lies on the {} ({})", skeleton.names[m], side_word(named), side_word(s), facing.evidence));
                }
            }
        }
    }
    let side_conf = structure * facing.confidence;

    // Legs.
    let floor = (0..skeleton.len()).filter(|&j| !rig.control[j]).map(|j| rig.p[j].dot(up)).fold(f64::MAX, f64::min);
    let mut used: HashSet<usize> = roles.assigned.iter().map(|a| a.joint).collect();
    used.extend(neck_head.iter().copied());
    for (m, path) in &leg_chains {
        let s = side_of(legs, *m);
        let seg = label_leg(&rig, path, floor, up, left * if s == Side::Left { 1.0 } else { -1.0 }, &used);
        let conf = side_conf * seg.margin;
        for (role, j, why) in seg.roles(s) {
            let named = rig.names[j].word;
            let agree = named.is_some_and(|w| word_fits(role, w));
            assign(&mut roles, role, j, conf * if agree { 1.0 } else { 0.9 }, format!("{why}{}", if agree { "; name agrees" } else { "" }));
            used.insert(j);
        }
        roles.notes.extend(seg.notes.iter().map(|n| format!("{} leg: {n}", side_word(s))));
    }
    // Arms.
    for &m in &arms.members {
        let s = side_of(arms, m);
        let from = rig.p[chest];
        let path = rig.collapse(&rig.main_path(m, &|j| (rig.p[j] - from).length()));
        let seg = label_arm(&rig, &path, left, rig.p[pelvis]);
        let conf = side_conf * seg.margin;
        for (role, j, why) in seg.roles(s) {
            let agree = rig.names[j].word.is_some_and(|w| word_fits(role, w));
            assign(&mut roles, role, j, conf * if agree { 1.0 } else { 0.9 }, format!("{why}{}", if agree { "; name agrees" } else { "" }));
        }
        if let Some(hand) = seg.hand {
            for (role, j, why) in fingers(&rig, hand, s, facing.forward) {
                assign(&mut roles, role, j, conf * 0.8, why);
            }
        }
        roles.notes.extend(seg.notes.iter().map(|n| format!("{} arm: {n}", side_word(s))));
    }
    roles.assigned.sort_by_key(|a| a.role);
    Ok(roles)
}

fn side_word(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
    }
}

fn pair_text(rig: &Rig, q: &Pair) -> String {
    format!("'{}'/'{}'", rig.sk.names[q.members[0]], rig.sk.names[q.members[1]])
}

/// Whether a name's part word fits a role (evidence only).
fn word_fits(role: Role, w: Word) -> bool {
    match role {
        Role::Pelvis => w == Word::Pelvis,
        Role::Spine(_) | Role::Chest => w == Word::Spine,
        Role::Neck(_) => w == Word::Neck,
        Role::Head => w == Word::Head,
        Role::Hip(_) => w == Word::Hip,
        Role::Thigh(_) => matches!(w, Word::Thigh | Word::Hip),
        Role::Shin(_) => w == Word::Shin,
        Role::Foot(_) => w == Word::Foot,
        Role::Toe(_) => w == Word::Toe,
        Role::Clavicle(_) => matches!(w, Word::Clavicle | Word::Shoulder),
        Role::UpperArm(_) => matches!(w, Word::UpperArm | Word::Shoulder),
        Role::Forearm(_) => w == Word::Forearm,
        Role::Hand(_) => w == Word::Hand,
        Role::Finger(_, f, _) => w == Word::Finger(f),
    }
}

/// Neck and head: from the chest, the child (not an arm, not the spine) reaching highest,
/// then up while the chain goes up and does not branch.
fn neck_chain(rig: &Rig, chest: usize, arms: &Pair, spine: &[usize], up: DVec3) -> Vec<usize> {
    let base = rig.p[chest].dot(up);
    let height = |j: usize| rig.subtree(j).into_iter().map(|k| rig.p[k].dot(up) - base).fold(f64::MIN, f64::max);
    let start = rig.active_children(chest).filter(|k| !arms.members.contains(k) && !spine.contains(k)).map(|k| (k, height(k))).filter(|&(_, h)| h > 0.03 * rig.size).max_by(|a, b| a.1.total_cmp(&b.1));
    let Some((mut x, _)) = start else { return Vec::new() };
    let mut out = vec![x];
    loop {
        let kids: Vec<usize> = rig.active_children(x).collect();
        let branches = kids.iter().filter(|&&k| rig.subtree(k).iter().map(|&q| (rig.p[q] - rig.p[x]).length()).fold(0.0, f64::max) > 0.02 * rig.size).count();
        if kids.is_empty() || branches >= 2 {
            break;
        }
        let k = *kids.iter().max_by(|&&a, &&b| height(a).total_cmp(&height(b))).unwrap();
        let step = rig.p[k] - rig.p[x];
        if step.length() > 1e-4 * rig.size && step.dot(up) < 0.5 * step.length() {
            break;
        }
        out.push(k);
        x = k;
    }
    rig.collapse(&out)
}

/// The leg's main path from its pair member: towards the lowest point, coincident joints
/// collapsed.
fn leg_path(rig: &Rig, member: usize, up: DVec3) -> Vec<usize> {
    rig.collapse(&rig.main_path(member, &|j| -rig.p[j].dot(up)))
}

/// Votes for the facing direction (module docs, step 4).
fn facing(rig: &Rig, legs: &[(usize, Vec<usize>)], leg_pair: &Pair, arm_pair: &Pair, lateral: DVec3, up: DVec3, head: Option<usize>) -> Facing {
    let f0 = lateral.cross(up).normalize_or_zero();
    let mut votes: Vec<(&str, f64)> = Vec::new();
    let leg_len = leg_pair.length.max(1e-12);
    for (_, path) in legs {
        let (Some(&first), Some(&last)) = (path.first(), path.last()) else { continue };
        let line = rig.p[last] - rig.p[first];
        // Toes: the last segment of a chain that reaches the floor points forward.
        if path.len() >= 3 {
            let toe = rig.p[last] - rig.p[path[path.len() - 2]];
            if toe.dot(f0).abs() > 0.3 * toe.length() {
                votes.push(("toes", toe.dot(f0).signum()));
            }
        }
        // Knees: in front of the hip-ankle line.
        for &k in &path[1..path.len().saturating_sub(1)] {
            let t = if line.length_squared() > 0.0 { (rig.p[k] - rig.p[first]).dot(line) / line.length_squared() } else { 0.0 };
            if (0.2..0.8).contains(&t) {
                let off = (rig.p[k] - (rig.p[first] + line * t)).dot(f0);
                votes.push(("knees", 0.5 * off.signum() * (off.abs() / (0.02 * leg_len)).min(1.0)));
            }
        }
    }
    // Pole targets and face joints.
    for j in 0..rig.sk.len() {
        if rig.names[j].control && rig.sk.names[j].to_lowercase().contains("pole") {
            let near = legs.iter().flat_map(|(_, p)| p.iter().copied()).min_by(|&a, &b| (rig.p[a] - rig.p[j]).length().total_cmp(&(rig.p[b] - rig.p[j]).length()));
            if let Some(k) = near {
                votes.push(("pole targets", (rig.p[j] - rig.p[k]).dot(f0).signum() * 0.5));
            }
        }
    }
    if let Some(h) = head {
        for &k in &rig.subtree(h)[1..] {
            if matches!(rig.names[k].word, Some(Word::Other)) {
                let name = rig.sk.names[k].to_lowercase();
                if name.contains("eye") || name.contains("jaw") || name.contains("nose") {
                    votes.push(("face joints", (rig.p[k] - rig.p[h]).dot(f0).signum() * 0.5));
                }
            }
        }
    }
    // Names: the member named left should lie on the left.
    for q in [leg_pair, arm_pair] {
        let left0 = up.cross(f0);
        for (i, &m) in q.members.iter().enumerate() {
            let other = q.members[1 - i];
            if let Some(s) = rig.names[m].side {
                let on_left = (rig.centroid(&rig.subtree(m)) - rig.centroid(&rig.subtree(other))).dot(left0) > 0.0;
                let says_left = s == Side::Left;
                votes.push(("names", if on_left == says_left { 0.075 } else { -0.075 }));
            }
        }
    }
    let total: f64 = votes.iter().map(|v| v.1).sum();
    let sign = if total < 0.0 { -1.0 } else { 1.0 };
    let mut kinds: Vec<&str> = votes.iter().filter(|v| v.1 * sign > 0.0).map(|v| v.0).collect();
    kinds.dedup();
    let against: f64 = votes.iter().filter(|v| v.1 * sign < 0.0).map(|v| v.1.abs()).sum();
    let confidence = if votes.is_empty() { 0.5 } else { (total.abs() / (total.abs() + against + 0.05)).clamp(0.5, 1.0) };
    let kinds: Vec<&str> = kinds.into_iter().collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    Facing { forward: f0 * sign, confidence, evidence: if kinds.is_empty() { "no facing evidence".into() } else { format!("facing from the {}", kinds.join(", ")) } }
}

/// A labelled limb chain.
struct Segments {
    labels: Vec<(fn(Side) -> Role, usize, String)>,
    margin: f64,
    notes: Vec<String>,
    hand: Option<usize>,
}

impl Segments {
    fn roles(&self, s: Side) -> Vec<(Role, usize, String)> {
        self.labels.iter().map(|(r, j, why)| (r(s), *j, why.clone())).collect()
    }
}

/// Cost of the joints strictly between `a` and `b` on `path` not lying on the segment a→b
/// (twist joints lie on it).
fn off_segment(rig: &Rig, path: &[usize], a: usize, b: usize) -> f64 {
    let (pa, pb) = (rig.p[path[a]], rig.p[path[b]]);
    let d = pb - pa;
    path[a + 1..b]
        .iter()
        .map(|&x| {
            let v = rig.p[x] - pa;
            if d.length() == 0.0 || v.length() == 0.0 {
                return 0.0;
            }
            let angle = v.normalize().dot(d.normalize()).clamp(-1.0, 1.0).acos().to_degrees();
            if angle > 15.0 {
                1.0
            } else {
                0.0
            }
        })
        .sum()
}

/// Bend at path[i] in degrees (0: straight), from the neighbours.
fn bend(rig: &Rig, path: &[usize], i: usize) -> f64 {
    if i == 0 || i + 1 >= path.len() {
        return 0.0;
    }
    let (a, b) = (rig.p[path[i]] - rig.p[path[i - 1]], rig.p[path[i + 1]] - rig.p[path[i]]);
    if a.length() == 0.0 || b.length() == 0.0 {
        return 0.0;
    }
    a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees()
}

fn name_cost(rig: &Rig, j: usize, fits: &dyn Fn(Word) -> bool) -> f64 {
    let info = &rig.names[j];
    if info.twist {
        return 0.6;
    }
    match info.word {
        Some(w) if fits(w) => -0.35,
        Some(Word::Other) | None => 0.0,
        Some(_) => 0.25,
    }
}

/// Step 5 for a leg: the best split of `path` into hip bones, thigh, shin, foot, toe.
fn label_leg(rig: &Rig, path: &[usize], floor: f64, up: DVec3, outward: DVec3, used: &HashSet<usize>) -> Segments {
    let h = |j: usize| rig.p[j].dot(up) - floor;
    let n = path.len();
    let top = h(path[0]).max(1e-12);
    let mut best: Option<(f64, usize, usize, Option<usize>)> = None;
    let mut costs = Vec::new();
    for t in 0..n.min(3) {
        for k in t + 1..n {
            let thigh_height = h(path[t]).max(1e-12);
            for f in (k + 1..n).map(Some).chain([None]) {
                let mut c = 0.0;
                // Hip bones: little drop.
                for i in 0..t {
                    c += 2.0 * ((h(path[i]) - h(path[i + 1])) / top).max(0.0);
                }
                let thigh = rig.p[path[k]] - rig.p[path[t]];
                if thigh.length() == 0.0 || -thigh.dot(up) < 0.5 * thigh.length() {
                    c += 1.0;
                }
                c += off_segment(rig, path, t, k);
                // The knee: the first real bend after the thigh, if the leg has one.
                if let Some(first_bend) = (t + 1..n).find(|&i| bend(rig, path, i) >= 25.0) {
                    if first_bend != k && f != Some(first_bend) {
                        c += 0.7;
                    }
                }
                match f {
                    Some(f) => {
                        let shin = rig.p[path[f]] - rig.p[path[k]];
                        c += (thigh.length().max(1e-12) / shin.length().max(1e-12)).ln().abs();
                        c += off_segment(rig, path, k, f);
                        let rel = h(path[f]) / thigh_height;
                        c += 3.0 * (rel - 0.2).max(0.0);
                        // The ankle is the first joint near the floor.
                        if path[k + 1..f].iter().any(|&x| h(x) / thigh_height <= 0.2) {
                            c += 1.0;
                        }
                        c += name_cost(rig, path[f], &|w| w == Word::Foot);
                    }
                    None => {
                        // No ankle in the chain: only when nothing after the knee nears the floor.
                        if path[k..].iter().any(|&x| h(x) / thigh_height <= 0.2) {
                            c += 2.0;
                        }
                        if k + 1 < n {
                            c += 0.5 * (n - k - 1) as f64;
                        }
                    }
                }
                c += name_cost(rig, path[t], &|w| matches!(w, Word::Thigh | Word::Hip));
                c += name_cost(rig, path[k], &|w| w == Word::Shin);
                costs.push(c);
                if best.is_none_or(|b| c < b.0) {
                    best = Some((c, t, k, f));
                }
            }
        }
    }
    let mut seg = Segments { labels: Vec::new(), margin: 0.5, notes: Vec::new(), hand: None };
    let Some((c, t, k, f)) = best else {
        seg.notes.push("the chain is too short for a thigh and a shin".into());
        return seg;
    };
    costs.sort_by(f64::total_cmp);
    let second = costs.get(1).copied().unwrap_or(c + 1.0);
    seg.margin = (0.6 + 0.4 * ((second - c) / 0.5).min(1.0)).clamp(0.5, 1.0);
    if t > 0 {
        seg.labels.push((Role::Hip, path[t - 1], "short bone from the pelvis to the hip socket".into()));
    }
    seg.labels.push((Role::Thigh, path[t], "first long downward segment".into()));
    seg.labels.push((Role::Shin, path[k], "splits the leg into thigh and shin".into()));
    let ankle = match f {
        Some(f) => {
            // An IK foot that moves skin at the same place as the in-chain ankle takes the
            // role (the in-chain joint then follows the shin).
            let twin = (0..rig.sk.len()).find(|&j| rig.active[j] && !used.contains(&j) && !path.contains(&j) && rig.sk.parents[j].is_none_or(|q| !path.contains(&q)) && (rig.p[j] - rig.p[path[f]]).length() < 0.02 * rig.size);
            match twin {
                Some(j) => {
                    seg.labels.push((Role::Foot, j, format!("IK foot at the ankle '{}', parented to '{}'", rig.sk.names[path[f]], rig.sk.parents[j].map_or("(root)", |q| rig.sk.names[q].as_str()))));
                    Some(j)
                }
                None => {
                    seg.labels.push((Role::Foot, path[f], "first joint near the floor".into()));
                    Some(path[f])
                }
            }
        }
        None => {
            // An IK foot: a detached joint near the floor where the shin would end.
            let thigh = rig.p[path[k]] - rig.p[path[t]];
            // Where the shin ends: its tip joint if it has one, else a thigh's length on.
            let last = *path.last().unwrap();
            let tip = rig.children[last].iter().copied().find(|&x| rig.tip[x]).filter(|_| last == path[k]);
            let (expected, tolerance) = match tip {
                Some(x) => (rig.p[x], 0.2 * thigh.length()),
                None => (rig.p[path[k]] + thigh, 0.8 * thigh.length()),
            };
            let near = (0..rig.sk.len())
                .filter(|&j| rig.active[j] && !used.contains(&j) && !path.contains(&j) && !rig.is_ancestor(j, path[t]) && !rig.is_ancestor(path[t], j))
                .filter(|&j| h(j) <= 0.25 * h(path[t]).max(1e-12) && (rig.p[j] - rig.p[path[t]]).dot(outward) > -0.05 * rig.size)
                .map(|j| (j, (rig.p[j] - expected).length()))
                .filter(|&(_, d)| d < tolerance)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match near {
                Some((j, _)) => {
                    seg.labels.push((Role::Foot, j, format!("IK foot: parented to '{}', found where the shin ends", rig.sk.parents[j].map_or("(root)", |q| rig.sk.names[q].as_str()))));
                    Some(j)
                }
                None => {
                    seg.notes.push(format!("no foot joint: the chain ends at '{}'", rig.sk.names[*path.last().unwrap()]));
                    None
                }
            }
        }
    };
    if let Some(a) = ankle {
        // An IK foot that moves skin beside an in-chain joint at the same place takes the role
        // (the in-chain one follows the shin).
        let horizontal = |j: usize| {
            let d = rig.p[j] - rig.p[a];
            (d - up * d.dot(up)).length()
        };
        let toe = rig.collapse(&rig.main_path(a, &horizontal)).get(1).copied();
        match toe {
            Some(x) => seg.labels.push((Role::Toe, x, "continues the foot forward".into())),
            None => {
                let tip = rig.children[a].iter().copied().find(|&x| rig.tip[x]);
                match tip {
                    Some(x) => seg.labels.push((Role::Toe, x, "end tip of the foot".into())),
                    None => seg.notes.push("no toe joint".into()),
                }
            }
        }
    }
    seg
}

/// Step 5 for an arm: the best split of `path` into clavicle, upper arm, forearm, hand.
fn label_arm(rig: &Rig, path: &[usize], left: DVec3, centre: DVec3) -> Segments {
    let n = path.len();
    let lat = |j: usize| (rig.p[j] - centre).dot(left).abs();
    // A joint branches into fingers when it, or a joint at its place it was collapsed from
    // (CMU BVH: `LeftWrist` with the thumb, `lhand` with the fingers), has two children.
    let branch = |j: usize| {
        let mut count = rig.active_children(j).count();
        let mut x = j;
        while let Some(q) = rig.sk.parents[x].filter(|&q| (rig.p[q] - rig.p[j]).length() < 1e-4 * rig.size) {
            count += rig.active_children(q).count() - 1;
            x = q;
        }
        count >= 2
    };
    let reach = |j: usize| rig.subtree(j).into_iter().chain(rig.children[j].iter().copied().filter(|&k| rig.tip[k])).map(|k| (rig.p[k] - rig.p[j]).length()).fold(0.0, f64::max);
    let mut best: Option<(f64, Option<usize>, usize, usize, Option<usize>)> = None;
    let mut costs = Vec::new();
    for clav in [None, Some(0usize), Some(1)] {
        let first_u = clav.map_or(0, |c| c + 1);
        for u in first_u..3.min(n) {
            for e in u + 1..n {
                let first_branch = (e + 1..n).find(|&i| branch(path[i]));
                for w in (e + 1..n).map(Some).chain([None]) {
                    if let (Some(w), Some(b)) = (w, first_branch) {
                        if w > b {
                            continue;
                        }
                    }
                    let mut c = 0.0;
                    let l1 = (rig.p[path[e]] - rig.p[path[u]]).length().max(1e-12);
                    // Joints skipped between the clavicle and the upper arm, and helpers before.
                    c += (u - first_u) as f64 * 0.3 + clav.unwrap_or(0) as f64 * 0.1;
                    c += off_segment(rig, path, u, e);
                    match clav {
                        Some(ci) => {
                            let s = (rig.p[path[u]] - rig.p[path[ci]]).length();
                            if s > 0.8 * l1 || lat(path[ci]) > lat(path[u]) - 0.3 * s {
                                c += 1.0;
                            }
                            // A clavicle starts near the centre line and points sideways.
                            let bone = rig.p[path[ci + 1]] - rig.p[path[ci]];
                            let sideways = if bone.length() > 0.0 { bone.dot(left).abs() / bone.length() } else { 0.0 };
                            c += (1.0 - sideways) + lat(path[ci]) / lat(path[u]).max(1e-12);
                            c += name_cost(rig, path[ci], &|w| matches!(w, Word::Clavicle | Word::Shoulder));
                        }
                        None => {
                            if u > 0 {
                                c += 1.0;
                            }
                        }
                    }
                    match w {
                        Some(w) => {
                            let l2 = (rig.p[path[w]] - rig.p[path[e]]).length().max(1e-12);
                            c += (l1 / l2).ln().abs();
                            c += off_segment(rig, path, e, w);
                            let hand = reach(path[w]);
                            if hand > 0.0 {
                                c += (0.35 * l2 / hand).ln().max(0.0) + (hand / l2).ln().max(0.0);
                            }
                            c += name_cost(rig, path[w], &|x| x == Word::Hand);
                        }
                        None => {
                            c += 0.8;
                        }
                    }
                    c += name_cost(rig, path[u], &|x| matches!(x, Word::UpperArm | Word::Shoulder));
                    c += name_cost(rig, path[e], &|x| x == Word::Forearm);
                    costs.push(c);
                    if best.is_none_or(|b| c < b.0) {
                        best = Some((c, clav, u, e, w));
                    }
                }
            }
        }
    }
    let mut seg = Segments { labels: Vec::new(), margin: 0.5, notes: Vec::new(), hand: None };
    let Some((c, clav, u, e, w)) = best else {
        seg.notes.push("the chain is too short for an upper arm and a forearm".into());
        return seg;
    };
    costs.sort_by(f64::total_cmp);
    let second = costs.get(1).copied().unwrap_or(c + 1.0);
    seg.margin = (0.6 + 0.4 * ((second - c) / 0.5).min(1.0)).clamp(0.5, 1.0);
    match clav {
        Some(ci) => seg.labels.push((Role::Clavicle, path[ci], "short bone from the chest towards the shoulder".into())),
        None => seg.notes.push("no clavicle: the upper arm hangs from the chest".into()),
    }
    seg.labels.push((Role::UpperArm, path[u], "first of the arm's two long segments".into()));
    seg.labels.push((Role::Forearm, path[e], "splits the arm into upper arm and forearm".into()));
    match w {
        Some(w) => {
            seg.labels.push((Role::Hand, path[w], "where the forearm ends, before the fingers".into()));
            seg.hand = Some(path[w]);
        }
        None => seg.notes.push("no hand joint".into()),
    }
    seg
}

/// Fingers of the hand joint `hand`: its branches (after the palm's first branching point),
/// the thumb leaving the hand's axis most, the others ordered along `forward`.
fn fingers(rig: &Rig, hand: usize, s: Side, forward: DVec3) -> Vec<(Role, usize, String)> {
    // The palm: follow single children to the first branching joint.
    let mut at = hand;
    loop {
        let kids: Vec<usize> = rig.active_children(at).collect();
        if kids.len() == 1 {
            at = kids[0];
        } else {
            break;
        }
    }
    let finger_like = |j: &usize| !matches!(rig.names[*j].word, Some(Word::Other));
    // Fingers branch at `at`; a hand whose palm chain never branches (a mitten) is one finger.
    let branch_at = if rig.active_children(at).count() == 0 { hand } else { at };
    let roots: Vec<usize> = rig.active_children(branch_at).collect();
    let roots: Vec<usize> = roots.into_iter().filter(finger_like).collect();
    if roots.is_empty() {
        return Vec::new();
    }
    let chain = |r: usize| rig.collapse(&rig.main_path(r, &|j| (rig.p[j] - rig.p[hand]).length()));
    let chains: Vec<Vec<usize>> = roots.iter().map(|&r| chain(r)).collect();
    let end = |c: &Vec<usize>| rig.p[*c.last().unwrap()];
    let axis = chains.iter().map(|c| end(c) - rig.p[hand]).sum::<DVec3>().normalize_or_zero();
    let mut kinds: Vec<Option<Finger>> = chains.iter().map(|c| c.iter().find_map(|&j| match rig.names[j].word { Some(Word::Finger(f)) => Some(f), _ => None })).collect();
    let named: HashSet<Finger> = kinds.iter().flatten().copied().collect();
    let mut out = Vec::new();
    if named.len() != chains.len() {
        // Geometry: the thumb leaves the axis most; the rest ordered forward → back.
        kinds = vec![None; chains.len()];
        let angle = |c: &Vec<usize>| (end(c) - rig.p[hand]).normalize_or_zero().dot(axis).clamp(-1.0, 1.0).acos().to_degrees();
        let mut rest: Vec<usize> = (0..chains.len()).collect();
        if chains.len() >= 2 {
            let t = (0..chains.len()).max_by(|&a, &b| angle(&chains[a]).total_cmp(&angle(&chains[b]))).unwrap();
            if angle(&chains[t]) > 25.0 {
                kinds[t] = Some(Finger::Thumb);
                rest.retain(|&i| i != t);
            }
        }
        rest.sort_by(|&a, &b| (rig.p[chains[b][0]].dot(forward)).total_cmp(&rig.p[chains[a][0]].dot(forward)));
        let order: &[Finger] = match rest.len() {
            1 => &[Finger::Middle],
            2 => &[Finger::Index, Finger::Ring],
            3 => &[Finger::Index, Finger::Middle, Finger::Ring],
            _ => &[Finger::Index, Finger::Middle, Finger::Ring, Finger::Pinky],
        };
        for (i, &c) in rest.iter().enumerate().take(order.len()) {
            kinds[c] = Some(order[i]);
        }
    }
    for (c, kind) in chains.iter().zip(kinds) {
        let Some(kind) = kind else { continue };
        for (i, &j) in c.iter().enumerate().take(4) {
            out.push((Role::Finger(s, kind, i as u8 + 1), j, format!("{} finger, joint {} from the hand", kind.as_str(), i + 1)));
        }
    }
    out
}

/// dermis's role for each VRM humanoid bone (VRM 0.x and 1.0 share the names, except the
/// thumb's first bone: `ThumbProximal` in 0.x, `ThumbMetacarpal` in 1.0).
pub fn vrm_role(bone: &str) -> Option<Role> {
    use Role::*;
    let (side, rest) = if let Some(r) = bone.strip_prefix("left") {
        (Some(Side::Left), r)
    } else if let Some(r) = bone.strip_prefix("right") {
        (Some(Side::Right), r)
    } else {
        (None, bone)
    };
    Some(match (side, rest) {
        (None, "hips") => Pelvis,
        (None, "spine") => Spine(1),
        (None, "chest") => Spine(2),
        (None, "upperChest") => Chest,
        (None, "neck") => Neck(1),
        (None, "head") => Head,
        (Some(s), "UpperLeg") => Thigh(s),
        (Some(s), "LowerLeg") => Shin(s),
        (Some(s), "Foot") => Foot(s),
        (Some(s), "Toes") => Toe(s),
        (Some(s), "Shoulder") => Clavicle(s),
        (Some(s), "UpperArm") => UpperArm(s),
        (Some(s), "LowerArm") => Forearm(s),
        (Some(s), "Hand") => Hand(s),
        (Some(s), f) => {
            let (finger, seg) = [("Thumb", self::Finger::Thumb), ("Index", self::Finger::Index), ("Middle", self::Finger::Middle), ("Ring", self::Finger::Ring), ("Little", self::Finger::Pinky)].into_iter().find_map(|(w, k)| f.strip_prefix(w).map(|r| (k, r)))?;
            let i = match (finger, seg) {
                (self::Finger::Thumb, "Metacarpal") => 1,
                (self::Finger::Thumb, "Proximal") => 1,
                (_, "Proximal") => 1,
                (self::Finger::Thumb, "Intermediate") => 2,
                (_, "Intermediate") => 2,
                (self::Finger::Thumb, "Distal") => 3,
                (_, "Distal") => 3,
                _ => return None,
            };
            Finger(s, finger, i)
        }
        _ => return None,
    })
}

/// Roles from a VRM humanoid map; the chest is the highest spine role present.
fn roles_from_humanoid(skeleton: &Skeleton, hints: &RoleHints) -> Option<Roles> {
    let mut assigned: Vec<Assigned> = Vec::new();
    for (bone, joint) in hints.humanoid {
        let (Some(role), Some(j)) = (vrm_role(bone), skeleton.index_of(joint)) else { continue };
        if assigned.iter().any(|a| a.role == role || a.joint == j) {
            continue;
        }
        assigned.push(Assigned { role, joint: j, confidence: 1.0, evidence: format!("VRM humanoid bone '{bone}'") });
    }
    // VRM's chest/upperChest are spine roles; the highest present is dermis's chest.
    if !assigned.iter().any(|a| a.role == Role::Chest) {
        if let Some(a) = assigned.iter_mut().filter(|a| matches!(a.role, Role::Spine(_))).max_by_key(|a| a.role) {
            a.role = Role::Chest;
        }
    }
    let p = skeleton.rest_positions();
    let at = |r: Role| assigned.iter().find(|a| a.role == r).map(|a| p[a.joint]);
    let (hips, head) = (at(Role::Pelvis)?, at(Role::Head)?);
    let up = (head - hips).normalize_or_zero();
    let lateral = match (at(Role::Thigh(Side::Left)), at(Role::Thigh(Side::Right))) {
        (Some(l), Some(r)) => (l - r).normalize_or_zero(),
        _ => return None,
    };
    let forward = lateral.cross(up).normalize_or_zero();
    assigned.sort_by_key(|a| a.role);
    Some(Roles { assigned, up, forward, controls: Vec::new(), notes: Vec::new() })
}

