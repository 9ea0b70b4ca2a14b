//! `mann-train`: training Mode-Adaptive Neural Networks on the CPU.
//!
//! Hand-derived forward and backward passes ([`network`]), AdamW with warm
//! restarts ([`optim`]), clip-wise validation splits ([`dataset`]) and a
//! resumable, interruptible training loop ([`Trainer`]) that writes models
//! in `mann-core`'s format.

mod curve;
pub mod dataset;
mod error;
mod gemm;
mod kernels;
pub mod network;
pub mod optim;
mod rng;
mod train;

pub use curve::write_loss_png;
pub use dataset::{
    ClipRows, DTYPE, Dataset, MAX_ABS_ROW_VALUE, MAX_MANIFEST_BYTES, MAX_ROW_FILE_BYTES, Manifest, ManifestClip, Split,
};
pub use error::TrainError;
pub use optim::AdamWrConfig;
pub use rng::Rng;
pub use train::{EpochRecord, Progress, TrainConfig, Trainer, companion};
