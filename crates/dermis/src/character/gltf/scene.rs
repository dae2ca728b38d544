//! Nodes, skins and meshes: the node tree, the skin's skeleton, the merged mesh and its weights.

use std::collections::HashMap;

use glam::{DMat4, DQuat, DVec3, Mat3, Mat4, Vec2, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use gltf::{Document, Semantic};

use super::buffers::Ctx;
use crate::character::{compute_normals, Mesh};
use crate::error::{Error, Result};
use crate::skeleton::Skeleton;
use crate::mesh::{Weights, MAX_INFLUENCES};

/// Parent node of every node; errors on a node with two parents or a cycle.
pub(super) fn node_parents(doc: &Document, file: &str) -> Result<Vec<Option<usize>>> {
    let n = doc.nodes().len();
    let mut parents = vec![None; n];
    for node in doc.nodes() {
        for child in node.children() {
            let c = child.index();
            if c == node.index() {
                return Err(Error::parse_at(file, format!("/nodes/{c}/children"), format!("nodes[{c}] lists itself as a child (node cycle)")));
            }
            if let Some(p) = parents[c] {
                return Err(Error::parse_at(file, format!("/nodes/{}/children", node.index()), format!("nodes[{c}] is a child of both nodes[{p}] and nodes[{}]", node.index())));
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
                return Err(Error::parse_at(file, format!("/nodes/{start}"), format!("nodes[{start}] is its own ancestor (node cycle)")));
            }
            cur = parents[p];
        }
    }
    Ok(parents)
}

/// A node's local transform (matrix, or T·R·S).
pub(super) fn node_local(node: &gltf::Node) -> DMat4 {
    match node.transform() {
        gltf::scene::Transform::Matrix { matrix } => Mat4::from_cols_array_2d(&matrix).as_dmat4(),
        gltf::scene::Transform::Decomposed { translation, rotation, scale } => trs(
            Vec3::from(translation).as_dvec3(),
            glam::Quat::from_array(rotation).as_dquat(),
            Vec3::from(scale).as_dvec3(),
        ),
    }
}

pub(super) fn trs(t: DVec3, r: DQuat, s: DVec3) -> DMat4 {
    let r = if r.length_squared() > 0.0 { r.normalize() } else { DQuat::IDENTITY };
    DMat4::from_scale_rotation_translation(s, r, t)
}

/// World transforms of every node from local ones (parents may come after children).
pub(super) fn world_transforms(parents: &[Option<usize>], local: &[DMat4]) -> Vec<DMat4> {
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
pub(super) fn skeleton_from_skin(
    skin: &gltf::Skin,
    parents: &[Option<usize>],
    rest: &[DMat4],
    file: &str,
) -> Result<(Skeleton, Vec<JointNode>)> {
    let nodes: Vec<usize> = skin.joints().map(|n| n.index()).collect();
    if nodes.is_empty() {
        return Err(Error::parse_at(file, format!("/skins/{}/joints", skin.index()), format!("skins[{}] has no joints", skin.index())));
    }
    let mut slot_of: HashMap<usize, usize> = HashMap::new();
    for (slot, &n) in nodes.iter().enumerate() {
        if slot_of.insert(n, slot).is_some() {
            return Err(Error::parse_at(file, format!("/skins/{}/joints/{slot}", skin.index()), format!("skins[{}].joints[{slot}]: node {n} is listed twice", skin.index())));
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
        .map_err(|e| Error::parse_at(file, format!("/skins/{}", skin.index()), format!("skins[{}]: {e}", skin.index())))?;
    Ok((skeleton, joints))
}

/// One skeleton joint: its node, its slot in the skin's `joints`, and the nodes whose local
/// transforms compose its local transform (the node itself first, then its non-joint
/// ancestors up to the parent joint, exclusive).
#[derive(Debug, Clone)]
pub(super) struct JointNode {
    pub(super) node: usize,
    pub(super) slot: usize,
    pub(super) folded: Vec<usize>,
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
    let at = format!("/meshes/{}/primitives/{}", mesh.index(), prim.index());
    let attr = |name: &str| format!("{at}/attributes/{name}");
    if prim.mode() != Mode::Triangles {
        return Err(ctx.err(format!("{at}/mode"), format!("{what}: mode {:?} is not supported (triangles only)", prim.mode())));
    }
    let pos_acc = prim.get(&Semantic::Positions).ok_or_else(|| ctx.err(format!("{at}/attributes"), format!("{what} has no POSITION")))?;
    let pos = ctx.read_as(&pos_acc, Dimensions::Vec3, &format!("{what} POSITION"))?;
    let positions: Vec<Vec3> = pos.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2]).as_vec3()).collect();
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(ctx.err(attr("POSITION"), format!("{what} POSITION[{i}] is not finite")));
    }
    let n = positions.len();
    let attr_len = |v: usize, name: &str| -> Result<()> {
        if v != n {
            return Err(ctx.err(attr(name), format!("{what} {name} has {v} elements, POSITION has {n}")));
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
                return Err(ctx.err(format!("{at}/indices"), format!("{label}[{i}] = {} points past the {n} vertices", v[i])));
            }
            v.into_iter().map(|x| x as u32).collect()
        }
        None => (0..n as u32).collect(),
    };
    if !indices.len().is_multiple_of(3) {
        return Err(ctx.err(format!("{at}/indices"), format!("{what}: {} indices do not form triangles", indices.len())));
    }
    let faces = indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();

    let influences = match num_joints {
        Some(nj) => Some(read_influences(ctx, prim, (&what, &at), n, nj)?),
        None => None,
    };
    Ok(Part { positions, normals, uvs, faces, influences })
}

/// JOINTS_s/WEIGHTS_s for s = 0, 1: non-zero influences per vertex, checked.
fn read_influences(ctx: &Ctx, prim: &gltf::Primitive, (what, at): (&str, &str), n: usize, num_joints: usize) -> Result<Vec<Vec<(u32, f32)>>> {
    let mut out = vec![Vec::new(); n];
    let mut sets = 0;
    for set in 0..2u32 {
        let (Some(ja), Some(wa)) = (prim.get(&Semantic::Joints(set)), prim.get(&Semantic::Weights(set))) else {
            continue;
        };
        sets += 1;
        let jl = format!("{what} JOINTS_{set}");
        let wl = format!("{what} WEIGHTS_{set}");
        let (jp, wp) = (format!("{at}/attributes/JOINTS_{set}"), format!("{at}/attributes/WEIGHTS_{set}"));
        if !matches!(ja.data_type(), DataType::U8 | DataType::U16) || ja.normalized() {
            return Err(ctx.err(&jp, format!("{jl}: joints must be unsigned byte or short, not normalised")));
        }
        if !matches!(wa.data_type(), DataType::F32 | DataType::U8 | DataType::U16) || (wa.data_type() != DataType::F32 && !wa.normalized()) {
            return Err(ctx.err(&wp, format!("{wl}: weights must be float, or normalised unsigned byte or short")));
        }
        let joints = ctx.read_as(&ja, Dimensions::Vec4, &jl)?;
        let weights = ctx.read_as(&wa, Dimensions::Vec4, &wl)?;
        if joints.len() != 4 * n || weights.len() != 4 * n {
            return Err(ctx.err(&wp, format!("{what}: JOINTS_{set}/WEIGHTS_{set} do not have one element per vertex ({n})")));
        }
        for v in 0..n {
            for c in 0..4 {
                let w = weights[4 * v + c];
                if !w.is_finite() || w < 0.0 {
                    return Err(ctx.err(&wp, format!("{wl}[{v}][{c}] = {w} is not a finite non-negative weight")));
                }
                if w == 0.0 {
                    continue;
                }
                let j = joints[4 * v + c] as usize;
                if j >= num_joints {
                    return Err(ctx.err(&jp, format!("{jl}[{v}][{c}] = {j}, but the skin has {num_joints} joints")));
                }
                out[v].push((j as u32, w as f32));
            }
        }
    }
    if sets == 0 {
        return Err(ctx.err(format!("{at}/attributes"), format!("{what} belongs to a skinned node but has no JOINTS_0/WEIGHTS_0")));
    }
    for (v, infl) in out.iter().enumerate() {
        let sum: f32 = infl.iter().map(|p| p.1).sum();
        if sum <= 0.0 {
            return Err(ctx.err(format!("{at}/attributes/WEIGHTS_0"), format!("{what} WEIGHTS: vertex {v} has weights summing to zero")));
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

pub(super) fn skinned_mesh(ctx: &Ctx, skin: &gltf::Skin, joints: &[JointNode], rest_world: &[DMat4]) -> Result<(Mesh, Option<Weights>, Vec<DMat4>)> {
    let nj = joints.len();
    let ibm: Vec<DMat4> = match skin.inverse_bind_matrices() {
        Some(acc) => {
            let label = format!("skins[{}].inverseBindMatrices", skin.index());
            let at = format!("/skins/{}/inverseBindMatrices", skin.index());
            let v = ctx.read_as(&acc, Dimensions::Mat4, &label)?;
            if v.len() != 16 * nj {
                return Err(ctx.err(&at, format!("{label}: {} matrices for {nj} joints", v.len() / 16)));
            }
            let m: Vec<DMat4> = v.chunks_exact(16).map(DMat4::from_cols_slice).collect();
            if let Some(i) = m.iter().position(|m| !m.is_finite()) {
                return Err(ctx.err(&at, format!("{label}[{i}] is not finite")));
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
        return Err(ctx.err(format!("/skins/{}", skin.index()), format!("skins[{}] is used by no mesh node", skin.index())));
    }
    let (mut mesh, influences) = merge(parts);
    // Joint in skeleton order j has skin slot joints[j].slot.
    let first = joints.iter().find(|j| j.slot == 0).expect("slot 0 exists");
    let bind = rest_world[first.node] * ibm[0];
    let det = bind.determinant();
    if !(det.is_finite() && det.abs() > 1e-12) {
        return Err(ctx.err(format!("/skins/{}/inverseBindMatrices", skin.index()), format!("skins[{}]: joint 0's world·inverse-bind matrix is singular", skin.index())));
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
fn pack_weights(mut infl: Vec<Vec<(u32, f32)>>, skel_of_slot: &[u32], nj: usize) -> Result<Weights> {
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

pub(super) fn static_mesh(ctx: &Ctx, world: &[DMat4]) -> Result<Mesh> {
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
