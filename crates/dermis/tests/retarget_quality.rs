//! Retarget quality (issue 17) on known answers and on real data: a motion retargeted onto its
//! own skeleton bends its limbs exactly as the source does, and CMU 131_01 (a walk) put onto
//! MakeHuman, CesiumMan and the procedural character keeps its knees and elbows, and its feet
//! out of the floor.

mod common;

use dermis::character::procedural::procedural_character;
use dermis::character::range_of_motion::range_of_motion;
use dermis::character::{read_gltf, Character};
use dermis::motion::{read_bvh, Motion};
use dermis::retarget::JointMap;
use dermis::retarget::{
    foot_skin_points, joint_map_for, match_posture, retarget, retarget_quality, retarget_quality_with_skin, Foot, Limb, QualityOptions, RetargetOptions, RetargetQuality, Skating,
};
use dermis::skeleton::Skeleton;
use glam::{DMat4, DQuat, DVec3};

/// The limbs and feet of a rig by joint name: `(label, [upper, middle, lower])` per limb,
/// `(label, ankle, toe)` per foot.
struct Rig {
    limbs: [(&'static str, [&'static str; 3]); 4],
    feet: [(&'static str, &'static str, &'static str); 2],
}

/// CMU BVH (cgspeed) names.
const CMU_BVH: Rig = Rig {
    limbs: [
        ("left_knee", ["LeftHip", "LeftKnee", "LeftAnkle"]),
        ("right_knee", ["RightHip", "RightKnee", "RightAnkle"]),
        ("left_elbow", ["LeftShoulder", "LeftElbow", "LeftWrist"]),
        ("right_elbow", ["RightShoulder", "RightElbow", "RightWrist"]),
    ],
    feet: [("left_foot", "LeftAnkle", "LeftToe"), ("right_foot", "RightAnkle", "RightToe")],
};

/// CMU ASF names: the procedural character's.
const CMU_ASF: Rig = Rig {
    limbs: [
        ("left_knee", ["lfemur", "ltibia", "lfoot"]),
        ("right_knee", ["rfemur", "rtibia", "rfoot"]),
        ("left_elbow", ["lhumerus", "lradius", "lwrist"]),
        ("right_elbow", ["rhumerus", "rradius", "rwrist"]),
    ],
    feet: [("left_foot", "lfoot", "ltoes"), ("right_foot", "rfoot", "rtoes")],
};

/// MakeHuman `default.mhskel`.
const MAKEHUMAN: Rig = Rig {
    limbs: [
        ("left_knee", ["upperleg01.L", "lowerleg01.L", "foot.L"]),
        ("right_knee", ["upperleg01.R", "lowerleg01.R", "foot.R"]),
        ("left_elbow", ["upperarm01.L", "lowerarm01.L", "wrist.L"]),
        ("right_elbow", ["upperarm01.R", "lowerarm01.R", "wrist.R"]),
    ],
    feet: [("left_foot", "foot.L", "toe3-1.L"), ("right_foot", "foot.R", "toe3-1.R")],
};

/// Khronos CesiumMan (its arm joints are numbered from the hand on the left, from the
/// shoulder on the right).
const CESIUMMAN: Rig = Rig {
    limbs: [
        ("left_knee", ["leg_joint_L_1", "leg_joint_L_2", "leg_joint_L_3"]),
        ("right_knee", ["leg_joint_R_1", "leg_joint_R_2", "leg_joint_R_3"]),
        ("left_elbow", ["Skeleton_arm_joint_L__4_", "Skeleton_arm_joint_L__3_", "Skeleton_arm_joint_L__2_"]),
        ("right_elbow", ["Skeleton_arm_joint_R", "Skeleton_arm_joint_R__2_", "Skeleton_arm_joint_R__3_"]),
    ],
    feet: [("left_foot", "leg_joint_L_3", "leg_joint_L_5"), ("right_foot", "leg_joint_R_3", "leg_joint_R_5")],
};

fn joint(s: &Skeleton, name: &str) -> usize {
    s.index_of(name).unwrap_or_else(|| panic!("no joint '{name}' in {:?}", &s.names[..s.len().min(8)]))
}

/// Limbs pairing the character rig `target` with the source rig `source`, and the character's feet.
fn limbs_and_feet(target: &Rig, t: &Skeleton, source: &Rig, s: &Skeleton) -> (Vec<Limb>, Vec<Foot>) {
    let limbs = target
        .limbs
        .iter()
        .zip(&source.limbs)
        .map(|((label, tj), (_, sj))| Limb { label: label.to_string(), target: tj.map(|n| joint(t, n)), source: sj.map(|n| joint(s, n)) })
        .collect();
    let feet = target.feet.iter().map(|&(label, ankle, toe)| Foot { label: label.to_string(), ankle: joint(t, ankle), toe: Some(joint(t, toe)) }).collect();
    (limbs, feet)
}

/// The character's rest floor: its lowest bind-pose vertex.
fn floor_of(c: &Character) -> f64 {
    c.mesh.positions.iter().map(|p| p.y as f64).fold(f64::MAX, f64::min)
}

fn identity_map(s: &Skeleton) -> JointMap {
    JointMap::user(s.names.iter().map(|n| (n.clone(), n.clone())).collect())
}

fn print(what: &str, q: &RetargetQuality) {
    let leg = q.leg_length.unwrap_or(f64::NAN);
    eprintln!("{what}: {} frames, leg {leg:.3}", q.frames);
    for l in &q.limbs {
        eprintln!(
            "  {:<11} flexion error mean {:.3}° max {:.3}° (frame {}), bias {:+.3}°; mean flexion {:.1}° on the character, {:.1}° on the source; max {:.1}° / {:.1}°",
            l.label, l.mean_abs_error_deg, l.max_abs_error_deg, l.worst_frame, l.mean_error_deg, l.mean_target_deg, l.mean_source_deg, l.max_target_deg, l.max_source_deg
        );
    }
    let skating = |s: &Skating| {
        format!(
            "planted {} frames ({:.2} s) in {} plants, slide {:.4} ({:.2} cm, {:.2}% leg, per plant), drift {:.4} ({:.1}% leg), mean {:.4}/s ({:.2}% leg/s), max {:.4}/s ({:.1}% leg/s), min lift {:+.4}",
            s.planted_frames,
            s.planted_seconds,
            s.plants,
            s.slide,
            100.0 * s.slide / s.plants.max(1) as f64,
            100.0 * s.slide_leg / s.plants.max(1) as f64,
            s.drift,
            100.0 * s.drift_leg,
            s.mean_speed,
            100.0 * s.mean_speed_leg,
            s.max_speed,
            100.0 * s.max_speed_leg,
            s.min_lift
        )
    };
    for f in &q.feet {
        let skin = f.skin_penetration.map_or("-".to_string(), |p| format!("{:.4} ({:.2}% leg, {} frames), lowest {:+.4} above", p.max, 100.0 * p.max_leg, p.frames, p.lowest));
        eprintln!("  {:<11} character: {}", f.label, skating(&f.skating));
        if let Some(s) = &f.source_skating {
            eprintln!("  {:<11}    source: {}", "", skating(s));
        }
        eprintln!("  {:<11} below the floor: joints {:.4} ({} frames, lowest {:+.4} above), skin {skin}", "", f.penetration.max, f.penetration.frames, f.penetration.lowest);
    }
    if let Some(b) = q.bone_direction {
        eprintln!("  bones: {} mapped, cosine mean {:.6}, min {:.6} (bone {}, frame {}), {:.2}% of bone-frames ≥ 0.99", b.bones, b.mean, b.min, b.worst_bone, b.worst_frame, 100.0 * b.aligned_share);
    }
}

/// A leg (hip → knee → ankle → toe under a pelvis root, 0.45 m bones), posed per frame by the
/// root's translation and the knee's bend, on a skeleton whose whole world is turned by
/// `turn` (the flexion must not see it).
fn leg(frames: &[(DVec3, f64)], turn: DQuat) -> Motion {
    let names = ["pelvis", "hip", "knee", "ankle", "toe"].map(String::from).to_vec();
    let offsets = [DVec3::new(0.0, 0.98, 0.0), DVec3::new(0.1, 0.0, 0.0), DVec3::new(0.0, -0.45, 0.0), DVec3::new(0.0, -0.45, 0.0), DVec3::new(0.0, -0.05, 0.12)];
    let rest: Vec<DMat4> = offsets.iter().map(|&t| DMat4::from_translation(t)).collect();
    let mut local = Vec::new();
    for &(root, bend) in frames {
        local.push(DMat4::from_quat(turn) * DMat4::from_translation(root));
        local.push(rest[1]);
        local.push(rest[2] * DMat4::from_rotation_x(bend));
        local.extend_from_slice(&rest[3..]);
    }
    let skeleton = Skeleton::new(names, vec![None, Some(0), Some(1), Some(2), Some(3)], rest).unwrap();
    Motion::new(skeleton, 24.0, local).unwrap()
}

fn leg_character(s: &Skeleton) -> Character {
    Character::new("leg", Default::default(), s.clone(), s.rest_world().iter().map(|m| m.inverse()).collect(), None)
}

#[test]
fn a_bent_leg_gives_its_angles_and_the_character_is_compared_with_the_source() {
    // The character's leg bends 0°, 45°, 90°, 120°; the source's (turned on its side, 90°
    // about Z) bends 10° less each frame: the error is +10° exactly, whatever the turn.
    let bends = [0.0f64, 45.0, 90.0, 120.0];
    let target = leg(&bends.map(|b| (DVec3::new(0.0, 0.98, 0.0), b.to_radians())), DQuat::IDENTITY);
    let source = leg(&bends.map(|b| (DVec3::new(0.0, 0.98, 0.0), (b - 10.0).to_radians())), DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2));
    let (_, r) = match_posture(&target, &leg_character(&target.skeleton), None, &RetargetOptions::default()).unwrap();
    let knee = Limb { label: "knee".into(), target: [1, 2, 3], source: [1, 2, 3] };
    let q = retarget_quality(&r, &source, &[knee], &[], 0.0, &QualityOptions::default()).unwrap();
    let l = &q.limbs[0];
    assert!((l.mean_target_deg - 63.75).abs() < 1e-9 && (l.max_target_deg - 120.0).abs() < 1e-9, "{l:?}");
    // The source at frame 0 bends −10°: flexion +10° (the angle has no sign).
    assert!((l.mean_source_deg - (10.0 + 35.0 + 80.0 + 110.0) / 4.0).abs() < 1e-9, "{l:?}");
    assert!((l.max_abs_error_deg - 10.0).abs() < 1e-9 && (l.mean_error_deg - 5.0).abs() < 1e-9 && (l.mean_abs_error_deg - 10.0).abs() < 1e-9, "{l:?}");
}

#[test]
fn a_foot_sliding_on_the_floor_skates_and_one_in_the_air_does_not() {
    // 1 cm per frame at 24 fps (0.24 m/s, 0.27 leg lengths per second) for 12 frames on the
    // floor, then 12 frames 0.3 m up sliding the same, then 6 frames standing still on the
    // floor again.
    let mut frames: Vec<(DVec3, f64)> = (0..12).map(|f| (DVec3::new(0.01 * f as f64, 0.98, 0.0), 0.0)).collect();
    frames.extend((12..24).map(|f| (DVec3::new(0.01 * f as f64, 1.28, 0.0), 0.0)));
    frames.extend((24..30).map(|_| (DVec3::new(0.23, 0.98, 0.0), 0.0)));
    let m = leg(&frames, DQuat::IDENTITY);
    let (_, r) = match_posture(&m, &leg_character(&m.skeleton), None, &RetargetOptions::default()).unwrap();
    let knee = Limb { label: "knee".into(), target: [1, 2, 3], source: [1, 2, 3] };
    let foot = Foot { label: "foot".into(), ankle: 3, toe: Some(4) };
    let q = retarget_quality(&r, &m, &[knee], std::slice::from_ref(&foot), 0.0, &QualityOptions::default()).unwrap();
    let f = &q.feet[0].skating;
    // 11 sliding steps and 5 still ones are planted, in two plants; the 12 airborne frames
    // are not.
    assert_eq!((f.planted_frames, f.planted_steps, f.plants), (18, 16, 2), "{f:?}");
    assert!((f.drift - 0.11).abs() < 1e-12 && (f.slide - 0.11).abs() < 1e-12 && (f.planted_seconds - 16.0 / 24.0).abs() < 1e-12, "{f:?}");
    assert!((f.mean_speed - 0.11 / (16.0 / 24.0)).abs() < 1e-9 && (f.max_speed - 0.24).abs() < 1e-9, "{f:?}");
    // The floor at 5 cm above the rest floor: the toe (3 cm at rest) is 2 cm under it when
    // standing, never in the air.
    let q = retarget_quality(&r, &m, &[], &[foot], 0.05, &QualityOptions { leg_length: Some(0.9), ..Default::default() }).unwrap();
    let p = q.feet[0].penetration;
    assert!((p.max - 0.02).abs() < 1e-12 && p.frames == 18 && (p.max_leg - 0.02 / 0.9).abs() < 1e-12, "{p:?}");
}

#[test]
fn a_foot_below_the_floor_penetrates_by_its_depth() {
    // The whole leg lowered until the toe stands at floor − 0.05 (floor 0.2, toe 0.03 at rest).
    let m = leg(&[(DVec3::new(0.0, 0.98 + 0.2 - 0.08, 0.0), 0.0); 4], DQuat::IDENTITY);
    let (_, r) = match_posture(&m, &leg_character(&m.skeleton), None, &RetargetOptions::default()).unwrap();
    let foot = Foot { label: "foot".into(), ankle: 3, toe: Some(4) };
    let q = retarget_quality(&r, &m, &[], &[foot], 0.2, &QualityOptions { leg_length: Some(0.9), ..Default::default() }).unwrap();
    let p = q.feet[0].penetration;
    assert!((p.max - 0.05).abs() < 1e-12 && p.frames == 4, "{p:?}");
}

#[test]
fn a_motion_retargeted_onto_its_own_skeleton_keeps_its_flexion() {
    let c = procedural_character();
    let rom = range_of_motion(&c.skeleton).unwrap().motion;
    let r = retarget(&rom, &c, &identity_map(&c.skeleton)).unwrap();
    let (limbs, feet) = limbs_and_feet(&CMU_ASF, &c.skeleton, &CMU_ASF, &rom.skeleton);
    let q = retarget_quality(&r, &rom, &limbs, &feet, floor_of(&c), &QualityOptions::default()).unwrap();
    print("range of motion -> procedural (identity map)", &q);
    // The clip bends knees and elbows 150° about X (knees) and Y (elbows) in the joints'
    // frames. The arms are straight at rest, so the elbows flex 150°; the thigh and shin meet
    // at a small angle at rest, so the knees flex 150° plus that, as the rest bones give it.
    let p = c.skeleton.rest_positions();
    let bone = |a: &str, b: &str| p[joint(&c.skeleton, b)] - p[joint(&c.skeleton, a)];
    let (u, v) = (bone("lfemur", "ltibia"), DQuat::from_rotation_x(150f64.to_radians()) * bone("ltibia", "lfoot"));
    let knee = u.cross(v).length().atan2(u.dot(v)).to_degrees();
    assert!(knee > 150.0 && knee < 153.0, "{knee}");
    for l in &q.limbs {
        assert!(l.max_abs_error_deg < 1e-6, "{l:?}");
        let want = if l.label.ends_with("knee") { knee } else { 150.0 };
        assert!((l.max_source_deg - want).abs() < 1e-6 && (l.max_target_deg - want).abs() < 1e-6, "{l:?} {want}");
    }
    let b = q.bone_direction.unwrap();
    assert!(b.mean > 1.0 - 1e-9 && b.min > 1.0 - 1e-9 && b.aligned_share == 1.0, "{b:?}");
    for f in &q.feet {
        assert!(f.penetration.max < 1e-9, "{f:?}");
    }
}

#[test]
fn cmu_walk_onto_makehuman_cesiumman_and_procedural() {
    let walk = read_bvh(common::data_file("mocap/bvh/131_01.bvh")).unwrap().motion;
    let mh = common::makehuman();
    let cesium = read_gltf(common::data_file("characters/cesiumman/CesiumMan.glb")).unwrap().character;
    for (c, rig) in [(mh, &MAKEHUMAN), (cesium, &CESIUMMAN), (procedural_character(), &CMU_ASF)] {
        let map = joint_map_for(&c, &walk.skeleton).unwrap();
        let r = retarget(&walk, &c, &map).unwrap();
        let (limbs, feet) = limbs_and_feet(rig, &c.skeleton, &CMU_BVH, &walk.skeleton);
        let floor = floor_of(&c);
        let q = if c.weights.is_some() {
            let skin: Vec<Vec<DVec3>> = feet.iter().map(|f| foot_skin_points(&c, &r.skinning, f).unwrap()).collect();
            retarget_quality_with_skin(&r, &walk, &limbs, &feet, &skin, floor, &QualityOptions::default()).unwrap()
        } else {
            retarget_quality(&r, &walk, &limbs, &feet, floor, &QualityOptions::default()).unwrap()
        };
        print(&format!("131_01 -> {} ({})", c.name, map.source), &q);
        for l in &q.limbs {
            assert!(l.mean_abs_error_deg < 10.0, "{}: {l:?}", c.name);
        }
        for f in &q.feet {
            assert!(f.penetration.max_leg <= 0.03, "{}: {f:?}", c.name);
            if let Some(p) = f.skin_penetration {
                assert!(p.max_leg <= 0.03, "{}: {p:?}", c.name);
            }
            // A walk plants each foot for a good part of the clip: the source's for 40% of it
            // and more (56% on 131_01), the character's (hovering up to 5% of its leg above its
            // standing height: CesiumMan's left foot) for 15% and more.
            let source = f.source_skating.unwrap();
            assert!(source.planted_frames * 10 >= q.frames * 4 && f.skating.planted_frames * 100 >= q.frames * 15, "{}: {f:?}", c.name);
            // And each plant slides less than 3% of the leg, as the source's own do (1.7%).
            for s in [&f.skating, &source] {
                assert!(s.slide_leg <= 0.03 * s.plants as f64, "{}: {f:?}", c.name);
            }
        }
        assert!(q.bone_direction.unwrap().min >= 0.99, "{}: {:?}", c.name, q.bone_direction);
    }
}
