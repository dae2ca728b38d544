//! `dermis.procedural_character`, `dermis.range_of_motion` and `dermis.retarget`.

use std::collections::BTreeMap;

use dermis::character::procedural::{procedural_character as build_character, procedural_skeleton};
use dermis::character::range_of_motion::range_of_motion as build_range_of_motion;
use dermis::retarget::{joint_map_for, match_posture, JointMap, RetargetOptions, Retargeted};
use numpy::{IntoPyArray, PyArray4};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::character::PyCharacter;
use crate::job::joint_map_arg;
use crate::convert::to_py_err;
use crate::convert::mat4s_to_array4 as mats_to_array4;
use crate::motion::PyMotion;

/// The built-in procedural character: a smooth, watertight, manifold humanoid (about 23k
/// vertices) around a 31-joint skeleton with the CMU ASF joint names, in a T-pose, Y up,
/// 1.75 m tall, soles on y = 0. It has no authored weights.
///
/// Returns
/// -------
/// Character
#[pyfunction]
fn procedural_character(py: Python<'_>) -> PyCharacter {
    let inner = py.allow_threads(build_character);
    PyCharacter::built(inner)
}

/// The built-in range-of-motion clip for the procedural skeleton (30 fps, about 15 s): knees
/// and elbows bent to 150°, shoulders raised and lowered, forearms and thighs twisted ±180°,
/// spine bent forward and sideways.
///
/// Returns
/// -------
/// Motion
///     On the skeleton of :func:`procedural_character`; :func:`range_of_motion_segments`
///     lists which frames hold which pose.
#[pyfunction]
fn range_of_motion(py: Python<'_>) -> PyResult<PyMotion> {
    let rom = py.allow_threads(|| build_range_of_motion(&procedural_skeleton())).map_err(to_py_err)?;
    Ok(PyMotion::wrap(rom.motion, None, Vec::new()))
}

/// The segment table of :func:`range_of_motion`.
///
/// Returns
/// -------
/// list of dict
///     ``{"name", "joints", "start", "end", "holds": [{"label", "angle_deg", "start", "end"}]}``;
///     frames are ``start <= f < end``.
#[pyfunction]
fn range_of_motion_segments<'py>(py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let rom = build_range_of_motion(&procedural_skeleton()).map_err(to_py_err)?;
    rom.segments
        .iter()
        .map(|s| {
            let d = PyDict::new(py);
            d.set_item("name", s.name)?;
            d.set_item("joints", s.joints.clone())?;
            d.set_item("start", s.start)?;
            d.set_item("end", s.end)?;
            let holds = s
                .holds
                .iter()
                .map(|h| {
                    let hd = PyDict::new(py);
                    hd.set_item("label", &h.label)?;
                    hd.set_item("angle_deg", h.angle_deg)?;
                    hd.set_item("start", h.start)?;
                    hd.set_item("end", h.end)?;
                    Ok(hd)
                })
                .collect::<PyResult<Vec<_>>>()?;
            d.set_item("holds", holds)?;
            Ok(d)
        })
        .collect()
}

/// A motion put onto a character's skeleton (the result of :func:`retarget`).
#[pyclass(name = "Retargeted", module = "dermis", frozen)]
pub struct PyRetargeted {
    pub inner: Retargeted,
    /// The joint map used, with its roles.
    pub map: JointMap,
    /// Joint names of the source motion, for `mapping`.
    pub source_names: Vec<String>,
}

#[pymethods]
impl PyRetargeted {
    /// ``[F, J, 4, 4]`` float64 skinning transforms: posed world · inverse bind, the input of
    /// :func:`dermis.skin`.
    fn skinning_transforms<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray4<f64>> {
        let j = self.inner.motion.skeleton.len();
        mats_to_array4(&self.inner.skinning, self.inner.motion.num_frames(), j).into_pyarray(py)
    }

    /// ``[F, J, 4, 4]`` float64 posed world transforms of the character's joints.
    fn world_transforms<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray4<f64>> {
        let j = self.inner.motion.skeleton.len();
        mats_to_array4(&self.inner.world, self.inner.motion.num_frames(), j).into_pyarray(py)
    }

    /// The motion on the character's skeleton (local transforms, the source's fps).
    #[getter]
    fn motion(&self) -> PyMotion {
        PyMotion::wrap(self.inner.motion.clone(), None, Vec::new())
    }

    /// ``{character_joint: motion_joint}`` names actually used.
    #[getter]
    fn mapping(&self) -> BTreeMap<String, String> {
        let (c, m) = (&self.inner.motion.skeleton.names, &self.source_names);
        self.inner.mapping.iter().map(|&(t, s)| (c[t].clone(), m[s].clone())).collect()
    }

    /// Where the map came from: ``"roles"`` (inferred on both skeletons), ``"user"``,
    /// ``"roles + user"`` (a partial user map over the inferred one), ``"own skeleton"``.
    #[getter]
    fn map_source(&self) -> String {
        self.map.source.clone()
    }

    /// The map's rows: ``[{"role", "character", "motion", "confidence", "evidence"}]``, one per
    /// mapped joint (``role`` is ``"user"`` for a pair given with ``mapping``).
    #[getter]
    fn roles<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        role_rows(py, &self.map)
    }

    /// What the role inference noted (missing roles, names that contradict the side, …).
    #[getter]
    fn map_notes(&self) -> Vec<String> {
        self.map.notes.clone()
    }

    /// Root translation scale (leg-length ratio, including the unit change).
    #[getter]
    fn scale(&self) -> f64 {
        self.inner.scale
    }

    /// Character joints whose bone is a floor bone (the feet: ankle → toe joint), aligned by
    /// heading only so that they keep their own pitch; the other mapped bones point exactly
    /// along the source's.
    #[getter]
    fn floor_bones(&self) -> Vec<String> {
        let names = &self.inner.motion.skeleton.names;
        self.inner.bones.iter().filter(|b| b.floor).map(|b| names[b.joint].clone()).collect()
    }

    /// Floor-contact lift of the root per frame ``[F]`` float64, metres along +Y (zeros with
    /// ``floor_contact=False``).
    #[getter]
    fn floor_lift(&self) -> Vec<f64> {
        self.inner.floor_lift.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "<dermis.Retargeted: {} frames, {} joints, {} mapped ({})>",
            self.inner.motion.num_frames(),
            self.inner.motion.skeleton.len(),
            self.inner.mapping.len(),
            self.map.source
        )
    }
}

/// Put a motion onto a character's skeleton (the paper's posture matching).
///
/// Parameters
/// ----------
/// motion : Motion
///     Any motion (ASF/AMC, BVH, glTF animation, :func:`range_of_motion`).
/// character : Character
/// mapping : dict, str or os.PathLike, optional
///     ``{"character_joint": "motion_joint", ...}``, or the path of a JSON file holding one.
///     A value ``None`` leaves that character joint unmapped. Default: the map found by
///     inferring joint roles on both skeletons (:func:`joint_map`); a given map overrides only
///     the joints it names. Character joints without a source keep their rest rotation
///     relative to their parent.
///
/// floor_contact : bool
///     Raise the root per frame, smoothed over 0.1 s, just enough that no skin point of the
///     feet goes below the rest floor (default True).
///
/// Returns
/// -------
/// Retargeted
///     ``.skinning_transforms()`` ``[F, J, 4, 4]``, ``.world_transforms()``, ``.motion``,
///     ``.mapping``.
///
/// Raises
/// ------
/// ValueError
///     A map naming joints that do not exist, skeletons matching no preset, non-finite data.
#[pyfunction]
#[pyo3(signature = (motion, character, mapping=None, floor_contact=true))]
fn retarget<'py>(py: Python<'py>, motion: &PyMotion, character: &PyCharacter, mapping: Option<&Bound<'py, PyAny>>, floor_contact: bool) -> PyResult<PyRetargeted> {
    let map = joint_map_arg(mapping)?;
    let (map, inner) = py.allow_threads(|| match_posture(&motion.inner, &character.inner, map.as_ref(), &RetargetOptions { floor_contact })).map_err(to_py_err)?;
    Ok(PyRetargeted { inner, map, source_names: motion.inner.skeleton.names.clone() })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRetargeted>()?;
    m.add_function(wrap_pyfunction!(procedural_character, m)?)?;
    m.add_function(wrap_pyfunction!(range_of_motion, m)?)?;
    m.add_function(wrap_pyfunction!(range_of_motion_segments, m)?)?;
    m.add_function(wrap_pyfunction!(retarget, m)?)?;
    m.add_function(wrap_pyfunction!(joint_map, m)?)?;
    m.add("LOW_CONFIDENCE", dermis::retarget::LOW_CONFIDENCE)?;
    m.add_function(wrap_pyfunction!(joint_roles, m)?)?;
    m.add_function(wrap_pyfunction!(retarget_quality, m)?)?;
    Ok(())
}

/// The rows of a map, for Python.
fn role_rows<'py>(py: Python<'py>, map: &JointMap) -> PyResult<Vec<Bound<'py, PyDict>>> {
    map.roles
        .iter()
        .map(|r| {
            let d = PyDict::new(py);
            d.set_item("role", &r.role)?;
            d.set_item("character", &r.character)?;
            d.set_item("motion", &r.motion)?;
            d.set_item("confidence", r.confidence)?;
            d.set_item("evidence", &r.evidence)?;
            Ok(d)
        })
        .collect()
}

/// The map :func:`retarget` would use, without retargeting.
fn find_map(motion: &PyMotion, character: &PyCharacter, mapping: Option<&Bound<'_, PyAny>>) -> PyResult<JointMap> {
    let user = joint_map_arg(mapping)?;
    let auto = joint_map_for(&character.inner, &motion.inner.skeleton);
    match (user, auto) {
        (Some(u), Ok(a)) => Ok(a.overridden_by(&u)),
        (Some(u), Err(_)) => Ok(u),
        (None, a) => a.map_err(to_py_err),
    }
}

/// The joint map from a motion's skeleton to a character's, found from the joint roles of
/// both (the pelvis, spine, legs, arms, hands and fingers from the hierarchy and the rest
/// pose; names only as evidence; a VRM humanoid map as the truth).
///
/// Parameters
/// ----------
/// motion : Motion
/// character : Character
/// mapping : dict, str or os.PathLike, optional
///     A partial map that overrides the joints it names (``None`` values unmap a joint).
///
/// Returns
/// -------
/// dict
///     ``{"character_joint": "motion_joint"}``, what :func:`retarget` and ``--map`` read.
///
/// Raises
/// ------
/// dermis.RetargetError
///     Either skeleton is not a biped (the message says what was found: limb chains, a
///     horizontal spine) and no mapping was given.
#[pyfunction]
#[pyo3(signature = (motion, character, mapping=None))]
fn joint_map(motion: &PyMotion, character: &PyCharacter, mapping: Option<&Bound<'_, PyAny>>) -> PyResult<BTreeMap<String, String>> {
    Ok(find_map(motion, character, mapping)?.pairs.into_iter().filter(|(_, m)| !m.is_empty()).collect())
}

/// The joint map with its evidence: ``(rows, notes)``, rows as in :attr:`Retargeted.roles`
/// (role, character joint, motion joint, confidence 0–1, evidence), notes what the inference
/// found missing or contradictory. Same arguments as :func:`joint_map`.
#[pyfunction]
#[pyo3(signature = (motion, character, mapping=None))]
fn joint_roles<'py>(py: Python<'py>, motion: &PyMotion, character: &PyCharacter, mapping: Option<&Bound<'py, PyAny>>) -> PyResult<(Vec<Bound<'py, PyDict>>, Vec<String>)> {
    let map = find_map(motion, character, mapping)?;
    Ok((role_rows(py, &map)?, map.notes.clone()))
}

/// How well a retargeted clip kept its source's motion, measured on the character: knee and
/// elbow flexion against the source's, foot skating (planted feet that slide) beside the
/// source's own, floor penetration of the feet's skin, bone-direction agreement. Lengths in
/// the character's units and as shares of its leg length (``*_leg``).
///
/// Returns
/// -------
/// dict or None
///     ``{"leg_length", "bone_direction": {"mean", "min", "aligned_share"}, "limbs": [{"label",
///     "mean_abs_error_deg", "max_abs_error_deg", "mean_target_deg", "mean_source_deg"}],
///     "feet": [{"label", "planted_frames", "plants", "slide_leg", "drift_leg_per_s",
///     "source_slide_leg", "penetration_leg"}]}``; None when the roles of either skeleton
///     cannot be found (a non-biped retargeted by a user map).
#[pyfunction]
fn retarget_quality<'py>(py: Python<'py>, retargeted: &PyRetargeted, motion: &PyMotion, character: &PyCharacter) -> PyResult<Option<Bound<'py, PyDict>>> {
    let q = py.allow_threads(|| dermis::retarget::measure_retarget(&retargeted.inner, &motion.inner, &character.inner, &dermis::retarget::QualityOptions::default())).map_err(to_py_err)?;
    let Some(q) = q else { return Ok(None) };
    let d = PyDict::new(py);
    d.set_item("leg_length", q.leg_length)?;
    if let Some(b) = &q.bone_direction {
        let bd = PyDict::new(py);
        bd.set_item("mean", b.mean)?;
        bd.set_item("min", b.min)?;
        bd.set_item("aligned_share", b.aligned_share)?;
        d.set_item("bone_direction", bd)?;
    }
    let limbs: Vec<Bound<'py, PyDict>> = q
        .limbs
        .iter()
        .map(|l| {
            let x = PyDict::new(py);
            x.set_item("label", &l.label)?;
            x.set_item("mean_abs_error_deg", l.mean_abs_error_deg)?;
            x.set_item("max_abs_error_deg", l.max_abs_error_deg)?;
            x.set_item("mean_target_deg", l.mean_target_deg)?;
            x.set_item("mean_source_deg", l.mean_source_deg)?;
            Ok(x)
        })
        .collect::<PyResult<_>>()?;
    d.set_item("limbs", limbs)?;
    let per_plant = |s: &dermis::retarget::Skating| if s.plants > 0 { s.slide_leg / s.plants as f64 } else { 0.0 };
    let feet: Vec<Bound<'py, PyDict>> = q
        .feet
        .iter()
        .map(|f| {
            let x = PyDict::new(py);
            x.set_item("label", &f.label)?;
            x.set_item("planted_frames", f.skating.planted_frames)?;
            x.set_item("plants", f.skating.plants)?;
            x.set_item("slide_leg", per_plant(&f.skating))?;
            x.set_item("drift_leg_per_s", f.skating.mean_speed_leg)?;
            x.set_item("source_slide_leg", f.source_skating.as_ref().map(per_plant))?;
            x.set_item("penetration_leg", f.skin_penetration.as_ref().unwrap_or(&f.penetration).max_leg)?;
            Ok(x)
        })
        .collect::<PyResult<_>>()?;
    d.set_item("feet", feet)?;
    Ok(Some(d))
}
