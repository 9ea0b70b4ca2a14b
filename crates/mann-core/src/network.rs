//! The runtime network: built once from [`MannParameters`], then evaluated
//! every frame into caller-owned buffers without allocating.
//!
//! Formulation: each expert layer stores its K experts stacked as one
//! `(K·out) × in` matrix. A step multiplies the layer input by the whole
//! stack (every expert weight is read exactly once) and blends the K partial
//! outputs with the gating weights: `Σₖ αₖ(Wₖx + bₖ) = (Σₖ αₖWₖ)x + Σₖ αₖbₖ`,
//! so this equals blending the weights first, which would read the same
//! weights and additionally write and re-read the blended matrix.

use half::f16;

use crate::kernels::{Weights, gemm_nt};
use crate::{DenseParams, ExpertParams, MannConfig, MannParameters, ModelError, ModelInfo, ShapeError};

/// Storage precision of the expert weights. Arithmetic is always f32.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    #[default]
    F32,
    F16,
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "f32" => Ok(Self::F32),
            "f16" => Ok(Self::F16),
            other => Err(format!("unknown precision `{other}` (expected f32 or f16)")),
        }
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::F32 => "f32",
            Self::F16 => "f16",
        })
    }
}

#[derive(Debug, Clone)]
enum Store {
    F32(Vec<f32>),
    F16(Vec<f16>),
}

impl Store {
    fn view(&self) -> Weights<'_> {
        match self {
            Store::F32(w) => Weights::F32(w),
            Store::F16(w) => Weights::F16(w),
        }
    }
}

/// `x̂ = (x − mean) / std`, `y = ŷ·std + mean`, a zero std counting as one
/// (constant features carry no information and must not divide by zero).
#[derive(Debug, Clone)]
struct Normaliser {
    mean: Vec<f32>,
    std: Vec<f32>,
    inv_std: Vec<f32>,
}

impl Normaliser {
    fn new(mean: &[f32], std: &[f32]) -> Self {
        let std: Vec<f32> = std.iter().map(|&s| if s == 0.0 { 1.0 } else { s }).collect();
        Self { mean: mean.to_vec(), inv_std: std.iter().map(|s| 1.0 / s).collect(), std }
    }
    fn normalise(&self, x: &[f32], out: &mut [f32]) {
        for (((o, &x), &m), &s) in out.iter_mut().zip(x).zip(&self.mean).zip(&self.inv_std) {
            *o = (x - m) * s;
        }
    }
    fn denormalise(&self, y: &mut [f32]) {
        for ((y, &m), &s) in y.iter_mut().zip(&self.mean).zip(&self.std) {
            *y = *y * s + m;
        }
    }
}

#[inline]
fn elu(v: f32) -> f32 {
    if v > 0.0 { v } else { v.exp_m1() }
}

#[derive(Debug, Clone)]
struct Dense {
    inputs: usize,
    outputs: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl Dense {
    fn new(p: &DenseParams) -> Self {
        Self { inputs: p.inputs, outputs: p.outputs, weight: p.weight.clone(), bias: p.bias.clone() }
    }
    fn forward(&self, x: &[f32], y: &mut [f32]) {
        gemm_nt(Weights::F32(&self.weight), self.outputs, self.inputs, x, 1, y);
        for (y, b) in y.iter_mut().zip(&self.bias) {
            *y += b;
        }
    }
}

#[derive(Debug, Clone)]
struct ExpertLayer {
    experts: usize,
    inputs: usize,
    outputs: usize,
    weight: Store,
    bias: Vec<f32>,
}

impl ExpertLayer {
    fn new(p: &ExpertParams, precision: Precision) -> Self {
        let weight = match precision {
            Precision::F32 => Store::F32(p.weight.clone()),
            Precision::F16 => Store::F16(p.weight.iter().map(|&w| f16::from_f32(w)).collect()),
        };
        Self { experts: p.experts, inputs: p.inputs, outputs: p.outputs, weight, bias: p.bias.clone() }
    }

    /// `y[c] = Σₖ α[c][k]·(Wₖ x[c] + bₖ)`, optionally through ELU, for
    /// `chars` characters; `stack` holds `chars × K·out` partial outputs.
    fn forward(&self, x: &[f32], chars: usize, alpha: &[f32], stack: &mut [f32], y: &mut [f32], activate: bool) {
        let (k, out) = (self.experts, self.outputs);
        let stacked = k * out;
        gemm_nt(self.weight.view(), stacked, self.inputs, x, chars, stack);
        for c in 0..chars {
            let yc = &mut y[c * out..(c + 1) * out];
            let zc = &stack[c * stacked..(c + 1) * stacked];
            let ac = &alpha[c * k..(c + 1) * k];
            yc.fill(0.0);
            for (e, &a) in ac.iter().enumerate() {
                let ze = &zc[e * out..(e + 1) * out];
                let be = &self.bias[e * out..(e + 1) * out];
                for ((y, &z), &b) in yc.iter_mut().zip(ze).zip(be) {
                    *y += a * (z + b);
                }
            }
            if activate {
                yc.iter_mut().for_each(|v| *v = elu(*v));
            }
        }
    }

    fn weight_bytes(&self) -> usize {
        match &self.weight {
            Store::F32(w) => w.len() * 4,
            Store::F16(w) => w.len() * 2,
        }
    }
}

/// The gating network: G → gh → gh → K (ELU, ELU, softmax) over chosen
/// dimensions of the normalised input.
#[derive(Debug, Clone)]
struct GatingNetwork {
    indices: Vec<usize>,
    layers: [Dense; 3],
}

impl GatingNetwork {
    fn forward(&self, x_norm: &[f32], s: &mut GatingScratch, alpha: &mut [f32]) {
        for (g, &i) in s.input.iter_mut().zip(&self.indices) {
            *g = x_norm[i];
        }
        self.layers[0].forward(&s.input, &mut s.h0);
        s.h0.iter_mut().for_each(|v| *v = elu(*v));
        self.layers[1].forward(&s.h0, &mut s.h1);
        s.h1.iter_mut().for_each(|v| *v = elu(*v));
        self.layers[2].forward(&s.h1, alpha);
        softmax(alpha);
    }
}

fn softmax(v: &mut [f32]) {
    let max = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0;
    for x in v.iter_mut() {
        *x = (*x - max).exp();
        sum += *x;
    }
    v.iter_mut().for_each(|x| *x /= sum);
}

#[derive(Debug, Clone)]
struct GatingScratch {
    input: Vec<f32>,
    h0: Vec<f32>,
    h1: Vec<f32>,
}

/// Working memory for evaluating up to `capacity` characters in one call.
/// Made once (e.g. at start-up) by [`Mann::scratch`] or [`Mann::batch_scratch`];
/// evaluation then allocates nothing.
#[derive(Debug, Clone)]
pub struct Scratch {
    capacity: usize,
    x: Vec<f32>,
    gating: GatingScratch,
    h0: Vec<f32>,
    h1: Vec<f32>,
    stack: Vec<f32>,
}

/// A runtime MANN: normalisers, gating network and three expert layers.
#[derive(Debug, Clone)]
pub struct Mann {
    config: MannConfig,
    info: ModelInfo,
    precision: Precision,
    x_norm: Normaliser,
    y_norm: Normaliser,
    gating: GatingNetwork,
    layers: [ExpertLayer; 3],
}

impl Mann {
    /// Builds the runtime network; `params` must be valid (see
    /// [`MannParameters::validate`]).
    pub fn new(params: &MannParameters, precision: Precision) -> Result<Self, ModelError> {
        params.validate(std::path::Path::new("<parameters>"))?;
        let c = &params.config;
        Ok(Self {
            config: c.clone(),
            info: params.info.clone(),
            precision,
            x_norm: Normaliser::new(&params.x_mean, &params.x_std),
            y_norm: Normaliser::new(&params.y_mean, &params.y_std),
            gating: GatingNetwork {
                indices: c.gating_indices.clone(),
                layers: [Dense::new(&params.gating[0]), Dense::new(&params.gating[1]), Dense::new(&params.gating[2])],
            },
            layers: [
                ExpertLayer::new(&params.experts[0], precision),
                ExpertLayer::new(&params.experts[1], precision),
                ExpertLayer::new(&params.experts[2], precision),
            ],
        })
    }

    pub fn config(&self) -> &MannConfig {
        &self.config
    }
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }
    pub fn precision(&self) -> Precision {
        self.precision
    }
    /// Bytes of expert weights streamed per evaluation of one character.
    pub fn expert_weight_bytes(&self) -> usize {
        self.layers.iter().map(ExpertLayer::weight_bytes).sum()
    }

    /// Working memory for one character per call.
    pub fn scratch(&self) -> Scratch {
        self.batch_scratch(1)
    }

    /// Working memory for up to `capacity` characters per call.
    pub fn batch_scratch(&self, capacity: usize) -> Scratch {
        let c = &self.config;
        let n = capacity.max(1);
        let widest = c.hidden.max(c.outputs);
        Scratch {
            capacity: n,
            x: vec![0.0; n * c.inputs],
            gating: GatingScratch {
                input: vec![0.0; c.gating_inputs()],
                h0: vec![0.0; c.gating_hidden],
                h1: vec![0.0; c.gating_hidden],
            },
            h0: vec![0.0; n * c.hidden],
            h1: vec![0.0; n * c.hidden],
            stack: vec![0.0; n * c.experts * widest],
        }
    }

    /// One character: `input` (I values, unnormalised) → `output` (O values)
    /// and the K gating weights. Allocates nothing.
    pub fn evaluate(
        &self,
        input: &[f32],
        output: &mut [f32],
        gating: &mut [f32],
        scratch: &mut Scratch,
    ) -> Result<(), ShapeError> {
        self.evaluate_batch(input, output, gating, scratch)
    }

    /// N characters in one call (N inferred from `input.len() / I`): inputs,
    /// outputs and gating weights row-major, one row per character. Weights
    /// are streamed once for the whole batch. Allocates nothing.
    pub fn evaluate_batch(
        &self,
        input: &[f32],
        output: &mut [f32],
        gating: &mut [f32],
        scratch: &mut Scratch,
    ) -> Result<(), ShapeError> {
        let c = &self.config;
        let n = input.len() / c.inputs;
        ShapeError::check("input", n * c.inputs, input.len())?;
        ShapeError::check("output", n * c.outputs, output.len())?;
        ShapeError::check("gating", n * c.experts, gating.len())?;
        if n > scratch.capacity
            || scratch.x.len() != scratch.capacity * c.inputs
            || scratch.gating.h0.len() != c.gating_hidden
        {
            return Err(ShapeError { buffer: "scratch (characters)", expected: n, found: scratch.capacity });
        }
        let s = scratch;
        let x = &mut s.x[..n * c.inputs];
        for (xi, xo) in input.chunks_exact(c.inputs).zip(x.chunks_exact_mut(c.inputs)) {
            self.x_norm.normalise(xi, xo);
        }
        for (xo, alpha) in x.chunks_exact(c.inputs).zip(gating.chunks_exact_mut(c.experts)) {
            self.gating.forward(xo, &mut s.gating, alpha);
        }
        let (h0, h1) = (&mut s.h0[..n * c.hidden], &mut s.h1[..n * c.hidden]);
        self.layers[0].forward(x, n, gating, &mut s.stack, h0, true);
        self.layers[1].forward(h0, n, gating, &mut s.stack, h1, true);
        self.layers[2].forward(h1, n, gating, &mut s.stack, output, false);
        for y in output.chunks_exact_mut(c.outputs) {
            self.y_norm.denormalise(y);
        }
        Ok(())
    }
}

/// Evaluates batches of characters on several threads: the batch is cut into
/// one contiguous slice per thread, each with its own [`Scratch`].
pub struct CrowdEvaluator {
    pool: Option<rayon::ThreadPool>,
    scratches: Vec<Scratch>,
    per_thread: usize,
}

impl CrowdEvaluator {
    /// For up to `capacity` characters on `threads` threads (1: the calling
    /// thread only).
    pub fn new(model: &Mann, capacity: usize, threads: usize) -> Result<Self, ModelError> {
        let threads = threads.max(1);
        let per_thread = capacity.max(1).div_ceil(threads);
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("mann-crowd-{i}"))
                    .build()
                    .map_err(|e| ModelError::Config(format!("cannot start {threads} threads: {e}")))?,
            )
        } else {
            None
        };
        let scratches = (0..threads).map(|_| model.batch_scratch(per_thread)).collect();
        Ok(Self { pool, scratches, per_thread })
    }

    pub fn threads(&self) -> usize {
        self.scratches.len()
    }

    pub fn evaluate(
        &mut self,
        model: &Mann,
        input: &[f32],
        output: &mut [f32],
        gating: &mut [f32],
    ) -> Result<(), ShapeError> {
        let c = model.config();
        let n = input.len() / c.inputs;
        ShapeError::check("input", n * c.inputs, input.len())?;
        ShapeError::check("output", n * c.outputs, output.len())?;
        ShapeError::check("gating", n * c.experts, gating.len())?;
        if n > self.per_thread * self.scratches.len() {
            return Err(ShapeError {
                buffer: "crowd (characters)",
                expected: n,
                found: self.per_thread * self.scratches.len(),
            });
        }
        let per = n.div_ceil(self.scratches.len()).max(1);
        match &self.pool {
            None => {
                let jobs = input
                    .chunks(per * c.inputs)
                    .zip(output.chunks_mut(per * c.outputs))
                    .zip(gating.chunks_mut(per * c.experts))
                    .zip(self.scratches.iter_mut());
                for (((x, y), g), s) in jobs {
                    model.evaluate_batch(x, y, g, s)?;
                }
                Ok(())
            }
            Some(pool) => {
                use rayon::prelude::*;
                // Indexed parallel zips split the buffers without collecting
                // anything, so a crowd step stays allocation-free.
                pool.install(|| {
                    input
                        .par_chunks(per * c.inputs)
                        .zip(output.par_chunks_mut(per * c.outputs))
                        .zip(gating.par_chunks_mut(per * c.experts))
                        .zip(self.scratches.par_iter_mut())
                        .try_for_each(|(((x, y), g), s)| model.evaluate_batch(x, y, g, s))
                })
            }
        }
    }
}
