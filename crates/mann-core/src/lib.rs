//! `mann-core`: the Mode-Adaptive Neural Network runtime (Zhang et al., SIGGRAPH 2018).
//!
//! * [`MannParameters`]: the offline form of a model (plain arrays, the
//!   original trainer's layout), read from and written to files by [`io`]
//!   and checked in memory by [`MannParameters::validate`].
//! * [`ModelKind`]: a model is a MANN (experts blended by a gating network)
//!   or a PFNN (Holden et al. 2017: four control points blended by a cubic
//!   Catmull-Rom spline of the phase, [`catmull_rom_weights`]); both run
//!   through the same [`Mann`] runtime.
//! * [`Mann`]: the runtime form, evaluated every frame with
//!   [`Mann::evaluate`] (one character) or [`Mann::evaluate_batch`] /
//!   [`CrowdEvaluator`] (many) into caller-owned buffers, allocating nothing.
//!   With the `ndarray` feature, `Mann::evaluate_array` takes a batch as
//!   `ndarray` views.
//! * [`Kernel`]: the matrix kernels (AVX-512 for batches, AVX2, portable;
//!   SIMD128 on `wasm32` built with it), chosen at run time from the CPU's
//!   features ([`cpu`]: detected in one place, capped by `MANN_KERNEL`);
//!   [`Mann::set_kernel`] forces one (to compare them, or test each on one
//!   machine). On `wasm32` everything runs on the calling thread.
//!
//! ```
//! use mann_core::{Mann, MannConfig, MannParameters, Precision};
//!
//! // A small random network with the paper's inputs and outputs (480 → 363),
//! // 4 experts and 32 hidden units; a real one comes from `io::load_model`.
//! let params = MannParameters::random(MannConfig::paper_io(4, 32), 7);
//! let net = Mann::new(&params, Precision::F32)?;
//! let c = net.config();
//!
//! // Buffers are made once; evaluating then allocates nothing.
//! let mut scratch = net.scratch();
//! let (mut output, mut gating) = (vec![0.0; c.outputs], vec![0.0; c.experts]);
//! let input = vec![0.1; c.inputs];
//! net.evaluate(&input, &mut output, &mut gating, &mut scratch)?;
//!
//! // The gating network blends the experts with weights that sum to one.
//! assert!((gating.iter().sum::<f32>() - 1.0).abs() < 1e-5);
//! assert!(output.iter().all(|v| v.is_finite()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#[cfg(feature = "ndarray")]
mod array;
mod config;
pub mod cpu;
mod error;
pub mod io;
mod kernels;
mod network;
mod params;
mod pool;
mod split;

#[cfg(feature = "ndarray")]
pub use array::ArrayError;
pub use config::{
    MannConfig, ModelKind, PAPER_GATING_HIDDEN, PAPER_GATING_INDICES, PFNN_CONTROL_POINTS, catmull_rom_weights,
};
pub use error::{ModelError, ParamsError, ShapeError};
pub use kernels::Kernel;
// For mann-train's AVX2 kernels: one horizontal sum for both crates.
#[cfg(target_arch = "x86_64")]
#[doc(hidden)]
pub use kernels::x86::hsum;
pub use network::{ChunkTask, CrowdEvaluator, KernelUnavailable, Mann, Precision, Scratch};
pub use params::{DenseParams, ExpertParams, MAX_ABS_VALUE, MIN_STD, MannParameters, ModelInfo};

/// For benchmarks and reports: which kernels run here, the
/// memory-streaming floor an evaluation is compared with, and the FMA peak
/// a batch is compared with.
pub mod bench {
    pub use crate::kernels::{fma_peak_flops, simd_kernel_name, stream_sum};
}
