//! `dermis.compute_weights`, `dermis.weight_metrics` and `dermis.weight_methods`: the core's
//! weight methods on a `Character`, and the weight stage's measures (`dermis::job::weight_report`).

use dermis::job::{weight_report, WeightReportOptions};
use dermis::weights::{compute_character_weights, Method, PostOptions, WeightOptions};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::character::PyCharacter;
use crate::convert::{points_from, to_py_err};
use crate::skeleton::PyWeights;

fn options(max_influences: usize, threshold: f32, tails: Option<&Bound<'_, PyAny>>) -> PyResult<WeightOptions> {
    let tails = tails.map(|t| points_from(t, "tails")).transpose()?;
    Ok(WeightOptions { post: PostOptions { max_influences, threshold }, tails, ..Default::default() })
}

/// Skin weights of ``character`` by ``method`` (see ``dermis.compute_weights``).
#[pyfunction]
#[pyo3(signature = (character, method="heat", max_influences=4, threshold=0.01, tails=None, progress=None))]
fn compute_weights(
    py: Python<'_>,
    character: &PyCharacter,
    method: &str,
    max_influences: usize,
    threshold: f32,
    tails: Option<&Bound<'_, PyAny>>,
    progress: Option<PyObject>,
) -> PyResult<PyWeights> {
    let method = Method::from_name(method).map_err(to_py_err)?;
    let opts = options(max_influences, threshold, tails)?;
    let cb = progress.map(|p| {
        move |done: usize, total: usize| {
            Python::with_gil(|py| {
                let _ = p.call1(py, (done, total));
            })
        }
    });
    let cb_ref: Option<&(dyn Fn(usize, usize) + Sync)> = cb.as_ref().map(|c| c as &(dyn Fn(usize, usize) + Sync));
    let c = &character.inner;
    let inner = py.allow_threads(|| compute_character_weights(c, method, &opts, cb_ref)).map_err(to_py_err)?;
    Ok(PyWeights { inner })
}

/// Weight quality measures (see ``dermis.weight_metrics``).
#[pyfunction]
#[pyo3(signature = (character, weights, reference=None, method=None, max_influences=4, threshold=0.01, tails=None, joints=None, label_threshold=0.05))]
#[allow(clippy::too_many_arguments)]
fn weight_metrics<'py>(
    py: Python<'py>,
    character: &PyCharacter,
    weights: &PyWeights,
    reference: Option<&PyWeights>,
    method: Option<&str>,
    max_influences: usize,
    threshold: f32,
    tails: Option<&Bound<'_, PyAny>>,
    joints: Option<Vec<usize>>,
    label_threshold: f32,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = WeightReportOptions {
        method: method.map(Method::from_name).transpose().map_err(to_py_err)?,
        weight_options: options(max_influences, threshold, tails)?,
        joints,
        label_threshold,
    };
    let (c, w, r) = (&character.inner, &weights.inner, reference.map(|r| &r.inner));
    let report = py.allow_threads(|| weight_report(c, w, r, &opts)).map_err(to_py_err)?;
    let out = PyDict::new(py);
    out.set_item("smoothness", report.smoothness)?;
    if let Some(st) = report.stability {
        out.set_item("stability_subdivision", st.subdivision)?;
        out.set_item("stability_subdivision_percent", st.subdivision_percent)?;
        out.set_item("stability_jitter", st.jitter)?;
        out.set_item("stability_jitter_percent", st.jitter_percent)?;
    }
    if let Some(a) = report.agreement {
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

/// The method names, in table order.
#[pyfunction]
fn weight_methods() -> Vec<&'static str> {
    Method::ALL.iter().map(|m| m.name()).collect()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(compute_weights, m)?)?;
    m.add_function(wrap_pyfunction!(weight_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(weight_methods, m)?)?;
    Ok(())
}
