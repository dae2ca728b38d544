//! Skinning: deform a mesh by its skeleton every frame.
//!
//! Four methods behind one contract ([`Skinner`], see [`engine`]): [`Method::Lbs`] ([`lbs`]),
//! [`Method::Dqs`] ([`dqs`]), [`Method::Sbs`] ([`sbs`]) and [`Method::Cor`] ([`cor`]). Batch
//! ([`Skinner::skin_batch`]) and streaming ([`Skinner::skin_stream`]) entry points; standard or
//! quantised weights ([`layout`]).

#[cfg(target_arch = "x86_64")]
mod avx2;
pub mod cor;
pub mod dqs;
pub mod engine;
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
mod groups;
pub mod layout;
pub mod lbs;
pub mod probe;
pub mod sbs;

pub use engine::{on_this_thread, skinning_transforms, transforms_to_f32, Method, Scratch, SkinWeights, Skinner, HANDOFF_VERTICES, MAX_JOINTS};
pub use layout::{CompactWeights, Precision};
