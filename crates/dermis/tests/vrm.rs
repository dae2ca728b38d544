//! VRM avatars: a GLB with a humanoid extension. The avatar here is CesiumMan with its joints
//! renamed past every preset and a VRM humanoid map added, written as VRM 0.x and 1.0.
mod common;

use dermis::character::gltf::read_gltf;
use dermis::io::{load_motion, MotionOptions};
use dermis::job::{animate, AnimateOptions};
use dermis::Error;
use serde_json::{json, Value};

/// CesiumMan's role → joint, as the `cesiumman` preset names them.
const ROLES: &[(&str, &str)] = &[
    ("hips", "Skeleton_torso_joint_1"),
    ("spine", "Skeleton_torso_joint_2"),
    ("upperChest", "torso_joint_3"),
    ("neck", "Skeleton_neck_joint_1"),
    ("head", "Skeleton_neck_joint_2"),
    ("leftUpperLeg", "leg_joint_L_1"),
    ("leftLowerLeg", "leg_joint_L_2"),
    ("leftFoot", "leg_joint_L_3"),
    ("leftToes", "leg_joint_L_5"),
    ("rightUpperLeg", "leg_joint_R_1"),
    ("rightLowerLeg", "leg_joint_R_2"),
    ("rightFoot", "leg_joint_R_3"),
    ("rightToes", "leg_joint_R_5"),
    ("leftUpperArm", "Skeleton_arm_joint_L__4_"),
    ("leftLowerArm", "Skeleton_arm_joint_L__3_"),
    ("leftHand", "Skeleton_arm_joint_L__2_"),
    ("rightUpperArm", "Skeleton_arm_joint_R"),
    ("rightLowerArm", "Skeleton_arm_joint_R__2_"),
    ("rightHand", "Skeleton_arm_joint_R__3_"),
];

/// CesiumMan as a VRM of `version` (0 or 1), its joints renamed `bone<i>`; `edit` may spoil
/// the humanoid extension.
fn avatar(dir: &std::path::Path, version: u32, edit: impl Fn(&mut Value)) -> std::path::PathBuf {
    let bytes = std::fs::read(common::data_file("characters/cesiumman/CesiumMan.glb")).unwrap();
    let (mut json, bin) = common::glb_parts(&bytes);
    let node_of = |name: &str, json: &Value| json["nodes"].as_array().unwrap().iter().position(|n| n["name"] == name).unwrap();
    let bones: Vec<(String, usize)> = ROLES.iter().map(|(r, j)| (r.to_string(), node_of(j, &json))).collect();
    for (i, n) in json["nodes"].as_array_mut().unwrap().iter_mut().enumerate() {
        n["name"] = json!(format!("bone{i}"));
    }
    if version == 0 {
        let list: Vec<Value> = bones.iter().map(|(r, n)| json!({"bone": r, "node": n})).collect();
        json["extensions"] = json!({"VRM": {"humanoid": {"humanBones": list}}});
        // VRM 0.x avatars face −Z: a new root turns the scene half a turn, as such a file is
        // authored.
        let nodes = json["nodes"].as_array_mut().unwrap();
        nodes.push(json!({"name": "turn", "rotation": glam::DQuat::from_rotation_y(std::f64::consts::PI).to_array(), "children": [0]}));
        let turn = nodes.len() - 1;
        json["scenes"][0]["nodes"] = json!([turn]);
    } else {
        let map: serde_json::Map<String, Value> = bones.iter().map(|(r, n)| (r.clone(), json!({"node": n}))).collect();
        json["extensions"] = json!({"VRMC_vrm": {"specVersion": "1.0", "humanoid": {"humanBones": map}}});
    }
    edit(&mut json);
    let path = dir.join(format!("avatar{version}.vrm"));
    std::fs::write(&path, common::glb(&json, &bin)).unwrap();
    path
}

#[test]
fn the_humanoid_map_names_joints_and_turns_vrm0_to_face_z() {
    let dir = tempfile::tempdir().unwrap();
    let plain = read_gltf(common::data_file("characters/cesiumman/CesiumMan.glb")).unwrap().character;
    for version in [0, 1] {
        let c = dermis::io::load_character(avatar(dir.path(), version, |_| {}), &Default::default()).unwrap().character;
        assert_eq!(c.humanoid.len(), ROLES.len(), "VRM {version}");
        let hips = c.humanoid.iter().find(|(r, _)| r == "hips").unwrap();
        assert!(hips.1.starts_with("bone"), "{hips:?}");
        // Turned back to +Z (VRM 0) or never turned (VRM 1): where the plain file stands.
        let worst = c.mesh.positions.iter().zip(&plain.mesh.positions).map(|(a, b)| (*a - *b).length()).fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "VRM {version}: mesh {worst} m from CesiumMan's ({} vs {})", c.mesh.positions[0], plain.mesh.positions[0]);
        let rest = c.skeleton.rest_world();
        assert!(rest.iter().zip(&c.inverse_bind).all(|(w, ib)| (*w * *ib).abs_diff_eq(glam::DMat4::IDENTITY, 1e-6)));
    }
}

/// Joints with meaningless names: the file's humanoid map pairs them with CMU mocap, and the
/// result equals retargeting the original CesiumMan; without the map the structure alone
/// finds the same roles.
#[test]
fn retargeting_maps_through_the_humanoid_map() {
    let dir = tempfile::tempdir().unwrap();
    let walk = load_motion(&[common::data_file("mocap/bvh/131_01.bvh")], &MotionOptions::default()).unwrap().motion;
    let options = AnimateOptions { frames: dermis::job::Frames { start: 0, stop: Some(40), step: 4 }, ..Default::default() };
    let plain = read_gltf(common::data_file("characters/cesiumman/CesiumMan.glb")).unwrap().character;
    let expected = animate(&plain, &walk, &options, None).unwrap();
    for version in [0, 1] {
        let mut c = dermis::io::load_character(avatar(dir.path(), version, |_| {}), &Default::default()).unwrap().character;
        let got = animate(&c, &walk, &options, None).unwrap();
        assert!(got.map.roles.iter().any(|r| r.role == "thigh.L" && r.evidence.contains("VRM humanoid bone")), "{:?}", got.map.roles);
        let worst = got.posed.iter().zip(&expected.posed).map(|(a, b)| glam::Vec3::from(*a).distance(glam::Vec3::from(*b))).fold(0.0f32, f32::max);
        assert!(worst < 1e-3, "VRM {version}: {worst} m from the role-mapped CesiumMan");
        c.humanoid.clear();
        let by_structure = animate(&c, &walk, &options, None).unwrap();
        let worst = by_structure.posed.iter().zip(&expected.posed).map(|(a, b)| glam::Vec3::from(*a).distance(glam::Vec3::from(*b))).fold(0.0f32, f32::max);
        assert!(worst < 1e-3, "VRM {version} without its map: {worst} m from CesiumMan");
    }
}

#[test]
fn hostile_humanoid_extensions_are_refused_by_pointer() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(u32, fn(&mut Value), &str, &str); 4] = [
        (0, |j| j["extensions"]["VRM"]["humanoid"]["humanBones"][3]["node"] = json!(4000), "/extensions/VRM/humanoid/humanBones/3/node", "past the"),
        (0, |j| j["extensions"]["VRM"]["humanoid"]["humanBones"][4]["bone"] = json!("hips"), "/extensions/VRM/humanoid/humanBones/4", "given twice"),
        (1, |j| j["extensions"]["VRMC_vrm"]["humanoid"]["humanBones"]["head"]["node"] = json!(-1), "/extensions/VRMC_vrm/humanoid/humanBones/head/node", "node index"),
        (1, |j| j["extensions"]["VRMC_vrm"]["humanoid"]["humanBones"] = json!([1, 2]), "/extensions/VRMC_vrm/humanoid/humanBones", "must be an object"),
    ];
    for (version, edit, at, words) in cases {
        let path = avatar(dir.path(), version, edit);
        match dermis::io::load_character(&path, &Default::default()) {
            Err(Error::Parse { pointer, message, .. }) => {
                assert_eq!(pointer, at, "{message}");
                assert!(message.contains(words), "{message}");
            }
            other => panic!("{at}: {other:?}"),
        }
    }
}
