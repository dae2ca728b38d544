//! The floor pass: the checker disc under the mesh, drawn per pixel by intersecting each pixel's
//! ray with the plane, its per-view layer (drawn once per camera and cached), and the contact
//! shadow (a blurred top-down height map of the mesh, rebuilt each frame).
//!
//! Separate from [`super::raster`] because it shares nothing with the triangle pass but the
//! frame's projection and the band's depth buffer: it is a per-pixel pass composited over each
//! band after its triangles, with its own grid, cache and lookups.

use std::sync::{Arc, Mutex};

use glam::Vec3;
use rayon::prelude::*;

use super::raster::{projection, Projection};
use super::{to_rgb8, Camera, Floor, RenderOptions, BAND_ROWS};

/// Cells per side of the contact-shadow grid.
const SHADOW_CELLS: usize = 128;
/// Zero cells stored around the shadow grid on every side, so that lookups just outside it need
/// no bounds checks (a texel's bilinear lookup reaches at most 3 cells past the grid).
const SHADOW_PAD: usize = 4;
/// Cells per side of the stored (padded) shadow grid: cell `(x, z)` of the grid, `x` and `z` in
/// `-PAD..CELLS + PAD`, is at `(z + PAD) * SIDE + x + PAD`.
const SHADOW_SIDE: usize = SHADOW_CELLS + 2 * SHADOW_PAD;
/// [`FloorTexel::cell`] of a texel too far outside the shadow grid to be shadowed.
const NO_CELL: u32 = u32::MAX;

/// What a floor layer depends on: the camera, the floor, the image size and the background.
type FloorKey = (Camera, Floor, usize, usize, Vec3);

/// The floor alone (no mesh, no shadow), as seen by one camera: drawn once and shared by every
/// frame with the same view (a fixed camera), so that each frame only composites it.
pub(super) struct FloorLayer {
    key: FloorKey,
    /// `1/z` of the floor at each pixel, 0 where there is none.
    iz: Vec<f32>,
    /// Colour of the floor without the contact shadow.
    rgb: Vec<u8>,
    /// What the floor's colour at each pixel depends on besides the shadow.
    texels: Vec<FloorTexel>,
    /// Per row, the pixels `[start, end)` outside which there is no floor.
    spans: Vec<[u32; 2]>,
}

/// The floor layer drawn last, kept for the next frame or call with the same view (previews
/// render a clip in batches, and stills one call at a time). A cache cannot change an image:
/// a layer depends only on its key.
static FLOOR_CACHE: Mutex<Option<Arc<FloorLayer>>> = Mutex::new(None);

/// Largest image, in pixels, whose floor layer stays cached between calls (about 70 MB).
const MAX_CACHED_PIXELS: usize = 1920 * 1088;

/// The floor point seen at one pixel, reduced to what its colour needs: the offset `(dx, dz)`
/// from the floor's centre, the fade towards the background at the rim, which checker colour it
/// has, and where its bilinear lookup in the shadow grid falls (the cell at the top left of the
/// four, and the fractions towards the others).
#[derive(Debug, Clone, Copy, Default)]
struct FloorTexel {
    dx: f32,
    dz: f32,
    fade: f32,
    checker: u32,
    /// Index into the padded shadow grid, or [`NO_CELL`].
    cell: u32,
    fx: f32,
    fz: f32,
}

/// Draws the floor layer for `camera` ahead of a clip, so that the frames rendered in parallel
/// find it ready instead of each drawing it. No-op without a floor.
pub(super) fn prepare_floor(camera: &Camera, options: &RenderOptions) {
    if let Some(floor) = &options.floor {
        let fp = FloorPass::new(floor, camera, &projection(camera, options), options.background, &[], None);
        floor_layer(&fp, camera, options);
    }
}

/// The floor layer of this view: the cached one if it matches, else a new one (cached in turn
/// when the image is not too large).
pub(super) fn floor_layer(fp: &FloorPass<'_>, camera: &Camera, options: &RenderOptions) -> Arc<FloorLayer> {
    let (w, h) = (options.width, options.height);
    let key = (*camera, fp.floor, w, h, options.background);
    // A poisoned lock only means another thread panicked while swapping an Arc: the cache
    // still holds a whole layer or none.
    let cache = || FLOOR_CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(layer) = cache().as_ref().filter(|l| l.key == key) {
        return Arc::clone(layer);
    }
    // Drawn without holding the lock: the drawing runs on rayon's pool, whose threads may be
    // waiting for the same lock.
    let layer = Arc::new(draw_floor_layer(fp, key));
    if w * h <= MAX_CACHED_PIXELS {
        *cache() = Some(Arc::clone(&layer));
    }
    layer
}

/// Draws the floor alone (no shadow, no mesh) as seen from the view of `key`.
fn draw_floor_layer(fp: &FloorPass<'_>, key: FloorKey) -> FloorLayer {
    let (_, _, w, h, _) = key;
    let mut iz = vec![0.0; w * h];
    let mut rgb = vec![0; w * h * 3];
    let mut texels = vec![FloorTexel::default(); w * h];
    let unshadowed = FloorPass { shadow: &[], ..*fp };
    iz.par_chunks_mut(BAND_ROWS * w).zip(rgb.par_chunks_mut(BAND_ROWS * w * 3)).zip(texels.par_chunks_mut(BAND_ROWS * w)).enumerate().for_each(|(band, ((iz, rgb), texels))| {
        let y0 = band * BAND_ROWS;
        unshadowed.draw(y0, y0 + iz.len() / w, w, iz, rgb, texels);
    });
    let spans = iz
        .chunks_exact(w)
        .map(|row| match (row.iter().position(|&v| v > 0.0), row.iter().rposition(|&v| v > 0.0)) {
            (Some(a), Some(b)) => [a as u32, b as u32 + 1],
            _ => [0, 0],
        })
        .collect();
    FloorLayer { key, iz, rgb, texels, spans }
}


/// A top-down map of how close the mesh comes to the floor: each cell holds
/// `exp(-height / falloff)` of the lowest vertex above it, blurred; the floor is darkened by it.
/// `grid` and `tmp` become padded grids (see [`SHADOW_SIDE`]); returns the cells that may be
/// non-zero, `[x0, x1, z0, z1]` inclusive, or `None` when no vertex is above the grid.
pub(super) fn build_shadow(positions: &[Vec3], floor: &Floor, grid: &mut Vec<f32>, tmp: &mut Vec<f32>) -> Option<[usize; 4]> {
    let n = SHADOW_CELLS;
    let cell = 2.0 * floor.radius / n as f32;
    let falloff = floor.radius * 0.05;
    grid.clear();
    grid.resize(SHADOW_SIDE * SHADOW_SIDE, 0.0);
    let mut used = [n, 0, n, 0];
    for p in positions {
        let gx = ((p.x - floor.center[0] + floor.radius) / cell).floor();
        let gz = ((p.z - floor.center[1] + floor.radius) / cell).floor();
        if gx >= 0.0 && gz >= 0.0 && (gx as usize) < n && (gz as usize) < n {
            let (x, z) = (gx as usize, gz as usize);
            let v = (-(p.y - floor.height).max(0.0) / falloff).exp();
            let c = &mut grid[shadow_index(x, z)];
            *c = c.max(v); // max: independent of vertex order
            used = [used[0].min(x), used[1].max(x), used[2].min(z), used[3].max(z)];
        }
    }
    if used[0] > used[1] {
        return None;
    }
    // Two passes of a separable 5-cell box blur ≈ a soft Gaussian; fills gaps between vertices.
    // Each pass spreads the non-zero cells by 2 along its axis; only those are computed (the
    // others would be sums of zeros).
    tmp.clear();
    tmp.resize(SHADOW_SIDE * SHADOW_SIDE, 0.0);
    let grow = |lo: usize, hi: usize| (lo.saturating_sub(2), (hi + 2).min(n - 1));
    for _ in 0..2 {
        (used[0], used[1]) = grow(used[0], used[1]);
        box_blur(grid, tmp, used, 1); // along x
        (used[2], used[3]) = grow(used[2], used[3]);
        box_blur(tmp, grid, used, SHADOW_SIDE); // along z
    }
    Some(used)
}

/// Index of grid cell `(x, z)` in the padded shadow grid.
#[inline]
fn shadow_index(x: usize, z: usize) -> usize {
    (z + SHADOW_PAD) * SHADOW_SIDE + x + SHADOW_PAD
}

/// `dst[c] = mean of src over the 5 cells centred on c along the axis of stride `step``, for the
/// cells `c` of `rect` (`[x0, x1, z0, z1]` inclusive); cells outside the grid count as zero.
fn box_blur(src: &[f32], dst: &mut [f32], rect: [usize; 4], step: usize) {
    let n = SHADOW_CELLS as i64;
    let along = if step == 1 { |x: usize, _z: usize| x } else { |_x: usize, z: usize| z };
    for z in rect[2]..=rect[3] {
        for x in rect[0]..=rect[1] {
            let c = shadow_index(x, z);
            let i = along(x, z) as i64;
            let mut sum = 0.0;
            for d in -2i64..=2 {
                if (0..n).contains(&(i + d)) {
                    sum += src[(c as i64 + d * step as i64) as usize];
                }
            }
            dst[c] = sum / 5.0;
        }
    }
}

/// `x.floor()` for the moderate values met here, without the library call that `f32::floor`
/// becomes on baseline x86-64 (no SSE4.1 rounding instruction): it costs a third of the floor.
#[inline]
fn floor_i(x: f32) -> i64 {
    let i = x as i64; // truncates toward zero
    i - ((i as f32) > x) as i64
}

/// Floor offsets `[dx_min, dx_max, dz_min, dz_max]` (from the floor centre) of the cells of the
/// shadow grid darker than 1/1000, padded by a cell for the bilinear lookup; empty when none is.
/// `used` bounds the cells that may be non-zero (see [`build_shadow`]).
fn shadow_extent(grid: &[f32], used: Option<[usize; 4]>, floor: &Floor) -> [f32; 4] {
    const EMPTY: [f32; 4] = [f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY];
    let Some([x0, x1, z0, z1]) = used.filter(|_| !grid.is_empty()) else { return EMPTY };
    let n = SHADOW_CELLS;
    let (mut lo, mut hi) = ([n, n], [0, 0]);
    for z in z0..=z1 {
        for x in x0..=x1 {
            if grid[shadow_index(x, z)] > 1e-3 {
                lo = [lo[0].min(x), lo[1].min(z)];
                hi = [hi[0].max(x), hi[1].max(z)];
            }
        }
    }
    if lo[0] > hi[0] {
        return EMPTY;
    }
    let cell = 2.0 * floor.radius / n as f32;
    let at = |c: usize| c as f32 * cell - floor.radius;
    [at(lo[0]) - cell, at(hi[0] + 2) + cell, at(lo[1]) - cell, at(hi[1] + 2) + cell]
}

/// The floor drawn per pixel by intersecting the pixel's ray with the plane.
#[derive(Clone, Copy)]
pub(super) struct FloorPass<'a> {
    floor: Floor,
    eye: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    focal: f32,
    cx: f32,
    cy: f32,
    near: f32,
    background: Vec3,
    shadow: &'a [f32],
    /// Floor offsets `[dx_min, dx_max, dz_min, dz_max]` outside which the shadow is nil.
    shadow_rect: [f32; 4],
}

impl<'a> FloorPass<'a> {
    /// `shadow` is the padded shadow grid and `used` its possibly non-zero cells, as
    /// [`build_shadow`] made them (ignored when `floor.shadow` is 0).
    pub(super) fn new(floor: &Floor, camera: &Camera, proj: &Projection, background: Vec3, shadow: &'a [f32], used: Option<[usize; 4]>) -> Self {
        let forward = (camera.target - camera.eye).normalize();
        let right = forward.cross(camera.up).normalize();
        let up = right.cross(forward);
        let shadow = if floor.shadow > 0.0 { shadow } else { &[] };
        let shadow_rect = shadow_extent(shadow, used, floor);
        FloorPass { floor: *floor, eye: camera.eye, forward, right, up, focal: proj.focal, cx: proj.cx, cy: proj.cy, near: proj.near, background, shadow, shadow_rect }
    }

    /// Draws the floor into the rows `y0..y1` (`depth`, `rgb`, `texels` hold only those rows) where
    /// it is nearer than `depth`; `texels` receives what each floor pixel's colour depends on.
    fn draw(&self, y0: usize, y1: usize, width: usize, depth: &mut [f32], rgb: &mut [u8], texels: &mut [FloorTexel]) {
        let f = &self.floor;
        let above = self.eye.y - f.height;
        if above.abs() < 1e-12 {
            return; // the eye is in the plane: the floor is a line
        }
        let neg_inv_above = -1.0 / above;
        let max_iz = 1.0 / self.near;
        let step = self.right / self.focal;
        for py in y0..y1 {
            let b = (self.cy - (py as f32 + 0.5)) / self.focal;
            // Not normalised: dir · forward = 1, so the ray parameter t is the view depth.
            let first = self.forward + self.up * b + self.right * ((0.5 - self.cx) / self.focal);
            let last = first + step * (width - 1) as f32;
            // dir.y is linear along the row: when both ends miss the plane, the whole row does.
            if first.y * above >= 0.0 && last.y * above >= 0.0 {
                continue;
            }
            let row = (py - y0) * width;
            if step.y == 0.0 {
                // The usual case (a level camera): one depth for the whole row.
                let (d, c, q) = (&mut depth[row..row + width], &mut rgb[3 * row..3 * (row + width)], &mut texels[row..row + width]);
                self.draw_level_row(first, step, neg_inv_above, max_iz, d, c, q);
                continue;
            }
            for px in 0..width {
                let dir = first + step * px as f32;
                let iz = dir.y * neg_inv_above; // 1/t: > 0 when the plane is ahead
                let idx = row + px;
                if iz <= 0.0 || iz > max_iz || iz <= depth[idx] {
                    continue;
                }
                let t = 1.0 / iz;
                let q = self.eye + dir * t;
                let (dx, dz) = (q.x - f.center[0], q.z - f.center[1]);
                let dist2 = dx * dx + dz * dz;
                if dist2 >= f.radius * f.radius {
                    continue;
                }
                depth[idx] = iz;
                texels[idx] = self.texel(q.x, q.z, dx, dz, dist2);
                rgb[3 * idx..3 * idx + 3].copy_from_slice(&self.shade(&texels[idx]));
            }
        }
    }

    /// One image row (`depth`, `rgb` of `width` pixels) whose rays all have the same slope
    /// (`step.y == 0`): the depth is constant and the floor point moves linearly, so the part of
    /// the row inside the floor disc is found by solving a quadratic.
    #[allow(clippy::too_many_arguments)]
    fn draw_level_row(&self, first: Vec3, step: Vec3, neg_inv_above: f32, max_iz: f32, depth: &mut [f32], rgb: &mut [u8], texels: &mut [FloorTexel]) {
        let f = &self.floor;
        let iz = first.y * neg_inv_above;
        if iz <= 0.0 || iz > max_iz {
            return;
        }
        let t = 1.0 / iz;
        let q0 = self.eye + first * t;
        let dq = step * t;
        let (ox, oz) = (q0.x - f.center[0], q0.z - f.center[1]);
        // |(ox, oz) + px (dq.x, dq.z)|² < R²  ⇔  a px² + b px + c < 0.
        let a = dq.x * dq.x + dq.z * dq.z;
        let b = 2.0 * (ox * dq.x + oz * dq.z);
        let c = ox * ox + oz * oz - f.radius * f.radius;
        let last = depth.len() as f32 - 1.0;
        let (lo, hi) = if a == 0.0 {
            if c >= 0.0 {
                return;
            }
            (0.0, last)
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc <= 0.0 {
                return;
            }
            let r = disc.sqrt();
            (((-b - r) / (2.0 * a)).floor().max(0.0), ((-b + r) / (2.0 * a)).ceil().min(last))
        };
        if lo > hi {
            return;
        }
        for px in lo as usize..=hi as usize {
            if iz <= depth[px] {
                continue;
            }
            let (qx, qz) = (q0.x + dq.x * px as f32, q0.z + dq.z * px as f32);
            let (dx, dz) = (qx - f.center[0], qz - f.center[1]);
            let dist2 = dx * dx + dz * dz;
            if dist2 >= f.radius * f.radius {
                continue;
            }
            depth[px] = iz;
            texels[px] = self.texel(qx, qz, dx, dz, dist2);
            rgb[3 * px..3 * px + 3].copy_from_slice(&self.shade(&texels[px]));
        }
    }

    /// Lays the floor layer over the rows `y0..y1` of the image (`depth`, `rgb` hold only those
    /// rows, `width` pixels each) where the floor is nearer than the mesh, adding the contact
    /// shadow where there is one.
    pub(super) fn composite(&self, layer: &FloorLayer, y0: usize, y1: usize, width: usize, depth: &mut [f32], rgb: &mut [u8]) {
        let [x0, x1, z0, z1] = self.shadow_rect;
        for py in y0..y1 {
            let [start, end] = layer.spans[py].map(|x| x as usize);
            let (row, layer_row) = ((py - y0) * width, py * width);
            for px in start..end {
                let (idx, src) = (row + px, layer_row + px);
                let iz = layer.iz[src];
                if iz <= depth[idx] {
                    continue;
                }
                depth[idx] = iz;
                let t = &layer.texels[src];
                let out = &mut rgb[3 * idx..3 * idx + 3];
                if !self.shadow.is_empty() && t.cell != NO_CELL && t.dx >= x0 && t.dx <= x1 && t.dz >= z0 && t.dz <= z1 {
                    out.copy_from_slice(&self.shade(t));
                } else {
                    out.copy_from_slice(&layer.rgb[3 * src..3 * src + 3]);
                }
            }
        }
    }

    /// The floor at world `(x, z)`, offset `(dx, dz)` from its centre, `dist2` the squared
    /// length of that offset (inside the disc).
    #[inline]
    fn texel(&self, x: f32, z: f32, dx: f32, dz: f32, dist2: f32) -> FloorTexel {
        let f = &self.floor;
        let inner = 0.7 * f.radius;
        let fade = if dist2 <= inner * inner { 1.0 } else { ((f.radius - dist2.sqrt()) / (0.3 * f.radius)).min(1.0) };
        let checker = ((floor_i(x / f.tile) + floor_i(z / f.tile)) & 1) as u32;
        // The bilinear lookup between the centres of the four nearest cells.
        let n = SHADOW_CELLS as i64;
        let cell = 2.0 * f.radius / n as f32;
        let gx = (dx + f.radius) / cell - 0.5;
        let gz = (dz + f.radius) / cell - 0.5;
        let (ix, iz) = (floor_i(gx), floor_i(gz));
        let pad = SHADOW_PAD as i64;
        // Outside this range all four cells lie outside the grid: the shadow is exactly 0.
        let inside = |i: i64| (-pad..n + pad - 1).contains(&i);
        let cell = if inside(ix) && inside(iz) { ((iz + pad) * SHADOW_SIDE as i64 + ix + pad) as u32 } else { NO_CELL };
        FloorTexel { dx, dz, fade, checker, cell, fx: gx - ix as f32, fz: gz - iz as f32 }
    }

    /// Colour of a floor texel, darkened by the contact shadow.
    #[inline]
    fn shade(&self, t: &FloorTexel) -> [u8; 3] {
        let f = &self.floor;
        let lit = f.colors[t.checker as usize] * (1.0 - f.shadow * self.shadow_at(t));
        to_rgb8(self.background.lerp(lit, t.fade))
    }

    /// Bilinear lookup of the contact-shadow grid at a texel.
    #[inline]
    fn shadow_at(&self, t: &FloorTexel) -> f32 {
        let [x0, x1, z0, z1] = self.shadow_rect;
        if self.shadow.is_empty() || t.cell == NO_CELL || t.dx < x0 || t.dx > x1 || t.dz < z0 || t.dz > z1 {
            return 0.0;
        }
        let c = t.cell as usize;
        let g = &self.shadow[c..c + SHADOW_SIDE + 2];
        let (fx, fz) = (t.fx, t.fz);
        let top = g[0] * (1.0 - fx) + g[1] * fx;
        let bottom = g[SHADOW_SIDE] * (1.0 - fx) + g[SHADOW_SIDE + 1] * fx;
        (top * (1.0 - fz) + bottom * fz).min(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shadow grid as first written: every cell of an unpadded grid blurred.
    fn shadow_reference(positions: &[Vec3], floor: &Floor) -> Vec<f32> {
        let n = SHADOW_CELLS;
        let cell = 2.0 * floor.radius / n as f32;
        let falloff = floor.radius * 0.05;
        let mut grid = vec![0.0f32; n * n];
        for p in positions {
            let gx = ((p.x - floor.center[0] + floor.radius) / cell).floor();
            let gz = ((p.z - floor.center[1] + floor.radius) / cell).floor();
            if gx >= 0.0 && gz >= 0.0 && (gx as usize) < n && (gz as usize) < n {
                let c = &mut grid[gz as usize * n + gx as usize];
                *c = c.max((-(p.y - floor.height).max(0.0) / falloff).exp());
            }
        }
        let blur = |src: &[f32], dst: &mut [f32], step: usize, line: usize| {
            for l in 0..n {
                for i in 0..n {
                    let mut sum = 0.0;
                    for d in -2i64..=2 {
                        let j = i as i64 + d;
                        if (0..n as i64).contains(&j) {
                            sum += src[l * line + j as usize * step];
                        }
                    }
                    dst[l * line + i * step] = sum / 5.0;
                }
            }
        };
        let mut tmp = vec![0.0f32; n * n];
        for _ in 0..2 {
            blur(&grid, &mut tmp, 1, n);
            blur(&tmp, &mut grid, n, 1);
        }
        grid
    }

    #[test]
    fn shadow_blurred_where_needed_equals_the_whole_grid_blurred() {
        // Radius 3: the clouds against the edges below sit at the edges of its shadow grid.
        let floor = Floor { radius: 3.0, ..Floor::under(0.0, Vec3::ZERO, 1.0) };
        // Clouds of points: in the middle, against two edges of the grid, and partly outside.
        for (centre, spread) in [(Vec3::new(0.1, 0.3, -0.2), 0.5), (Vec3::new(-2.95, 0.1, 2.9), 0.2), (Vec3::new(3.1, 0.0, 0.0), 0.3)] {
            let points: Vec<Vec3> = (0..500).map(|i| centre + spread * Vec3::new((i as f32 * 1.3).sin(), (i as f32 * 0.7).cos().abs(), (i as f32 * 2.1).cos())).collect();
            let (mut grid, mut tmp) = (vec![], vec![]);
            let used = build_shadow(&points, &floor, &mut grid, &mut tmp).expect("points above the grid");
            let reference = shadow_reference(&points, &floor);
            let n = SHADOW_CELLS;
            for z in -(SHADOW_PAD as i64)..(n + SHADOW_PAD) as i64 {
                for x in -(SHADOW_PAD as i64)..(n + SHADOW_PAD) as i64 {
                    let stored = grid[((z + SHADOW_PAD as i64) * SHADOW_SIDE as i64 + x + SHADOW_PAD as i64) as usize];
                    let inside = (0..n as i64).contains(&x) && (0..n as i64).contains(&z);
                    let expected = if inside { reference[z as usize * n + x as usize] } else { 0.0 };
                    assert_eq!(stored.to_bits(), expected.to_bits(), "cell ({x}, {z}) around {centre}");
                    if stored != 0.0 {
                        let (x, z) = (x as usize, z as usize);
                        assert!(x >= used[0] && x <= used[1] && z >= used[2] && z <= used[3], "cell ({x}, {z}) outside {used:?}");
                    }
                }
            }
        }
        let (mut grid, mut tmp) = (vec![], vec![]);
        assert_eq!(build_shadow(&[Vec3::new(100.0, 0.0, 0.0)], &floor, &mut grid, &mut tmp), None);
    }
}
