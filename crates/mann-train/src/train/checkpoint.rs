//! Checkpoints: everything needed to continue training exactly where it
//! stopped (parameters, Adam moments, normalisation, the loop's state),
//! written atomically into one safetensors file after every epoch and on
//! interruption, and read back with every size and value checked before
//! anything of that size is allocated.

use std::collections::HashMap;
use std::path::Path;

use mann_core::{MannConfig, MannParameters, ModelError, ModelKind, io};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::optim::AdamState;
use crate::{Dataset, TrainError};

use super::config::check_weights;
use super::{Trainer, TrainerState};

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

impl Trainer {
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
}
