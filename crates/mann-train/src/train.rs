//! The training loop: epochs of shuffled batches with dropout, AdamWR steps,
//! validation on held-out clips, an atomic checkpoint and model after every
//! epoch (and on interruption), and a loss curve beside the model.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use mann_core::{MannConfig, MannParameters, ModelError, ModelKind, PFNN_CONTROL_POINTS, Precision, io};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use crate::dataset::statistics;
use crate::kernels;
use crate::network::{self, MaskView, Masks, Workspace};
use crate::optim::{AdamState, AdamStep, AdamWrConfig};
use crate::{Dataset, Rng, TrainError};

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
fn check_weights(config: &TrainConfig, outputs: usize) -> Result<(), TrainError> {
    let n = config.output_weights.len();
    if n != 0 && n != outputs {
        return Err(TrainError::Config(format!("{n} output weights for {outputs} output dimensions")));
    }
    Ok(())
}

/// Lengths of the trainable tensors of `c` (in `TRAINABLE_NAMES` order),
/// computed without allocating; `None` when they overflow.
fn trainable_lens(c: &MannConfig) -> Option<[usize; 12]> {
    let (i, h, o, g, gh, k) = (c.inputs, c.hidden, c.outputs, c.gating_indices.len(), c.gating_hidden, c.experts);
    let m = |a: usize, b: usize| a.checked_mul(b);
    // A PFNN's gating tensors are empty.
    let gk = if c.kind == ModelKind::Mann { k } else { 0 };
    Some([
        m(gh, g)?,
        gh,
        m(gh, gh)?,
        gh,
        m(gk, gh)?,
        gk,
        m(k, m(h, i)?)?,
        m(k, h)?,
        m(k, m(h, h)?)?,
        m(k, h)?,
        m(k, m(o, h)?)?,
        m(k, o)?,
    ])
}

/// Largest checkpoint read: the parameters and both Adam moments of the
/// largest model file, and room for the metadata.
pub const MAX_CHECKPOINT_BYTES: u64 = 3 * io::MAX_MODEL_BYTES + (16 << 20);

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

/// One thread's share of a batch: its activations and gradients.
struct Worker {
    ws: Workspace,
    grads: MannParameters,
    x: Vec<f32>,
    y: Vec<f32>,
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

    /// Mean squared error (normalised outputs) of the current model on rows.
    pub fn evaluate(&self, rows: &[usize]) -> f64 {
        let c = &self.params.config;
        let b = self.state.config.batch_size.max(64);
        let mut ws = Workspace::new(c, b);
        let ri = c.row_inputs();
        let (mut xb, mut yb) = (vec![0.0; b * ri], vec![0.0; b * c.outputs]);
        let mut sum = 0.0;
        for chunk in rows.chunks(b) {
            gather(&self.x, ri, chunk, &mut xb);
            gather(&self.y, c.outputs, chunk, &mut yb);
            let n = chunk.len();
            network::forward(&self.params, &xb[..n * ri], n, &MaskView::default(), &mut ws);
            sum += network::mse(&self.params, &yb[..n * c.outputs], n, &ws);
        }
        sum / (rows.len().max(1) * c.outputs) as f64
    }

    pub fn validation_loss(&self) -> Option<f64> {
        (!self.validation_rows.is_empty()).then(|| self.evaluate(&self.validation_rows))
    }

    /// Mean squared error of predicting the training mean for every row (in
    /// normalised units, ≈ 1 by construction): the baseline a model must beat.
    pub fn mean_predictor_loss(&self, rows: &[usize]) -> f64 {
        let o = self.params.config.outputs;
        let mut sum = 0.0;
        for &r in rows {
            sum += self.y[r * o..(r + 1) * o].iter().map(|&v| (v as f64).powi(2)).sum::<f64>();
        }
        sum / (rows.len().max(1) * o) as f64
    }
    pub fn validation_rows_list(&self) -> &[usize] {
        &self.validation_rows
    }

    /// Trains `max_batches` batches at most (all remaining epochs if `None`),
    /// stopping early when `interrupt` is set. After each epoch `on_epoch`
    /// runs (e.g. to checkpoint). Returns whether training is complete.
    pub fn train(
        &mut self,
        max_batches: Option<usize>,
        interrupt: &AtomicBool,
        mut progress: impl FnMut(&Progress),
        mut on_epoch: impl FnMut(&Trainer) -> Result<(), TrainError>,
    ) -> Result<bool, TrainError> {
        let c = self.params.config.clone();
        let cfg = self.state.config.clone();
        let b = cfg.batch_size;
        let batches = self.train_rows.len().div_ceil(b);
        let threads = self.threads().min(b);
        let share = b.div_ceil(threads);
        let mut workers: Vec<Worker> = (0..threads)
            .map(|_| Worker {
                ws: Workspace::new(&c, share),
                grads: MannParameters::zeros(c.clone()),
                x: vec![0.0; share * c.row_inputs()],
                y: vec![0.0; share * c.outputs],
            })
            .collect();
        let mut done_batches = 0usize;
        while self.state.epoch < cfg.epochs {
            // Replaying the epoch's generator gives the same order and masks
            // whether or not training was resumed mid-epoch.
            let mut rng = self.state.epoch_rng;
            let mut order = self.train_rows.clone();
            rng.shuffle(&mut order);
            let mut masks_rng = Rng::new(rng.next_u64());
            for _ in 0..self.state.batch {
                let _ = Masks::sample(&c, b, cfg.keep_prob, &mut masks_rng);
            }
            let epoch_start = Instant::now();
            let mut window = (Instant::now(), 0usize);
            let first_batch = self.state.batch;
            while self.state.batch < batches {
                if interrupt.load(Ordering::Relaxed) || max_batches.is_some_and(|m| done_batches >= m) {
                    return Ok(false);
                }
                let i = self.state.batch;
                let chunk = &order[i * b..((i + 1) * b).min(order.len())];
                let n = chunk.len();
                let masks = Masks::sample(&c, b, cfg.keep_prob, &mut masks_rng);
                let (params, x, y, fused) = (&self.params, &self.x, &self.y, self.fused);
                // Noise per row and batch position, so it does not depend on the thread count.
                let noise_seed = rng.state ^ (i as u64).wrapping_mul(0xA24B_AED4_963E_E407);
                let used = n.div_ceil(share);
                let loss_sum: f64 = self.pool.install(|| {
                    use rayon::prelude::*;
                    workers[..used]
                        .par_iter_mut()
                        .enumerate()
                        .map(|(t, w)| {
                            let rows = &chunk[t * share..((t + 1) * share).min(n)];
                            let m = rows.len();
                            gather(x, c.row_inputs(), rows, &mut w.x);
                            gather(y, c.outputs, rows, &mut w.y);
                            if cfg.input_noise > 0.0 {
                                // A PFNN's rows end with the phase, which gets no noise.
                                let width = c.row_inputs();
                                for (r, row) in w.x[..m * width].chunks_exact_mut(width).enumerate() {
                                    let at = (t * share + r) as u64;
                                    let mut g = Rng::new(noise_seed ^ at.wrapping_mul(0x9FB2_1C65_1E98_DF25));
                                    row[..c.inputs].iter_mut().for_each(|v| *v += cfg.input_noise * g.normal());
                                }
                            }
                            let view = masks.view(&c, t * share..t * share + m);
                            network::forward(params, &w.x[..m * c.row_inputs()], m, &view, &mut w.ws);
                            let (wy, weights) = (&w.y[..m * c.outputs], &cfg.output_weights);
                            let l = network::weighted_loss(params, wy, weights, m, n, &mut w.ws);
                            network::backward_impl(params, m, &view, &mut w.ws, &mut w.grads, !fused);
                            l as f64 * m as f64
                        })
                        .sum()
                });
                let loss = (loss_sum / n as f64) as f32;
                if !loss.is_finite() {
                    return Err(TrainError::Diverged { epoch: self.state.epoch, batch: i, loss });
                }
                let epoch_f = self.state.epoch as f64 + i as f64 / batches as f64;
                let (eta, cycle) = cfg.optimizer.schedule(epoch_f);
                let decay = cfg.optimizer.weight_decay * (1.0 / (batches as f32 * cycle)).sqrt();
                let step = self.adam.begin(&cfg.optimizer, eta, decay);
                let shares: Vec<usize> = (0..used).map(|t| share.min(n - t * share)).collect();
                let (params, adam, fused) = (&mut self.params, &mut self.adam, self.fused);
                self.pool.install(|| update(params, adam, &step, &workers[..used], &shares, fused));
                self.state.adam_step = self.adam.step;
                self.state.train_loss_sum += loss as f64 * n as f64;
                self.state.batch += 1;
                done_batches += 1;
                window.1 += n;
                if done_batches.is_multiple_of(8) || self.state.batch == batches {
                    let sps = window.1 as f64 / window.0.elapsed().as_secs_f64().max(1e-9);
                    progress(&Progress::Batch {
                        epoch: self.state.epoch,
                        batch: self.state.batch,
                        batches,
                        loss,
                        samples_per_s: sps,
                    });
                    window = (Instant::now(), 0);
                }
            }
            let seconds = epoch_start.elapsed().as_secs_f64();
            let trained = (batches - first_batch) * b;
            let record = EpochRecord {
                epoch: self.state.epoch + 1,
                train_loss: self.state.train_loss_sum / self.train_rows.len() as f64,
                validation_loss: self.validation_loss(),
                lr_multiplier: cfg.optimizer.schedule(self.state.epoch as f64).0,
                seconds,
                samples_per_s: trained as f64 / seconds.max(1e-9),
            };
            // A finite batch loss can still sum to an infinite epoch loss, and
            // held-out rows can overflow where training rows did not: stop
            // before such a record reaches the model, the CSV or the plot.
            let epoch = self.state.epoch + 1;
            if !record.train_loss.is_finite() {
                return Err(TrainError::EpochDiverged { epoch, which: "training", loss: record.train_loss });
            }
            if let Some(v) = record.validation_loss.filter(|v| !v.is_finite()) {
                return Err(TrainError::EpochDiverged { epoch, which: "validation", loss: v });
            }
            self.state.history.push(record.clone());
            self.state.epoch += 1;
            self.state.batch = 0;
            self.state.train_loss_sum = 0.0;
            self.state.epoch_rng = Rng::new(rng.next_u64());
            progress(&Progress::Epoch(record));
            on_epoch(self)?;
        }
        Ok(true)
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

    /// Sets the schema and joint names the model will carry.
    pub fn set_model_info(&mut self, schema: &str, joint_names: Vec<String>) {
        self.params.info.schema = schema.to_string();
        self.params.info.joint_names = joint_names;
    }

    /// Writes everything needed to resume (model, optimiser moments, loop
    /// state) atomically into one safetensors file.
    pub fn save_checkpoint(&self, path: &Path) -> Result<(), TrainError> {
        let file_err = |m: String| TrainError::File { path: path.to_path_buf(), message: m };
        let p = &self.params;
        let names = MannParameters::TRAINABLE_NAMES;
        let mut blobs: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
        let bytes = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
        for (name, t) in names.iter().zip(p.trainable()) {
            blobs.push((format!("param.{name}"), vec![t.len()], bytes(t)));
        }
        for (i, name) in names.iter().enumerate() {
            blobs.push((format!("adam_m.{name}"), vec![self.adam.m[i].len()], bytes(&self.adam.m[i])));
            blobs.push((format!("adam_v.{name}"), vec![self.adam.v[i].len()], bytes(&self.adam.v[i])));
        }
        for (name, v) in [("x_mean", &p.x_mean), ("x_std", &p.x_std), ("y_mean", &p.y_mean), ("y_std", &p.y_std)] {
            blobs.push((format!("norm.{name}"), vec![v.len()], bytes(v)));
        }
        let mut views = Vec::new();
        for (name, shape, data) in &blobs {
            views.push((
                name.clone(),
                TensorView::new(Dtype::F32, shape.clone(), data).map_err(|e| file_err(e.to_string()))?,
            ));
        }
        let mut meta = HashMap::new();
        meta.insert("format".to_string(), "mann-train-checkpoint".to_string());
        meta.insert("state".to_string(), serde_json::to_string(&self.state).map_err(|e| file_err(e.to_string()))?);
        meta.insert("info".to_string(), serde_json::to_string(&p.info).map_err(|e| file_err(e.to_string()))?);
        let out = safetensors::serialize(views, Some(meta)).map_err(|e| file_err(e.to_string()))?;
        io::write_atomically(path, &out)?;
        Ok(())
    }

    /// Continues from a checkpoint on the same dataset.
    pub fn resume(path: &Path, data: &Dataset) -> Result<Self, TrainError> {
        Self::resume_impl(path, data, None)
    }

    /// [`Self::resume`], failing with [`ModelError::WrongKind`] (naming the
    /// checkpoint and both kinds) unless the checkpoint trains a `kind`.
    pub fn resume_as(path: &Path, data: &Dataset, kind: ModelKind) -> Result<Self, TrainError> {
        Self::resume_impl(path, data, Some(kind))
    }

    fn resume_impl(path: &Path, data: &Dataset, kind: Option<ModelKind>) -> Result<Self, TrainError> {
        data.validate()?;
        let file_err = |m: String| TrainError::File { path: path.to_path_buf(), message: m };
        let bytes = {
            use std::io::Read;
            let io_err = |source| TrainError::Io { path: path.to_path_buf(), source };
            let mut b = Vec::new();
            std::fs::File::open(path)
                .map_err(io_err)?
                .take(MAX_CHECKPOINT_BYTES + 1)
                .read_to_end(&mut b)
                .map_err(io_err)?;
            if b.len() as u64 > MAX_CHECKPOINT_BYTES {
                return Err(file_err(format!(
                    "larger than {MAX_CHECKPOINT_BYTES} bytes, the most a checkpoint may have"
                )));
            }
            b
        };
        let st = SafeTensors::deserialize(&bytes).map_err(|e| file_err(format!("not a checkpoint ({e})")))?;
        let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| file_err(e.to_string()))?;
        let meta = header.metadata().clone().unwrap_or_default();
        if meta.get("format").map(String::as_str) != Some("mann-train-checkpoint") {
            return Err(file_err("not a mann-train checkpoint".into()));
        }
        let state: TrainerState = serde_json::from_str(meta.get("state").ok_or_else(|| file_err("no state".into()))?)
            .map_err(|e| file_err(format!("state: {e}")))?;
        if let Some(expected) = kind.filter(|&k| k != state.model.kind) {
            let found = state.model.kind;
            return Err(ModelError::WrongKind { path: path.to_path_buf(), expected, found }.into());
        }
        if state.model.kind != state.config.model {
            return Err(file_err("the model kind disagrees with the training settings".into()));
        }
        // A PFNN predicts the phase increment after the dataset's outputs.
        let outputs = data.outputs + usize::from(state.model.kind == ModelKind::Pfnn);
        if state.model.inputs != data.inputs || state.model.outputs != outputs {
            return Err(file_err(format!(
                "checkpoint is for {} → {} rows, the dataset has {} → {}",
                state.model.inputs, state.model.outputs, data.inputs, outputs
            )));
        }
        let read = |name: &str, len: usize| -> Result<Vec<f32>, TrainError> {
            let v = st.tensor(name).map_err(|_| file_err(format!("tensor `{name}` is missing")))?;
            if v.dtype() != Dtype::F32 || v.data().len() != len * 4 {
                return Err(file_err(format!("tensor `{name}` should hold {len} float32 values")));
            }
            Ok(v.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
        };
        state.config.validate().map_err(|e| file_err(e.to_string()))?;
        check_weights(&state.config, data.outputs).map_err(|e| file_err(e.to_string()))?;
        state.model.validate().map_err(|e| file_err(e.to_string()))?;
        if (state.model.experts, state.model.hidden) != (state.config.experts, state.config.hidden) {
            return Err(file_err("the model sizes disagree with the training settings".into()));
        }
        // The sizes come from the checkpoint's text: every tensor must be
        // present with them before anything of that size is allocated.
        let lens = trainable_lens(&state.model).ok_or_else(|| file_err("the model sizes overflow".into()))?;
        for (name, len) in MannParameters::TRAINABLE_NAMES.iter().zip(lens) {
            for prefix in ["param", "adam_m", "adam_v"] {
                let t = format!("{prefix}.{name}");
                let v = st.tensor(&t).map_err(|_| file_err(format!("tensor `{t}` is missing")))?;
                if v.dtype() != Dtype::F32 || Some(v.data().len()) != len.checked_mul(4) {
                    return Err(file_err(format!("tensor `{t}` should hold {len} float32 values")));
                }
            }
        }
        let mut params = MannParameters::zeros(state.model.clone());
        if let Some(info) = meta.get("info") {
            params.info = serde_json::from_str(info).map_err(|e| file_err(format!("info: {e}")))?;
        }
        let names = MannParameters::TRAINABLE_NAMES;
        let mut adam = AdamState::new(&params.trainable().map(|t| t.len()));
        adam.step = state.adam_step;
        for (i, (name, t)) in names.iter().zip(params.trainable_mut()).enumerate() {
            let n = t.len();
            t.copy_from_slice(&read(&format!("param.{name}"), n)?);
            adam.m[i] = read(&format!("adam_m.{name}"), n)?;
            adam.v[i] = read(&format!("adam_v.{name}"), n)?;
        }
        params.x_mean = read("norm.x_mean", data.inputs)?;
        params.x_std = read("norm.x_std", data.inputs)?;
        params.y_mean = read("norm.y_mean", outputs)?;
        params.y_std = read("norm.y_std", outputs)?;
        params.validate().map_err(|e| e.at(path))?;
        let split = data.split(state.config.validation_fraction, state.config.seed)?;
        if split.validation_clips != state.validation_clips {
            return Err(file_err("the dataset's clips differ from the ones this checkpoint was trained on".into()));
        }
        // Resuming replays `batch` batches of masks: it must be a batch of this epoch.
        let batches = split.train.len().div_ceil(state.config.batch_size);
        if state.batch >= batches.max(1) || !state.train_loss_sum.is_finite() {
            return Err(file_err(format!(
                "the loop state (batch {} of {batches}, loss sum {}) does not fit this dataset",
                state.batch, state.train_loss_sum
            )));
        }
        for (which, moments) in [("adam_m", &adam.m), ("adam_v", &adam.v)] {
            if let Some(i) = moments.iter().position(|m| m.iter().any(|v| !v.is_finite())) {
                return Err(file_err(format!(
                    "tensor `{which}.{}` holds a non-finite value",
                    MannParameters::TRAINABLE_NAMES[i]
                )));
            }
        }
        Self::assemble(state, params, Some(adam), data, split.train, split.validation)
    }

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

/// The tensors whose gradients [`kernels::weight_grad_adam`] computes and
/// applies itself: the expert weights, in `trainable` order.
const FUSED_TENSORS: [usize; 3] = [6, 8, 10];

/// One AdamW step from the workers' backward passes (`rows[w]` rows each).
/// With `fused`, the expert weights' gradients were not written: each
/// 32-row block of an expert layer gets its gradient from every worker's
/// share and its update in one pass, both cores splitting the blocks.
fn update(
    p: &mut MannParameters,
    adam: &mut AdamState,
    step: &AdamStep,
    workers: &[Worker],
    rows: &[usize],
    fused: bool,
) {
    use rayon::prelude::*;
    let parts: Vec<[&[f32]; 12]> = workers.iter().map(|w| w.grads.trainable()).collect();
    for (i, t) in p.trainable_mut().into_iter().enumerate() {
        if !(fused && FUSED_TENSORS.contains(&i)) {
            let g: Vec<&[f32]> = parts.iter().map(|w| w[i]).collect();
            adam.apply(step, i, t, &g);
        }
    }
    if !fused {
        return;
    }
    let c = p.config.clone();
    for (l, &t) in FUSED_TENSORS.iter().enumerate() {
        debug_assert_eq!(MannParameters::TRAINABLE_NAMES[t], format!("experts.{l}.weight"));
        let shares: Vec<kernels::Share<'_>> =
            workers.iter().zip(rows).map(|(w, &n)| w.ws.expert_share(&c, l, n)).collect();
        let e = &mut p.experts[l];
        let (ko, n_in) = (c.experts * e.outputs, e.inputs);
        let (m, v) = adam.moments_mut(t);
        const RB: usize = 32;
        let block = RB * n_in;
        e.weight
            .par_chunks_mut(block)
            .zip(m.par_chunks_mut(block))
            .zip(v.par_chunks_mut(block))
            .enumerate()
            .for_each(|(b, ((w, m), v))| kernels::weight_grad_adam(&shares, ko, n_in, b * RB, w, m, v, step));
    }
}

fn gather(src: &[f32], dims: usize, rows: &[usize], dst: &mut [f32]) {
    for (d, &r) in dst.chunks_exact_mut(dims).zip(rows) {
        d.copy_from_slice(&src[r * dims..(r + 1) * dims]);
    }
}

/// The model file's loss-curve companions: `MODEL.loss.csv`, `MODEL.loss.png`.
pub fn companion(model: &Path, suffix: &str) -> PathBuf {
    let mut name = model.file_stem().map(|s| s.to_os_string()).unwrap_or_default();
    name.push(suffix);
    model.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::ClipRows;

    fn toy() -> Dataset {
        let n = 40;
        let x: Vec<f32> = (0..n * 3).map(|i| (i as f32 * 0.37).sin()).collect();
        let y: Vec<f32> = (0..n * 2).map(|i| (i as f32 * 0.11).cos()).collect();
        let clips = vec![ClipRows { name: "a".into(), rows: 0..20 }, ClipRows { name: "b".into(), rows: 20..40 }];
        Dataset { inputs: 3, outputs: 2, x, y, clips, phase: None }
    }

    fn config() -> TrainConfig {
        TrainConfig {
            experts: 2,
            hidden: 4,
            gating_hidden: 3,
            gating_indices: vec![0, 2],
            epochs: 2,
            batch_size: 8,
            validation_fraction: 0.3,
            ..Default::default()
        }
    }

    #[test]
    fn an_infinite_validation_loss_stops_training_before_anything_is_saved() {
        let mut t = Trainer::new(config(), &toy()).unwrap();
        // What rows of 1e38 did once they were normalised: held-out targets
        // that no prediction comes near.
        let o = t.params.config.outputs;
        for &r in &t.validation_rows.clone() {
            t.y[r * o..(r + 1) * o].fill(f32::INFINITY);
        }
        let mut saved = 0;
        let never = AtomicBool::new(false);
        let e = t
            .train(
                None,
                &never,
                |_| {},
                |_| {
                    saved += 1;
                    Ok(())
                },
            )
            .unwrap_err();
        assert!(matches!(e, TrainError::EpochDiverged { epoch: 1, which: "validation", .. }), "{e}");
        assert_eq!(saved, 0, "no model, checkpoint or plot for a diverged epoch");
        assert!(t.history().is_empty());
    }

    #[test]
    fn checkpoint_loop_state_must_fit_the_dataset() {
        let data = toy();
        let mut t = Trainer::new(config(), &data).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.safetensors");
        t.state.batch = 1 << 40;
        t.save_checkpoint(&path).unwrap();
        let e = Trainer::resume(&path, &data).err().expect("a batch far past the epoch");
        assert!(e.to_string().contains("loop state"), "{e}");
        t.state.batch = 0;
        t.state.config.optimizer.cycle_mult = 0.5;
        t.save_checkpoint(&path).unwrap();
        assert!(Trainer::resume(&path, &data).is_err(), "a shrinking cycle");
        // Sizes that would allocate terabytes are checked against the tensors first.
        t.state.config.optimizer.cycle_mult = 2.0;
        t.state.model.hidden = 1 << 20;
        t.state.config.hidden = 1 << 20;
        t.save_checkpoint(&path).unwrap();
        let e = Trainer::resume(&path, &data).err().expect("sizes the tensors do not have");
        assert!(e.to_string().contains("should hold"), "{e}");
        t.state.model.hidden = 1 << 40;
        t.state.config.hidden = 1 << 40;
        t.save_checkpoint(&path).unwrap();
        let e = Trainer::resume(&path, &data).err().expect("sizes whose products overflow");
        assert!(e.to_string().contains("overflow"), "{e}");
    }
}
