//! Characters: a triangle mesh bound to a skeleton, with optional authored (painted) weights,
//! and the readers and writers of their file formats.
//!
//! | module | what it holds |
//! |---|---|
//! | [`fbx`] | the FBX reader (binary and ASCII, through ufbx: [`read_fbx`]) |
//! | [`gltf`] | the glTF 2.0 reader ([`read_gltf`], [`Scene`], [`Animation`]) and GLB writer ([`write_glb`], [`write_glb_morph`]) |
//! | [`obj`] | Wavefront OBJ meshes ([`read_obj`]) |
//! | [`makehuman`] | MakeHuman rigs: `base.obj` + `*.mhskel` + `*.mhw` ([`load_makehuman`]) |
//! | [`part`] | parts (one per mesh primitive), materials, textures and images |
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
    /// The parts the mesh is made of, tiling its vertices and faces in order
    /// ([`part::validate_parts`]); one part for a character built from a single mesh.
    pub parts: Vec<Part>,
    /// The materials, textures and images the parts show.
    pub shading: Shading,
    /// The file's own humanoid bone map (VRM), `(role, joint name)` with VRM role names
    /// (`hips`, `leftUpperArm`, …) in file order; empty when the file has none.
    pub humanoid: Vec<(String, String)>,
}

impl Character {
    /// A character of one skinned part (static without joints), no materials and no humanoid
    /// map: what a single mesh built in code is.
    pub fn new(name: impl Into<String>, mesh: Mesh, skeleton: Skeleton, inverse_bind: Vec<DMat4>, weights: Option<Weights>) -> Character {
        let name = name.into();
        let mut part = Part::whole(&name, &mesh);
        if skeleton.is_empty() {
            part.kind = PartKind::Static;
        }
        Character { name, mesh, skeleton, inverse_bind, weights, parts: vec![part], shading: Shading::default(), humanoid: vec![] }
    }

    /// Checks the parts and shading against the mesh and skeleton (see
    /// [`part::validate_parts`], [`Shading::validate`]).
    pub fn validate_parts(&self) -> crate::Result<()> {
        part::validate_parts(&self.parts, &self.mesh.faces, self.mesh.positions.len(), self.skeleton.len(), self.shading.materials.len())?;
        self.shading.validate()
    }

    /// The vertex ranges of the static parts (those posing must leave in place).
    pub fn static_vertices(&self) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        self.parts.iter().filter(|p| p.kind == PartKind::Static).map(|p| p.vertices.clone())
    }
}

pub mod export;
pub mod fbx;
pub mod gltf;
pub mod makehuman;
pub mod obj;
pub mod part;

pub use export::{write_mdd, write_mdd_at, write_obj, write_ply};
pub use gltf::write::{write_glb, write_glb_morph, write_glb_morph_at};

pub use fbx::{read_fbx, read_fbx_bytes};
pub use gltf::{read_gltf, read_gltf_at, Animation, Scene};
pub use makehuman::load_makehuman;
pub use obj::read_obj;
pub use part::{AlphaMode, Image, Material, MorphTarget, Part, PartKind, Sampler, Shading, Texture, TextureSlot};

/// Loads a character file of any format [`crate::io::load_character`] recognises, with the
/// default [`CharacterOptions`](crate::io::CharacterOptions) (a MakeHuman rig beside an
/// `.obj` is found and used), keeping the character and its animations.
pub fn load(path: impl AsRef<std::path::Path>) -> crate::Result<Scene> {
    crate::io::load_character(path.as_ref(), &crate::io::CharacterOptions::default()).map(crate::io::LoadedCharacter::into_scene)
}
