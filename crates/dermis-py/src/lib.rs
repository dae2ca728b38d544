//! `dermis._core`: thin PyO3 bindings over the dermis core.
//!
//! Each file binds one area of the core and exposes `register(module)`; no file holds logic of
//! its own. Arrays cross through one conversion layer ([`convert`]: float64 for kinematics,
//! float32 for meshes and skinning, int32 for indices, read in place where the layout allows);
//! core errors become the exception of their kind ([`errors`]: `dermis.Error` and below it
//! `ParseError`, `InvalidInputError`, `RetargetError`, `IoError`/`NotFoundError`).

use pyo3::prelude::*;

mod character;
mod convert;
mod errors;
mod job;
mod motion;
mod metrics;
mod skeleton;
mod render;
mod retarget;
mod skinning;
mod weights;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    skeleton::register(m)?;
    motion::register(m)?;
    metrics::register(m)?;
    render::register(m)?;
    retarget::register(m)?;
    skinning::register(m)?;
    character::register(m)?;
    weights::register(m)?;
    job::register(m)?;
    Ok(())
}
