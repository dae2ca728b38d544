//! glTF clips kept with their own keys: real characters' clips checked against the file read
//! independently here (GLB chunks, JSON, accessor `max` and float data), exact resampling of
//! STEP, LINEAR and CUBICSPLINE channels on a hand-built file, and `load_motion` on glTF.

mod common;

use std::collections::{HashMap, HashSet};

use base64::Engine as _;
use common::data_file;
use dermis::character::gltf::read_gltf_bytes;
use dermis::character::{read_gltf, read_gltf_at};
use dermis::io::{load_motion, MotionFormat, MotionOptions};
use glam::DQuat;
use serde_json::{json, Value};

/// A GLB split into its JSON and BIN chunks, by hand (not through the reader under test).
struct Glb {
    json: Value,
    bin: Vec<u8>,
}

fn read_glb(path: &std::path::Path) -> Glb {
    let b = std::fs::read(path).unwrap();
    let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize;
    assert_eq!(&b[0..4], b"glTF");
    let json_len = u32_at(12);
    let json: Value = serde_json::from_slice(&b[20..20 + json_len]).unwrap();
    let bin_at = 20 + json_len;
    let bin = if bin_at + 8 <= b.len() { b[bin_at + 8..bin_at + 8 + u32_at(bin_at)].to_vec() } else { vec![] };
    Glb { json, bin }
}

impl Glb {
    /// A float accessor's elements of `width` components (no sparse, no normalised ints).
    fn floats(&self, acc: usize, width: usize) -> Option<Vec<f64>> {
        let a = &self.json["accessors"][acc];
        if a["componentType"].as_u64() != Some(5126) || a.get("sparse").is_some() {
            return None;
        }
        let view = &self.json["bufferViews"][a["bufferView"].as_u64()? as usize];
        let start = view["byteOffset"].as_u64().unwrap_or(0) as usize + a["byteOffset"].as_u64().unwrap_or(0) as usize;
        let stride = view["byteStride"].as_u64().map_or(4 * width, |s| s as usize);
        let count = a["count"].as_u64().unwrap() as usize;
        let mut out = Vec::with_capacity(count * width);
        for i in 0..count {
            for c in 0..width {
                let o = start + i * stride + 4 * c;
                out.push(f32::from_le_bytes(self.bin[o..o + 4].try_into().unwrap()) as f64);
            }
        }
        Some(out)
    }

    /// The nodes a skeleton is made of: every skin's joints and all their ancestors.
    fn skeleton_nodes(&self) -> HashSet<usize> {
        let parent = self.parents();
        let mut out = HashSet::new();
        for skin in self.json["skins"].as_array().unwrap() {
            for j in skin["joints"].as_array().unwrap() {
                let mut n = Some(j.as_u64().unwrap() as usize);
                while let Some(k) = n {
                    out.insert(k);
                    n = parent.get(&k).copied();
                }
            }
        }
        out
    }

    fn parents(&self) -> HashMap<usize, usize> {
        let mut parent = HashMap::new();
        for (i, n) in self.json["nodes"].as_array().unwrap().iter().enumerate() {
            for c in n["children"].as_array().into_iter().flatten() {
                parent.insert(c.as_u64().unwrap() as usize, i);
            }
        }
        parent
    }

    fn joint_nodes(&self) -> HashSet<usize> {
        self.json["skins"].as_array().unwrap().iter().flat_map(|s| s["joints"].as_array().unwrap().iter().map(|j| j.as_u64().unwrap() as usize)).collect()
    }
}

/// Rotation distance between two quaternions, up to sign.
fn quat_gap(a: DQuat, b: DQuat) -> f64 {
    (a - b).length().min((a + b).length())
}

const CHARACTERS: [&str; 4] = [
    "characters/corpus/quaternius_knight/KnightCharacter.glb",
    "characters/corpus/quaternius_cyberpunk_character/Character.glb",
    "characters/corpus/quaternius_mech_george/George.glb",
    "characters/cesiumman/CesiumMan.glb",
];

#[test]
fn real_clips_keep_every_key_and_last_until_their_last_key() {
    for file in CHARACTERS {
        let path = data_file(file);
        let glb = read_glb(&path);
        let scene = read_gltf(&path).unwrap();
        let skeleton_nodes = glb.skeleton_nodes();
        let joints = glb.joint_nodes();
        let parents = glb.parents();
        let skel = &scene.character.skeleton;
        // Joint index by node name, where the name is unique among the joints.
        let mut by_name: HashMap<&str, Vec<usize>> = HashMap::new();
        for &n in &joints {
            if let Some(name) = glb.json["nodes"][n]["name"].as_str() {
                by_name.entry(name).or_default().push(n);
            }
        }
        let joint_of = |node: usize| -> Option<usize> {
            let name = glb.json["nodes"][node]["name"].as_str()?;
            (by_name.get(name)?.len() == 1).then(|| skel.names.iter().position(|s| s == name)).flatten()
        };
        let anims = glb.json["animations"].as_array().unwrap();
        let mut checked_keys = 0usize;
        for (i, a) in anims.iter().enumerate() {
            let name = a["name"].as_str().map_or(format!("animation{i}"), str::to_string);
            let clip = scene.animations.iter().find(|c| c.name == name).unwrap_or_else(|| panic!("{file}: clip '{name}' missing"));
            let m = &clip.motion;
            let mut last_key = f64::NEG_INFINITY;
            let mut keys: Vec<f64> = Vec::new();
            for ch in a["channels"].as_array().unwrap() {
                let node = ch["target"]["node"].as_u64().unwrap() as usize;
                let path_ = ch["target"]["path"].as_str().unwrap();
                if path_ == "weights" || !skeleton_nodes.contains(&node) {
                    continue;
                }
                let sampler = &a["samplers"][ch["sampler"].as_u64().unwrap() as usize];
                let input = sampler["input"].as_u64().unwrap() as usize;
                last_key = last_key.max(glb.json["accessors"][input]["max"][0].as_f64().unwrap());
                let times = glb.floats(input, 1).unwrap();
                keys.extend(&times);
                // A LINEAR rotation on a joint whose parent node is a joint (or none): its
                // local rotation at every key is the stored key.
                let linear = sampler["interpolation"].as_str().unwrap_or("LINEAR") == "LINEAR";
                let unfolded = parents.get(&node).is_none_or(|p| joints.contains(p));
                if path_ == "rotation" && linear && unfolded {
                    let (Some(j), Some(values)) = (joint_of(node), glb.floats(sampler["output"].as_u64().unwrap() as usize, 4)) else { continue };
                    let own = m.times.as_ref().unwrap();
                    for (k, &t) in times.iter().enumerate() {
                        let f = own.iter().position(|&x| (x - t).abs() <= 1e-9 * t.abs().max(1.0)).unwrap_or_else(|| panic!("{file} '{name}': key {t} is no frame"));
                        let (_, r, _) = m.frame(f)[j].to_scale_rotation_translation();
                        let key = DQuat::from_slice(&values[4 * k..4 * k + 4]).normalize();
                        assert!(quat_gap(r, key) < 1e-6, "{file} '{name}' joint {} key {k} (t = {t}): {r:?} vs {key:?}", skel.names[j]);
                        checked_keys += 1;
                    }
                }
            }
            keys.sort_by(f64::total_cmp);
            keys.dedup();
            assert!((m.duration() - last_key).abs() < 1e-6, "{file} '{name}': duration {} vs last key {last_key}", m.duration());
            assert_eq!(m.num_frames(), keys.len(), "{file} '{name}': one frame per distinct key time");
            assert_eq!(m.times.as_deref(), Some(&keys[..]), "{file} '{name}': frame times are the key times");
        }
        assert!(checked_keys > 100, "{file}: only {checked_keys} rotation keys checked");
    }
}

/// A chain `root → a → b` (1 m apart up Y) skinning a triangle, with a clip of one channel per
/// interpolation, all in data URIs:
///
/// * root translation LINEAR, keys 0, 0.1, 0.35 s: x = 0, 1, 3;
/// * a translation STEP, keys 0, 0.2 s: y = 1, 5;
/// * b translation CUBICSPLINE, keys 0, 0.35 s: x = 0 → 1, out-tangent 2 at key 0, in-tangent
///   -1 at key 1 (y stays 1);
/// * b rotation LINEAR, keys 0, 0.35 s: 0 → 1.2 rad about Z.
fn three_interpolations() -> Vec<u8> {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut push_bytes = |bytes: Vec<u8>| {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()}));
        bin.extend(bytes);
        views.len() - 1
    };
    let joints = push_bytes(vec![0u8; 12]);
    let mut push = |v: &[f32]| push_bytes(v.iter().flat_map(|x| x.to_le_bytes()).collect());
    let pos = push(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 0.0]);
    let ibm = push(&[1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., -1., 0., 1., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., -2., 0., 1.]);
    let t_root = push(&[0.0, 0.1, 0.35]);
    let v_root = push(&[0., 0., 0., 1., 0., 0., 3., 0., 0.]);
    let t_a = push(&[0.0, 0.2]);
    let v_a = push(&[0., 1., 0., 0., 5., 0.]);
    let t_b = push(&[0.0, 0.35]);
    let v_b = push(&[9., 9., 9., 0., 1., 0., 2., 0., 0., -1., 0., 0., 1., 1., 0., 9., 9., 9.]);
    let (s, c) = (0.6f32.sin(), 0.6f32.cos());
    let r_b = push(&[0., 0., 0., 1., 0., 0., s, c]);
    let weights = push(&[1., 0., 0., 0., 1., 0., 0., 0., 1., 0., 0., 0.]);
    let scalar = |view: usize, n: usize, max: f32| json!({"bufferView": view, "componentType": 5126, "count": n, "type": "SCALAR", "min": [0.0], "max": [max]});
    let vec = |view: usize, n: usize, ty: &str| json!({"bufferView": view, "componentType": 5126, "count": n, "type": ty});
    let root = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 3]}],
        "nodes": [
            {"name": "root", "children": [1]},
            {"name": "a", "translation": [0.0, 1.0, 0.0], "children": [2]},
            {"name": "b", "translation": [0.0, 1.0, 0.0]},
            {"name": "mesh", "mesh": 0, "skin": 0}
        ],
        "skins": [{"joints": [0, 1, 2], "inverseBindMatrices": 1}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 9, "WEIGHTS_0": 10}}]}],
        "animations": [{
            "name": "three",
            "samplers": [
                {"input": 2, "output": 3, "interpolation": "LINEAR"},
                {"input": 4, "output": 5, "interpolation": "STEP"},
                {"input": 6, "output": 7, "interpolation": "CUBICSPLINE"},
                {"input": 6, "output": 8, "interpolation": "LINEAR"}
            ],
            "channels": [
                {"sampler": 0, "target": {"node": 0, "path": "translation"}},
                {"sampler": 1, "target": {"node": 1, "path": "translation"}},
                {"sampler": 2, "target": {"node": 2, "path": "translation"}},
                {"sampler": 3, "target": {"node": 2, "path": "rotation"}}
            ]
        }],
        "accessors": [
            {"bufferView": pos, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 2.0, 0.0]},
            vec(ibm, 3, "MAT4"),
            scalar(t_root, 3, 0.35), vec(v_root, 3, "VEC3"),
            scalar(t_a, 2, 0.2), vec(v_a, 2, "VEC3"),
            scalar(t_b, 2, 0.35), vec(v_b, 6, "VEC3"),
            vec(r_b, 2, "VEC4"),
            {"bufferView": joints, "componentType": 5121, "count": 3, "type": "VEC4"},
            vec(weights, 3, "VEC4")
        ],
        "bufferViews": views,
    });
    let mut root = root;
    let b64 = base64::engine::general_purpose::STANDARD.encode(&bin);
    root["buffers"] = json!([{"byteLength": bin.len(), "uri": format!("data:application/octet-stream;base64,{b64}")}]);
    serde_json::to_vec(&root).unwrap()
}

/// The closed forms of [`three_interpolations`] at `t` (seconds, the keys read as f32):
/// root x, a y, b x, b angle about Z.
fn closed_form(t: f64) -> (f64, f64, f64, f64) {
    let k = |x: f32| x as f64;
    let (t1, t2) = (k(0.1), k(0.35));
    let t = t.clamp(0.0, t2);
    let root_x = if t <= t1 { t / t1 } else { 1.0 + 2.0 * (t - t1) / (t2 - t1) };
    let a_y = if t < k(0.2) { 1.0 } else { 5.0 };
    let u = t / t2;
    let (u2, u3) = (u * u, u * u * u);
    let b_x = (u3 - 2.0 * u2 + u) * t2 * 2.0 + (-2.0 * u3 + 3.0 * u2) * 1.0 - (u3 - u2) * t2;
    let angle = 2.0 * k(0.6f32.sin()).atan2(k(0.6f32.cos())) * u;
    (root_x, a_y, b_x, angle)
}

fn check_against_closed_form(m: &dermis::motion::Motion) {
    for f in 0..m.num_frames() {
        let t = m.time(f);
        let (root_x, a_y, b_x, angle) = closed_form(t);
        let fr = m.frame(f);
        let (_, rb, tb) = fr[2].to_scale_rotation_translation();
        assert!((fr[0].w_axis.x - root_x).abs() < 1e-6, "t = {t}: root x {} vs {root_x}", fr[0].w_axis.x);
        assert!((fr[1].w_axis.y - a_y).abs() < 1e-12, "t = {t}: a y {} vs {a_y}", fr[1].w_axis.y);
        assert!((tb.x - b_x).abs() < 1e-6 && (tb.y - 1.0).abs() < 1e-6, "t = {t}: b {tb:?} vs x = {b_x}");
        assert!(quat_gap(rb, DQuat::from_rotation_z(angle)) < 1e-6, "t = {t}: b rotation {rb:?} vs {angle} rad");
    }
}

#[test]
fn a_clip_keeps_the_union_of_its_keys() {
    let scene = read_gltf_bytes(&three_interpolations(), None, "t.gltf", "t", &Default::default()).unwrap();
    let m = &scene.animations[0].motion;
    let want: Vec<f64> = [0.0f32, 0.1, 0.2, 0.35].iter().map(|&x| x as f64).collect();
    assert_eq!(m.times.as_deref(), Some(&want[..]));
    assert_eq!(m.duration(), 0.35f32 as f64);
    check_against_closed_form(m);
}

#[test]
fn resampling_at_a_rate_is_exact_and_ends_on_the_last_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("three.gltf");
    std::fs::write(&path, three_interpolations()).unwrap();
    // 30 fps: 0, 1/30, ..., 10/30, then the last key 0.35 between two samples.
    let m = &read_gltf_at(&path, Some(30.0)).unwrap().animations[0].motion;
    assert_eq!(m.fps, 30.0);
    assert_eq!(m.num_frames(), 12);
    let times = m.times.as_ref().expect("the last key off the grid keeps the motion keyed");
    assert!((0..11).all(|i| (times[i] - i as f64 / 30.0).abs() < 1e-15));
    assert_eq!(times[11], 0.35f32 as f64);
    check_against_closed_form(m);
    // 20 fps: 0.35 s is 7 samples, so the grid ends on the last key (0.35 in f32 is 1.2e-7 frames
    // short of it, within the tolerance): evenly sampled.
    let m = &read_gltf_at(&path, Some(20.0)).unwrap().animations[0].motion;
    assert_eq!((m.num_frames(), m.times.is_none(), m.fps), (8, true, 20.0));
    check_against_closed_form(m);
    // Through load_motion too.
    let loaded = load_motion(&[&path], &MotionOptions { fps: Some(30.0), ..Default::default() }).unwrap();
    assert_eq!(loaded.format, MotionFormat::Gltf);
    assert_eq!(loaded.motion.num_frames(), 12);
}

#[test]
fn a_keyed_motion_writes_bvh_at_its_rate() {
    // Keys at 0, 0.1, 0.2 and 0.35 s: nominal 10 fps, so BVH gets 0, 0.1, 0.2, 0.3 s.
    let scene = read_gltf_bytes(&three_interpolations(), None, "t.gltf", "t", &Default::default()).unwrap();
    let m = &scene.animations[0].motion;
    assert!(m.times.is_some());
    assert_eq!(m.fps, 10.0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("three.bvh");
    dermis::motion::write_bvh(&path, m, None).unwrap();
    let back = dermis::motion::read_bvh(&path).unwrap().motion;
    let want = m.resample(m.fps).unwrap();
    assert_eq!(want.num_frames(), ((m.duration() - m.time(0)) * m.fps + 1e-4).floor() as usize + 1);
    assert_eq!(back.num_frames(), want.num_frames());
    assert_eq!(back.num_frames(), 4);
    assert!((back.fps - m.fps).abs() < 1e-6 * m.fps);
    let (a, b) = (want.joint_positions(), back.joint_positions());
    assert_eq!(a.len(), b.len());
    let worst = a.iter().zip(&b).map(|(x, y)| (*x - *y).length()).fold(0.0, f64::max);
    assert!(worst < 1e-6, "joint positions differ by {worst}");
}

#[test]
fn load_motion_picks_a_clip_by_name() {
    let knight = data_file("characters/corpus/quaternius_knight/KnightCharacter.glb");
    let first = load_motion(&[&knight], &MotionOptions::default()).unwrap();
    assert_eq!(first.format, MotionFormat::Gltf);
    assert!(first.warnings.iter().any(|w| w.contains("12 animations") && w.contains("'HumanArmature|Idle'")), "{:?}", first.warnings);
    let run = load_motion(&[&knight], &MotionOptions { animation: Some("HumanArmature|Run".into()), ..Default::default() }).unwrap();
    let scene = read_gltf(&knight).unwrap();
    let want = &scene.animations.iter().find(|a| a.name == "HumanArmature|Run").unwrap().motion;
    assert_eq!(run.motion.local, want.local);
    assert_eq!(run.motion.times, want.times);
    assert!(!run.warnings.iter().any(|w| w.contains("animations")), "a named clip needs no word on the others: {:?}", run.warnings);
    assert_eq!(run.layout.channels.len(), run.motion.skeleton.len());
    let e = load_motion(&[&knight], &MotionOptions { animation: Some("Moonwalk".into()), ..Default::default() }).unwrap_err().to_string();
    assert!(e.contains("'Moonwalk'") && e.contains("'HumanArmature|Run'"), "{e}");
    // A .vrm is a GLB.
    let dir = tempfile::tempdir().unwrap();
    let vrm = dir.path().join("cesium.vrm");
    std::fs::copy(data_file("characters/cesiumman/CesiumMan.glb"), &vrm).unwrap();
    assert_eq!(load_motion(&[&vrm], &MotionOptions::default()).unwrap().format, MotionFormat::Gltf);
    // An animation name for a BVH is a mistake.
    let e = load_motion(&[data_file("mocap/bvh/131_01.bvh")], &MotionOptions { animation: Some("x".into()), ..Default::default() }).unwrap_err().to_string();
    assert!(e.contains("glTF"), "{e}");
}

/// Needs the lead's glTF reader rewrite (a skin used by no mesh node): on the branch before
/// it, `read_gltf` refuses the file with "/skins/0 used by no mesh node".
#[test]
fn load_motion_reads_a_file_with_a_skeleton_and_no_mesh() {
    let path = data_file("characters/corpus/kaykit_manny/Med_General.glb");
    let m = load_motion(&[&path], &MotionOptions { animation: Some("Rig_Medium|Idle_A".into()), ..Default::default() }).unwrap();
    assert_eq!(m.format, MotionFormat::Gltf);
    assert_eq!(m.motion.skeleton.len(), 23);
    assert!(m.motion.num_frames() > 1 && m.motion.duration() > 0.5);
    let glb = read_glb(&path);
    let a = glb.json["animations"].as_array().unwrap().iter().find(|a| a["name"] == "Rig_Medium|Idle_A").unwrap();
    let last = a["samplers"].as_array().unwrap().iter().map(|s| glb.json["accessors"][s["input"].as_u64().unwrap() as usize]["max"][0].as_f64().unwrap()).fold(0.0, f64::max);
    assert!((m.motion.duration() - last).abs() < 1e-6, "{} vs {last}", m.motion.duration());
}
