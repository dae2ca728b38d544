//! `dermis._core.render` and the colour maps: the preview rasteriser over numpy arrays.
//!
//! Inputs are borrowed without copying (they must be C-contiguous float32/int32; the Python
//! wrappers in `dermis.preview` convert), and the GIL is released while frames render.

use dermis::render::{self as core, Camera, ClipBounds, Colormap, Floor, Framing, Lights, RenderOptions};
use glam::Vec3;
use numpy::ndarray::Array4;
use numpy::{IntoPyArray, PyArray2, PyArray4, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};

use pyo3::prelude::*;

use crate::convert::{points_array, points_nd as as_points, to_py_err, value_error};

/// Render frames of a mesh, RGB8.
///
/// Parameters
/// ----------
/// vertices : numpy.ndarray
///     ``[F, n, 3]`` or ``[n, 3]`` float32, C-contiguous.
/// faces : numpy.ndarray
///     ``[m, 3]`` int32, counter-clockwise seen from outside.
/// colors : numpy.ndarray
///     ``[n, 3]`` or ``[F, n, 3]`` float32 RGB in ``[0, 1]``.
/// eyes, targets : numpy.ndarray
///     ``[C, 3]`` float32 camera positions and look-at points, ``C`` = 1 or ``F``.
/// width, height : int
/// fov_y : float
///     Vertical field of view, degrees.
/// background : tuple of 3 floats, optional
///     Linear RGB in [0, 1]; default the core's (``PREVIEW_BACKGROUND``).
/// floor : tuple of 6 floats or None
///     ``(height, center_x, center_z, radius, tile, shadow)``.
/// cull_backfaces : bool
/// lights : tuple of 3 floats, optional
///     ``(ambient, headlight, fill)`` intensities; default the core's.
///
/// Returns
/// -------
/// numpy.ndarray
///     ``[F, height, width, 3]`` uint8 (``F`` = 1 for ``[n, 3]`` vertices).
#[pyfunction]
#[pyo3(signature = (vertices, faces, colors, eyes, targets, width=640, height=480, fov_y=40.0, background=None, floor=None, cull_backfaces=true, lights=None))]
#[allow(clippy::too_many_arguments)]
fn render<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArrayDyn<'py, f32>,
    faces: PyReadonlyArray2<'py, i32>,
    colors: PyReadonlyArrayDyn<'py, f32>,
    eyes: PyReadonlyArrayDyn<'py, f32>,
    targets: PyReadonlyArrayDyn<'py, f32>,
    width: usize,
    height: usize,
    fov_y: f32,
    background: Option<(f32, f32, f32)>,
    floor: Option<[f32; 6]>,
    cull_backfaces: bool,
    lights: Option<(f32, f32, f32)>,
) -> PyResult<Bound<'py, PyArray4<u8>>> {
    let (positions, lead) = as_points(&vertices, "vertices")?;
    let frames = match lead.len() {
        1 => 1,
        2 => lead[0],
        _ => return Err(value_error(format!("vertices: expected [F, n, 3] or [n, 3], got {:?}", vertices.shape()))),
    };
    let (colors, color_lead) = as_points(&colors, "colors")?;
    if color_lead.len() > 2 {
        return Err(value_error("colors: expected [n, 3] or [F, n, 3]"));
    }
    if faces.shape()[1] != 3 {
        return Err(value_error(format!("faces: expected shape [m, 3], got {:?}", faces.shape())));
    }
    let face_flat = faces.as_slice().map_err(|_| value_error("faces: array must be C-contiguous"))?;
    if let Some(i) = face_flat.iter().position(|&v| v < 0) {
        return Err(value_error(format!("faces[{}, {}] = {} is negative", i / 3, i % 3, face_flat[i])));
    }
    let faces: &[[u32; 3]] = bytemuck::cast_slice(face_flat);
    let (eyes, _) = as_points(&eyes, "eyes")?;
    let (targets, _) = as_points(&targets, "targets")?;
    if eyes.len() != targets.len() {
        return Err(value_error(format!("{} eyes but {} targets", eyes.len(), targets.len())));
    }
    let cameras: Vec<Camera> = eyes.iter().zip(targets).map(|(&e, &t)| Camera { fov_y_deg: fov_y, near: near_for(e, t), ..Camera::look_at(e, t) }).collect();
    // Unset options take the core's defaults (one place for the preview's look).
    let defaults = RenderOptions::default();
    let lights = lights.map_or(defaults.lights, |(ambient, headlight, fill)| Lights { ambient, headlight, fill, ..defaults.lights });
    let options = RenderOptions {
        width,
        height,
        background: background.map_or(defaults.background, Vec3::from),
        floor: floor.map(|[h, cx, cz, radius, tile, shadow]| Floor { height: h, center: [cx, cz], radius, tile, shadow, ..Floor::under(h, Vec3::ZERO, 1.0) }),
        cull_backfaces,
        lights,
    };
    // Sizes are checked here, before the output is allocated: a hostile width must not
    // allocate gigabytes.
    if width == 0 || height == 0 || width > core::MAX_SIDE || height > core::MAX_SIDE {
        return Err(value_error(format!("width and height must be in 1..={}, got {width}×{height}", core::MAX_SIDE)));
    }
    let total = frames.checked_mul(options.frame_bytes()).filter(|&b| b <= 1 << 32).ok_or_else(|| value_error(format!("{frames} frames of {width}×{height} exceed 4 GiB: render the clip in parts")))?;
    let mut out = vec![0u8; total];
    py.allow_threads(|| core::render_frames(positions, frames, faces, colors, &cameras, &options, &mut out)).map_err(to_py_err)?;
    Ok(Array4::from_shape_vec((frames, height, width, 3), out).expect("length checked").into_pyarray(py))
}

/// The bounds of `vertices` (`[F, n, 3]` or `[n, 3]`), checked for shape.
fn clip_bounds_of(vertices: &PyReadonlyArrayDyn<'_, f32>) -> PyResult<ClipBounds> {
    let (positions, lead) = as_points(vertices, "vertices")?;
    let frames = match lead.len() {
        1 => 1,
        2 => lead[0],
        _ => return Err(value_error(format!("vertices: expected [F, n, 3] or [n, 3], got {:?}", vertices.shape()))),
    };
    ClipBounds::of(positions, frames).map_err(to_py_err)
}

/// Per-frame bounding boxes of a clip.
///
/// Parameters
/// ----------
/// vertices : numpy.ndarray
///     ``[F, n, 3]`` or ``[n, 3]`` float32, C-contiguous.
///
/// Returns
/// -------
/// lo, hi : numpy.ndarray
///     ``[F, 3]`` float32 corners; a NaN coordinate makes that coordinate of its frame NaN.
#[pyfunction]
fn clip_bounds<'py>(py: Python<'py>, vertices: PyReadonlyArrayDyn<'py, f32>) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>)> {
    let b = clip_bounds_of(&vertices)?;
    Ok((points_array(py, &b.lo), points_array(py, &b.hi)))
}

/// The preview camera and floor for a whole clip (``dermis::render::ClipBounds``).
///
/// Parameters
/// ----------
/// vertices : numpy.ndarray
///     ``[F, n, 3]`` or ``[n, 3]`` float32, C-contiguous, metres, Y up.
/// camera : {"fixed", "follow"} or None
///     ``fixed``: one camera framing every frame; ``follow``: one per frame at the same
///     distance and direction, aimed at the frame's bounding-box centre; None: no cameras.
/// floor : bool
///     Whether to place a floor.
/// floor_height : float or None
///     Its height; None: under the clip's lowest vertex.
/// azimuth, elevation, fov : float
///     Degrees: around Y from +Z towards +X, above the horizon, vertical field of view.
/// aspect : float
///     Image width / height.
/// shadow : float or None
///     Darkness of the contact shadow in ``[0, 1]``; None: the core's default.
///
/// Returns
/// -------
/// eyes, targets : numpy.ndarray or None
///     ``[1, 3]`` (fixed) or ``[F, 3]`` (follow) float32; None without a camera.
/// floor : tuple of 6 floats or None
///     ``(height, center_x, center_z, radius, tile, shadow)``, as :func:`render` takes it.
#[pyfunction]
#[pyo3(signature = (vertices, camera=None, floor=true, floor_height=None, *, azimuth=30.0, elevation=15.0, fov=40.0, aspect=4.0 / 3.0, shadow=None))]
#[allow(clippy::too_many_arguments)]
fn frame_clip<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArrayDyn<'py, f32>,
    camera: Option<&str>,
    floor: bool,
    floor_height: Option<f32>,
    azimuth: f32,
    elevation: f32,
    fov: f32,
    aspect: f32,
    shadow: Option<f32>,
) -> PyResult<(Option<Bound<'py, PyArray2<f32>>>, Option<Bound<'py, PyArray2<f32>>>, Option<(f32, f32, f32, f32, f32, f32)>)> {
    let framing = camera.map(Framing::from_name).transpose().map_err(to_py_err)?;
    let bounds = clip_bounds_of(&vertices)?;
    let (eyes, targets) = match framing {
        Some(framing) => {
            let cameras = bounds.cameras(framing, azimuth, elevation, fov, aspect);
            (Some(points_array(py, &cameras.iter().map(|c| c.eye).collect::<Vec<_>>())), Some(points_array(py, &cameras.iter().map(|c| c.target).collect::<Vec<_>>())))
        }
        None => (None, None),
    };
    let floor = floor.then(|| {
        let f = bounds.floor(floor_height);
        (f.height, f.center[0], f.center[1], f.radius, f.tile, shadow.unwrap_or(f.shadow))
    });
    Ok((eyes, targets, floor))
}

/// A near plane in proportion to the viewing distance: close enough for any framed object,
/// far enough to keep depth precision.
fn near_for(eye: Vec3, target: Vec3) -> f32 {
    (eye.distance(target) * 1e-3).max(1e-4)
}

/// Map scalars to colours.
///
/// Parameters
/// ----------
/// values : numpy.ndarray
///     ``[n]`` float32; NaN means "no data" (grey).
/// name : str
///     ``viridis``, ``turbo``, ``coolwarm`` or ``gray``.
/// vmin, vmax : float or None
///     The values mapped to the ends of the map; ``None`` takes the finite min and max.
///
/// Returns
/// -------
/// numpy.ndarray
///     ``[n, 3]`` float32 RGB in ``[0, 1]``.
#[pyfunction]
#[pyo3(signature = (values, name="viridis", vmin=None, vmax=None))]
fn colormap<'py>(py: Python<'py>, values: PyReadonlyArray1<'py, f32>, name: &str, vmin: Option<f32>, vmax: Option<f32>) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let map = Colormap::from_name(name).map_err(to_py_err)?;
    let values = values.as_array();
    let finite = || values.iter().copied().filter(|v| v.is_finite());
    let range = match (vmin, vmax) {
        (None, None) => None,
        (lo, hi) => Some((lo.unwrap_or_else(|| finite().fold(f32::INFINITY, f32::min)), hi.unwrap_or_else(|| finite().fold(f32::NEG_INFINITY, f32::max)))),
    };
    let data: Vec<f32> = values.iter().copied().collect();
    let colors = core::scalars_to_colors(&data, map, range).map_err(to_py_err)?;
    Ok(points_array(py, &colors))
}

/// Distinct colours for labels (e.g. the dominant joint of each vertex).
///
/// Parameters
/// ----------
/// labels : numpy.ndarray
///     ``[n]`` int32, ``>= 0``.
///
/// Returns
/// -------
/// numpy.ndarray
///     ``[n, 3]`` float32 RGB in ``[0, 1]``; the same label always gets the same colour.
#[pyfunction]
fn categorical_colors<'py>(py: Python<'py>, labels: PyReadonlyArray1<'py, i32>) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let labels = labels.as_array();
    if let Some(i) = labels.iter().position(|&l| l < 0) {
        return Err(value_error(format!("labels[{i}] = {} is negative", labels[i])));
    }
    let labels: Vec<u32> = labels.iter().map(|&l| l as u32).collect();
    Ok(points_array(py, &core::labels_to_colors(&labels)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(clip_bounds, m)?)?;
    m.add_function(wrap_pyfunction!(frame_clip, m)?)?;
    let defaults = RenderOptions::default();
    let [r, g, b] = defaults.background.to_array().map(f64::from);
    m.add("PREVIEW_BACKGROUND", (r, g, b))?;
    m.add_function(wrap_pyfunction!(colormap, m)?)?;
    m.add_function(wrap_pyfunction!(categorical_colors, m)?)?;
    Ok(())
}
