//! The built-in range-of-motion clip: the extreme poses skinning evaluations need.
//!
//! [`range_of_motion`] drives a skeleton with CMU ASF joint names (the
//! [procedural skeleton](crate::character::procedural::procedural_skeleton), or one read from a
//! CMU `.asf`) through seven segments, one after the other, at [`ROM_FPS`] frames per second:
//!
//! | segment | joints | poses held |
//! |---|---|---|
//! | `knees` | `ltibia`, `rtibia` | knees bent 150° |
//! | `elbows` | `lradius`, `rradius` | elbows bent 150° (forearms swing forward) |
//! | `shoulders` | `lhumerus`, `rhumerus` | raised 90° (arms up), lowered 80° (arms down) |
//! | `forearm twist` | `lradius`, `rradius` | twisted +180°, then −180° about the forearm |
//! | `thigh twist` | `lfemur`, `rfemur` | twisted +180° (inward), then −180° about the thigh |
//! | `spine forward` | `lowerback`, `upperback`, `thorax` | bent forward 90° (30° each) |
//! | `spine sideways` | `lowerback`, `upperback`, `thorax` | bent to the left 60° (20° each) |
//!
//! "Bent 150°" means the child bone turns 150° away from straight: the inside angle between
//! thigh and shin (upper arm and forearm) is then 30°.
//!
//! The clip starts with [`HOLD`] frames of rest. Every segment moves from rest to each of its poses
//! in turn and back to rest; a move takes [`RAMP`] frames per 150° of change (at least `RAMP`), and
//! eases in and out (smoothstep of the angle, so angular velocity is continuous), and every pose
//! is held for [`HOLD`] frames. Rotations are built from the angle directly (axis-angle), so the
//! ±180° twists pass through zero and never flip. Left and right sides move mirror-symmetrically.
//!
//! Axes are given in the CMU/procedural world frame (Y up, facing +Z, left = +X) and applied in
//! each joint's own rest frame: `local[f, j] = rest_local[j] · R(R_rest_world[j]⁻¹ · axis, angle)`,
//! so the clip works on skeletons whose rest rotations are not the identity (ASF `axis`).
//! The returned [`RomSegment`] table says which frames hold which pose.

use glam::{DMat4, DQuat, DVec3};

use crate::error::{Error, Result};
use crate::motion::Motion;
use crate::skeleton::Skeleton;

/// Frames per second of the clip.
pub const ROM_FPS: f64 = 30.0;
/// Frames each pose (and the initial rest) is held.
pub const HOLD: usize = 6;
/// Frames of a move of 150° or less.
pub const RAMP: usize = 18;

/// A pose held for a run of frames.
#[derive(Debug, Clone, PartialEq)]
pub struct RomHold {
    /// What the pose is, e.g. `"elbows bent 150°"`.
    pub label: String,
    /// The joint angle held, degrees (per joint; the spine's total is split over three joints).
    pub angle_deg: f64,
    /// First frame of the hold.
    pub start: usize,
    /// One past the last frame of the hold.
    pub end: usize,
}

/// One segment of the clip: a group of joints moved from rest through its poses and back.
#[derive(Debug, Clone, PartialEq)]
pub struct RomSegment {
    /// Short name: `knees`, `elbows`, `shoulders`, `forearm twist`, `thigh twist`,
    /// `spine forward`, `spine sideways`.
    pub name: &'static str,
    /// The joints it drives.
    pub joints: Vec<&'static str>,
    /// First frame (at rest).
    pub start: usize,
    /// One past the last frame (back at rest).
    pub end: usize,
    /// The poses held, in order.
    pub holds: Vec<RomHold>,
}

/// The clip and its segment table.
#[derive(Debug, Clone)]
pub struct RangeOfMotion {
    /// The motion on the given skeleton, [`ROM_FPS`] frames per second.
    pub motion: Motion,
    /// Which frames hold which pose.
    pub segments: Vec<RomSegment>,
}

/// A segment's recipe: joints with their world rotation axes and share of the angle, and the
/// poses `(label, total angle in degrees)` visited in order.
struct Recipe {
    name: &'static str,
    joints: &'static [(&'static str, [f64; 3], f64)],
    poses: &'static [(&'static str, f64)],
}

const THIRD: f64 = 1.0 / 3.0;

const RECIPES: &[Recipe] = &[
    Recipe { name: "knees", joints: &[("ltibia", [1.0, 0.0, 0.0], 1.0), ("rtibia", [1.0, 0.0, 0.0], 1.0)], poses: &[("knees bent 150°", 150.0)] },
    Recipe { name: "elbows", joints: &[("lradius", [0.0, -1.0, 0.0], 1.0), ("rradius", [0.0, 1.0, 0.0], 1.0)], poses: &[("elbows bent 150°", 150.0)] },
    Recipe {
        name: "shoulders",
        joints: &[("lhumerus", [0.0, 0.0, 1.0], 1.0), ("rhumerus", [0.0, 0.0, -1.0], 1.0)],
        poses: &[("shoulders raised 90°", 90.0), ("shoulders lowered 80°", -80.0)],
    },
    Recipe {
        name: "forearm twist",
        joints: &[("lradius", [1.0, 0.0, 0.0], 1.0), ("rradius", [1.0, 0.0, 0.0], 1.0)],
        poses: &[("forearms twisted +180°", 180.0), ("forearms twisted -180°", -180.0)],
    },
    Recipe {
        name: "thigh twist",
        joints: &[("lfemur", [0.0, -1.0, 0.0], 1.0), ("rfemur", [0.0, 1.0, 0.0], 1.0)],
        poses: &[("thighs twisted +180°", 180.0), ("thighs twisted -180°", -180.0)],
    },
    Recipe {
        name: "spine forward",
        joints: &[("lowerback", [1.0, 0.0, 0.0], THIRD), ("upperback", [1.0, 0.0, 0.0], THIRD), ("thorax", [1.0, 0.0, 0.0], THIRD)],
        poses: &[("spine bent forward 90°", 90.0)],
    },
    Recipe {
        name: "spine sideways",
        joints: &[("lowerback", [0.0, 0.0, -1.0], THIRD), ("upperback", [0.0, 0.0, -1.0], THIRD), ("thorax", [0.0, 0.0, -1.0], THIRD)],
        poses: &[("spine bent sideways 60°", 60.0)],
    },
];

/// Frames of a move through `delta_deg` degrees.
fn ramp_frames(delta_deg: f64) -> usize {
    (RAMP as f64 * (delta_deg.abs() / 150.0).max(1.0)).round() as usize
}

/// Smoothstep: 0 → 1 with zero slope at both ends.
fn ease(u: f64) -> f64 {
    u * u * (3.0 - 2.0 * u)
}

/// The total angle (degrees) of a recipe at every frame of its segment, and its holds.
fn angle_track(recipe: &Recipe, start: usize) -> (Vec<f64>, Vec<RomHold>) {
    let mut angles = Vec::new();
    let mut holds = Vec::new();
    let mut current = 0.0;
    let mut targets: Vec<(Option<&str>, f64)> = recipe.poses.iter().map(|&(l, a)| (Some(l), a)).collect();
    targets.push((None, 0.0)); // back to rest
    for (label, target) in targets {
        let n = ramp_frames(target - current);
        for i in 1..=n {
            angles.push(current + (target - current) * ease(i as f64 / n as f64));
        }
        current = target;
        if let Some(label) = label {
            let hold_start = start + angles.len();
            angles.extend(std::iter::repeat_n(target, HOLD));
            holds.push(RomHold { label: label.to_string(), angle_deg: target, start: hold_start, end: hold_start + HOLD });
        }
    }
    (angles, holds)
}

/// The range-of-motion clip on `skeleton` (see the module docs for the segments, axes and
/// timing). Errors name the first CMU joint the skeleton lacks.
pub fn range_of_motion(skeleton: &Skeleton) -> Result<RangeOfMotion> {
    skeleton.validate()?;
    let rest_world = skeleton.rest_world();
    // Resolve every joint and its axis in the joint's rest frame, before building anything.
    let mut resolved = Vec::with_capacity(RECIPES.len());
    for recipe in RECIPES {
        let mut joints = Vec::new();
        for &(name, axis, share) in recipe.joints {
            let j = skeleton.index_of(name).ok_or_else(|| {
                Error::invalid("range_of_motion", format!("the skeleton has no joint '{name}' (the clip drives CMU ASF joint names)"))
            })?;
            let (_, rest_rotation, _) = rest_world[j].to_scale_rotation_translation();
            let local_axis = (rest_rotation.inverse() * DVec3::from(axis)).normalize();
            joints.push((j, local_axis, share));
        }
        resolved.push(joints);
    }

    let nj = skeleton.len();
    let mut local: Vec<DMat4> = Vec::new();
    let push_rest = |local: &mut Vec<DMat4>, n: usize| {
        for _ in 0..n {
            local.extend_from_slice(&skeleton.rest_local);
        }
    };
    push_rest(&mut local, HOLD);
    let mut segments = Vec::with_capacity(RECIPES.len());
    for (recipe, joints) in RECIPES.iter().zip(&resolved) {
        let start = local.len() / nj;
        // One rest frame opens each segment so segments never blend into each other.
        push_rest(&mut local, 1);
        let (angles, holds) = angle_track(recipe, start + 1);
        for angle in angles {
            let f0 = local.len();
            push_rest(&mut local, 1);
            for &(j, axis, share) in joints {
                let rotation = DQuat::from_axis_angle(axis, (angle * share).to_radians());
                local[f0 + j] = skeleton.rest_local[j] * DMat4::from_quat(rotation);
            }
        }
        let end = local.len() / nj;
        segments.push(RomSegment { name: recipe.name, joints: recipe.joints.iter().map(|j| j.0).collect(), start, end, holds });
    }
    push_rest(&mut local, HOLD);
    Ok(RangeOfMotion { motion: Motion { skeleton: skeleton.clone(), fps: ROM_FPS, local, times: None }, segments })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::character::procedural::procedural_skeleton;

    fn rom() -> RangeOfMotion {
        range_of_motion(&procedural_skeleton()).unwrap()
    }

    /// Angle in degrees between two vectors.
    fn angle(a: DVec3, b: DVec3) -> f64 {
        a.angle_between(b).to_degrees()
    }

    #[test]
    fn segments_tile_the_clip_and_holds_lie_inside_them() {
        let r = rom();
        let f = r.motion.num_frames();
        assert_eq!(r.motion.local.len(), f * r.motion.skeleton.len());
        assert_eq!(r.segments.len(), 7);
        assert_eq!(r.segments[0].start, HOLD);
        for w in r.segments.windows(2) {
            assert_eq!(w[0].end, w[1].start);
        }
        assert_eq!(r.segments.last().unwrap().end + HOLD, f);
        for s in &r.segments {
            for h in &s.holds {
                assert!(s.start < h.start && h.end < s.end && h.end - h.start == HOLD, "{s:?}");
            }
        }
        // Some fifteen seconds at 30 fps.
        assert!((5.0..20.0).contains(&r.motion.duration()), "{} s", r.motion.duration());
    }

    #[test]
    fn held_poses_reach_their_angles() {
        let r = rom();
        let skel = &r.motion.skeleton;
        let jp = r.motion.joint_positions();
        let nj = skel.len();
        let at = |f: usize, name: &str| jp[f * nj + skel.index_of(name).unwrap()];
        let hold = |label: &str| r.segments.iter().flat_map(|s| &s.holds).find(|h| h.label == label).unwrap().clone();
        // Knees: the shin turns 150° away from its rest direction (the procedural shin is
        // perpendicular to the knee axis, so that is the whole rotation), for the whole hold.
        let h = hold("knees bent 150°");
        for f in h.start..h.end {
            for side in ["l", "r"] {
                let shin = at(f, &format!("{side}foot")) - at(f, &format!("{side}tibia"));
                let rest = at(0, &format!("{side}foot")) - at(0, &format!("{side}tibia"));
                assert!((angle(rest, shin) - 150.0).abs() < 1e-6);
                assert!(shin.z < 0.0, "the foot goes backwards");
            }
        }
        // The ramp reaches the pose on the frame before the hold; the one before is not there yet.
        let shin = at(h.start - 2, "lfoot") - at(h.start - 1, "ltibia");
        assert!(angle(at(0, "lfoot") - at(0, "ltibia"), shin) < 150.0 - 1e-3);
        let h = hold("elbows bent 150°");
        for side in ["l", "r"] {
            let upper = at(h.start, &format!("{side}radius")) - at(h.start, &format!("{side}humerus"));
            let fore = at(h.start, &format!("{side}wrist")) - at(h.start, &format!("{side}radius"));
            assert!((angle(upper, fore) - 150.0).abs() < 1e-6);
            assert!(fore.z > 0.0, "the forearm swings forward");
        }
        let h = hold("shoulders raised 90°");
        for side in ["l", "r"] {
            let upper = at(h.start, &format!("{side}radius")) - at(h.start, &format!("{side}humerus"));
            assert!(angle(upper, DVec3::Y) < 1e-6);
        }
        let h = hold("spine bent forward 90°");
        let spine = at(h.start, "lowerneck") - at(h.start, "thorax");
        assert!(angle(spine, DVec3::Z) < 1e-6, "thorax points forward: {spine}");
        let h = hold("spine bent sideways 60°");
        let spine = at(h.start, "lowerneck") - at(h.start, "thorax");
        assert!((angle(spine, DVec3::Y) - 60.0).abs() < 1e-6 && spine.x > 0.0, "leans left: {spine}");
    }

    #[test]
    fn twists_turn_the_hand_half_way_round_without_moving_the_wrist() {
        let r = rom();
        let skel = &r.motion.skeleton;
        let world = r.motion.world_transforms();
        let nj = skel.len();
        let (thumb, wrist) = (skel.index_of("lthumb").unwrap(), skel.index_of("lwrist").unwrap());
        let rest_thumb = skel.rest_positions()[thumb];
        let rest_wrist = skel.rest_positions()[wrist];
        for label in ["forearms twisted +180°", "forearms twisted -180°"] {
            let h = r.segments.iter().flat_map(|s| &s.holds).find(|h| h.label == label).unwrap();
            let w = &world[h.start * nj..(h.start + 1) * nj];
            assert!((w[wrist].w_axis.truncate() - rest_wrist).length() < 1e-9);
            // The thumb (forward of the forearm axis at rest) is now behind it.
            let t = w[thumb].w_axis.truncate();
            assert!((t.z - (2.0 * rest_wrist.z - rest_thumb.z)).abs() < 1e-9, "{label}: thumb at {t}");
            assert!((t.y - (2.0 * rest_wrist.y - rest_thumb.y)).abs() < 1e-9);
        }
    }

    #[test]
    fn motion_is_smooth_and_mirror_symmetric() {
        let r = rom();
        let skel = &r.motion.skeleton;
        let jp = r.motion.joint_positions();
        let nj = skel.len();
        let f = r.motion.num_frames();
        // No joint moves faster than 4.5 m/s (15 cm a frame; the fastest are the fingertips as
        // the arms swing from raised to lowered, 1.5 · 150° / RAMP per frame at the peak).
        for i in 1..f {
            for j in 0..nj {
                let step = (jp[i * nj + j] - jp[(i - 1) * nj + j]).length();
                assert!(step < 0.15, "joint {} jumps {step} m at frame {i}", skel.names[j]);
            }
        }
        // Mirror: every r-joint is the x-mirror of its l-joint in every frame, except while the
        // spine bends sideways.
        let side = r.segments.iter().find(|s| s.name == "spine sideways").unwrap();
        for (j, name) in skel.names.iter().enumerate() {
            if let Some(rest) = name.strip_prefix('r').filter(|_| name != "root") {
                let l = skel.index_of(&format!("l{rest}")).unwrap();
                for i in (0..f).filter(|i| !(side.start..side.end).contains(i)) {
                    let (a, b) = (jp[i * nj + j], jp[i * nj + l]);
                    assert!((a - DVec3::new(-b.x, b.y, b.z)).length() < 1e-9, "{name} frame {i}");
                }
            }
        }
        // Starts and ends at rest.
        assert_eq!(r.motion.frame(0), &skel.rest_local[..]);
        assert_eq!(r.motion.frame(f - 1), &skel.rest_local[..]);
    }

    #[test]
    fn rejects_a_skeleton_without_cmu_names() {
        let s = Skeleton::new(vec!["hips".into()], vec![None], vec![DMat4::IDENTITY]).unwrap();
        let err = range_of_motion(&s).unwrap_err().to_string();
        assert!(err.contains("no joint 'ltibia'"), "{err}");
    }
}
