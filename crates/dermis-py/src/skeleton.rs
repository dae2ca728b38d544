//! `dermis.Skeleton` and `dermis.Weights`: the two types every other binding hands out.

use dermis::skeleton::Skeleton;
use dermis::weights::Weights;
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayLike1, PyArrayLike2, PyArrayLike3, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::convert::{mat4s_to_array, to_py_err, value_error};

/// A joint hierarchy with its rest (bind) pose.
///
/// Parameters
/// ----------
/// names : list[str]
///     ``[J]`` unique joint names.
/// parents : array_like
///     ``[J]`` integer parent index, -1 for a root; each parent comes before its child.
/// rest_local : array_like
///     ``[J, 4, 4]`` rest transform of each joint relative to its parent, finite.
///
/// Attributes
/// ----------
/// names : list[str]
///     Joint names, ``[J]``.
/// parents : numpy.ndarray
///     ``[J]`` int32 parent index, -1 for a root; parents come before their children.
/// rest_local : numpy.ndarray
///     ``[J, 4, 4]`` float64 rest transform of each joint relative to its parent.
#[pyclass(name = "Skeleton", module = "dermis", frozen)]
#[derive(Clone)]
pub struct PySkeleton {
    pub inner: Skeleton,
}

#[pymethods]
impl PySkeleton {
    #[new]
    fn new(names: Vec<String>, parents: PyArrayLike1<'_, i64, AllowTypeChange>, rest_local: PyArrayLike3<'_, f64, AllowTypeChange>) -> PyResult<Self> {
        let parents: Vec<Option<usize>> = parents
            .as_array()
            .iter()
            .enumerate()
            .map(|(j, &p)| match p {
                -1 => Ok(None),
                p if p >= 0 => Ok(Some(p as usize)),
                p => Err(value_error(format!("skeleton.parents[{j}] = {p}: expected -1 or a joint index"))),
            })
            .collect::<PyResult<_>>()?;
        let rest = crate::convert::array_to_mat4s(rest_local.as_array(), "rest_local")?;
        Ok(PySkeleton { inner: Skeleton::new(names, parents, rest).map_err(to_py_err)? })
    }

    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.names.clone()
    }

    #[getter]
    fn parents<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        let parents: Vec<i32> = self.inner.parents.iter().map(|p| p.map_or(-1, |p| p as i32)).collect();
        parents.into_pyarray(py)
    }

    #[getter]
    fn rest_local<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        mat4s_to_array(&self.inner.rest_local).into_pyarray(py)
    }

    /// Rest-pose world transforms, ``[J, 4, 4]`` float64.
    fn rest_world<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        mat4s_to_array(&self.inner.rest_world()).into_pyarray(py)
    }

    /// Index of the joint called ``name``; raises ``KeyError`` when there is none.
    fn index(&self, name: &str) -> PyResult<usize> {
        self.inner
            .index_of(name)
            .ok_or_else(|| pyo3::exceptions::PyKeyError::new_err(format!("no joint named '{name}'")))
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        let roots = self.inner.parents.iter().filter(|p| p.is_none()).count();
        format!("<dermis.Skeleton: {} joints, {} root(s)>", self.inner.len(), roots)
    }
}

/// Skin weights with ``K`` influences per vertex.
///
/// Parameters
/// ----------
/// indices : array_like
///     ``[n, K]`` joint indices (any integer type; stored as int32), ``1 <= K <= 8``.
/// values : array_like
///     ``[n, K]`` weights (stored as float32), finite and non-negative. Unused slots hold
///     weight 0.
#[pyclass(name = "Weights", module = "dermis", frozen)]
#[derive(Clone)]
pub struct PyWeights {
    pub inner: Weights,
}

#[pymethods]
impl PyWeights {
    #[new]
    fn new(indices: PyArrayLike2<'_, i64, AllowTypeChange>, values: PyArrayLike2<'_, f32, AllowTypeChange>) -> PyResult<Self> {
        if indices.shape() != values.shape() {
            return Err(value_error(format!(
                "Weights: indices {:?} and values {:?} must have the same [n, K] shape",
                indices.shape(),
                values.shape()
            )));
        }
        let k = indices.shape()[1];
        let mut idx = Vec::with_capacity(indices.len());
        for (i, &j) in indices.as_array().iter().enumerate() {
            if j < 0 || j > u32::MAX as i64 {
                return Err(value_error(format!("weights.indices[{}, {}] = {j} is not a joint index", i / k.max(1), i % k.max(1))));
            }
            idx.push(j as u32);
        }
        let vals: Vec<f32> = values.as_array().iter().copied().collect();
        let inner = Weights::new(k, idx, vals, u32::MAX as usize).map_err(to_py_err)?;
        Ok(PyWeights { inner })
    }

    /// ``[n, K]`` int32 joint indices.
    #[getter]
    fn indices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i32>> {
        let n = self.inner.num_vertices();
        let data: Vec<i32> = self.inner.indices.iter().map(|&j| j as i32).collect();
        Array2::from_shape_vec((n, self.inner.k), data).expect("shape checked on construction").into_pyarray(py)
    }

    /// ``[n, K]`` float32 weights.
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let n = self.inner.num_vertices();
        Array2::from_shape_vec((n, self.inner.k), self.inner.values.clone()).expect("shape checked on construction").into_pyarray(py)
    }

    /// Influences per vertex, ``K``.
    #[getter]
    fn k(&self) -> usize {
        self.inner.k
    }

    fn __len__(&self) -> usize {
        self.inner.num_vertices()
    }

    fn __repr__(&self) -> String {
        format!("<dermis.Weights: {} vertices, {} influences each>", self.inner.num_vertices(), self.inner.k)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySkeleton>()?;
    m.add_class::<PyWeights>()?;
    Ok(())
}
