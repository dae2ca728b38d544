//! Characters: a triangle mesh bound to a skeleton, with optional authored (painted) weights,
//! and the readers and writers of their file formats.
//!
//! | module | what it holds |
//! |---|---|
//! | [`gltf`] | the glTF 2.0 reader ([`read_gltf`], [`Scene`], [`Animation`]) and GLB writer ([`write_glb`], [`write_glb_morph`]) |
//! | [`obj`] | Wavefront OBJ meshes ([`read_obj`]) |
//! | [`makehuman`] | MakeHuman rigs: `base.obj` + `*.mhskel` + `*.mhw` ([`load_makehuman`]) |
//! | [`export`] | OBJ, PLY and MDD writers |
//! | [`procedural`] | the built-in procedural character and its CMU-named skeleton |
//!
//! To load a file whatever its format, use [`crate::io::load_character`]: it recognises the
//! format once, by content and extension, and finds a MakeHuman rig's companion files.
//! The range-of-motion clip lives in [`crate::motion::range_of_motion`] (re-exported here as
//! `character::range_of_motion` for older paths).

use glam::{DMat4, Vec2, Vec3};

use crate::skeleton::Skeleton;
use crate::weights::Weights;

pub mod procedural;
pub use crate::motion::range_of_motion;

/// A triangle mesh in structure-of-arrays form.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions `[n]`, metres.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals `[n]` (computed from the faces when a file has none).
    pub normals: Vec<Vec3>,
    /// Texture coordinates `[n]`, where the source has them.
    pub uvs: Option<Vec<Vec2>>,
    /// Triangles `[m]`, counter-clockwise seen from outside, indexing `positions`.
    pub faces: Vec<[u32; 3]>,
}

/// A mesh bound to a skeleton.
#[derive(Debug, Clone)]
pub struct Character {
    /// A human-readable name (file stem or generator).
    pub name: String,
    /// The surface, in the bind pose.
    pub mesh: Mesh,
    /// The skeleton; `skeleton.rest_world()` is the pose the mesh was bound in unless
    /// `inverse_bind` says otherwise.
    pub skeleton: Skeleton,
    /// Inverse bind matrices `[J]`: maps the bind-pose world frame of each joint to the origin.
    /// Skinning transform of joint `j` = `posed_world[j] · inverse_bind[j]`.
    pub inverse_bind: Vec<DMat4>,
    /// Authored (painted) weights, if the source carried them.
    pub weights: Option<Weights>,
}

pub mod export;
pub mod gltf;
pub mod makehuman;
pub mod obj;

pub use export::{write_mdd, write_obj, write_ply};
pub use gltf::write::{write_glb, write_glb_morph};

pub use gltf::{read_gltf, Animation, Scene};
pub use makehuman::load_makehuman;
pub use obj::read_obj;

/// Loads a character file of any format [`crate::io::load_character`] recognises, with the
/// default [`CharacterOptions`](crate::io::CharacterOptions) (a MakeHuman rig beside an
/// `.obj` is found and used), keeping the character and its animations.
pub fn load(path: impl AsRef<std::path::Path>) -> crate::Result<Scene> {
    crate::io::load_character(path.as_ref(), &crate::io::CharacterOptions::default()).map(crate::io::LoadedCharacter::into_scene)
}

/// Area-weighted unit vertex normals `[n]` of a triangle mesh.
///
/// Each face adds its unnormalised cross product (twice its area, pointing outward for
/// counter-clockwise faces) to its three vertices. Vertices no face touches, or whose faces
/// cancel, get +Y so that every normal is a unit vector.
pub fn compute_normals(positions: &[Vec3], faces: &[[u32; 3]]) -> Vec<Vec3> {
    let mut acc = vec![glam::DVec3::ZERO; positions.len()];
    for f in faces {
        let [a, b, c] = f.map(|i| positions[i as usize].as_dvec3());
        let n = (b - a).cross(c - a);
        for &i in f {
            acc[i as usize] += n;
        }
    }
    acc.iter().map(|n| if n.length_squared() > 0.0 { n.normalize().as_vec3() } else { Vec3::Y }).collect()
}
