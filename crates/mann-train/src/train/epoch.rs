//! The epoch loop: shuffled batches with dropout and input noise, split
//! across threads (data parallel), each followed by one AdamWR step;
//! validation, the epoch's record and the `on_epoch` hook (checkpoints)
//! after each epoch. Interruptible between batches and replayable from a
//! checkpoint mid-epoch.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use mann_core::MannParameters;

use crate::kernels;
use crate::network::{self, Masks, Workspace};
use crate::optim::{AdamState, AdamStep};
use crate::{Rng, TrainError};

use super::{EpochRecord, Progress, Trainer};

/// One thread's share of a batch: its activations and gradients.
struct Worker {
    ws: Workspace,
    grads: MannParameters,
    x: Vec<f32>,
    y: Vec<f32>,
}

impl Trainer {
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

pub(super) fn gather(src: &[f32], dims: usize, rows: &[usize], dst: &mut [f32]) {
    for (d, &r) in dst.chunks_exact_mut(dims).zip(rows) {
        d.copy_from_slice(&src[r * dims..(r + 1) * dims]);
    }
}
