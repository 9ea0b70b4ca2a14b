//! What the loop reports: each finished epoch ([`EpochRecord`]), progress
//! while it runs ([`Progress`], for progress bars), the loss curve as CSV,
//! and where the curve's files go beside the model ([`companion`]).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::Trainer;

/// One finished epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    pub epoch: usize,
    pub train_loss: f64,
    pub validation_loss: Option<f64>,
    pub lr_multiplier: f32,
    pub seconds: f64,
    pub samples_per_s: f64,
}

/// What the loop reports as it goes (for progress bars).
#[derive(Debug, Clone)]
pub enum Progress {
    Batch { epoch: usize, batch: usize, batches: usize, loss: f32, samples_per_s: f64 },
    Epoch(EpochRecord),
}

impl Trainer {
    /// The loss curve as CSV.
    pub fn loss_csv(&self) -> String {
        let mut s = String::from("epoch,train_loss,validation_loss,lr_multiplier,seconds,samples_per_s\n");
        for r in &self.state.history {
            let v = r.validation_loss.map(|v| format!("{v:.6}")).unwrap_or_default();
            s += &format!(
                "{},{:.6},{v},{:.4},{:.2},{:.1}\n",
                r.epoch, r.train_loss, r.lr_multiplier, r.seconds, r.samples_per_s
            );
        }
        s
    }
}

/// The model file's loss-curve companions: `MODEL.loss.csv`, `MODEL.loss.png`.
pub fn companion(model: &Path, suffix: &str) -> PathBuf {
    let mut name = model.file_stem().map(|s| s.to_os_string()).unwrap_or_default();
    name.push(suffix);
    model.with_file_name(name)
}
