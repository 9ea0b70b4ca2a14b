//! The offline, editable form of a model: plain `f32` arrays in the layout
//! of the original trainer (row-major, `[out][in]` weights). Loaders produce
//! it, the trainer will write it, and [`crate::Mann`] is built from it.

use serde::{Deserialize, Serialize};

use crate::{MannConfig, ModelError, ModelKind, ParamsError, ShapeError};

/// Largest magnitude a weight, bias or mean may have. Trained networks stay
/// below 10 (the reference AI4Animation model below 3.2); a value beyond this
/// is a broken file, whose predictions would overflow.
pub const MAX_ABS_VALUE: f32 = 1e6;

/// Smallest non-zero standard deviation: dividing by less (1e-45 has been
/// seen in a hostile file) turns any input into infinity. Zero means a
/// constant feature and is treated as one.
pub const MIN_STD: f32 = 1e-6;

const VALUE_RANGE: &str = "a magnitude of at most 1e6";
const STD_RANGE: &str = "0 (a constant feature) or from 1e-6 to 1e6";

/// A fully connected layer: `y = W x + b`, `W` row-major `[outputs][inputs]`.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseParams {
    pub inputs: usize,
    pub outputs: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

/// K experts of one layer: `weight` is `[experts][outputs][inputs]`, `bias`
/// `[experts][outputs]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertParams {
    pub experts: usize,
    pub inputs: usize,
    pub outputs: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

impl ExpertParams {
    /// Expert `k`'s weight matrix, row-major `[outputs][inputs]`; `None`
    /// when `k` is not below [`ExpertParams::experts`].
    pub fn expert_weight(&self, k: usize) -> Option<&[f32]> {
        let n = self.outputs * self.inputs;
        if k < self.experts { self.weight.get(k * n..(k + 1) * n) } else { None }
    }

    /// Writes `Σ_k gating[k] · W_k` into `out` (`[outputs][inputs]`): the
    /// weight matrix this layer applies for these gating weights. The
    /// runtime [`crate::Mann`] blends the experts' outputs instead (equal,
    /// the layer being linear before its activation) and keeps its weights
    /// packed, so this reads the editable form, e.g. to show the blended
    /// weights. Allocates nothing; `gating` must hold one weight per expert.
    pub fn blend_weights_into(&self, gating: &[f32], out: &mut [f32]) -> Result<(), ShapeError> {
        ShapeError::check("gating", self.experts, gating.len())?;
        let n = self.outputs * self.inputs;
        ShapeError::check("blended weight", n, out.len())?;
        ShapeError::check("expert weight", self.experts * n, self.weight.len())?;
        out.fill(0.0);
        for (w, &g) in self.weight.chunks_exact(n).zip(gating) {
            if g != 0.0 {
                out.iter_mut().zip(w).for_each(|(o, &w)| *o += g * w);
            }
        }
        Ok(())
    }
}

/// What the model was trained on and for: carried in the model file so that
/// the controller can check it feeds the network the schema it expects.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelInfo {
    /// Feature schema of the input/output vectors, e.g. `mann-2018`.
    pub schema: String,
    /// Joint names in the network's order.
    pub joint_names: Vec<String>,
    /// Free-form training provenance (data, settings, losses, command).
    pub provenance: serde_json::Map<String, serde_json::Value>,
}

/// All parameters of a MANN or a PFNN (`config.kind`). A PFNN's `gating`
/// layers are empty (no inputs, no outputs); its `experts` are the four
/// control points.
#[derive(Debug, Clone, PartialEq)]
pub struct MannParameters {
    pub config: MannConfig,
    pub x_mean: Vec<f32>,
    pub x_std: Vec<f32>,
    pub y_mean: Vec<f32>,
    pub y_std: Vec<f32>,
    pub gating: [DenseParams; 3],
    pub experts: [ExpertParams; 3],
    pub info: ModelInfo,
}

/// Name and flat data of every tensor, with its expected shape.
pub(crate) struct TensorRef<'a> {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: &'a [f32],
}

impl MannParameters {
    /// Parameters of the given sizes, all zero but the standard deviations
    /// (one): a starting point for initialisers and tests.
    pub fn zeros(config: MannConfig) -> Self {
        let dense = |i, o| DenseParams { inputs: i, outputs: o, weight: vec![0.0; i * o], bias: vec![0.0; o] };
        let expert = |i, o| ExpertParams {
            experts: config.experts,
            inputs: i,
            outputs: o,
            weight: vec![0.0; config.experts * i * o],
            bias: vec![0.0; config.experts * o],
        };
        let (i, h, o, g, gh, k) = (
            config.inputs,
            config.hidden,
            config.outputs,
            config.gating_inputs(),
            config.gating_hidden,
            config.experts,
        );
        let gating = match config.kind {
            ModelKind::Mann => [dense(g, gh), dense(gh, gh), dense(gh, k)],
            ModelKind::Pfnn => [dense(0, 0), dense(0, 0), dense(0, 0)],
        };
        Self {
            x_mean: vec![0.0; i],
            x_std: vec![1.0; i],
            y_mean: vec![0.0; o],
            y_std: vec![1.0; o],
            gating,
            experts: [expert(i, h), expert(h, h), expert(h, o)],
            info: ModelInfo::default(),
            config,
        }
    }

    /// Random parameters (deterministic for a seed), scaled like a trained
    /// network's, for benchmarks and tests that need no trained model.
    pub fn random(config: MannConfig, seed: u64) -> Self {
        let mut p = Self::zeros(config);
        let mut state = seed ^ splitmix::GAMMA;
        // SplitMix64: tiny, deterministic, good enough for weights.
        let mut next = move || splitmix::unit(splitmix::next(&mut state)) * 2.0 - 1.0;
        for d in &mut p.gating {
            let scale = (6.0 / (d.inputs + d.outputs) as f32).sqrt();
            d.weight.iter_mut().for_each(|w| *w = next() * scale);
            d.bias.iter_mut().for_each(|b| *b = next() * 0.1);
        }
        for e in &mut p.experts {
            let scale = (6.0 / (e.inputs + e.outputs) as f32).sqrt();
            e.weight.iter_mut().for_each(|w| *w = next() * scale);
            e.bias.iter_mut().for_each(|b| *b = next() * 0.1);
        }
        p.x_mean.iter_mut().for_each(|v| *v = next());
        p.x_std.iter_mut().for_each(|v| *v = 0.5 + next().abs());
        p.y_mean.iter_mut().for_each(|v| *v = next());
        p.y_std.iter_mut().for_each(|v| *v = 0.5 + next().abs());
        p
    }

    /// Checks that this is the kind of model needed; `path` names the file
    /// it came from in the error.
    pub fn expect_kind(&self, kind: ModelKind, path: &std::path::Path) -> Result<(), ModelError> {
        if self.config.kind == kind {
            Ok(())
        } else {
            Err(ModelError::WrongKind { path: path.to_path_buf(), expected: kind, found: self.config.kind })
        }
    }

    /// The trained tensors (all but the normalisation statistics), in a fixed
    /// order: gating layers 0–2 (weight, bias), then expert layers 0–2. A
    /// PFNN's six gating entries are empty.
    pub fn trainable(&self) -> [&[f32]; 12] {
        let [g0, g1, g2] = &self.gating;
        let [e0, e1, e2] = &self.experts;
        [
            &g0.weight, &g0.bias, &g1.weight, &g1.bias, &g2.weight, &g2.bias, &e0.weight, &e0.bias, &e1.weight,
            &e1.bias, &e2.weight, &e2.bias,
        ]
    }

    /// The trainable tensors, in the order of [`Self::TRAINABLE_NAMES`]:
    /// their values can change, their sizes (fixed by the configuration) not.
    pub fn trainable_mut(&mut self) -> [&mut [f32]; 12] {
        let [g0, g1, g2] = &mut self.gating;
        let [e0, e1, e2] = &mut self.experts;
        [
            &mut g0.weight,
            &mut g0.bias,
            &mut g1.weight,
            &mut g1.bias,
            &mut g2.weight,
            &mut g2.bias,
            &mut e0.weight,
            &mut e0.bias,
            &mut e1.weight,
            &mut e1.bias,
            &mut e2.weight,
            &mut e2.bias,
        ]
    }

    /// Names of the tensors of [`Self::trainable`] and [`Self::trainable_mut`], in their order.
    pub const TRAINABLE_NAMES: [&'static str; 12] = [
        "gating.0.weight",
        "gating.0.bias",
        "gating.1.weight",
        "gating.1.bias",
        "gating.2.weight",
        "gating.2.bias",
        "experts.0.weight",
        "experts.0.bias",
        "experts.1.weight",
        "experts.1.bias",
        "experts.2.weight",
        "experts.2.bias",
    ];

    /// Every tensor with the name it has in the project's model file.
    pub(crate) fn tensors(&self) -> Vec<TensorRef<'_>> {
        let mut t = vec![
            TensorRef { name: "x_mean".into(), shape: vec![self.x_mean.len()], data: &self.x_mean },
            TensorRef { name: "x_std".into(), shape: vec![self.x_std.len()], data: &self.x_std },
            TensorRef { name: "y_mean".into(), shape: vec![self.y_mean.len()], data: &self.y_mean },
            TensorRef { name: "y_std".into(), shape: vec![self.y_std.len()], data: &self.y_std },
        ];
        // A PFNN has no gating network: its (empty) layers are not tensors.
        let gating = if self.config.kind == ModelKind::Mann { &self.gating[..] } else { &[] };
        for (l, d) in gating.iter().enumerate() {
            t.push(TensorRef { name: format!("gating.{l}.weight"), shape: vec![d.outputs, d.inputs], data: &d.weight });
            t.push(TensorRef { name: format!("gating.{l}.bias"), shape: vec![d.outputs], data: &d.bias });
        }
        for (l, e) in self.experts.iter().enumerate() {
            t.push(TensorRef {
                name: format!("experts.{l}.weight"),
                shape: vec![e.experts, e.outputs, e.inputs],
                data: &e.weight,
            });
            t.push(TensorRef { name: format!("experts.{l}.bias"), shape: vec![e.experts, e.outputs], data: &e.bias });
        }
        t
    }

    /// Checks that every array has the size the configuration implies and
    /// holds only finite numbers. Errors name the tensor; a loader adds the
    /// file with [`ParamsError::at`].
    pub fn validate(&self) -> Result<(), ParamsError> {
        self.config.validate()?;
        let expected = Self::zeros(self.config.clone());
        for (have, want) in self.tensors().iter().zip(expected.tensors()) {
            if have.data.len() != want.data.len() || have.shape != want.shape {
                return Err(ParamsError::Shape {
                    tensor: have.name.clone(),
                    expected: want.shape.clone(),
                    found: if have.shape == want.shape { vec![have.data.len()] } else { have.shape.clone() },
                });
            }
            if let Some((index, &value)) = have.data.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(ParamsError::NotFinite { tensor: have.name.clone(), index, value });
            }
            let (ok, expected): (fn(f32) -> bool, &'static str) = if have.name.ends_with("_std") {
                (|v| v == 0.0 || (MIN_STD..=MAX_ABS_VALUE).contains(&v), STD_RANGE)
            } else {
                (|v| v.abs() <= MAX_ABS_VALUE, VALUE_RANGE)
            };
            if let Some((index, &value)) = have.data.iter().enumerate().find(|(_, v)| !ok(**v)) {
                return Err(ParamsError::OutOfRange { tensor: have.name.clone(), index, value, expected });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> MannParameters {
        let config = MannConfig {
            inputs: 5,
            outputs: 3,
            hidden: 4,
            experts: 3,
            gating_hidden: 2,
            gating_indices: vec![0, 2],
            kind: ModelKind::Mann,
        };
        MannParameters::random(config, 7)
    }

    #[test]
    fn blended_expert_weights_apply_like_the_blended_outputs() {
        let p = small();
        let layer = &p.experts[0];
        let (i, h) = (layer.inputs, layer.outputs);
        assert_eq!((i, h), (5, 4));
        let gating = [0.2, 0.5, 0.3];
        let mut blended = vec![f32::NAN; h * i];
        layer.blend_weights_into(&gating, &mut blended).unwrap();
        // Blending weights then multiplying equals blending the experts' products.
        let x = [0.3, -1.0, 0.7, 2.0, -0.4];
        for r in 0..h {
            let by_blend: f32 = (0..i).map(|c| blended[r * i + c] * x[c]).sum();
            let by_outputs: f32 = (0..3)
                .map(|k| {
                    let w = layer.expert_weight(k).unwrap();
                    gating[k] * (0..i).map(|c| w[r * i + c] * x[c]).sum::<f32>()
                })
                .sum();
            assert!((by_blend - by_outputs).abs() < 1e-5, "row {r}: {by_blend} vs {by_outputs}");
        }
        // One-hot gating gives that expert's matrix exactly.
        layer.blend_weights_into(&[0.0, 1.0, 0.0], &mut blended).unwrap();
        assert_eq!(blended.as_slice(), layer.expert_weight(1).unwrap());
        assert_ne!(layer.expert_weight(0), layer.expert_weight(1));
        assert_eq!(layer.expert_weight(3), None);
    }

    #[test]
    fn blending_weights_checks_the_buffers() {
        let p = small();
        let layer = &p.experts[0];
        let mut out = vec![0.0; 20];
        let err = layer.blend_weights_into(&[0.5, 0.5], &mut out).unwrap_err();
        assert_eq!(err, ShapeError { buffer: "gating", expected: 3, found: 2 });
        let err = layer.blend_weights_into(&[0.5, 0.5, 0.0], &mut out[..19]).unwrap_err();
        assert_eq!(err, ShapeError { buffer: "blended weight", expected: 20, found: 19 });
    }
}
