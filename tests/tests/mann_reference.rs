//! The AI4Animation reference folder (random weights in the original
//! trainer's layout) with the outputs an independent float64 numpy
//! implementation computed for 16 input cases.

use mann_core::io::load_ai4animation;
use mann_core::{CrowdEvaluator, Mann, Precision};

fn read_f32(path: &std::path::Path) -> Vec<f32> {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

/// Relative error with a floor of 1 on the magnitude, so that outputs near
/// zero are compared absolutely (1e-4 of the typical output scale).
fn worst_relative(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs() / y.abs().max(1.0)).fold(0.0, f32::max)
}

#[test]
fn ai4animation_reference_outputs_match() {
    let Some(shared) = test_support::shared_data("ai4animation_reference_outputs_match") else { return };
    let dir = shared.join("mann-reference/ai4animation-k4-h64");
    let p = load_ai4animation(&dir, None).unwrap();
    let c = p.config.clone();
    assert_eq!((c.experts, c.hidden, c.inputs, c.outputs, c.gating_inputs()), (4, 64, 480, 363, 19));
    let x = read_f32(&dir.join("cases_input.bin"));
    let want_y = read_f32(&dir.join("cases_output.bin"));
    let want_g = read_f32(&dir.join("cases_gating.bin"));
    let n = x.len() / c.inputs;
    assert_eq!(n, 16);

    let net = Mann::new(&p, Precision::F32).unwrap();
    // One character at a time (the per-frame path).
    let (mut y, mut g) = (vec![0.0; n * c.outputs], vec![0.0; n * c.experts]);
    let mut s = net.scratch();
    for i in 0..n {
        net.evaluate(
            &x[i * c.inputs..(i + 1) * c.inputs],
            &mut y[i * c.outputs..(i + 1) * c.outputs],
            &mut g[i * c.experts..(i + 1) * c.experts],
            &mut s,
        )
        .unwrap();
    }
    assert!(worst_relative(&y, &want_y) < 1e-4, "outputs: {}", worst_relative(&y, &want_y));
    assert!(worst_relative(&g, &want_g) < 1e-4, "gating: {}", worst_relative(&g, &want_g));

    // All 16 as a crowd on two threads.
    let mut crowd = CrowdEvaluator::new(&net, n, 2).unwrap();
    let (mut yc, mut gc) = (vec![0.0; n * c.outputs], vec![0.0; n * c.experts]);
    crowd.evaluate(&net, &x, &mut yc, &mut gc).unwrap();
    assert!(worst_relative(&yc, &want_y) < 1e-4);
    assert!(worst_relative(&gc, &want_g) < 1e-4);

    // Half-precision storage: measured, and bounded well below the outputs' spread.
    let half = Mann::new(&p, Precision::F16).unwrap();
    let mut yh = vec![0.0; n * c.outputs];
    half.evaluate_batch(&x, &mut yh, &mut gc, &mut half.batch_scratch(n)).unwrap();
    let err = worst_relative(&yh, &want_y);
    eprintln!("f16 weights: worst relative output error {err:.2e}");
    assert!(err > 0.0 && err < 1e-2, "f16 error {err}");
}
