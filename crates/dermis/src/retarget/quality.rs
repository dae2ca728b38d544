//! Retarget quality, measured on the target, per clip: foot skating, floor penetration, limb
//! flexion against the source's, and bone-direction agreement.
//!
//! Plain data in, plain data out: a [`Retargeted`] result, the [`Motion`] it came from, the
//! limbs and feet to measure (joint indices, chosen by the caller, e.g. from the joint roles),
//! the character's rest floor height, and [`QualityOptions`]. [`retarget_quality`] returns a
//! [`RetargetQuality`]; [`retarget_quality_with_skin`] also measures penetration on posed skin
//! points (from [`foot_skin_points`]).
//!
//! Conventions: up is +Y on the character; lengths are in the character's units (metres for
//! the rigs dermis reads), speeds in those units per second (frame times from
//! [`Motion::time`], so unevenly keyed clips are timed right). Every length is also reported
//! as a share of the character's **leg length** `L` (thigh + shin at rest: the limbs that end
//! at a foot's ankle, averaged, or [`QualityOptions::leg_length`]), so that figures compare
//! across characters of any size, and the thresholds are given in leg lengths too.
//!
//! # Definitions
//! `p[f, j]` are the posed world joint positions of the character (`Retargeted::world`),
//! `q[f, i]` the source's (`Motion::world_transforms`), `p⁰[j]` the character's rest
//! positions, `t[f]` the frame times.
//!
//! * **Flexion** of a limb `(a, b, c)` at frame `f`: the angle between the upper bone
//!   `u = p[b] − p[a]` and the lower bone `v = p[c] − p[b]`, `θ = atan2(|u × v|, u·v)` in
//!   degrees: 0° straight, 90° a right angle, 180° folded back. It depends on the three joint
//!   positions only, not on the global orientation, the units or the bones' roll, so the
//!   character's and the source's compare with no axis conversion. **Error** per frame
//!   `e[f] = θₜ[f] − θₛ[f]` (positive: the character bends more); reported: mean `|e|`, max
//!   `|e|` and its frame, mean `e` (a bias), and the mean and max of each angle.
//! * **Lift** of a foot joint `j`: `p[f, j].y − p⁰[j].y`, its height above where it stands in
//!   the rest pose. The rest pose stands on the floor, so a planted foot's joints stand as high
//!   as they do at rest; the joints themselves sit well above the sole (ankles 5–16% of the leg,
//!   depending on the rig), so a band on the raw height above the floor would have to be set
//!   per rig, and the lift's is not. The foot's **contact joint** at frame `f` is the one of
//!   its ankle and toe joints with the lowest lift (the heel at heel strike, the toe at
//!   toe-off); its lift is the foot's lift `h[f]`.
//! * **Planted step** `(f − 1, f)`: both frames *low* (`h ≤ plant_height · L`) and the
//!   horizontal speed of frame `f`'s contact joint `k` over the step,
//!   `|d[f]| / (t[f] − t[f − 1])` with `d[f] = (p[f, k] − p[f − 1, k])` less its `y`, at most
//!   `plant_speed · L` per second. A frame is **planted** when it belongs to a planted step;
//!   a **plant** is a run of consecutive planted steps. A walking toe clears the floor by as
//!   little as 1–2 cm in its swing, so height alone cannot tell a plant; the speed does.
//! * **Skating**: the **drift** `D = Σ |d[f]|` over the planted steps (the path the contact
//!   travels), the mean drift speed `D / T` over their total duration `T`, the fastest planted
//!   step, and the **slide** `N = Σ_plants |Σ_{f ∈ plant} d[f]|` (how far each plant ends up
//!   from where it landed, summed). A perfectly planted foot has `D = N = 0`. Mocap jitter and
//!   the roll over heel and toe add to `D` (at 120 fps, half a millimetre of jitter per frame
//!   is 6 cm/s) but cancel in `N`. The speed threshold bounds what counts: a foot that slides
//!   faster, or hovers above the band, shows as fewer planted frames, not as more skating.
//! * **Source skating**: the same on the source's foot (the motion joints mapped to the
//!   ankle and toe, `Retargeted::mapping`), carried into the character's space as the
//!   retarget carries the hips, `s·A·q[f, i]` (`Retargeted::scale`, `Retargeted::axes`), with
//!   the same thresholds in the character's `L`. A BVH or ASF rest pose stands on no floor, so
//!   the source's standing heights are its joints' lowest over the clip. It is the baseline:
//!   what the clip itself drifts (markers, solver, the roll), and how often it plants. A
//!   character foot that plants much less often than the source's slides or hovers.
//! * **Floor penetration** at frame `f`: `max(0, floor − min_k p[f, k].y)` over the foot's
//!   joints (or its skin points, [`retarget_quality_with_skin`]), `floor` the character's rest
//!   floor height; reported: the deepest, its frame, the number of frames deeper than
//!   `penetration_tolerance · L`, and the lowest height reached (a foot hovering over the
//!   floor all clip long stays above 0). Joints sit inside the foot, so joint penetration
//!   flags only gross sinking; skin points measure what shows.
//! * **Bone-direction agreement**: the cosines of [`bone_direction_cosines`] (`[F·B]`, 1 when
//!   a character bone points exactly the way the source's bone gives it): mean, min (and which
//!   bone and frame), and the share of bone-frames at or above `aligned_cosine`.
//!
//! # Typical figures
//! CMU 131_01 (a walk, 120 fps) with the default options (tests/retarget_quality.rs): the
//! source's own feet plant in 56–58% of the frames and slide 1.7% of the leg per plant
//! (1.4 cm), drifting 9–12% of the leg per second while planted; on MakeHuman and the
//! procedural character the feet plant about as often and slide 1.5–2.1% per plant. Flexion
//! errors are 0 there: the retarget points every limb bone along the source's.

use glam::DVec3;

use super::{bone_direction_cosines, Retargeted};
use crate::character::Character;
use crate::error::{Error, Result};
use crate::motion::{check_times, Motion};
use crate::skeleton::roles::{Role, Roles, Side};

/// A three-joint limb, e.g. a knee: (thigh, shin, foot) joints on the character (`target`) and
/// on the source (`source`). Flexion is the angle at the middle joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Limb {
    /// What it is, e.g. `"left_knee"`.
    pub label: String,
    /// Character joints `[upper, middle, lower]`, e.g. hip, knee, ankle.
    pub target: [usize; 3],
    /// Source (motion) joints `[upper, middle, lower]`.
    pub source: [usize; 3],
}

/// A foot of the character: its ankle joint and, where the rig has one, its toe joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Foot {
    /// What it is, e.g. `"left_foot"`.
    pub label: String,
    /// Character ankle joint.
    pub ankle: usize,
    /// Character toe (ball of the foot) joint, if any.
    pub toe: Option<usize>,
}

/// Thresholds of the measures, in leg lengths `L` (module docs) so that they are unit-free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QualityOptions {
    /// The leg length `L` in character units; `None` (default): the mean rest length
    /// (upper + lower bone) of the limbs whose lower joint is a foot's ankle.
    pub leg_length: Option<f64>,
    /// A foot is low when its lift is at most this many `L` (default 0.08: 6.4 cm on a 0.8 m
    /// leg; a heel rises 20–30 cm in a walk's swing). Wide enough that a foot the retarget
    /// leaves hovering a few centimetres up (CesiumMan's left foot on CMU 131_01, 5% of its
    /// leg at the lowest) still plants, and its drift is measured.
    pub plant_height: f64,
    /// A step is planted when the contact joint moves at most this many `L` per second
    /// horizontally (default 0.3: 0.24 m/s on a 0.8 m leg, a fifth of a walk's speed and a
    /// tenth of a swinging foot's).
    pub plant_speed: f64,
    /// A frame counts as penetrating when deeper than this many `L` (default 0.001: a
    /// millimetre, below which the floor contact's rounding lies).
    pub penetration_tolerance: f64,
    /// A bone-frame counts as aligned at or above this cosine (default 0.99, 8.1°).
    pub aligned_cosine: f64,
}

impl Default for QualityOptions {
    fn default() -> Self {
        QualityOptions { leg_length: None, plant_height: 0.08, plant_speed: 0.3, penetration_tolerance: 0.001, aligned_cosine: 0.99 }
    }
}

/// Flexion of one limb, character against source, over the clip (degrees).
#[derive(Debug, Clone, PartialEq)]
pub struct LimbQuality {
    pub label: String,
    /// Mean of `|θₜ − θₛ|` over the frames.
    pub mean_abs_error_deg: f64,
    /// Largest `|θₜ − θₛ|`.
    pub max_abs_error_deg: f64,
    /// The (first) frame of the largest error.
    pub worst_frame: usize,
    /// Mean of `θₜ − θₛ`: positive when the character bends the limb more than the source.
    pub mean_error_deg: f64,
    /// Mean and largest flexion of the character's limb.
    pub mean_target_deg: f64,
    pub max_target_deg: f64,
    /// Mean and largest flexion of the source's limb.
    pub mean_source_deg: f64,
    pub max_source_deg: f64,
}

/// How far a foot goes below the floor over the clip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Penetration {
    /// The deepest below the floor, character units (0 when never below).
    pub max: f64,
    /// `max` in leg lengths.
    pub max_leg: f64,
    /// The (first) frame of `max`.
    pub worst_frame: usize,
    /// Frames deeper than [`QualityOptions::penetration_tolerance`].
    pub frames: usize,
    /// The lowest the foot comes over the clip, height above the floor (negative: `−max`):
    /// a foot that stays well above it never touches the floor.
    pub lowest: f64,
}

/// Skating of one foot over the clip (module docs for the definitions); lengths in character
/// units, and in leg lengths `L`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Skating {
    /// Frames that belong to a planted step.
    pub planted_frames: usize,
    /// Planted steps (pairs of consecutive frames) and their total duration `T`, seconds.
    pub planted_steps: usize,
    pub planted_seconds: f64,
    /// Plants: runs of consecutive planted steps (a walk plants each foot once a stride; one
    /// step over the speed threshold splits a plant in two).
    pub plants: usize,
    /// Drift `D`: the path the contact joint travels horizontally over the planted steps,
    /// units, and in leg lengths.
    pub drift: f64,
    pub drift_leg: f64,
    /// Mean drift speed `D / T` while planted, units per second (0 without planted steps),
    /// and in leg lengths per second.
    pub mean_speed: f64,
    pub mean_speed_leg: f64,
    /// The fastest planted step, units per second, and in leg lengths per second.
    pub max_speed: f64,
    pub max_speed_leg: f64,
    /// Slide `N`: the net horizontal displacement of each plant, summed over the plants,
    /// units, and in leg lengths. Jitter and the roll back and forth over heel and toe add to
    /// the drift but cancel here; what is left is where the foot ends up away from where it
    /// landed.
    pub slide: f64,
    pub slide_leg: f64,
    /// The lowest lift of the foot over the clip, units: below 0 it sinks below its standing
    /// height, above `plant_height · L` it never comes down to plant. (Always 0 on the source,
    /// whose standing heights are its lowest.)
    pub min_lift: f64,
}

/// Skating and penetration of one foot over the clip (module docs for the definitions).
#[derive(Debug, Clone, PartialEq)]
pub struct FootQuality {
    pub label: String,
    /// The character's foot skating.
    pub skating: Skating,
    /// The same measured on the source's foot, in the character's space (module docs,
    /// *Source skating*): what the clip itself drifts. `None` when the ankle is not mapped.
    pub source_skating: Option<Skating>,
    /// Penetration of the foot's joints.
    pub penetration: Penetration,
    /// Penetration of its skin points ([`retarget_quality_with_skin`]); `None` otherwise.
    pub skin_penetration: Option<Penetration>,
}

/// Summary of [`bone_direction_cosines`] over every mapped bone and frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoneAgreement {
    /// Mapped bones `B` (`Retargeted::bones`).
    pub bones: usize,
    /// Mean and smallest cosine over the `F·B` bone-frames.
    pub mean: f64,
    pub min: f64,
    /// Where the smallest is: index into `Retargeted::bones`, and frame.
    pub worst_bone: usize,
    pub worst_frame: usize,
    /// Share of bone-frames with cosine ≥ [`QualityOptions::aligned_cosine`] (0..=1).
    pub aligned_share: f64,
}

/// The quality of one retargeted clip.
#[derive(Debug, Clone, PartialEq)]
pub struct RetargetQuality {
    /// Frames measured `F`.
    pub frames: usize,
    /// The leg length `L` the relative figures use, character units; `None` when no foot
    /// was measured and none was given.
    pub leg_length: Option<f64>,
    /// One per limb, in the order given.
    pub limbs: Vec<LimbQuality>,
    /// One per foot, in the order given.
    pub feet: Vec<FootQuality>,
    /// `None` when the result has no mapped bones (a clip played on its own skeleton).
    pub bone_direction: Option<BoneAgreement>,
}

/// Measures a retargeted clip (module docs for the definitions).
///
/// * `result`: the retarget of `source` onto the character; `source`: the motion it came from
///   (same frames).
/// * `limbs`: limbs to compare, character and source joints; `feet`: character feet.
/// * `floor`: the character's rest floor height along +Y (e.g. the lowest bind-pose vertex).
///
/// # Errors
/// [`Error::Invalid`], before anything is measured, for: a result or source without whole
/// frames, frame counts that differ, transforms or times that are not finite, a joint index
/// out of range or repeated within a limb or foot, a result whose bones or mapping do not fit
/// the source, a `floor` or option that is not finite (or not positive where it must be),
/// feet without a leg length (no limb ends at an ankle and none is given), and, while
/// measuring, a limb bone of zero length at some frame (its flexion is undefined; the frame
/// is named).
pub fn retarget_quality(result: &Retargeted, source: &Motion, limbs: &[Limb], feet: &[Foot], floor: f64, options: &QualityOptions) -> Result<RetargetQuality> {
    measure(result, source, limbs, feet, None, floor, options)
}

/// [`retarget_quality`] with penetration also measured on skin points: `skin[k]` `[F·Pₖ]`
/// (frame-major, `Pₖ ≥ 1` points) are the posed points of `feet[k]`, e.g. from
/// [`foot_skin_points`]. Errors as [`retarget_quality`], and when `skin` does not hold one
/// non-empty whole-frame array of finite points per foot.
pub fn retarget_quality_with_skin(
    result: &Retargeted,
    source: &Motion,
    limbs: &[Limb],
    feet: &[Foot],
    skin: &[Vec<DVec3>],
    floor: f64,
    options: &QualityOptions,
) -> Result<RetargetQuality> {
    measure(result, source, limbs, feet, Some(skin), floor, options)
}

/// The posed skin points of a foot `[F·P]`, frame-major: the character's bind-pose vertices
/// with at least half their weight on the foot's ankle joint or its descendants (the toes),
/// posed by linear blend skinning with `skinning` `[F·J]` (`Retargeted::skinning`), each
/// vertex's weights normalised to sum 1. The same rule picks the points the retarget's floor
/// contact keeps above the floor.
///
/// # Errors
/// [`Error::Invalid`] for a character without weights, weights that do not fit its mesh or
/// skeleton, `skinning` that is not a non-empty whole number of `[J]` frames or not finite,
/// an ankle out of range, or no vertex that follows the foot.
pub fn foot_skin_points(character: &Character, skinning: &[glam::DMat4], foot: &Foot) -> Result<Vec<DVec3>> {
    let sk = &character.skeleton;
    let nj = sk.len();
    let ctx = |what: &str| format!("foot_skin_points.{what}");
    sk.validate()?;
    let Some(w) = &character.weights else {
        return Err(Error::invalid(ctx("character.weights"), format!("character '{}' has no skin weights to pick the foot's points by", character.name)));
    };
    w.validate(nj)?;
    let nv = character.mesh.positions.len();
    if w.num_vertices() != nv {
        return Err(Error::invalid(ctx("character.weights"), format!("{} weighted vertices for {nv} mesh vertices", w.num_vertices())));
    }
    if nj == 0 || skinning.is_empty() || !skinning.len().is_multiple_of(nj) {
        return Err(Error::invalid(ctx("skinning"), format!("{} transforms is not a whole, non-empty number of frames of {nj} joints", skinning.len())));
    }
    if let Some(i) = skinning.iter().position(|m| !m.is_finite()) {
        return Err(Error::invalid(ctx(&format!("skinning[frame {}, joint {}]", i / nj, i % nj)), "transform is not finite"));
    }
    if foot.ankle >= nj {
        return Err(Error::invalid(ctx("foot.ankle"), format!("joint {} does not exist (the character has {nj})", foot.ankle)));
    }
    // Joints in topological order: a joint follows the foot when it is the ankle or its
    // parent does.
    let mut in_foot = vec![false; nj];
    for j in 0..nj {
        in_foot[j] = j == foot.ankle || sk.parents[j].is_some_and(|p| in_foot[p]);
    }
    let mut points: Vec<(DVec3, Vec<(usize, f64)>)> = Vec::new();
    for (v, p) in character.mesh.positions.iter().enumerate() {
        let (idx, val) = w.vertex(v);
        let infl: Vec<(usize, f64)> = idx.iter().zip(val).filter(|(_, &x)| x > 0.0).map(|(&j, &x)| (j as usize, x as f64)).collect();
        let total: f64 = infl.iter().map(|&(_, x)| x).sum();
        let on_foot: f64 = infl.iter().filter(|&&(j, _)| in_foot[j]).map(|&(_, x)| x).sum();
        if total > 0.0 && on_foot >= 0.5 * total && p.is_finite() {
            points.push((p.as_dvec3(), infl.into_iter().map(|(j, x)| (j, x / total)).collect()));
        }
    }
    if points.is_empty() {
        return Err(Error::invalid(ctx("foot"), format!("no vertex of '{}' has half its weight on joint '{}' or below it", character.name, sk.names[foot.ankle])));
    }
    let mut out = Vec::with_capacity(skinning.len() / nj * points.len());
    for k in skinning.chunks_exact(nj) {
        out.extend(points.iter().map(|(p, infl)| infl.iter().map(|&(j, x)| x * k[j].transform_point3(*p)).sum::<DVec3>()));
    }
    Ok(out)
}

/// Flexion angle of a limb `[upper, middle, lower]` at every frame `[F]`, degrees (module
/// docs), from joint positions `positions` `[F·J]` frame-major, `J = joints`.
///
/// # Errors
/// [`Error::Invalid`] for `positions` that is not a non-empty whole number of frames or not
/// finite, a joint out of range or repeated, or a bone of zero length at some frame.
pub fn flexion_angles(positions: &[DVec3], joints: usize, limb: [usize; 3]) -> Result<Vec<f64>> {
    if joints == 0 || positions.is_empty() || !positions.len().is_multiple_of(joints) {
        return Err(Error::invalid("flexion_angles.positions", format!("{} positions is not a whole, non-empty number of frames of {joints} joints", positions.len())));
    }
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid(format!("flexion_angles.positions[frame {}, joint {}]", i / joints, i % joints), "position is not finite"));
    }
    check_triple("flexion_angles.limb", limb, joints)?;
    flexion_series(positions, joints, limb, "flexion_angles")
}

/// Indices in range and distinct (a repeated joint makes a zero-length bone).
fn check_triple(ctx: &str, joints: [usize; 3], count: usize) -> Result<()> {
    if let Some(k) = joints.iter().position(|&j| j >= count) {
        return Err(Error::invalid(format!("{ctx}[{k}]"), format!("joint {} does not exist (the skeleton has {count})", joints[k])));
    }
    if joints[0] == joints[1] || joints[1] == joints[2] || joints[0] == joints[2] {
        return Err(Error::invalid(ctx, format!("joints {joints:?} repeat a joint: a limb needs three")));
    }
    Ok(())
}

/// [`flexion_angles`] on validated positions; errors name `ctx`.
fn flexion_series(positions: &[DVec3], joints: usize, limb: [usize; 3], ctx: &str) -> Result<Vec<f64>> {
    let [a, b, c] = limb;
    let frames = positions.len() / joints;
    // A bone counts as zero below a billionth of the limb's extent: the angle of two such
    // vectors is rounding noise, whatever the units.
    let extent = (0..frames).flat_map(|f| limb.map(|j| positions[f * joints + j].abs().max_element())).fold(0.0, f64::max);
    let eps = 1e-9 * extent;
    (0..frames)
        .map(|f| {
            let p = |j: usize| positions[f * joints + j];
            let (u, v) = (p(b) - p(a), p(c) - p(b));
            for (bone, (from, to)) in [(u, (a, b)), (v, (b, c))] {
                if !(bone.length() > eps) {
                    return Err(Error::invalid(format!("{ctx}[frame {f}]"), format!("the bone from joint {from} to joint {to} has zero length: flexion is undefined")));
                }
            }
            Ok(u.cross(v).length().atan2(u.dot(v)).to_degrees())
        })
        .collect()
}

/// Checks every input [`measure`] reads; returns the frame times `[F]`.
fn validate(result: &Retargeted, source: &Motion, limbs: &[Limb], feet: &[Foot], skin: Option<&[Vec<DVec3>]>, floor: f64, options: &QualityOptions) -> Result<Vec<f64>> {
    let ctx = |what: &str| format!("retarget_quality.{what}");
    let target = &result.motion.skeleton;
    target.validate()?;
    source.skeleton.validate()?;
    let (nj, ns) = (target.len(), source.skeleton.len());
    let frames = result.motion.num_frames();
    if nj == 0 || frames == 0 || result.motion.local.len() != frames * nj {
        return Err(Error::invalid(ctx("result.motion"), format!("{} transforms for {nj} joints: no whole frame", result.motion.local.len())));
    }
    if result.world.len() != frames * nj {
        return Err(Error::invalid(ctx("result.world"), format!("{} transforms for {frames} frames of {nj} joints", result.world.len())));
    }
    if let Some(i) = result.world.iter().position(|m| !m.is_finite()) {
        return Err(Error::invalid(ctx(&format!("result.world[frame {}, joint {}]", i / nj, i % nj)), "transform is not finite"));
    }
    if ns == 0 || source.local.len() != source.num_frames() * ns {
        return Err(Error::invalid(ctx("source.local"), format!("{} transforms for {ns} joints: no whole frame", source.local.len())));
    }
    if source.num_frames() != frames {
        return Err(Error::invalid(ctx("source"), format!("{} frames, the result has {frames}: not the motion it was retargeted from", source.num_frames())));
    }
    if let Some(i) = source.local.iter().position(|m| !m.is_finite()) {
        return Err(Error::invalid(ctx(&format!("source.local[frame {}, joint {}]", i / ns, i % ns)), "transform is not finite"));
    }
    // The bones and the mapping index both skeletons: a result from another source would
    // read past it.
    if let Some(&(j, i)) = result.mapping.iter().find(|&&(j, i)| j >= nj || i >= ns) {
        return Err(Error::invalid(ctx("result.mapping"), format!("pair ({j}, {i}) does not fit {nj} character and {ns} source joints")));
    }
    if let Some(b) = result.bones.iter().find(|b| b.joint >= nj || b.child >= nj || b.source_joint >= ns || b.source_child >= ns) {
        return Err(Error::invalid(ctx("result.bones"), format!("bone {}→{} (source {}→{}) does not fit {nj} character and {ns} source joints", b.joint, b.child, b.source_joint, b.source_child)));
    }
    if !result.bones.is_empty() && result.reference.len() != ns {
        return Err(Error::invalid(ctx("result.reference"), format!("{} transforms for {ns} source joints", result.reference.len())));
    }
    if let Some(i) = result.reference.iter().position(|m| !m.is_finite()) {
        return Err(Error::invalid(ctx(&format!("result.reference[{i}]")), "transform is not finite"));
    }
    if !result.axes.is_finite() {
        return Err(Error::invalid(ctx("result.axes"), "not finite"));
    }
    // The source's feet are carried into the character's space by it (source skating).
    if !(result.scale.is_finite() && result.scale > 0.0) {
        return Err(Error::invalid(ctx("result.scale"), format!("{} is not a positive scale", result.scale)));
    }
    let times: Vec<f64> = match &result.motion.times {
        Some(t) if t.len() != frames => return Err(Error::invalid(ctx("result.motion.times"), format!("{} times for {frames} frames", t.len()))),
        Some(t) => {
            check_times(t, &ctx("result.motion.times"))?;
            t.clone()
        }
        None if !(result.motion.fps.is_finite() && result.motion.fps > 0.0) => return Err(Error::invalid(ctx("result.motion.fps"), format!("{} is not a positive frame rate", result.motion.fps))),
        None => (0..frames).map(|f| result.motion.time(f)).collect(),
    };
    for (k, l) in limbs.iter().enumerate() {
        check_triple(&ctx(&format!("limbs[{k}] '{}'.target", l.label)), l.target, nj)?;
        check_triple(&ctx(&format!("limbs[{k}] '{}'.source", l.label)), l.source, ns)?;
    }
    for (k, f) in feet.iter().enumerate() {
        let c = ctx(&format!("feet[{k}] '{}'", f.label));
        if f.ankle >= nj {
            return Err(Error::invalid(format!("{c}.ankle"), format!("joint {} does not exist (the character has {nj})", f.ankle)));
        }
        match f.toe {
            Some(t) if t >= nj => return Err(Error::invalid(format!("{c}.toe"), format!("joint {t} does not exist (the character has {nj})"))),
            Some(t) if t == f.ankle => return Err(Error::invalid(format!("{c}.toe"), format!("joint {t} is the ankle too"))),
            _ => {}
        }
    }
    if let Some(skin) = skin {
        if skin.len() != feet.len() {
            return Err(Error::invalid(ctx("skin"), format!("{} point arrays for {} feet", skin.len(), feet.len())));
        }
        for (k, s) in skin.iter().enumerate() {
            if s.is_empty() || !s.len().is_multiple_of(frames) {
                return Err(Error::invalid(ctx(&format!("skin[{k}]")), format!("{} points is not a whole, non-empty number of frames of {frames}", s.len())));
            }
            if let Some(i) = s.iter().position(|p| !p.is_finite()) {
                let np = s.len() / frames;
                return Err(Error::invalid(ctx(&format!("skin[{k}][frame {}, point {}]", i / np, i % np)), "point is not finite"));
            }
        }
    }
    if !floor.is_finite() {
        return Err(Error::invalid(ctx("floor"), format!("{floor} is not finite")));
    }
    for (name, x) in [("plant_height", options.plant_height), ("plant_speed", options.plant_speed), ("penetration_tolerance", options.penetration_tolerance)] {
        if !(x.is_finite() && x >= 0.0) {
            return Err(Error::invalid(ctx(&format!("options.{name}")), format!("{x} is not a finite non-negative share of the leg length")));
        }
    }
    if !(options.aligned_cosine.is_finite() && (-1.0..=1.0).contains(&options.aligned_cosine)) {
        return Err(Error::invalid(ctx("options.aligned_cosine"), format!("{} is not a cosine in [-1, 1]", options.aligned_cosine)));
    }
    if let Some(l) = options.leg_length {
        if !(l.is_finite() && l > 0.0) {
            return Err(Error::invalid(ctx("options.leg_length"), format!("{l} is not a positive length")));
        }
    }
    Ok(times)
}

/// The leg length `L`: the option, else the mean rest length of the limbs ending at a foot's
/// ankle; `None` when there are no feet to need it.
fn leg_length(result: &Retargeted, limbs: &[Limb], feet: &[Foot], options: &QualityOptions) -> Result<Option<f64>> {
    if options.leg_length.is_some() || feet.is_empty() {
        return Ok(options.leg_length);
    }
    let rest = result.motion.skeleton.rest_positions();
    let legs: Vec<f64> = limbs
        .iter()
        .filter(|l| feet.iter().any(|f| f.ankle == l.target[2]))
        .map(|l| {
            let [a, b, c] = l.target.map(|j| rest[j]);
            (b - a).length() + (c - b).length()
        })
        .collect();
    if legs.is_empty() {
        return Err(Error::invalid("retarget_quality.options.leg_length", format!("no limb ends at the ankle of '{}': pass a limb (hip, knee, ankle) or the leg length", feet[0].label)));
    }
    let leg = legs.iter().sum::<f64>() / legs.len() as f64;
    if !(leg.is_finite() && leg > 0.0) {
        return Err(Error::invalid("retarget_quality.limbs", format!("the legs' rest length is {leg}: pass the leg length")));
    }
    Ok(Some(leg))
}

fn measure(result: &Retargeted, source: &Motion, limbs: &[Limb], feet: &[Foot], skin: Option<&[Vec<DVec3>]>, floor: f64, options: &QualityOptions) -> Result<RetargetQuality> {
    let times = validate(result, source, limbs, feet, skin, floor, options)?;
    let leg = leg_length(result, limbs, feet, options)?;
    let (nj, ns, frames) = (result.motion.skeleton.len(), source.skeleton.len(), times.len());
    let target_pos: Vec<DVec3> = result.world.iter().map(|m| m.w_axis.truncate()).collect();
    let source_pos = source.joint_positions();
    if let Some(i) = source_pos.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid(format!("retarget_quality.source[frame {}, joint {}]", i / ns, i % ns), "posed position is not finite"));
    }
    let limbs = limbs
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let t = flexion_series(&target_pos, nj, l.target, &format!("retarget_quality.limbs[{k}] '{}' on the character", l.label))?;
            let s = flexion_series(&source_pos, ns, l.source, &format!("retarget_quality.limbs[{k}] '{}' on the source", l.label))?;
            Ok(limb_quality(&l.label, &t, &s))
        })
        .collect::<Result<Vec<_>>>()?;
    let rest_y: Vec<f64> = result.motion.skeleton.rest_positions().iter().map(|p| p.y).collect();
    let feet = feet
        .iter()
        .enumerate()
        .map(|(k, foot)| {
            // `leg` is Some whenever there are feet (leg_length errs otherwise).
            let leg = leg.unwrap_or(1.0);
            let joints: Vec<usize> = std::iter::once(foot.ankle).chain(foot.toe).collect();
            let standing: Vec<f64> = joints.iter().map(|&j| rest_y[j]).collect();
            let lowest = target_pos.chunks_exact(nj).map(|p| joints.iter().map(|&j| p[j].y).fold(f64::MAX, f64::min));
            let skin_penetration = skin.map(|skin| {
                let s = &skin[k];
                let lowest = s.chunks_exact(s.len() / frames).map(|frame| frame.iter().map(|p| p.y).fold(f64::MAX, f64::min));
                penetration(lowest, floor, leg, options)
            });
            FootQuality {
                label: foot.label.clone(),
                skating: skating(&target_pos, nj, &joints, &standing, &times, leg, options),
                source_skating: source_skating(result, foot, &source_pos, ns, &times, leg, options),
                penetration: penetration(lowest, floor, leg, options),
                skin_penetration,
            }
        })
        .collect();
    let bone_direction = bone_agreement(result, source, options);
    Ok(RetargetQuality { frames, leg_length: leg, limbs, feet, bone_direction })
}

/// Compares two flexion series `[F]` (degrees).
fn limb_quality(label: &str, target: &[f64], source: &[f64]) -> LimbQuality {
    let n = target.len() as f64;
    let mean = |x: &[f64]| x.iter().sum::<f64>() / n;
    let max = |x: &[f64]| x.iter().copied().fold(f64::MIN, f64::max);
    let error: Vec<f64> = target.iter().zip(source).map(|(t, s)| t - s).collect();
    let (worst_frame, max_abs) = error.iter().map(|e| e.abs()).enumerate().fold((0, -1.0), |a, (f, e)| if e > a.1 { (f, e) } else { a });
    LimbQuality {
        label: label.to_string(),
        mean_abs_error_deg: error.iter().map(|e| e.abs()).sum::<f64>() / n,
        max_abs_error_deg: max_abs,
        worst_frame,
        mean_error_deg: mean(&error),
        mean_target_deg: mean(target),
        max_target_deg: max(target),
        mean_source_deg: mean(source),
        max_source_deg: max(source),
    }
}

/// Penetration from the lowest height of a foot per frame.
fn penetration(lowest: impl Iterator<Item = f64>, floor: f64, leg: f64, options: &QualityOptions) -> Penetration {
    let tolerance = options.penetration_tolerance * leg;
    let (mut max, mut worst_frame, mut frames, mut lowest_y) = (0.0, 0, 0, f64::MAX);
    for (f, y) in lowest.enumerate() {
        lowest_y = lowest_y.min(y);
        let depth = (floor - y).max(0.0);
        if depth > max {
            (max, worst_frame) = (depth, f);
        }
        if depth > tolerance {
            frames += 1;
        }
    }
    Penetration { max, max_leg: max / leg, worst_frame, frames, lowest: lowest_y - floor }
}

/// Skating of a foot (module docs) whose joints `joints` (ankle first) have positions `pos`
/// `[F·N]` frame-major and standing heights `standing` (one per joint of `joints`), at frame
/// times `times` `[F]`, with thresholds in leg lengths `leg`.
fn skating(pos: &[DVec3], n: usize, joints: &[usize], standing: &[f64], times: &[f64], leg: f64, options: &QualityOptions) -> Skating {
    let frames = times.len();
    let at = |f: usize, j: usize| pos[f * n + j];
    // Contact joint and lift per frame; ties go to the ankle (listed first).
    let contact: Vec<(usize, f64)> = (0..frames)
        .map(|f| joints.iter().zip(standing).map(|(&j, &h0)| (j, at(f, j).y - h0)).fold((joints[0], f64::MAX), |a, b| if b.1 < a.1 { b } else { a }))
        .collect();
    let low: Vec<bool> = contact.iter().map(|&(_, h)| h <= options.plant_height * leg).collect();
    let speed_limit = options.plant_speed * leg;
    let mut planted = vec![false; frames];
    let (mut steps, mut seconds, mut drift, mut max_speed) = (0, 0.0, 0.0, 0.0f64);
    // The plant under way: the vector sum of its steps' displacements.
    let (mut plant, mut plants, mut slide): (Option<DVec3>, usize, f64) = (None, 0, 0.0);
    for f in 1..frames {
        // The contact joint of the later frame, at both frames: the drift of one point, even
        // where the contact passes from heel to toe between the two.
        let k = contact[f].0;
        let step = (at(f, k) - at(f - 1, k)).with_y(0.0);
        let dt = times[f] - times[f - 1];
        let speed = step.length() / dt;
        if low[f - 1] && low[f] && speed <= speed_limit {
            steps += 1;
            seconds += dt;
            drift += step.length();
            max_speed = max_speed.max(speed);
            planted[f - 1] = true;
            planted[f] = true;
            plant = Some(plant.unwrap_or(DVec3::ZERO) + step);
        } else if let Some(net) = plant.take() {
            plants += 1;
            slide += net.length();
        }
    }
    if let Some(net) = plant {
        plants += 1;
        slide += net.length();
    }
    let mean_speed = if seconds > 0.0 { drift / seconds } else { 0.0 };
    Skating {
        planted_frames: planted.iter().filter(|&&p| p).count(),
        planted_steps: steps,
        planted_seconds: seconds,
        plants,
        drift,
        drift_leg: drift / leg,
        mean_speed,
        mean_speed_leg: mean_speed / leg,
        max_speed,
        max_speed_leg: max_speed / leg,
        slide,
        slide_leg: slide / leg,
        min_lift: contact.iter().map(|&(_, h)| h).fold(f64::MAX, f64::min),
    }
}

/// The source's skating for a character foot (module docs, *Source skating*): its mapped
/// ankle and toe joints, carried into the character's space as the retarget carries the hips
/// (`s·A·q`), standing at their lowest over the clip. `source_pos` `[F·S]`.
fn source_skating(result: &Retargeted, foot: &Foot, source_pos: &[DVec3], ns: usize, times: &[f64], leg: f64, options: &QualityOptions) -> Option<Skating> {
    let mapped = |j: usize| result.mapping.iter().find(|&&(t, _)| t == j).map(|&(_, i)| i);
    let ankle = mapped(foot.ankle)?;
    let joints: Vec<usize> = std::iter::once(ankle).chain(foot.toe.and_then(mapped).filter(|&i| i != ankle)).collect();
    // Only the foot's joints are carried over, as [F·N] with N = joints.len().
    let carried: Vec<DVec3> = source_pos.chunks_exact(ns).flat_map(|frame| joints.iter().map(|&i| result.scale * (result.axes * frame[i]))).collect();
    let n = joints.len();
    let standing: Vec<f64> = (0..n).map(|k| carried.iter().skip(k).step_by(n).map(|p| p.y).fold(f64::MAX, f64::min)).collect();
    Some(skating(&carried, n, &(0..n).collect::<Vec<_>>(), &standing, times, leg, options))
}

/// Summary of [`bone_direction_cosines`]; `None` without mapped bones.
fn bone_agreement(result: &Retargeted, source: &Motion, options: &QualityOptions) -> Option<BoneAgreement> {
    let nb = result.bones.len();
    if nb == 0 {
        return None;
    }
    let cos = bone_direction_cosines(result, source);
    let (worst, min) = cos.iter().copied().enumerate().fold((0, f64::MAX), |a, (i, c)| if c < a.1 { (i, c) } else { a });
    Some(BoneAgreement {
        bones: nb,
        mean: cos.iter().sum::<f64>() / cos.len() as f64,
        min,
        worst_bone: worst % nb,
        worst_frame: worst / nb,
        aligned_share: cos.iter().filter(|&&c| c >= options.aligned_cosine).count() as f64 / cos.len() as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::retarget::play_on_own_skeleton;
    use crate::skeleton::Skeleton;
    use glam::{DMat4, DQuat};

    /// Film rate: 1 cm per frame is 0.24 m/s, a planted slide (0.27 leg lengths per second).
    const FPS: f64 = 24.0;

    /// A leg: root (pelvis) → hip → knee → ankle → toe; thigh and shin 0.45 m each, the ankle
    /// 0.08 m above the floor y = 0 at rest, the toe 0.12 m ahead of it at 0.03 m.
    fn leg_skeleton() -> Skeleton {
        let names = ["root", "hip", "knee", "ankle", "toe"].map(String::from).to_vec();
        let rest = [DVec3::new(0.0, 0.98, 0.0), DVec3::new(0.0, 0.0, 0.0), DVec3::new(0.0, -0.45, 0.0), DVec3::new(0.0, -0.45, 0.0), DVec3::new(0.0, -0.05, 0.12)];
        Skeleton::new(names, vec![None, Some(0), Some(1), Some(2), Some(3)], rest.iter().map(|&t| DMat4::from_translation(t)).collect()).unwrap()
    }

    /// The leg's motion: per frame the root's translation and the knee's bend (radians, about X).
    fn leg_motion(frames: &[(DVec3, f64)]) -> Motion {
        let s = leg_skeleton();
        let mut local = Vec::new();
        for &(root, knee) in frames {
            local.push(DMat4::from_translation(root));
            local.push(s.rest_local[1]);
            local.push(s.rest_local[2] * DMat4::from_quat(DQuat::from_rotation_x(knee)));
            local.extend_from_slice(&s.rest_local[3..]);
        }
        Motion::new(s, FPS, local).unwrap()
    }

    fn own(motion: &Motion) -> Retargeted {
        let s = &motion.skeleton;
        let character = Character::new("leg", Default::default(), s.clone(), s.rest_world().iter().map(|m| m.inverse()).collect(), None);
        play_on_own_skeleton(motion, &character).unwrap()
    }

    fn knee() -> Limb {
        Limb { label: "knee".into(), target: [1, 2, 3], source: [1, 2, 3] }
    }

    fn foot() -> Foot {
        Foot { label: "foot".into(), ankle: 3, toe: Some(4) }
    }

    #[test]
    fn flexion_is_the_angle_between_the_bones() {
        let angles = [0.0, 30.0, 90.0, 150.0];
        let m = leg_motion(&angles.map(|a: f64| (DVec3::new(0.0, 0.98, 0.0), a.to_radians())));
        let got = flexion_angles(&m.joint_positions(), 5, [1, 2, 3]).unwrap();
        for (g, want) in got.iter().zip(angles) {
            assert!((g - want).abs() < 1e-9, "{g} vs {want}");
        }
        // A turn of the whole leg changes no flexion; scaling the units neither.
        let turned: Vec<DVec3> = m.joint_positions().iter().map(|p| DQuat::from_rotation_z(0.7) * *p * 2.54).collect();
        let again = flexion_angles(&turned, 5, [1, 2, 3]).unwrap();
        assert!(got.iter().zip(&again).all(|(a, b)| (a - b).abs() < 1e-9));
    }

    #[test]
    fn flexion_refuses_bad_limbs() {
        let p = leg_motion(&[(DVec3::ZERO, 0.0)]).joint_positions();
        assert!(flexion_angles(&p, 5, [1, 2, 5]).unwrap_err().to_string().contains("limb[2]"));
        assert!(flexion_angles(&p, 5, [1, 1, 3]).is_err());
        assert!(flexion_angles(&p[..4], 5, [1, 2, 3]).is_err());
        // root and hip coincide: a zero bone.
        assert!(flexion_angles(&p, 5, [0, 1, 2]).unwrap_err().to_string().contains("zero length"));
        let mut nan = p.clone();
        nan[2].x = f64::NAN;
        assert!(flexion_angles(&nan, 5, [1, 2, 3]).unwrap_err().to_string().contains("joint 2"));
    }

    #[test]
    fn a_sliding_planted_foot_skates_by_its_slide() {
        // Ten frames on the floor sliding 1 cm per frame along Z, then ten in the air (lifted
        // 0.2 m) sliding the same: only the first nine steps count.
        let mut frames: Vec<(DVec3, f64)> = (0..10).map(|f| (DVec3::new(0.0, 0.98, 0.01 * f as f64), 0.0)).collect();
        frames.extend((10..20).map(|f| (DVec3::new(0.0, 1.18, 0.01 * f as f64), 0.0)));
        let m = leg_motion(&frames);
        let q = retarget_quality(&own(&m), &m, &[knee()], &[foot()], 0.0, &QualityOptions::default()).unwrap();
        assert!((q.leg_length.unwrap() - 0.9).abs() < 1e-12);
        let f = &q.feet[0].skating;
        assert_eq!((f.planted_frames, f.planted_steps), (10, 9));
        assert!((f.drift - 0.09).abs() < 1e-12, "{}", f.drift);
        assert!((f.planted_seconds - 9.0 / FPS).abs() < 1e-12);
        assert!((f.mean_speed - 0.24).abs() < 1e-9 && (f.max_speed - 0.24).abs() < 1e-9);
        assert!((f.mean_speed_leg - 0.24 / 0.9).abs() < 1e-9 && (f.drift_leg - 0.1).abs() < 1e-12);
        // One plant, sliding straight: the slide is the drift.
        assert!(f.plants == 1 && (f.slide - 0.09).abs() < 1e-12 && (f.slide_leg - 0.1).abs() < 1e-12, "{f:?}");
        assert!(f.min_lift.abs() < 1e-12);
        // The source is the clip itself, standing where its feet come lowest: the same figures.
        let s = q.feet[0].source_skating.unwrap();
        assert!((s.drift - f.drift).abs() < 1e-12 && s.planted_steps == f.planted_steps && s.min_lift.abs() < 1e-12, "{s:?}");
        let p = q.feet[0].penetration;
        assert!(p.max == 0.0 && p.frames == 0 && (p.lowest - 0.03).abs() < 1e-12, "{p:?}");
        // The knee is straight on both: no error.
        assert!(q.limbs[0].max_abs_error_deg < 1e-9 && q.bone_direction.is_none());
    }

    #[test]
    fn jitter_drifts_but_does_not_slide() {
        // A planted foot shaking 4 mm back and forth along X: 10 steps of 4 mm, back where it
        // landed.
        let frames: Vec<(DVec3, f64)> = (0..11).map(|f| (DVec3::new(0.004 * (f % 2) as f64, 0.98, 0.0), 0.0)).collect();
        let m = leg_motion(&frames);
        let f = retarget_quality(&own(&m), &m, &[knee()], &[foot()], 0.0, &QualityOptions::default()).unwrap().feet[0].skating;
        assert_eq!((f.planted_steps, f.plants), (10, 1));
        assert!((f.drift - 0.04).abs() < 1e-12 && f.slide < 1e-12, "{f:?}");
    }

    #[test]
    fn a_fast_slide_is_not_planted_and_a_still_foot_does_not_skate() {
        // 5 cm per frame at 24 fps: 1.2 m/s, above 0.3 leg lengths (0.27 m/s) per second.
        let fast: Vec<(DVec3, f64)> = (0..10).map(|f| (DVec3::new(0.05 * f as f64, 0.98, 0.0), 0.0)).collect();
        let m = leg_motion(&fast);
        let f = &retarget_quality(&own(&m), &m, &[knee()], &[foot()], 0.0, &QualityOptions::default()).unwrap().feet[0].skating;
        assert_eq!((f.planted_frames, f.drift, f.mean_speed), (0, 0.0, 0.0));
        let still: Vec<(DVec3, f64)> = (0..10).map(|_| (DVec3::new(0.3, 0.98, -0.2), 0.0)).collect();
        let m = leg_motion(&still);
        let f = &retarget_quality(&own(&m), &m, &[knee()], &[foot()], 0.0, &QualityOptions::default()).unwrap().feet[0].skating;
        assert_eq!((f.planted_frames, f.drift), (10, 0.0));
    }

    #[test]
    fn a_sunk_foot_penetrates_the_floor() {
        // Root lowered so the toe (the lowest joint, 0.03 at rest) stands at −0.05, frames 2..5.
        let frames: Vec<(DVec3, f64)> = (0..6).map(|f| (DVec3::new(0.0, if f >= 2 { 0.98 - 0.08 } else { 0.98 }, 0.0), 0.0)).collect();
        let m = leg_motion(&frames);
        let q = retarget_quality(&own(&m), &m, &[], &[foot()], 0.0, &QualityOptions { leg_length: Some(0.9), ..Default::default() }).unwrap();
        let p = q.feet[0].penetration;
        assert!((p.max - 0.05).abs() < 1e-12 && p.worst_frame == 2 && p.frames == 4, "{p:?}");
        assert!((p.max_leg - 0.05 / 0.9).abs() < 1e-12 && (p.lowest + 0.05).abs() < 1e-12);
        assert!((q.feet[0].skating.min_lift + 0.08).abs() < 1e-12);
    }

    #[test]
    fn the_leg_length_comes_from_a_limb_or_the_options() {
        let m = leg_motion(&[(DVec3::new(0.0, 0.98, 0.0), 0.0); 2]);
        let r = own(&m);
        let err = retarget_quality(&r, &m, &[], &[foot()], 0.0, &QualityOptions::default()).unwrap_err().to_string();
        assert!(err.contains("leg_length") && err.contains("'foot'"), "{err}");
        assert_eq!(retarget_quality(&r, &m, &[], &[], 0.0, &QualityOptions::default()).unwrap().leg_length, None);
    }

    #[test]
    fn bad_inputs_are_named() {
        let m = leg_motion(&[(DVec3::new(0.0, 0.98, 0.0), 0.0); 3]);
        let r = own(&m);
        let o = QualityOptions::default();
        let err = |limbs: &[Limb], feet: &[Foot], floor: f64, o: &QualityOptions| retarget_quality(&r, &m, limbs, feet, floor, o).unwrap_err().to_string();
        assert!(err(&[Limb { source: [1, 2, 9], ..knee() }], &[], 0.0, &o).contains("limbs[0] 'knee'.source[2]"));
        assert!(err(&[knee()], &[Foot { toe: Some(3), ..foot() }], 0.0, &o).contains("'foot'.toe"));
        assert!(err(&[knee()], &[Foot { ankle: 7, ..foot() }], 0.0, &o).contains("'foot'.ankle"));
        assert!(err(&[knee()], &[foot()], f64::NAN, &o).contains("floor"));
        assert!(err(&[knee()], &[foot()], 0.0, &QualityOptions { plant_speed: -1.0, ..o }).contains("plant_speed"));
        assert!(err(&[knee()], &[foot()], 0.0, &QualityOptions { leg_length: Some(0.0), ..o }).contains("leg_length"));
        // A source of another length.
        let short = leg_motion(&[(DVec3::ZERO, 0.0); 2]);
        assert!(retarget_quality(&r, &short, &[knee()], &[], 0.0, &o).unwrap_err().to_string().contains("2 frames"));
        // A NaN in the result's world transforms.
        let mut bad = r.clone();
        bad.world[4].w_axis.y = f64::NAN;
        assert!(retarget_quality(&bad, &m, &[knee()], &[], 0.0, &o).unwrap_err().to_string().contains("result.world[frame 0, joint 4]"));
        // Skin arrays: one per foot, whole frames.
        let skin = vec![vec![DVec3::ZERO; 4]];
        assert!(retarget_quality_with_skin(&r, &m, &[knee()], &[foot()], &skin, 0.0, &o).unwrap_err().to_string().contains("skin[0]"));
        assert!(retarget_quality_with_skin(&r, &m, &[knee()], &[foot()], &[], 0.0, &o).is_err());
    }

    #[test]
    fn skin_points_measure_their_own_penetration() {
        let m = leg_motion(&[(DVec3::new(0.0, 0.98, 0.0), 0.0); 3]);
        let r = own(&m);
        // Two points per frame; frame 1 dips one of them 2 cm under the floor.
        let skin = vec![vec![DVec3::new(0.0, 0.01, 0.0), DVec3::new(0.0, 0.0, 0.1), DVec3::new(0.0, -0.02, 0.0), DVec3::ZERO, DVec3::ZERO, DVec3::ZERO]];
        let q = retarget_quality_with_skin(&r, &m, &[knee()], &[foot()], &skin, 0.0, &QualityOptions::default()).unwrap();
        let p = q.feet[0].skin_penetration.unwrap();
        assert!((p.max - 0.02).abs() < 1e-12 && p.worst_frame == 1 && p.frames == 1, "{p:?}");
        assert_eq!(q.feet[0].penetration.max, 0.0);
    }

    #[test]
    fn foot_skin_points_follow_the_ankle() {
        let s = leg_skeleton();
        let positions = vec![glam::Vec3::new(0.0, 0.0, 0.05), glam::Vec3::new(0.0, 0.5, 0.0), glam::Vec3::new(0.0, 0.02, 0.1)];
        let weights = crate::mesh::Weights::new(2, vec![3, 2, 2, 1, 4, 3], vec![0.5, 0.5, 1.0, 0.0, 0.75, 0.25], 5).unwrap();
        let mesh = crate::character::Mesh { positions, ..Default::default() };
        let c = Character::new("leg", mesh, s.clone(), s.rest_world().iter().map(|m| m.inverse()).collect(), Some(weights));
        // Bind pose, then the whole body lifted 0.1.
        let lift = DMat4::from_translation(DVec3::Y * 0.1);
        let skinning: Vec<DMat4> = [DMat4::IDENTITY; 5].into_iter().chain([lift; 5]).collect();
        let p = foot_skin_points(&c, &skinning, &foot()).unwrap();
        // Vertices 0 (half on the ankle) and 2 (all on ankle and toe) follow the foot; 1 does not.
        assert_eq!(p.len(), 4);
        assert!((p[0] - DVec3::new(0.0, 0.0, 0.05)).length() < 1e-6 && (p[3] - DVec3::new(0.0, 0.12, 0.1)).length() < 1e-6, "{p:?}");
        assert!(foot_skin_points(&c, &skinning[..7], &foot()).is_err());
        let none = Character { weights: None, ..c.clone() };
        assert!(foot_skin_points(&none, &skinning, &foot()).unwrap_err().to_string().contains("no skin weights"));
        assert!(foot_skin_points(&c, &skinning, &Foot { ankle: 1, ..foot() }).is_ok());
        assert!(foot_skin_points(&c, &skinning, &Foot { ankle: 9, ..foot() }).is_err());
    }
}

/// The limbs (knees: thigh, shin, foot; elbows: upper arm, forearm, hand) and feet (ankle,
/// toe) that both skeletons' roles name, for [`retarget_quality`].
pub fn limbs_and_feet(target: &Roles, source: &Roles) -> (Vec<Limb>, Vec<Foot>) {
    let mut limbs = Vec::new();
    let mut feet = Vec::new();
    for side in [Side::Left, Side::Right] {
        let word = if side == Side::Left { "left" } else { "right" };
        for (label, roles) in [("knee", [Role::Thigh(side), Role::Shin(side), Role::Foot(side)]), ("elbow", [Role::UpperArm(side), Role::Forearm(side), Role::Hand(side)])] {
            let t: Option<Vec<usize>> = roles.iter().map(|&r| target.joint(r)).collect();
            let s: Option<Vec<usize>> = roles.iter().map(|&r| source.joint(r)).collect();
            if let (Some(t), Some(s)) = (t, s) {
                limbs.push(Limb { label: format!("{word}_{label}"), target: [t[0], t[1], t[2]], source: [s[0], s[1], s[2]] });
            }
        }
        if let (Some(ankle), Some(_)) = (target.joint(Role::Foot(side)), source.joint(Role::Foot(side))) {
            feet.push(Foot { label: format!("{word}_foot"), ankle, toe: target.joint(Role::Toe(side)) });
        }
    }
    (limbs, feet)
}

/// The rest floor of a character: its lowest bind-pose vertex (its lowest rest joint without
/// a mesh).
pub fn rest_floor(character: &Character) -> f64 {
    let mesh = character.mesh.positions.iter().filter(|p| p.is_finite()).map(|p| p.y as f64).fold(f64::MAX, f64::min);
    if mesh < f64::MAX {
        return mesh;
    }
    character.skeleton.rest_positions().iter().map(|p| p.y).fold(f64::MAX, f64::min)
}

/// Every measure of this module for a retargeted clip, on the limbs and feet the roles of
/// both skeletons name ([`limbs_and_feet`]), penetration on the feet's skin where the
/// character has weights, against its [`rest_floor`]. `None` when either skeleton's roles
/// cannot be found (a non-biped retargeted by a user map) or no limb is shared.
pub fn measure_retarget(result: &Retargeted, source: &Motion, character: &Character, options: &QualityOptions) -> Result<Option<RetargetQuality>> {
    let (Ok(target), Ok(from)) = (super::character_roles(character), super::motion_roles(&source.skeleton)) else { return Ok(None) };
    let (limbs, feet) = limbs_and_feet(&target, &from);
    if limbs.is_empty() {
        return Ok(None);
    }
    let floor = rest_floor(character);
    if character.weights.is_some() {
        let skin: Vec<Vec<DVec3>> = feet.iter().map(|f| foot_skin_points(character, &result.skinning, f)).collect::<Result<_>>()?;
        retarget_quality_with_skin(result, source, &limbs, &feet, &skin, floor, options).map(Some)
    } else {
        retarget_quality(result, source, &limbs, &feet, floor, options).map(Some)
    }
}
