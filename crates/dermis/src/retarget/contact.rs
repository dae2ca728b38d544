//! Floor contact (module docs of [`super`], step 7): after the ground offset, the root is
//! raised per frame just enough that no point of the feet goes below the rest floor, smoothed
//! over time so that it does not pop.
//!
//! The points of the feet are the bind-pose skin vertices that follow the feet (at least half
//! their weight on a floor bone's first joint, a toeless foot, or their descendants, the
//! toes), skinned exactly as the mesh is (linear blend of the retarget's skinning
//! transforms); a character without weights uses those joints. The rest floor is the lowest of
//! those points in the bind pose. Rigs without a ball-of-foot joint (CesiumMan, Quaternius's
//! toeless IK feet) need it: their rigid forefoot tips into the floor when the walk rolls over
//! the toes, or the motion kneels on pointed feet.

use glam::DMat4;

use crate::character::Character;
use crate::error::Result;

/// Half-width of the smoothing window of the lift, in seconds.
pub const CONTACT_SMOOTHING_S: f64 = 0.1;

/// What the feet touch the floor with: skin vertices `(vertex, [(joint, weight)])` or, without
/// weights, joints; and the rest floor height.
pub(crate) struct FootPoints {
    skin: Vec<Vec<(usize, f64)>>,
    positions: Vec<[f64; 3]>,
    joints: Vec<usize>,
    floor: f64,
}

impl FootPoints {
    /// The points of the feet at the character joints `feet` (floor bones' first joints and
    /// toeless feet) and below them.
    /// Validates the character's weights against its mesh and skeleton.
    pub(crate) fn new(character: &Character, feet: &[usize]) -> Result<FootPoints> {
        if feet.is_empty() {
            return Ok(FootPoints::none());
        }
        let sk = &character.skeleton;
        let nt = sk.len();
        // A joint belongs to a foot when it is a foot or a descendant (topological order).
        let mut in_foot = vec![false; nt];
        for j in 0..nt {
            in_foot[j] = feet.contains(&j) || sk.parents[j].is_some_and(|p| in_foot[p]);
        }
        let (mut skin, mut positions) = (Vec::new(), Vec::new());
        if let Some(w) = &character.weights {
            w.validate(nt)?;
            let k = w.k;
            if w.indices.len() == character.mesh.positions.len() * k {
                for (v, p) in character.mesh.positions.iter().enumerate() {
                    let infl: Vec<(usize, f64)> = (0..k).map(|i| (w.indices[v * k + i] as usize, w.values[v * k + i] as f64)).filter(|&(_, x)| x != 0.0).collect();
                    let on_foot: f64 = infl.iter().filter(|&&(j, _)| in_foot[j]).map(|&(_, x)| x).sum();
                    if on_foot >= 0.5 && p.is_finite() {
                        skin.push(infl);
                        positions.push([p.x as f64, p.y as f64, p.z as f64]);
                    }
                }
            }
        }
        if !skin.is_empty() {
            let floor = positions.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
            return Ok(FootPoints { skin, positions, joints: Vec::new(), floor });
        }
        let joints: Vec<usize> = (0..nt).filter(|&j| in_foot[j]).collect();
        let rest = sk.rest_positions();
        let floor = joints.iter().map(|&j| rest[j].y).fold(f64::MAX, f64::min);
        Ok(FootPoints { skin, positions, joints, floor })
    }

    /// No points: a lift of zero.
    pub(crate) fn none() -> FootPoints {
        FootPoints { skin: Vec::new(), positions: Vec::new(), joints: Vec::new(), floor: f64::MIN }
    }

    /// The lowest height any point of the feet reaches in one frame, from its world
    /// transforms `world` `[J]` and skinning transforms `skinning` `[J]`.
    fn lowest(&self, world: &[DMat4], skinning: &[DMat4]) -> f64 {
        let skinned = self.skin.iter().zip(&self.positions).map(|(infl, p)| {
            infl.iter()
                .map(|&(j, w)| {
                    let m = &skinning[j];
                    w * (m.x_axis.y * p[0] + m.y_axis.y * p[1] + m.z_axis.y * p[2] + m.w_axis.y)
                })
                .sum::<f64>()
        });
        let joints = self.joints.iter().map(|&j| world[j].w_axis.y);
        skinned.chain(joints).fold(f64::MAX, f64::min)
    }

    /// The lift of the root per frame `[F]` (along +Y, never negative) that keeps every point
    /// of the feet at or above the rest floor, for the posed `world` and `skinning` `[F·J]`.
    ///
    /// The frames' deficits below the floor are dilated (running maximum) and then averaged
    /// over the same window of `±r` frames (`r` = [`CONTACT_SMOOTHING_S`] at `fps`): every
    /// frame of the average's window holds at least the frame's own deficit, so the smoothed
    /// lift still covers it, and it ramps in and out linearly instead of popping.
    pub(crate) fn lift(&self, world: &[DMat4], skinning: &[DMat4], nt: usize, fps: f64) -> Vec<f64> {
        let deficit: Vec<f64> = world.chunks_exact(nt).zip(skinning.chunks_exact(nt)).map(|(w, s)| (self.floor - self.lowest(w, s)).max(0.0)).collect();
        let frames = deficit.len();
        let r = if fps.is_finite() && fps > 0.0 { (CONTACT_SMOOTHING_S * fps).round().min(frames as f64) as usize } else { 0 };
        smooth_cover(&deficit, r)
    }
}

/// Running maximum over `±r` then running mean over `±r` (window clipped at the ends): a
/// smooth curve at or above `x` everywhere.
fn smooth_cover(x: &[f64], r: usize) -> Vec<f64> {
    let n = x.len();
    let window = |f: usize| f.saturating_sub(r)..(f + r + 1).min(n);
    let dilated: Vec<f64> = (0..n).map(|f| x[window(f)].iter().copied().fold(0.0, f64::max)).collect();
    (0..n).map(|f| dilated[window(f)].iter().sum::<f64>() / window(f).len() as f64).collect()
}

#[cfg(test)]
mod tests {
    use super::smooth_cover;

    #[test]
    fn smoothed_lift_covers_and_ramps() {
        let mut x = vec![0.0; 41];
        x[20] = 1.0;
        x[21] = 0.5;
        let y = smooth_cover(&x, 5);
        assert!(y.iter().zip(&x).all(|(y, x)| y >= x));
        // No jump bigger than one window step: 1 / (2r + 1).
        assert!(y.windows(2).all(|w| (w[1] - w[0]).abs() <= 1.0 / 11.0 + 1e-12));
        assert_eq!(y[0], 0.0);
        assert_eq!(smooth_cover(&x, 0), x);
        assert!(smooth_cover(&[], 3).is_empty());
    }
}
