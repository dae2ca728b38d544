//! The triangle pass: vertex shading, clipping against the near plane and a guard band,
//! snapping to fixed point, binning into bands and scan conversion with integer edge functions;
//! and [`render_validated`], which runs one frame (triangles, then the floor pass of
//! [`super::floor`]) band by band. Everything here runs on validated input and neither fails nor
//! allocates once the scratch buffers have grown to the frame size.

use glam::{Vec3, Vec4Swizzles};
use rayon::prelude::*;

use super::floor::{self, FloorPass};
use super::{to_rgb8, view_matrix, Camera, RenderOptions, BAND_ROWS};

/// Sub-pixel precision of snapped vertices: 1/256 pixel.
const SUB_BITS: u32 = 8;
const SUB: i64 = 1 << SUB_BITS;
const HALF: i64 = SUB / 2;

/// A vertex in view space: `p.z` is the distance in front of the eye (positive ahead), `c` the
/// shaded colour.
#[derive(Debug, Clone, Copy, Default)]
struct ViewVert {
    p: Vec3,
    c: Vec3,
}

/// A vertex inside the clip volume, projected once for all the triangles that share it: snapped
/// screen coordinates, `1/z` and colour `/ z`.
#[derive(Debug, Clone, Copy, Default)]
struct ScreenVert {
    x: i64,
    y: i64,
    iz: f32,
    cz: Vec3,
}

impl ScreenVert {
    fn new(v: &ViewVert, proj: &Projection) -> Self {
        let (x, y) = proj.snap(v.p);
        ScreenVert { x, y, iz: 1.0 / v.p.z, cz: v.c / v.p.z }
    }
}

/// A triangle ready for scan conversion: snapped screen coordinates with positive area
/// (clockwise on the y-down screen), its pixel bounding box, and what is interpolated.
#[derive(Debug, Clone, Copy)]
struct Tri {
    x: [i64; 3],
    y: [i64; 3],
    min_px: i32,
    max_px: i32,
    min_py: i32,
    max_py: i32,
    inv_area: f32,
    /// `1/z` at each vertex.
    iz: [f32; 3],
    /// colour `/ z` at each vertex.
    cz: [Vec3; 3],
}

/// Buffers reused from frame to frame by one worker.
#[derive(Default)]
pub(super) struct Scratch {
    normals: Vec<Vec3>,
    verts: Vec<ViewVert>,
    outcodes: Vec<u8>,
    /// Projections of the vertices whose outcode is 0 (the others are left stale).
    screen: Vec<ScreenVert>,
    tris: Vec<Tri>,
    /// The triangles touching each band, in triangle order: band `b` draws
    /// `tris[band_tris[band_start[b]..band_start[b + 1]]]`.
    band_start: Vec<u32>,
    band_tris: Vec<u32>,
    depth: Vec<f32>,
    shadow: Vec<f32>,
    shadow_tmp: Vec<f32>,
}

/// Constants of one frame's projection.
pub(super) struct Projection {
    pub(super) focal: f32,
    pub(super) cx: f32,
    pub(super) cy: f32,
    guard: f32,
    pub(super) near: f32,
    width: i32,
    height: i32,
    cull: bool,
}

impl Projection {
    /// Bit `i` set when the view-space point is outside clip plane `i` (see [`Self::plane`]).
    fn outcode(&self, p: Vec3) -> u8 {
        (0..5).fold(0u8, |code, i| code | (((self.plane(i, p) < 0.0) as u8) << i))
    }

    /// Signed distance-like value of `p` to plane `i`, `>= 0` inside: 0 the near plane, 1–4 the
    /// left/right/top/bottom sides of a guard band `guard` pixels wide around the image (far
    /// enough that clipping rarely happens, near enough to bound the fixed-point coordinates).
    fn plane(&self, i: usize, p: Vec3) -> f32 {
        let (sx, sy) = (self.cx + self.guard, self.cy + self.guard);
        match i {
            0 => p.z - self.near,
            1 => sx * p.z + self.focal * p.x,
            2 => sx * p.z - self.focal * p.x,
            3 => sy * p.z - self.focal * p.y,
            _ => sy * p.z + self.focal * p.y,
        }
    }

    /// Snapped screen coordinates of a view-space point in front of the eye.
    fn snap(&self, p: Vec3) -> (i64, i64) {
        let sx = self.cx + self.focal * p.x / p.z;
        let sy = self.cy - self.focal * p.y / p.z;
        (round_i(sx * SUB as f32), round_i(sy * SUB as f32))
    }
}

/// `x.round() as i64` (halves away from zero) without the library call that `f32::round` becomes
/// on baseline x86-64. Exact: `x - trunc(x)` is representable for every finite `f32`.
#[inline]
fn round_i(x: f32) -> i64 {
    let i = x as i64; // truncates toward zero
    let frac = x - i as f32;
    i + (frac >= 0.5) as i64 - (frac <= -0.5) as i64
}

/// Edge function of the directed edge `a → b` at `p` (fixed point): positive on the inner side
/// of a positive-area triangle.
#[inline]
fn edge(ax: i64, ay: i64, bx: i64, by: i64, px: i64, py: i64) -> i64 {
    (bx - ax) * (py - ay) - (by - ay) * (px - ax)
}

/// 0 for a top or left edge (pixels exactly on it are drawn), −1 otherwise (they are not):
/// the top-left rule, for positive-area triangles on the y-down screen.
#[inline]
fn fill_bias(ax: i64, ay: i64, bx: i64, by: i64) -> i64 {
    let (dx, dy) = (bx - ax, by - ay);
    if (dy == 0 && dx > 0) || dy < 0 {
        0
    } else {
        -1
    }
}

/// The projection of `camera` onto an image of `options`' size.
pub(super) fn projection(camera: &Camera, options: &RenderOptions) -> Projection {
    let (w, h) = (options.width, options.height);
    let focal = (h as f32 * 0.5) / (camera.fov_y_deg.to_radians() * 0.5).tan();
    Projection {
        focal,
        cx: w as f32 * 0.5,
        cy: h as f32 * 0.5,
        guard: w.max(h) as f32,
        near: camera.near,
        width: w as i32,
        height: h as i32,
        cull: options.cull_backfaces,
    }
}

/// Renders one frame of validated input into `image` (`width * height * 3` bytes).
pub(super) fn render_validated(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    colors: &[Vec3],
    camera: &Camera,
    options: &RenderOptions,
    scratch: &mut Scratch,
    image: &mut [u8],
) {
    let (w, h) = (options.width, options.height);
    let proj = projection(camera, options);

    shade_vertices(positions, faces, colors, camera, options, scratch);
    setup_triangles(faces, &proj, scratch);
    let shadow_cells = match options.floor.as_ref().filter(|f| f.shadow > 0.0) {
        Some(floor) => floor::build_shadow(positions, floor, &mut scratch.shadow, &mut scratch.shadow_tmp),
        None => None,
    };

    scratch.depth.clear();
    scratch.depth.resize(w * h, 0.0);
    let background = to_rgb8(options.background);
    let floor = options.floor.as_ref().map(|floor| {
        let fp = FloorPass::new(floor, camera, &proj, options.background, &scratch.shadow, shadow_cells);
        let layer = floor::floor_layer(&fp, camera, options);
        (fp, layer)
    });
    let (tris, band_start, band_tris) = (&scratch.tris, &scratch.band_start, &scratch.band_tris);
    image.par_chunks_mut(BAND_ROWS * w * 3).zip(scratch.depth.par_chunks_mut(BAND_ROWS * w)).enumerate().for_each(|(band, (rgb, depth))| {
        let y0 = band * BAND_ROWS;
        let y1 = y0 + depth.len() / w;
        let (first, rest) = rgb.split_at_mut(3 * w);
        for px in first.chunks_exact_mut(3) {
            px.copy_from_slice(&background);
        }
        for row in rest.chunks_exact_mut(3 * w) {
            row.copy_from_slice(first);
        }
        for &i in &band_tris[band_start[band] as usize..band_start[band + 1] as usize] {
            raster_triangle(&tris[i as usize], y0, y1, w, depth, rgb);
        }
        if let Some((fp, layer)) = &floor {
            fp.composite(layer, y0, y1, w, depth, rgb);
        }
    });
}

/// Vertex normals (area-weighted face normals), Lambert shading, view transform and outcodes.
fn shade_vertices(positions: &[Vec3], faces: &[[u32; 3]], colors: &[Vec3], camera: &Camera, options: &RenderOptions, s: &mut Scratch) {
    // Not mesh::vertex_normals_into: its f64 sums move a few pixels by ±1, it gives +Y where faces cancel, and it allocates.
    s.normals.clear();
    s.normals.resize(positions.len(), Vec3::ZERO);
    for f in faces {
        let [a, b, c] = f.map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in f {
            s.normals[i as usize] += n;
        }
    }
    let view = view_matrix(camera);
    let lights = &options.lights;
    let fill_dir = lights.fill_dir.normalize_or_zero();
    s.verts.clear();
    s.verts.extend(positions.iter().zip(&s.normals).zip(colors).map(|((&p, &n), &c)| {
        let n = n.normalize_or_zero();
        let to_eye = (camera.eye - p).normalize_or_zero();
        let light = lights.ambient + lights.headlight * n.dot(to_eye).abs() + lights.fill * n.dot(fill_dir).max(0.0);
        let v = (view * p.extend(1.0)).xyz();
        ViewVert { p: Vec3::new(v.x, v.y, -v.z), c: c * light }
    }));
}

/// Culls, clips and snaps every face into `s.tris`, in face order.
fn setup_triangles(faces: &[[u32; 3]], proj: &Projection, s: &mut Scratch) {
    s.outcodes.clear();
    s.outcodes.extend(s.verts.iter().map(|v| proj.outcode(v.p)));
    s.screen.clear();
    s.screen.extend(s.verts.iter().zip(&s.outcodes).map(|(v, &code)| if code == 0 { ScreenVert::new(v, proj) } else { ScreenVert::default() }));
    s.tris.clear();
    for f in faces {
        let [i0, i1, i2] = f.map(|i| i as usize);
        let codes = [s.outcodes[i0], s.outcodes[i1], s.outcodes[i2]];
        if codes[0] & codes[1] & codes[2] != 0 {
            continue; // wholly outside one plane
        }
        if codes[0] | codes[1] | codes[2] == 0 {
            push_triangle([s.screen[i0], s.screen[i1], s.screen[i2]], proj, &mut s.tris);
        } else {
            let mut poly = [ViewVert::default(); 9];
            let count = clip_polygon(&[s.verts[i0], s.verts[i1], s.verts[i2]], proj, &mut poly);
            for k in 1..count.saturating_sub(1) {
                let corners = [poly[0], poly[k], poly[k + 1]].map(|v| ScreenVert::new(&v, proj));
                push_triangle(corners, proj, &mut s.tris);
            }
        }
    }
    bin_triangles(&s.tris, proj.height as usize, &mut s.band_start, &mut s.band_tris);
}

/// Lists the triangles touching each band of [`BAND_ROWS`] rows, in triangle order, so that a
/// band visits only its own triangles: band `b` gets `list[start[b]..start[b + 1]]`.
fn bin_triangles(tris: &[Tri], height: usize, start: &mut Vec<u32>, list: &mut Vec<u32>) {
    let bands = height.div_ceil(BAND_ROWS);
    let span = |t: &Tri| t.min_py as usize / BAND_ROWS..=t.max_py as usize / BAND_ROWS;
    start.clear();
    start.resize(bands + 1, 0);
    for t in tris {
        for b in span(t) {
            start[b] += 1;
        }
    }
    // Counting sort: running totals make start[b] the end of band b; filling backwards from
    // there leaves it at the band's beginning, with the triangles in increasing order.
    for b in 1..=bands {
        start[b] += start[b - 1];
    }
    list.clear();
    list.resize(start[bands] as usize, 0);
    for (i, t) in tris.iter().enumerate().rev() {
        for b in span(t) {
            start[b] -= 1;
            list[start[b] as usize] = i as u32;
        }
    }
}

/// Sutherland–Hodgman clipping of a triangle against the five planes of [`Projection::plane`].
/// Writes the clipped convex polygon into `out` and returns its vertex count (0 to 8).
fn clip_polygon(tri: &[ViewVert; 3], proj: &Projection, out: &mut [ViewVert; 9]) -> usize {
    let mut a = [ViewVert::default(); 9];
    a[..3].copy_from_slice(tri);
    let mut n = 3;
    let mut b = [ViewVert::default(); 9];
    for plane in 0..5 {
        let mut m = 0;
        for i in 0..n {
            let (p, q) = (a[i], a[(i + 1) % n]);
            let (dp, dq) = (proj.plane(plane, p.p), proj.plane(plane, q.p));
            if dp >= 0.0 {
                b[m] = p;
                m += 1;
            }
            if (dp >= 0.0) != (dq >= 0.0) {
                let t = dp / (dp - dq);
                b[m] = ViewVert { p: p.p.lerp(q.p, t), c: p.c.lerp(q.c, t) };
                m += 1;
            }
        }
        a = b;
        n = m;
        if n < 3 {
            return 0;
        }
    }
    out[..n].copy_from_slice(&a[..n]);
    n
}

/// Appends a projected triangle (inside the clip volume) unless it faces away or covers no pixel.
fn push_triangle(tri: [ScreenVert; 3], proj: &Projection, tris: &mut Vec<Tri>) {
    let snapped = tri.map(|v| (v.x, v.y));
    let [(x0, y0), (x1, y1), (x2, y2)] = snapped;
    let area = edge(x0, y0, x1, y1, x2, y2);
    // Counter-clockwise in the world is negative on the y-down screen: front faces.
    let order = match area {
        0 => return,
        a if a < 0 => [0, 2, 1],
        _ if proj.cull => return,
        _ => [0, 1, 2],
    };
    let x = order.map(|i| snapped[i].0);
    let y = order.map(|i| snapped[i].1);
    let pix = |v: i64| (v - HALF).div_euclid(SUB); // last pixel whose centre is <= v
    let pix_up = |v: i64| (v - HALF + SUB - 1).div_euclid(SUB); // first pixel whose centre is >= v
    let min_px = pix_up(*x.iter().min().unwrap_or(&0)).max(0);
    let max_px = pix(*x.iter().max().unwrap_or(&0)).min(proj.width as i64 - 1);
    let min_py = pix_up(*y.iter().min().unwrap_or(&0)).max(0);
    let max_py = pix(*y.iter().max().unwrap_or(&0)).min(proj.height as i64 - 1);
    if min_px > max_px || min_py > max_py {
        return; // covers no pixel centre
    }
    tris.push(Tri {
        x,
        y,
        min_px: min_px as i32,
        max_px: max_px as i32,
        min_py: min_py as i32,
        max_py: max_py as i32,
        inv_area: 1.0 / area.abs() as f32,
        iz: order.map(|i| tri[i].iz),
        cz: order.map(|i| tri[i].cz),
    });
}

/// Scan-converts one triangle into the rows `y0..y1` of a band (`depth` and `rgb` hold only
/// those rows). Pixel centres are sampled; depth is `1/z`, larger is nearer, ties keep the
/// earlier triangle.
fn raster_triangle(t: &Tri, y0: usize, y1: usize, width: usize, depth: &mut [f32], rgb: &mut [u8]) {
    let row_start = t.min_py.max(y0 as i32);
    let row_end = t.max_py.min(y1 as i32 - 1);
    let [x0, x1, x2] = t.x;
    let [ya, yb, yc] = t.y;
    // Edge k is the one opposite vertex k.
    let edges = [(x1, yb, x2, yc), (x2, yc, x0, ya), (x0, ya, x1, yb)];
    let bias = edges.map(|(ax, ay, bx, by)| fill_bias(ax, ay, bx, by));
    let step_x = edges.map(|(_, ay, _, by)| -(by - ay) * SUB);
    let px_start = t.min_px as i64 * SUB + HALF;
    for py in row_start..=row_end {
        let pcy = py as i64 * SUB + HALF;
        let mut w = edges.map(|(ax, ay, bx, by)| edge(ax, ay, bx, by, px_start, pcy));
        let row = (py as usize - y0) * width;
        for px in t.min_px..=t.max_px {
            if (w[0] + bias[0]) | (w[1] + bias[1]) | (w[2] + bias[2]) >= 0 {
                let l = w.map(|e| e as f32 * t.inv_area);
                let iz = l[0] * t.iz[0] + l[1] * t.iz[1] + l[2] * t.iz[2];
                let idx = row + px as usize;
                if iz > depth[idx] {
                    depth[idx] = iz;
                    let c = (t.cz[0] * l[0] + t.cz[1] * l[1] + t.cz[2] * l[2]) / iz;
                    rgb[3 * idx..3 * idx + 3].copy_from_slice(&to_rgb8(c));
                }
            }
            w[0] += step_x[0];
            w[1] += step_x[1];
            w[2] += step_x[2];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_i_matches_round() {
        let mut values = vec![0.0f32, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999997, -0.49999997, 8388607.5, -8388607.5, 8388608.0, 1e9, -1e9];
        values.extend((-4000..4000).map(|i| i as f32 * 0.125 + 0.0625 * (i % 3) as f32));
        values.extend((0..2000).map(|i| (i as f32 * 0.7371).sin() * 300_000.0));
        for x in values {
            assert_eq!(round_i(x), x.round() as i64, "x = {x}");
        }
    }

    fn tri(min_py: i32, max_py: i32) -> Tri {
        Tri { x: [0; 3], y: [0; 3], min_px: 0, max_px: 0, min_py, max_py, inv_area: 1.0, iz: [1.0; 3], cz: [Vec3::ZERO; 3] }
    }

    #[test]
    fn bins_hold_every_overlapping_triangle_in_order() {
        let height = 100; // 7 bands, the last one short
        let tris: Vec<Tri> = (0..300).map(|i| (i * 37 % height, (i * 37 % height + i * 13 % 40).min(height - 1))).map(|(a, b)| tri(a as i32, b as i32)).collect();
        let (mut start, mut list) = (vec![], vec![]);
        bin_triangles(&tris, height, &mut start, &mut list);
        assert_eq!(start.len(), height.div_ceil(BAND_ROWS) + 1);
        for b in 0..height.div_ceil(BAND_ROWS) {
            let (y0, y1) = ((b * BAND_ROWS) as i32, ((b + 1) * BAND_ROWS).min(height) as i32);
            let expected: Vec<u32> = (0..tris.len() as u32).filter(|&i| tris[i as usize].max_py >= y0 && tris[i as usize].min_py < y1).collect();
            assert_eq!(&list[start[b] as usize..start[b + 1] as usize], &expected[..], "band {b}");
        }
    }
}
