//! AdamW with warm restarts (Loshchilov & Hutter, "Decoupled Weight Decay
//! Regularization", 2019), as the paper trained MANN.
//!
//! Within a cycle of `T_i` epochs the schedule multiplier is
//! `η = ½(1 + cos(π·T_cur/T_i))`, with `T_cur` counted in fractional epochs
//! (per batch); cycles start at `first_cycle_epochs` and grow by
//! `cycle_mult`. The step is `θ ← θ − η·(lr·m̂/(√v̂ + ε) + λ·θ)` with the
//! normalised weight decay `λ = λ_norm·√(1 / (batches_per_epoch·T_i))`.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamWrConfig {
    pub learning_rate: f32,
    /// λ_norm, normalised by the number of batches in a cycle (see module docs).
    pub weight_decay: f32,
    pub first_cycle_epochs: f32,
    pub cycle_mult: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub epsilon: f32,
}

impl Default for AdamWrConfig {
    /// The paper's settings.
    fn default() -> Self {
        Self {
            learning_rate: 1e-4,
            weight_decay: 2.5e-3,
            first_cycle_epochs: 10.0,
            cycle_mult: 2.0,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    }
}

impl AdamWrConfig {
    /// (η, T_i) at a fractional epoch.
    pub fn schedule(&self, epoch: f64) -> (f32, f32) {
        let (mut start, mut len) = (0.0f64, self.first_cycle_epochs.max(1e-3) as f64);
        while epoch >= start + len {
            start += len;
            len *= self.cycle_mult.max(1.0) as f64;
        }
        let eta = 0.5 * (1.0 + (std::f64::consts::PI * (epoch - start) / len).cos());
        (eta as f32, len as f32)
    }
}

/// First and second moments for every trainable tensor, and the step count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdamState {
    pub step: u64,
    pub m: Vec<Vec<f32>>,
    pub v: Vec<Vec<f32>>,
}

impl AdamState {
    pub fn new(sizes: &[usize]) -> Self {
        Self {
            step: 0,
            m: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: sizes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// One AdamW step over all tensors; `eta` and `decay` from the schedule.
    pub fn update(&mut self, cfg: &AdamWrConfig, eta: f32, decay: f32, params: &mut [&mut Vec<f32>], grads: &[&[f32]]) {
        use rayon::prelude::*;
        self.step += 1;
        let t = self.step as i32;
        let c1 = 1.0 / (1.0 - cfg.beta1.powi(t));
        let c2 = 1.0 / (1.0 - cfg.beta2.powi(t));
        let (b1, b2, eps, lr) = (cfg.beta1, cfg.beta2, cfg.epsilon, cfg.learning_rate);
        for (((p, g), m), v) in params.iter_mut().zip(grads).zip(&mut self.m).zip(&mut self.v) {
            // 16 k elements per task: big enough to amortise scheduling,
            // small enough to split the 22 MB of expert weights over both cores.
            const CHUNK: usize = 1 << 14;
            p.par_chunks_mut(CHUNK)
                .zip(g.par_chunks(CHUNK))
                .zip(m.par_chunks_mut(CHUNK))
                .zip(v.par_chunks_mut(CHUNK))
                .for_each(|(((p, g), m), v)| {
                    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                        *m = b1 * *m + (1.0 - b1) * g;
                        *v = b2 * *v + (1.0 - b2) * g * g;
                        let step = lr * (*m * c1) / ((*v * c2).sqrt() + eps) + decay * *p;
                        *p -= eta * step;
                    }
                });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warm_restarts_follow_doubling_cycles() {
        let c = AdamWrConfig::default();
        assert_eq!(c.schedule(0.0), (1.0, 10.0));
        assert!((c.schedule(5.0).0 - 0.5).abs() < 1e-6);
        assert!(c.schedule(9.99).0 < 1e-3);
        // Restart at 10 with a cycle of 20, then at 30 with 40.
        assert_eq!(c.schedule(10.0), (1.0, 20.0));
        assert!((c.schedule(20.0).0 - 0.5).abs() < 1e-6);
        assert_eq!(c.schedule(30.0), (1.0, 40.0));
    }

    #[test]
    fn adam_moves_against_the_gradient_and_decays() {
        let c = AdamWrConfig { weight_decay: 0.0, ..Default::default() };
        let mut s = AdamState::new(&[2]);
        let mut p = vec![1.0f32, -1.0];
        s.update(&c, 1.0, 0.0, &mut [&mut p], &[&[0.5, -2.0]]);
        // The first Adam step is lr·sign(g).
        assert!((p[0] - (1.0 - 1e-4)).abs() < 1e-7 && (p[1] - (-1.0 + 1e-4)).abs() < 1e-7, "{p:?}");
        let mut q = vec![2.0f32];
        let mut s = AdamState::new(&[1]);
        s.update(&c, 1.0, 0.1, &mut [&mut q], &[&[0.0]]);
        assert!((q[0] - 1.8).abs() < 1e-6, "decoupled decay shrinks the weight: {q:?}");
    }
}
