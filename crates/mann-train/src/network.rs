//! Forward and backward passes of MANN for a batch, derived by hand.
//!
//! Notation per layer: `in` (B × n_in) the layer input after dropout, the K
//! experts stacked as `W` ((K·out) × n_in), `z = in·Wᵀ` (B × K·out) the
//! per-expert outputs, `s[n] = Σₖ α[n,k]·(z[n,k] + b[k])` the blend, and
//! `h = elu(s)` for the hidden layers. Backward, for `dS = ∂L/∂s`:
//! `∂L/∂α[n,k] = dS[n]·(z[n,k] + b[k])`, `dZ[n,k] = α[n,k]·dS[n]`,
//! `∂L/∂W = dZᵀ·in`, `∂L/∂b = Σₙ dZ`, `∂L/∂in = dZ·W`. The gating network is
//! the same with K = 1 and a softmax at the end:
//! `∂L/∂logit[n,k] = α[n,k]·(∂L/∂α[n,k] − Σⱼ α[n,j]·∂L/∂α[n,j])`.
//!
//! A PFNN has no gating network: `α` are the Catmull-Rom coefficients of the
//! phase that each input row carries after its features
//! ([`MannConfig::row_inputs`]), a constant of the batch, so the backward
//! pass stops at the experts.

use mann_core::{MannConfig, MannParameters, ModelKind, catmull_rom_weights};

use crate::gemm::{M, gemm};
use crate::kernels;

fn elu(v: f32) -> f32 {
    if v > 0.0 { v } else { v.exp_m1() }
}

/// d elu(s) / ds.
fn elu_grad(s: f32) -> f32 {
    if s > 0.0 { 1.0 } else { s.exp() }
}

/// The six places dropout applies: the inputs and both hidden layers of the
/// gating network and of the motion prediction network.
pub const DROPOUT_SITES: usize = 6;

/// Dropout masks for one batch: 0 or 1/keep per unit, per site. `None`
/// entries (evaluation) keep every unit.
#[derive(Debug, Clone, Default)]
pub struct Masks {
    pub sites: [Option<Vec<f32>>; DROPOUT_SITES],
}

impl Masks {
    /// Site widths for a configuration, in the order of [`Masks::sites`].
    pub fn widths(c: &MannConfig) -> [usize; DROPOUT_SITES] {
        [c.gating_inputs(), c.gating_hidden, c.gating_hidden, c.inputs, c.hidden, c.hidden]
    }

    /// Fresh masks keeping each unit with probability `keep`.
    pub fn sample(c: &MannConfig, batch: usize, keep: f32, rng: &mut crate::Rng) -> Self {
        let mut m = Self::default();
        if keep >= 1.0 {
            return m;
        }
        for (site, width) in m.sites.iter_mut().zip(Self::widths(c)) {
            *site = Some((0..batch * width).map(|_| if rng.uniform() < keep { 1.0 / keep } else { 0.0 }).collect());
        }
        m
    }
}

impl Masks {
    /// The masks of rows `rows` of the batch (all of them for `0..batch`).
    pub fn view(&self, c: &MannConfig, rows: std::ops::Range<usize>) -> MaskView<'_> {
        let widths = Self::widths(c);
        let mut sites = [None; DROPOUT_SITES];
        for ((out, site), w) in sites.iter_mut().zip(&self.sites).zip(widths) {
            *out = site.as_ref().map(|m| &m[rows.start * w..rows.end * w]);
        }
        MaskView { sites }
    }
}

/// Borrowed masks for some rows of a batch.
#[derive(Debug, Clone, Copy, Default)]
pub struct MaskView<'a> {
    pub sites: [Option<&'a [f32]>; DROPOUT_SITES],
}

fn apply_mask(v: &mut [f32], mask: Option<&[f32]>) {
    if let Some(m) = mask {
        v.iter_mut().zip(m).for_each(|(x, m)| *x *= m);
    }
}

/// Activations of a forward pass over a batch, kept for the backward pass.
#[derive(Debug, Clone)]
pub struct Workspace {
    batch: usize,
    g_in: Vec<f32>,
    g_a: [Vec<f32>; 2],
    g_h: [Vec<f32>; 2],
    pub(crate) alpha: Vec<f32>,
    x_in: Vec<f32>,
    z: [Vec<f32>; 3],
    s: [Vec<f32>; 3],
    h: [Vec<f32>; 2],
    // Backward buffers.
    d_s: Vec<f32>,
    /// Per expert layer: kept for a weight update after the backward pass.
    d_z: [Vec<f32>; 3],
    d_in: Vec<f32>,
    d_alpha: Vec<f32>,
    d_g: Vec<f32>,
    d_g_in: Vec<f32>,
}

impl Workspace {
    pub fn new(c: &MannConfig, batch: usize) -> Self {
        let (i, h, o, k, gh, g) = (c.inputs, c.hidden, c.outputs, c.experts, c.gating_hidden, c.gating_inputs());
        let b = batch;
        let widest = h.max(o);
        Self {
            batch,
            g_in: vec![0.0; b * g],
            g_a: [vec![0.0; b * gh], vec![0.0; b * gh]],
            g_h: [vec![0.0; b * gh], vec![0.0; b * gh]],
            alpha: vec![0.0; b * k],
            x_in: vec![0.0; b * i],
            z: [vec![0.0; b * k * h], vec![0.0; b * k * h], vec![0.0; b * k * o]],
            s: [vec![0.0; b * h], vec![0.0; b * h], vec![0.0; b * o]],
            h: [vec![0.0; b * h], vec![0.0; b * h]],
            d_s: vec![0.0; b * widest],
            d_z: [vec![0.0; b * k * h], vec![0.0; b * k * h], vec![0.0; b * k * o]],
            d_in: vec![0.0; b * i.max(h)],
            d_alpha: vec![0.0; b * k],
            d_g: vec![0.0; b * gh.max(k)],
            d_g_in: vec![0.0; b * gh],
        }
    }

    /// The batch's predictions (normalised outputs), B × O.
    pub fn prediction(&self) -> &[f32] {
        &self.s[2]
    }
    /// The batch's gating weights, B × K.
    pub fn gating(&self) -> &[f32] {
        &self.alpha
    }

    /// Expert layer `l`'s output gradient `dZ` (rows × K·out) and its input
    /// after dropout (rows × in), from the last [`backward`].
    pub(crate) fn expert_share(&self, c: &MannConfig, l: usize, rows: usize) -> crate::kernels::Share<'_> {
        let (n_in, out) = [(c.inputs, c.hidden), (c.hidden, c.hidden), (c.hidden, c.outputs)][l];
        let x = if l == 0 { &self.x_in[..rows * n_in] } else { &self.h[l - 1][..rows * n_in] };
        crate::kernels::Share { dz: &self.d_z[l][..rows * c.experts * out], x, n: rows }
    }
}

/// `out = in·Wᵀ + b` over `n` rows.
fn dense_forward(w: &[f32], b: &[f32], n_in: usize, n_out: usize, input: &[f32], rows: usize, out: &mut [f32]) {
    let out = &mut out[..rows * n_out];
    for r in out.chunks_exact_mut(n_out) {
        r.copy_from_slice(b);
    }
    gemm(M::new(input, rows, n_in), M::new(w, n_out, n_in).t(), 1.0, out);
}

/// Forward pass over `rows ≤ batch` normalised inputs (rows ×
/// [`MannConfig::row_inputs`]: for a PFNN each row ends with its raw phase).
pub fn forward(p: &MannParameters, x: &[f32], rows: usize, masks: &MaskView<'_>, ws: &mut Workspace) {
    let c = &p.config;
    let ri = c.row_inputs();
    assert!(rows <= ws.batch && x.len() == rows * ri);
    let k = c.experts;
    if c.kind == ModelKind::Pfnn {
        for (a, xr) in ws.alpha[..rows * k].chunks_exact_mut(k).zip(x.chunks_exact(ri)) {
            a.copy_from_slice(&catmull_rom_weights(xr[c.inputs]));
        }
    } else {
        gating_forward(p, x, rows, masks, ws);
    }
    // Motion prediction network.
    for (dst, src) in ws.x_in[..rows * c.inputs].chunks_exact_mut(c.inputs).zip(x.chunks_exact(ri)) {
        dst.copy_from_slice(&src[..c.inputs]);
    }
    expert_forward(p, rows, masks, ws);
}

/// The gating network of a MANN: softmax blend weights into `ws.alpha`.
fn gating_forward(p: &MannParameters, x: &[f32], rows: usize, masks: &MaskView<'_>, ws: &mut Workspace) {
    let c = &p.config;
    let (g, gh, k) = (c.gating_inputs(), c.gating_hidden, c.experts);
    for (r, xr) in x.chunks_exact(c.inputs).enumerate() {
        for (j, &ix) in c.gating_indices.iter().enumerate() {
            ws.g_in[r * g + j] = xr[ix];
        }
    }
    apply_mask(&mut ws.g_in[..rows * g], masks.sites[0]);
    let mut input: &[f32] = &ws.g_in[..rows * g];
    let mut n_in = g;
    for l in 0..2 {
        let d = &p.gating[l];
        dense_forward(&d.weight, &d.bias, n_in, gh, input, rows, &mut ws.g_a[l]);
        let (a, h) = (&ws.g_a[l][..rows * gh], &mut ws.g_h[l][..rows * gh]);
        h.iter_mut().zip(a).for_each(|(h, &a)| *h = elu(a));
        apply_mask(h, masks.sites[1 + l]);
        input = &ws.g_h[l][..rows * gh];
        n_in = gh;
    }
    let d = &p.gating[2];
    dense_forward(&d.weight, &d.bias, gh, k, &ws.g_h[1][..rows * gh], rows, &mut ws.alpha);
    for a in ws.alpha[..rows * k].chunks_exact_mut(k) {
        let max = a.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut sum = 0.0;
        a.iter_mut().for_each(|v| {
            *v = (*v - max).exp();
            sum += *v;
        });
        a.iter_mut().for_each(|v| *v /= sum);
    }
}

/// The three expert layers from `ws.x_in` (the features) and `ws.alpha`.
fn expert_forward(p: &MannParameters, rows: usize, masks: &MaskView<'_>, ws: &mut Workspace) {
    let c = &p.config;
    let k = c.experts;
    apply_mask(&mut ws.x_in[..rows * c.inputs], masks.sites[3]);
    for l in 0..3 {
        let e = &p.experts[l];
        let (n_in, out) = (e.inputs, e.outputs);
        let input: &[f32] = if l == 0 { &ws.x_in[..rows * n_in] } else { &ws.h[l - 1][..rows * n_in] };
        let z = &mut ws.z[l][..rows * k * out];
        kernels::forward(&e.weight, k * out, n_in, input, rows, z);
        let s = &mut ws.s[l][..rows * out];
        for r in 0..rows {
            let sr = &mut s[r * out..(r + 1) * out];
            sr.fill(0.0);
            for j in 0..k {
                let a = ws.alpha[r * k + j];
                let zj = &z[(r * k + j) * out..(r * k + j + 1) * out];
                let bj = &e.bias[j * out..(j + 1) * out];
                for ((s, &z), &b) in sr.iter_mut().zip(zj).zip(bj) {
                    *s += a * (z + b);
                }
            }
        }
        if l < 2 {
            let h = &mut ws.h[l][..rows * out];
            h.iter_mut().zip(&*s).for_each(|(h, &s)| *h = elu(s));
            apply_mask(h, masks.sites[4 + l]);
        }
    }
}

/// Mean squared error of the last forward pass against normalised targets
/// (rows × O), and its gradient into the workspace. `batch_rows` is the size
/// of the whole batch when these rows are one thread's share of it, so that
/// the shares' gradients add up to the batch mean's.
pub fn loss(p: &MannParameters, y: &[f32], rows: usize, batch_rows: usize, ws: &mut Workspace) -> f32 {
    weighted_loss(p, y, &[], rows, batch_rows, ws)
}

/// [`loss`] with a weight per output dimension, `mean(w·(ŷ − y)²)`
/// (`weights` empty: all 1, the plain mean squared error; dimensions past
/// its end weigh 1).
pub fn weighted_loss(
    p: &MannParameters,
    y: &[f32],
    weights: &[f32],
    rows: usize,
    batch_rows: usize,
    ws: &mut Workspace,
) -> f32 {
    let o = p.config.outputs;
    let pred = &ws.s[2][..rows * o];
    let scale = 2.0 / (batch_rows * o) as f32;
    let mut sum = 0.0f64;
    for (i, ((d, &p), &t)) in ws.d_s[..rows * o].iter_mut().zip(pred).zip(y).enumerate() {
        let e = p - t;
        // Outputs beyond the weights (a PFNN's phase increment) weigh 1.
        let w = weights.get(i % o).copied().unwrap_or(1.0);
        sum += (w * e * e) as f64;
        *d = scale * w * e;
    }
    (sum / (rows * o) as f64) as f32
}

/// Mean squared error only (no gradient), for validation.
pub fn mse(p: &MannParameters, y: &[f32], rows: usize, ws: &Workspace) -> f64 {
    let o = p.config.outputs;
    ws.s[2][..rows * o].iter().zip(y).map(|(&p, &t)| ((p - t) as f64).powi(2)).sum::<f64>()
}

/// Backward pass after [`forward`] and [`loss`]: writes the gradient of every
/// trainable tensor into `grad` (overwriting it).
pub fn backward(p: &MannParameters, rows: usize, masks: &MaskView<'_>, ws: &mut Workspace, grad: &mut MannParameters) {
    backward_impl(p, rows, masks, ws, grad, true);
}

/// [`backward`], optionally leaving the expert weights' gradients unwritten
/// (the trainer's fused update computes them from the workspace instead).
pub(crate) fn backward_impl(
    p: &MannParameters,
    rows: usize,
    masks: &MaskView<'_>,
    ws: &mut Workspace,
    grad: &mut MannParameters,
    expert_weights: bool,
) {
    let c = &p.config;
    let (k, g, gh) = (c.experts, c.gating_inputs(), c.gating_hidden);
    ws.d_alpha[..rows * k].fill(0.0);
    for l in (0..3).rev() {
        let e = &p.experts[l];
        let (n_in, out) = (e.inputs, e.outputs);
        let ko = k * out;
        let z = &ws.z[l][..rows * ko];
        let d_s = &ws.d_s[..rows * out];
        let d_z = &mut ws.d_z[l][..rows * ko];
        for r in 0..rows {
            let ds = &d_s[r * out..(r + 1) * out];
            for j in 0..k {
                let zj = &z[(r * k + j) * out..(r * k + j + 1) * out];
                let bj = &e.bias[j * out..(j + 1) * out];
                let mut da = 0.0;
                for ((&d, &z), &b) in ds.iter().zip(zj).zip(bj) {
                    da += d * (z + b);
                }
                ws.d_alpha[r * k + j] += da;
                let a = ws.alpha[r * k + j];
                for (dz, &d) in d_z[(r * k + j) * out..(r * k + j + 1) * out].iter_mut().zip(ds) {
                    *dz = a * d;
                }
            }
        }
        let input: &[f32] = if l == 0 { &ws.x_in[..rows * n_in] } else { &ws.h[l - 1][..rows * n_in] };
        let ge = &mut grad.experts[l];
        if expert_weights {
            kernels::weight_grad(d_z, ko, input, n_in, rows, &mut ge.weight);
        }
        ge.bias.fill(0.0);
        for dzr in d_z.chunks_exact(ko) {
            ge.bias.iter_mut().zip(dzr).for_each(|(b, &d)| *b += d);
        }
        if l > 0 {
            let d_in = &mut ws.d_in[..rows * n_in];
            kernels::backward_input(&e.weight, ko, n_in, d_z, rows, d_in);
            if let Some(m) = masks.sites[4 + l - 1] {
                d_in.iter_mut().zip(m).for_each(|(d, m)| *d *= m);
            }
            let s_prev = &ws.s[l - 1][..rows * n_in];
            for ((ds, &di), &s) in ws.d_s[..rows * n_in].iter_mut().zip(&*d_in).zip(s_prev) {
                *ds = di * elu_grad(s);
            }
        }
    }
    if c.kind == ModelKind::Pfnn {
        // The phase's coefficients are inputs, not parameters.
        return;
    }
    // Softmax backward into the gating logits.
    let d_logit = &mut ws.d_g[..rows * k];
    for r in 0..rows {
        let (a, da) = (&ws.alpha[r * k..(r + 1) * k], &ws.d_alpha[r * k..(r + 1) * k]);
        let dot: f32 = a.iter().zip(da).map(|(a, d)| a * d).sum();
        for j in 0..k {
            d_logit[r * k + j] = a[j] * (da[j] - dot);
        }
    }
    // Dense layers 2, 1, 0 of the gating network.
    let mut d_out_len = k;
    for l in (0..3).rev() {
        let d = &p.gating[l];
        let (n_in, n_out) = (d.inputs, d.outputs);
        debug_assert_eq!(n_out, d_out_len);
        let input: &[f32] = if l == 0 { &ws.g_in[..rows * g] } else { &ws.g_h[l - 1][..rows * gh] };
        let d_out = &ws.d_g[..rows * n_out];
        let gg = &mut grad.gating[l];
        gemm(M::new(d_out, rows, n_out).t(), M::new(input, rows, n_in), 0.0, &mut gg.weight);
        gg.bias.fill(0.0);
        for dr in d_out.chunks_exact(n_out) {
            gg.bias.iter_mut().zip(dr).for_each(|(b, &d)| *b += d);
        }
        if l > 0 {
            let d_in = &mut ws.d_g_in[..rows * n_in];
            gemm(M::new(d_out, rows, n_out), M::new(&d.weight, n_out, n_in), 0.0, d_in);
            if let Some(m) = masks.sites[l] {
                d_in.iter_mut().zip(m).for_each(|(v, m)| *v *= m);
            }
            let a = &ws.g_a[l - 1][..rows * n_in];
            for ((dg, &di), &a) in ws.d_g[..rows * n_in].iter_mut().zip(&*d_in).zip(a) {
                *dg = di * elu_grad(a);
            }
            d_out_len = n_in;
        }
    }
}
