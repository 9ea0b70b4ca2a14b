//! `mann-core`: the Mode-Adaptive Neural Network runtime (Zhang et al., SIGGRAPH 2018).
//!
//! * [`MannParameters`]: the offline form of a model (plain arrays, the
//!   original trainer's layout), read from and written to files by [`io`].
//! * [`Mann`]: the runtime form, evaluated every frame with
//!   [`Mann::evaluate`] (one character) or [`Mann::evaluate_batch`] /
//!   [`CrowdEvaluator`] (many) into caller-owned buffers, allocating nothing.

mod config;
mod error;
pub mod io;
mod kernels;
mod network;
mod params;
mod pool;

pub use config::{MannConfig, PAPER_GATING_HIDDEN, PAPER_GATING_INDICES};
pub use error::{ModelError, ShapeError};
pub use kernels::{simd_kernel_name, stream_sum};
pub use network::{CrowdEvaluator, Mann, Precision, Scratch};
pub use params::{DenseParams, ExpertParams, MAX_ABS_VALUE, MIN_STD, MannParameters, ModelInfo};
