//! The per-frame stages of [`super`] (module docs, steps 4–8): the rotation transfer that poses
//! the character frame by frame, then the root's placement on the floor and the skinning
//! transforms.

use glam::{DMat3, DMat4, DQuat, DVec3};

use super::contact::FootPoints;
use super::{rotation, translation, uniform_scale, Alignment, RestPoses, TwistShare};
use crate::character::Character;
use crate::skeleton::{forward_kinematics, skinning_transforms, Skeleton};

/// Everything the per-frame transfer reads, fixed for the clip.
pub(super) struct Transfer<'a> {
    target: &'a Skeleton,
    /// The joint map, character joint → source joint `[J]`.
    map: &'a [Option<usize>],
    primary: &'a [Option<usize>],
    offsets: &'a [DQuat],
    /// Character rest world rotations `R⁰ₜ` `[J]` and positions `p⁰ₜ` `[J]`.
    rest_rotations: &'a [DQuat],
    rest_positions: &'a [DVec3],
    /// Rest scale of every joint's local transform, `s⁰ⱼ` on every axis `[J]`.
    rest_scales: Vec<DVec3>,
    /// Toe joints `[J]`: the end of a floor bone without a bone of its own.
    toe: Vec<bool>,
    /// Linked ends' drivers `[J]`, the order that poses them after their drivers `[J]`, and the
    /// twist joints' shares `[J]` (module docs, steps 4 and 6).
    drivers: &'a [Option<usize>],
    pose_order: &'a [usize],
    twist: &'a [Option<TwistShare>],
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
    /// Gathers the fixed inputs of steps 4–6 from the rest-pose alignment.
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
            rest_positions: &rest.target,
            // Uniform within the validated tolerance; made exactly uniform so that it commutes
            // with the rotations (module docs, step 5).
            rest_scales: target.rest_local.iter().map(|m| DVec3::splat(uniform_scale(m))).collect(),
            toe,
            drivers: &aligned.drivers,
            pose_order: &aligned.pose_order,
            twist: &aligned.twist,
            reference_rotations: reference.iter().map(rotation).collect(),
            reference_positions: reference.iter().map(translation).collect(),
            axes: aligned.axes,
            qa: aligned.qa,
            eps_s: rest.eps_s,
            hips,
            scale: aligned.scale,
        }
    }

    /// Steps 4–6 over the clip (`source_world` `[F·S]`, `ns` source joints): the character's
    /// local and world transforms `[F·J]`, the root not yet on the floor.
    pub(super) fn pose(&self, source_world: &[DMat4], ns: usize) -> (Vec<DMat4>, Vec<DMat4>) {
        let nt = self.target.len();
        let frames = source_world.len() / ns;
        let mut local = vec![DMat4::IDENTITY; frames * nt];
        let mut world = vec![DMat4::IDENTITY; frames * nt];
        let mut g = vec![DQuat::IDENTITY; nt];
        let mut own = vec![false; nt];
        let mut rt = vec![DQuat::IDENTITY; nt];
        for f in 0..frames {
            let sw = &source_world[f * ns..(f + 1) * ns];
            // The mapped joints' turns first: a twist joint reads its bone's end, below it.
            for j in 0..nt {
                if let Some(turn) = self.own_turn(j, sw) {
                    g[j] = turn;
                    own[j] = true;
                }
            }
            for j in 0..nt {
                if !own[j] {
                    g[j] = self.inherited_turn(j, &g);
                }
                rt[j] = (g[j] * self.rest_rotations[j]).normalize();
            }
            self.locals(sw, &g, &rt, &mut local[f * nt..(f + 1) * nt], &mut world[f * nt..(f + 1) * nt]);
        }
        (local, world)
    }

    /// Step 4, `G` of a mapped joint `j` in one frame (`sw` the source's world `[S]`): the
    /// source's rotation change since its reference pose, on the rest offset, swung onto the
    /// source's current bone. `None` for the joints whose turn comes from another joint's
    /// (unmapped joints and toe joints, [`Self::inherited_turn`]).
    fn own_turn(&self, j: usize, sw: &[DMat4]) -> Option<DQuat> {
        let i = self.map[j]?;
        // A toe joint (the end of a floor bone, with no bone of its own) moves with its foot.
        if self.toe[j] {
            return None;
        }
        let (qa, axes) = (self.qa, self.axes);
        let d = qa * rotation(&sw[i]) * self.reference_rotations[i].inverse() * qa.inverse();
        let g0 = (d * self.offsets[j]).normalize();
        let Some(k) = self.primary[j] else { return Some(g0) };
        let l = self.map[k].unwrap();
        let pref = &self.reference_positions;
        let now = axes * (translation(&sw[l]) - translation(&sw[i]));
        let was = d * (axes * (pref[l] - pref[i]));
        if now.length() > self.eps_s && was.length() > self.eps_s {
            Some((DQuat::from_rotation_arc(was.normalize(), now.normalize()) * g0).normalize())
        } else {
            Some(g0)
        }
    }

    /// Step 4, `G` of a joint without a turn of its own, from the turns `g` of the mapped
    /// joints and of the joints before `j`: a twist joint's share of its bone's twist; a toe
    /// joint's foot's (its parent, or the driver of a linked toe); else its parent's (`I` at
    /// a root).
    fn inherited_turn(&self, j: usize, g: &[DQuat]) -> DQuat {
        if let Some(s) = &self.twist[j] {
            return s.turn(g[s.joint], g[s.end]);
        }
        let parent = if self.toe[j] { self.drivers[j].or(self.target.parents[j]) } else { self.target.parents[j] };
        parent.map_or(DQuat::IDENTITY, |p| g[p])
    }

    /// Steps 5–6 (and the hips of step 7) for one frame: the locals `fl` `[J]` from the world
    /// rotations `rt` (rest translations, except the hips, which follow the source's root,
    /// scaled, and the linked ends, placed at their drivers' bone ends), posed into `fw`, in
    /// the pose order so that a linked end's driver is posed before it.
    fn locals(&self, sw: &[DMat4], g: &[DQuat], rt: &[DQuat], fl: &mut [DMat4], fw: &mut [DMat4]) {
        let target = self.target;
        let p0 = self.rest_positions;
        for &j in self.pose_order {
            let parent = target.parents[j];
            let parent_rot = parent.map_or(DQuat::IDENTITY, |p| rt[p]);
            let local_rot = (parent_rot.inverse() * rt[j]).normalize();
            // Where the joint must stand in world, for the two kinds of joints that are placed.
            let placed = if j == self.hips {
                Some(self.axes * translation(&sw[self.map[j].unwrap()]) * self.scale)
            } else {
                self.drivers[j].map(|d| translation(&fw[d]) + g[d] * (p0[j] - p0[d]))
            };
            let t = match (placed, parent) {
                (Some(p_world), Some(p)) => fw[p].inverse().transform_point3(p_world),
                (Some(p_world), None) => p_world,
                (None, _) => translation(&target.rest_local[j]),
            };
            fl[j] = DMat4::from_scale_rotation_translation(self.rest_scales[j], local_rot, t);
            fw[j] = match parent {
                Some(p) => fw[p] * fl[j],
                None => fl[j],
            };
        }
    }
}

/// What step 7 put under the root, and the skinning transforms of the final pose.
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
    let ground_offset = find_ground_offset(world, &aligned.rest_up, &aligned.floor_joints(), mapping, nt);
    let lifted = Lifted::new(target, hips, aligned);
    lifted.apply(local, world, target, &vec![ground_offset; frames]);
    let mut skinning = skinning_transforms(world, &character.inverse_bind);
    // Floor contact: the lift found on the posed feet, then posed again.
    let mut floor_lift = vec![0.0; frames];
    if let Some(feet) = feet {
        floor_lift = feet.lift(world, &skinning, nt, fps);
        if floor_lift.iter().any(|&y| y > 0.0) {
            lifted.apply(local, world, target, &floor_lift);
            skinning = skinning_transforms(world, &character.inverse_bind);
        }
    }
    Placed { ground_offset, floor_lift, skinning }
}

/// The ground offset `c` of step 7 from the character posed without it (`world` `[F·J]`,
/// `rest_up` the rest heights `[J]`): with floor joints (floor bones' ends and toeless feet),
/// minus the lowest any of them gets below its own rest height over the clip; without, the
/// lowest rest height of a mapped joint minus the lowest any mapped joint gets.
fn find_ground_offset(world: &[DMat4], rest_up: &[f64], floor_joints: &[usize], mapping: &[(usize, usize)], nt: usize) -> f64 {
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

/// The joints a lift of the hips carries (module docs, step 7): the hips' subtree, and the
/// linked ends whose drivers it carries (they stand at their drivers' bone ends), with
/// whatever hangs below them.
struct Lifted {
    /// Per joint `[J]`: whether the lift carries it.
    carried: Vec<bool>,
    /// The joints placed through their local translation, the hips and the linked ends, whose
    /// parents the lift may not carry the same way.
    placed: Vec<usize>,
}

impl Lifted {
    fn new(target: &Skeleton, hips: usize, aligned: &Alignment) -> Lifted {
        let mut carried = vec![false; target.len()];
        for &j in &aligned.pose_order {
            carried[j] = j == hips
                || match aligned.drivers[j] {
                    Some(d) => carried[d],
                    None => target.parents[j].is_some_and(|p| carried[p]),
                };
        }
        let placed = (0..target.len()).filter(|&j| j == hips || aligned.drivers[j].is_some()).collect();
        Lifted { carried, placed }
    }

    /// Raises the carried joints by `lift[f]` along +Y in world in every frame of `local`
    /// `[F·J]` and poses `world` again: a placed joint carried while its parent is not (or the
    /// other way round) has its local translation moved by the lift in its parent's frame
    /// (rotation and scale undone). Lifts are translations: the parents' frames stay as posed.
    fn apply(&self, local: &mut [DMat4], world: &mut [DMat4], target: &Skeleton, lift: &[f64]) {
        let nt = target.len();
        for (f, &y) in lift.iter().enumerate() {
            for &j in &self.placed {
                let parent = target.parents[j];
                let parent_carried = parent.is_some_and(|p| self.carried[p]);
                let dy = match (self.carried[j], parent_carried) {
                    (true, false) => y,
                    (false, true) => -y,
                    _ => continue,
                };
                let d = match parent {
                    Some(p) => world[f * nt + p].inverse().transform_vector3(DVec3::Y * dy),
                    None => DVec3::Y * dy,
                };
                local[f * nt + j].w_axis += d.extend(0.0);
            }
        }
        forward_kinematics(&target.parents, local, world);
    }
}
