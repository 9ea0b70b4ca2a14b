//! The trainer ([`Trainer`]): a model, its optimiser and the loop's state
//! for one dataset, made fresh (normalisation from the training rows,
//! Glorot-initialised weights) or resumed from a checkpoint. Its concerns
//! live beside it: the settings ([`config`]), the epoch loop ([`epoch`]),
//! validation ([`evaluate`]), checkpoints ([`checkpoint`]) and progress
//! reporting ([`report`]).

mod checkpoint;
mod config;
mod epoch;
mod evaluate;
mod report;
#[cfg(test)]
mod tests;

use std::path::Path;

use mann_core::{MannConfig, MannParameters, ModelKind, Precision, io};
use serde::{Deserialize, Serialize};

use crate::dataset::statistics;
use crate::kernels;
use crate::optim::AdamState;
use crate::{Dataset, Rng, TrainError};

pub use config::TrainConfig;
use config::check_weights;
pub use report::{EpochRecord, Progress, companion};

/// Everything needed to continue training exactly where it stopped.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TrainerState {
    config: TrainConfig,
    model: MannConfig,
    /// Epochs completed, and batches completed within the current epoch.
    epoch: usize,
    batch: usize,
    /// Generator state at the start of the current epoch (its order and masks
    /// are replayed from it on resume).
    epoch_rng: Rng,
    train_loss_sum: f64,
    history: Vec<EpochRecord>,
    validation_clips: Vec<String>,
    adam_step: u64,
}

pub struct Trainer {
    state: TrainerState,
    params: MannParameters,
    adam: AdamState,
    pool: rayon::ThreadPool,
    /// The fused expert-weight update ([`kernels::weight_grad_adam`]).
    fused: bool,
    train_rows: Vec<usize>,
    validation_rows: Vec<usize>,
    /// Normalised copies of the dataset rows.
    x: Vec<f32>,
    y: Vec<f32>,
}

/// How to make a dataset with phase, for the errors of a PFNN asked to
/// train on one without.
pub const NO_PHASE_HELP: &str = "a PFNN needs the phase of every row (phase.f32 in the dataset folder, \
    listed as `phase_file` in manifest.json); `mann dataset` writes it: build the dataset again with it";

/// The dataset's phase column (rows × 2: phase in [0, 1), increment per
/// frame) for a PFNN; its size and values are `Dataset::validate`'s checks.
fn phase_of(data: &Dataset) -> Result<&[f32], TrainError> {
    let Some(phase) = data.phase.as_deref() else {
        return Err(TrainError::Dataset(format!("no phase: {NO_PHASE_HELP}")));
    };
    Ok(phase)
}

/// The training targets of `kind`: the dataset's output rows, and for a
/// PFNN each row's phase increment after them.
fn targets<'a>(data: &'a Dataset, kind: ModelKind) -> Result<std::borrow::Cow<'a, [f32]>, TrainError> {
    Ok(match kind {
        ModelKind::Mann => std::borrow::Cow::Borrowed(&data.y),
        ModelKind::Pfnn => {
            let phase = phase_of(data)?;
            let o = data.outputs;
            let mut y = Vec::with_capacity(data.rows() * (o + 1));
            for (row, pv) in data.y.chunks_exact(o).zip(phase.chunks_exact(2)) {
                y.extend_from_slice(row);
                y.push(pv[1]);
            }
            std::borrow::Cow::Owned(y)
        }
    })
}

fn glorot(p: &mut MannParameters, rng: &mut Rng) {
    // Uniform ±√(6/(in+out)), zero biases, as the original trainer.
    for d in &mut p.gating {
        let a = (6.0 / (d.inputs + d.outputs) as f32).sqrt();
        d.weight.iter_mut().for_each(|w| *w = (rng.uniform() * 2.0 - 1.0) * a);
    }
    for e in &mut p.experts {
        let a = (6.0 / (e.inputs + e.outputs) as f32).sqrt();
        e.weight.iter_mut().for_each(|w| *w = (rng.uniform() * 2.0 - 1.0) * a);
    }
}

impl Trainer {
    /// A fresh model for `data`: normalisation from the training rows,
    /// Glorot-initialised weights.
    pub fn new(mut config: TrainConfig, data: &Dataset) -> Result<Self, TrainError> {
        data.validate()?;
        config.validate()?;
        if config.model == ModelKind::Pfnn {
            // Recorded in the checkpoint and the model's provenance: say
            // that no gating network was trained.
            config.gating_hidden = 0;
            config.gating_indices.clear();
        }
        let model = match config.model {
            ModelKind::Mann => MannConfig {
                inputs: data.inputs,
                outputs: data.outputs,
                hidden: config.hidden,
                experts: config.experts,
                gating_hidden: config.gating_hidden,
                gating_indices: config.gating_indices.clone(),
                kind: ModelKind::Mann,
            },
            ModelKind::Pfnn => MannConfig::pfnn(data.inputs, data.outputs + 1, config.hidden),
        };
        let y = targets(data, model.kind)?;
        model.validate().map_err(|e| TrainError::Config(format!("network: {e}")))?;
        check_weights(&config, data.outputs)?;
        let split = data.split(config.validation_fraction, config.seed)?;
        if split.train.is_empty() {
            return Err(TrainError::Dataset("no training rows".into()));
        }
        let mut params = MannParameters::zeros(model.clone());
        let mut rng = Rng::new(config.seed);
        glorot(&mut params, &mut rng);
        (params.x_mean, params.x_std) = statistics(&data.x, data.inputs, &split.train);
        (params.y_mean, params.y_std) = statistics(&y, model.outputs, &split.train);
        let state = TrainerState {
            config,
            model: model.clone(),
            epoch: 0,
            batch: 0,
            epoch_rng: rng,
            train_loss_sum: 0.0,
            history: vec![],
            validation_clips: split.validation_clips.clone(),
            adam_step: 0,
        };
        Self::assemble(state, params, None, data, split.train, split.validation)
    }

    fn assemble(
        state: TrainerState,
        params: MannParameters,
        adam: Option<AdamState>,
        data: &Dataset,
        train_rows: Vec<usize>,
        validation_rows: Vec<usize>,
    ) -> Result<Self, TrainError> {
        let normalise = |r: &[f32], mean: &[f32], std: &[f32], out: &mut Vec<f32>| {
            out.extend(r.iter().zip(mean).zip(std).map(|((&x, &m), &s)| (x - m) / s));
        };
        let c = &params.config;
        // Rows as the network reads them: normalised features, and for a
        // PFNN the raw phase after them.
        let phase = if c.kind == ModelKind::Pfnn { Some(phase_of(data)?) } else { None };
        let mut x = Vec::with_capacity(data.rows() * c.row_inputs());
        for (r, row) in data.x.chunks_exact(data.inputs).enumerate() {
            normalise(row, &params.x_mean, &params.x_std, &mut x);
            if let Some(phase) = phase {
                x.push(phase[2 * r]);
            }
        }
        let mut y = Vec::with_capacity(data.rows() * c.outputs);
        for row in targets(data, c.kind)?.chunks_exact(c.outputs) {
            normalise(row, &params.y_mean, &params.y_std, &mut y);
        }
        let p = params;
        let adam = adam.unwrap_or_else(|| AdamState::new(&p.trainable().map(|t| t.len())));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("one thread");
        let fused = kernels::fused_available();
        Ok(Self { state, params: p, adam, pool, fused, train_rows, validation_rows, x, y })
    }

    pub fn params(&self) -> &MannParameters {
        &self.params
    }
    pub fn history(&self) -> &[EpochRecord] {
        &self.state.history
    }
    pub fn epochs_done(&self) -> usize {
        self.state.epoch
    }
    pub fn config(&self) -> &TrainConfig {
        &self.state.config
    }
    pub fn validation_clips(&self) -> &[String] {
        &self.state.validation_clips
    }
    pub fn train_rows(&self) -> usize {
        self.train_rows.len()
    }
    pub fn validation_rows(&self) -> usize {
        self.validation_rows.len()
    }

    /// Threads that share each batch (data parallel: each computes the
    /// gradient of its rows, then the shares are summed).
    pub fn set_threads(&mut self, threads: usize) -> Result<(), TrainError> {
        self.pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .thread_name(|i| format!("mann-train-{i}"))
            .build()
            .map_err(|e| TrainError::Config(format!("cannot start {threads} threads: {e}")))?;
        Ok(())
    }

    /// Chooses the fused AVX-512 expert-weight update (the default where the
    /// CPU has it) or the general one (gradients written, summed, then
    /// applied); returns whether the fused one is in use. Both compute the
    /// same step up to the order of float additions.
    pub fn set_fused_update(&mut self, on: bool) -> bool {
        self.fused = on && kernels::fused_available();
        self.fused
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Extends training to `epochs` in all (e.g. after resuming).
    pub fn set_epochs(&mut self, epochs: usize) {
        self.state.config.epochs = epochs;
    }

    /// Sets the schema and joint names the model will carry.
    pub fn set_model_info(&mut self, schema: &str, joint_names: Vec<String>) {
        self.params.info.schema = schema.to_string();
        self.params.info.joint_names = joint_names;
    }

    /// Writes the model (f32) atomically.
    pub fn save_model(
        &self,
        path: &Path,
        provenance: serde_json::Map<String, serde_json::Value>,
    ) -> Result<(), TrainError> {
        let mut p = self.params.clone();
        p.info.provenance = provenance;
        io::save_safetensors(&p, path, Precision::F32)?;
        Ok(())
    }
}
