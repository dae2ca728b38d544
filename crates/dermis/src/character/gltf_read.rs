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
//!   the animation's key rate (`fps = 1 / median key interval`, snapped to a whole number
//!   when within 0.1%), from its first key to its last.

use std::collections::HashMap;
use std::path::{Component, Path};

use base64::Engine as _;
use glam::{DMat4, DQuat, DVec3, Mat3, Mat4, Vec2, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::animation::{Interpolation, Property};
use gltf::mesh::Mode;
use gltf::{Document, Semantic};

use crate::character::{compute_normals, Character, Mesh};
use crate::error::{Error, Result};
use crate::motion::Motion;
use crate::skeleton::Skeleton;
use crate::weights::{Weights, MAX_INFLUENCES};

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
}

/// The most frames one animation may expand to (keeps hostile key times from allocating).
const MAX_FRAME_VALUES: usize = 50_000_000;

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
    let character = Character { name: name.to_string(), mesh, skeleton, inverse_bind, weights };

    let mut animations = Vec::new();
    if !joint_nodes.is_empty() {
        for anim in doc.animations() {
            let motion = sample_animation(&ctx, &anim, &rest, &joint_nodes, &character.skeleton)?;
            if let Some(motion) = motion {
                let name = anim.name().map(str::to_string).unwrap_or_else(|| format!("animation{}", anim.index()));
                animations.push(Animation { name, motion });
            }
        }
    }
    Ok(Scene { character, animations })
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
            Error::parse(file, 0, format!("invalid glTF: {}", list.join("; ")))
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
    let bad = |what: String, msg: &str| Err(Error::parse(file, 0, format!("{what}: {msg}")));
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

/// Every buffer's bytes, at least `byteLength` long each.
fn load_buffers(doc: &Document, blob: Option<&[u8]>, folder: Option<&Path>, file: &str) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    for buffer in doc.buffers() {
        let what = format!("buffers[{}]", buffer.index());
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob
                .ok_or_else(|| Error::parse(file, 0, format!("{what} refers to the GLB binary chunk, which this file does not have")))?
                .to_vec(),
            gltf::buffer::Source::Uri(uri) => read_uri(uri, folder, file, &what)?,
        };
        if data.len() < buffer.length() {
            return Err(Error::parse(
                file,
                0,
                format!("{what}: byteLength is {} but its data holds only {} bytes", buffer.length(), data.len()),
            ));
        }
        out.push(data);
    }
    Ok(out)
}

/// The bytes behind a buffer URI: a base64 data URI, or a relative file inside `folder`.
fn read_uri(uri: &str, folder: Option<&Path>, file: &str, what: &str) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest
            .split_once(";base64,")
            .ok_or_else(|| Error::parse(file, 0, format!("{what}: only base64 data URIs are supported")))?;
        return base64::engine::general_purpose::STANDARD
            .decode(payload.trim_end())
            .map_err(|e| Error::parse(file, 0, format!("{what}: the data URI is not valid base64 ({e})")));
    }
    let decoded = percent_encoding::percent_decode_str(uri)
        .decode_utf8()
        .map_err(|_| Error::parse(file, 0, format!("{what}: URI '{uri}' is not UTF-8 once decoded")))?;
    let rel = Path::new(decoded.as_ref());
    let has_scheme = decoded.split_once(':').is_some_and(|(s, _)| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c)));
    let escapes = rel.components().any(|c| !matches!(c, Component::Normal(_) | Component::CurDir));
    if has_scheme || escapes || decoded.starts_with('/') || decoded.starts_with('\\') {
        return Err(Error::parse(
            file,
            0,
            format!("{what}: URI '{uri}' leaves the glTF file's folder (absolute paths, '..' and schemes are refused)"),
        ));
    }
    let folder = folder.ok_or_else(|| Error::parse(file, 0, format!("{what}: external buffer '{uri}' but no folder to read it from")))?;
    let target = folder.join(rel);
    std::fs::read(&target).map_err(|e| Error::io(&target, e))
}

/// Parent node of every node; errors on a node with two parents or a cycle.
fn node_parents(doc: &Document, file: &str) -> Result<Vec<Option<usize>>> {
    let n = doc.nodes().len();
    let mut parents = vec![None; n];
    for node in doc.nodes() {
        for child in node.children() {
            let c = child.index();
            if c == node.index() {
                return Err(Error::parse(file, 0, format!("nodes[{c}] lists itself as a child (node cycle)")));
            }
            if let Some(p) = parents[c] {
                return Err(Error::parse(file, 0, format!("nodes[{c}] is a child of both nodes[{p}] and nodes[{}]", node.index())));
            }
            parents[c] = Some(node.index());
        }
    }
    for start in 0..n {
        let mut cur = parents[start];
        let mut steps = 0;
        while let Some(p) = cur {
            steps += 1;
            if p == start || steps > n {
                return Err(Error::parse(file, 0, format!("nodes[{start}] is its own ancestor (node cycle)")));
            }
            cur = parents[p];
        }
    }
    Ok(parents)
}

/// A node's local transform (matrix, or T·R·S).
fn node_local(node: &gltf::Node) -> DMat4 {
    match node.transform() {
        gltf::scene::Transform::Matrix { matrix } => Mat4::from_cols_array_2d(&matrix).as_dmat4(),
        gltf::scene::Transform::Decomposed { translation, rotation, scale } => trs(
            Vec3::from(translation).as_dvec3(),
            glam::Quat::from_array(rotation).as_dquat(),
            Vec3::from(scale).as_dvec3(),
        ),
    }
}

fn trs(t: DVec3, r: DQuat, s: DVec3) -> DMat4 {
    let r = if r.length_squared() > 0.0 { r.normalize() } else { DQuat::IDENTITY };
    DMat4::from_scale_rotation_translation(s, r, t)
}

/// World transforms of every node from local ones (parents may come after children).
fn world_transforms(parents: &[Option<usize>], local: &[DMat4]) -> Vec<DMat4> {
    let mut world: Vec<Option<DMat4>> = vec![None; local.len()];
    for start in 0..local.len() {
        // Walk up to the first node with a known world transform, then back down.
        let mut chain = vec![start];
        while let Some(p) = parents[*chain.last().unwrap()] {
            if world[p].is_some() {
                break;
            }
            chain.push(p);
        }
        for &n in chain.iter().rev() {
            if world[n].is_none() {
                world[n] = Some(match parents[n] {
                    Some(p) => world[p].unwrap() * local[n],
                    None => local[n],
                });
            }
        }
    }
    world.into_iter().map(|m| m.unwrap()).collect()
}

/// The skin's joints as a skeleton: parents first, each joint's parent its nearest joint
/// ancestor. Returns the skeleton and, per skeleton joint, `(node, skin slot)`.
fn skeleton_from_skin(
    skin: &gltf::Skin,
    parents: &[Option<usize>],
    rest: &[DMat4],
    file: &str,
) -> Result<(Skeleton, Vec<JointNode>)> {
    let nodes: Vec<usize> = skin.joints().map(|n| n.index()).collect();
    if nodes.is_empty() {
        return Err(Error::parse(file, 0, format!("skins[{}] has no joints", skin.index())));
    }
    let mut slot_of: HashMap<usize, usize> = HashMap::new();
    for (slot, &n) in nodes.iter().enumerate() {
        if slot_of.insert(n, slot).is_some() {
            return Err(Error::parse(file, 0, format!("skins[{}].joints[{slot}]: node {n} is listed twice", skin.index())));
        }
    }
    // Depth of each joint node orders parents before children (a stable sort keeps file order).
    let depth = |mut n: usize| {
        let mut d = 0;
        while let Some(p) = parents[n] {
            d += 1;
            n = p;
        }
        d
    };
    let mut order: Vec<usize> = (0..nodes.len()).collect();
    order.sort_by_key(|&s| depth(nodes[s]));
    let mut joint_of_node: HashMap<usize, usize> = HashMap::new();
    let mut names = Vec::with_capacity(order.len());
    let mut skel_parents = Vec::with_capacity(order.len());
    let mut rest_local = Vec::with_capacity(order.len());
    let mut joints = Vec::with_capacity(order.len());
    let mut used_names = std::collections::HashSet::new();
    for (j, &slot) in order.iter().enumerate() {
        let node = nodes[slot];
        let (parent_joint, folded) = fold_to_joint_parent(node, parents, &joint_of_node);
        let local = folded.iter().rev().fold(DMat4::IDENTITY, |acc, &n| acc * rest[n]);
        joint_of_node.insert(node, j);
        let base = skin.joints().nth(slot).and_then(|n| n.name().map(str::to_string)).unwrap_or_else(|| format!("node{node}"));
        let mut name = base.clone();
        let mut k = 1;
        while !used_names.insert(name.clone()) {
            name = format!("{base}.{k}");
            k += 1;
        }
        names.push(name);
        skel_parents.push(parent_joint);
        rest_local.push(local);
        joints.push(JointNode { node, slot, folded });
    }
    let skeleton = Skeleton::new(names, skel_parents, rest_local)
        .map_err(|e| Error::parse(file, 0, format!("skins[{}]: {e}", skin.index())))?;
    Ok((skeleton, joints))
}

/// One skeleton joint: its node, its slot in the skin's `joints`, and the nodes whose local
/// transforms compose its local transform (the node itself first, then its non-joint
/// ancestors up to the parent joint, exclusive).
#[derive(Debug, Clone)]
struct JointNode {
    node: usize,
    slot: usize,
    folded: Vec<usize>,
}

fn fold_to_joint_parent(node: usize, parents: &[Option<usize>], joint_of_node: &HashMap<usize, usize>) -> (Option<usize>, Vec<usize>) {
    let mut folded = vec![node];
    let mut cur = parents[node];
    while let Some(p) = cur {
        if let Some(&j) = joint_of_node.get(&p) {
            return (Some(j), folded);
        }
        folded.push(p);
        cur = parents[p];
    }
    (None, folded)
}

/// Buffers and document, for accessor reads.
struct Ctx<'a> {
    doc: &'a Document,
    buffers: &'a [Vec<u8>],
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, what: impl Into<String>) -> Error {
        Error::parse(self.file, 0, what.into())
    }

    /// Reads an accessor as `f64` values `[count · components]`, normalising integer
    /// components when the accessor says so. Checks every byte read lies inside the view and
    /// the view inside the buffer. A sparse accessor starts from its buffer view's values (or
    /// zeros, without one) and then takes `sparse.count` substituted elements, at indices that
    /// must increase strictly and lie below `count` (spec 3.6.2.3).
    fn read(&self, acc: &gltf::Accessor, usage: &str) -> Result<(Vec<f64>, usize)> {
        let what = format!("accessors[{}] ({usage})", acc.index());
        let comps = acc.dimensions().multiplicity();
        let count = acc.count();
        let normalized = acc.normalized();
        let mut out = match acc.view() {
            Some(view) => self.read_view(&what, &view, acc.offset(), count, comps, acc.data_type(), normalized)?,
            None => {
                // No buffer view: all zeros (spec); still bounded by the element count.
                let len = count.checked_mul(comps).filter(|&l| l <= MAX_FRAME_VALUES).ok_or_else(|| self.err(format!("{what}: count {count} is too large")))?;
                vec![0.0; len]
            }
        };
        if let Some(sparse) = acc.sparse() {
            self.substitute(&what, &sparse, count, comps, acc.data_type(), normalized, &mut out)?;
        }
        Ok((out, comps))
    }

    /// Applies a sparse accessor's substitutions to its `out` `[count · comps]` values.
    #[allow(clippy::too_many_arguments)]
    fn substitute(&self, what: &str, sparse: &gltf::accessor::sparse::Sparse, count: usize, comps: usize, ty: DataType, normalized: bool, out: &mut [f64]) -> Result<()> {
        let n = sparse.count();
        if n == 0 || n > count {
            return Err(self.err(format!("{what}: sparse.count {n} must lie in 1..={count} (the accessor's count)")));
        }
        let (iv, vv) = (sparse.indices().view(), sparse.values().view());
        for (part, view) in [("indices", &iv), ("values", &vv)] {
            if view.stride().is_some() {
                return Err(self.err(format!("{what}: sparse.{part} uses bufferViews[{}], which has a byteStride (sparse data is tightly packed)", view.index())));
            }
        }
        let index_type = match sparse.indices().index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let indices = self.read_view(&format!("{what} sparse.indices"), &iv, sparse.indices().offset(), n, 1, index_type, false)?;
        let values = self.read_view(&format!("{what} sparse.values"), &vv, sparse.values().offset(), n, comps, ty, normalized)?;
        let mut previous = None;
        for (k, &index) in indices.iter().enumerate() {
            let index = index as usize; // an exact unsigned integer below 2³²
            if index >= count {
                return Err(self.err(format!("{what}: sparse.indices[{k}] = {index} is past the accessor's {count} elements")));
            }
            if previous.is_some_and(|p| index <= p) {
                return Err(self.err(format!("{what}: sparse.indices[{k}] = {index} does not increase (the previous is {})", previous.unwrap_or(0))));
            }
            previous = Some(index);
            out[index * comps..(index + 1) * comps].copy_from_slice(&values[k * comps..(k + 1) * comps]);
        }
        Ok(())
    }

    /// Reads `count` elements of `comps` components of type `ty` from `view`, starting at
    /// `offset` bytes into it, after checking that all of them lie inside the view and the
    /// view inside its buffer (`what` names the reader in errors).
    #[allow(clippy::too_many_arguments)]
    fn read_view(&self, what: &str, view: &gltf::buffer::View, offset: usize, count: usize, comps: usize, ty: DataType, normalized: bool) -> Result<Vec<f64>> {
        let csize = ty.size();
        let elem = comps * csize;
        let buffer = &self.buffers[view.buffer().index()];
        let view_end = view.offset().checked_add(view.length()).filter(|&e| e <= buffer.len()).ok_or_else(|| {
            self.err(format!(
                "bufferViews[{}]: bytes {}..{}+{} lie outside buffers[{}] ({} bytes)",
                view.index(),
                view.offset(),
                view.offset(),
                view.length(),
                view.buffer().index(),
                buffer.len()
            ))
        })?;
        let data = &buffer[view.offset()..view_end];
        let stride = view.stride().unwrap_or(elem);
        if stride < elem {
            return Err(self.err(format!("{what}: byteStride {stride} is smaller than one element ({elem} bytes)")));
        }
        let needed = if count == 0 {
            Some(0)
        } else {
            (count - 1).checked_mul(stride).and_then(|x| x.checked_add(elem)).and_then(|x| x.checked_add(offset))
        };
        match needed {
            Some(n) if n <= data.len() => {}
            _ => {
                return Err(self.err(format!(
                    "{what}: {count} elements of {elem} bytes (stride {stride}, offset {offset}) run past the end of bufferViews[{}] ({} bytes)",
                    view.index(),
                    data.len()
                )))
            }
        }
        let mut out = Vec::with_capacity(count * comps);
        for i in 0..count {
            let base = offset + i * stride;
            for c in 0..comps {
                let b = &data[base + c * csize..base + (c + 1) * csize];
                out.push(component(ty, b, normalized));
            }
        }
        Ok(out)
    }

    /// Reads an accessor expecting `dims`, erroring otherwise.
    fn read_as(&self, acc: &gltf::Accessor, dims: Dimensions, usage: &str) -> Result<Vec<f64>> {
        if acc.dimensions() != dims {
            return Err(self.err(format!("accessors[{}] ({usage}): type is {:?}, expected {dims:?}", acc.index(), acc.dimensions())));
        }
        Ok(self.read(acc, usage)?.0)
    }
}

/// One little-endian component, normalised to [0, 1] or [-1, 1] when `normalized`.
fn component(ty: DataType, b: &[u8], normalized: bool) -> f64 {
    match ty {
        DataType::I8 => {
            let v = b[0] as i8 as f64;
            if normalized { (v / 127.0).max(-1.0) } else { v }
        }
        DataType::U8 => {
            let v = b[0] as f64;
            if normalized { v / 255.0 } else { v }
        }
        DataType::I16 => {
            let v = i16::from_le_bytes([b[0], b[1]]) as f64;
            if normalized { (v / 32767.0).max(-1.0) } else { v }
        }
        DataType::U16 => {
            let v = u16::from_le_bytes([b[0], b[1]]) as f64;
            if normalized { v / 65535.0 } else { v }
        }
        DataType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
    }
}

/// Vertices, corners and influences of one primitive before merging.
struct Part {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    uvs: Option<Vec<Vec2>>,
    faces: Vec<[u32; 3]>,
    /// Per vertex: (skin slot, weight) pairs with non-zero weight.
    influences: Option<Vec<Vec<(u32, f32)>>>,
}

fn read_primitive(ctx: &Ctx, mesh: &gltf::Mesh, prim: &gltf::Primitive, num_joints: Option<usize>) -> Result<Part> {
    let what = format!("meshes[{}].primitives[{}]", mesh.index(), prim.index());
    if prim.mode() != Mode::Triangles {
        return Err(ctx.err(format!("{what}: mode {:?} is not supported (triangles only)", prim.mode())));
    }
    let pos_acc = prim.get(&Semantic::Positions).ok_or_else(|| ctx.err(format!("{what} has no POSITION")))?;
    let pos = ctx.read_as(&pos_acc, Dimensions::Vec3, &format!("{what} POSITION"))?;
    let positions: Vec<Vec3> = pos.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2]).as_vec3()).collect();
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(ctx.err(format!("{what} POSITION[{i}] is not finite")));
    }
    let n = positions.len();
    let attr_len = |v: usize, name: &str| -> Result<()> {
        if v != n {
            return Err(ctx.err(format!("{what} {name} has {v} elements, POSITION has {n}")));
        }
        Ok(())
    };
    let normals = match prim.get(&Semantic::Normals) {
        Some(acc) => {
            let v = ctx.read_as(&acc, Dimensions::Vec3, &format!("{what} NORMAL"))?;
            attr_len(v.len() / 3, "NORMAL")?;
            Some(v.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2]).as_vec3()).collect())
        }
        None => None,
    };
    let uvs = match prim.get(&Semantic::TexCoords(0)) {
        Some(acc) => {
            let v = ctx.read_as(&acc, Dimensions::Vec2, &format!("{what} TEXCOORD_0"))?;
            attr_len(v.len() / 2, "TEXCOORD_0")?;
            Some(v.chunks_exact(2).map(|c| Vec2::new(c[0] as f32, 1.0 - c[1] as f32)).collect())
        }
        None => None,
    };
    let indices: Vec<u32> = match prim.indices() {
        Some(acc) => {
            let label = format!("{what} indices");
            let v = ctx.read_as(&acc, Dimensions::Scalar, &label)?;
            if let Some(i) = v.iter().position(|&x| x as usize >= n) {
                return Err(ctx.err(format!("{label}[{i}] = {} points past the {n} vertices", v[i])));
            }
            v.into_iter().map(|x| x as u32).collect()
        }
        None => (0..n as u32).collect(),
    };
    if !indices.len().is_multiple_of(3) {
        return Err(ctx.err(format!("{what}: {} indices do not form triangles", indices.len())));
    }
    let faces = indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();

    let influences = match num_joints {
        Some(nj) => Some(read_influences(ctx, prim, &what, n, nj)?),
        None => None,
    };
    Ok(Part { positions, normals, uvs, faces, influences })
}

/// JOINTS_s/WEIGHTS_s for s = 0, 1: non-zero influences per vertex, checked.
fn read_influences(ctx: &Ctx, prim: &gltf::Primitive, what: &str, n: usize, num_joints: usize) -> Result<Vec<Vec<(u32, f32)>>> {
    let mut out = vec![Vec::new(); n];
    let mut sets = 0;
    for set in 0..2u32 {
        let (Some(ja), Some(wa)) = (prim.get(&Semantic::Joints(set)), prim.get(&Semantic::Weights(set))) else {
            continue;
        };
        sets += 1;
        let jl = format!("{what} JOINTS_{set}");
        let wl = format!("{what} WEIGHTS_{set}");
        if !matches!(ja.data_type(), DataType::U8 | DataType::U16) || ja.normalized() {
            return Err(ctx.err(format!("{jl}: joints must be unsigned byte or short, not normalised")));
        }
        if !matches!(wa.data_type(), DataType::F32 | DataType::U8 | DataType::U16) || (wa.data_type() != DataType::F32 && !wa.normalized()) {
            return Err(ctx.err(format!("{wl}: weights must be float, or normalised unsigned byte or short")));
        }
        let joints = ctx.read_as(&ja, Dimensions::Vec4, &jl)?;
        let weights = ctx.read_as(&wa, Dimensions::Vec4, &wl)?;
        if joints.len() != 4 * n || weights.len() != 4 * n {
            return Err(ctx.err(format!("{what}: JOINTS_{set}/WEIGHTS_{set} do not have one element per vertex ({n})")));
        }
        for v in 0..n {
            for c in 0..4 {
                let w = weights[4 * v + c];
                if !w.is_finite() || w < 0.0 {
                    return Err(ctx.err(format!("{wl}[{v}][{c}] = {w} is not a finite non-negative weight")));
                }
                if w == 0.0 {
                    continue;
                }
                let j = joints[4 * v + c] as usize;
                if j >= num_joints {
                    return Err(ctx.err(format!("{jl}[{v}][{c}] = {j}, but the skin has {num_joints} joints")));
                }
                out[v].push((j as u32, w as f32));
            }
        }
    }
    if sets == 0 {
        return Err(ctx.err(format!("{what} belongs to a skinned node but has no JOINTS_0/WEIGHTS_0")));
    }
    for (v, infl) in out.iter().enumerate() {
        let sum: f32 = infl.iter().map(|p| p.1).sum();
        if sum <= 0.0 {
            return Err(ctx.err(format!("{what} WEIGHTS: vertex {v} has weights summing to zero")));
        }
    }
    Ok(out)
}

/// Concatenates parts, offsetting faces.
fn merge(parts: Vec<Part>) -> (Mesh, Option<Vec<Vec<(u32, f32)>>>) {
    let all_normals = parts.iter().all(|p| p.normals.is_some());
    let all_uvs = !parts.is_empty() && parts.iter().all(|p| p.uvs.is_some());
    let skinned = !parts.is_empty() && parts.iter().all(|p| p.influences.is_some());
    let mut mesh = Mesh::default();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    let mut influences = Vec::new();
    for part in parts {
        let base = mesh.positions.len() as u32;
        mesh.faces.extend(part.faces.iter().map(|f| f.map(|i| i + base)));
        mesh.positions.extend(part.positions);
        if let Some(n) = part.normals {
            normals.extend(n);
        }
        if let Some(u) = part.uvs {
            uvs.extend(u);
        }
        if let Some(i) = part.influences {
            influences.extend(i);
        }
    }
    mesh.normals = if all_normals { normals } else { compute_normals(&mesh.positions, &mesh.faces) };
    mesh.uvs = all_uvs.then_some(uvs);
    (mesh, skinned.then_some(influences))
}

/// Applies an affine transform to positions and (inverse-transpose) normals.
fn bake(mesh: &mut Mesh, m: DMat4) {
    let m32 = m.as_mat4();
    let normal_m = Mat3::from_mat4(m32).inverse().transpose();
    for p in &mut mesh.positions {
        *p = m32.transform_point3(*p);
    }
    for n in &mut mesh.normals {
        let t = normal_m * *n;
        *n = if t.length_squared() > 0.0 { t.normalize() } else { Vec3::Y };
    }
}

fn skinned_mesh(ctx: &Ctx, skin: &gltf::Skin, joints: &[JointNode], rest_world: &[DMat4]) -> Result<(Mesh, Option<Weights>, Vec<DMat4>)> {
    let nj = joints.len();
    let ibm: Vec<DMat4> = match skin.inverse_bind_matrices() {
        Some(acc) => {
            let label = format!("skins[{}].inverseBindMatrices", skin.index());
            let v = ctx.read_as(&acc, Dimensions::Mat4, &label)?;
            if v.len() != 16 * nj {
                return Err(ctx.err(format!("{label}: {} matrices for {nj} joints", v.len() / 16)));
            }
            let m: Vec<DMat4> = v.chunks_exact(16).map(DMat4::from_cols_slice).collect();
            if let Some(i) = m.iter().position(|m| !m.is_finite()) {
                return Err(ctx.err(format!("{label}[{i}] is not finite")));
            }
            m
        }
        None => vec![DMat4::IDENTITY; nj],
    };
    let mut parts = Vec::new();
    for node in ctx.doc.nodes().filter(|n| n.skin().is_some_and(|s| s.index() == skin.index())) {
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                parts.push(read_primitive(ctx, &mesh, &prim, Some(nj))?);
            }
        }
    }
    if parts.is_empty() {
        return Err(ctx.err(format!("skins[{}] is used by no mesh node", skin.index())));
    }
    let (mut mesh, influences) = merge(parts);
    // Joint in skeleton order j has skin slot joints[j].slot.
    let first = joints.iter().find(|j| j.slot == 0).expect("slot 0 exists");
    let bind = rest_world[first.node] * ibm[0];
    let det = bind.determinant();
    if !(det.is_finite() && det.abs() > 1e-12) {
        return Err(ctx.err(format!("skins[{}]: joint 0's world·inverse-bind matrix is singular", skin.index())));
    }
    bake(&mut mesh, bind);
    let bind_inv = bind.inverse();
    let inverse_bind: Vec<DMat4> = joints.iter().map(|j| ibm[j.slot] * bind_inv).collect();
    let mut skel_of_slot = vec![0u32; nj];
    for (j, jn) in joints.iter().enumerate() {
        skel_of_slot[jn.slot] = j as u32;
    }
    let weights = influences.map(|infl| pack_weights(infl, &skel_of_slot, nj)).transpose()?;
    Ok((mesh, weights, inverse_bind))
}

/// Fixed-K weights from per-vertex influence lists (slots mapped to skeleton joints):
/// duplicates of a joint summed, sorted by decreasing weight, the largest 8 kept, normalised.
pub(crate) fn pack_weights(mut infl: Vec<Vec<(u32, f32)>>, skel_of_slot: &[u32], nj: usize) -> Result<Weights> {
    for list in &mut infl {
        for p in list.iter_mut() {
            p.0 = skel_of_slot[p.0 as usize];
        }
        list.sort_by_key(|p| p.0);
        list.dedup_by(|b, a| {
            if a.0 == b.0 {
                a.1 += b.1;
                true
            } else {
                false
            }
        });
        list.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        list.truncate(MAX_INFLUENCES);
    }
    let k = infl.iter().map(|l| l.len()).max().unwrap_or(1).max(1);
    let n = infl.len();
    let mut indices = vec![0u32; n * k];
    let mut values = vec![0f32; n * k];
    for (v, list) in infl.iter().enumerate() {
        let sum: f32 = list.iter().map(|p| p.1).sum();
        for (s, &(j, w)) in list.iter().enumerate() {
            indices[v * k + s] = j;
            values[v * k + s] = w / sum;
        }
    }
    Weights::new(k, indices, values, nj)
}

fn static_mesh(ctx: &Ctx, world: &[DMat4]) -> Result<Mesh> {
    let mut meshes = Vec::new();
    for node in ctx.doc.nodes() {
        if let Some(mesh) = node.mesh() {
            let mut parts = Vec::new();
            for prim in mesh.primitives() {
                parts.push(read_primitive(ctx, &mesh, &prim, None)?);
            }
            let (mut m, _) = merge(parts);
            bake(&mut m, world[node.index()]);
            meshes.push(Part { positions: m.positions, normals: Some(m.normals), uvs: m.uvs, faces: m.faces, influences: None });
        }
    }
    Ok(merge(meshes).0)
}

/// One channel's keys: times, and values `[keys · width]` (CUBICSPLINE: `[keys · 3 · width]`,
/// in-tangent, value, out-tangent).
struct Track {
    times: Vec<f64>,
    values: Vec<f64>,
    width: usize,
    interpolation: Interpolation,
}

impl Track {
    /// Value at time `t`, clamped to the first and last keys.
    fn sample(&self, t: f64, out: &mut [f64]) {
        let w = self.width;
        let cubic = self.interpolation == Interpolation::CubicSpline;
        let value = |k: usize, c: usize| if cubic { self.values[(3 * k + 1) * w + c] } else { self.values[k * w + c] };
        let last = self.times.len() - 1;
        if t <= self.times[0] || last == 0 {
            (0..w).for_each(|c| out[c] = value(0, c));
            return;
        }
        if t >= self.times[last] {
            (0..w).for_each(|c| out[c] = value(last, c));
            return;
        }
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let dt = t1 - t0;
        let u = (t - t0) / dt;
        match self.interpolation {
            Interpolation::Step => (0..w).for_each(|c| out[c] = value(k, c)),
            Interpolation::Linear => {
                if w == 4 {
                    let q0 = DQuat::from_xyzw(value(k, 0), value(k, 1), value(k, 2), value(k, 3));
                    let q1 = DQuat::from_xyzw(value(k + 1, 0), value(k + 1, 1), value(k + 1, 2), value(k + 1, 3));
                    let q = q0.normalize().slerp(q1.normalize(), u);
                    out[..4].copy_from_slice(&q.to_array());
                } else {
                    (0..w).for_each(|c| out[c] = value(k, c) * (1.0 - u) + value(k + 1, c) * u);
                }
            }
            Interpolation::CubicSpline => {
                let (u2, u3) = (u * u, u * u * u);
                for c in 0..w {
                    let p0 = value(k, c);
                    let m0 = self.values[(3 * k + 2) * w + c] * dt; // out-tangent of k
                    let p1 = value(k + 1, c);
                    let m1 = self.values[(3 * (k + 1)) * w + c] * dt; // in-tangent of k+1
                    out[c] = (2.0 * u3 - 3.0 * u2 + 1.0) * p0 + (u3 - 2.0 * u2 + u) * m0 + (-2.0 * u3 + 3.0 * u2) * p1 + (u3 - u2) * m1;
                }
            }
        }
    }
}

/// Samples one animation on the skeleton, or `None` when it moves no node the skeleton uses.
fn sample_animation(
    ctx: &Ctx,
    anim: &gltf::Animation,
    rest: &[DMat4],
    joints: &[JointNode],
    skeleton: &Skeleton,
) -> Result<Option<Motion>> {
    // Per node: translation, rotation, scale tracks.
    let mut tracks: HashMap<usize, [Option<Track>; 3]> = HashMap::new();
    for ch in anim.channels() {
        let what = format!("animations[{}].channels[{}]", anim.index(), ch.index());
        let slot = match ch.target().property() {
            Property::Translation => 0,
            Property::Rotation => 1,
            Property::Scale => 2,
            Property::MorphTargetWeights => continue,
        };
        let width = if slot == 1 { 4 } else { 3 };
        let sampler = ch.sampler();
        let times = ctx.read_as(&sampler.input(), Dimensions::Scalar, &format!("{what} input"))?;
        let dims = if width == 4 { Dimensions::Vec4 } else { Dimensions::Vec3 };
        let values = ctx.read_as(&sampler.output(), dims, &format!("{what} output"))?;
        let interpolation = sampler.interpolation();
        if times.is_empty() {
            return Err(ctx.err(format!("{what}: the sampler has no keys")));
        }
        if let Some(i) = times.windows(2).position(|w| !(w[1] > w[0])) {
            return Err(ctx.err(format!("{what}: key times must increase (input[{}] = {} after {})", i + 1, times[i + 1], times[i])));
        }
        if times.iter().chain(&values).any(|x| !x.is_finite()) {
            return Err(ctx.err(format!("{what}: key times or values are not finite")));
        }
        let per_key = if interpolation == Interpolation::CubicSpline { 3 * width } else { width };
        if values.len() != times.len() * per_key {
            return Err(ctx.err(format!("{what}: {} output values for {} keys ({interpolation:?} needs {per_key} per key)", values.len(), times.len())));
        }
        tracks.entry(ch.target().node().index()).or_insert([None, None, None])[slot] = Some(Track { times, values, width, interpolation });
    }
    let used: std::collections::HashSet<usize> = joints.iter().flat_map(|j| j.folded.iter().copied()).collect();
    tracks.retain(|n, _| used.contains(n));
    if tracks.is_empty() {
        return Ok(None);
    }
    let all_times: Vec<&Vec<f64>> = tracks.values().flat_map(|t| t.iter().flatten().map(|t| &t.times)).collect();
    let t0 = all_times.iter().map(|t| t[0]).fold(f64::INFINITY, f64::min);
    let t1 = all_times.iter().map(|t| *t.last().unwrap()).fold(f64::NEG_INFINITY, f64::max);
    let mut deltas: Vec<f64> = all_times.iter().flat_map(|t| t.windows(2).map(|w| w[1] - w[0])).filter(|d| *d > 1e-9).collect();
    let fps = if deltas.is_empty() {
        30.0
    } else {
        deltas.sort_by(f64::total_cmp);
        let raw = 1.0 / deltas[deltas.len() / 2];
        if (raw - raw.round()).abs() < 1e-3 * raw { raw.round() } else { raw }
    };
    let frames_f = ((t1 - t0) * fps).round() + 1.0;
    let nj = joints.len();
    if !(frames_f.is_finite() && frames_f * nj as f64 <= MAX_FRAME_VALUES as f64 / 16.0) {
        return Err(ctx.err(format!("animations[{}]: {frames_f} frames at {fps} fps is too long to sample", anim.index())));
    }
    let frames = frames_f as usize;
    let mut local = Vec::with_capacity(frames * nj);
    let mut node_local: HashMap<usize, DMat4> = HashMap::new();
    let mut buf = [0.0f64; 4];
    for f in 0..frames {
        let t = t0 + f as f64 / fps;
        for (&n, trk) in &tracks {
            let (mut s, mut r, mut tr) = rest[n].to_scale_rotation_translation();
            if let Some(k) = &trk[0] {
                k.sample(t, &mut buf);
                tr = DVec3::new(buf[0], buf[1], buf[2]);
            }
            if let Some(k) = &trk[1] {
                k.sample(t, &mut buf);
                r = DQuat::from_array(buf);
            }
            if let Some(k) = &trk[2] {
                k.sample(t, &mut buf);
                s = DVec3::new(buf[0], buf[1], buf[2]);
            }
            node_local.insert(n, trs(tr, r, s));
        }
        for j in joints {
            let m = j.folded.iter().rev().fold(DMat4::IDENTITY, |acc, n| acc * *node_local.get(n).unwrap_or(&rest[*n]));
            local.push(m);
        }
    }
    Ok(Some(Motion { skeleton: skeleton.clone(), fps, local }))
}
