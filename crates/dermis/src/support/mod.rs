//! Test, benchmark and tool support, behind the `support` cargo feature (off by default):
//! the memory-bandwidth probe (`dermis bench skin`) and subjects with known answers that the
//! integration tests, benchmarks and the Python bindings share, kept out of the public
//! library proper.
//!
//! Enable with `dermis = { ..., features = ["support"] }`; dermis's own tests get it through
//! a dev-dependency on itself.

pub mod fixtures;
pub mod probe;
