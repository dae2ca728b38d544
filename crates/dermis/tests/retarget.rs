//! Retargeting every motion in the shared data onto MakeHuman, CesiumMan and the procedural
//! character.

mod common;

use dermis::character::procedural::procedural_character;
use dermis::character::{read_gltf, Character};
use dermis::motion::{read_acclaim, read_bvh, AcclaimOptions, Motion};
use dermis::retarget::{bone_direction_cosines, character_roles, joint_map_for, retarget, retarget_with_options, JointMap, RetargetOptions};
use dermis::skeleton::roles::Role;
use dermis::skeleton::Side;
use dermis::weights::Weights;
use glam::{DMat4, DVec3};

fn characters() -> Vec<Character> {
    let mh = common::makehuman();
    let cesium = read_gltf(common::data_file("characters/cesiumman/CesiumMan.glb")).unwrap().character;
    vec![mh, cesium, procedural_character()]
}

fn motions() -> Vec<(String, Motion)> {
    let mut out = Vec::new();
    for (asf, amc) in [("zombie", "zombie"), ("lambada", "lambada"), ("backflip", "backflip"), ("charleston", "charleston1")] {
        let a = read_acclaim(
            common::data_file(&format!("mocap/asf-amc/{asf}.asf")),
            common::data_file(&format!("mocap/asf-amc/{amc}.amc")),
            &AcclaimOptions::default(),
        )
        .unwrap();
        out.push((format!("{amc}.amc"), a.motion));
    }
    for bvh in ["131_01", "131_02", "scaled_131_01", "walk1", "dance1", "zombieWalk1"] {
        out.push((format!("{bvh}.bvh"), read_bvh(common::data_file(&format!("mocap/bvh/{bvh}.bvh"))).unwrap().motion));
    }
    out
}

/// The joint with `role` on the character (inferred roles).
fn role_joint(c: &Character, role: Role) -> usize {
    character_roles(c).unwrap().joint(role).unwrap_or_else(|| panic!("{}: no {role}", c.name))
}

/// Rest length of the character's left leg (thigh + shin), from its roles.
fn leg_length(c: &Character) -> f64 {
    let joint = |r: Role| role_joint(c, r);
    let p = c.skeleton.rest_positions();
    (p[joint(Role::Shin(Side::Left))] - p[joint(Role::Thigh(Side::Left))]).length() + (p[joint(Role::Foot(Side::Left))] - p[joint(Role::Shin(Side::Left))]).length()
}

/// The character's weights: authored ones, else (the procedural character) each vertex bound
/// rigidly to the bone segment nearest to it.
fn weights_of(c: &Character) -> Weights {
    if let Some(w) = &c.weights {
        return w.clone();
    }
    let p = c.skeleton.rest_positions();
    let children = c.skeleton.children();
    let indices = c
        .mesh
        .positions
        .iter()
        .map(|v| {
            let v = v.as_dvec3();
            let dist = |j: usize| {
                children[j]
                    .iter()
                    .map(|&k| {
                        let (a, b) = (p[j], p[k]);
                        let t = if (b - a).length_squared() > 0.0 { ((v - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0) } else { 0.0 };
                        (v - (a + (b - a) * t)).length()
                    })
                    .fold((v - p[j]).length(), f64::min)
            };
            (0..p.len()).min_by(|&a, &b| dist(a).total_cmp(&dist(b))).unwrap() as u32
        })
        .collect::<Vec<u32>>();
    let n = indices.len();
    Weights::new(1, indices, vec![1.0; n], c.skeleton.len()).unwrap()
}

/// Lowest skinned vertex height (linear blend skinning) in every frame.
fn lowest_vertex_per_frame(c: &Character, w: &Weights, skinning: &[DMat4]) -> Vec<f64> {
    let nt = c.skeleton.len();
    skinning
        .chunks_exact(nt)
        .map(|k| {
            let mut lowest = f64::MAX;
            for (v, rest) in c.mesh.positions.iter().enumerate() {
                let (idx, val) = w.vertex(v);
                let rest = rest.as_dvec3();
                let mut y = 0.0;
                let mut total = 0.0;
                for (&j, &wt) in idx.iter().zip(val) {
                    y += wt as f64 * k[j as usize].transform_point3(rest).y;
                    total += wt as f64;
                }
                if total > 0.0 {
                    lowest = lowest.min(y / total);
                }
            }
            lowest
        })
        .collect()
}

#[test]
fn every_motion_onto_every_character() {
    let chars = characters();
    for (name, motion) in motions() {
        for c in &chars {
            let map = joint_map_for(c, &motion.skeleton).unwrap_or_else(|e| panic!("{name} -> {}: {e}", c.name));
            let r = retarget(&motion, c, &map).unwrap_or_else(|e| panic!("{name} -> {}: {e}", c.name));
            let nt = c.skeleton.len();
            assert_eq!(r.motion.num_frames(), motion.num_frames());
            assert_eq!(r.skinning.len(), motion.num_frames() * nt);
            assert!(r.skinning.iter().all(|m| m.is_finite()), "{name} -> {}: NaN", c.name);
            assert!(r.bones.len() >= 8, "{name} -> {}: only {} mapped bones ({})", c.name, r.bones.len(), map.source);
            let cos = bone_direction_cosines(&r, &motion);
            let (worst_i, worst) = cos.iter().copied().enumerate().fold((0, 1.0), |a, (i, c)| if c < a.1 { (i, c) } else { a });
            let b = r.bones[worst_i % r.bones.len()];
            eprintln!(
                "{name:>18} -> {:<11} map {:<28} {:>3} bones, scale {:.4}, worst cosine {worst:.6}",
                c.name,
                map.source,
                r.bones.len(),
                r.scale
            );
            assert!(
                worst >= 0.99,
                "{name} -> {}: bone {} -> {} has cosine {worst} at frame {}",
                c.name,
                c.skeleton.names[b.joint],
                c.skeleton.names[b.child],
                worst_i / r.bones.len()
            );
        }
    }
}

/// The walks in the shared data: CMU 131_01, 131_02 (and the metre-scaled 131_01) and
/// MakeHuman's walk1 and zombieWalk1 (Z-up, soft1 rig). dance1 is a single frame.
const WALKS: &[&str] = &["131_01", "131_02", "scaled_131_01", "walk1", "zombieWalk1"];

#[test]
fn walking_feet_stay_on_the_floor() {
    let chars = characters();
    let weights: Vec<Weights> = chars.iter().map(weights_of).collect();
    let mut failures = Vec::new();
    for walk_name in WALKS {
        let walk = read_bvh(common::data_file(&format!("mocap/bvh/{walk_name}.bvh"))).unwrap().motion;
        for (c, w) in chars.iter().zip(&weights) {
            let map = joint_map_for(c, &walk.skeleton).unwrap();
            let r = retarget(&walk, c, &map).unwrap();
            let nt = c.skeleton.len();
            let rest = c.skeleton.rest_positions();
            let leg = leg_length(c);
            assert!(r.skinning.iter().all(|m| m.is_finite()));
            // Sinking: how far the skinned mesh (authored weights; rigid nearest-bone binding
            // for the procedural character) goes below the floor its rest pose stands on.
            let floor = c.mesh.positions.iter().map(|p| p.y as f64).fold(f64::MAX, f64::min);
            let lowest = lowest_vertex_per_frame(c, w, &r.skinning);
            let sink = lowest.iter().map(|&y| floor - y).fold(f64::MIN, f64::max);
            // The same without floor contact: what the step buys, and a check that it only
            // ever raises the root, by a lift that changes smoothly.
            let off = retarget_with_options(&walk, c, &map, &RetargetOptions { floor_contact: false }).unwrap();
            let sink_off = lowest_vertex_per_frame(c, w, &off.skinning).iter().map(|&y| floor - y).fold(f64::MIN, f64::max);
            assert!(off.floor_lift.iter().all(|&y| y == 0.0));
            assert!(r.floor_lift.iter().all(|&y| y >= 0.0 && y.is_finite()));
            let max_step = r.floor_lift.windows(2).map(|p| (p[1] - p[0]).abs()).fold(0.0, f64::max);
            // Smoothed: the root rises and settles slower than 0.2 m/s (a foot lifts ~2 m/s).
            assert!(max_step * walk.fps <= 0.2, "{walk_name} -> {}: the lift jumps {max_step} m in one frame at {} fps", c.name, walk.fps);
            let floor_bones: Vec<&str> = r.bones.iter().filter(|b| b.floor).map(|b| c.skeleton.names[b.joint].as_str()).collect();
            let max_lift = r.floor_lift.iter().copied().fold(0.0, f64::max);
            eprintln!(
                "{walk_name:>13} -> {:<11} leg {leg:.3} m, deepest sink below the floor {:+.2}% of leg without floor contact, {:+.2}% with (max lift {max_lift:.4} m), floor bones {floor_bones:?}",
                c.name,
                100.0 * sink_off / leg,
                100.0 * sink / leg
            );
            // Every pairing within 5% of the leg: CesiumMan has no ball-of-foot joint (its
            // "toe" joint hinges the whole 15 cm forefoot 3 cm ahead of the ankle), so without
            // floor contact its rigid forefoot tips into the floor (6.2% on 131_02).
            if sink > 0.05 * leg {
                failures.push(format!("{walk_name} -> {}: the feet sink {sink:.4} m below the floor (leg {leg:.3})", c.name));
            }
            // The feet are the floor bones, both of them, in every pairing.
            assert_eq!(floor_bones.len(), 2, "{walk_name} -> {}: floor bones {floor_bones:?}", c.name);
            // The character walks forward, the way its feet point: the CMU walks travel metres.
            if walk_name.contains("131") {
                let hips = r.hips;
                let travel = r.world[(r.motion.num_frames() - 1) * nt + hips].w_axis.truncate() - r.world[hips].w_axis.truncate();
                let forward = (rest[role_joint(c, Role::Toe(Side::Left))] - rest[role_joint(c, Role::Foot(Side::Left))]).with_y(0.0).normalize();
                let along = travel.with_y(0.0).normalize().dot(forward);
                assert!(travel.with_y(0.0).length() > 1.0 && along > 0.8, "{walk_name} -> {}: walks {travel} but its feet point {forward}", c.name);
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}


/// CMU's BVH skeleton (131_01) onto Quaternius's humanoid armature (Knight, Platformer
/// Character), by hand: `Body` carries the legs and is the hips; `Hips`, a stub below it that
/// carries the spine, and the fingers are left out; the feet hang from the root (IK), not from
/// the shins. `hand` names the hand joint (`Palm` on the Knight, `Fist` on the Platformer).
fn quaternius_map(hand: &str) -> JointMap {
    let mut pairs: Vec<(String, String)> = [("Body", "Hips"), ("Abdomen", "Chest"), ("Torso", "Chest2"), ("Neck", "Neck"), ("Head", "Head")].map(|(a, b)| (a.to_string(), b.to_string())).to_vec();
    for (side, cmu) in [("L", "Left"), ("R", "Right")] {
        for (joint, source) in [("Shoulder", "Collar"), ("UpperArm", "Shoulder"), ("LowerArm", "Elbow"), (hand, "Wrist"), ("UpperLeg", "Hip"), ("LowerLeg", "Knee"), ("Foot", "Ankle")] {
            pairs.push((format!("{joint}.{side}"), format!("{cmu}{source}")));
        }
    }
    JointMap::user(pairs)
}

fn quaternius(file: &str) -> Character {
    read_gltf(common::data_file(&format!("characters/corpus/{file}"))).unwrap().character
}

fn joint(c: &Character, name: &str) -> usize {
    c.skeleton.index_of(name).unwrap_or_else(|| panic!("{}: no joint {name}", c.name))
}

/// The Knight's armature is scaled 100 (folded into its root joint `Bone`, whose children's
/// translations are in hundredths): retargeted from a CMU walk, every bone still points
/// along the source's.
#[test]
fn a_character_scaled_100_at_its_root_retargets() {
    let walk = read_bvh(common::data_file("mocap/bvh/131_01.bvh")).unwrap().motion;
    let knight = quaternius("quaternius_knight/KnightCharacter.glb");
    let (s, _, _) = knight.skeleton.rest_local[joint(&knight, "Bone")].to_scale_rotation_translation();
    assert!((s - DVec3::splat(100.0)).abs().max_element() < 0.01, "the Knight's root is scaled {s}");
    let r = retarget(&walk, &knight, &quaternius_map("Palm")).unwrap();
    assert!(r.world.iter().chain(&r.skinning).all(|m| m.is_finite()));
    assert_eq!(knight.skeleton.names[r.hips], "Body");
    let cos = bone_direction_cosines(&r, &walk);
    let worst = cos.iter().copied().fold(1.0, f64::min);
    eprintln!("131_01 -> Knight: {} bones, scale {:.4}, worst cosine {worst:.6}", r.bones.len(), r.scale);
    // Every mapped joint but the head, hands and feet (no mapped joint beyond them) starts one.
    assert_eq!(r.bones.len(), 14);
    assert!(worst >= 0.99, "worst cosine {worst}");
    // The output keeps the root's scale; the hips' translation is in its hundredths.
    let nt = knight.skeleton.len();
    let f = walk.num_frames() / 2;
    let (s, _, _) = r.motion.local[f * nt + joint(&knight, "Bone")].to_scale_rotation_translation();
    assert!((s - DVec3::splat(100.0)).abs().max_element() < 0.01, "{s}");
    let body = joint(&knight, "Body");
    let from_bone = r.world[f * nt + body].w_axis.truncate() - r.world[f * nt + joint(&knight, "Bone")].w_axis.truncate();
    let ratio = from_bone.length() / r.motion.local[f * nt + body].w_axis.truncate().length();
    assert!((ratio - 100.0).abs() < 0.01, "world / local hips offset {ratio}");
}

/// IK feet (Knight, Platformer Character: `Foot.L` under the root, the shin with no joint
/// below it) are placed at their shins' posed bone ends in every frame of a CMU walk, and
/// stay on the floor.
#[test]
fn ik_feet_stand_at_their_shins_ends() {
    let walk = read_bvh(common::data_file("mocap/bvh/131_01.bvh")).unwrap().motion;
    for (file, hand) in [("quaternius_knight/KnightCharacter.glb", "Palm"), ("quaternius_platformer_character/Character.glb", "Fist")] {
        let c = quaternius(file);
        let r = retarget(&walk, &c, &quaternius_map(hand)).unwrap();
        assert!(r.skinning.iter().all(|m| m.is_finite()), "{file}: NaN");
        let nt = c.skeleton.len();
        let rest = c.skeleton.rest_world();
        let p0: Vec<DVec3> = rest.iter().map(|m| m.w_axis.truncate()).collect();
        let rot = |m: &DMat4| m.to_scale_rotation_translation().1;
        let mut worst_gap: f64 = 0.0;
        for side in ["L", "R"] {
            let [thigh, shin, foot] = ["UpperLeg", "LowerLeg", "Foot"].map(|n| joint(&c, &format!("{n}.{side}")));
            assert_eq!(c.skeleton.parents[foot], c.skeleton.parents[joint(&c, "Body")], "{file}: Foot.{side} hangs from the root");
            let leg = (p0[shin] - p0[thigh]).length() + (p0[foot] - p0[shin]).length();
            let b = r.bones.iter().find(|b| b.joint == shin).unwrap_or_else(|| panic!("{file}: LowerLeg.{side} has no bone"));
            assert!(b.linked && b.child == foot, "{file}: {b:?}");
            for f in 0..walk.num_frames() {
                let w = &r.world[f * nt..(f + 1) * nt];
                let end = w[shin].w_axis.truncate() + rot(&w[shin]) * rot(&rest[shin]).inverse() * (p0[foot] - p0[shin]);
                worst_gap = worst_gap.max((w[foot].w_axis.truncate() - end).length() / leg);
            }
            // The feet walk with the body: not left at the root's rest place.
            let travel = |j: usize| (r.world[(walk.num_frames() - 1) * nt + j].w_axis.truncate() - r.world[j].w_axis.truncate()).with_y(0.0).length();
            assert!(travel(foot) > 0.8 * travel(r.hips) && travel(r.hips) > 2.0 * leg, "{file}: Foot.{side} travels {:.3}, the hips {:.3}", travel(foot), travel(r.hips));
        }
        assert!(worst_gap <= 0.01, "{file}: a foot is {:.3}% of the leg from its shin's end", 100.0 * worst_gap);
        // Sinking: the lowest point of the skinned feet (the vertices with at least half their
        // weight on a foot) against the floor the mesh stands on at rest. (131_01 kneels at
        // frame 384: the Platformer's fat knee goes under, as the source's knee touches down.)
        let leg = (p0[joint(&c, "LowerLeg.L")] - p0[joint(&c, "UpperLeg.L")]).length() + (p0[joint(&c, "Foot.L")] - p0[joint(&c, "LowerLeg.L")]).length();
        let floor = c.mesh.positions.iter().map(|p| p.y as f64).fold(f64::MAX, f64::min);
        let feet = [joint(&c, "Foot.L"), joint(&c, "Foot.R")];
        let w = c.weights.as_ref().unwrap();
        let on_feet = |v: usize| {
            let (idx, val) = w.vertex(v);
            idx.iter().zip(val).filter(|(j, _)| feet.contains(&(**j as usize))).map(|(_, &x)| x).sum::<f32>() >= 0.5
        };
        let foot_vertices: Vec<usize> = (0..c.mesh.positions.len()).filter(|&v| on_feet(v)).collect();
        assert!(foot_vertices.len() > 20, "{file}: {} foot vertices", foot_vertices.len());
        let mut sink = f64::MIN;
        for k in r.skinning.chunks_exact(nt) {
            for &v in &foot_vertices {
                let (idx, val) = w.vertex(v);
                let y: f64 = idx.iter().zip(val).map(|(&j, &x)| x as f64 * k[j as usize].transform_point3(c.mesh.positions[v].as_dvec3()).y).sum();
                sink = sink.max(floor - y);
            }
        }
        let cos = bone_direction_cosines(&r, &walk).into_iter().fold(1.0, f64::min);
        eprintln!("131_01 -> {file}: feet within {:.2e} of the leg from the shins' ends, deepest sink {:+.2}% of the leg, worst cosine {cos:.6}", worst_gap, 100.0 * sink / leg);
        assert!(sink <= 0.03 * leg, "{file}: the mesh sinks {:.2}% of the leg below the floor", 100.0 * sink / leg);
        assert!(cos >= 0.99, "{file}: worst cosine {cos}");
    }
}
