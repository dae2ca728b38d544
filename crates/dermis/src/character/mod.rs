//! Characters: a triangle mesh bound to a skeleton, with optional authored (painted) weights.

use glam::DMat4;

use crate::mesh::Weights;
use crate::skeleton::Skeleton;
/// The mesh type and its normals live in the mesh layer; re-exported so
/// `character::Mesh` and `character::compute_normals` keep working.
pub use crate::mesh::{vertex_normals as compute_normals, Mesh};

pub mod procedural;
pub mod range_of_motion;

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
pub mod gltf_read;
pub mod gltf_write;
pub mod makehuman;
pub mod obj;

pub use export::{write_mdd, write_obj, write_ply};
pub use gltf_write::{write_glb, write_glb_morph};

pub use gltf_read::{read_gltf, Animation, Scene};
pub use makehuman::load_makehuman;
pub use obj::read_obj;

/// Loads a character file, choosing the reader from the extension: `.gltf`/`.glb` (mesh, rig,
/// weights, animations) or `.obj` (a mesh only: empty skeleton, no weights). MakeHuman rigs
/// need three files: use [`load_makehuman`].
pub fn load(path: impl AsRef<std::path::Path>) -> crate::Result<Scene> {
    let path = path.as_ref();
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    match ext.as_str() {
        "gltf" | "glb" => read_gltf(path),
        "obj" => {
            let obj = read_obj(path)?;
            let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let skeleton = Skeleton::new(vec![], vec![], vec![])?;
            let character = Character { name, mesh: obj.mesh, skeleton, inverse_bind: vec![], weights: None };
            Ok(Scene { character, animations: vec![] })
        }
        _ => Err(crate::Error::invalid(
            path.display().to_string(),
            format!("unknown character format '.{ext}' (expected .gltf, .glb or .obj)"),
        )),
    }
}
