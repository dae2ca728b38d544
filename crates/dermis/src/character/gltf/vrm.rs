//! VRM avatars (`.vrm`, a GLB with a humanoid extension): the humanoid bone map.
//!
//! * VRM 0.x: `extensions.VRM.humanoid.humanBones` is a list `[{"bone": role, "node": i}]`;
//!   the avatar faces −Z.
//! * VRM 1.0: `extensions.VRMC_vrm.humanoid.humanBones` is an object `{role: {"node": i}}`;
//!   the avatar faces +Z, as glTF does.
//!
//! Roles keep VRM's names (`hips`, `leftUpperArm`, …); every node must exist and be a joint
//! of the rig, every role appear once.

use std::collections::{HashMap, HashSet};

use serde_json::Value;

use super::buffers::Ctx;
use crate::error::Result;

/// Which VRM a file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum VrmVersion {
    /// VRM 0.x (faces −Z).
    V0,
    /// VRM 1.0 (faces +Z).
    V1,
}

/// The humanoid map `(role, node)` in file order and the VRM version, or `None` for a file
/// without a VRM extension.
pub(super) fn humanoid_nodes(ctx: &Ctx) -> Result<Option<(VrmVersion, Vec<(String, usize)>)>> {
    let num_nodes = ctx.doc.nodes().len();
    let mut out: Vec<(String, usize, String)> = Vec::new();
    let version = if let Some(bones) = ctx.raw.pointer("/extensions/VRMC_vrm/humanoid/humanBones") {
        let at = "/extensions/VRMC_vrm/humanoid/humanBones";
        let map = bones.as_object().ok_or_else(|| ctx.err(at, "VRMC_vrm.humanoid.humanBones must be an object {role: {\"node\": index}}"))?;
        for (role, bone) in map {
            let here = format!("{at}/{}", role.replace('~', "~0").replace('/', "~1"));
            out.push((role.clone(), node_index(ctx, bone.get("node"), &here, num_nodes)?, here));
        }
        VrmVersion::V1
    } else if let Some(bones) = ctx.raw.pointer("/extensions/VRM/humanoid/humanBones") {
        let at = "/extensions/VRM/humanoid/humanBones";
        let list = bones.as_array().ok_or_else(|| ctx.err(at, "VRM.humanoid.humanBones must be a list [{\"bone\": role, \"node\": index}]"))?;
        for (i, bone) in list.iter().enumerate() {
            let here = format!("{at}/{i}");
            let role = bone.get("bone").and_then(Value::as_str).ok_or_else(|| ctx.err(format!("{here}/bone"), format!("VRM humanBones[{i}] has no 'bone' role name")))?;
            out.push((role.to_string(), node_index(ctx, bone.get("node"), &here, num_nodes)?, here));
        }
        VrmVersion::V0
    } else {
        return Ok(None);
    };
    let mut roles = HashSet::new();
    let mut nodes: HashMap<usize, &str> = HashMap::new();
    for (role, node, at) in &out {
        if !roles.insert(role.as_str()) {
            return Err(ctx.err(at, format!("VRM humanoid: the role '{role}' is given twice")));
        }
        if let Some(other) = nodes.insert(*node, role) {
            return Err(ctx.err(at, format!("VRM humanoid: node {node} is both '{other}' and '{role}'")));
        }
    }
    Ok(Some((version, out.into_iter().map(|(r, n, _)| (r, n)).collect())))
}

fn node_index(ctx: &Ctx, value: Option<&Value>, at: &str, num_nodes: usize) -> Result<usize> {
    let i = value.and_then(Value::as_u64).ok_or_else(|| ctx.err(format!("{at}/node"), "VRM humanoid bone: 'node' must be a node index"))?;
    usize::try_from(i).ok().filter(|&i| i < num_nodes).ok_or_else(|| ctx.err(format!("{at}/node"), format!("VRM humanoid bone: node {i} is past the {num_nodes} nodes")))
}
