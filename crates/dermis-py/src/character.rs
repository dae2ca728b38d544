//! `dermis.Character`, `dermis.load_character` and the writers (`save_gltf`, `save_gltf_morph`,
//! `save_mdd`, `save_obj`, `save_ply`).
//!
//! A file's first animation crosses as a `dermis.Motion` on the character's skeleton (what
//! `load_motion` returns), its name beside it; writers take a `Motion`, or local transforms
//! `[F, J, 4, 4]` float64 with a frame rate.

use dermis::character::{self, Character};
use dermis::io::{self, CharacterOptions};
use dermis::motion::Motion;
use glam::Vec3;
use numpy::{AllowTypeChange, IntoPyArray, PyArray2, PyArrayLike2, PyArrayLike3, PyArrayLike4, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{array_to_mat4s, faces_array, faces_from, mat4s_to_array, point_frames, points_array, points_from, to_py_err, value_error, invalid};
use crate::job::PyAnimated;
use crate::motion::PyMotion;
use crate::skeleton::{PySkeleton, PyWeights};

/// A mesh bound to a skeleton, with optional authored weights, its parts and materials and the file's animations.
///
/// Attributes
/// ----------
/// name : str
/// vertices : numpy.ndarray
///     ``[n, 3]`` float32 bind-pose positions, metres, Y up.
/// faces : numpy.ndarray
///     ``[m, 3]`` int32 triangles, counter-clockwise seen from outside.
/// normals : numpy.ndarray
///     ``[n, 3]`` float32 unit normals.
/// uvs : numpy.ndarray or None
///     ``[n, 2]`` float32 texture coordinates (origin bottom-left), where the file has them.
/// skeleton : dermis.Skeleton
/// inverse_bind : numpy.ndarray
///     ``[J, 4, 4]`` float64; skinning transform = posed world · inverse bind.
/// weights : dermis.Weights or None
///     The authored (painted) weights.
/// animations : dict of str to dermis.Motion
///     Every animation of the file, in file order, each keeping its key times.
/// animation : dermis.Motion or None
///     The first of ``animations`` (kept for compatibility).
/// animation_name : str or None
///     Its name in the file (``animation<i>`` where it has none).
/// parts : list of dermis.Part
///     The file's meshes, tiling the vertices and faces in order.
/// materials : list of dermis.Material
/// images : list of dermis.Image
/// humanoid : dict of str to str
///     VRM humanoid bones, role → joint name.
/// warnings : list of str
///     What the reader noticed and worked around.
/// format : str or None
///     The format the loader recognised.
#[pyclass(name = "Character", module = "dermis", frozen)]
#[derive(Clone)]
pub struct PyCharacter {
    pub inner: Character,
    /// The file's animations, in file order.
    pub animations: Vec<character::Animation>,
    /// What the reader noticed and worked around.
    pub warnings: Vec<String>,
    /// The format the loader recognised (`None` for characters built in code).
    pub format: Option<&'static str>,
}

impl PyCharacter {
    /// A character built in code: no animations, warnings or file format.
    pub fn built(inner: Character) -> Self {
        PyCharacter { inner, animations: Vec::new(), warnings: Vec::new(), format: None }
    }
}

/// One piece of a character (``Character.parts``): a contiguous run of its vertices and faces
/// with one material.
///
/// Attributes
/// ----------
/// name : str
///     The mesh node's name (``:<primitive>`` appended when the node has several).
/// kind : str
///     ``"skinned"``, ``"rigid"`` (follows one joint) or ``"static"`` (does not move).
/// joint : str or None
///     The joint a rigid part follows.
/// material : int or None
///     Index into ``Character.materials``.
/// vertices : tuple of int
///     ``(start, stop)`` of its vertices in ``Character.vertices``.
/// faces : tuple of int
///     ``(start, stop)`` of its faces in ``Character.faces``.
/// morph_targets : list of str
///     The names of its morph targets.
#[pyclass(name = "Part", module = "dermis", frozen, get_all)]
#[derive(Clone)]
pub struct PyPart {
    name: String,
    kind: &'static str,
    joint: Option<String>,
    material: Option<usize>,
    vertices: (usize, usize),
    faces: (usize, usize),
    morph_targets: Vec<String>,
}

#[pymethods]
impl PyPart {
    fn __repr__(&self) -> String {
        format!("<dermis.Part '{}': {}, {} vertices, {} faces>", self.name, self.kind, self.vertices.1 - self.vertices.0, self.faces.1 - self.faces.0)
    }
}

/// A metallic-roughness material (``Character.materials``), as glTF 2.0 defines it.
///
/// Attributes
/// ----------
/// name : str
/// base_color : tuple of float
///     Linear RGBA base colour factor.
/// metallic, roughness : float
/// emissive : tuple of float
///     Linear RGB emissive factor.
/// alpha_mode : str
///     ``"OPAQUE"``, ``"MASK"`` or ``"BLEND"``.
/// alpha_cutoff : float
/// double_sided, unlit : bool
/// textures : dict of str to int
///     glTF slot name (``baseColorTexture``, ``normalTexture``, ...) to the index of its image in
///     ``Character.images``.
#[pyclass(name = "Material", module = "dermis", frozen, get_all)]
#[derive(Clone)]
pub struct PyMaterial {
    name: String,
    base_color: (f32, f32, f32, f32),
    metallic: f32,
    roughness: f32,
    emissive: (f32, f32, f32),
    alpha_mode: &'static str,
    alpha_cutoff: f32,
    double_sided: bool,
    unlit: bool,
    textures: std::collections::BTreeMap<&'static str, usize>,
}

#[pymethods]
impl PyMaterial {
    fn __repr__(&self) -> String {
        format!("<dermis.Material '{}': base colour {:?}, {} textures>", self.name, self.base_color, self.textures.len())
    }
}

/// An encoded image (``Character.images``), kept byte for byte.
///
/// Attributes
/// ----------
/// name : str
/// mime_type : str
///     ``image/png``, ``image/jpeg``, ...
/// size : int
///     Its length in bytes.
#[pyclass(name = "Image", module = "dermis", frozen)]
pub struct PyImage {
    #[pyo3(get)]
    name: String,
    #[pyo3(get)]
    mime_type: String,
    bytes: Vec<u8>,
}

#[pymethods]
impl PyImage {
    #[getter]
    fn size(&self) -> usize {
        self.bytes.len()
    }

    /// The encoded file.
    #[getter]
    fn data<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        pyo3::types::PyBytes::new(py, &self.bytes)
    }

    fn __repr__(&self) -> String {
        format!("<dermis.Image '{}': {}, {} bytes>", self.name, self.mime_type, self.bytes.len())
    }
}

fn format_label(f: io::CharacterFormat) -> &'static str {
    match f {
        io::CharacterFormat::Glb => "glb",
        io::CharacterFormat::Gltf => "gltf",
        io::CharacterFormat::Fbx => "fbx",
        io::CharacterFormat::Obj => "obj",
        io::CharacterFormat::MakeHuman => "makehuman",
    }
}

#[pymethods]
impl PyCharacter {
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Builds a character from arrays (see the class docs); ``joint_positions`` ``[J, 3]``
    /// stands for a bind pose of pure translations when there are no inverse bind matrices.
    #[new]
    #[pyo3(signature = (name, vertices, faces, skeleton, inverse_bind=None, joint_positions=None, weights=None, normals=None, uvs=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        name: String,
        vertices: &Bound<'_, PyAny>,
        faces: &Bound<'_, PyAny>,
        skeleton: &PySkeleton,
        inverse_bind: Option<PyArrayLike3<'_, f64, AllowTypeChange>>,
        joint_positions: Option<&Bound<'_, PyAny>>,
        weights: Option<&PyWeights>,
        normals: Option<&Bound<'_, PyAny>>,
        uvs: Option<PyArrayLike2<'_, f32, AllowTypeChange>>,
    ) -> PyResult<Self> {
        let positions = points_from(vertices, "positions")?;
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(invalid(format!("positions[{i}]"), format!("{:?} is not finite", positions[i].to_array())));
        }
        let faces = faces_from(faces, positions.len())?;
        let nj = skeleton.inner.len();
        let inverse_bind = match (inverse_bind, joint_positions) {
            (Some(_), Some(_)) => return Err(invalid("Character", "give inverse_bind or joint_positions, not both")),
            (Some(ib), None) => {
                let m = array_to_mat4s(ib.as_array(), "inverse_bind")?;
                if m.len() != nj {
                    return Err(invalid("inverse_bind", format!("{} matrices for {nj} joints", m.len())));
                }
                m
            }
            (None, Some(p)) => {
                let p = points_from(p, "joint_positions")?;
                if p.len() != nj {
                    return Err(invalid("joint_positions", format!("{} positions for {nj} joints", p.len())));
                }
                p.iter().map(|q| glam::DMat4::from_translation(-q.as_dvec3())).collect()
            }
            (None, None) => skeleton.inner.rest_world().iter().map(|m| m.inverse()).collect(),
        };
        let normals = match normals {
            Some(nr) => {
                let nr = points_from(nr, "normals")?;
                if nr.len() != positions.len() {
                    return Err(invalid("normals", format!("{} normals for {} vertices", nr.len(), positions.len())));
                }
                nr
            }
            None => character::compute_normals(&positions, &faces),
        };
        let uvs = match uvs {
            Some(u) if u.shape()[1] == 2 && u.shape()[0] == positions.len() => Some(u.as_array().rows().into_iter().map(|r| glam::Vec2::new(r[0], r[1])).collect()),
            Some(u) => return Err(invalid("uvs", format!("expected shape [{}, 2], got {:?}", positions.len(), u.shape()))),
            None => None,
        };
        if let Some(w) = weights {
            w.inner.validate(nj).map_err(to_py_err)?;
            if w.inner.num_vertices() != positions.len() {
                return Err(invalid("weights", format!("weights for {} vertices, the mesh has {}", w.inner.num_vertices(), positions.len())));
            }
        }
        let mesh = character::Mesh { positions, normals, uvs, colors: None, faces };
        let inner = Character::new(name, mesh, skeleton.inner.clone(), inverse_bind, weights.map(|w| w.inner.clone()));
        Ok(PyCharacter::built(inner))
    }

    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        points_array(py, &self.inner.mesh.positions)
    }

    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i32>> {
        faces_array(py, &self.inner.mesh.faces)
    }

    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        points_array(py, &self.inner.mesh.normals)
    }

    /// ``[J, 3]`` float32 joint positions in the bind pose (the space of the mesh).
    #[getter]
    fn joint_positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        points_array(py, &dermis::weights::bind_positions(&self.inner))
    }

    #[getter]
    fn uvs<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f32>>> {
        self.inner.mesh.uvs.as_ref().map(|u| {
            numpy::ndarray::Array2::from_shape_vec((u.len(), 2), u.iter().flat_map(|t| t.to_array()).collect()).expect("n·2").into_pyarray(py)
        })
    }

    #[getter]
    fn skeleton(&self) -> PySkeleton {
        PySkeleton { inner: self.inner.skeleton.clone() }
    }

    #[getter]
    fn inverse_bind<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray3<f64>> {
        mat4s_to_array(&self.inner.inverse_bind).into_pyarray(py)
    }

    #[getter]
    fn weights(&self) -> Option<PyWeights> {
        self.inner.weights.clone().map(|inner| PyWeights { inner })
    }

    /// The first of ``animations`` (kept for compatibility).
    #[getter]
    fn animation(&self) -> Option<PyMotion> {
        self.animations.first().map(|a| PyMotion::wrap(a.motion.clone(), None, Vec::new()))
    }

    #[getter]
    fn animation_name(&self) -> Option<String> {
        self.animations.first().map(|a| a.name.clone())
    }

    /// Every animation of the file, name → ``Motion`` on this character's skeleton, in file
    /// order.
    #[getter]
    fn animations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for a in &self.animations {
            d.set_item(&a.name, PyMotion::wrap(a.motion.clone(), None, Vec::new()))?;
        }
        Ok(d)
    }

    /// The reader's warnings (what it noticed in the file and worked around).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }

    /// ``"glb"``, ``"gltf"``, ``"fbx"``, ``"obj"`` or ``"makehuman"``; None when built in code.
    #[getter]
    fn format(&self) -> Option<&'static str> {
        self.format
    }

    #[getter]
    fn parts(&self) -> Vec<PyPart> {
        let names = &self.inner.skeleton.names;
        self.inner
            .parts
            .iter()
            .map(|p| PyPart {
                name: p.name.clone(),
                kind: p.kind.label(),
                joint: match p.kind {
                    character::PartKind::Rigid { joint } => names.get(joint).cloned(),
                    _ => None,
                },
                material: p.material,
                vertices: (p.vertices.start, p.vertices.end),
                faces: (p.faces.start, p.faces.end),
                morph_targets: p.morph_targets.iter().map(|t| t.name.clone()).collect(),
            })
            .collect()
    }

    #[getter]
    fn materials(&self) -> Vec<PyMaterial> {
        let textures = &self.inner.shading.textures;
        self.inner
            .shading
            .materials
            .iter()
            .map(|m| PyMaterial {
                name: m.name.clone(),
                base_color: m.base_color.into(),
                metallic: m.metallic,
                roughness: m.roughness,
                emissive: m.emissive.into(),
                alpha_mode: match m.alpha_mode {
                    character::AlphaMode::Opaque => "OPAQUE",
                    character::AlphaMode::Mask => "MASK",
                    character::AlphaMode::Blend => "BLEND",
                },
                alpha_cutoff: m.alpha_cutoff,
                double_sided: m.double_sided,
                unlit: m.unlit,
                textures: m.texture_slots().filter_map(|(slot, s)| textures.get(s.texture).map(|t| (slot, t.image))).collect(),
            })
            .collect()
    }

    #[getter]
    fn images(&self) -> Vec<PyImage> {
        self.inner.shading.images.iter().map(|i| PyImage { name: i.name.clone(), mime_type: i.mime_type.clone(), bytes: i.bytes.clone() }).collect()
    }

    /// VRM humanoid bones: role → joint name, in the file's order (empty elsewhere).
    #[getter]
    fn humanoid<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (role, joint) in &self.inner.humanoid {
            d.set_item(role, joint)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "<dermis.Character '{}': {} vertices, {} faces, {} joints{}{}>",
            self.inner.name,
            self.inner.mesh.positions.len(),
            self.inner.mesh.faces.len(),
            self.inner.skeleton.len(),
            self.inner.weights.as_ref().map_or(String::new(), |w| format!(", weights K={}", w.k)),
            match self.animations.len() {
                0 => String::new(),
                1 => format!(", animation {} frames", self.animations[0].motion.num_frames()),
                n => format!(", {n} animations"),
            },
        )
    }
}

/// Loads a character (the core's ``io::load_character``), its format recognised by its bytes.
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     ``.glb``/``.gltf``/``.vrm`` or ``.fbx`` (binary or ASCII; every mesh as a part, rig,
///     weights, materials, every animation), ``.obj`` (a mesh; a MakeHuman base
///     mesh binds to the one ``.mhskel`` beside it), or a MakeHuman ``.mhskel``.
/// skeleton : str or os.PathLike, optional
///     MakeHuman ``.mhskel`` to bind an ``.obj`` to (default: the one beside it).
/// weights : str or os.PathLike, optional
///     MakeHuman ``.mhw`` (default: the one the skeleton names, or the one beside it).
/// mesh_only : bool, default False
///     Read an ``.obj`` as a bare mesh even when a rig lies beside it.
///
/// Returns
/// -------
/// Character
#[pyfunction]
#[pyo3(signature = (path, skeleton=None, weights=None, mesh_only=false))]
fn load_character(py: Python<'_>, path: std::path::PathBuf, skeleton: Option<std::path::PathBuf>, weights: Option<std::path::PathBuf>, mesh_only: bool) -> PyResult<PyCharacter> {
    let options = CharacterOptions { skeleton, weights, mesh_only };
    let loaded = py.allow_threads(|| io::load_character(&path, &options)).map_err(to_py_err)?;
    Ok(PyCharacter { inner: loaded.character, animations: loaded.animations, warnings: loaded.warnings, format: Some(format_label(loaded.format)) })
}

/// An animation argument: a `Motion` on the character's skeleton (same joint names, in
/// order), a dict ``{"local": [F, J, 4, 4], "fps": float}`` or an array with the ``fps``
/// keyword.
fn animation_arg(obj: &Bound<'_, PyAny>, fps: Option<f64>, c: &Character) -> PyResult<Motion> {
    if let Ok(m) = obj.downcast::<PyMotion>() {
        let m = &m.get().inner;
        if m.skeleton.names != c.skeleton.names || m.skeleton.parents != c.skeleton.parents {
            return Err(value_error(format!(
                "animation: the motion's skeleton ({} joints, first '{}') is not the character's ({} joints, first '{}'); retarget it first (dermis.retarget(motion, character).motion)",
                m.skeleton.len(),
                m.skeleton.names.first().map_or("", String::as_str),
                c.skeleton.len(),
                c.skeleton.names.first().map_or("", String::as_str),
            )));
        }
        return Ok(Motion { skeleton: c.skeleton.clone(), fps: m.fps, local: m.local.clone(), times: m.times.clone() });
    }
    let (local_obj, fps) = if let Ok(d) = obj.downcast::<PyDict>() {
        let local = d.get_item("local")?.ok_or_else(|| value_error("animation dict needs 'local' ([F, J, 4, 4])"))?;
        let fps = match d.get_item("fps")? {
            Some(f) => f.extract::<f64>()?,
            None => fps.ok_or_else(|| value_error("animation dict needs 'fps'"))?,
        };
        (local, fps)
    } else {
        (obj.clone(), fps.ok_or_else(|| value_error("save_gltf: an animation array needs fps="))?)
    };
    let local: PyArrayLike4<'_, f64, AllowTypeChange> = local_obj.extract()?;
    let shape = local.shape().to_vec();
    let nj = c.skeleton.len();
    if shape[1] != nj || shape[2] != 4 || shape[3] != 4 {
        return Err(value_error(format!("animation: expected [F, {nj}, 4, 4] local transforms, got {shape:?}")));
    }
    let arr = local.as_array();
    let flat = arr.into_shape_with_order((shape[0] * nj, 4, 4)).map_err(|e| value_error(e.to_string()))?;
    let local = array_to_mat4s(flat, "animation")?;
    Ok(Motion { skeleton: c.skeleton.clone(), fps, local, times: None })
}

/// Writes a character as binary glTF (GLB).
///
/// Parameters
/// ----------
/// path : str or os.PathLike
/// character : Character
/// animation : Motion, dict or numpy.ndarray, optional
///     A ``Motion`` on the character's skeleton (``Character.animation``,
///     ``Retargeted.motion``), ``{"local": [F, J, 4, 4], "fps": float}``, or a ``[F, J, 4, 4]``
///     float64 array of local joint transforms with ``fps``.
/// weights : Weights, optional
///     Skin weights to write instead of the character's own (``K <= 8``).
/// fps : float, optional
///     Frame rate of an array ``animation``.
#[pyfunction]
#[pyo3(signature = (path, character, animation=None, weights=None, fps=None))]
fn save_gltf(py: Python<'_>, path: std::path::PathBuf, character: &PyCharacter, animation: Option<&Bound<'_, PyAny>>, weights: Option<&PyWeights>, fps: Option<f64>) -> PyResult<()> {
    let motion = animation.map(|a| animation_arg(a, fps, &character.inner)).transpose()?;
    let w = weights.map(|w| &w.inner);
    py.allow_threads(|| character::write_glb(&path, &character.inner, w, motion.as_ref())).map_err(to_py_err)
}

/// Posed frames: an ``Animated`` (its skinned frames, read in place) or an ``[F, n, 3]`` array.
fn frames_arg(frames: &Bound<'_, PyAny>) -> PyResult<(Vec<Vec3>, usize)> {
    if let Ok(a) = frames.downcast::<PyAnimated>() {
        let a = &a.get().inner;
        let n = a.posed.len().checked_div(a.num_frames()).unwrap_or(0);
        return Ok((a.posed.iter().map(|p| Vec3::from_array(*p)).collect(), n));
    }
    point_frames(frames, "frames")
}

/// The frame times of baked frames: `f / fps` when `fps` is given, else an ``Animated``'s own
/// ([`dermis::job::Animated::times`]: a keyed clip keeps its spacing).
fn frame_times(frames: &Bound<'_, PyAny>, num_frames: usize, fps: Option<f64>, what: &str) -> PyResult<Vec<f64>> {
    match (fps, frames.downcast::<PyAnimated>()) {
        (Some(fps), _) => {
            if !(fps.is_finite() && fps > 0.0) {
                return Err(value_error(format!("{what}: fps {fps} is not a positive frame rate")));
            }
            Ok((0..num_frames).map(|f| f as f64 / fps).collect())
        }
        (None, Ok(a)) => Ok(a.get().inner.times()),
        (None, Err(_)) => Err(value_error(format!("{what}: frames given as an array need fps="))),
    }
}

/// Writes a baked vertex animation as GLB morph targets (for short clips).
///
/// Parameters
/// ----------
/// path : str or os.PathLike
/// character : Character
///     Gives the base mesh (faces, normals, UVs).
/// frames : array_like
///     ``[F, n, 3]`` float32 deformed positions, or an ``Animated``.
/// fps : float, optional
///     Frame ``f`` at ``f / fps``. Default (an ``Animated`` only): its frames' own times
///     (``Animated.times``).
#[pyfunction]
#[pyo3(signature = (path, character, frames, fps = None))]
fn save_gltf_morph(py: Python<'_>, path: std::path::PathBuf, character: &PyCharacter, frames: &Bound<'_, PyAny>, fps: Option<f64>) -> PyResult<()> {
    let (pts, n) = frames_arg(frames)?;
    if n != character.inner.mesh.positions.len() {
        return Err(value_error(format!("frames have {n} vertices, the character {}", character.inner.mesh.positions.len())));
    }
    let times = frame_times(frames, pts.len().checked_div(n).unwrap_or(0), fps, "save_gltf_morph")?;
    py.allow_threads(|| character::write_glb_morph_at(&path, &character.inner, &pts, &times)).map_err(to_py_err)
}

/// Writes an MDD point cache (Blender imports it).
///
/// Parameters
/// ----------
/// path : str or os.PathLike
/// frames : array_like
///     ``[F, n, 3]`` float32 positions per frame, or an ``Animated``.
/// fps : float, optional
///     Frame ``f`` at ``f / fps``. Default (an ``Animated`` only): its frames' own times
///     (``Animated.times``), which MDD stores per frame.
#[pyfunction]
#[pyo3(signature = (path, frames, fps = None))]
fn save_mdd(py: Python<'_>, path: std::path::PathBuf, frames: &Bound<'_, PyAny>, fps: Option<f64>) -> PyResult<()> {
    let (pts, n) = frames_arg(frames)?;
    let times = frame_times(frames, pts.len().checked_div(n).unwrap_or(0), fps, "save_mdd")?;
    py.allow_threads(|| character::write_mdd_at(&path, &pts, n, &times)).map_err(to_py_err)
}

fn mesh_args(vertices: &Bound<'_, PyAny>, faces: &Bound<'_, PyAny>) -> PyResult<(Vec<Vec3>, Vec<[u32; 3]>)> {
    let v = points_from(vertices, "vertices")?;
    let f = faces_from(faces, v.len())?;
    Ok((v, f))
}

/// Writes one frame as Wavefront OBJ. ``vertices`` ``[n, 3]``, ``faces`` ``[m, 3]``.
#[pyfunction]
fn save_obj(path: std::path::PathBuf, vertices: &Bound<'_, PyAny>, faces: &Bound<'_, PyAny>) -> PyResult<()> {
    let (v, f) = mesh_args(vertices, faces)?;
    character::write_obj(&path, &v, &f).map_err(to_py_err)
}

/// Writes one frame as binary PLY. ``vertices`` ``[n, 3]``, ``faces`` ``[m, 3]``.
#[pyfunction]
fn save_ply(path: std::path::PathBuf, vertices: &Bound<'_, PyAny>, faces: &Bound<'_, PyAny>) -> PyResult<()> {
    let (v, f) = mesh_args(vertices, faces)?;
    character::write_ply(&path, &v, &f).map_err(to_py_err)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCharacter>()?;
    m.add_class::<PyPart>()?;
    m.add_class::<PyMaterial>()?;
    m.add_class::<PyImage>()?;
    m.add_function(wrap_pyfunction!(load_character, m)?)?;
    m.add_function(wrap_pyfunction!(save_gltf, m)?)?;
    m.add_function(wrap_pyfunction!(save_gltf_morph, m)?)?;
    m.add_function(wrap_pyfunction!(save_mdd, m)?)?;
    m.add_function(wrap_pyfunction!(save_obj, m)?)?;
    m.add_function(wrap_pyfunction!(save_ply, m)?)?;
    Ok(())
}
