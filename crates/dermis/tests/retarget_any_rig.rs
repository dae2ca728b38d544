//! Issue 17's goals: CMU clips (ASF and BVH) retarget automatically onto every humanoid of
//! the shared data — joint roles inferred on both sides, no hand-written map — with no NaN,
//! the feet on the floor and the knees and elbows bent as the source bends them; foot
//! skating is reported.

mod common;

use dermis::character::Character;
use dermis::io::{load_character, load_motion, CharacterOptions, MotionOptions};
use dermis::motion::Motion;
use dermis::retarget::{character_roles, joint_map_for, match_posture, measure_retarget, motion_roles, QualityOptions, RetargetOptions};
use dermis::skeleton::roles::Role;
use dermis::skeleton::Side;

const HUMANOIDS: &[&str] = &[
    "characters/makehuman/default.mhskel",
    "characters/cesiumman/CesiumMan.glb",
    "characters/corpus/quaternius_knight/KnightCharacter.glb",
    "characters/corpus/quaternius_platformer_character/Character.glb",
    "characters/corpus/quaternius_platformer_character/Character_HumanoidRig.glb",
    "characters/corpus/quaternius_cyberpunk_character/Character.glb",
    "characters/corpus/quaternius_modular_women_witch/Witch.glb",
    "characters/corpus/quaternius_mech_george/George.glb",
    "characters/corpus/kaykit_manny/manny_med_mod.gltf",
    "characters/corpus/quaternius_male_casual_fbx/Male_Casual.fbx",
];

fn character(path: &str) -> Character {
    load_character(common::data_file(path), &CharacterOptions::default()).unwrap_or_else(|e| panic!("{path}: {e}")).character
}

/// Five CMU clips: four ASF/AMC and a BVH walk, at most 400 frames each.
fn clips() -> Vec<(String, Motion)> {
    let mut out = Vec::new();
    let files: [&[&str]; 5] = [
        &["mocap/asf-amc/zombie.asf", "mocap/asf-amc/zombie.amc"],
        &["mocap/asf-amc/lambada.asf", "mocap/asf-amc/lambada.amc"],
        &["mocap/asf-amc/backflip.asf", "mocap/asf-amc/backflip.amc"],
        &["mocap/asf-amc/charleston.asf", "mocap/asf-amc/charleston1.amc"],
        &["mocap/bvh/131_01.bvh"],
    ];
    for f in files {
        let paths: Vec<_> = f.iter().map(|p| common::data_file(p)).collect();
        let m = load_motion(&paths, &MotionOptions::default()).unwrap().motion;
        let frames = m.num_frames().min(400);
        let ns = m.skeleton.len();
        let local = m.local[..frames * ns].to_vec();
        let clip = Motion::new(m.skeleton.clone(), m.fps, local).unwrap();
        out.push((f.last().unwrap().rsplit('/').next().unwrap().to_string(), clip));
    }
    out
}

/// Every labelled role of the character is driven by the same role of the motion.
#[test]
fn maps_pair_roles_from_asf_and_bvh() {
    let asf = load_motion(&[common::data_file("mocap/asf-amc/zombie.asf"), common::data_file("mocap/asf-amc/zombie.amc")], &MotionOptions::default()).unwrap().motion;
    let bvh = load_motion(&[common::data_file("mocap/bvh/131_01.bvh")], &MotionOptions::default()).unwrap().motion;
    for path in HUMANOIDS {
        let c = character(path);
        let target = character_roles(&c).unwrap();
        for m in [&asf, &bvh] {
            let source = motion_roles(&m.skeleton).unwrap();
            let map = joint_map_for(&c, &m.skeleton).unwrap();
            for side in [Side::Left, Side::Right] {
                for role in [Role::Pelvis, Role::Head, Role::Thigh(side), Role::Shin(side), Role::UpperArm(side), Role::Forearm(side)] {
                    let (Some(t), Some(s)) = (target.joint(role), source.joint(role)) else { panic!("{path}: {role} missing") };
                    let pair = (c.skeleton.names[t].clone(), m.skeleton.names[s].clone());
                    assert!(map.pairs.contains(&pair), "{path}: {role} {pair:?} not in the map");
                }
            }
        }
    }
}

#[test]
fn cmu_clips_onto_every_humanoid() {
    let clips = clips();
    let mut failures = Vec::new();
    for path in HUMANOIDS {
        let c = character(path);
        for (name, clip) in &clips {
            let (map, r) = match match_posture(clip, &c, None, &RetargetOptions::default()) {
                Ok(x) => x,
                Err(e) => {
                    failures.push(format!("{name} -> {path}: {e}"));
                    continue;
                }
            };
            if !r.skinning.iter().all(|m| m.is_finite()) {
                failures.push(format!("{name} -> {path}: NaN"));
                continue;
            }
            let q = measure_retarget(&r, clip, &c, &QualityOptions::default()).unwrap().expect("limbs");
            // A rig whose shins end the leg (no foot joint: the cyberpunk character's IK feet
            // move no skin) has no knee to measure and no leg length.
            let leg = q.leg_length.unwrap_or(f64::NAN);
            let knees: Vec<f64> = q.limbs.iter().filter(|l| l.label.ends_with("knee")).map(|l| l.mean_abs_error_deg).collect();
            let elbows: Vec<f64> = q.limbs.iter().filter(|l| l.label.ends_with("elbow")).map(|l| l.mean_abs_error_deg).collect();
            let sink = q.feet.iter().map(|f| f.skin_penetration.as_ref().unwrap_or(&f.penetration).max_leg).fold(0.0, f64::max);
            let per_plant = |s: &dermis::retarget::Skating| if s.plants > 0 { s.slide_leg / s.plants as f64 } else { 0.0 };
            let slide = q.feet.iter().map(|f| per_plant(&f.skating)).fold(0.0, f64::max);
            let source_slide = q.feet.iter().filter_map(|f| f.source_skating.as_ref()).map(per_plant).fold(0.0, f64::max);
            eprintln!(
                "{name:>16} -> {:<28} {:>2} pairs  knee err {:>5.2}°  elbow err {:>5.2}°  sink {:>5.2}% leg  slide {:>5.2}% leg per plant (source {:>5.2}%)",
                c.name,
                map.pairs.len(),
                knees.iter().copied().fold(0.0, f64::max),
                elbows.iter().copied().fold(0.0, f64::max),
                100.0 * sink,
                100.0 * slide,
                100.0 * source_slide
            );
            if knees.iter().chain(&elbows).any(|&e| e > 10.0) {
                failures.push(format!("{name} -> {path}: knee {knees:?} elbow {elbows:?} degrees off the source on average"));
            }
            if sink > 0.03 {
                failures.push(format!("{name} -> {path}: the feet sink {:.1}% of the leg ({leg:.3}) below the floor", 100.0 * sink));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
