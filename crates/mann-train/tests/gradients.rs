//! Finite-difference check of the hand-derived backward pass, for every
//! parameter group, with dropout masks in place.

use mann_core::{MannConfig, MannParameters};
use mann_train::Rng;
use mann_train::network::{Masks, Workspace, backward, forward, loss};

fn config() -> MannConfig {
    MannConfig {
        inputs: 7,
        outputs: 5,
        hidden: 6,
        experts: 3,
        gating_hidden: 4,
        gating_indices: vec![0, 3, 6],
        kind: mann_core::ModelKind::Mann,
    }
}

fn total_loss(p: &MannParameters, x: &[f32], y: &[f32], rows: usize, masks: &Masks) -> f64 {
    let masks = &masks.view(&p.config, 0..rows);
    let mut ws = Workspace::new(&p.config, rows);
    forward(p, x, rows, masks, &mut ws);
    loss(p, y, rows, rows, &mut ws) as f64
}

/// Compares `analytic`, the gradient of trainable tensor `t`, with central
/// differences of the loss on the batch (inputs, targets, rows, masks) at about
/// a dozen of its elements; returns how many were checked and the largest
/// analytic magnitude among them.
fn check_tensor(
    p: &MannParameters,
    t: usize,
    name: &str,
    analytic: &[f32],
    (x, y, rows, masks): (&[f32], &[f32], usize, &Masks),
) -> (usize, f64) {
    let eps = 1e-2f32;
    let mut checked = 0;
    let mut largest = 0.0f64;
    for i in (0..analytic.len()).step_by((analytic.len() / 12).max(1)) {
        let mut plus = p.clone();
        plus.trainable_mut()[t][i] += eps;
        let mut minus = p.clone();
        minus.trainable_mut()[t][i] -= eps;
        let fd = (total_loss(&plus, x, y, rows, masks) - total_loss(&minus, x, y, rows, masks)) / (2.0 * eps as f64);
        let an = analytic[i] as f64;
        let tol = 2e-2 * fd.abs().max(an.abs()) + 2e-5;
        assert!((fd - an).abs() <= tol, "{name}[{i}]: finite difference {fd:.6e}, analytic {an:.6e}");
        largest = largest.max(an.abs());
        checked += 1;
    }
    (checked, largest)
}

#[test]
fn analytic_gradients_match_finite_differences() {
    let c = config();
    let mut p = MannParameters::random(c.clone(), 17);
    // Larger gating weights so that the softmax is far from uniform and its
    // gradient is exercised.
    for d in &mut p.gating {
        d.weight.iter_mut().for_each(|w| *w *= 2.0);
    }
    let rows = 4;
    let mut rng = Rng::new(5);
    let x: Vec<f32> = (0..rows * c.inputs).map(|_| rng.uniform() * 2.0 - 1.0).collect();
    let y: Vec<f32> = (0..rows * c.outputs).map(|_| rng.uniform() * 2.0 - 1.0).collect();
    let masks = Masks::sample(&c, rows, 0.7, &mut rng);
    assert!(masks.sites.iter().all(|m| m.as_ref().is_some_and(|m| m.contains(&0.0))), "dropout drops something");

    let mut ws = Workspace::new(&c, rows);
    let view = masks.view(&c, 0..rows);
    forward(&p, &x, rows, &view, &mut ws);
    loss(&p, &y, rows, rows, &mut ws);
    let mut grad = MannParameters::zeros(c.clone());
    backward(&p, rows, &view, &mut ws, &mut grad);

    let names = MannParameters::TRAINABLE_NAMES;
    let analytic: Vec<Vec<f32>> = grad.trainable().iter().map(|t| t.to_vec()).collect();
    for (t, name) in names.iter().enumerate() {
        let (checked, largest) = check_tensor(&p, t, name, &analytic[t], (&x, &y, rows, &masks));
        assert!(checked >= 1 && largest > 1e-6, "{name}: gradient is identically zero ({largest})");
    }
}

#[test]
fn pfnn_gradients_match_finite_differences() {
    // The phase rides after the features and picks the Catmull-Rom blend
    // (negative coefficients between control points); no gating network.
    let c = MannConfig::pfnn(7, 5, 6);
    let p = MannParameters::random(c.clone(), 23);
    let rows = 4;
    let mut rng = Rng::new(8);
    let mut x = Vec::new();
    for phase in [0.1f32, 0.3, 0.55, 0.9] {
        x.extend((0..c.inputs).map(|_| rng.uniform() * 2.0 - 1.0));
        x.push(phase);
    }
    let y: Vec<f32> = (0..rows * c.outputs).map(|_| rng.uniform() * 2.0 - 1.0).collect();
    let masks = Masks::sample(&c, rows, 0.7, &mut rng);
    let mut ws = Workspace::new(&c, rows);
    let view = masks.view(&c, 0..rows);
    forward(&p, &x, rows, &view, &mut ws);
    assert!(ws.gating().iter().any(|&a| a < 0.0), "negative coefficients are exercised");
    loss(&p, &y, rows, rows, &mut ws);
    let mut grad = MannParameters::zeros(c.clone());
    backward(&p, rows, &view, &mut ws, &mut grad);
    for (t, name) in MannParameters::TRAINABLE_NAMES.iter().enumerate() {
        let analytic = grad.trainable()[t].to_vec();
        if name.starts_with("gating") {
            assert!(analytic.is_empty(), "{name}: a PFNN has no gating network");
            continue;
        }
        let (_, largest) = check_tensor(&p, t, name, &analytic, (&x, &y, rows, &masks));
        assert!(largest > 1e-6, "{name}: gradient is identically zero ({largest})");
    }
}
