//! The runtime network: built once from [`MannParameters`], then evaluated
//! every frame into caller-owned buffers without allocating.
//!
//! Formulation: each expert layer stores its K experts stacked as one
//! `(K·out) × in` matrix. A step multiplies the layer input by the whole
//! stack (every expert weight is read exactly once) and blends the K partial
//! outputs with the gating weights: `Σₖ αₖ(Wₖx + bₖ) = (Σₖ αₖWₖ)x + Σₖ αₖbₖ`,
//! so this equals blending the weights first, which would read the same
//! weights and additionally write and re-read the blended matrix.
//!
//! A PFNN runs through the same path: its four control points are the
//! experts and its blend weights are the Catmull-Rom coefficients of the
//! phase ([`crate::catmull_rom_weights`], some of them negative), which
//! the linearity argument above does not mind.

use std::sync::{Arc, Mutex};

use crate::kernels::elu;
use crate::kernels::{AlignedF32, CHUNK, Kernel, PackedMatrix, round_up};
use crate::pool::StepPool;
use crate::split::{HelperPool, Phases};
use crate::{
    DenseParams, ExpertParams, MannConfig, MannParameters, ModelInfo, ModelKind, ParamsError, ShapeError,
    catmull_rom_weights,
};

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

/// `x̂ = (x − mean) / std`, `y = ŷ·std + mean`, a zero std counting as one
/// (constant features carry no information and must not divide by zero).
#[derive(Debug, Clone)]
pub(crate) struct Normaliser {
    mean: Vec<f32>,
    std: Vec<f32>,
    inv_std: Vec<f32>,
}

impl Normaliser {
    fn new(mean: &[f32], std: &[f32]) -> Self {
        let std: Vec<f32> = std.iter().map(|&s| if s == 0.0 { 1.0 } else { s }).collect();
        Self { mean: mean.to_vec(), inv_std: std.iter().map(|s| 1.0 / s).collect(), std }
    }
    fn normalise<'a>(&self, x: impl IntoIterator<Item = &'a f32>, out: &mut [f32]) {
        for (((o, &x), &m), &s) in out.iter_mut().zip(x).zip(&self.mean).zip(&self.inv_std) {
            *o = (x - m) * s;
        }
    }
    pub(crate) fn denormalise(&self, y: &mut [f32]) {
        for ((y, &m), &s) in y.iter_mut().zip(&self.mean).zip(&self.std) {
            *y = *y * s + m;
        }
    }
}

#[derive(Debug, Clone)]
struct Dense {
    weight: PackedMatrix,
    bias: Vec<f32>,
}

impl Dense {
    fn new(p: &DenseParams) -> Self {
        Self { weight: PackedMatrix::pack(&p.weight, p.outputs, p.inputs, false), bias: p.bias.clone() }
    }
    /// `y = W x + b` for one input padded to whole chunks; `y` holds the
    /// padded rows.
    fn forward(&self, kernel: Kernel, x: &[f32], y: &mut [f32]) {
        let n = self.weight.padded_rows();
        self.weight.multiply(kernel, x, 1, y, n);
        for (y, b) in y.iter_mut().zip(&self.bias) {
            *y += b;
        }
    }
}

#[derive(Debug, Clone)]
pub(crate) struct ExpertLayer {
    experts: usize,
    pub(crate) outputs: usize,
    /// The K experts stacked as one `(K·out) × in` matrix.
    pub(crate) weight: PackedMatrix,
    pub(crate) bias: Vec<f32>,
}

impl ExpertLayer {
    fn new(p: &ExpertParams, precision: Precision) -> Self {
        let weight = PackedMatrix::pack(&p.weight, p.experts * p.outputs, p.inputs, precision == Precision::F16);
        Self { experts: p.experts, outputs: p.outputs, weight, bias: p.bias.clone() }
    }

    fn stack_stride(&self) -> usize {
        self.weight.padded_rows()
    }

    /// `y[c] = Σₖ α[c][k]·(Wₖ x[c] + bₖ)`, optionally through ELU, for
    /// `chars` characters; `stack` receives the `K·out` partial outputs.
    #[allow(clippy::too_many_arguments)]
    fn forward(
        &self,
        kernel: Kernel,
        x: &[f32],
        chars: usize,
        alpha: &[f32],
        stack: &mut [f32],
        y: &mut [f32],
        y_stride: usize,
        activate: bool,
    ) {
        let (k, out, zs) = (self.experts, self.outputs, self.stack_stride());
        self.weight.multiply(kernel, x, chars, stack, zs);
        for c in 0..chars {
            let yc = &mut y[c * y_stride..c * y_stride + out];
            let zc = &stack[c * zs..c * zs + k * out];
            let ac = &alpha[c * k..(c + 1) * k];
            crate::kernels::blend(kernel, zc, ac, &self.bias, yc, activate);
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
    fn forward(&self, kernel: Kernel, x_norm: &[f32], s: &mut GatingScratch, alpha: &mut [f32]) {
        for (g, &i) in s.input.iter_mut().zip(&self.indices) {
            *g = x_norm[i];
        }
        self.layers[0].forward(kernel, &s.input, &mut s.h0);
        s.h0.iter_mut().for_each(|v| *v = elu(*v));
        self.layers[1].forward(kernel, &s.h0, &mut s.h1);
        s.h1.iter_mut().for_each(|v| *v = elu(*v));
        self.layers[2].forward(kernel, &s.h1, &mut s.logits);
        alpha.copy_from_slice(&s.logits[..alpha.len()]);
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

/// Gating buffers, padded to whole kernel chunks (padding stays zero).
#[derive(Debug, Clone)]
pub(crate) struct GatingScratch {
    input: Vec<f32>,
    h0: Vec<f32>,
    h1: Vec<f32>,
    logits: Vec<f32>,
}

/// Working memory for evaluating up to `capacity` characters in one call.
/// Made once (e.g. at start-up) by [`Mann::scratch`] or [`Mann::batch_scratch`];
/// evaluation then allocates nothing.
#[derive(Debug, Clone)]
pub struct Scratch {
    capacity: usize,
    /// Sizes this scratch was made for, checked on use.
    config: MannConfig,
    // The expert layers' inputs, on cache-line boundaries for the kernels.
    pub(crate) x: AlignedF32,
    pub(crate) gating: GatingScratch,
    pub(crate) h0: AlignedF32,
    pub(crate) h1: AlignedF32,
    pub(crate) stack: Vec<f32>,
}

/// [`Mann::set_kernel`] was asked for a kernel whose instructions this CPU
/// lacks, or one above the kernel `MANN_KERNEL` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the `{0}` kernel cannot run here (this CPU lacks its instructions, or MANN_KERNEL caps the kernels below it)")]
pub struct KernelUnavailable(pub Kernel);

/// A runtime MANN or PFNN: normalisers, gating network (MANN) and three
/// expert layers.
#[derive(Debug, Clone)]
pub struct Mann {
    pub(crate) config: MannConfig,
    info: ModelInfo,
    precision: Precision,
    pub(crate) kernel: Kernel,
    x_norm: Normaliser,
    pub(crate) y_norm: Normaliser,
    /// `None` for a PFNN, whose phase gives the blend.
    gating: Option<GatingNetwork>,
    pub(crate) layers: [ExpertLayer; 3],
    /// Threads for one character's step ([`Mann::set_threads`]), shared by
    /// every clone of this network.
    parallel: Option<Arc<Parallel>>,
}

/// The threads of one character's step and the working memory they share.
struct Parallel {
    pool: HelperPool,
    phases: Phases,
    scratch: Mutex<Scratch>,
}

impl std::fmt::Debug for Parallel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Parallel").field("threads", &self.pool.threads()).finish_non_exhaustive()
    }
}

impl Mann {
    /// Builds the runtime network; `params` must be valid (see
    /// [`MannParameters::validate`], whose error this returns).
    pub fn new(params: &MannParameters, precision: Precision) -> Result<Self, ParamsError> {
        params.validate()?;
        let c = &params.config;
        Ok(Self {
            config: c.clone(),
            info: params.info.clone(),
            precision,
            kernel: Kernel::detect(),
            x_norm: Normaliser::new(&params.x_mean, &params.x_std),
            y_norm: Normaliser::new(&params.y_mean, &params.y_std),
            gating: (c.kind == ModelKind::Mann).then(|| GatingNetwork {
                indices: c.gating_indices.clone(),
                layers: [Dense::new(&params.gating[0]), Dense::new(&params.gating[1]), Dense::new(&params.gating[2])],
            }),
            layers: [
                ExpertLayer::new(&params.experts[0], precision),
                ExpertLayer::new(&params.experts[1], precision),
                ExpertLayer::new(&params.experts[2], precision),
            ],
            parallel: None,
        })
    }

    /// Runs each [`Mann::evaluate`] of one character on `threads` threads
    /// (counting the caller; 1: the caller only), started here once and
    /// shared by every clone of this network. One character is bound by
    /// memory bandwidth, which one core cannot saturate; the results are bit
    /// for bit those of one thread. A clone evaluating while another holds
    /// the threads runs on its own thread instead (never waits). Fails if
    /// the operating system refuses a thread. On `wasm32` it keeps the
    /// calling thread only (no threads there, see [`Mann::default_threads`]).
    pub fn set_threads(&mut self, threads: usize) -> std::io::Result<()> {
        if crate::pool::os_threads(threads) <= 1 {
            self.parallel = None;
            return Ok(());
        }
        let pool = HelperPool::new(threads)
            .map_err(|e| std::io::Error::new(e.kind(), format!("cannot start {threads} threads: {e}")))?;
        self.parallel = Some(Arc::new(Parallel { pool, phases: Phases::new(), scratch: Mutex::new(self.scratch()) }));
        Ok(())
    }

    /// The threads [`Mann::set_threads`] is given by the app and the
    /// commands: the machine's cores, at most 4 (a step reads 22 MB; past a
    /// few cores the memory system, not the cores, is the limit, and each
    /// thread adds barrier waits).
    /// `MANN_THREADS=N` (1 to 64) sets it instead (a word that is no such
    /// number is logged and ignored). On `wasm32`: 1, as every pool there
    /// runs on the calling thread alone.
    pub fn default_threads() -> usize {
        if cfg!(target_arch = "wasm32") {
            return 1;
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get().clamp(1, 4));
        match std::env::var("MANN_THREADS") {
            Err(_) => cores,
            Ok(v) => match v.trim().parse::<usize>() {
                Ok(n @ 1..=64) => n,
                _ => {
                    tracing::warn!("MANN_THREADS={v}: expected 1 to 64 threads; using {cores}");
                    cores
                }
            },
        }
    }

    /// Threads of one character's step ([`Mann::set_threads`]).
    pub fn threads(&self) -> usize {
        self.parallel.as_ref().map_or(1, |p| p.pool.threads())
    }

    pub fn config(&self) -> &MannConfig {
        &self.config
    }
    /// MANN or PFNN.
    pub fn kind(&self) -> ModelKind {
        self.config.kind
    }
    /// Values of one input row: [`MannConfig::inputs`] features, and for a
    /// PFNN the raw phase in [0, 1) after them.
    pub fn row_inputs(&self) -> usize {
        self.config.row_inputs()
    }
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }
    pub fn precision(&self) -> Precision {
        self.precision
    }
    /// The matrix kernel in use: [`Kernel::detect`] unless set.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }
    /// Runs the evaluation on `kernel` instead (to compare kernels or test
    /// each on one machine). Every kernel gives the same results up to the
    /// order of f32 additions. Fails, keeping the current kernel, if this
    /// CPU lacks the kernel's instructions.
    pub fn set_kernel(&mut self, kernel: Kernel) -> Result<(), KernelUnavailable> {
        if !kernel.is_available() {
            return Err(KernelUnavailable(kernel));
        }
        self.kernel = kernel;
        Ok(())
    }
    /// The output normaliser's mean (O values): the training set's average
    /// output row, e.g. an average pose to start a character from.
    pub fn output_mean(&self) -> &[f32] {
        &self.y_norm.mean
    }
    /// Bytes of expert weights streamed per evaluation of one character.
    pub fn expert_weight_bytes(&self) -> usize {
        self.layers.iter().map(|l| l.weight.bytes()).sum()
    }

    /// Working memory for one character per call.
    pub fn scratch(&self) -> Scratch {
        self.batch_scratch(1)
    }

    /// Working memory for up to `capacity` characters per call.
    pub fn batch_scratch(&self, capacity: usize) -> Scratch {
        let c = &self.config;
        let n = capacity.max(1);
        let pad = |v: usize| round_up(v, CHUNK);
        let stack = self.layers.iter().map(ExpertLayer::stack_stride).max().unwrap_or(0);
        Scratch {
            capacity: n,
            config: c.clone(),
            x: AlignedF32::zeros(n * pad(c.inputs)),
            gating: GatingScratch {
                input: vec![0.0; pad(c.gating_inputs())],
                h0: vec![0.0; pad(c.gating_hidden)],
                h1: vec![0.0; pad(c.gating_hidden)],
                logits: vec![0.0; pad(c.experts)],
            },
            h0: AlignedF32::zeros(n * pad(c.hidden)),
            h1: AlignedF32::zeros(n * pad(c.hidden)),
            stack: vec![0.0; n * stack],
        }
    }

    /// One character: `input` ([`Self::row_inputs`] values, unnormalised;
    /// a PFNN's phase last) → `output` (O values; a PFNN's phase increment
    /// last) and the K gating weights (a PFNN's Catmull-Rom coefficients).
    /// Allocates nothing.
    pub fn evaluate(
        &self,
        input: &[f32],
        output: &mut [f32],
        gating: &mut [f32],
        scratch: &mut Scratch,
    ) -> Result<(), ShapeError> {
        ShapeError::check("input", self.row_inputs(), input.len())?;
        if let Some(p) = &self.parallel {
            self.check_batch(1, output.len(), gating.len(), scratch)?;
            // Busy (another clone is stepping): this thread alone.
            if let Ok(mut shared) = p.scratch.try_lock() {
                self.forward_split(&|f| p.pool.run(f), &p.phases, input, output, gating, &mut shared);
                return Ok(());
            }
        }
        self.evaluate_batch(input, output, gating, scratch)
    }

    /// N characters in one call (N inferred from `input.len()` /
    /// [`Self::row_inputs`]): inputs,
    /// outputs and gating weights row-major, one row per character. Weights
    /// are streamed once for the whole batch. Allocates nothing.
    pub fn evaluate_batch(
        &self,
        input: &[f32],
        output: &mut [f32],
        gating: &mut [f32],
        scratch: &mut Scratch,
    ) -> Result<(), ShapeError> {
        let r = self.row_inputs();
        let n = input.len() / r;
        ShapeError::check("input", n * r, input.len())?;
        self.check_batch(n, output.len(), gating.len(), scratch)?;
        self.forward(input.chunks_exact(r), output, gating, scratch);
        Ok(())
    }

    /// Checks the output and gating lengths and the scratch for `n` characters.
    pub(crate) fn check_batch(
        &self,
        n: usize,
        output: usize,
        gating: usize,
        scratch: &Scratch,
    ) -> Result<(), ShapeError> {
        let c = &self.config;
        ShapeError::check("output", n * c.outputs, output)?;
        ShapeError::check("gating", n * c.experts, gating)?;
        if scratch.config != *c {
            return Err(ShapeError {
                buffer: "scratch (made for another model size)",
                expected: c.inputs,
                found: scratch.config.inputs,
            });
        }
        if n > scratch.capacity {
            return Err(ShapeError { buffer: "scratch (characters)", expected: n, found: scratch.capacity });
        }
        Ok(())
    }

    /// One input row normalised into `xo` (padded; the padding stays zero)
    /// and its blend weights into `alpha`: the gating network's (MANN) or
    /// the phase's Catmull-Rom coefficients (PFNN).
    pub(crate) fn prepare_row<'a>(
        &self,
        xi: impl IntoIterator<Item = &'a f32>,
        xo: &mut [f32],
        alpha: &mut [f32],
        gs: &mut GatingScratch,
    ) {
        let c = &self.config;
        let mut xi = xi.into_iter();
        // The features; a PFNN's phase follows them.
        self.x_norm.normalise(xi.by_ref().take(c.inputs), &mut xo[..c.inputs]);
        match &self.gating {
            Some(g) => g.forward(self.kernel, xo, gs, alpha),
            None => alpha.copy_from_slice(&catmull_rom_weights(xi.next().copied().unwrap_or(0.0))),
        }
    }

    /// Evaluates one character per input row (each of
    /// [`Self::row_inputs`] values, in any memory layout) into row-major
    /// `output` and `gating`, whose sizes
    /// [`Self::check_batch`] has checked.
    pub(crate) fn forward<'a, R, X>(&self, rows: R, output: &mut [f32], gating: &mut [f32], s: &mut Scratch)
    where
        R: Iterator<Item = X>,
        X: IntoIterator<Item = &'a f32>,
    {
        let c = &self.config;
        let n = gating.len() / c.experts;
        let (ip, hp) = (round_up(c.inputs, CHUNK), round_up(c.hidden, CHUNK));
        let x = &mut s.x[..n * ip];
        for ((xi, xo), alpha) in rows.zip(x.chunks_exact_mut(ip)).zip(gating.chunks_exact_mut(c.experts)) {
            self.prepare_row(xi, xo, alpha, &mut s.gating);
        }
        let (h0, h1) = (&mut s.h0[..n * hp], &mut s.h1[..n * hp]);
        self.layers[0].forward(self.kernel, x, n, gating, &mut s.stack, h0, hp, true);
        self.layers[1].forward(self.kernel, h0, n, gating, &mut s.stack, h1, hp, true);
        self.layers[2].forward(self.kernel, h1, n, gating, &mut s.stack, output, c.outputs, false);
        for y in output.chunks_exact_mut(c.outputs) {
            self.y_norm.denormalise(y);
        }
    }
}

/// Evaluates batches of characters on several threads: the batch is cut into
/// one contiguous slice per thread, each with its own [`Scratch`] and
/// evaluated with the model's batch kernel ([`Mann::kernel`]), which streams
/// the weights once per thread. A batch of one character has its layers
/// split between the threads instead (as [`Mann::set_threads`] does). The threads are started once, here; a step
/// allocates nothing.
pub struct CrowdEvaluator {
    pool: StepPool,
    phases: Phases,
    scratches: Vec<Mutex<Scratch>>,
    per_thread: usize,
}

/// Raw base pointer of a buffer split between threads by disjoint ranges.
#[derive(Clone, Copy)]
struct SplitPtr(*mut f32);
// SAFETY: each thread writes only its own range (see `CrowdEvaluator::evaluate`).
unsafe impl Send for SplitPtr {}
// SAFETY: as for `Send`: shared only to hand each thread its disjoint range.
unsafe impl Sync for SplitPtr {}

impl SplitPtr {
    /// A method, so closures capture the whole (Sync) wrapper, not the field.
    fn at(self, offset: usize) -> *mut f32 {
        self.0.wrapping_add(offset)
    }
}

/// Work on one thread's chunk: its first index, its items and their rows.
pub type ChunkTask<'a, T, U> = dyn Fn(usize, &mut [T], &mut [U]) + Sync + 'a;

/// [`SplitPtr`] for any element type that may move between threads.
struct ChunkPtr<T>(*mut T);
impl<T> Clone for ChunkPtr<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for ChunkPtr<T> {}
// SAFETY: each thread touches only its own disjoint range (see `for_each_chunk_with_rows`).
unsafe impl<T: Send> Send for ChunkPtr<T> {}
// SAFETY: as for `Send`: shared only to hand each thread its disjoint range.
unsafe impl<T: Send> Sync for ChunkPtr<T> {}

impl<T> ChunkPtr<T> {
    /// # Safety
    /// `lo + len` must lie within the buffer, and no other thread may use the range.
    unsafe fn slice<'a>(self, lo: usize, len: usize) -> &'a mut [T] {
        // SAFETY: as the caller promises.
        unsafe { std::slice::from_raw_parts_mut(self.0.add(lo), len) }
    }
}

impl CrowdEvaluator {
    /// For up to `capacity` characters on `threads` threads (1: the calling
    /// thread only). Fails only if the operating system refuses a thread.
    pub fn new(model: &Mann, capacity: usize, threads: usize) -> std::io::Result<Self> {
        let pool = StepPool::new(threads.max(1))
            .map_err(|e| std::io::Error::new(e.kind(), format!("cannot start {threads} threads: {e}")))?;
        let threads = pool.threads();
        let per_thread = capacity.max(1).div_ceil(threads);
        let scratches = (0..threads).map(|_| Mutex::new(model.batch_scratch(per_thread))).collect();
        Ok(Self { pool, phases: Phases::new(), scratches, per_thread })
    }

    pub fn threads(&self) -> usize {
        self.scratches.len()
    }

    /// Runs `f(first, chunk)` on the evaluation threads, `items` cut into one
    /// contiguous chunk per thread as [`CrowdEvaluator::evaluate`] cuts the
    /// batch (`first`: the index of the chunk's first item). For the
    /// per-character work before and after an evaluation: it then runs on
    /// both cores, and the threads stay awake between the calls. A panic in
    /// `f` is raised again here after all threads have finished.
    pub fn for_each_chunk<T: Send>(&self, items: &mut [T], f: &(dyn Fn(usize, &mut [T]) + Sync)) {
        let mut none: [(); 0] = [];
        // Zero-sized rows of stride 0 cannot mismatch.
        let _ = self.for_each_chunk_with_rows(items, &mut none, &|first, chunk, _| f(first, chunk));
    }

    /// As [`CrowdEvaluator::for_each_chunk`], handing each chunk its rows of
    /// `rows` too: `rows.len() / items.len()` values per item, the same
    /// for every item (a batch's input rows, say). Fails, running nothing,
    /// if `rows` is not a whole number of rows per item.
    pub fn for_each_chunk_with_rows<T: Send, U: Send>(
        &self,
        items: &mut [T],
        rows: &mut [U],
        f: &ChunkTask<'_, T, U>,
    ) -> Result<(), ShapeError> {
        let n = items.len();
        if n == 0 {
            return ShapeError::check("rows", 0, rows.len());
        }
        let stride = rows.len() / n;
        ShapeError::check("rows", n * stride, rows.len())?;
        let per = n.div_ceil(self.scratches.len()).max(1);
        let (a, b) = (ChunkPtr(items.as_mut_ptr()), ChunkPtr(rows.as_mut_ptr()));
        self.pool.run(&|t| {
            let (lo, hi) = ((t * per).min(n), ((t + 1) * per).min(n));
            if lo == hi {
                return;
            }
            // SAFETY: thread `t` alone touches items lo..hi and their rows,
            // which lie inside both buffers (hi ≤ n), while both stay
            // mutably borrowed by this call.
            let (chunk, chunk_rows) = unsafe { (a.slice(lo, hi - lo), b.slice(lo * stride, (hi - lo) * stride)) };
            f(lo, chunk, chunk_rows);
        });
        Ok(())
    }

    pub fn evaluate(
        &mut self,
        model: &Mann,
        input: &[f32],
        output: &mut [f32],
        gating: &mut [f32],
    ) -> Result<(), ShapeError> {
        let c = model.config();
        let ri = c.row_inputs();
        let n = input.len() / ri;
        ShapeError::check("input", n * ri, input.len())?;
        ShapeError::check("output", n * c.outputs, output.len())?;
        ShapeError::check("gating", n * c.experts, gating.len())?;
        let capacity = self.per_thread * self.scratches.len();
        if n > capacity {
            return Err(ShapeError { buffer: "crowd (characters)", expected: n, found: capacity });
        }
        if n == 1 && self.scratches.len() > 1 {
            // One character: its layers split between the threads.
            let mut s = self.scratches[0].lock().unwrap_or_else(|e| e.into_inner());
            model.check_batch(1, output.len(), gating.len(), &s)?;
            model.forward_split(&|f| self.pool.run(f), &self.phases, input, output, gating, &mut s);
            return Ok(());
        }
        let per = n.div_ceil(self.scratches.len()).max(1);
        let (out, gate) = (SplitPtr(output.as_mut_ptr()), SplitPtr(gating.as_mut_ptr()));
        let first_error: Mutex<Option<ShapeError>> = Mutex::new(None);
        let scratches = &self.scratches;
        self.pool.run(&|t| {
            let (lo, hi) = ((t * per).min(n), ((t + 1) * per).min(n));
            if lo == hi {
                return;
            }
            let m = hi - lo;
            // SAFETY: thread `t` alone touches rows lo..hi of both buffers,
            // which lie inside them (hi ≤ n), while `output`/`gating` stay
            // mutably borrowed by this call.
            let (y, g) = unsafe {
                (
                    std::slice::from_raw_parts_mut(out.at(lo * c.outputs), m * c.outputs),
                    std::slice::from_raw_parts_mut(gate.at(lo * c.experts), m * c.experts),
                )
            };
            let mut s = scratches[t].lock().unwrap_or_else(|e| e.into_inner());
            if let Err(e) = model.evaluate_batch(&input[lo * ri..hi * ri], y, g, &mut s) {
                *first_error.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
            }
        });
        match first_error.into_inner().unwrap_or_else(|e| e.into_inner()) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
