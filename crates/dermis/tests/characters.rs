//! Character loading and writing on the shared real data.
mod common;

use dermis::character::load_makehuman;

fn makehuman() -> dermis::character::Character {
    load_makehuman(
        common::data_file("characters/makehuman/base.obj"),
        common::data_file("characters/makehuman/default.mhskel"),
        common::data_file("characters/makehuman/default_weights.mhw"),
    )
    .unwrap()
}

#[test]
fn makehuman_counts_match_the_data_readme() {
    let c = makehuman();
    assert_eq!(c.mesh.positions.len(), 13380);
    assert_eq!(c.mesh.faces.len(), 2 * 13378, "13378 quads, two triangles each");
    assert_eq!(c.skeleton.len(), 163);
    assert_eq!(c.inverse_bind.len(), 163);
    assert_eq!(c.skeleton.parents.iter().filter(|p| p.is_none()).count(), 1);
    assert_eq!(c.skeleton.names[0], "root");
    assert!(c.mesh.uvs.is_none());
    let w = c.weights.as_ref().unwrap();
    assert_eq!(w.k, 8, "body vertices have up to 9 bones; 8 are kept");
    assert_eq!(w.num_vertices(), 13380);
    for v in 0..w.num_vertices() {
        let (_, vals) = w.vertex(v);
        let s: f32 = vals.iter().sum();
        assert!((s - 1.0).abs() < 1e-5, "vertex {v} sums to {s}");
        assert!(vals.windows(2).all(|p| p[0] >= p[1]), "vertex {v}: slots sorted by weight");
    }
}

#[test]
fn makehuman_is_metres_y_up_and_bound_at_rest() {
    let c = makehuman();
    let (lo, hi) = c.mesh.positions.iter().fold((glam::Vec3::MAX, glam::Vec3::MIN), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let height = hi.y - lo.y;
    assert!((1.6..1.75).contains(&height), "height {height} m");
    assert!(hi.x - lo.x < height && hi.z - lo.z < height, "Y is the tallest axis");
    // Joints lie in the body's bounding box and mirror in x (README: the skeleton mirrors exactly).
    let rest = c.skeleton.rest_positions();
    for (j, p) in rest.iter().enumerate() {
        let p = p.as_vec3();
        assert!(p.cmpge(lo - 1e-4).all() && p.cmple(hi + 1e-4).all(), "joint {} at {p} outside the body", c.skeleton.names[j]);
    }
    let l = c.skeleton.index_of("upperarm01.L").unwrap();
    let r = c.skeleton.index_of("upperarm01.R").unwrap();
    assert!((rest[l].x + rest[r].x).abs() < 1e-9 && (rest[l].y - rest[r].y).abs() < 1e-9);
    // Inverse bind undoes the rest world transform: the skinning matrices at rest are identity.
    for (w, ib) in c.skeleton.rest_world().iter().zip(&c.inverse_bind) {
        assert!((*w * *ib).abs_diff_eq(glam::DMat4::IDENTITY, 1e-9));
    }
    // Outward, counter-clockwise faces: the signed volume is positive and human-sized
    // (about 60 litres for a 1.67 m body; the eye and mouth openings change it little).
    let volume: f64 = c.mesh.faces.iter().map(|f| {
        let [a, b, cc] = f.map(|i| c.mesh.positions[i as usize].as_dvec3());
        a.dot(b.cross(cc)) / 6.0
    }).sum();
    assert!((0.04..0.1).contains(&volume), "signed volume {volume} m^3");
}

fn cesium() -> dermis::character::Scene {
    dermis::character::load(common::data_file("characters/cesiumman/CesiumMan.glb")).unwrap()
}

#[test]
fn cesiumman_loads_y_up_with_its_skin_and_animation() {
    let scene = cesium();
    let c = &scene.character;
    assert_eq!(c.mesh.positions.len(), 3273);
    assert_eq!(c.mesh.faces.len(), 4672);
    assert_eq!(c.skeleton.len(), 19);
    assert!(c.mesh.uvs.is_some());
    let (lo, hi) = c.mesh.positions.iter().fold((glam::Vec3::MAX, glam::Vec3::MIN), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    assert!((hi.y - lo.y - 1.507).abs() < 0.01 && lo.y.abs() < 0.01, "Y-up, feet at 0: y {}..{}", lo.y, hi.y);
    // README: bound in its rest pose, so every skinning matrix at rest is the identity.
    for (j, (w, ib)) in c.skeleton.rest_world().iter().zip(&c.inverse_bind).enumerate() {
        assert!((*w * *ib).abs_diff_eq(glam::DMat4::IDENTITY, 1e-5), "joint {j}: {:?}", *w * *ib);
    }
    let w = c.weights.as_ref().unwrap();
    assert!(w.k <= 4 && w.k >= 1);
    for v in 0..w.num_vertices() {
        let s: f32 = w.vertex(v).1.iter().sum();
        assert!((s - 1.0).abs() < 1e-6);
    }
    assert_eq!(scene.animations.len(), 1);
    let m = &scene.animations[0].motion;
    assert_eq!(m.fps, 24.0);
    assert_eq!(m.num_frames(), 48);
    // The walk moves the limbs (a hand or foot swings > 10 cm from frame 0), and loops: the
    // last frame is close to the first.
    let p = m.joint_positions();
    let moved = (0..48 * 19).map(|i| (p[i] - p[i % 19]).length()).fold(0.0, f64::max);
    assert!(moved > 0.1, "max joint displacement {moved}");
    let loop_gap = (0..19).map(|j| (p[j] - p[47 * 19 + j]).length()).fold(0.0, f64::max);
    assert!(loop_gap < 0.05, "loop gap {loop_gap}");
}

#[test]
fn cesiumman_save_load_reproduces_mesh_skeleton_weights_and_animation() {
    let scene = cesium();
    let c = &scene.character;
    let anim = &scene.animations[0].motion;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cesium.glb");
    dermis::character::write_glb(&path, c, None, Some(anim)).unwrap();
    let back = dermis::character::load(&path).unwrap();
    let d = &back.character;
    assert_eq!(d.mesh.faces, c.mesh.faces);
    assert_eq!(d.skeleton.names, c.skeleton.names);
    assert_eq!(d.skeleton.parents, c.skeleton.parents);
    let close = |a: &[glam::Vec3], b: &[glam::Vec3], tol: f32| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (*x - *y).length() < tol);
    assert!(close(&d.mesh.positions, &c.mesh.positions, 1e-5));
    assert!(close(&d.mesh.normals, &c.mesh.normals, 1e-5));
    let (uc, ud) = (c.mesh.uvs.as_ref().unwrap(), d.mesh.uvs.as_ref().unwrap());
    assert!(uc.iter().zip(ud).all(|(a, b)| (*a - *b).length() < 1e-6));
    for (a, b) in c.skeleton.rest_local.iter().zip(&d.skeleton.rest_local) {
        assert!(a.abs_diff_eq(*b, 1e-5));
    }
    for (a, b) in c.inverse_bind.iter().zip(&d.inverse_bind) {
        assert!(a.abs_diff_eq(*b, 1e-4), "{a:?} vs {b:?}");
    }
    let (wc, wd) = (c.weights.as_ref().unwrap(), d.weights.as_ref().unwrap());
    assert_eq!(wc.k, wd.k);
    assert_eq!(wc.indices, wd.indices);
    assert!(wc.values.iter().zip(&wd.values).all(|(a, b)| (a - b).abs() < 1e-6));
    let m = &back.animations[0].motion;
    assert_eq!(m.fps, anim.fps);
    assert_eq!(m.num_frames(), anim.num_frames());
    let (pa, pb) = (anim.joint_positions(), m.joint_positions());
    let worst = pa.iter().zip(&pb).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
    assert!(worst < 1e-5, "joint positions differ by {worst} m");
}

#[test]
fn makehuman_with_eight_influences_and_an_animation_round_trips() {
    let c = makehuman();
    // A short animation: bend every joint a little about its local X, growing over 5 frames.
    let nj = c.skeleton.len();
    let mut local = Vec::new();
    for f in 0..5 {
        for j in 0..nj {
            local.push(c.skeleton.rest_local[j] * glam::DMat4::from_rotation_x(0.05 * f as f64));
        }
    }
    let motion = dermis::motion::Motion { skeleton: c.skeleton.clone(), fps: 30.0, local, times: None };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mh.glb");
    dermis::character::write_glb(&path, &c, None, Some(&motion)).unwrap();
    let back = dermis::character::load(&path).unwrap();
    let w = back.character.weights.as_ref().unwrap();
    assert_eq!(w.k, 8, "JOINTS_1/WEIGHTS_1 carry influences 5..8");
    let orig = c.weights.as_ref().unwrap();
    assert_eq!(w.indices, orig.indices);
    assert!(w.values.iter().zip(&orig.values).all(|(a, b)| (a - b).abs() < 1e-6));
    let m = &back.animations[0].motion;
    assert_eq!(m.num_frames(), 5);
    let worst = motion.joint_positions().iter().zip(m.joint_positions()).map(|(a, b)| (*a - b).length()).fold(0.0, f64::max);
    assert!(worst < 1e-5, "{worst}");
}
