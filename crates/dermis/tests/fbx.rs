//! The FBX reader: the Quaternius character of the corpus (counts measured by Blender 3.4's
//! FBX importer), rest skinning, and hostile files.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dermis::character::{read_fbx, read_fbx_bytes, PartKind, Scene};
use dermis::skeleton::skinning_transforms;
use dermis::Error;
use glam::{DVec3, Vec3};

const MALE_CASUAL: &str = "characters/corpus/quaternius_male_casual_fbx/Male_Casual.fbx";

/// What Blender 3.4.1's FBX importer reports for Male_Casual.fbx (bpy: `len(me.vertices)`,
/// `sum(len(p.vertices) - 2)` over its 1058 polygons, bones, actions, world bounding box).
mod blender {
    pub const CONTROL_POINTS: usize = 941;
    pub const TRIANGLES: usize = 1854;
    pub const BONES: usize = 42;
    /// Blender's Z (up) extent of the mesh, metres.
    pub const HEIGHT: f32 = 4.844611 - 0.003359;
    pub const MATERIALS: [&str; 7] = ["Skin", "Eyes", "Hair", "Shirt", "Pants", "Socks", "Shoes"];
}

fn male_casual() -> (Scene, Duration) {
    let t = Instant::now();
    let scene = read_fbx(common::data_file(MALE_CASUAL)).unwrap();
    (scene, t.elapsed())
}

#[test]
fn male_casual_loads_with_blenders_counts() {
    let (scene, took) = male_casual();
    let c = &scene.character;
    eprintln!("Male_Casual.fbx: {} vertices, {} triangles, {} joints, {} parts, {} animations in {:.1} ms; warnings {:?}", c.mesh.positions.len(), c.mesh.faces.len(), c.skeleton.len(), c.parts.len(), scene.animations.len(), took.as_secs_f64() * 1e3, scene.warnings);
    assert_eq!(c.mesh.faces.len(), blender::TRIANGLES);
    // Corners split where normals differ: at least one vertex per control point, at most one
    // per corner.
    assert!(c.mesh.positions.len() >= blender::CONTROL_POINTS && c.mesh.positions.len() <= 3 * blender::TRIANGLES, "{}", c.mesh.positions.len());
    c.validate_parts().unwrap();
    c.mesh.validate(dermis::mesh::DegenerateFaces::Allow).unwrap();
    // One part per used material, in the mesh's material order.
    let names: Vec<&str> = c.parts.iter().map(|p| c.shading.materials[p.material.unwrap()].name.as_str()).collect();
    assert_eq!(names, blender::MATERIALS[..6]);
    assert!(c.parts.iter().all(|p| p.kind == PartKind::Skinned && p.name.starts_with("BaseHuman:")));
    assert_eq!(c.shading.materials.len(), 7);
    let skin = &c.shading.materials[0];
    assert_eq!(skin.name, "Skin");
    // ufbx's PBR view: DiffuseColor 0.4969 × DiffuseFactor 0.8; not metallic; roughness 0.69.
    assert!((skin.base_color[0] - 0.4969 * 0.8).abs() < 1e-3, "{:?}", skin.base_color);
    assert!(skin.metallic == 0.0 && (skin.roughness - 0.69).abs() < 1e-2, "{skin:?}");

    // Joints: Blender's 42 bones, `_end` leaves included, the armature object folded away.
    assert_eq!(c.skeleton.len(), blender::BONES);
    for name in ["Bone", "Hips", "Head", "Head_end", "Foot.L", "Foot.L_end", "UpperArm.R", "Fingers.R_end", "PoleTarget.L"] {
        assert!(c.skeleton.index_of(name).is_some(), "no joint {name}: {:?}", c.skeleton.names);
    }
    assert!(c.skeleton.index_of("HumanArmature").is_none());
    assert_eq!(c.skeleton.parents[0], None);
    assert_eq!(c.inverse_bind.len(), c.skeleton.len());

    // Weights: normalised, sorted, within the skeleton.
    let w = c.weights.as_ref().unwrap();
    assert_eq!(w.num_vertices(), c.mesh.positions.len());
    for v in 0..w.num_vertices() {
        let (_, values) = w.vertex(v);
        let sum: f32 = values.iter().sum();
        assert!((sum - 1.0).abs() < 1e-5, "vertex {v}: weights sum to {sum}");
        assert!(values.windows(2).all(|p| p[0] >= p[1]), "vertex {v}: {values:?}");
    }

    // Animations: the 11 stacks, sampled at the file's 24 fps.
    let names: Vec<&str> = scene.animations.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names.len(), 11, "{names:?}");
    for clip in ["Clapping", "Death", "Idle", "Jump", "Punch", "Run", "RunningJump", "Sitting", "Standing", "SwordSlash", "Walk"] {
        assert!(names.contains(&format!("HumanArmature|Man_{clip}").as_str()), "{clip} missing from {names:?}");
    }
    let idle = scene.animations.iter().find(|a| a.name.ends_with("Man_Idle")).unwrap();
    assert_eq!(idle.motion.fps, 24.0);
    assert_eq!(idle.motion.num_frames(), 101); // 0 .. 4.1667 s inclusive
    assert_eq!(idle.motion.skeleton, c.skeleton);
}

#[test]
fn male_casual_is_in_metres_y_up_facing_z() {
    let (scene, _) = male_casual();
    let c = &scene.character;
    let (lo, hi) = c.mesh.positions.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let height = hi.y - lo.y;
    // The file is 4.84 m tall in its own units (UnitScaleFactor 1 cm, objects scaled 100):
    // Blender's importer measures the same. Not a human height, but the file's.
    assert!((height - blender::HEIGHT).abs() < 1e-4, "height {height} m, Blender says {}", blender::HEIGHT);
    let joint = |n: &str| c.skeleton.rest_positions()[c.skeleton.index_of(n).unwrap()];
    // Y up: the head above the hips above the feet.
    assert!(joint("Head").y > joint("Hips").y && joint("Hips").y > joint("Foot.L").y);
    // Facing +Z: each foot's tip (Foot.L_end) is ahead of its ankle; +X is the character's left.
    for side in ["L", "R"] {
        let (ankle, toe) = (joint(&format!("Foot.{side}")), joint(&format!("Foot.{side}_end")));
        assert!(toe.z > ankle.z + 0.05, "{side}: toe {toe} ankle {ankle}");
    }
    assert!(joint("UpperArm.L").x > 0.0 && joint("UpperArm.R").x < 0.0);
}

#[test]
fn rest_skinning_reproduces_the_mesh() {
    let (scene, _) = male_casual();
    let c = &scene.character;
    let e = skinning_transforms(&c.skeleton.rest_world(), &c.inverse_bind);
    let w = c.weights.as_ref().unwrap();
    let mut worst = 0f64;
    for (v, p) in c.mesh.positions.iter().enumerate() {
        let (idx, val) = w.vertex(v);
        let p = p.as_dvec3();
        let q: DVec3 = idx.iter().zip(val).map(|(&j, &wt)| e[j as usize].transform_point3(p) * wt as f64).sum();
        worst = worst.max((q - p).length());
    }
    eprintln!("rest skinning: worst vertex moves {worst:.3e} m");
    assert!(worst < 1e-5 * blender::HEIGHT as f64, "{worst}");
}

#[test]
fn idle_stands_on_the_ground_with_arms_down() {
    // The bind pose is a T-pose; Idle stands on the same ground, head near its bind height,
    // hands lowered to the hips.
    let (scene, _) = male_casual();
    let c = &scene.character;
    let idle = scene.animations.iter().find(|a| a.name.ends_with("Man_Idle")).unwrap();
    let rest = c.skeleton.rest_positions();
    let j = |n: &str| c.skeleton.index_of(n).unwrap();
    for f in [0, idle.motion.num_frames() / 2, idle.motion.num_frames() - 1] {
        let posed = &idle.motion.joint_positions()[f * rest.len()..(f + 1) * rest.len()];
        assert!(posed.iter().all(|p| p.is_finite()));
        for foot in ["Foot.L", "Foot.R"] {
            assert!((posed[j(foot)].y - rest[j(foot)].y).abs() < 0.05, "frame {f} {foot}: {} vs {}", posed[j(foot)], rest[j(foot)]);
        }
        assert!((posed[j("Head")].y - rest[j("Head")].y).abs() < 0.1 * rest[j("Head")].y, "frame {f}");
        for hand in ["Palm.L", "Palm.R"] {
            assert!(posed[j(hand)].y < rest[j("Hips")].y + 0.5, "frame {f} {hand}: {}", posed[j(hand)]);
        }
    }
}

// ---- hostile input ----------------------------------------------------------------------

fn expect_parse_error(path: &Path, what: &str) {
    let t = Instant::now();
    let r = std::panic::catch_unwind(|| read_fbx(path));
    let took = t.elapsed();
    let r = r.unwrap_or_else(|_| panic!("{what}: the reader panicked"));
    match r {
        Err(Error::Parse { file, .. }) => assert!(file.contains(&*path.file_name().unwrap().to_string_lossy()), "{what}: error names {file}"),
        Err(e) => panic!("{what}: expected a parse error, got {e}"),
        Ok(s) => {
            // A cut that leaves a whole, smaller scene is allowed; it must still be consistent.
            s.character.validate_parts().unwrap();
        }
    }
    assert!(took < Duration::from_secs(20), "{what}: took {took:?}");
}

#[test]
fn truncated_copies_are_parse_errors() {
    let bytes = std::fs::read(common::data_file(MALE_CASUAL)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for n in [0, 1, 20, 27, 100, 1000, 10_000, 100_000, bytes.len() / 2, bytes.len() - 1000, bytes.len() - 1] {
        let path = dir.path().join(format!("cut_{n}.fbx"));
        std::fs::write(&path, &bytes[..n]).unwrap();
        let r = read_fbx(&path);
        if n < bytes.len() / 2 {
            assert!(matches!(r, Err(Error::Parse { .. })), "{n} bytes: {:?}", r.map(|s| s.character.mesh.faces.len()));
        }
        expect_parse_error(&path, &format!("first {n} bytes"));
    }
}

#[test]
fn flipped_bytes_never_panic() {
    let bytes = std::fs::read(common::data_file(MALE_CASUAL)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // A fixed xorshift: the same copies every run.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for copy in 0..12 {
        let mut b = bytes.clone();
        for _ in 0..(1 + copy * 4) {
            let i = (next() % b.len() as u64) as usize;
            b[i] ^= 1 << (next() % 8);
        }
        let path = dir.path().join(format!("flip_{copy}.fbx"));
        std::fs::write(&path, &b).unwrap();
        expect_parse_error(&path, &format!("copy {copy}"));
    }
}

#[test]
fn empty_and_garbage_files_are_parse_errors() {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in [("empty.fbx", &b""[..]), ("garbage.fbx", b"\x00\x01\x02 not an fbx at all"), ("header_only.fbx", b"Kaydara FBX Binary  \x00\x1a\x00\xe8\x1c\x00\x00"), ("zeros.fbx", &[b"Kaydara FBX Binary  \x00\x1a\x00".as_slice(), &[0u8; 64]].concat())] {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        assert!(matches!(read_fbx(&path), Err(Error::Parse { .. })), "{name}");
        expect_parse_error(&path, name);
    }
}

/// A minimal ASCII FBX 7.4 with one triangle mesh; `vertices` and `indices` are spliced in.
fn ascii_fbx(vertices: &str, indices: &str) -> String {
    format!(
        "; FBX 7.4.0 project file\n\
FBXHeaderExtension:  {{\n\tFBXHeaderVersion: 1003\n\tFBXVersion: 7400\n}}\n\
Objects:  {{\n\
\tGeometry: 1000, \"Geometry::Tri\", \"Mesh\" {{\n\
\t\tVertices: {vertices}\n\
\t\tPolygonVertexIndex: {indices}\n\
\t}}\n\
\tModel: 2000, \"Model::Tri\", \"Mesh\" {{\n\t\tVersion: 232\n\t}}\n\
}}\n\
Connections:  {{\n\tC: \"OO\",2000,0\n\tC: \"OO\",1000,2000\n}}\n"
    )
}

#[test]
fn ascii_fbx_loads_and_absurd_counts_are_parse_errors() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("tri.fbx");
    std::fs::write(&good, ascii_fbx("*9 {\n\t\t\ta: 0,0,0,1,0,0,0,1,0\n\t\t}", "*3 {\n\t\t\ta: 0,1,-3\n\t\t}")).unwrap();
    let scene = read_fbx(&good).unwrap();
    assert_eq!(scene.character.mesh.faces.len(), 1);
    assert_eq!(scene.character.parts[0].kind, PartKind::Static);
    assert!(scene.character.skeleton.is_empty() && scene.character.weights.is_none());
    for (name, vertices, indices) in [
        ("count.fbx", "*999999999999 {\n\t\t\ta: 0,0,0,1,0,0,0,1,0\n\t\t}", "*3 {\n\t\t\ta: 0,1,-3\n\t\t}"),
        ("index.fbx", "*9 {\n\t\t\ta: 0,0,0,1,0,0,0,1,0\n\t\t}", "*3 {\n\t\t\ta: 0,1,-4000000000\n\t\t}"),
        ("huge_index.fbx", "*9 {\n\t\t\ta: 0,0,0,1,0,0,0,1,0\n\t\t}", "*3 {\n\t\t\ta: 0,1,-2147483648\n\t\t}"),
        ("unclosed.fbx", "*9 {\n\t\t\ta: 0,0,0,1,0,0", ""),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, ascii_fbx(vertices, indices)).unwrap();
        let r = std::panic::catch_unwind(|| read_fbx(&path)).unwrap_or_else(|_| panic!("{name}: panicked"));
        eprintln!("{name}: {:?}", r.as_ref().map(|s| s.character.mesh.faces.len()).map_err(|e| e.to_string()));
        if name == "count.fbx" {
            // ufbx reads the values an ASCII array holds, not the count it claims.
            assert_eq!(r.unwrap().character.mesh.faces.len(), 1);
        } else {
            assert!(matches!(r, Err(Error::Parse { .. })), "{name}");
        }
        expect_parse_error(&path, name);
    }
}

#[test]
fn bytes_without_a_folder_read_the_same() {
    let path = common::data_file(MALE_CASUAL);
    let bytes = std::fs::read(&path).unwrap();
    let a = read_fbx_bytes(&bytes, None, "mem.fbx", "Male_Casual").unwrap();
    let b = read_fbx(&path).unwrap();
    assert_eq!(a.character.mesh, b.character.mesh);
    assert_eq!(a.character.name, "Male_Casual");
    let _ = PathBuf::new();
}

