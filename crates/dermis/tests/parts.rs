//! Rigid and static parts: CesiumMan with two extra mesh nodes and no skin on them, one hung
//! on the head joint (rigid), one at the scene root (static).
mod common;

use dermis::character::PartKind;
use dermis::io::{load_character, load_motion, MotionOptions};
use dermis::job::{animate, AnimateOptions, Frames};
use glam::Vec3;
use serde_json::json;

/// Writes the test file; returns its path and the two new nodes' world translations (the
/// head node's child is offset 0.3 m up from the head, the root one 2 m along +X).
fn with_props(dir: &std::path::Path) -> std::path::PathBuf {
    let bytes = std::fs::read(common::data_file("characters/cesiumman/CesiumMan.glb")).unwrap();
    let (mut json, bin) = common::glb_parts(&bytes);
    let head = json["nodes"].as_array().unwrap().iter().position(|n| n["name"] == "Skeleton_neck_joint_2").unwrap();
    let nodes = json["nodes"].as_array_mut().unwrap();
    nodes.push(json!({"name": "hat", "mesh": 0, "translation": [0.0, 0.3, 0.0]}));
    let hat = nodes.len() - 1;
    nodes.push(json!({"name": "statue", "mesh": 0, "translation": [2.0, 0.0, 0.0]}));
    let statue = nodes.len() - 1;
    let children = nodes[head].get("children").cloned().unwrap_or(json!([]));
    let mut children = children.as_array().unwrap().clone();
    children.push(json!(hat));
    nodes[head]["children"] = json!(children);
    json["scenes"][0]["nodes"].as_array_mut().unwrap().push(json!(statue));
    let path = dir.join("props.glb");
    std::fs::write(&path, common::glb(&json, &bin)).unwrap();
    path
}

#[test]
fn unskinned_meshes_become_rigid_and_static_parts() {
    let dir = tempfile::tempdir().unwrap();
    let c = load_character(with_props(dir.path()), &Default::default()).unwrap().character;
    let n = 3273;
    assert_eq!(c.mesh.positions.len(), 3 * n);
    let kinds: Vec<PartKind> = c.parts.iter().map(|p| p.kind).collect();
    let head = c.skeleton.index_of("Skeleton_neck_joint_2").unwrap();
    assert_eq!(kinds, vec![PartKind::Skinned, PartKind::Rigid { joint: head }, PartKind::Static]);
    let w = c.weights.as_ref().unwrap();
    for v in n..2 * n {
        assert_eq!((w.vertex(v).0[0], w.vertex(v).1[0]), (head as u32, 1.0), "rigid vertex {v} on the head alone");
    }

    // Pose it with a walk: the statue never moves, the hat moves rigidly.
    let walk = load_motion(&[common::data_file("mocap/bvh/131_01.bvh")], &MotionOptions::default()).unwrap().motion;
    let options = AnimateOptions { frames: Frames { start: 0, stop: Some(60), step: 20 }, ..Default::default() };
    let job = animate(&c, &walk, &options, None).unwrap();
    let rest = &c.mesh.positions;
    for f in 0..job.frames.len() {
        let frame = &job.posed[f * 3 * n..(f + 1) * 3 * n];
        for v in 2 * n..3 * n {
            assert_eq!(Vec3::from(frame[v]), rest[v], "frame {f}: the static part moved at vertex {v}");
        }
        let (a, b) = (n, n + n / 2);
        let d_rest = rest[a].distance(rest[b]);
        let d_posed = Vec3::from(frame[a]).distance(Vec3::from(frame[b]));
        assert!((d_rest - d_posed).abs() < 1e-4, "frame {f}: the hat deformed ({d_rest} → {d_posed})");
    }
    // Computed weights keep the hat on the head too.
    let options = AnimateOptions { weights: dermis::job::WeightSource::Method(dermis::weights::Method::Closest), ..options };
    let job = animate(&c, &walk, &options, None).unwrap();
    assert!((n..2 * n).all(|v| job.weights.vertex(v).0[0] == head as u32 && job.weights.vertex(v).1[0] == 1.0));

    // Written and read back: the statue is still static, the hat skinned to the head alone.
    let out = dir.path().join("out.glb");
    dermis::character::write_glb(&out, &c, None, None).unwrap();
    let back = load_character(&out, &Default::default()).unwrap().character;
    assert_eq!(back.parts.iter().map(|p| p.kind).filter(|k| *k == PartKind::Static).count(), 1);
    assert_eq!(back.mesh.positions.len(), 3 * n);
}
