//! The per-frame stages of [`super`] (module docs, steps 4–7): the rotation transfer that poses
//! the character frame by frame, then the root's placement on the floor and the skinning
//! transforms.

use glam::{DMat3, DMat4, DQuat, DVec3};

use super::contact::FootPoints;
use super::{rotation, translation, Alignment, MappedBone, RestPoses};
use crate::character::Character;
use crate::skeleton::{forward_kinematics, skinning_transforms, Skeleton};

/// Everything the per-frame transfer reads, fixed for the clip.
pub(super) struct Transfer<'a> {
    target: &'a Skeleton,
    /// The joint map, character joint → source joint `[J]`.
    map: &'a [Option<usize>],
    primary: &'a [Option<usize>],
    offsets: &'a [DQuat],
    /// Character rest world rotations `R⁰ₜ` `[J]`.
    rest_rotations: &'a [DQuat],
    /// Toe joints `[J]`: the end of a floor bone without a bone of its own.
    toe: Vec<bool>,
    /// Rotations and positions of the source's reference pose `[S]`.
    reference_rotations: Vec<DQuat>,
    reference_positions: Vec<DVec3>,
    axes: DMat3,
    qa: DQuat,
    /// Zero-length tolerance on the source.
    eps_s: f64,
    hips: usize,
    scale: f64,
}

impl<'a> Transfer<'a> {
    /// Gathers the fixed inputs of steps 4–5 from the rest-pose alignment.
    pub(super) fn new(target: &'a Skeleton, map: &'a [Option<usize>], rest: &'a RestPoses, aligned: &'a Alignment, reference: &[DMat4], hips: usize) -> Self {
        let mut toe = vec![false; target.len()];
        for b in aligned.bones.iter().filter(|b| b.floor && aligned.primary[b.child].is_none()) {
            toe[b.child] = true;
        }
        Transfer {
            target,
            map,
            primary: &aligned.primary,
            offsets: &aligned.offsets,
            rest_rotations: &rest.target_rotations,
            toe,
            reference_rotations: reference.iter().map(rotation).collect(),
            reference_positions: reference.iter().map(translation).collect(),
            axes: aligned.axes,
            qa: aligned.qa,
            eps_s: rest.eps_s,
            hips,
            scale: aligned.scale,
        }
    }

    /// Steps 4–5 over the clip (`source_world` `[F·S]`, `ns` source joints): the character's
    /// local and world transforms `[F·J]`, the root not yet on the floor.
    pub(super) fn pose(&self, source_world: &[DMat4], ns: usize) -> (Vec<DMat4>, Vec<DMat4>) {
        let nt = self.target.len();
        let frames = source_world.len() / ns;
        let mut local = vec![DMat4::IDENTITY; frames * nt];
        let mut world = vec![DMat4::IDENTITY; frames * nt];
        let mut g = vec![DQuat::IDENTITY; nt];
        let mut rt = vec![DQuat::IDENTITY; nt];
        for f in 0..frames {
            let sw = &source_world[f * ns..(f + 1) * ns];
            for j in 0..nt {
                g[j] = self.world_turn(j, sw, &g);
                rt[j] = (g[j] * self.rest_rotations[j]).normalize();
            }
            self.locals(sw, &rt, &mut local[f * nt..(f + 1) * nt], &mut world[f * nt..(f + 1) * nt]);
        }
        (local, world)
    }

    /// Step 4, `G` of joint `j` in one frame (`sw` the source's world `[S]`, `g` the turns of
    /// the joints before `j`): the source's rotation change since its reference pose, on the
    /// rest offset, swung onto the source's current bone; the parent's turn where unmapped.
    fn world_turn(&self, j: usize, sw: &[DMat4], g: &[DQuat]) -> DQuat {
        let parents_turn = || self.target.parents[j].map_or(DQuat::IDENTITY, |p| g[p]);
        let Some(i) = self.map[j] else { return parents_turn() };
        // A toe joint (the end of a floor bone, with no bone of its own) moves with its foot.
        if self.toe[j] {
            return parents_turn();
        }
        let (qa, axes) = (self.qa, self.axes);
        let d = qa * rotation(&sw[i]) * self.reference_rotations[i].inverse() * qa.inverse();
        let g0 = (d * self.offsets[j]).normalize();
        let Some(k) = self.primary[j] else { return g0 };
        let l = self.map[k].unwrap();
        let pref = &self.reference_positions;
        let now = axes * (translation(&sw[l]) - translation(&sw[i]));
        let was = d * (axes * (pref[l] - pref[i]));
        if now.length() > self.eps_s && was.length() > self.eps_s {
            (DQuat::from_rotation_arc(was.normalize(), now.normalize()) * g0).normalize()
        } else {
            g0
        }
    }

    /// Step 5 for one frame: the locals `fl` `[J]` from the world rotations `rt` (rest
    /// translations, except the hips, which follow the source's root, scaled), posed into `fw`.
    fn locals(&self, sw: &[DMat4], rt: &[DQuat], fl: &mut [DMat4], fw: &mut [DMat4]) {
        let target = self.target;
        for j in 0..target.len() {
            let parent_rot = target.parents[j].map_or(DQuat::IDENTITY, |p| rt[p]);
            let local_rot = (parent_rot.inverse() * rt[j]).normalize();
            let t = if j == self.hips {
                let p_world = self.axes * translation(&sw[self.map[j].unwrap()]) * self.scale;
                match target.parents[j] {
                    Some(p) => parent_rot.inverse() * (p_world - translation(&fw[p])),
                    None => p_world,
                }
            } else {
                translation(&target.rest_local[j])
            };
            fl[j] = DMat4::from_rotation_translation(local_rot, t);
            fw[j] = match target.parents[j] {
                Some(p) => fw[p] * fl[j],
                None => fl[j],
            };
        }
    }
}

/// What step 6 put under the root, and the skinning transforms of the final pose.
pub(super) struct Placed {
    pub(super) ground_offset: f64,
    pub(super) floor_lift: Vec<f64>,
    pub(super) skinning: Vec<DMat4>,
}

/// Steps 6–7 on the posed clip (`local`, `world` `[F·J]`, updated in place): lifts it by the
/// ground offset, then (with floor contact on: `feet` given) by the floor-contact lift where a
/// foot dips below the rest floor, and skins the result.
#[allow(clippy::too_many_arguments)]
pub(super) fn place_on_floor(local: &mut [DMat4], world: &mut [DMat4], character: &Character, aligned: &Alignment, mapping: &[(usize, usize)], hips: usize, feet: Option<&FootPoints>, fps: f64) -> Placed {
    let target = &character.skeleton;
    let nt = target.len();
    let frames = world.len() / nt;
    // Posed without it, the clip is lifted by `c` (in world, through the hips' local
    // translation) and posed again.
    let ground_offset = find_ground_offset(world, &aligned.rest_up, &aligned.bones, mapping, nt);
    lift_hips(local, world, target, hips, &vec![ground_offset; frames]);
    let mut skinning = skinning_transforms(world, &character.inverse_bind);
    // Floor contact: the lift found on the posed feet, then posed again.
    let mut floor_lift = vec![0.0; frames];
    if let Some(feet) = feet {
        floor_lift = feet.lift(world, &skinning, nt, fps);
        if floor_lift.iter().any(|&y| y > 0.0) {
            lift_hips(local, world, target, hips, &floor_lift);
            skinning = skinning_transforms(world, &character.inverse_bind);
        }
    }
    Placed { ground_offset, floor_lift, skinning }
}

/// The ground offset `c` of step 6 from the character posed without it (`world` `[F·J]`,
/// `rest_up` the rest heights `[J]`): with floor bones, minus the lowest any of their joints
/// gets below its own rest height over the clip; without, the lowest rest height of a mapped
/// joint minus the lowest any mapped joint gets.
fn find_ground_offset(world: &[DMat4], rest_up: &[f64], bones: &[MappedBone], mapping: &[(usize, usize)], nt: usize) -> f64 {
    let floor_joints: Vec<usize> = bones.iter().filter(|b| b.floor).flat_map(|b| [b.joint, b.child]).collect();
    let height = |f: usize, j: usize| translation(&world[f * nt + j]).y;
    let frames = world.len() / nt;
    if !floor_joints.is_empty() {
        let lowest = (0..frames).flat_map(|f| floor_joints.iter().map(move |&j| height(f, j) - rest_up[j])).fold(f64::MAX, f64::min);
        return -lowest;
    }
    let lowest_rest = mapping.iter().map(|&(j, _)| rest_up[j]).fold(f64::MAX, f64::min);
    let lowest = (0..frames).flat_map(|f| mapping.iter().map(move |&(j, _)| height(f, j))).fold(f64::MAX, f64::min);
    lowest_rest - lowest
}

/// Raises the hips by `lift[f]` along +Y in world (through their local translation, the
/// parent's rotation undone) in every frame of `local` `[F·J]`, and poses `world` again.
fn lift_hips(local: &mut [DMat4], world: &mut [DMat4], target: &Skeleton, hips: usize, lift: &[f64]) {
    let nt = target.len();
    for (f, &y) in lift.iter().enumerate() {
        let up = DVec3::Y * y;
        let d = match target.parents[hips] {
            Some(p) => rotation(&world[f * nt + p]).inverse() * up,
            None => up,
        };
        local[f * nt + hips].w_axis += d.extend(0.0);
    }
    forward_kinematics(&target.parents, local, world);
}
