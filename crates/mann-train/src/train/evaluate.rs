//! Evaluation of the current model: its mean squared error on any rows
//! (the held-out validation clips after each epoch), and the mean
//! predictor's, the baseline a model must beat.

use crate::network::{self, MaskView, Workspace};

use super::Trainer;
use super::epoch::gather;

impl Trainer {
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
}
