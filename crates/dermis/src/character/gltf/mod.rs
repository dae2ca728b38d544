//! glTF 2.0 reader (`.gltf` with embedded, external or data-URI buffers, and `.glb`).
//!
//! The `gltf` crate parses and validates the JSON (every index in range, required fields
//! present); everything that touches bytes is done here, with checked arithmetic, so that a
//! hostile file gets an error naming its element instead of a panic or a huge allocation:
//!
//! * buffers: the GLB `BIN` chunk, `data:` URIs (base64), or files *inside* the glTF file's
//!   folder (URIs with `..`, absolute paths or a scheme are refused), each at least
//!   `byteLength` long;
//! * accessors: every element must lie inside its buffer view, the view inside its buffer;
//!   integer components are normalised as the accessor says; sparse accessors are read
//!   (their base values, or zeros, then the substituted elements), their indices and values
//!   held to the same bounds, the indices strictly increasing and inside the accessor;
//! * nodes: each node has at most one parent and no node is its own ancestor.
//!
//! What is built ([`read_gltf`]):
//!
//! * the **skeleton** is the joints of the first skin, ordered parents-first; a joint's parent
//!   is its nearest ancestor node that is also a joint, and the transforms of nodes between
//!   them (or above a root joint, such as CesiumMan's `Z_UP` and `Armature`) are folded into
//!   the joint's local transform, at rest and in every animation frame;
//! * the **mesh** is every primitive of every node using that skin, merged (triangles only),
//!   baked into world space at bind: `v_world = B·v` with `B = W_0·IBM_0`, the first joint's
//!   rest world transform times its inverse bind matrix (for a file bound in its rest pose,
//!   `W_j·IBM_j` is the same matrix for every joint). `inverse_bind[j] = IBM_j·B⁻¹`, so that
//!   `W_j·inverse_bind[j]·v_world = W_j·IBM_j·v` exactly as glTF skins. Without a skin, every
//!   mesh node is baked with its world transform and the skeleton is empty;
//! * **weights**: JOINTS_0/WEIGHTS_0 and JOINTS_1/WEIGHTS_1 (u8, u16 joints; f32 or normalised
//!   u8/u16 weights), zero weights dropped, the rest sorted by decreasing weight and normalised
//!   to sum 1; `k` is the largest number of non-zero influences (at most 8);
//! * **UVs**: TEXCOORD_0 with V flipped to OBJ's convention (origin bottom-left);
//! * **animations**: each one's translation/rotation/scale channels (LINEAR, STEP, CUBICSPLINE;
//!   morph-weight channels are ignored) sampled into a [`Motion`] on the character's skeleton at
//!   the clip's own key times (the union of its channels' keys: [`Motion::times`]; `fps` is
//!   the nominal `1 / median key interval`), or resampled exactly at a rate ([`read_gltf_at`]).


//!
//! Every parse error names the element in words (`accessors[3] (meshes[0].primitives[0]
//! POSITION): …`) and carries the JSON pointer of that element ([`Error::Parse`]'s `pointer`,
//! e.g. `/accessors/3/count`).
//!
//! | file | what it holds |
//! |---|---|
//! | `mod.rs` | [`read_gltf`], [`Scene`], [`Animation`]; JSON validation and reference checks |
//! | `buffers.rs` | buffers (GLB chunk, data URIs, external files) and accessor reads |
//! | `scene.rs` | nodes, skins, meshes: the skeleton, the merged mesh, the weights |
//! | `animation.rs` | animation channels sampled into [`Motion`]s |
//! | [`write`](mod@write) | the GLB writer ([`write_glb`](crate::character::write_glb), [`write_glb_morph`](crate::character::write_glb_morph)) |

use std::path::Path;

use glam::DMat4;

use crate::character::Character;
use crate::error::{Error, Result};
use crate::motion::Motion;
use crate::skeleton::Skeleton;

mod animation;
mod buffers;
mod scene;
pub mod write;

use animation::sample_animation;
use buffers::{load_buffers, Ctx};
use scene::{node_local, node_parents, skeleton_from_skin, skinned_mesh, static_mesh, world_transforms};

/// A named animation sampled on a character's skeleton.
#[derive(Debug, Clone)]
pub struct Animation {
    /// The glTF animation's name, or `animation<i>`.
    pub name: String,
    /// Frames at the animation's key rate on the character's skeleton.
    pub motion: Motion,
}

/// A character and the animations its file carries.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The mesh, rig and weights.
    pub character: Character,
    /// Every animation in the file, in file order (empty for formats without animation).
    pub animations: Vec<Animation>,
    /// What the reader noticed and worked around (node TRS that disagree with the bind pose,
    /// skins bound in different poses, attributes it does not keep).
    pub warnings: Vec<String>,
}

/// The most frames one animation may expand to (keeps hostile key times from allocating).
pub(super) const MAX_FRAME_VALUES: usize = 50_000_000;

/// Reads a `.gltf` or `.glb` file; see the [module documentation](self).
pub fn read_gltf(path: impl AsRef<Path>) -> Result<Scene> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let folder = path.parent().unwrap_or(Path::new("."));
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "gltf".into());
    read_gltf_bytes(&bytes, Some(folder), &path.display().to_string(), &name)
}

/// Reads glTF from memory. `folder` is where external buffers are looked up (`None` refuses
/// them); `file` names the source in errors.
pub fn read_gltf_bytes(bytes: &[u8], folder: Option<&Path>, file: &str, name: &str) -> Result<Scene> {
    read_scene(bytes, folder, file, name, None)
}

/// Reads a `.gltf` or `.glb` file with its animations resampled exactly at `fps` (`None`:
/// each clip keeps its own key times; see `animation::sample_animation`).
pub fn read_gltf_at(path: impl AsRef<Path>, fps: Option<f64>) -> Result<Scene> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let folder = path.parent().unwrap_or(Path::new("."));
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "gltf".into());
    read_scene(&bytes, Some(folder), &path.display().to_string(), &name, fps)
}

fn read_scene(bytes: &[u8], folder: Option<&Path>, file: &str, name: &str, fps: Option<f64>) -> Result<Scene> {
    // Our reference checks first: the crate's own validation indexes arrays unchecked.
    let gltf = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| gltf_error(file, e))?;
    check_references(gltf.document.as_json(), file)?;
    validate(gltf.document.as_json(), file)?;
    let buffers = load_buffers(&gltf.document, gltf.blob.as_deref(), folder, file)?;
    let doc = &gltf.document;
    let ctx = Ctx { doc, buffers: &buffers, file };
    let parents = node_parents(doc, file)?;
    let rest: Vec<DMat4> = doc.nodes().map(|n| node_local(&n)).collect();
    let rest_world = world_transforms(&parents, &rest);

    let skin = doc.skins().next();
    let (skeleton, joint_nodes) = match &skin {
        Some(skin) => skeleton_from_skin(skin, &parents, &rest, file)?,
        None => (Skeleton::new(vec![], vec![], vec![])?, vec![]),
    };
    let (mesh, weights, inverse_bind) = match &skin {
        Some(skin) => skinned_mesh(&ctx, skin, &joint_nodes, &rest_world)?,
        None => (static_mesh(&ctx, &rest_world)?, None, vec![]),
    };
    let character = Character::new(name, mesh, skeleton, inverse_bind, weights);

    let mut animations = Vec::new();
    if !joint_nodes.is_empty() {
        for anim in doc.animations() {
            let motion = sample_animation(&ctx, &anim, &rest, &joint_nodes, &character.skeleton, fps)?;
            if let Some(motion) = motion {
                let name = anim.name().map(str::to_string).unwrap_or_else(|| format!("animation{}", anim.index()));
                animations.push(Animation { name, motion });
            }
        }
    }
    Ok(Scene { character, animations, warnings: vec![] })
}

/// The `gltf` crate's schema validation (required fields, index ranges, POSITION min/max).
fn validate(root: &gltf::json::Root, file: &str) -> Result<()> {
    use gltf::json::validation::Validate;
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |path, error| errors.push((path(), error)));
    if errors.is_empty() {
        Ok(())
    } else {
        Err(gltf_error(file, gltf::Error::Validation(errors)))
    }
}

fn gltf_error(file: &str, e: gltf::Error) -> Error {
    match e {
        gltf::Error::Validation(errors) => {
            let list: Vec<String> = errors.iter().take(5).map(|(path, err)| format!("{}: {err}", path.as_str())).collect();
            let at = errors.first().map(|(path, _)| pointer(path.as_str())).unwrap_or_default();
            Error::parse_at(file, at, format!("invalid glTF: {}", list.join("; ")))
        }
        gltf::Error::Deserialize(e) => Error::parse(file, e.line(), format!("invalid glTF JSON: {e}")),
        other => Error::parse(file, 0, format!("invalid glTF: {other}")),
    }
}

/// Checks every reference and enumeration this reader follows. The `gltf` crate's validation
/// leaves some out (animation targets, for one) and its accessors panic on them, so they are
/// all checked here, naming the element.
fn check_references(root: &gltf::json::Root, file: &str) -> Result<()> {
    use gltf::json::validation::Checked;
    let bad = |what: String, msg: &str| Err(Error::parse_at(file, pointer(&what), format!("{what}: {msg}")));
    let in_range = |what: String, index: usize, len: usize, of: &str| -> Result<()> {
        if index >= len {
            return bad(what, &format!("index {index} is past the {len} {of}"));
        }
        Ok(())
    };
    let (na, nv, nb, nn, nm, ns) = (root.accessors.len(), root.buffer_views.len(), root.buffers.len(), root.nodes.len(), root.meshes.len(), root.skins.len());
    for (i, a) in root.accessors.iter().enumerate() {
        if matches!(a.component_type, Checked::Invalid) || matches!(a.type_, Checked::Invalid) {
            return bad(format!("accessors[{i}]"), "unknown componentType or type");
        }
        if let Some(sp) = &a.sparse {
            in_range(format!("accessors[{i}].sparse.indices.bufferView"), sp.indices.buffer_view.value(), nv, "buffer views")?;
            in_range(format!("accessors[{i}].sparse.values.bufferView"), sp.values.buffer_view.value(), nv, "buffer views")?;
            use gltf::json::accessor::ComponentType as C;
            if !matches!(sp.indices.component_type, Checked::Valid(gltf::json::accessor::IndexComponentType(C::U8 | C::U16 | C::U32))) {
                return bad(format!("accessors[{i}].sparse.indices.componentType"), "must be UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
            }
        }
        if let Some(v) = a.buffer_view {
            in_range(format!("accessors[{i}].bufferView"), v.value(), nv, "buffer views")?;
        }
    }
    for (i, v) in root.buffer_views.iter().enumerate() {
        in_range(format!("bufferViews[{i}].buffer"), v.buffer.value(), nb, "buffers")?;
        if let Some(Checked::Invalid) = v.target {
            return bad(format!("bufferViews[{i}].target"), "unknown target");
        }
    }
    for (i, n) in root.nodes.iter().enumerate() {
        if let Some(m) = n.mesh {
            in_range(format!("nodes[{i}].mesh"), m.value(), nm, "meshes")?;
        }
        if let Some(s) = n.skin {
            in_range(format!("nodes[{i}].skin"), s.value(), ns, "skins")?;
        }
        for (k, c) in n.children.iter().flatten().enumerate() {
            in_range(format!("nodes[{i}].children[{k}]"), c.value(), nn, "nodes")?;
        }
    }
    for (i, m) in root.meshes.iter().enumerate() {
        for (p, prim) in m.primitives.iter().enumerate() {
            if matches!(prim.mode, Checked::Invalid) {
                return bad(format!("meshes[{i}].primitives[{p}].mode"), "unknown mode");
            }
            for (_, a) in prim.attributes.iter() {
                in_range(format!("meshes[{i}].primitives[{p}].attributes"), a.value(), na, "accessors")?;
            }
            if let Some(a) = prim.indices {
                in_range(format!("meshes[{i}].primitives[{p}].indices"), a.value(), na, "accessors")?;
            }
        }
    }
    for (i, s) in root.skins.iter().enumerate() {
        for (k, j) in s.joints.iter().enumerate() {
            in_range(format!("skins[{i}].joints[{k}]"), j.value(), nn, "nodes")?;
        }
        if let Some(a) = s.inverse_bind_matrices {
            in_range(format!("skins[{i}].inverseBindMatrices"), a.value(), na, "accessors")?;
        }
        if let Some(n) = s.skeleton {
            in_range(format!("skins[{i}].skeleton"), n.value(), nn, "nodes")?;
        }
    }
    for (i, anim) in root.animations.iter().enumerate() {
        for (k, smp) in anim.samplers.iter().enumerate() {
            if matches!(smp.interpolation, Checked::Invalid) {
                return bad(format!("animations[{i}].samplers[{k}].interpolation"), "unknown interpolation");
            }
            in_range(format!("animations[{i}].samplers[{k}].input"), smp.input.value(), na, "accessors")?;
            in_range(format!("animations[{i}].samplers[{k}].output"), smp.output.value(), na, "accessors")?;
        }
        for (k, ch) in anim.channels.iter().enumerate() {
            in_range(format!("animations[{i}].channels[{k}].sampler"), ch.sampler.value(), anim.samplers.len(), "samplers")?;
            in_range(format!("animations[{i}].channels[{k}].target.node"), ch.target.node.value(), nn, "nodes")?;
            if matches!(ch.target.path, Checked::Invalid) {
                return bad(format!("animations[{i}].channels[{k}].target.path"), "unknown path");
            }
        }
    }
    Ok(())
}

/// The JSON pointer of an element named the way the messages name it:
/// `accessors[0].sparse.indices` → `/accessors/0/sparse/indices`,
/// `meshes[0].primitives[0].attributes["POSITION"]` → `/meshes/0/primitives/0/attributes/POSITION`.
/// `~` and `/` inside a key are escaped as RFC 6901 says (`~0`, `~1`).
pub(super) fn pointer(label: &str) -> String {
    let mut out = String::with_capacity(label.len() + 1);
    for segment in label.split(['.', '[']) {
        let segment = segment.trim_end_matches(']').trim_matches('"');
        if segment.is_empty() {
            continue;
        }
        out.push('/');
        out.push_str(&segment.replace('~', "~0").replace('/', "~1"));
    }
    out
}
