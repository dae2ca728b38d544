//! Headless previews: a small deterministic software rasteriser for posed meshes.
//!
//! Why a rasteriser of our own rather than OpenGL on Mesa's llvmpipe (moderngl + EGL): moderngl
//! installs from PyPI, but llvmpipe, libEGL and libgbm come from the system's Mesa packages, so
//! a plain `pip install` does not bring them, and llvmpipe's output is only promised stable for
//! one Mesa build on one CPU. Previews must run on any CPU-only machine (CI included) with just
//! the wheel, and give bit-identical images whatever the machine's thread count, so that tests
//! can compare them. A z-buffer rasteriser of a few hundred lines renders 20k triangles at
//! 640×480 with the floor and its shadow in about 6 ms of CPU time per frame (see
//! `benchmarks/preview_fps.py`); in a rough test on the same machine, moderngl on llvmpipe,
//! reading each frame back, managed 18 frames/s.
//!
//! # Pipeline (one frame)
//! 1. **Vertices**: area-weighted vertex normals of the posed mesh, Lambert shading per vertex
//!    (ambient + a headlight at the eye + a fixed fill light), then the view transform, and for
//!    the vertices inside the clip volume, projection and snapping to a fixed-point grid of
//!    1/256 pixel (once per vertex, not once per triangle corner).
//! 2. **Triangles**: back-face culling, clipping against the near plane and a guard band; each
//!    triangle is listed in the bands of [`BAND_ROWS`] rows it touches.
//! 3. **Pixels**: the bands are rendered in parallel; in each band, its triangles are
//!    scan-converted with integer edge functions (top-left fill rule, so two triangles sharing an
//!    edge neither overlap nor leave a gap) and a perspective-correct `1/z` depth buffer; then the
//!    checker floor fills the pixels where it is nearer, darkened by a contact shadow (a blurred
//!    top-down map of the mesh's height over the floor, rebuilt each frame).
//!
//! The floor seen from one camera is drawn once into a layer (per pixel: depth, colour, and what
//! the shadow lookup needs) and kept for every frame and call with the same view, so that a fixed
//! camera costs only a composite per frame.
//!
//! Determinism: bands are fixed by the image size, not by the thread count, and every pixel sees
//! the triangles in index order, so the image does not depend on scheduling.
//!
//! # Conventions
//! Positions in metres, Y up; triangles counter-clockwise seen from outside (as in
//! [`crate::character::Mesh`]). Colours are RGB in `[0, 1]`; the output is RGB8, row-major,
//! top row first: byte `3 * (y * width + x) + c`.

pub mod colormap;
mod floor;
mod framing;
mod raster;

use glam::{Mat4, Vec3};
use rayon::prelude::*;

use crate::error::{Error, Result};

pub use colormap::{categorical_color, labels_to_colors, scalars_to_colors, Colormap};
pub use framing::{ClipBounds, Framing, FLOOR_MARGIN};

/// Rows per parallel band. Fixed (not derived from the thread count) for determinism.
pub const BAND_ROWS: usize = 16;

/// Largest accepted image side, in pixels.
pub const MAX_SIDE: usize = 16384;

/// A perspective pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position, metres.
    pub eye: Vec3,
    /// Point the camera looks at.
    pub target: Vec3,
    /// Approximate up direction (re-orthogonalised against the view direction).
    pub up: Vec3,
    /// Vertical field of view, degrees, in `(0, 180)`.
    pub fov_y_deg: f32,
    /// Near clipping distance, metres, `> 0`.
    pub near: f32,
}

impl Camera {
    /// A camera at `eye` looking at `target`, Y up, 40° vertical field of view.
    pub fn look_at(eye: Vec3, target: Vec3) -> Self {
        Camera { eye, target, up: Vec3::Y, fov_y_deg: 40.0, near: 0.01 }
    }

    /// The camera that frames a sphere (`center`, `radius`) seen from `azimuth_deg` (around Y,
    /// from +Z towards +X: 0 looks at a character's front) and `elevation_deg` (above the
    /// horizon), filling about 90% of the smaller image side.
    pub fn framing(center: Vec3, radius: f32, azimuth_deg: f32, elevation_deg: f32, fov_y_deg: f32, aspect: f32) -> Self {
        let half_y = (fov_y_deg.to_radians() * 0.5).tan();
        let half = half_y.min(half_y * aspect).atan();
        let distance = radius.max(1e-6) / half.sin() / 0.9;
        let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
        let dir = Vec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos());
        Camera { eye: center + dir * distance, target: center, up: Vec3::Y, fov_y_deg, near: (distance * 1e-3).max(1e-4) }
    }

    fn validate(&self, context: &str) -> Result<()> {
        let finite = self.eye.is_finite() && self.target.is_finite() && self.up.is_finite();
        if !finite || !self.fov_y_deg.is_finite() || !self.near.is_finite() {
            return Err(Error::invalid(context, "camera has a non-finite value"));
        }
        let forward = self.target - self.eye;
        if forward.length() < 1e-9 {
            return Err(Error::invalid(context, "camera eye and target coincide"));
        }
        if forward.cross(self.up).length() < 1e-9 * forward.length() * self.up.length().max(1e-30) {
            return Err(Error::invalid(context, "camera up is parallel to the view direction (or zero)"));
        }
        if !(self.fov_y_deg > 0.0 && self.fov_y_deg < 179.0) {
            return Err(Error::invalid(context, format!("fov_y_deg = {} is not in (0, 179)", self.fov_y_deg)));
        }
        if self.near <= 0.0 {
            return Err(Error::invalid(context, format!("near = {} must be > 0", self.near)));
        }
        Ok(())
    }
}

/// The lights, as intensities multiplying the vertex colour (their sum may exceed 1; the
/// result is clamped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lights {
    /// Light reaching every surface.
    pub ambient: f32,
    /// A light at the eye (two-sided: inner faces of open meshes are lit too).
    pub headlight: f32,
    /// A directional light from above and to the side.
    pub fill: f32,
    /// Direction *towards* the fill light (normalised on use).
    pub fill_dir: Vec3,
}

impl Default for Lights {
    fn default() -> Self {
        Lights { ambient: 0.22, headlight: 0.62, fill: 0.3, fill_dir: Vec3::new(-0.4, 1.0, 0.6) }
    }
}

/// A checker floor: the plane `y = height`, drawn out to `radius` around `center`, fading into
/// the background over its outer 30%.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Floor {
    /// Height of the plane, metres.
    pub height: f32,
    /// Centre of the drawn disc, `(x, z)`.
    pub center: [f32; 2],
    /// Radius of the drawn disc, metres, `> 0`.
    pub radius: f32,
    /// Side of one checker square, metres, `> 0`.
    pub tile: f32,
    /// The two checker colours, RGB in `[0, 1]`.
    pub colors: [Vec3; 2],
    /// Darkness of the contact shadow under the mesh in `[0, 1]`; 0 draws none.
    pub shadow: f32,
}

impl Floor {
    /// A floor at `height` under a scene of the given centre and radius that stays in place:
    /// [`Floor::spanning`] with the radius as both the reach and the body.
    pub fn under(height: f32, center: Vec3, radius: f32) -> Self {
        Floor::spanning(height, center, radius, radius)
    }

    /// A floor at `height` centred under `center`, reaching `reach` (the horizontal
    /// half-extent of everything drawn, e.g. the ground a clip travels over) plus
    /// [`FLOOR_MARGIN`] times `body` (the figure's radius), with checkers about a quarter of
    /// the body (1, 2 or 5 times a power of ten), the default colours and a contact shadow of
    /// 0.45.
    pub fn spanning(height: f32, center: Vec3, reach: f32, body: f32) -> Self {
        let body = body.max(1e-3);
        Floor {
            height,
            center: [center.x, center.z],
            radius: reach.max(0.0) + FLOOR_MARGIN * body,
            tile: tile_size(body),
            colors: [Vec3::splat(0.80), Vec3::splat(0.68)],
            shadow: 0.45,
        }
    }
}

/// A tile size of 1, 2 or 5 times a power of ten, about a quarter of `radius`.
fn tile_size(radius: f32) -> f32 {
    let target = radius * 0.25;
    let decade = 10f32.powf(target.log10().floor());
    [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * decade).min_by(|a, b| (a - target).abs().total_cmp(&(b - target).abs())).unwrap_or(target)
}

/// Everything about an image that does not change from frame to frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Image width, pixels, `1..=MAX_SIDE`.
    pub width: usize,
    /// Image height, pixels, `1..=MAX_SIDE`.
    pub height: usize,
    /// Background colour, RGB in `[0, 1]`.
    pub background: Vec3,
    /// The floor, if any.
    pub floor: Option<Floor>,
    /// Skip triangles seen from behind (right for closed meshes; turn off for open ones).
    pub cull_backfaces: bool,
    /// The lights.
    pub lights: Lights,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 640,
            height: 480,
            background: Vec3::new(0.93, 0.94, 0.96),
            floor: None,
            cull_backfaces: true,
            lights: Lights::default(),
        }
    }
}

impl RenderOptions {
    /// Bytes of one RGB8 frame.
    pub fn frame_bytes(&self) -> usize {
        self.width * self.height * 3
    }

    fn validate(&self) -> Result<()> {
        for (name, side) in [("width", self.width), ("height", self.height)] {
            if side == 0 || side > MAX_SIDE {
                return Err(Error::invalid(format!("render options.{name}"), format!("{side} is not in 1..={MAX_SIDE}")));
            }
        }
        if !self.background.is_finite() {
            return Err(Error::invalid("render options.background", "not finite"));
        }
        let l = &self.lights;
        if ![l.ambient, l.headlight, l.fill].iter().all(|x| x.is_finite() && *x >= 0.0) || !l.fill_dir.is_finite() {
            return Err(Error::invalid("render options.lights", "intensities must be finite and >= 0, fill_dir finite"));
        }
        if let Some(f) = &self.floor {
            let ok = f.height.is_finite()
                && f.center.iter().all(|x| x.is_finite())
                && f.radius.is_finite()
                && f.radius > 0.0
                && f.tile.is_finite()
                && f.tile > 0.0
                && f.colors.iter().all(|c| c.is_finite())
                && (0.0..=1.0).contains(&f.shadow);
            if !ok {
                return Err(Error::invalid(
                    "render options.floor",
                    "height/center must be finite, radius and tile > 0, colours finite, shadow in [0, 1]",
                ));
            }
        }
        Ok(())
    }
}


fn validate_colors(colors: &[Vec3], context: &str) -> Result<()> {
    if let Some(i) = colors.iter().position(|c| !c.is_finite()) {
        return Err(Error::invalid(format!("{context}[{i}]"), format!("{} is not finite", colors[i])));
    }
    Ok(())
}

/// Renders frames of a mesh whose vertices move (an animation), one RGB8 image per frame.
///
/// # Shapes
/// - `positions`: `[F * n]`, frame-major (frame `f` is `positions[f*n .. (f+1)*n]`).
/// - `faces`: `[m]`, indices into one frame's `n` vertices.
/// - `colors`: `[n]` (the same every frame) or `[F * n]`, RGB in `[0, 1]`.
/// - `cameras`: `[1]` (the same every frame) or `[F]`.
/// - `out`: `[F * height * width * 3]` bytes, overwritten.
///
/// `n` is `positions.len() / frames`.
///
/// # Errors
/// [`Error::Invalid`] naming the element when a length does not match, a face index is out of
/// range, a value is not finite, or a camera or option is degenerate. `out` is untouched then.
pub fn render_frames(
    positions: &[Vec3],
    frames: usize,
    faces: &[[u32; 3]],
    colors: &[Vec3],
    cameras: &[Camera],
    options: &RenderOptions,
    out: &mut [u8],
) -> Result<()> {
    options.validate()?;
    if frames == 0 || !positions.len().is_multiple_of(frames) {
        return Err(Error::invalid("render", format!("{} vertices do not split into {frames} frames", positions.len())));
    }
    let n = positions.len() / frames;
    for f in 0..frames {
        // Every frame is one mesh: the mesh layer's one validation (degenerate faces draw nothing).
        crate::mesh::validate(&positions[f * n..(f + 1) * n], faces, crate::mesh::DegenerateFaces::Allow, &format!("render frame {f}"))?;
    }
    if colors.len() != n && colors.len() != frames * n {
        return Err(Error::invalid("render colors", format!("{} colours for {n} vertices and {frames} frames: need {n} or {}", colors.len(), frames * n)));
    }
    validate_colors(colors, "render colors")?;
    if cameras.len() != 1 && cameras.len() != frames {
        return Err(Error::invalid("render cameras", format!("{} cameras for {frames} frames: need 1 or {frames}", cameras.len())));
    }
    for (i, cam) in cameras.iter().enumerate() {
        cam.validate(&format!("render cameras[{i}]"))?;
    }
    let frame_bytes = options.frame_bytes();
    if out.len() != frames * frame_bytes {
        return Err(Error::invalid("render output", format!("{} bytes, need {frames} × {frame_bytes}", out.len())));
    }

    // Runs of consecutive frames in parallel, bands in parallel inside each frame; a run shares
    // one set of scratch buffers. A fixed camera's floor is drawn once, up front, for all the
    // runs. Each image depends only on its own frame's input, so the split does not change any
    // byte.
    if cameras.len() == 1 {
        floor::prepare_floor(&cameras[0], options);
    }
    let runs = 2 * rayon::current_num_threads();
    let per_run = frames.div_ceil(runs).max(1);
    out.par_chunks_mut(per_run * frame_bytes).enumerate().for_each(|(run, images)| {
        let mut scratch = raster::Scratch::default();
        for (k, image) in images.chunks_mut(frame_bytes).enumerate() {
            let f = run * per_run + k;
            let pos = &positions[f * n..(f + 1) * n];
            let col = if colors.len() == n { colors } else { &colors[f * n..(f + 1) * n] };
            let cam = if cameras.len() == 1 { &cameras[0] } else { &cameras[f] };
            raster::render_validated(pos, faces, col, cam, options, &mut scratch, image);
        }
    });
    Ok(())
}

/// Renders one frame into a new RGB8 buffer of `width * height * 3` bytes.
///
/// `positions [n]`, `faces [m]`, `colors [n]`; see [`render_frames`] for the contract.
pub fn render_image(positions: &[Vec3], faces: &[[u32; 3]], colors: &[Vec3], camera: &Camera, options: &RenderOptions) -> Result<Vec<u8>> {
    options.validate()?;
    let mut out = vec![0u8; options.frame_bytes()];
    render_frames(positions, 1, faces, colors, std::slice::from_ref(camera), options, &mut out)?;
    Ok(out)
}

/// True when every pixel of an RGB8 image has the same colour (nothing was drawn on a plain
/// background). An empty buffer is blank.
pub fn is_blank(rgb: &[u8]) -> bool {
    match rgb.get(..3) {
        None => true,
        Some(first) => rgb.chunks_exact(3).all(|px| px == first),
    }
}

/// Number of pixels of an RGB8 image whose colour differs from `color`.
pub fn count_pixels_unlike(rgb: &[u8], color: [u8; 3]) -> usize {
    rgb.chunks_exact(3).filter(|px| *px != color).count()
}

/// A colour in `[0, 1]` as RGB8, rounded to nearest.
pub fn to_rgb8(c: Vec3) -> [u8; 3] {
    let q = |x: f32| (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    [q(c.x), q(c.y), q(c.z)]
}

/// The world-to-view matrix of `camera` (right-handed, looking down −Z).
fn view_matrix(camera: &Camera) -> Mat4 {
    Mat4::look_at_rh(camera.eye, camera.target, camera.up)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_size_is_round() {
        assert_eq!(tile_size(1.0), 0.2);
        assert!((tile_size(10.0) - 2.0).abs() < 1e-6);
        assert!((tile_size(0.04) - 0.01).abs() < 1e-6);
    }

    #[test]
    fn framing_puts_target_ahead() {
        let cam = Camera::framing(Vec3::new(1.0, 1.0, 0.0), 1.0, 0.0, 0.0, 40.0, 4.0 / 3.0);
        assert!(cam.eye.z > 2.0 && (cam.eye.x - 1.0).abs() < 1e-5 && (cam.eye.y - 1.0).abs() < 1e-5);
        let cam = Camera::framing(Vec3::ZERO, 1.0, 90.0, 0.0, 40.0, 1.0);
        assert!(cam.eye.x > 2.0 && cam.eye.z.abs() < 1e-5);
    }

    #[test]
    fn bad_cameras_are_refused() {
        let good = Camera::look_at(Vec3::Z, Vec3::ZERO);
        assert!(good.validate("c").is_ok());
        assert!(Camera { eye: Vec3::ZERO, ..good }.validate("c").is_err());
        assert!(Camera { up: Vec3::Z, ..good }.validate("c").is_err());
        assert!(Camera { fov_y_deg: 0.0, ..good }.validate("c").is_err());
        assert!(Camera { near: f32::NAN, ..good }.validate("c").is_err());
    }
}
