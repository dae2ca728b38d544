//! Skin-weight methods and weight metrics: `compute_weights_arrays`, `weight_metrics_arrays`
//! (the Python layer wraps them as `dermis.compute_weights` / `dermis.weight_metrics`).

use dermis::mesh::Mesh;
use dermis::weights::metrics::{agreement, smoothness, stability_with};
use dermis::weights::{bones_for, influences_for_bones, post, Influences, Method, PostOptions, WeightOptions, Weights};
use glam::Vec3;
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::to_py_err;
use crate::skeleton::{PySkeleton, PyWeights};

fn read_mesh(vertices: &PyArrayLike2<'_, f32, AllowTypeChange>, faces: &PyArrayLike2<'_, i64, AllowTypeChange>) -> PyResult<Mesh> {
    if vertices.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("vertices: expected shape [n, 3], got {:?}", vertices.shape())));
    }
    if faces.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("faces: expected shape [m, 3], got {:?}", faces.shape())));
    }
    let v = vertices.as_array();
    let positions: Vec<Vec3> = v.rows().into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect();
    let mut out_faces = Vec::with_capacity(faces.shape()[0]);
    for (i, r) in faces.as_array().rows().into_iter().enumerate() {
        let mut f = [0u32; 3];
        for c in 0..3 {
            let x = r[c];
            if x < 0 || x >= positions.len() as i64 {
                return Err(PyValueError::new_err(format!("faces[{i}, {c}] = {x} is not a vertex index (there are {})", positions.len())));
            }
            f[c] = x as u32;
        }
        out_faces.push(f);
    }
    Ok(Mesh { positions, faces: out_faces, ..Default::default() })
}

fn read_points(points: Option<PyArrayLike2<'_, f32, AllowTypeChange>>, what: &str) -> PyResult<Option<Vec<Vec3>>> {
    match points {
        None => Ok(None),
        Some(t) => {
            if t.shape()[1] != 3 {
                return Err(PyValueError::new_err(format!("{what}: expected shape [J, 3], got {:?}", t.shape())));
            }
            Ok(Some(t.as_array().rows().into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect()))
        }
    }
}

fn options(max_influences: usize, threshold: f32, tails: Option<PyArrayLike2<'_, f32, AllowTypeChange>>) -> PyResult<WeightOptions> {
    let tails = match tails {
        None => None,
        Some(t) => {
            if t.shape()[1] != 3 {
                return Err(PyValueError::new_err(format!("tails: expected shape [J, 3], got {:?}", t.shape())));
            }
            Some(t.as_array().rows().into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect())
        }
    };
    Ok(WeightOptions { post: PostOptions { max_influences, threshold }, tails, ..Default::default() })
}

/// Computes skin weights from arrays (see ``dermis.compute_weights``).
#[pyfunction]
#[pyo3(signature = (vertices, faces, skeleton, method="heat", max_influences=4, threshold=0.01, tails=None, authored=None, progress=None, joint_positions=None))]
#[allow(clippy::too_many_arguments)]
fn compute_weights_arrays(
    py: Python<'_>,
    vertices: PyArrayLike2<'_, f32, AllowTypeChange>,
    faces: PyArrayLike2<'_, i64, AllowTypeChange>,
    skeleton: &PySkeleton,
    method: &str,
    max_influences: usize,
    threshold: f32,
    tails: Option<PyArrayLike2<'_, f32, AllowTypeChange>>,
    authored: Option<&PyWeights>,
    progress: Option<PyObject>,
    joint_positions: Option<PyArrayLike2<'_, f32, AllowTypeChange>>,
) -> PyResult<PyWeights> {
    let joint_positions = read_points(joint_positions, "joint_positions")?;
    let method = Method::from_name(method).map_err(to_py_err)?;
    let mesh = read_mesh(&vertices, &faces)?;
    let opts = options(max_influences, threshold, tails)?;
    let skel = skeleton.inner.clone();
    let raw: Influences = match method {
        Method::Authored => {
            let w = authored.ok_or_else(|| PyValueError::new_err("method 'authored' needs the painted weights (authored=...)"))?;
            if w.inner.num_vertices() != mesh.positions.len() {
                return Err(PyValueError::new_err(format!("authored weights cover {} vertices, the mesh has {}", w.inner.num_vertices(), mesh.positions.len())));
            }
            Influences::from_weights(&w.inner)
        }
        m => {
            let cb = progress.map(|p| {
                move |done: usize, total: usize| {
                    Python::with_gil(|py| {
                        let _ = p.call1(py, (done, total));
                    })
                }
            });
            let cb_ref: Option<&(dyn Fn(usize, usize) + Sync)> = cb.as_ref().map(|c| c as &(dyn Fn(usize, usize) + Sync));
            py.allow_threads(|| {
                let bones = bones_for(&skel, joint_positions.as_deref(), &opts)?;
                influences_for_bones(&mesh, &bones, m, &opts, cb_ref)
            })
            .map_err(to_py_err)?
        }
    };
    let w = post::finalize(&raw, skel.len(), opts.post).map_err(to_py_err)?;
    Ok(PyWeights { inner: w })
}

/// Weight quality measures from arrays (see ``dermis.weight_metrics``).
#[pyfunction]
#[pyo3(signature = (vertices, faces, skeleton, weights, reference=None, method=None, max_influences=4, threshold=0.01, tails=None, joints=None, label_threshold=0.05, joint_positions=None))]
#[allow(clippy::too_many_arguments)]
fn weight_metrics_arrays<'py>(
    py: Python<'py>,
    vertices: PyArrayLike2<'_, f32, AllowTypeChange>,
    faces: PyArrayLike2<'_, i64, AllowTypeChange>,
    skeleton: &PySkeleton,
    weights: &PyWeights,
    reference: Option<&PyWeights>,
    method: Option<&str>,
    max_influences: usize,
    threshold: f32,
    tails: Option<PyArrayLike2<'_, f32, AllowTypeChange>>,
    joints: Option<Vec<usize>>,
    label_threshold: f32,
    joint_positions: Option<PyArrayLike2<'_, f32, AllowTypeChange>>,
) -> PyResult<Bound<'py, PyDict>> {
    let joint_positions = read_points(joint_positions, "joint_positions")?;
    let mesh = read_mesh(&vertices, &faces)?;
    let opts = options(max_influences, threshold, tails)?;
    let skel = skeleton.inner.clone();
    let w: Weights = weights.inner.clone();
    let out = PyDict::new(py);
    let s = py.allow_threads(|| smoothness(&mesh.positions, &mesh.faces, &w)).map_err(to_py_err)?;
    out.set_item("smoothness", s)?;
    match method.map(Method::from_name).transpose().map_err(to_py_err)? {
        Some(m) if m != Method::Authored => {
            let st = py
                .allow_threads(|| {
                    let bones = bones_for(&skel, joint_positions.as_deref(), &opts)?;
                    stability_with(&mesh, &|mm: &Mesh| post::finalize(&influences_for_bones(mm, &bones, m, &opts, None)?, skel.len(), opts.post))
                })
                .map_err(to_py_err)?;
            out.set_item("stability_subdivision", st.subdivision)?;
            out.set_item("stability_subdivision_percent", st.subdivision_percent)?;
            out.set_item("stability_jitter", st.jitter)?;
            out.set_item("stability_jitter_percent", st.jitter_percent)?;
        }
        _ => {}
    }
    if let Some(r) = reference {
        let r = r.inner.clone();
        let a = py.allow_threads(|| agreement(&w, &r, skel.len(), None, joints.as_deref(), label_threshold)).map_err(to_py_err)?;
        out.set_item("auc", a.auc)?;
        out.set_item("average_precision", a.average_precision)?;
        out.set_item("precision", a.precision.into_pyarray(py))?;
        out.set_item("recall", a.recall.into_pyarray(py))?;
        out.set_item("fpr", a.fpr.into_pyarray(py))?;
        out.set_item("tpr", a.tpr.into_pyarray(py))?;
        out.set_item("l1", a.l1)?;
        out.set_item("dominant_agreement", a.dominant_agreement)?;
        out.set_item("positives", a.positives)?;
        out.set_item("samples", a.samples)?;
    }
    Ok(out)
}

/// Loads a character for the weight tools: a ``.glb``/``.gltf`` file, or a MakeHuman
/// ``.mhskel`` (its ``base.obj`` and ``default_weights.mhw`` beside it, or named by
/// ``weights_file``). Returns ``(name, vertices [n,3] f32, faces [m,3] int32, skeleton,
/// joint_positions [J,3] f32 (bind pose), weights or None)``.
#[pyfunction]
fn load_character_arrays<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
) -> PyResult<(String, Bound<'py, numpy::PyArray2<f32>>, Bound<'py, numpy::PyArray2<i32>>, PySkeleton, Bound<'py, numpy::PyArray2<f32>>, Option<PyWeights>)> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    let character = if ext == "mhskel" {
        let dir = path.parent().unwrap_or(std::path::Path::new("."));
        dermis::character::load_makehuman(dir.join("base.obj"), &path, dir.join("default_weights.mhw")).map_err(to_py_err)?
    } else {
        dermis::character::load(&path).map_err(to_py_err)?.character
    };
    let n = character.mesh.positions.len();
    let verts: Vec<f32> = character.mesh.positions.iter().flat_map(|p| p.to_array()).collect();
    let faces: Vec<i32> = character.mesh.faces.iter().flat_map(|f| f.map(|i| i as i32)).collect();
    let joints: Vec<f32> = dermis::weights::bind_positions(&character).iter().flat_map(|p| p.to_array()).collect();
    let nj = character.skeleton.len();
    let nf = character.mesh.faces.len();
    Ok((
        character.name.clone(),
        numpy::ndarray::Array2::from_shape_vec((n, 3), verts).expect("n×3").into_pyarray(py),
        numpy::ndarray::Array2::from_shape_vec((nf, 3), faces).expect("m×3").into_pyarray(py),
        PySkeleton { inner: character.skeleton },
        numpy::ndarray::Array2::from_shape_vec((nj, 3), joints).expect("J×3").into_pyarray(py),
        character.weights.map(|w| PyWeights { inner: w }),
    ))
}

/// The method names, in table order.
#[pyfunction]
fn weight_methods() -> Vec<&'static str> {
    Method::ALL.iter().map(|m| m.name()).collect()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(compute_weights_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(weight_metrics_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(weight_methods, m)?)?;
    m.add_function(wrap_pyfunction!(load_character_arrays, m)?)?;
    Ok(())
}
