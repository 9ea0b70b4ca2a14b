//! `mann-train`: training Mode-Adaptive Neural Networks on the CPU.
//!
//! Hand-derived forward and backward passes ([`network`]), AdamW with warm
//! restarts ([`optim`]), clip-wise validation splits ([`dataset`]) and a
//! resumable, interruptible training loop ([`Trainer`]) that writes models
//! in `mann-core`'s format, with its loss curve ([`write_loss_png`]).
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use mann_train::{ClipRows, Dataset, TrainConfig, Trainer};
//!
//! // 4 clips of 20 rows: 6 inputs, 2 outputs that depend on them.
//! let (inputs, outputs, rows) = (6, 2, 80);
//! let x: Vec<f32> = (0..rows * inputs).map(|i| ((i * 37) % 11) as f32 / 5.0 - 1.0).collect();
//! let y: Vec<f32> = x.chunks(inputs).flat_map(|r| [r[0] * r[1], r[2] - r[3]]).collect();
//! let clips = (0..4).map(|c| ClipRows { name: format!("clip{c}"), rows: c * 20..(c + 1) * 20 }).collect();
//! let data = Dataset { inputs, outputs, x, y, clips, phase: None };
//!
//! // A tiny network gated by inputs 0 and 1; one clip of four validates.
//! let config = TrainConfig {
//!     experts: 2,
//!     hidden: 8,
//!     gating_hidden: 4,
//!     gating_indices: vec![0, 1],
//!     epochs: 3,
//!     validation_fraction: 0.25,
//!     ..TrainConfig::default()
//! };
//! let mut trainer = Trainer::new(config, &data)?;
//! let finished = trainer.train(None, &AtomicBool::new(false), |_progress| {}, |_after_epoch| Ok(()))?;
//! assert!(finished);
//! assert_eq!(trainer.history().len(), 3);
//! assert!(trainer.history().iter().all(|r| r.validation_loss.is_some_and(f64::is_finite)));
//!
//! // The trained parameters are a `mann-core` model.
//! let net = mann_core::Mann::new(trainer.params(), mann_core::Precision::F32)?;
//! assert_eq!(net.config().inputs, inputs);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod curve;
pub mod dataset;
mod error;
mod gemm;
mod kernels;
pub mod network;
pub mod optim;
mod rng;
mod train;

pub use curve::{loss_png, write_loss_png};
pub use dataset::{
    ClipRows, DTYPE, Dataset, MAX_ABS_ROW_VALUE, MAX_MANIFEST_BYTES, MAX_ROW_FILE_BYTES, Manifest, ManifestClip, Split,
};
pub use error::TrainError;
pub use optim::AdamWrConfig;
pub use rng::Rng;
pub use train::{EpochRecord, Progress, TrainConfig, Trainer, companion};
