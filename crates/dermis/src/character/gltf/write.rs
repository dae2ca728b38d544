//! glTF 2.0 binary (GLB) writers: a skinned character with an optional skeletal animation
//! ([`write_glb`]), and a baked vertex animation as morph targets ([`write_glb_morph`]).
//!
//! Layout of a skinned file: nodes `0..J` are the skeleton's joints (same order and names,
//! local TRS from `rest_local`), node `J` is the mesh node at the scene root (glTF ignores a
//! skinned mesh node's own transform). The skin lists nodes `0..J` with the character's
//! inverse bind matrices. Weights with `k ≤ 4` go to JOINTS_0/WEIGHTS_0, `k ≤ 8` add
//! JOINTS_1/WEIGHTS_1 (unsigned short joints, float weights renormalised to sum 1 in f32).
//! The animation has one LINEAR channel per joint and property whose value changes or differs
//! from the rest pose, keyed at the motion's frame times ([`Motion::time`]: its own keys, or
//! `f / fps`).
//!
//! glTF skinning is linear blend skinning; results of other methods (dual quaternions, ...)
//! are exported baked: [`write_glb_morph`] stores each frame as a morph target (offsets from
//! the base mesh) and animates the target weights, which suits short clips; long ones go to
//! an MDD point cache ([`crate::character::export::write_mdd`]).

use std::path::Path;

use glam::{DMat4, DQuat, DVec3, Vec3};
use serde_json::{json, Value};

use crate::character::export::write_atomic;
use crate::character::{AlphaMode, Character, Mesh, Part, PartKind, Sampler, Shading, TextureSlot};
use crate::error::{Error, Result};
use crate::motion::Motion;
use crate::mesh::Weights;

const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// The most bytes of morph-target data [`write_glb_morph`] writes (use MDD beyond that).
pub const MAX_MORPH_BYTES: usize = 1 << 30;

/// The binary chunk being assembled, with its buffer views and accessors.
#[derive(Default)]
struct Bin {
    data: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    /// Appends `bytes` as a new buffer view (4-byte aligned) and an accessor over it.
    fn accessor(&mut self, bytes: &[u8], component: u32, ty: &str, count: usize, target: Option<u32>, minmax: Option<(Vec<f32>, Vec<f32>)>) -> usize {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        let mut view = json!({"buffer": 0, "byteOffset": self.data.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.data.extend_from_slice(bytes);
        self.views.push(view);
        let mut acc = json!({"bufferView": self.views.len() - 1, "componentType": component, "count": count, "type": ty});
        if let Some((lo, hi)) = minmax {
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    /// Appends `bytes` as a buffer view with no accessor (an embedded image).
    fn view(&mut self, bytes: &[u8]) -> usize {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        self.views.push(json!({"buffer": 0, "byteOffset": self.data.len(), "byteLength": bytes.len()}));
        self.data.extend_from_slice(bytes);
        self.views.len() - 1
    }

    fn floats(&mut self, values: &[f32], ty: &str, width: usize, target: Option<u32>, minmax: bool) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mm = minmax.then(|| {
            let mut lo = vec![f32::INFINITY; width];
            let mut hi = vec![f32::NEG_INFINITY; width];
            for chunk in values.chunks_exact(width) {
                for c in 0..width {
                    lo[c] = lo[c].min(chunk[c]);
                    hi[c] = hi[c].max(chunk[c]);
                }
            }
            (lo, hi)
        });
        self.accessor(&bytes, FLOAT, ty, values.len() / width, target, mm)
    }
}

fn vec3s(v: &[Vec3]) -> Vec<f32> {
    v.iter().flat_map(|p| p.to_array()).collect()
}

/// Checks the mesh the primitives are cut from: at least one triangle, finite positions,
/// faces inside the vertices.
fn check_mesh(mesh: &Mesh) -> Result<()> {
    if mesh.positions.is_empty() || mesh.faces.is_empty() {
        return Err(Error::invalid("mesh", "a glTF mesh needs at least one triangle"));
    }
    if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid(format!("mesh.positions[{i}]"), "is not finite"));
    }
    let n = mesh.positions.len();
    for (f, face) in mesh.faces.iter().enumerate() {
        if let Some(c) = face.iter().position(|&i| i as usize >= n) {
            return Err(Error::invalid(format!("mesh.faces[{f}, {c}]"), format!("vertex {} does not exist ({n} vertices)", face[c])));
        }
    }
    Ok(())
}

/// The parts to write: the character's own, or one covering the mesh.
fn parts_of(character: &Character) -> Result<Vec<Part>> {
    if character.parts.is_empty() {
        return Ok(vec![Part::whole(&character.name, &character.mesh)]);
    }
    character.validate_parts()?;
    Ok(character.parts.clone())
}

/// POSITION, NORMAL, TEXCOORD_0 (V flipped back to glTF's top-left origin), COLOR_0 and
/// indices of one part: the vertices `part.vertices`, its faces rebased onto them.
fn primitive_attributes(bin: &mut Bin, mesh: &Mesh, part: &Part) -> (serde_json::Map<String, Value>, usize) {
    let vr = part.vertices.clone();
    let n = vr.len();
    let mut attrs = serde_json::Map::new();
    attrs.insert("POSITION".into(), json!(bin.floats(&vec3s(&mesh.positions[vr.clone()]), "VEC3", 3, Some(ARRAY_BUFFER), true)));
    if mesh.normals.len() == mesh.positions.len() {
        // glTF requires unit normals; renormalise in f32 and replace degenerate ones.
        let normals: Vec<Vec3> = mesh.normals[vr.clone()].iter().map(|v| if v.is_finite() && v.length_squared() > 1e-12 { v.normalize() } else { Vec3::Y }).collect();
        attrs.insert("NORMAL".into(), json!(bin.floats(&vec3s(&normals), "VEC3", 3, Some(ARRAY_BUFFER), false)));
    }
    if let Some(uvs) = mesh.uvs.as_ref().filter(|u| u.len() == mesh.positions.len()) {
        let flat: Vec<f32> = uvs[vr.clone()].iter().flat_map(|t| [t.x, 1.0 - t.y]).collect();
        if flat.iter().all(|x| x.is_finite()) {
            attrs.insert("TEXCOORD_0".into(), json!(bin.floats(&flat, "VEC2", 2, Some(ARRAY_BUFFER), false)));
        }
    }
    if let Some(colors) = mesh.colors.as_ref().filter(|c| c.len() == mesh.positions.len()) {
        let flat: Vec<f32> = colors[vr.clone()].iter().flat_map(|c| c.clamp(glam::Vec4::ZERO, glam::Vec4::ONE).to_array()).collect();
        if flat.iter().all(|x| x.is_finite()) {
            attrs.insert("COLOR_0".into(), json!(bin.floats(&flat, "VEC4", 4, Some(ARRAY_BUFFER), false)));
        }
    }
    let base = vr.start as u32;
    let idx: Vec<u8> = mesh.faces[part.faces.clone()].iter().flatten().flat_map(|i| (i - base).to_le_bytes()).collect();
    let indices = bin.accessor(&idx, UNSIGNED_INT, "SCALAR", part.faces.len() * 3, Some(ELEMENT_ARRAY_BUFFER), None);
    debug_assert!(n > 0 || part.faces.is_empty());
    (attrs, indices)
}

/// The primitive JSON of a part: attributes, indices, material.
fn primitive(attrs: serde_json::Map<String, Value>, indices: usize, part: &Part) -> Value {
    let mut p = json!({"attributes": attrs, "indices": indices, "mode": 4});
    if let Some(m) = part.material {
        p["material"] = json!(m);
    }
    p
}

/// Materials, textures, samplers and images (embedded in the binary chunk) as glTF JSON,
/// added to `root`. Texture slots read TEXCOORD_0, the one UV set written.
fn write_shading(bin: &mut Bin, shading: &Shading, root: &mut Value) -> Result<()> {
    shading.validate()?;
    if shading.materials.is_empty() {
        return Ok(());
    }
    let images: Vec<Value> = shading.images.iter().map(|im| json!({"name": im.name, "mimeType": im.mime_type, "bufferView": bin.view(&im.bytes)})).collect();
    let mut samplers: Vec<Sampler> = Vec::new();
    let mut textures = Vec::new();
    for t in &shading.textures {
        let s = samplers.iter().position(|x| *x == t.sampler).unwrap_or_else(|| {
            samplers.push(t.sampler);
            samplers.len() - 1
        });
        let mut tex = json!({"source": t.image, "sampler": s});
        if !t.name.is_empty() {
            tex["name"] = json!(t.name);
        }
        textures.push(tex);
    }
    let samplers: Vec<Value> = samplers
        .iter()
        .map(|s| {
            let mut v = json!({"wrapS": s.wrap_s, "wrapT": s.wrap_t});
            if let Some(f) = s.mag_filter {
                v["magFilter"] = json!(f);
            }
            if let Some(f) = s.min_filter {
                v["minFilter"] = json!(f);
            }
            v
        })
        .collect();
    let slot = |s: &TextureSlot| json!({"index": s.texture, "texCoord": 0});
    let mut unlit = false;
    let materials: Vec<Value> = shading
        .materials
        .iter()
        .map(|m| {
            let mut pbr = json!({"baseColorFactor": m.base_color, "metallicFactor": m.metallic, "roughnessFactor": m.roughness});
            if let Some(t) = &m.base_color_texture {
                pbr["baseColorTexture"] = slot(t);
            }
            if let Some(t) = &m.metallic_roughness_texture {
                pbr["metallicRoughnessTexture"] = slot(t);
            }
            let mut v = json!({"name": m.name, "pbrMetallicRoughness": pbr, "doubleSided": m.double_sided});
            if m.emissive != [0.0; 3] {
                v["emissiveFactor"] = json!(m.emissive);
            }
            if let Some(t) = &m.normal_texture {
                v["normalTexture"] = json!({"index": t.texture, "texCoord": 0, "scale": t.strength});
            }
            if let Some(t) = &m.occlusion_texture {
                v["occlusionTexture"] = json!({"index": t.texture, "texCoord": 0, "strength": t.strength});
            }
            if let Some(t) = &m.emissive_texture {
                v["emissiveTexture"] = slot(t);
            }
            match m.alpha_mode {
                AlphaMode::Opaque => {}
                AlphaMode::Mask => {
                    v["alphaMode"] = json!("MASK");
                    v["alphaCutoff"] = json!(m.alpha_cutoff);
                }
                AlphaMode::Blend => v["alphaMode"] = json!("BLEND"),
            }
            if m.unlit {
                v["extensions"] = json!({"KHR_materials_unlit": {}});
                unlit = true;
            }
            v
        })
        .collect();
    root["materials"] = json!(materials);
    if !textures.is_empty() {
        root["textures"] = json!(textures);
        root["samplers"] = json!(samplers);
    }
    if !images.is_empty() {
        root["images"] = json!(images);
    }
    if unlit {
        root["extensionsUsed"] = json!(["KHR_materials_unlit"]);
    }
    Ok(())
}

/// JOINTS_s/WEIGHTS_s for `ceil(k/4)` sets, weights renormalised so their f32 sum is 1.
/// `vertices` is the part's range of the mesh; `w` was checked against the mesh and skeleton.
fn weight_attributes(bin: &mut Bin, w: &Weights, vertices: std::ops::Range<usize>, attrs: &mut serde_json::Map<String, Value>) -> Result<()> {
    let n = vertices.len();
    let sets = w.k.div_ceil(4);
    let mut joints = vec![vec![0u16; n * 4]; sets];
    let mut values = vec![vec![0f32; n * 4]; sets];
    for (v, mesh_vertex) in vertices.enumerate() {
        let (ji, wv) = w.vertex(mesh_vertex);
        let sum: f32 = wv.iter().sum();
        if !(sum > 0.0) {
            return Err(Error::invalid(format!("weights[{mesh_vertex}]"), "weights sum to zero"));
        }
        let mut slots: Vec<(u16, f32)> = ji.iter().zip(wv).filter(|p| *p.1 > 0.0).map(|(&j, &x)| (j as u16, x / sum)).collect();
        slots.sort_by(|a, b| b.1.total_cmp(&a.1));
        // Put the f32 rounding error on the largest weight so the written sum is 1.
        let rest: f32 = slots[1..].iter().map(|p| p.1).sum();
        slots[0].1 = 1.0 - rest;
        for (s, (j, x)) in slots.into_iter().enumerate() {
            joints[s / 4][v * 4 + s % 4] = j;
            values[s / 4][v * 4 + s % 4] = x;
        }
    }
    for s in 0..sets {
        let jb: Vec<u8> = joints[s].iter().flat_map(|j| j.to_le_bytes()).collect();
        attrs.insert(format!("JOINTS_{s}"), json!(bin.accessor(&jb, UNSIGNED_SHORT, "VEC4", n, Some(ARRAY_BUFFER), None)));
        attrs.insert(format!("WEIGHTS_{s}"), json!(bin.floats(&values[s], "VEC4", 4, Some(ARRAY_BUFFER), false)));
    }
    Ok(())
}

/// Scale, rotation, translation of a rigid-or-scaled transform; errors on shear or a
/// projective row, which glTF's TRS cannot hold.
fn decompose(m: &DMat4, what: &str) -> Result<(DVec3, DQuat, DVec3)> {
    let (s, r, t) = m.to_scale_rotation_translation();
    let back = DMat4::from_scale_rotation_translation(s, r, t);
    let scale = m.abs().to_cols_array().iter().fold(1.0f64, |a, &b| a.max(b));
    if !back.abs_diff_eq(*m, 1e-6 * scale) || !s.is_finite() || s.min_element() <= 0.0 {
        return Err(Error::invalid(what, "transform is not translation·rotation·positive scale (glTF cannot store shear or mirroring in TRS)"));
    }
    Ok((s, r.normalize(), t))
}

fn matrix_f32(m: &DMat4) -> Vec<f32> {
    let mut a = m.as_mat4().to_cols_array();
    // Inverse bind matrices must be affine: clear the round-off in the bottom row.
    a[3] = 0.0;
    a[7] = 0.0;
    a[11] = 0.0;
    a[15] = 1.0;
    a.to_vec()
}

/// Writes `character` as GLB: mesh, skeleton nodes, a skin with `weights` (or the character's
/// own authored weights; without either, no skin) and, when given, `animation` as a
/// skeletal animation. `animation.skeleton` must have the character's joints (same names, in
/// the same order).
pub fn write_glb(path: impl AsRef<Path>, character: &Character, weights: Option<&Weights>, animation: Option<&Motion>) -> Result<()> {
    let skel = &character.skeleton;
    let nj = skel.len();
    skel.validate()?;
    check_mesh(&character.mesh)?;
    let parts = parts_of(character)?;
    let weights = weights.or(character.weights.as_ref());
    let skinned = weights.is_some() && nj > 0;
    if let (Some(w), true) = (weights, skinned) {
        w.validate(nj)?;
        if w.num_vertices() != character.mesh.positions.len() {
            return Err(Error::invalid("weights", format!("{} vertices of weights for a mesh of {}", w.num_vertices(), character.mesh.positions.len())));
        }
        if nj > u16::MAX as usize {
            return Err(Error::invalid("skeleton", format!("{nj} joints: glTF joint indices are written as unsigned short")));
        }
    }
    let mut bin = Bin::default();
    // Skinned and rigid parts share the skinned mesh; static parts (and everything, without
    // a skin) go to a mesh node of their own that no joint moves.
    let (mut moving, mut still) = (Vec::new(), Vec::new());
    for part in parts.iter().filter(|p| !p.faces.is_empty()) {
        let (mut attrs, indices) = primitive_attributes(&mut bin, &character.mesh, part);
        match (weights, skinned && part.kind != PartKind::Static) {
            (Some(w), true) => {
                weight_attributes(&mut bin, w, part.vertices.clone(), &mut attrs)?;
                moving.push(primitive(attrs, indices, part));
            }
            _ => still.push(primitive(attrs, indices, part)),
        }
    }
    let mut nodes = Vec::with_capacity(nj + 1);
    let mut rest_trs = Vec::with_capacity(nj);
    for j in 0..nj {
        let (s, r, t) = decompose(&skel.rest_local[j], &format!("skeleton.rest_local[{j}] ('{}')", skel.names[j]))?;
        rest_trs.push((s, r, t));
        let mut node = json!({
            "name": skel.names[j],
            "translation": t.as_vec3().to_array(),
            "rotation": r.as_quat().normalize().to_array(),
            "scale": s.as_vec3().to_array(),
        });
        let children: Vec<usize> = (0..nj).filter(|&c| skel.parents[c] == Some(j)).collect();
        if !children.is_empty() {
            node["children"] = json!(children);
        }
        nodes.push(node);
    }
    let mut root = json!({});
    let mut meshes = Vec::new();
    let mut scene_nodes: Vec<usize> = (0..nj).filter(|&j| skel.parents[j].is_none()).collect();
    if !moving.is_empty() {
        meshes.push(json!({"name": character.name, "primitives": moving}));
        nodes.push(json!({"name": character.name, "mesh": meshes.len() - 1, "skin": 0}));
        scene_nodes.push(nodes.len() - 1);
    }
    if !still.is_empty() {
        let name = if moving.is_empty() { character.name.clone() } else { format!("{} (static)", character.name) };
        meshes.push(json!({"name": name, "primitives": still}));
        nodes.push(json!({"name": name, "mesh": meshes.len() - 1}));
        scene_nodes.push(nodes.len() - 1);
    }
    if !moving.is_empty() {
        if character.inverse_bind.len() != nj {
            return Err(Error::invalid("character.inverse_bind", format!("{} matrices for {nj} joints", character.inverse_bind.len())));
        }
        let ibm: Vec<f32> = character.inverse_bind.iter().flat_map(matrix_f32).collect();
        if ibm.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid("character.inverse_bind", "holds a non-finite value"));
        }
        let acc = bin.floats(&ibm, "MAT4", 16, None, false);
        let mut skin = json!({"joints": (0..nj).collect::<Vec<_>>(), "inverseBindMatrices": acc});
        if let Some(r) = (0..nj).find(|&j| skel.parents[j].is_none()) {
            if skel.parents.iter().filter(|p| p.is_none()).count() == 1 {
                skin["skeleton"] = json!(r);
            }
        }
        root["skins"] = json!([skin]);
    }
    write_shading(&mut bin, &character.shading, &mut root)?;
    if let Some(m) = animation {
        root["animations"] = json!([skeletal_animation(&mut bin, m, character, &rest_trs)?]);
    }
    root["asset"] = json!({"version": "2.0", "generator": "dermis"});
    root["scene"] = json!(0);
    root["scenes"] = json!([{"nodes": scene_nodes}]);
    root["nodes"] = json!(nodes);
    root["meshes"] = json!(meshes);
    finish(path.as_ref(), root, bin)
}

/// One channel per joint and property that moves (or differs from the node's rest value).
fn skeletal_animation(bin: &mut Bin, m: &Motion, character: &Character, rest: &[(DVec3, DQuat, DVec3)]) -> Result<Value> {
    let skel = &character.skeleton;
    let nj = skel.len();
    if m.skeleton.names != skel.names || m.skeleton.parents != skel.parents {
        return Err(Error::invalid("animation.skeleton", "must be the character's skeleton (same joints, names and parents, in order); retarget the motion first"));
    }
    if !(m.fps.is_finite() && m.fps > 0.0) {
        return Err(Error::invalid("animation.fps", format!("{} is not a positive frame rate", m.fps)));
    }
    let frames = m.num_frames();
    if frames == 0 || m.local.len() != frames * nj {
        return Err(Error::invalid("animation.local", format!("{} transforms do not form frames of {nj} joints", m.local.len())));
    }
    let times = key_times(m, "animation.times")?;
    let input = bin.floats(&times, "SCALAR", 1, None, true);
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    for j in 0..nj {
        let mut tr = Vec::with_capacity(frames * 3);
        let mut rot = Vec::with_capacity(frames * 4);
        let mut sc = Vec::with_capacity(frames * 3);
        let mut prev = rest[j].1;
        for f in 0..frames {
            let (s, mut r, t) = decompose(&m.local[f * nj + j], &format!("animation frame {f}, joint {j} ('{}')", skel.names[j]))?;
            // Keep consecutive quaternions on one hemisphere so LINEAR slerps the short way.
            if r.dot(prev) < 0.0 {
                r = -r;
            }
            prev = r;
            tr.extend(t.as_vec3().to_array());
            rot.extend(r.as_quat().normalize().to_array());
            sc.extend(s.as_vec3().to_array());
        }
        let (rs, rr, rt) = rest[j];
        let rest_vals: [(&str, Vec<f32>, &str, usize); 3] = [
            ("translation", rt.as_vec3().to_array().to_vec(), "VEC3", 3),
            ("rotation", rr.as_quat().normalize().to_array().to_vec(), "VEC4", 4),
            ("scale", rs.as_vec3().to_array().to_vec(), "VEC3", 3),
        ];
        for ((path, rest_v, ty, width), values) in rest_vals.into_iter().zip([tr, rot, sc]) {
            let constant = values.chunks_exact(width).all(|c| {
                c.iter().zip(&rest_v).all(|(a, b)| (a - b).abs() < 1e-7) || (width == 4 && c.iter().zip(&rest_v).all(|(a, b)| (a + b).abs() < 1e-7))
            });
            if constant {
                continue;
            }
            let output = bin.floats(&values, ty, width, None, false);
            samplers.push(json!({"input": input, "output": output, "interpolation": "LINEAR"}));
            channels.push(json!({"sampler": samplers.len() - 1, "target": {"node": j, "path": path}}));
        }
    }
    if channels.is_empty() {
        // A motion that holds the rest pose still needs one channel to be an animation.
        let (_, rr, _) = rest[0];
        let values: Vec<f32> = (0..frames).flat_map(|_| rr.as_quat().normalize().to_array()).collect();
        let output = bin.floats(&values, "VEC4", 4, None, false);
        samplers.push(json!({"input": input, "output": output, "interpolation": "LINEAR"}));
        channels.push(json!({"sampler": 0, "target": {"node": 0, "path": "rotation"}}));
    }
    Ok(json!({"name": "motion", "samplers": samplers, "channels": channels}))
}

/// The key times of a motion's frames ([`Motion::time`]) in f32, as glTF stores them: they
/// must stay strictly increasing once rounded.
fn key_times(m: &Motion, what: &str) -> Result<Vec<f32>> {
    let frames = m.num_frames();
    if let Some(t) = &m.times {
        if t.len() != frames {
            return Err(Error::invalid(what, format!("{} times for {frames} frames", t.len())));
        }
    }
    let times: Vec<f32> = (0..frames).map(|f| m.time(f) as f32).collect();
    frame_times_f32(&times, what)?;
    Ok(times)
}

fn frame_times_f32(times: &[f32], what: &str) -> Result<()> {
    if let Some(i) = times.iter().position(|t| !t.is_finite()) {
        return Err(Error::invalid(format!("{what}[{i}]"), "is not finite"));
    }
    if let Some(i) = times.windows(2).position(|w| !(w[1] > w[0])) {
        return Err(Error::invalid(format!("{what}[{}]", i + 1), format!("{} does not follow {} (in f32, as glTF stores times)", times[i + 1], times[i])));
    }
    Ok(())
}

/// Writes a baked vertex animation as GLB: `character.mesh` is the base (its faces, normals,
/// UVs; one primitive per part with the part's material), each of the `F` frames in `frames`
/// (`[F·n]` frame-major positions) becomes a morph target of offsets from the base
/// positions, and a weights animation shows target `f` alone at time `f / fps` (LINEAR in
/// between). Meant for short clips: refused above [`MAX_MORPH_BYTES`].
pub fn write_glb_morph(path: impl AsRef<Path>, character: &Character, frames: &[Vec3], fps: f64) -> Result<()> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::invalid("fps", format!("{fps} is not a positive frame rate")));
    }
    let n = character.mesh.positions.len().max(1);
    let times: Vec<f64> = (0..frames.len() / n).map(|f| f as f64 / fps).collect();
    write_glb_morph_at(path, character, frames, &times)
}

/// [`write_glb_morph`] with each frame's own time in seconds (`times[F]`, strictly
/// increasing: e.g. [`crate::job::Animated::times`] of a clip keyed unevenly).
pub fn write_glb_morph_at(path: impl AsRef<Path>, character: &Character, frames: &[Vec3], times: &[f64]) -> Result<()> {
    let mesh = &character.mesh;
    let n = mesh.positions.len();
    if n == 0 || !frames.len().is_multiple_of(n) || frames.is_empty() {
        return Err(Error::invalid("frames", format!("{} positions do not form frames of {n} vertices", frames.len())));
    }
    let num_frames = frames.len() / n;
    if times.len() != num_frames {
        return Err(Error::invalid("times", format!("{} times for {num_frames} frames", times.len())));
    }
    let times: Vec<f32> = times.iter().map(|&t| t as f32).collect();
    frame_times_f32(&times, "times")?;
    if frames.len().saturating_mul(12) > MAX_MORPH_BYTES {
        return Err(Error::invalid("frames", format!("{num_frames} frames of {n} vertices exceed the morph-target limit ({MAX_MORPH_BYTES} bytes); write an MDD point cache instead")));
    }
    if let Some(i) = frames.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid(format!("frames[{}, {}]", i / n, i % n), "is not finite"));
    }
    check_mesh(mesh)?;
    let parts = parts_of(character)?;
    let mut bin = Bin::default();
    let mut primitives = Vec::new();
    for part in parts.iter().filter(|p| !p.faces.is_empty()) {
        let (attrs, indices) = primitive_attributes(&mut bin, mesh, part);
        let mut targets = Vec::with_capacity(num_frames);
        for f in 0..num_frames {
            let frame = &frames[f * n..(f + 1) * n];
            let deltas: Vec<Vec3> = part.vertices.clone().map(|v| frame[v] - mesh.positions[v]).collect();
            targets.push(json!({"POSITION": bin.floats(&vec3s(&deltas), "VEC3", 3, Some(ARRAY_BUFFER), true)}));
        }
        let mut p = primitive(attrs, indices, part);
        p["targets"] = json!(targets);
        primitives.push(p);
    }
    let input = bin.floats(&times, "SCALAR", 1, None, true);
    let mut weights = vec![0f32; num_frames * num_frames];
    for f in 0..num_frames {
        weights[f * num_frames + f] = 1.0;
    }
    let output = bin.floats(&weights, "SCALAR", 1, None, false);
    let mut root = json!({
        "asset": {"version": "2.0", "generator": "dermis"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "baked", "mesh": 0}],
        "meshes": [{
            "name": "baked",
            "primitives": primitives,
            "weights": vec![0.0f32; num_frames],
        }],
        "animations": [{
            "name": "baked",
            "samplers": [{"input": input, "output": output, "interpolation": "LINEAR"}],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
        }],
    });
    write_shading(&mut bin, &character.shading, &mut root)?;
    finish(path.as_ref(), root, bin)
}

/// Adds the buffer and the views/accessors to the JSON and writes the GLB container.
fn finish(path: &Path, mut root: Value, mut bin: Bin) -> Result<()> {
    while !bin.data.len().is_multiple_of(4) {
        bin.data.push(0);
    }
    root["buffers"] = json!([{"byteLength": bin.data.len()}]);
    root["bufferViews"] = Value::Array(std::mem::take(&mut bin.views));
    root["accessors"] = Value::Array(std::mem::take(&mut bin.accessors));
    let mut json_bytes = serde_json::to_vec(&root).map_err(|e| Error::invalid("glTF JSON", e.to_string()))?;
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.data.len();
    if total > u32::MAX as usize {
        return Err(Error::invalid("glb", format!("{total} bytes exceed the GLB limit of 4 GiB")));
    }
    write_atomic(path, |w| {
        let io = |e| Error::io(path, e);
        w.write_all(b"glTF").map_err(io)?;
        w.write_all(&2u32.to_le_bytes()).map_err(io)?;
        w.write_all(&(total as u32).to_le_bytes()).map_err(io)?;
        w.write_all(&(json_bytes.len() as u32).to_le_bytes()).map_err(io)?;
        w.write_all(b"JSON").map_err(io)?;
        w.write_all(&json_bytes).map_err(io)?;
        w.write_all(&(bin.data.len() as u32).to_le_bytes()).map_err(io)?;
        w.write_all(b"BIN\0").map_err(io)?;
        w.write_all(&bin.data).map_err(io)?;
        Ok(())
    })
}
