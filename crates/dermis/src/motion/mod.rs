//! Motion capture: the [`Motion`] model shared by every format, and its readers and writers.
//!
//! A motion is a [`Skeleton`] plus, for every frame, every joint's local transform
//! (`local[f * J + j]`, frame-major). Formats convert into this model on load; writers convert
//! out of it.
//!
//! | module | format |
//! |---|---|
//! | [`asf`] | Acclaim skeletons and the Acclaim kinematics convention |
//! | [`amc`] | Acclaim motions against an ASF skeleton |
//! | [`bvh`] | Biovision BVH, read and write |
//! | [`sample`] | a tiny built-in skeleton and motion |
//! | [`range_of_motion`] | the built-in range-of-motion clip (extreme poses for skinning evaluations) |
//!
//! To load a motion whatever its format, use [`crate::io::load_motion`]: it recognises BVH and
//! ASF/AMC by content and extension, in either order.
//!
//! [`acclaim_to_bvh`] converts an ASF/AMC motion to BVH with identical joint positions.

use std::path::Path;

use glam::{DMat4, DVec3};

use crate::error::{Error, Result};
use crate::skeleton::{forward_kinematics, Skeleton};

pub mod amc;
pub mod asf;
pub mod bvh;
pub mod range_of_motion;
pub mod sample;
mod scan;

pub use amc::{read_acclaim, Acclaim, AcclaimOptions};
pub use bvh::{read_bvh, write_bvh, Bvh, BvhLayout};

/// A skeleton and its animation.
#[derive(Debug, Clone)]
pub struct Motion {
    /// The joint hierarchy and its rest pose.
    pub skeleton: Skeleton,
    /// Frames per second.
    pub fps: f64,
    /// Local transforms `[F·J]`, frame-major: `local[f * J + j]`.
    pub local: Vec<DMat4>,
    /// Frame times `[F]` in seconds, strictly increasing, for a motion keyed unevenly (a glTF
    /// or FBX clip keeps its own key times); `None`: frame `f` is at `f / fps`. `fps` is then
    /// the clip's typical key rate.
    pub times: Option<Vec<f64>>,
}

impl Motion {
    /// Builds a motion, checking the contract: a valid skeleton, a positive finite frame
    /// rate, `local.len()` a multiple of the joint count, finite transforms.
    pub fn new(skeleton: Skeleton, fps: f64, local: Vec<DMat4>) -> Result<Self> {
        skeleton.validate()?;
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::invalid("motion.fps", format!("{fps} is not a positive frame rate")));
        }
        let j = skeleton.len();
        if j == 0 || !local.len().is_multiple_of(j) {
            return Err(Error::invalid("motion.local", format!("{} transforms is not a whole number of frames of {j} joints", local.len())));
        }
        if let Some(i) = local.iter().position(|m| !m.is_finite()) {
            return Err(Error::invalid(format!("motion.local[frame {}, joint {}]", i / j, i % j), "transform is not finite"));
        }
        Ok(Motion { skeleton, fps, local, times: None })
    }

    /// Number of frames `F`.
    pub fn num_frames(&self) -> usize {
        if self.skeleton.is_empty() {
            0
        } else {
            self.local.len() / self.skeleton.len()
        }
    }

    /// The local transforms `[J]` of frame `f`.
    pub fn frame(&self, f: usize) -> &[DMat4] {
        let j = self.skeleton.len();
        &self.local[f * j..(f + 1) * j]
    }

    /// World transforms `[F·J]`, frame-major.
    pub fn world_transforms(&self) -> Vec<DMat4> {
        let mut world = vec![DMat4::IDENTITY; self.local.len()];
        forward_kinematics(&self.skeleton.parents, &self.local, &mut world);
        world
    }

    /// World joint positions `[F·J]`, frame-major.
    pub fn joint_positions(&self) -> Vec<DVec3> {
        self.world_transforms().iter().map(|m| m.w_axis.truncate()).collect()
    }

    /// Sets the frame times (see [`Motion::times`]), checking them: one per frame, finite,
    /// strictly increasing.
    pub fn with_times(mut self, times: Vec<f64>) -> Result<Self> {
        if times.len() != self.num_frames() {
            return Err(Error::invalid("motion.times", format!("{} times for {} frames", times.len(), self.num_frames())));
        }
        if let Some(i) = times.iter().position(|t| !t.is_finite()) {
            return Err(Error::invalid(format!("motion.times[{i}]"), "is not finite"));
        }
        if let Some(i) = times.windows(2).position(|w| !(w[1] > w[0])) {
            return Err(Error::invalid(format!("motion.times[{}]", i + 1), format!("{} does not follow {}", times[i + 1], times[i])));
        }
        self.times = Some(times);
        Ok(self)
    }

    /// The time of frame `f` in seconds: `times[f]`, or `f / fps`.
    pub fn time(&self, f: usize) -> f64 {
        match &self.times {
            Some(t) => t[f],
            None => f as f64 / self.fps,
        }
    }

    /// Duration in seconds: the last frame's time for a keyed motion (a glTF clip lasts until
    /// its last key), `F / fps` for an evenly sampled one (BVH's convention: each frame holds
    /// for `1 / fps`).
    pub fn duration(&self) -> f64 {
        match &self.times {
            Some(t) => t.last().copied().unwrap_or(0.0),
            None => self.num_frames() as f64 / self.fps,
        }
    }
}

/// The BVH layout that writes an ASF/AMC motion with identical joint positions: every joint
/// keeps its rest offset `direction_parent · length_parent` as OFFSET, its local rotation
/// `C · M · C⁻¹` becomes three Euler channels (`Zrotation Yrotation Xrotation`), joints that
/// translate (the root, bones with `tx ty tz` or a parent with `l`) get position channels,
/// and the leaf bones' ends become `End Site`s.
pub fn acclaim_to_bvh(acclaim: &Acclaim) -> BvhLayout {
    let mut layout = BvhLayout::default_for(&acclaim.motion);
    layout.end_sites = acclaim.asf.leaf_ends(acclaim.unit_scale);
    layout
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename,
/// so readers never see a half-written file and a failure leaves any old file intact.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::atomic::write_bytes_atomic(path, bytes)
}
