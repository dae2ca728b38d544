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

use glam::DMat4;

use crate::mesh::Weights;
use crate::skeleton::Skeleton;
/// The mesh type and its normals live in the mesh layer; re-exported so
/// `character::Mesh` and `character::compute_normals` keep working.
pub use crate::mesh::{vertex_normals as compute_normals, Mesh};

pub mod procedural;
pub use crate::motion::range_of_motion;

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
