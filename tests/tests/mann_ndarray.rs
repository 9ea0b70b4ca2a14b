//! `Mann::evaluate_array` (feature `ndarray`, enabled by this crate) agrees
//! with evaluating each row on its own, and refuses arrays that do not fit.

use mann_core::{ArrayError, Mann, MannConfig, MannParameters, Precision};
use ndarray::{Array2, s};

fn model() -> Mann {
    Mann::new(&MannParameters::random(MannConfig::paper_io(4, 40), 11), Precision::F32).unwrap()
}

/// Deterministic inputs of the order of a real feature vector.
fn inputs(rows: usize, cols: usize) -> Array2<f32> {
    Array2::from_shape_fn((rows, cols), |(r, c)| ((r * 31 + c * 7) % 23) as f32 / 11.0 - 1.0)
}

#[test]
fn batches_match_per_row_evaluation() {
    let net = model();
    let c = net.config().clone();
    let n = 5;
    // A column range of a wider matrix: rows are not contiguous in memory.
    let wide = inputs(n, c.inputs + 9);
    let x = wide.slice(s![.., 4..4 + c.inputs]);
    assert!(x.as_slice().is_none(), "the test input should not be contiguous");
    let (mut y, mut g) = (Array2::<f32>::zeros((n, c.outputs)), Array2::<f32>::zeros((n, c.experts)));
    net.evaluate_array(x, y.view_mut(), g.view_mut(), &mut net.batch_scratch(n)).unwrap();

    let mut scratch = net.scratch();
    let (mut yr, mut gr) = (vec![0.0; c.outputs], vec![0.0; c.experts]);
    for r in 0..n {
        let row: Vec<f32> = x.row(r).to_vec();
        net.evaluate(&row, &mut yr, &mut gr, &mut scratch).unwrap();
        assert_eq!(y.row(r).to_vec(), yr, "output row {r}");
        assert_eq!(g.row(r).to_vec(), gr, "gating row {r}");
    }
    // Rows differ, so a mix-up of rows would have been seen.
    assert_ne!(y.row(0), y.row(1));
}

#[test]
fn arrays_that_do_not_fit_are_refused() {
    let net = model();
    let c = net.config().clone();
    let x = inputs(3, c.inputs);
    let mut s3 = net.batch_scratch(3);
    let (mut y, mut g) = (Array2::<f32>::zeros((3, c.outputs)), Array2::<f32>::zeros((3, c.experts)));

    let e = net.evaluate_array(x.slice(s![.., 1..]), y.view_mut(), g.view_mut(), &mut s3).unwrap_err();
    assert_eq!(e, ArrayError::Shape { array: "input", expected: [3, c.inputs], found: [3, c.inputs - 1] });
    let e = net.evaluate_array(x.view(), y.slice_mut(s![..2, ..]), g.view_mut(), &mut s3).unwrap_err();
    assert_eq!(e, ArrayError::Shape { array: "output", expected: [3, c.outputs], found: [2, c.outputs] });
    let e = net.evaluate_array(x.view(), y.view_mut(), g.slice_mut(s![.., ..2]), &mut s3).unwrap_err();
    assert_eq!(e, ArrayError::Shape { array: "gating", expected: [3, c.experts], found: [3, 2] });

    // A transposed output has the right shape but cannot be written in place.
    let mut yt = Array2::<f32>::zeros((c.outputs, 3));
    let e = net.evaluate_array(x.view(), yt.view_mut().reversed_axes(), g.view_mut(), &mut s3).unwrap_err();
    assert_eq!(e, ArrayError::Layout { array: "output" });

    // Three characters do not fit a one-character scratch.
    let e = net.evaluate_array(x.view(), y.view_mut(), g.view_mut(), &mut net.scratch()).unwrap_err();
    assert!(matches!(e, ArrayError::Scratch(_)), "{e}");
    assert!(y.iter().all(|&v| v == 0.0), "nothing is written when the call is refused");
}
