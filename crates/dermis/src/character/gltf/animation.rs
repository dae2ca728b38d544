//! Animation channels (translation, rotation, scale; LINEAR, STEP, CUBICSPLINE) sampled into
//! [`Motion`]s on the skin's skeleton at the animation's key rate.

use std::collections::HashMap;

use glam::{DMat4, DQuat, DVec3};
use gltf::accessor::Dimensions;
use gltf::animation::{Interpolation, Property};

use super::buffers::Ctx;
use super::scene::{trs, JointNode};
use super::MAX_FRAME_VALUES;
use crate::error::Result;
use crate::motion::Motion;
use crate::skeleton::Skeleton;

/// One channel's keys: times, and values `[keys · width]` (CUBICSPLINE: `[keys · 3 · width]`,
/// in-tangent, value, out-tangent).
struct Track {
    times: Vec<f64>,
    values: Vec<f64>,
    width: usize,
    interpolation: Interpolation,
}

impl Track {
    /// Value at time `t`, clamped to the first and last keys.
    fn sample(&self, t: f64, out: &mut [f64]) {
        let w = self.width;
        let cubic = self.interpolation == Interpolation::CubicSpline;
        let value = |k: usize, c: usize| if cubic { self.values[(3 * k + 1) * w + c] } else { self.values[k * w + c] };
        let last = self.times.len() - 1;
        if t <= self.times[0] || last == 0 {
            (0..w).for_each(|c| out[c] = value(0, c));
            return;
        }
        if t >= self.times[last] {
            (0..w).for_each(|c| out[c] = value(last, c));
            return;
        }
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let dt = t1 - t0;
        let u = (t - t0) / dt;
        match self.interpolation {
            Interpolation::Step => (0..w).for_each(|c| out[c] = value(k, c)),
            Interpolation::Linear => {
                if w == 4 {
                    let q0 = DQuat::from_xyzw(value(k, 0), value(k, 1), value(k, 2), value(k, 3));
                    let q1 = DQuat::from_xyzw(value(k + 1, 0), value(k + 1, 1), value(k + 1, 2), value(k + 1, 3));
                    let q = q0.normalize().slerp(q1.normalize(), u);
                    out[..4].copy_from_slice(&q.to_array());
                } else {
                    (0..w).for_each(|c| out[c] = value(k, c) * (1.0 - u) + value(k + 1, c) * u);
                }
            }
            Interpolation::CubicSpline => {
                let (u2, u3) = (u * u, u * u * u);
                for c in 0..w {
                    let p0 = value(k, c);
                    let m0 = self.values[(3 * k + 2) * w + c] * dt; // out-tangent of k
                    let p1 = value(k + 1, c);
                    let m1 = self.values[(3 * (k + 1)) * w + c] * dt; // in-tangent of k+1
                    out[c] = (2.0 * u3 - 3.0 * u2 + 1.0) * p0 + (u3 - 2.0 * u2 + u) * m0 + (-2.0 * u3 + 3.0 * u2) * p1 + (u3 - u2) * m1;
                }
            }
        }
    }
}

/// Samples one animation on the skeleton, or `None` when it moves no node the skeleton uses.
pub(super) fn sample_animation(
    ctx: &Ctx,
    anim: &gltf::Animation,
    rest: &[DMat4],
    joints: &[JointNode],
    skeleton: &Skeleton,
    _fps: Option<f64>,
) -> Result<Option<Motion>> {
    // Per node: translation, rotation, scale tracks.
    let mut tracks: HashMap<usize, [Option<Track>; 3]> = HashMap::new();
    for ch in anim.channels() {
        let what = format!("animations[{}].channels[{}]", anim.index(), ch.index());
        let slot = match ch.target().property() {
            Property::Translation => 0,
            Property::Rotation => 1,
            Property::Scale => 2,
            Property::MorphTargetWeights => continue,
        };
        let width = if slot == 1 { 4 } else { 3 };
        let sampler = ch.sampler();
        let at = format!("/animations/{}/samplers/{}", anim.index(), sampler.index());
        let (input_at, output_at) = (format!("{at}/input"), format!("{at}/output"));
        let times = ctx.read_as(&sampler.input(), Dimensions::Scalar, &format!("{what} input"))?;
        let dims = if width == 4 { Dimensions::Vec4 } else { Dimensions::Vec3 };
        let values = ctx.read_as(&sampler.output(), dims, &format!("{what} output"))?;
        let interpolation = sampler.interpolation();
        if times.is_empty() {
            return Err(ctx.err(&input_at, format!("{what}: the sampler has no keys")));
        }
        if let Some(i) = times.windows(2).position(|w| !(w[1] > w[0])) {
            return Err(ctx.err(&input_at, format!("{what}: key times must increase (input[{}] = {} after {})", i + 1, times[i + 1], times[i])));
        }
        if times.iter().chain(&values).any(|x| !x.is_finite()) {
            return Err(ctx.err(&at, format!("{what}: key times or values are not finite")));
        }
        let per_key = if interpolation == Interpolation::CubicSpline { 3 * width } else { width };
        if values.len() != times.len() * per_key {
            return Err(ctx.err(&output_at, format!("{what}: {} output values for {} keys ({interpolation:?} needs {per_key} per key)", values.len(), times.len())));
        }
        tracks.entry(ch.target().node().index()).or_insert([None, None, None])[slot] = Some(Track { times, values, width, interpolation });
    }
    let used: std::collections::HashSet<usize> = joints.iter().flat_map(|j| j.folded.iter().copied()).collect();
    tracks.retain(|n, _| used.contains(n));
    if tracks.is_empty() {
        return Ok(None);
    }
    let all_times: Vec<&Vec<f64>> = tracks.values().flat_map(|t| t.iter().flatten().map(|t| &t.times)).collect();
    let t0 = all_times.iter().map(|t| t[0]).fold(f64::INFINITY, f64::min);
    let t1 = all_times.iter().map(|t| *t.last().unwrap()).fold(f64::NEG_INFINITY, f64::max);
    let mut deltas: Vec<f64> = all_times.iter().flat_map(|t| t.windows(2).map(|w| w[1] - w[0])).filter(|d| *d > 1e-9).collect();
    let fps = if deltas.is_empty() {
        30.0
    } else {
        deltas.sort_by(f64::total_cmp);
        let raw = 1.0 / deltas[deltas.len() / 2];
        if (raw - raw.round()).abs() < 1e-3 * raw { raw.round() } else { raw }
    };
    let frames_f = ((t1 - t0) * fps).round() + 1.0;
    let nj = joints.len();
    if !(frames_f.is_finite() && frames_f * nj as f64 <= MAX_FRAME_VALUES as f64 / 16.0) {
        return Err(ctx.err(format!("/animations/{}", anim.index()), format!("animations[{}]: {frames_f} frames at {fps} fps is too long to sample", anim.index())));
    }
    let frames = frames_f as usize;
    let mut local = Vec::with_capacity(frames * nj);
    let mut node_local: HashMap<usize, DMat4> = HashMap::new();
    let mut buf = [0.0f64; 4];
    for f in 0..frames {
        let t = t0 + f as f64 / fps;
        for (&n, trk) in &tracks {
            let (mut s, mut r, mut tr) = rest[n].to_scale_rotation_translation();
            if let Some(k) = &trk[0] {
                k.sample(t, &mut buf);
                tr = DVec3::new(buf[0], buf[1], buf[2]);
            }
            if let Some(k) = &trk[1] {
                k.sample(t, &mut buf);
                r = DQuat::from_array(buf);
            }
            if let Some(k) = &trk[2] {
                k.sample(t, &mut buf);
                s = DVec3::new(buf[0], buf[1], buf[2]);
            }
            node_local.insert(n, trs(tr, r, s));
        }
        for j in joints {
            let m = j.folded.iter().rev().fold(DMat4::IDENTITY, |acc, n| acc * *node_local.get(n).unwrap_or(&rest[*n]));
            local.push(m);
        }
    }
    Ok(Some(Motion { skeleton: skeleton.clone(), fps, local, times: None }))
}
