//! Support code for benchmarks and tools, not part of the library's API: built only with the
//! `support` cargo feature (off by default), which the skinning bench and the Python bindings
//! (`dermis bench skin`) enable.

pub mod probe;
