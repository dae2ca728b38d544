//! Retargeting on synthetic motions with known answers.

use super::*;
use crate::character::procedural::{procedural_character, procedural_skeleton};
use crate::character::range_of_motion::range_of_motion;

fn rom() -> Motion {
    range_of_motion(&procedural_skeleton()).unwrap().motion
}

fn identity_map(s: &Skeleton) -> JointMap {
    JointMap { pairs: s.names.iter().map(|n| (n.clone(), n.clone())).collect(), source: "test".into() }
}

/// Angle between two rotations, radians (exact acos; glam's `angle_between` approximates it).
fn angle(a: DQuat, b: DQuat) -> f64 {
    2.0 * a.dot(b).abs().min(1.0).acos()
}

fn positions(world: &[DMat4]) -> Vec<DVec3> {
    world.iter().map(translation).collect()
}

/// The feet joints of the procedural (CMU ASF) skeleton: the ends of its floor bones.
const FEET: [&str; 4] = ["lfoot", "ltoes", "rfoot", "rtoes"];

/// How far the feet joints get below their own rest heights over the clip, at most
/// (`world` `[F·J]`, positive when some foot joint dips under its rest height).
fn deepest_foot_dip(skeleton: &Skeleton, world: &[DVec3]) -> f64 {
    let rest = skeleton.rest_positions();
    let feet: Vec<usize> = FEET.iter().map(|n| skeleton.index_of(n).unwrap()).collect();
    world.chunks_exact(skeleton.len()).flat_map(|p| feet.iter().map(|&j| rest[j].y - p[j].y)).fold(f64::MIN, f64::max)
}

/// The ground offset step 6 must find for a source on its own skeleton: the deepest the feet
/// dip below their rest heights over the clip (the thigh twists dip the toes a little).
fn expected_ground(src: &Motion) -> f64 {
    deepest_foot_dip(&src.skeleton, &src.joint_positions())
}

/// The motion with its whole world turned by `q` and every length multiplied by `k`.
fn turned_and_scaled(motion: &Motion, q: DQuat, k: f64) -> Motion {
    let nj = motion.skeleton.len();
    let scale_t = |m: &DMat4| {
        let mut m = *m;
        m.w_axis = (m.w_axis.truncate() * k).extend(1.0);
        m
    };
    let mut skeleton = motion.skeleton.clone();
    for (j, r) in skeleton.rest_local.iter_mut().enumerate() {
        *r = scale_t(r);
        if skeleton.parents[j].is_none() {
            *r = DMat4::from_quat(q) * *r;
        }
    }
    let local = motion
        .local
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let m = scale_t(m);
            if motion.skeleton.parents[i % nj].is_none() {
                DMat4::from_quat(q) * m
            } else {
                m
            }
        })
        .collect();
    Motion { skeleton, fps: motion.fps, local, times: None }
}

#[test]
fn same_skeleton_reproduces_the_motion() {
    let src = rom();
    let c = procedural_character();
    let r = retarget(&src, &c, &identity_map(&c.skeleton)).unwrap();
    assert_eq!(r.axes, DMat3::IDENTITY);
    let c_expected = expected_ground(&src);
    assert!(c_expected > 0.0 && c_expected < 0.03);
    assert!((r.scale - 1.0).abs() < 1e-12 && (r.ground_offset - c_expected).abs() < 1e-12, "{} {}", r.scale, r.ground_offset);
    let (a, b) = (positions(&r.world), src.joint_positions());
    for (i, (p, q)) in a.iter().zip(&b).enumerate() {
        assert!((*p - *q - DVec3::Y * c_expected).length() < 1e-9, "frame {} joint {}: {p} vs {q}", i / 31, i % 31);
    }
    // Rotations too (twists are invisible in positions): world rotations agree.
    for (w, s) in r.world.iter().zip(src.world_transforms()) {
        assert!(angle(rotation(w), rotation(&s)) < 1e-7);
    }
    // Skinning transform = posed world · inverse bind: at the rest frame, the ground lift.
    assert_eq!(r.skinning.len(), r.world.len());
    for j in 0..31 {
        assert!(r.skinning[j].abs_diff_eq(DMat4::from_translation(DVec3::Y * c_expected), 1e-12));
        let f = 200 * 31 + j;
        assert!(r.skinning[f].abs_diff_eq(r.world[f] * c.inverse_bind[j], 1e-15));
    }
}

#[test]
fn z_up_inches_facing_x_converts_axes_and_units() {
    let src = rom();
    let c = procedural_character();
    // Z up (Y → Z), then turned to face −X, in inches.
    let q = DQuat::from_rotation_z(-std::f64::consts::FRAC_PI_2) * DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
    let odd = turned_and_scaled(&src, q, 1.0 / 0.0254);
    let r = retarget(&odd, &c, &identity_map(&c.skeleton)).unwrap();
    assert!(DMat3::from_quat(q.inverse()).abs_diff_eq(r.axes, 1e-12), "{:?}", r.axes);
    assert!((r.scale - 0.0254).abs() < 1e-12);
    let c_expected = expected_ground(&src);
    let (a, b) = (positions(&r.world), src.joint_positions());
    for (p, q) in a.iter().zip(&b) {
        assert!((*p - *q - DVec3::Y * c_expected).length() < 1e-9, "{p} vs {q}");
    }
}

#[test]
fn t_pose_motion_on_an_a_pose_character_follows_bone_directions() {
    let src = rom();
    // The character: the procedural one with both arms lowered 45° at rest (an A-pose),
    // the whole skeleton turned to face +X, and a longer femur.
    let mut c = procedural_character();
    let s = &mut c.skeleton;
    for (name, angle) in [("lhumerus", -45f64), ("rhumerus", 45.0)] {
        let j = s.index_of(name).unwrap();
        s.rest_local[j] *= DMat4::from_rotation_z(angle.to_radians());
    }
    let knee = s.index_of("ltibia").unwrap();
    s.rest_local[knee].w_axis.y *= 1.2;
    s.rest_local[0] = DMat4::from_rotation_y(std::f64::consts::FRAC_PI_2) * s.rest_local[0];
    c.inverse_bind = s.rest_world().iter().map(|m| m.inverse()).collect();
    let r = retarget(&src, &c, &identity_map(&c.skeleton)).unwrap();
    assert!(r.bones.len() >= 20, "{} bones", r.bones.len());
    let cos = bone_direction_cosines(&r, &src);
    let worst = cos.iter().copied().fold(1.0, f64::min);
    assert!(worst > 0.9999, "worst cosine {worst}");
    // At the first frame (source at rest, T-pose) the character's arms are horizontal,
    // although its own rest pose is an A-pose.
    let p = positions(&r.world[..31]);
    let (sh, el) = (c.skeleton.index_of("lhumerus").unwrap(), c.skeleton.index_of("lradius").unwrap());
    assert!(((p[el] - p[sh]).normalize().y).abs() < 1e-9);
    // The motion was turned to face the character's way.
    assert!(DMat3::from_rotation_y(std::f64::consts::FRAC_PI_2).abs_diff_eq(r.axes, 1e-12));
    // No NaN anywhere.
    assert!(r.skinning.iter().all(|m| m.is_finite()));
}

#[test]
fn swing_absorbs_source_joints_the_character_lacks() {
    // Leave `upperback` and the right elbow out of the map: the character's lowerback then
    // spans lowerback..thorax, and the source's upperback bends in between (spine segments).
    let src = rom();
    let c = procedural_character();
    let mut map = identity_map(&c.skeleton);
    map.pairs.retain(|(t, _)| t != "upperback" && t != "rradius");
    let r = retarget(&src, &c, &map).unwrap();
    let lower = c.skeleton.index_of("lowerback").unwrap();
    let bone = r.bones.iter().find(|b| b.joint == lower).unwrap();
    assert_eq!(c.skeleton.names[bone.child], "thorax");
    let cos = bone_direction_cosines(&r, &src);
    assert!(cos.iter().all(|&c| c > 0.9999), "worst {}", cos.iter().copied().fold(1.0, f64::min));
    // The unmapped joints keep their rest local rotation in every frame.
    let nt = c.skeleton.len();
    for name in ["upperback", "rradius"] {
        let j = c.skeleton.index_of(name).unwrap();
        for f in 0..r.motion.num_frames() {
            assert!(angle(rotation(&r.motion.local[f * nt + j]), rotation(&c.skeleton.rest_local[j])) < 1e-7);
        }
    }
}

#[test]
fn root_translation_scales_with_leg_length_and_keeps_the_ground() {
    // A source that walks: the ROM with the root sliding forward 1 m over the clip and bobbing.
    let mut src = rom();
    let nj = src.skeleton.len();
    let frames = src.num_frames();
    for f in 0..frames {
        let t = f as f64 / frames as f64;
        src.local[f * nj].w_axis += DVec3::new(0.0, 0.02 * (t * 20.0).sin().abs(), t).extend(0.0);
    }
    // Character: the same rig at half size.
    let mut c = procedural_character();
    for r in &mut c.skeleton.rest_local {
        r.w_axis = (r.w_axis.truncate() * 0.5).extend(1.0);
    }
    c.inverse_bind = c.skeleton.rest_world().iter().map(|m| m.inverse()).collect();
    let r = retarget(&src, &c, &identity_map(&c.skeleton)).unwrap();
    assert!((r.scale - 0.5).abs() < 1e-12);
    let p = positions(&r.world);
    let last = (frames - 1) * nj;
    assert!(((p[last] - p[0]).z - 0.5 * (src.joint_positions()[last] - src.joint_positions()[0]).z).abs() < 1e-9);
    // The feet are the floor bones; where they come lowest they stand at their rest height.
    let floor: Vec<&str> = r.bones.iter().filter(|b| b.floor).map(|b| c.skeleton.names[b.joint].as_str()).collect();
    assert_eq!(floor, ["lfoot", "rfoot"]);
    let dip = deepest_foot_dip(&c.skeleton, &p);
    assert!(dip.abs() < 1e-9, "the feet dip {dip} under their rest height");
}

#[test]
fn bad_maps_and_motions_are_named() {
    let src = rom();
    let c = procedural_character();
    let map = |pairs: &[(&str, &str)]| JointMap { pairs: pairs.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect(), source: "t".into() };
    let e = retarget(&src, &c, &map(&[("nosuch", "root")])).unwrap_err().to_string();
    assert!(e.contains("character joint 'nosuch' does not exist"), "{e}");
    let e = retarget(&src, &c, &map(&[("root", "Hips")])).unwrap_err().to_string();
    assert!(e.contains("motion joint 'Hips'") && e.contains("'root'"), "{e}");
    let e = retarget(&src, &c, &map(&[])).unwrap_err().to_string();
    assert!(e.contains("pairs no joints"), "{e}");
    let mut nan = src.clone();
    nan.local[5 * 31 + 3].x_axis.x = f64::NAN;
    let e = retarget(&nan, &c, &identity_map(&c.skeleton)).unwrap_err().to_string();
    assert!(e.contains("frame 5, joint 3"), "{e}");
    let mut bad = c.clone();
    bad.inverse_bind.pop();
    let e = retarget(&src, &bad, &identity_map(&c.skeleton)).unwrap_err().to_string();
    assert!(e.contains("inverse_bind"), "{e}");
    let mut scaled = c.clone();
    scaled.skeleton.rest_local[4] *= DMat4::from_scale(DVec3::splat(2.0));
    let e = retarget(&src, &scaled, &identity_map(&c.skeleton)).unwrap_err().to_string();
    assert!(e.contains("rigid"), "{e}");
}

#[test]
fn roles_pair_cmu_joints_with_themselves() {
    let c = procedural_character();
    let map = joint_map_for(&c, &procedural_skeleton()).unwrap();
    // Every joint but the palms (`lhand`, `rhand`: between the wrist and the fingers).
    assert_eq!(map.pairs.len(), 29, "{:?}", map.pairs);
    assert!(map.pairs.iter().all(|(a, b)| a == b));
}

#[test]
fn feet_keep_their_own_pitch_when_the_toe_joint_sits_elsewhere() {
    // The character: the procedural one with its toe joints moved under and just ahead of the
    // ankles (a 64° foot bone, CesiumMan's layout), feet still flat on the same floor.
    let src = rom();
    let mut c = procedural_character();
    let rest_before = c.skeleton.rest_positions();
    for (foot, toes) in [("lfoot", "ltoes"), ("rfoot", "rtoes")] {
        let (f, t) = (c.skeleton.index_of(foot).unwrap(), c.skeleton.index_of(toes).unwrap());
        let drop = rest_before[f].y - rest_before[t].y;
        let forward = (rest_before[t] - rest_before[f]).with_y(0.0).normalize();
        let target_world = rest_before[f] + forward * (drop / 64f64.to_radians().tan()) - DVec3::Y * drop;
        let foot_world = c.skeleton.rest_world()[f];
        c.skeleton.rest_local[t].w_axis = foot_world.inverse().transform_point3(target_world).extend(1.0);
    }
    c.inverse_bind = c.skeleton.rest_world().iter().map(|m| m.inverse()).collect();
    let r = retarget(&src, &c, &identity_map(&c.skeleton)).unwrap();
    let floor: Vec<&str> = r.bones.iter().filter(|b| b.floor).map(|b| c.skeleton.names[b.joint].as_str()).collect();
    assert_eq!(floor, ["lfoot", "rfoot"]);
    // In the source's planted frame the character's feet (and toes, which move with them)
    // stand exactly as in its own rest pose: not tipped to the source's 22° foot bone.
    let nt = c.skeleton.len();
    let rest_world = c.skeleton.rest_world();
    for b in r.bones.iter().filter(|b| b.floor) {
        let f = b.planted_frame.expect("the ROM clip stands on its feet");
        for j in [b.joint, b.child] {
            let now = rotation(&r.world[f * nt + j]);
            assert!(angle(now, rotation(&rest_world[j])) < 1e-6, "{} at frame {f}: {}°", c.skeleton.names[j], angle(now, rotation(&rest_world[j])).to_degrees());
        }
    }
    // Where the feet come lowest they stand at their rest height; the cosines hold, the foot
    // measured against its own aligned direction.
    assert!(deepest_foot_dip(&c.skeleton, &positions(&r.world)).abs() < 1e-9);
    let cos = bone_direction_cosines(&r, &src);
    assert!(cos.iter().all(|&c| c > 0.9999), "worst {}", cos.iter().copied().fold(1.0, f64::min));
}

#[test]
fn rest_alignment_alone_finds_axes_scale_offsets_and_feet() {
    // The rest-pose stage on its own, before any frame: a Z-up, inch-sized copy of the
    // character's own skeleton aligns with the identity offsets, the axes turning it back
    // upright and the scale converting inches to metres; the floor bones are the feet.
    let c = procedural_character();
    let q = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
    let source = turned_and_scaled(&rom(), q, 1.0 / 0.0254).skeleton;
    let m = resolve_map(&identity_map(&c.skeleton), &c.skeleton, &source).unwrap();
    let mapping: Vec<(usize, usize)> = m.iter().enumerate().filter_map(|(j, i)| i.map(|i| (j, i))).collect();
    let rest = RestPoses::new(&source, &c.skeleton);
    let a = align_rest_poses(&source, &c.skeleton, &m, &mapping, &rest);
    assert!(DMat3::from_quat(q.inverse()).abs_diff_eq(a.axes, 1e-12), "{:?}", a.axes);
    assert!((a.scale - 0.0254).abs() < 1e-12, "{}", a.scale);
    assert!(a.offsets.iter().all(|o| angle(*o, DQuat::IDENTITY) < 1e-9));
    let mut floor: Vec<&str> = a.bones.iter().filter(|b| b.floor).map(|b| c.skeleton.names[b.joint].as_str()).collect();
    floor.sort_unstable();
    assert_eq!(floor, ["lfoot", "rfoot"]);
    assert_eq!(hips_joint(&source, &mapping), c.skeleton.index_of("root").unwrap());
}
