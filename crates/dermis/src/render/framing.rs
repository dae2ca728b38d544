//! Framing a clip for a preview: the camera and the floor that fit every frame of it, computed
//! once here for every caller (the Python previews pass only the vertices).
//!
//! - **Bounds**: each frame's axis-aligned bounding box; the clip's box is their union, and the
//!   *body radius* is the largest per-frame half-diagonal (the size of the figure itself, not of
//!   the ground it covers).
//! - **Camera** ([`Framing`]): `Fixed` frames the clip's box from one place (its half-diagonal
//!   as the radius, [`Camera::framing`]); `Follow` frames the body radius at the same distance
//!   in every frame and aims at each frame's box centre, for motions that travel.
//! - **Floor** ([`Floor::spanning`]): under the clip's lowest vertex (or a given height), centred
//!   under the clip's box, reaching its horizontal half-diagonal plus [`FLOOR_MARGIN`] body
//!   radii, with checkers sized to the body.

use glam::Vec3;

use super::{Camera, Floor};
use crate::error::{Error, Result};

/// How far the floor disc reaches beyond the ground a clip covers, in body radii: enough that
/// the disc's faded rim (its outer 30%) lies outside a camera framing the body.
pub const FLOOR_MARGIN: f32 = 2.5;

/// How a preview camera follows a clip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Framing {
    /// One camera framing every frame of the clip.
    Fixed,
    /// The same distance and direction in every frame, aimed at the frame's bounding-box centre.
    Follow,
}

impl Framing {
    /// `"fixed"` or `"follow"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "fixed" => Ok(Framing::Fixed),
            "follow" => Ok(Framing::Follow),
            _ => Err(Error::invalid("preview", format!("camera must be 'fixed' or 'follow', got '{name}'"))),
        }
    }
}

/// Per-frame bounding boxes of a clip of `F` frames.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipBounds {
    /// Lowest corner of each frame's box `[F]`.
    pub lo: Vec<Vec3>,
    /// Highest corner of each frame's box `[F]`.
    pub hi: Vec<Vec3>,
}

impl ClipBounds {
    /// The boxes of `positions` `[F * n]` (frame-major, `n = positions.len() / frames`). A NaN
    /// coordinate makes that coordinate of its frame's box NaN (as numpy's `min`/`max` do).
    ///
    /// # Errors
    /// [`Error::Invalid`] when there is no frame or a frame has no vertex.
    pub fn of(positions: &[Vec3], frames: usize) -> Result<Self> {
        if frames == 0 || positions.is_empty() || !positions.len().is_multiple_of(frames) {
            return Err(Error::invalid("preview vertices", format!("{} vertices do not split into {frames} non-empty frames", positions.len())));
        }
        let n = positions.len() / frames;
        let (mut lo, mut hi) = (Vec::with_capacity(frames), Vec::with_capacity(frames));
        for frame in positions.chunks_exact(n) {
            let (mut l, mut h) = (frame[0].to_array(), frame[0].to_array());
            for p in frame {
                for c in 0..3 {
                    let x = p[c];
                    // `x < NaN` is false, so a NaN, once in, stays.
                    if x.is_nan() || x < l[c] {
                        l[c] = if l[c].is_nan() { l[c] } else { x };
                    }
                    if x.is_nan() || x > h[c] {
                        h[c] = if h[c].is_nan() { h[c] } else { x };
                    }
                }
            }
            lo.push(Vec3::from(l));
            hi.push(Vec3::from(h));
        }
        Ok(ClipBounds { lo, hi })
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.lo.len()
    }

    /// The clip's box: the union of the frames' boxes, `(lo, hi)`.
    pub fn clip_box(&self) -> (Vec3, Vec3) {
        let lo = self.lo.iter().fold(Vec3::splat(f32::INFINITY), |a, b| a.min(*b));
        let hi = self.hi.iter().fold(Vec3::splat(f32::NEG_INFINITY), |a, b| a.max(*b));
        (lo, hi)
    }

    /// The largest per-frame half-diagonal: the size of the figure itself.
    pub fn body_radius(&self) -> f32 {
        self.lo.iter().zip(&self.hi).map(|(l, h)| (*h - *l).length() / 2.0).fold(0.0, f32::max)
    }

    /// The preview cameras (module docs): `[1]` for [`Framing::Fixed`], `[F]` for
    /// [`Framing::Follow`]; directions in degrees as in [`Camera::framing`], `aspect` the image
    /// width over its height.
    pub fn cameras(&self, framing: Framing, azimuth_deg: f32, elevation_deg: f32, fov_y_deg: f32, aspect: f32) -> Vec<Camera> {
        let frame = |center: Vec3, radius: f32| Camera::framing(center, radius, azimuth_deg, elevation_deg, fov_y_deg, aspect);
        match framing {
            Framing::Fixed => {
                let (lo, hi) = self.clip_box();
                vec![frame((lo + hi) / 2.0, (hi - lo).length() / 2.0)]
            }
            Framing::Follow => {
                let radius = self.body_radius();
                self.lo.iter().zip(&self.hi).map(|(l, h)| frame((*l + *h) / 2.0, radius)).collect()
            }
        }
    }

    /// The floor under the clip (module docs): at `height`, or under its lowest vertex.
    pub fn floor(&self, height: Option<f32>) -> Floor {
        let (lo, hi) = self.clip_box();
        let reach = Vec3::new(hi.x - lo.x, 0.0, hi.z - lo.z).length() / 2.0;
        Floor::spanning(height.unwrap_or(lo.y), (lo + hi) / 2.0, reach, self.body_radius())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_cameras_and_floor_of_a_travelling_box() {
        // A unit cube moving 1 m along +X per frame, 3 frames.
        let cube: Vec<Vec3> = (0..8).map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32)).collect();
        let clip: Vec<Vec3> = (0..3).flat_map(|f| cube.iter().map(move |p| *p + Vec3::X * f as f32)).collect();
        let b = ClipBounds::of(&clip, 3).unwrap();
        assert_eq!(b.clip_box(), (Vec3::ZERO, Vec3::new(3.0, 1.0, 1.0)));
        assert!((b.body_radius() - 3f32.sqrt() / 2.0).abs() < 1e-6);
        let fixed = b.cameras(Framing::Fixed, 30.0, 15.0, 40.0, 4.0 / 3.0);
        assert_eq!(fixed.len(), 1);
        assert_eq!(fixed[0].target, Vec3::new(1.5, 0.5, 0.5));
        let follow = b.cameras(Framing::Follow, 30.0, 15.0, 40.0, 4.0 / 3.0);
        assert_eq!(follow.len(), 3);
        for (f, c) in follow.iter().enumerate() {
            assert_eq!(c.target, Vec3::new(0.5 + f as f32, 0.5, 0.5));
            assert!(((c.eye - c.target) - (follow[0].eye - follow[0].target)).length() < 1e-5);
        }
        let floor = b.floor(None);
        assert_eq!((floor.height, floor.center), (0.0, [1.5, 0.5]));
        assert!((floor.radius - (10f32.sqrt() / 2.0 + FLOOR_MARGIN * b.body_radius())).abs() < 1e-5);
        assert_eq!(b.floor(Some(-0.25)).height, -0.25);
        assert!(Framing::from_name("orbit").unwrap_err().to_string().contains("camera must be 'fixed' or 'follow'"));
        assert!(ClipBounds::of(&[], 1).is_err());
    }
}
