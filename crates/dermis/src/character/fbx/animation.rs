//! Animation stacks sampled into motions on the character's skeleton.

use glam::{DMat4, DQuat, DVec3};

use super::{mat4, Rig, MAX_ANIMATION_VALUES, MAX_STACK_FRAMES};
use crate::character::gltf::Animation;
use crate::error::{Error, Result};
use crate::motion::Motion;

/// The frame rate used when the file states none (or an absurd one): FBX's default `TimeMode`.
const DEFAULT_FPS: f64 = 30.0;

/// One [`Animation`] per stack, in file order.
pub(super) fn sample_stacks(scene: &ufbx::Scene, rig: &Rig, file: &str, warnings: &mut Vec<String>) -> Result<Vec<Animation>> {
    let mut fps = scene.settings.frames_per_second;
    if !(fps.is_finite() && fps > 0.0 && fps <= 10_000.0) {
        if !scene.anim_stacks.is_empty() {
            warnings.push(format!("the file's frame rate {fps} is not usable: its animation stacks are sampled at {DEFAULT_FPS} fps"));
        }
        fps = DEFAULT_FPS;
    }
    let sampler = Sampler::new(scene, rig);
    let joints = rig.skeleton.len();
    let mut total = 0usize;
    let mut world = Vec::new();
    let mut animations = Vec::with_capacity(scene.anim_stacks.len());
    for stack in scene.anim_stacks.iter() {
        let name = stack.element.name.to_string();
        let (begin, end) = (stack.time_begin, stack.time_end);
        let span = end - begin;
        if !(begin.is_finite() && end.is_finite() && span >= 0.0) {
            return Err(Error::parse(file, 0, format!("animation stack '{name}': its time span {begin} s to {end} s is not a time span")));
        }
        let frames_f = (span * fps).round() + 1.0;
        if frames_f > MAX_STACK_FRAMES as f64 {
            return Err(Error::parse(
                file,
                0,
                format!("animation stack '{name}': {span} s at {fps} fps is {frames_f} frames, more than the {MAX_STACK_FRAMES} dermis samples"),
            ));
        }
        let frames = frames_f as usize;
        total = total.saturating_add(frames.saturating_mul(joints));
        if total > MAX_ANIMATION_VALUES {
            return Err(Error::parse(file, 0, format!("animation stack '{name}': the stacks expand to more than {MAX_ANIMATION_VALUES} joint transforms")));
        }
        let mut local = Vec::with_capacity(frames * joints);
        for f in 0..frames {
            let t = begin + f as f64 / fps;
            sampler.frame(scene, &stack.anim, t, &mut world, &mut local).map_err(|e| super::ufbx_error(file, &e))?;
        }
        let motion = Motion::new(rig.skeleton.clone(), fps, local).map_err(|e| Error::parse(file, 0, format!("animation stack '{name}': {e}")))?;
        animations.push(Animation { name, motion });
    }
    Ok(animations)
}

/// Evaluates the joints' local transforms at a time.
pub(super) struct Sampler<'r> {
    rig: &'r Rig,
    /// The nodes whose transforms the joints need (joints and their ancestors), parents first.
    needed: Vec<usize>,
    /// Whether every needed node inherits its parent's transform plainly, so that world
    /// transforms compose from ufbx's local ones; else each frame is a ufbx scene evaluation.
    plain: bool,
}

impl<'r> Sampler<'r> {
    pub(super) fn new(scene: &ufbx::Scene, rig: &'r Rig) -> Self {
        let mut is_needed = vec![false; scene.nodes.len()];
        for &n in &rig.node_of_joint {
            let mut cur = Some(n);
            while let Some(c) = cur {
                if std::mem::replace(&mut is_needed[c], true) {
                    break;
                }
                cur = rig.parent[c];
            }
        }
        let needed: Vec<usize> = rig.order.iter().copied().filter(|&n| is_needed[n]).collect();
        let plain = needed.iter().all(|&n| scene.nodes[n].inherit_mode == ufbx::InheritMode::Normal);
        Sampler { rig, needed, plain }
    }

    /// Appends the skeleton's local transforms `[J]` at time `t` of `anim` to `out`; `world` is
    /// scratch space (node world transforms), reused across frames.
    pub(super) fn frame(&self, scene: &ufbx::Scene, anim: &ufbx::Anim, t: f64, world: &mut Vec<DMat4>, out: &mut Vec<DMat4>) -> std::result::Result<(), Box<ufbx::Error>> {
        world.clear();
        world.resize(scene.nodes.len(), DMat4::IDENTITY);
        if self.plain {
            for &n in &self.needed {
                let node = &scene.nodes[n];
                world[n] = match self.rig.parent[n] {
                    // The root holds the unit and axis conversion, never animated.
                    None => mat4(&node.node_to_world),
                    Some(p) => world[p] * trs(&ufbx::evaluate_transform(anim, node, t)),
                };
            }
        } else {
            let evaluated = ufbx::evaluate_scene(scene, anim, t, ufbx::EvaluateOpts::default()).map_err(Box::new)?;
            for &n in &self.needed {
                if let Some(node) = evaluated.nodes.get(n) {
                    world[n] = mat4(&node.node_to_world);
                }
            }
        }
        for (j, &n) in self.rig.node_of_joint.iter().enumerate() {
            out.push(match self.rig.skeleton.parents[j] {
                Some(p) => world[self.rig.node_of_joint[p]].inverse() * world[n],
                None => world[n],
            });
        }
        Ok(())
    }
}

/// A ufbx transform as a matrix: `T · R · S`.
fn trs(t: &ufbx::Transform) -> DMat4 {
    let r = DQuat::from_xyzw(t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w);
    let r = if r.length_squared() > 0.0 { r.normalize() } else { DQuat::IDENTITY };
    DMat4::from_scale_rotation_translation(DVec3::new(t.scale.x, t.scale.y, t.scale.z), r, DVec3::new(t.translation.x, t.translation.y, t.translation.z))
}

#[cfg(test)]
mod tests {
    //! The fast path (composing ufbx's local transforms) against ufbx's own scene evaluation.
    use super::*;

    #[test]
    fn composed_local_transforms_match_ufbx_scene_evaluation() {
        let data = std::env::var_os("DERMIS_DATA").map(std::path::PathBuf::from).unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
        let path = data.join("characters/corpus/quaternius_male_casual_fbx/Male_Casual.fbx");
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e} (the shared data must be beside the repository)", path.display()));
        let root = super::super::load(&bytes, "Male_Casual.fbx").unwrap();
        let scene: &ufbx::Scene = &root;
        let rig = Rig::build(scene, "Male_Casual.fbx", &mut vec![]).unwrap();
        let fast = Sampler::new(scene, &rig);
        assert!(fast.plain);
        let slow = Sampler { plain: false, ..Sampler::new(scene, &rig) };
        let mut worst = 0f64;
        for stack in scene.anim_stacks.iter() {
            for t in [stack.time_begin, 0.5 * (stack.time_begin + stack.time_end), stack.time_end] {
                let (mut a, mut b, mut scratch) = (vec![], vec![], vec![]);
                fast.frame(scene, &stack.anim, t, &mut scratch, &mut a).unwrap();
                slow.frame(scene, &stack.anim, t, &mut scratch, &mut b).unwrap();
                for (x, y) in a.iter().zip(&b) {
                    worst = worst.max((*x - *y).to_cols_array().iter().map(|d| d.abs()).fold(0.0, f64::max));
                }
            }
        }
        assert!(worst < 1e-9, "{worst}");
        // The loaded node tree inherits plainly: node_to_parent products are node_to_world.
        for &n in &fast.needed {
            let node = &scene.nodes[n];
            if let Some(p) = rig.parent[n] {
                let composed = mat4(&scene.nodes[p].node_to_world) * mat4(&node.node_to_parent);
                let d = (composed - mat4(&node.node_to_world)).to_cols_array().iter().map(|d| d.abs()).fold(0.0, f64::max);
                assert!(d < 1e-6, "{}: {d}", node.element.name);
                let local = trs(&node.local_transform);
                let d = (local - mat4(&node.node_to_parent)).to_cols_array().iter().map(|d| d.abs()).fold(0.0, f64::max);
                assert!(d < 1e-6, "{} local: {d}", node.element.name);
            }
        }
    }
}
