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
use crate::character::{Character, Mesh};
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

/// POSITION, NORMAL, TEXCOORD_0 (V flipped back to glTF's top-left origin) and indices.
fn mesh_attributes(bin: &mut Bin, mesh: &Mesh) -> Result<(serde_json::Map<String, Value>, usize)> {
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
    let mut attrs = serde_json::Map::new();
    attrs.insert("POSITION".into(), json!(bin.floats(&vec3s(&mesh.positions), "VEC3", 3, Some(ARRAY_BUFFER), true)));
    if mesh.normals.len() == n {
        // glTF requires unit normals; renormalise in f32 and replace degenerate ones.
        let normals: Vec<Vec3> = mesh.normals.iter().map(|v| if v.is_finite() && v.length_squared() > 1e-12 { v.normalize() } else { Vec3::Y }).collect();
        attrs.insert("NORMAL".into(), json!(bin.floats(&vec3s(&normals), "VEC3", 3, Some(ARRAY_BUFFER), false)));
    }
    if let Some(uvs) = mesh.uvs.as_ref().filter(|u| u.len() == n) {
        let flat: Vec<f32> = uvs.iter().flat_map(|t| [t.x, 1.0 - t.y]).collect();
        if flat.iter().all(|x| x.is_finite()) {
            attrs.insert("TEXCOORD_0".into(), json!(bin.floats(&flat, "VEC2", 2, Some(ARRAY_BUFFER), false)));
        }
    }
    let idx: Vec<u8> = mesh.faces.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
    let indices = bin.accessor(&idx, UNSIGNED_INT, "SCALAR", mesh.faces.len() * 3, Some(ELEMENT_ARRAY_BUFFER), None);
    Ok((attrs, indices))
}

/// JOINTS_s/WEIGHTS_s for `ceil(k/4)` sets, weights renormalised so their f32 sum is 1.
fn weight_attributes(bin: &mut Bin, w: &Weights, n: usize, num_joints: usize, attrs: &mut serde_json::Map<String, Value>) -> Result<()> {
    w.validate(num_joints)?;
    if w.num_vertices() != n {
        return Err(Error::invalid("weights", format!("{} vertices of weights for a mesh of {n}", w.num_vertices())));
    }
    if num_joints > u16::MAX as usize {
        return Err(Error::invalid("skeleton", format!("{num_joints} joints: glTF joint indices are written as unsigned short")));
    }
    let sets = w.k.div_ceil(4);
    let mut joints = vec![vec![0u16; n * 4]; sets];
    let mut values = vec![vec![0f32; n * 4]; sets];
    for v in 0..n {
        let (ji, wv) = w.vertex(v);
        let sum: f32 = wv.iter().sum();
        if !(sum > 0.0) {
            return Err(Error::invalid(format!("weights[{v}]"), "weights sum to zero"));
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
    let mut bin = Bin::default();
    let (mut attrs, indices) = mesh_attributes(&mut bin, &character.mesh)?;
    let weights = weights.or(character.weights.as_ref());
    let skinned = weights.is_some() && nj > 0;
    if let (Some(w), true) = (weights, skinned) {
        weight_attributes(&mut bin, w, character.mesh.positions.len(), nj, &mut attrs)?;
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
    let mut mesh_node = json!({"name": character.name, "mesh": 0});
    let mut root = json!({});
    if skinned {
        mesh_node["skin"] = json!(0);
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
    nodes.push(mesh_node);
    let mut scene_nodes: Vec<usize> = (0..nj).filter(|&j| skel.parents[j].is_none()).collect();
    scene_nodes.push(nj);
    if let Some(m) = animation {
        root["animations"] = json!([skeletal_animation(&mut bin, m, character, &rest_trs)?]);
    }
    root["asset"] = json!({"version": "2.0", "generator": "dermis"});
    root["scene"] = json!(0);
    root["scenes"] = json!([{"nodes": scene_nodes}]);
    root["nodes"] = json!(nodes);
    root["meshes"] = json!([{"name": character.name, "primitives": [{"attributes": attrs, "indices": indices, "mode": 4}]}]);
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

/// Writes a baked vertex animation as GLB: `mesh` is the base (its faces, normals, UVs), each
/// of the `F` frames in `frames` (`[F·n]` frame-major positions) becomes a morph target of
/// offsets from `mesh.positions`, and a weights animation shows target `f` alone at time
/// `f / fps` (LINEAR in between). Meant for short clips: refused above [`MAX_MORPH_BYTES`].
pub fn write_glb_morph(path: impl AsRef<Path>, mesh: &Mesh, frames: &[Vec3], fps: f64) -> Result<()> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::invalid("fps", format!("{fps} is not a positive frame rate")));
    }
    let n = mesh.positions.len().max(1);
    let times: Vec<f64> = (0..frames.len() / n).map(|f| f as f64 / fps).collect();
    write_glb_morph_at(path, mesh, frames, &times)
}

/// [`write_glb_morph`] with each frame's own time in seconds (`times[F]`, strictly
/// increasing: e.g. [`crate::job::Animated::times`] of a clip keyed unevenly).
pub fn write_glb_morph_at(path: impl AsRef<Path>, mesh: &Mesh, frames: &[Vec3], times: &[f64]) -> Result<()> {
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
    let mut bin = Bin::default();
    let (attrs, indices) = mesh_attributes(&mut bin, mesh)?;
    let mut targets = Vec::with_capacity(num_frames);
    for f in 0..num_frames {
        let deltas: Vec<Vec3> = frames[f * n..(f + 1) * n].iter().zip(&mesh.positions).map(|(p, b)| *p - *b).collect();
        targets.push(json!({"POSITION": bin.floats(&vec3s(&deltas), "VEC3", 3, Some(ARRAY_BUFFER), true)}));
    }
    let input = bin.floats(&times, "SCALAR", 1, None, true);
    let mut weights = vec![0f32; num_frames * num_frames];
    for f in 0..num_frames {
        weights[f * num_frames + f] = 1.0;
    }
    let output = bin.floats(&weights, "SCALAR", 1, None, false);
    let root = json!({
        "asset": {"version": "2.0", "generator": "dermis"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "baked", "mesh": 0}],
        "meshes": [{
            "name": "baked",
            "primitives": [{"attributes": attrs, "indices": indices, "mode": 4, "targets": targets}],
            "weights": vec![0.0f32; num_frames],
        }],
        "animations": [{
            "name": "baked",
            "samplers": [{"input": input, "output": output, "interpolation": "LINEAR"}],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
        }],
    });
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
