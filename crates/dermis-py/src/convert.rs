//! The one conversion layer between numpy arrays and the core's plain data: points, faces,
//! matrix frames, in and out. Every binding goes through these functions, so a shape or a
//! dtype is checked in one place and every error reads the same.
//!
//! - **Points** `[n, 3]`: float32 in (any real dtype is converted once); a C-contiguous
//!   float32 array is read in place, without a copy ([`points`]). Out: float32.
//! - **Faces** `[m, 3]`: any integer dtype in, converted once to `u32` with every index
//!   checked against the vertex count; out: int32.
//! - **Matrix frames** `[F, J, 4, 4]` or `[J, 4, 4]`: float64, row-major `m[.., row, col]`
//!   acting on column vectors (numpy's reading), to and from glam's column-major matrices.

use std::borrow::Cow;

use glam::{DMat4, Vec3};
use numpy::ndarray::{Array2, Array3, Array4, ArrayView3};
use numpy::{AllowTypeChange, IntoPyArray, PyArray2, PyArrayLike2, PyArrayLike3, PyArrayLikeDyn, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

pub use crate::errors::{invalid, to_py_err, value_error};

/// An `[n, 3]` float32 array as `[n]` triples: borrowed when C-contiguous, else copied once.
pub fn points<'a>(array: &'a PyArrayLike2<'_, f32, AllowTypeChange>, what: &str) -> PyResult<Cow<'a, [[f32; 3]]>> {
    if array.shape()[1] != 3 {
        return Err(invalid(what, format!("expected shape [n, 3], got {:?}", array.shape())));
    }
    Ok(match array.as_slice() {
        Ok(flat) => Cow::Borrowed(bytemuck::cast_slice(flat)),
        Err(_) => Cow::Owned(array.as_array().rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect()),
    })
}

/// A C-contiguous `[..., 3]` float32 array as points, borrowed, with its leading shape (the
/// renderer reads `[F, n, 3]` clips in place).
pub fn points_nd<'a>(array: &'a PyReadonlyArrayDyn<'_, f32>, what: &str) -> PyResult<(&'a [Vec3], Vec<usize>)> {
    let shape = array.shape().to_vec();
    if shape.last() != Some(&3) {
        return Err(invalid(what, format!("expected shape [..., 3], got {shape:?}")));
    }
    let flat = array.as_slice().map_err(|_| invalid(what, "the array must be C-contiguous float32 (dermis.preview converts)"))?;
    Ok((bytemuck::cast_slice(flat), shape[..shape.len() - 1].to_vec()))
}

/// `[n, 3]` points from any array-like, as glam vectors.
pub fn points_from(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Vec3>> {
    let array: PyArrayLike2<'_, f32, AllowTypeChange> = obj.extract().map_err(|_| invalid(what, "expected an [n, 3] array of numbers"))?;
    Ok(points(&array, what)?.iter().map(|p| Vec3::from_array(*p)).collect())
}

/// `[n, 3]` float32 array of points.
pub fn points_array<'py, P: Copy + Into<[f32; 3]>>(py: Python<'py>, points: &[P]) -> Bound<'py, PyArray2<f32>> {
    let flat: Vec<f32> = points.iter().flat_map(|&p| p.into()).collect();
    Array2::from_shape_vec((points.len(), 3), flat).expect("n·3 values").into_pyarray(py)
}

/// `[F, n, 3]` point frames from any array-like → `[F·n]` frame-major points and `n`.
pub fn point_frames(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<Vec3>, usize)> {
    let array: PyArrayLike3<'_, f32, AllowTypeChange> = obj.extract().map_err(|_| invalid(what, "expected an [F, n, 3] array of numbers"))?;
    let s = array.shape();
    if s[2] != 3 {
        return Err(invalid(what, format!("expected shape [F, n, 3], got {s:?}")));
    }
    let n = s[1];
    let points = match array.as_slice() {
        Ok(flat) => flat.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
        Err(_) => array.as_array().iter().copied().collect::<Vec<f32>>().chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
    };
    Ok((points, n))
}

/// `[m, 3]` faces from any integer array-like, each index checked `< num_vertices`.
pub fn faces_from(obj: &Bound<'_, PyAny>, num_vertices: usize) -> PyResult<Vec<[u32; 3]>> {
    let array: PyArrayLike2<'_, i64, AllowTypeChange> = obj.extract().map_err(|_| invalid("faces", "expected an [m, 3] array of integers"))?;
    if array.shape()[1] != 3 {
        return Err(invalid("faces", format!("expected shape [m, 3], got {:?}", array.shape())));
    }
    let mut out = Vec::with_capacity(array.shape()[0]);
    for (f, row) in array.as_array().rows().into_iter().enumerate() {
        let mut face = [0u32; 3];
        for c in 0..3 {
            let v = row[c];
            if v < 0 || v as u64 >= num_vertices as u64 {
                return Err(invalid(format!("faces[{f}, {c}]"), format!("{v} is not a vertex index (there are {num_vertices})")));
            }
            face[c] = v as u32;
        }
        out.push(face);
    }
    Ok(out)
}

/// `[m, 3]` int32 array of faces.
pub fn faces_array<'py>(py: Python<'py>, faces: &[[u32; 3]]) -> Bound<'py, PyArray2<i32>> {
    let flat: Vec<i32> = faces.iter().flatten().map(|&i| i as i32).collect();
    Array2::from_shape_vec((faces.len(), 3), flat).expect("m·3 values").into_pyarray(py)
}

/// Row-major 16 values `m[row, col]` → glam's column-major matrix.
fn from_row_major(m: &[f64]) -> DMat4 {
    DMat4::from_cols_array(&[m[0], m[4], m[8], m[12], m[1], m[5], m[9], m[13], m[2], m[6], m[10], m[14], m[3], m[7], m[11], m[15]])
}

/// glam's matrix → row-major 16 values.
fn to_row_major(m: &DMat4) -> [f64; 16] {
    m.transpose().to_cols_array()
}

/// `[N]` matrices → `[N, 4, 4]` row-major array (numpy's `m[i, row, col]`).
pub fn mat4s_to_array(mats: &[DMat4]) -> Array3<f64> {
    let flat: Vec<f64> = mats.iter().flat_map(to_row_major).collect();
    Array3::from_shape_vec((mats.len(), 4, 4), flat).expect("N·16 values")
}

/// `[F·J]` frame-major matrices → `[F, J, 4, 4]` row-major array.
pub fn mat4s_to_array4(mats: &[DMat4], frames: usize, joints: usize) -> Array4<f64> {
    let flat: Vec<f64> = mats.iter().flat_map(to_row_major).collect();
    Array4::from_shape_vec((frames, joints, 4, 4), flat).expect("F·J·16 values")
}

/// `[N, 4, 4]` row-major array → matrices; errors name the first non-finite element.
pub fn array_to_mat4s(array: ArrayView3<'_, f64>, what: &str) -> PyResult<Vec<DMat4>> {
    let shape = array.shape();
    if shape[1] != 4 || shape[2] != 4 {
        return Err(invalid(what, format!("expected shape [N, 4, 4], got {shape:?}")));
    }
    if let Some((i, x)) = array.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        let (m, r, c) = (i / 16, i % 16 / 4, i % 4);
        return Err(invalid(format!("{what}[{m}, {r}, {c}]"), format!("{x} is not finite")));
    }
    let flat: Vec<f64> = array.iter().copied().collect();
    Ok(flat.chunks_exact(16).map(from_row_major).collect())
}

/// `[F, J, 4, 4]` or `[J, 4, 4]` (one frame) row-major float64 → `[F·J]` frame-major matrices
/// and `F`; `J` must equal `joints`.
pub fn matrix_frames(array: &PyArrayLikeDyn<'_, f64, AllowTypeChange>, joints: usize, what: &str) -> PyResult<(Vec<DMat4>, usize)> {
    let shape = array.shape().to_vec();
    let frames = match shape.as_slice() {
        [j, 4, 4] if *j == joints => 1,
        [f, j, 4, 4] if *j == joints => *f,
        _ => return Err(invalid(what, format!("expected shape [F, {joints}, 4, 4] or [{joints}, 4, 4], got {shape:?}"))),
    };
    let flat: Vec<f64> = array.as_array().iter().copied().collect();
    if let Some(i) = flat.iter().position(|x| !x.is_finite()) {
        return Err(invalid(format!("{what}[frame {}, joint {}]", i / 16 / joints, i / 16 % joints), format!("{} is not finite", flat[i])));
    }
    Ok((flat.chunks_exact(16).map(from_row_major).collect(), frames))
}

/// `[F, J, 4, 4]` or `[J, 4, 4]` row-major float32 skinning palettes → `(F, [F·J] matrices,
/// whether the array had a frame axis)`.
pub fn palette_frames(array: &PyArrayLikeDyn<'_, f32, AllowTypeChange>) -> PyResult<(usize, Vec<glam::Mat4>, bool)> {
    let shape = array.shape().to_vec();
    let (frames, batched) = match shape.as_slice() {
        [_, 4, 4] => (1, false),
        [f, _, 4, 4] => (*f, true),
        _ => return Err(invalid("transforms", format!("expected shape [F, J, 4, 4] or [J, 4, 4], got {shape:?}"))),
    };
    let flat: Cow<'_, [f32]> = match array.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(array.as_array().iter().copied().collect()),
    };
    let mats = flat.chunks_exact(16).map(|rows| glam::Mat4::from_cols_array(rows.try_into().expect("16")).transpose()).collect();
    Ok((frames, mats, batched))
}
