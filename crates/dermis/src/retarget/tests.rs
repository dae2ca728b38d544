//! Retargeting on synthetic motions with known answers.

use super::*;
use crate::character::procedural::{procedural_character, procedural_skeleton};
use crate::character::range_of_motion::range_of_motion;

fn rom() -> Motion {
    range_of_motion(&procedural_skeleton()).unwrap().motion
}

fn identity_map(s: &Skeleton) -> JointMap {
    JointMap::user(s.names.iter().map(|n| (n.clone(), n.clone())).collect())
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

/// The ground offset step 7 must find for a source on its own skeleton: the deepest the feet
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
    // `upperback` sits 5 mm off the lowerback → thorax axis (2% of the bone): no twist joint,
    // it keeps its rest local rotation in every frame.
    let nt = c.skeleton.len();
    let j = c.skeleton.index_of("upperback").unwrap();
    for f in 0..r.motion.num_frames() {
        assert!(angle(rotation(&r.motion.local[f * nt + j]), rotation(&c.skeleton.rest_local[j])) < 1e-7);
    }
    // `rradius` (the elbow) lies on the straight rhumerus → rwrist bone, 28/53 of the way: a
    // twist joint, turned from the humerus by that share of the wrist's twist about the bone.
    let [hum, rad, wri] = ["rhumerus", "rradius", "rwrist"].map(|n| c.skeleton.index_of(n).unwrap());
    let rest = c.skeleton.rest_world();
    let axis = (translation(&rest[wri]) - translation(&rest[hum])).normalize();
    let t = (translation(&rest[rad]) - translation(&rest[hum])).length() / (translation(&rest[wri]) - translation(&rest[hum])).length();
    let turn = |f: usize, j: usize| rotation(&r.world[f * nt + j]) * rotation(&rest[j]).inverse();
    let mut most = 0.0f64;
    for f in 0..r.motion.num_frames() {
        let relative = turn(f, hum).inverse() * turn(f, wri);
        let q = if relative.w < 0.0 { -relative } else { relative };
        let theta = 2.0 * axis.dot(q.xyz()).atan2(q.w);
        let expected = turn(f, hum) * DQuat::from_axis_angle(axis, t * theta);
        assert!(angle(turn(f, rad), expected) < 1e-7, "frame {f}: {}° off", angle(turn(f, rad), expected).to_degrees());
        most = most.max((t * theta).abs());
    }
    // The ROM rolls the wrist: the share is no identity.
    assert!(most.to_degrees() > 10.0, "the elbow's share of the twist is at most {}°", most.to_degrees());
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
    let map = |pairs: &[(&str, &str)]| JointMap::user(pairs.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect());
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
    // Scale: uniform is fine (tested below), non-uniform, mirroring and shear are refused.
    let mut stretched = c.clone();
    stretched.skeleton.rest_local[4] *= DMat4::from_scale(DVec3::new(1.0, 2.0, 1.0));
    let e = retarget(&src, &stretched, &identity_map(&c.skeleton)).unwrap_err().to_string();
    assert!(e.contains("non-uniform scale") && e.contains(&format!("'{}'", c.skeleton.names[4])) && e.contains("rest_local[4]"), "{e}");
    let mut mirrored = c.clone();
    mirrored.skeleton.rest_local[4] *= DMat4::from_scale(DVec3::splat(-1.0));
    let e = retarget(&src, &mirrored, &identity_map(&c.skeleton)).unwrap_err().to_string();
    assert!(e.contains("mirroring"), "{e}");
    let mut sheared = c.clone();
    // Unit columns, 17° from perpendicular.
    sheared.skeleton.rest_local[4].y_axis = glam::DVec4::new(0.3, 0.91f64.sqrt(), 0.0, 0.0);
    let e = retarget(&src, &sheared, &identity_map(&c.skeleton)).unwrap_err().to_string();
    assert!(e.contains("sheared"), "{e}");
    let mut uniform = c.clone();
    uniform.skeleton.rest_local[4] *= DMat4::from_scale(DVec3::splat(2.0));
    uniform.inverse_bind = uniform.skeleton.rest_world().iter().map(|m| m.inverse()).collect();
    assert!(retarget(&src, &uniform, &identity_map(&c.skeleton)).is_ok());
}

#[test]
fn roles_pair_cmu_joints_with_themselves() {
    let c = procedural_character();
    let map = joint_map_for(&c, &procedural_skeleton()).unwrap();
    // Every joint, the palm (`lhand`) and fingers as the first finger joints.
    assert_eq!(map.pairs.len(), 31, "{:?}", map.pairs);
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

/// A character with the procedural mesh (no weights) whose joints `names`/`parents` stand at
/// the rest world transforms `world` `[J]`: locals `W[parent]⁻¹·W[j]`, inverse binds `W⁻¹`.
fn character_at(names: Vec<String>, parents: Vec<Option<usize>>, world: &[DMat4], mesh: &crate::mesh::Mesh) -> Character {
    let rest_local = (0..names.len()).map(|j| parents[j].map_or(world[j], |p| world[p].inverse() * world[j])).collect();
    let skeleton = Skeleton::new(names, parents, rest_local).unwrap();
    let inverse_bind = world.iter().map(|m| m.inverse()).collect();
    Character::new("test", mesh.clone(), skeleton, inverse_bind, None)
}

/// The procedural character under an unmapped armature joint `Armature` (index 0, at the
/// origin), with the world scale of each joint `scale(name)` times its parent's (`Armature`
/// included): the rest world transforms are the unscaled ones times `S(σ)`, so the world rest
/// pose (positions, rotations) is the same whatever the scales; with scale 100 on a joint,
/// its children's translations are a hundredth.
fn under_armature(scale: &dyn Fn(&str) -> f64) -> Character {
    let base = procedural_character();
    let s = &base.skeleton;
    let mut names = vec!["Armature".to_string()];
    names.extend(s.names.iter().cloned());
    let mut parents = vec![None];
    parents.extend(s.parents.iter().map(|p| Some(p.map_or(0, |p| p + 1))));
    let unscaled: Vec<DMat4> = std::iter::once(DMat4::IDENTITY).chain(s.rest_world()).collect();
    let mut sigma = vec![1.0; names.len()];
    for j in 0..names.len() {
        sigma[j] = parents[j].map_or(1.0, |p| sigma[p]) * scale(&names[j]);
    }
    let world: Vec<DMat4> = unscaled.iter().zip(&sigma).map(|(w, &k)| *w * DMat4::from_scale(DVec3::splat(k))).collect();
    character_at(names, parents, &world, &base.mesh)
}

#[test]
fn uniformly_scaled_joints_retarget_as_their_unscaled_world_pose() {
    // An exporter's armature scaled 100 above the hips (Quaternius), the hips themselves
    // scaled 0.1 and an upper arm 0.5: every scaled joint's children have their translations
    // divided by its world scale, so the world rest pose is the unscaled character's.
    let src = rom();
    let scaled = under_armature(&|n| match n {
        "Armature" => 100.0,
        "root" => 0.1,
        "lhumerus" => 0.5,
        _ => 1.0,
    });
    let plain = under_armature(&|_| 1.0);
    let map = identity_map(&src.skeleton);
    let (a, b) = (retarget(&src, &scaled, &map).unwrap(), retarget(&src, &plain, &map).unwrap());
    assert_eq!(a.hips, 1);
    let nt = plain.skeleton.len();
    let size = 1.75;
    for (i, (p, q)) in a.world.iter().zip(&b.world).enumerate() {
        let (j, f) = (i % nt, i / nt);
        assert!((translation(p) - translation(q)).length() < 1e-9 * size, "frame {f} joint {}: {} vs {}", plain.skeleton.names[j], translation(p), translation(q));
        assert!(angle(rotation(p), rotation(q)) < 1e-7, "frame {f} joint {}", plain.skeleton.names[j]);
    }
    // The skin follows the same: world · inverse bind cancels the scales.
    for (p, q) in a.skinning.iter().zip(&b.skinning) {
        assert!(p.abs_diff_eq(*q, 1e-9 * size));
    }
    assert!((a.ground_offset - b.ground_offset).abs() < 1e-12);
    assert!(a.floor_lift.iter().zip(&b.floor_lift).all(|(x, y)| (x - y).abs() < 1e-12));
    assert!(a.ground_offset > 0.0, "the ROM's thigh twists dip the toes: a ground offset is found");
    // The output locals keep each joint's rest scale; the hips' translation is in the
    // armature's units (a hundredth of a metre per unit).
    let (root, hum) = (scaled.skeleton.index_of("root").unwrap(), scaled.skeleton.index_of("lhumerus").unwrap());
    for f in [0, 100, a.motion.num_frames() - 1] {
        for (j, k) in [(0, 100.0), (root, 0.1), (hum, 0.5), (root + 1, 1.0)] {
            let (s, _, _) = a.motion.local[f * nt + j].to_scale_rotation_translation();
            assert!((s - DVec3::splat(k)).abs().max_element() < 1e-12 * k, "frame {f} joint {j}: scale {s}");
        }
        let (ta, tb) = (translation(&a.motion.local[f * nt + root]), translation(&b.motion.local[f * nt + root]));
        assert!((ta * 100.0 - tb).length() < 1e-9, "{ta} vs {tb}");
    }
}

/// The procedural character under an unmapped `Bone` joint at the origin (a Quaternius root),
/// with `lfoot`'s parent (index in the procedural skeleton, `Bone` = `None`) chosen, world rest
/// pose unchanged.
fn with_foot_under(parent: Option<&str>) -> Character {
    let base = procedural_character();
    let s = &base.skeleton;
    let mut names = vec!["Bone".to_string()];
    names.extend(s.names.iter().cloned());
    let mut parents = vec![None];
    parents.extend(s.parents.iter().map(|p| Some(p.map_or(0, |p| p + 1))));
    let foot = names.iter().position(|n| n == "lfoot").unwrap();
    parents[foot] = Some(parent.map_or(0, |p| names.iter().position(|n| n == p).unwrap()));
    let world: Vec<DMat4> = std::iter::once(DMat4::IDENTITY).chain(s.rest_world()).collect();
    character_at(names, parents, &world, &base.mesh)
}

#[test]
fn an_ik_foot_under_the_root_is_placed_at_its_shins_end() {
    // The same rig three ways: the foot under its shin, under the unmapped root `Bone`
    // (Quaternius's IK feet), and under the mapped hips. The shin's bone then ends at a
    // linked end; the foot is placed where the shin's posed bone ends, so every joint
    // stands where it does in the ordinary rig, floor lift included.
    let src = rom();
    let map = identity_map(&src.skeleton);
    let ordinary = with_foot_under(Some("ltibia"));
    let r0 = retarget(&src, &ordinary, &map).unwrap();
    let nt = ordinary.skeleton.len();
    let [tibia, foot] = ["ltibia", "lfoot"].map(|n| ordinary.skeleton.index_of(n).unwrap());
    let bone = |r: &Retargeted| *r.bones.iter().find(|b| b.joint == tibia).expect("the shin has a bone");
    assert!(!bone(&r0).linked && bone(&r0).child == foot);
    for parent in [None, Some("root")] {
        let ik = with_foot_under(parent);
        let r = retarget(&src, &ik, &map).unwrap();
        assert!(bone(&r).linked && bone(&r).child == foot, "{parent:?}");
        // The root's bone to the foot (hips → ankle, through the whole leg) is no bone.
        assert!(r.bones.len() == r0.bones.len(), "{parent:?}: {} bones, {} in the ordinary rig", r.bones.len(), r0.bones.len());
        assert!((r.scale - r0.scale).abs() < 1e-12 && (r.ground_offset - r0.ground_offset).abs() < 1e-12);
        assert!(r.floor_lift.iter().zip(&r0.floor_lift).all(|(a, b)| (a - b).abs() < 1e-12));
        for (i, (p, q)) in r.world.iter().zip(&r0.world).enumerate() {
            assert!((translation(p) - translation(q)).length() < 1e-9, "{parent:?} frame {} joint {}: {} vs {}", i / nt, ordinary.skeleton.names[i % nt], translation(p), translation(q));
            assert!(angle(rotation(p), rotation(q)) < 1e-7);
        }
        let cos = bone_direction_cosines(&r, &src);
        assert!(cos.iter().all(|&c| c > 0.9999), "{parent:?}: worst {}", cos.iter().copied().fold(1.0, f64::min));
    }
}

/// An arm along +X: `chest` (root, 1 m up) with a `leg` straight down to the floor and
/// `upperarm` → `forearm` → `hand` along +X; `twist` adds a `twist` joint halfway along the
/// upper arm, on the `"path"` to the forearm or `"beside"` it (a leaf child of the upper arm),
/// `muscle` a leaf 10 cm off the bone.
/// Returns names, parents and world positions (rest rotations are the identity).
fn arm_rig(twist: Option<&str>, muscle: bool) -> (Vec<String>, Vec<Option<usize>>, Vec<DVec3>) {
    let mut names: Vec<String> = ["chest", "leg", "upperarm"].map(String::from).to_vec();
    let mut parents = vec![None, Some(0), Some(0)];
    let mut at = vec![DVec3::Y, DVec3::ZERO, DVec3::new(0.2, 1.0, 0.0)];
    let mut push = |name: &str, parent: usize, p: DVec3| {
        names.push(name.into());
        parents.push(Some(parent));
        at.push(p);
        names.len() - 1
    };
    let forearm_parent = match twist {
        Some("path") => push("twist", 2, DVec3::new(0.35, 1.0, 0.0)),
        Some("beside") => {
            push("twist", 2, DVec3::new(0.35, 1.0, 0.0));
            2
        }
        _ => 2,
    };
    if muscle {
        push("muscle", 2, DVec3::new(0.35, 1.1, 0.0));
    }
    let forearm = push("forearm", forearm_parent, DVec3::new(0.5, 1.0, 0.0));
    push("hand", forearm, DVec3::new(0.75, 1.0, 0.0));
    (names, parents, at)
}

#[test]
fn twist_joints_take_their_share_of_the_forearms_twist() {
    // The source: the plain arm, the forearm twisting about its bone (+X) by 90°, then bent
    // 40° on top, then twisting back −60° under a 30° bend with the upper arm raised 20°.
    let (names, parents, at) = arm_rig(None, false);
    let world: Vec<DMat4> = at.iter().map(|&p| DMat4::from_translation(p)).collect();
    let skeleton = character_at(names.clone(), parents.clone(), &world, &Default::default()).skeleton;
    let nj = skeleton.len();
    let deg = |d: f64| d.to_radians();
    let frames: [(DQuat, DQuat, f64); 4] = [
        (DQuat::IDENTITY, DQuat::IDENTITY, 0.0),
        (DQuat::IDENTITY, DQuat::from_rotation_x(deg(90.0)), 90.0),
        (DQuat::IDENTITY, DQuat::from_rotation_z(deg(40.0)) * DQuat::from_rotation_x(deg(90.0)), 90.0),
        (DQuat::from_rotation_z(deg(20.0)), DQuat::from_rotation_x(deg(-60.0)) * DQuat::from_rotation_z(deg(30.0)), -60.0),
    ];
    let mut local = Vec::new();
    for (upper, fore, _) in frames {
        for j in 0..nj {
            let turn = match names[j].as_str() {
                "upperarm" => upper,
                "forearm" => fore,
                _ => DQuat::IDENTITY,
            };
            local.push(skeleton.rest_local[j] * DMat4::from_quat(turn));
        }
    }
    let src = Motion::new(skeleton, 30.0, local).unwrap();
    let map = identity_map(&src.skeleton);
    let plain = retarget(&src, &character_at(names, parents, &world, &Default::default()), &map).unwrap();
    assert_eq!(plain.axes, DMat3::IDENTITY);
    for kind in ["path", "beside"] {
        let (names, parents, at) = arm_rig(Some(kind), kind == "beside");
        let world: Vec<DMat4> = at.iter().map(|&p| DMat4::from_translation(p)).collect();
        let c = character_at(names, parents, &world, &Default::default());
        let r = retarget(&src, &c, &map).unwrap();
        let nt = c.skeleton.len();
        let joint = |n: &str| c.skeleton.index_of(n).unwrap();
        let rot = |f: usize, n: &str| rotation(&r.world[f * nt + joint(n)]);
        for (f, (_, _, twist)) in frames.iter().enumerate() {
            // Halfway along the bone: half the twist, about the bone, on the upper arm's turn.
            let expected = rot(f, "upperarm") * DQuat::from_rotation_x(deg(twist / 2.0));
            assert!(angle(rot(f, "twist"), expected) < 1e-7, "{kind} frame {f}: the twist joint is {}° off", angle(rot(f, "twist"), expected).to_degrees());
            // The forearm and hand stand and turn exactly as on the arm without a twist joint.
            for n in ["upperarm", "forearm", "hand"] {
                let (p, q) = (&r.world[f * nt + joint(n)], &plain.world[f * nj + src.skeleton.index_of(n).unwrap()]);
                assert!((translation(p) - translation(q)).length() < 1e-12, "{kind} frame {f} {n}: {} vs {}", translation(p), translation(q));
                assert!(angle(rotation(p), rotation(q)) < 1e-7, "{kind} frame {f} {n}");
            }
            // A helper 10 cm off the bone (a third of its length) is no twist joint.
            if kind == "beside" {
                assert!(angle(rot(f, "muscle"), rot(f, "upperarm")) < 1e-7, "frame {f}");
            }
        }
    }
}
