//! What a training run is asked to do ([`TrainConfig`]: network sizes,
//! epochs, dropout, optimiser, validation share, seed, loss weights, input
//! noise), and the checks a run or a checkpoint's copy must pass.

use mann_core::{ModelKind, PFNN_CONTROL_POINTS};
use serde::{Deserialize, Serialize};

use crate::TrainError;
use crate::optim::AdamWrConfig;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// MANN (gating network) or PFNN (phase function: `experts` must be the
    /// 4 control points; the gating settings are not used). Absent in
    /// checkpoints written before PFNN: MANN.
    #[serde(default)]
    pub model: ModelKind,
    pub experts: usize,
    pub hidden: usize,
    pub gating_hidden: usize,
    pub gating_indices: Vec<usize>,
    pub epochs: usize,
    pub batch_size: usize,
    /// Dropout keep probability on the inputs and hidden layers of both networks.
    pub keep_prob: f32,
    pub optimizer: AdamWrConfig,
    /// Share of rows held out (as whole clips) for validation.
    pub validation_fraction: f64,
    pub seed: u64,
    /// Loss weight of each output dimension (empty: all 1). Training
    /// minimises `mean(w·(ŷ − y)²)`; the validation loss stays the plain
    /// mean squared error, so runs with different weights compare.
    #[serde(default)]
    pub output_weights: Vec<f32>,
    /// Standard deviation of Gaussian noise added to every normalised input
    /// of a training row (0: none; validation rows are never noised).
    #[serde(default)]
    pub input_noise: f32,
}

impl Default for TrainConfig {
    /// The paper's settings (150 epochs in the paper; 8 experts, 512 hidden).
    fn default() -> Self {
        Self {
            model: ModelKind::Mann,
            experts: 8,
            hidden: 512,
            gating_hidden: mann_core::PAPER_GATING_HIDDEN,
            gating_indices: mann_core::PAPER_GATING_INDICES.to_vec(),
            epochs: 150,
            batch_size: 32,
            keep_prob: 0.7,
            optimizer: AdamWrConfig::default(),
            validation_fraction: 0.1,
            seed: 1234,
            output_weights: Vec::new(),
            input_noise: 0.0,
        }
    }
}

impl TrainConfig {
    /// A tiny network (2 experts of 4 hidden units, gated by inputs 0 and
    /// 2; one epoch of batches of 4) for the tests and fuzz targets that
    /// check files and errors, not learning.
    #[doc(hidden)]
    pub fn tiny() -> Self {
        Self {
            experts: 2,
            hidden: 4,
            gating_hidden: 3,
            gating_indices: vec![0, 2],
            epochs: 1,
            batch_size: 4,
            validation_fraction: 0.3,
            ..Default::default()
        }
    }

    /// Sizes at least 1, probabilities and optimiser constants in range (a
    /// checkpoint's copy is checked too: its text could say anything).
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |m: String| Err(TrainError::Config(m));
        let gating_hidden_ok = self.gating_hidden > 0 || self.model == ModelKind::Pfnn;
        if self.batch_size == 0 || self.experts == 0 || self.hidden == 0 || !gating_hidden_ok {
            return bad("batch size, experts, hidden and gating hidden must be at least 1".into());
        }
        if self.model == ModelKind::Pfnn && self.experts != PFNN_CONTROL_POINTS {
            return bad(format!("a PFNN has {PFNN_CONTROL_POINTS} control points, not {} experts", self.experts));
        }
        if !(self.keep_prob > 0.0 && self.keep_prob <= 1.0) {
            return bad(format!("keep probability {} is not in (0, 1]", self.keep_prob));
        }
        if !self.output_weights.iter().all(|w| w.is_finite() && *w >= 0.0 && *w <= 1e6)
            || (!self.output_weights.is_empty() && self.output_weights.iter().all(|w| *w == 0.0))
        {
            return bad("output weights must be finite, in [0, 10⁶], and not all zero".into());
        }
        if !(self.input_noise.is_finite() && (0.0..=10.0).contains(&self.input_noise)) {
            return bad(format!("input noise {} is not in [0, 10]", self.input_noise));
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            return bad(format!("validation share {} is not in [0, 1)", self.validation_fraction));
        }
        let o = &self.optimizer;
        let checks = [
            ("learning rate", o.learning_rate > 0.0 && o.learning_rate <= 1.0),
            ("weight decay", (0.0..=1.0).contains(&o.weight_decay)),
            // A cycle shorter than 0.01 epoch or growing by more than 100×
            // only makes the schedule's cycle search long.
            ("first cycle", (0.01..=1e6).contains(&o.first_cycle_epochs)),
            ("cycle growth", (1.0..=100.0).contains(&o.cycle_mult)),
            ("beta1", (0.0..1.0).contains(&o.beta1)),
            ("beta2", (0.0..1.0).contains(&o.beta2)),
            ("epsilon", o.epsilon > 0.0 && o.epsilon <= 1.0),
        ];
        if let Some((name, _)) = checks.iter().find(|(_, ok)| !ok) {
            return bad(format!("the optimiser's {name} is out of range ({o:?})"));
        }
        Ok(())
    }
}

/// Output weights, if given, must name every output dimension.
pub(super) fn check_weights(config: &TrainConfig, outputs: usize) -> Result<(), TrainError> {
    let n = config.output_weights.len();
    if n != 0 && n != outputs {
        return Err(TrainError::Config(format!("{n} output weights for {outputs} output dimensions")));
    }
    Ok(())
}
