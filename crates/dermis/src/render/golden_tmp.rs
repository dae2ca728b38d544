//! TEMPORARY byte-identity harness for the raster split (to be removed before commit).
use glam::Vec3;

use super::*;

fn sphere(center: Vec3, r: f32, rings: u32, segments: u32, wobble: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = vec![center + Vec3::Y * r];
    for i in 1..rings {
        let th = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segments {
            let ph = std::f32::consts::TAU * j as f32 / segments as f32;
            let k = (i * 31 + j * 17) as f32;
            let rr = r * (1.0 + wobble * (k * 0.731).sin());
            p.push(center + rr * Vec3::new(th.sin() * ph.cos(), th.cos(), -th.sin() * ph.sin()));
        }
    }
    p.push(center - Vec3::Y * r);
    let last = p.len() as u32 - 1;
    let mut f = vec![];
    let at = |i: u32, j: u32| 1 + (i - 1) * segments + j % segments;
    for j in 0..segments {
        f.push([0, at(1, j), at(1, j + 1)]);
        f.push([last, at(rings - 1, j + 1), at(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            f.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            f.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    (p, f)
}

fn colors(n: usize) -> Vec<Vec3> {
    (0..n).map(|i| Vec3::new((i as f32 * 0.37).sin().abs(), (i as f32 * 0.11).cos().abs(), 0.5 + 0.5 * (i as f32 * 0.05).sin())).collect()
}

#[test]
fn golden_dump() {
    let Ok(path) = std::env::var("GOLDEN_OUT") else { return };
    let mut all: Vec<u8> = vec![];
    let (p, f) = sphere(Vec3::new(0.1, 0.9, -0.2), 0.8, 40, 64, 0.03);
    let c = colors(p.len());
    for (w, h) in [(160, 120), (641, 479)] {
        for (az, el) in [(0.0, 0.0), (35.0, 25.0), (200.0, -10.0), (90.0, 70.0)] {
            for floor in [None, Some(Floor::under(0.05, Vec3::new(0.1, 0.9, -0.2), 1.0)), Some(Floor { shadow: 0.0, ..Floor::spanning(0.0, Vec3::ZERO, 2.0, 1.0) })] {
                for cull in [true, false] {
                    let options = RenderOptions { width: w, height: h, floor, cull_backfaces: cull, ..RenderOptions::default() };
                    let cam = Camera::framing(Vec3::new(0.1, 0.9, -0.2), 1.0, az, el, 40.0, w as f32 / h as f32);
                    all.extend(render_image(&p, &f, &c, &cam, &options).unwrap());
                }
            }
        }
    }
    // Near-plane and guard-band clipping: eye inside / close to the sphere, wide fov.
    for (eye, fov) in [(Vec3::new(0.1, 0.9, 0.5), 100.0), (Vec3::new(0.1, 0.95, -0.2), 60.0), (Vec3::new(3.0, 0.3, 0.0), 170.0)] {
        let options = RenderOptions { width: 200, height: 150, floor: Some(Floor::under(0.0, Vec3::ZERO, 1.5)), cull_backfaces: false, ..RenderOptions::default() };
        let cam = Camera { eye, target: Vec3::new(0.1, 0.9, -0.2) + Vec3::X * 0.01, up: Vec3::Y, fov_y_deg: fov, near: 0.05 };
        all.extend(render_image(&p, &f, &c, &cam, &options).unwrap());
    }
    // Cancelling faces, isolated vertex, degenerate face.
    let q = vec![Vec3::new(-0.5, 0.5, 0.0), Vec3::new(0.5, 0.5, 0.0), Vec3::new(0.0, 1.3, 0.1), Vec3::new(9.0, 9.0, 9.0), Vec3::new(0.2, 0.2, 0.2)];
    let qf = vec![[0, 1, 2], [0, 2, 1], [0, 1, 4], [4, 4, 1]];
    for cull in [true, false] {
        let options = RenderOptions { width: 120, height: 90, floor: Some(Floor::under(0.0, Vec3::ZERO, 1.0)), cull_backfaces: cull, ..RenderOptions::default() };
        let cam = Camera::look_at(Vec3::new(0.3, 0.8, 3.0), Vec3::new(0.0, 0.7, 0.0));
        all.extend(render_image(&q, &qf, &colors(q.len()), &cam, &options).unwrap());
    }
    // Animation: moving mesh, per-frame cameras and a fixed camera.
    let frames = 7;
    let mut pos = vec![];
    for fr in 0..frames {
        pos.extend(p.iter().map(|v| *v + Vec3::new(0.05 * fr as f32, 0.02 * (fr as f32).sin() - 0.3, 0.0)));
    }
    let options = RenderOptions { width: 96, height: 80, floor: Some(Floor::spanning(0.0, Vec3::ZERO, 1.0, 1.0)), ..RenderOptions::default() };
    let cams: Vec<Camera> = (0..frames).map(|fr| Camera::framing(Vec3::new(0.1, 0.7, 0.0), 1.1, fr as f32 * 13.0, 15.0, 40.0, 1.2)).collect();
    for cs in [&cams[..], &cams[..1]] {
        let mut out = vec![0; frames * options.frame_bytes()];
        render_frames(&pos, frames, &f, &c, cs, &options, &mut out).unwrap();
        all.extend(out);
    }
    std::fs::write(path, all).unwrap();
}
