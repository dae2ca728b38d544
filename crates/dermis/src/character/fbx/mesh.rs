//! Mesh nodes into parts: vertices per distinct corner, triangles, skin weights.

use std::collections::HashMap;

use glam::{DMat3, DVec3, Vec2, Vec3};

use super::{mat4, Rig};
use crate::character::{Part, PartKind};
use crate::error::{Error, Result};
use crate::mesh::{vertex_normals, Mesh, Weights};

/// The merged mesh, its parts and one weight list per vertex.
pub(super) struct Built {
    pub(super) mesh: Mesh,
    pub(super) parts: Vec<Part>,
    pub(super) weights: Weights,
}

/// Every mesh node, in node order, as parts (see the module documentation of `fbx`).
pub(super) fn build(scene: &ufbx::Scene, rig: &Rig, file: &str, warnings: &mut Vec<String>) -> Result<Built> {
    let mut positions: Vec<Vec3> = Vec::new();
    let mut normals: Vec<Vec3> = Vec::new();
    let mut uvs: Vec<Vec2> = Vec::new();
    let mut any_uv = false;
    let mut faces: Vec<[u32; 3]> = Vec::new();
    let mut influences: Vec<Vec<(u32, f32)>> = Vec::new();
    let mut parts = Vec::new();
    let num_materials = scene.materials.len();
    for &i in &rig.order {
        let node = &scene.nodes[i];
        let Some(mesh) = &node.mesh else { continue };
        let skin = mesh.skin_deformers.first();
        if mesh.skin_deformers.len() > 1 {
            warnings.push(format!("mesh '{}' has {} skins: only the first is kept", node.element.name, mesh.skin_deformers.len()));
        }
        // Where the mesh lies at bind, and how it follows the skeleton.
        let g = mat4(&node.geometry_to_world);
        let (kind, to_world) = match (skin, rig.joint_at_or_above(i)) {
            (Some(_), _) if !rig.skeleton.is_empty() => (PartKind::Skinned, g),
            (None, Some(j)) => {
                // Rigid: keep the mesh's offset from its joint's node, the joint put at bind.
                let jn = mat4(&scene.nodes[rig.node_of_joint[j]].node_to_world);
                (PartKind::Rigid { joint: j }, rig.rest_world[j] * jn.inverse() * g)
            }
            _ => (PartKind::Static, g),
        };
        if !super::invertible(&to_world) {
            return Err(Error::parse(file, 0, format!("mesh node '{}': its transform is singular", node.element.name)));
        }
        let normal_matrix = DMat3::from_mat4(to_world).inverse().transpose();
        let flip = DMat3::from_mat4(to_world).determinant() < 0.0;
        let cluster_joint: Vec<Option<u32>> = match (kind, skin) {
            (PartKind::Skinned, Some(skin)) => skin
                .clusters
                .iter()
                .map(|c| c.bone_node.as_ref().and_then(|b| rig.joint_of_node.get(b.element.typed_id as usize).copied().flatten()).map(|j| j as u32))
                .collect(),
            _ => vec![],
        };
        let fallback_joint = rig.joint_at_or_above(i).unwrap_or(0) as u32;
        let mut unweighted = 0usize;
        let what = |m: String| Error::parse(file, 0, format!("mesh '{}': {m}", node.element.name));

        // Faces grouped by material (ufbx's material parts); a mesh without materials is one part.
        let groups: Vec<(Option<usize>, Vec<u32>)> = if mesh.material_parts.is_empty() {
            vec![(None, (0..mesh.faces.len() as u32).collect())]
        } else {
            mesh.material_parts
                .iter()
                .map(|p| {
                    let material = mesh.materials.get(p.index as usize).map(|m| m.element.typed_id as usize).filter(|&m| m < num_materials);
                    (material, p.face_indices.to_vec())
                })
                .collect()
        };
        let several = groups.iter().filter(|(_, f)| !f.is_empty()).count() > 1;
        let mut corners = vec![0u32; mesh.max_face_triangles.min(1 << 16) * 3];
        for (material, face_list) in groups {
            if face_list.is_empty() {
                continue;
            }
            let (v_start, f_start) = (positions.len(), faces.len());
            let mut unique: HashMap<(u32, [u64; 3], [u64; 2]), u32> = HashMap::new();
            for &f in &face_list {
                let face = *mesh.faces.get(f as usize).ok_or_else(|| what(format!("material part lists face {f}, past the {} faces", mesh.faces.len())))?;
                if face.num_indices < 3 {
                    continue;
                }
                let end = face.index_begin as usize + face.num_indices as usize;
                if end > mesh.vertex_indices.len() {
                    return Err(what(format!("face {f} runs past the {} corners", mesh.vertex_indices.len())));
                }
                let want = (face.num_indices as usize - 2) * 3;
                if corners.len() < want {
                    corners.resize(want, 0);
                }
                let tris = ufbx::triangulate_face(&mut corners[..want], mesh, face) as usize;
                for t in 0..tris.min(want / 3) {
                    let mut tri = [0u32; 3];
                    for c in 0..3 {
                        let corner = corners[t * 3 + c] as usize;
                        if !(face.index_begin as usize..end).contains(&corner) {
                            return Err(what(format!("face {f} triangulates to corner {corner}, outside the face")));
                        }
                        let cp = *mesh.vertex_indices.get(corner).ok_or_else(|| what(format!("corner {corner} has no control point")))?;
                        let p = *mesh.vertices.get(cp as usize).ok_or_else(|| what(format!("corner {corner}: control point {cp} is past the {} points", mesh.vertices.len())))?;
                        let (normal, uv) = (&mesh.vertex_normal, &mesh.vertex_uv);
                        let n = corner_value(normal.exists, &normal.indices, &normal.values, corner).map_err(|m| what(format!("normals: {m}")))?;
                        let uv = corner_value(uv.exists, &uv.indices, &uv.values, corner).map_err(|m| what(format!("UVs: {m}")))?;
                        let key = (cp, n.map_or([0; 3], |n| [n.x.to_bits(), n.y.to_bits(), n.z.to_bits()]), uv.map_or([0; 2], |u| [u.x.to_bits(), u.y.to_bits()]));
                        let next = (positions.len() - v_start) as u32;
                        let local = *unique.entry(key).or_insert(next);
                        if local == next {
                            let pw = to_world.transform_point3(DVec3::new(p.x, p.y, p.z));
                            positions.push(pw.as_vec3());
                            let nw = n.map(|n| (normal_matrix * DVec3::new(n.x, n.y, n.z)).normalize_or_zero()).unwrap_or(DVec3::ZERO);
                            normals.push(nw.as_vec3());
                            uvs.push(uv.map_or(Vec2::ZERO, |u| Vec2::new(u.x as f32, u.y as f32)));
                            any_uv |= uv.is_some();
                            let mut list = match (kind, skin) {
                                (PartKind::Skinned, Some(skin)) => skin_influences(skin, cp as usize, &cluster_joint).map_err(what)?,
                                (PartKind::Rigid { joint }, _) => vec![(joint as u32, 1.0)],
                                _ => vec![(0, 1.0)],
                            };
                            if list.is_empty() {
                                unweighted += 1;
                                list.push((fallback_joint, 1.0));
                            }
                            influences.push(list);
                        }
                        tri[c] = v_start as u32 + local;
                    }
                    if flip {
                        tri.swap(1, 2);
                    }
                    faces.push(tri);
                }
            }
            let name = match (several, material) {
                (true, Some(m)) => format!("{}:{}", node.element.name, scene.materials[m].element.name),
                (true, None) => format!("{}:default", node.element.name),
                _ => node.element.name.to_string(),
            };
            parts.push(Part { name, kind, material, vertices: v_start..positions.len(), faces: f_start..faces.len(), morph_targets: vec![] });
        }
        if unweighted > 0 {
            let joint = rig.skeleton.names.get(fallback_joint as usize).map(String::as_str).unwrap_or("?");
            warnings.push(format!("mesh '{}': {unweighted} vertices carry no skin weight; they follow joint '{joint}'", node.element.name));
        }
    }
    if u32::try_from(positions.len()).is_err() {
        return Err(Error::parse(file, 0, format!("{} vertices: more than dermis indexes", positions.len())));
    }
    // Normals ufbx could not give (degenerate corners) come from the faces.
    if normals.contains(&Vec3::ZERO) {
        let computed = vertex_normals(&positions, &faces);
        for (n, c) in normals.iter_mut().zip(computed) {
            if *n == Vec3::ZERO {
                *n = c;
            }
        }
    }
    let weights = Weights::from_influences(influences, rig.skeleton.len().max(1)).map_err(|e| Error::parse(file, 0, format!("skin weights: {e}")))?;
    let mesh = Mesh { positions, normals, uvs: any_uv.then_some(uvs), colors: None, faces };
    Ok(Built { mesh, parts, weights })
}

/// The per-corner value of a vertex attribute (ufbx's `exists`, `indices`, `values`),
/// checked; `None` where the mesh has none.
fn corner_value<T: Copy>(exists: bool, indices: &[u32], values: &[T], corner: usize) -> std::result::Result<Option<T>, String> {
    if !exists {
        return Ok(None);
    }
    let i = *indices.get(corner).ok_or_else(|| format!("corner {corner} has no index"))? as usize;
    values.get(i).copied().map(Some).ok_or_else(|| format!("corner {corner}: index {i} is past the {} values", values.len()))
}

/// Control point `cp`'s (joint, weight) pairs with positive finite weight, checked against the
/// skin's arrays.
fn skin_influences(skin: &ufbx::SkinDeformer, cp: usize, cluster_joint: &[Option<u32>]) -> std::result::Result<Vec<(u32, f32)>, String> {
    let Some(v) = skin.vertices.get(cp) else { return Ok(vec![]) };
    let (begin, count) = (v.weight_begin as usize, v.num_weights as usize);
    let weights = skin.weights.get(begin..begin.saturating_add(count)).ok_or_else(|| format!("control point {cp}: weights {begin}..+{count} run past the {} skin weights", skin.weights.len()))?;
    let mut list = Vec::with_capacity(count.min(16));
    for w in weights {
        let joint = cluster_joint.get(w.cluster_index as usize).ok_or_else(|| format!("control point {cp}: cluster {} is past the {} clusters", w.cluster_index, cluster_joint.len()))?;
        if let Some(j) = joint {
            if w.weight.is_finite() && w.weight > 0.0 {
                list.push((*j, w.weight as f32));
            }
        }
    }
    Ok(list)
}

