// The reference is written index by index, like the equations it checks against.
#![allow(clippy::needless_range_loop)]
//! Shared by the integration tests: a float64 implementation of MANN in the
//! other exact formulation (blend the expert weights first, then one dense
//! network), straight from the paper's equations.

#![allow(dead_code)]

use mann_core::MannParameters;

fn elu(v: f64) -> f64 {
    if v > 0.0 { v } else { v.exp() - 1.0 }
}

fn dense(w: &[f32], b: &[f32], rows: usize, cols: usize, x: &[f64]) -> Vec<f64> {
    (0..rows).map(|r| b[r] as f64 + (0..cols).map(|k| w[r * cols + k] as f64 * x[k]).sum::<f64>()).collect()
}

/// Returns (output, gating weights) for one input row.
pub fn reference(p: &MannParameters, input: &[f32]) -> (Vec<f64>, Vec<f64>) {
    let c = &p.config;
    let std = |s: f32| if s == 0.0 { 1.0 } else { s as f64 };
    let x: Vec<f64> =
        input.iter().zip(&p.x_mean).zip(&p.x_std).map(|((&x, &m), &s)| (x as f64 - m as f64) / std(s)).collect();
    let mut g: Vec<f64> = c.gating_indices.iter().map(|&i| x[i]).collect();
    for (l, d) in p.gating.iter().enumerate() {
        g = dense(&d.weight, &d.bias, d.outputs, d.inputs, &g);
        if l < 2 {
            g.iter_mut().for_each(|v| *v = elu(*v));
        }
    }
    let max = g.iter().copied().fold(f64::MIN, f64::max);
    let sum: f64 = g.iter().map(|v| (v - max).exp()).sum();
    let alpha: Vec<f64> = g.iter().map(|v| (v - max).exp() / sum).collect();
    let mut h = x;
    for (l, e) in p.experts.iter().enumerate() {
        let (wn, bn) = (e.inputs * e.outputs, e.outputs);
        let mut w = vec![0.0f32; wn];
        let mut b = vec![0.0f32; bn];
        for k in 0..e.experts {
            for i in 0..wn {
                w[i] += (alpha[k] * e.weight[k * wn + i] as f64) as f32;
            }
            for i in 0..bn {
                b[i] += (alpha[k] * e.bias[k * bn + i] as f64) as f32;
            }
        }
        h = dense(&w, &b, e.outputs, e.inputs, &h);
        if l < 2 {
            h.iter_mut().for_each(|v| *v = elu(*v));
        }
    }
    let y = h.iter().zip(&p.y_mean).zip(&p.y_std).map(|((&v, &m), &s)| v * std(s) + m as f64).collect();
    (y, alpha)
}

/// Deterministic pseudo-random input rows around the normalisation means.
pub fn inputs(p: &MannParameters, rows: usize, seed: u32) -> Vec<f32> {
    let i = p.config.inputs;
    (0..rows * i)
        .map(|n| {
            let u = (((n as u32).wrapping_mul(2_654_435_761).wrapping_add(seed.wrapping_mul(40_503))) >> 8) as f32
                / (1u32 << 24) as f32;
            p.x_mean[n % i] + p.x_std[n % i] * (u * 4.0 - 2.0)
        })
        .collect()
}
