//! The PFNN: exact against an independent numpy reference on every kernel,
//! its model file, and the errors for the wrong kind of model.

use std::path::Path;

use mann_core::io::{LoadOptions, load_model, load_model_with, load_safetensors, save_safetensors};
use mann_core::{
    CrowdEvaluator, Kernel, Mann, MannConfig, MannParameters, ModelError, ModelKind, Precision, catmull_rom_weights,
};
use serde_json::Value;

/// `tests/fixtures/pfnn_reference.json`, made by `pfnn_reference.py`.
struct Fixture {
    params: MannParameters,
    rows: Vec<f32>,
    outputs: Vec<f64>,
    coefficients: Vec<f64>,
}

fn fixture() -> Fixture {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pfnn_reference.json");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let size = |k: &str| v["config"][k].as_u64().unwrap() as usize;
    let mut p = MannParameters::zeros(MannConfig::pfnn(size("inputs"), size("outputs"), size("hidden")));
    assert_eq!(size("control_points"), p.config.experts);
    let floats = |v: &Value| -> Vec<f64> { v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect() };
    let f32s = |v: &Value| -> Vec<f32> { floats(v).into_iter().map(|x| x as f32).collect() };
    let t = &v["params"];
    (p.x_mean, p.x_std, p.y_mean, p.y_std) =
        (f32s(&t["x_mean"]), f32s(&t["x_std"]), f32s(&t["y_mean"]), f32s(&t["y_std"]));
    for (l, e) in p.experts.iter_mut().enumerate() {
        e.weight = f32s(&t[format!("experts.{l}.weight")]);
        e.bias = f32s(&t[format!("experts.{l}.bias")]);
    }
    p.validate().unwrap();
    let flat = |key: &str| -> Vec<f64> { v[key].as_array().unwrap().iter().flat_map(floats).collect() };
    let rows: Vec<f32> = flat("rows").into_iter().map(|x| x as f32).collect();
    assert_eq!(rows.len() % p.config.row_inputs(), 0);
    assert_eq!(v["inputs_per_row"].as_u64(), Some(p.config.row_inputs() as u64));
    Fixture { params: p, rows, outputs: flat("expected_outputs"), coefficients: flat("expected_coefficients") }
}

fn assert_close(a: &[f32], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (&x, &y)) in a.iter().zip(b).enumerate() {
        assert!((x as f64 - y).abs() <= tol * (1.0 + y.abs()), "{what}[{i}]: {x} vs {y}");
    }
}

#[test]
fn pfnn_matches_the_numpy_reference_on_every_kernel() {
    let f = fixture();
    let here: Vec<Kernel> = Kernel::ALL.into_iter().filter(|k| k.is_available()).collect();
    if mann_core::cpu::kernel_from_env() == Ok(None) {
        let cpu: Vec<Kernel> = mann_core::cpu::Features::detect().kernels().collect();
        assert_eq!(here, cpu, "every kernel this CPU has must be tested");
    }
    let mut net = Mann::new(&f.params, Precision::F32).unwrap();
    assert_eq!(net.kind(), ModelKind::Pfnn);
    let (ri, o, k) = (net.row_inputs(), net.config().outputs, net.config().experts);
    assert_eq!((ri, k), (f.params.config.inputs + 1, 4));
    let n = f.rows.len() / ri;
    // The reference's coefficients include negative ones: the blend must keep their sign.
    assert!(f.coefficients.iter().any(|&c| c < -0.01), "the fixture exercises negative coefficients");
    for kernel in here {
        net.set_kernel(kernel).unwrap();
        // One character at a time.
        let mut s = net.scratch();
        let (mut y, mut g) = (vec![0.0; n * o], vec![0.0; n * k]);
        for r in 0..n {
            let (yr, gr) = (&mut y[r * o..(r + 1) * o], &mut g[r * k..(r + 1) * k]);
            net.evaluate(&f.rows[r * ri..(r + 1) * ri], yr, gr, &mut s).unwrap();
        }
        assert_close(&y, &f.outputs, 2e-5, &format!("{kernel} one at a time, outputs"));
        assert_close(&g, &f.coefficients, 1e-6, &format!("{kernel} coefficients"));
        // The whole batch in one call (several register blocks of the batch kernels), and a crowd.
        let (mut yb, mut gb) = (vec![0.0; n * o], vec![0.0; n * k]);
        net.evaluate_batch(&f.rows, &mut yb, &mut gb, &mut net.batch_scratch(n)).unwrap();
        assert_close(&yb, &f.outputs, 2e-5, &format!("{kernel} batch, outputs"));
        let mut crowd = CrowdEvaluator::new(&net, n, 2).unwrap();
        crowd.evaluate(&net, &f.rows, &mut yb, &mut gb).unwrap();
        assert_close(&yb, &f.outputs, 2e-5, &format!("{kernel} crowd, outputs"));
        assert_close(&gb, &f.coefficients, 1e-6, &format!("{kernel} crowd, coefficients"));
    }
}

#[test]
fn catmull_rom_weights_interpolate_the_control_points_cyclically() {
    // On a control point the blend is that point alone.
    for (i, p) in [0.0, 0.25, 0.5, 0.75, 1.0, -0.25].into_iter().enumerate() {
        let w = catmull_rom_weights(p);
        let want = [0, 1, 2, 3, 0, 3][i];
        for (k, &v) in w.iter().enumerate() {
            assert!((v - if k == want { 1.0 } else { 0.0 }).abs() < 1e-6, "phase {p}: {w:?}");
        }
    }
    // Halfway between points 1 and 2: -1/16, 9/16, 9/16, -1/16.
    let w = catmull_rom_weights(0.375);
    let want = [-0.0625, 0.5625, 0.5625, -0.0625];
    assert!(w.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6), "{w:?}");
    // Always a partition of unity, continuous across the wrap.
    for i in 0..1000 {
        let w = catmull_rom_weights(i as f32 / 1000.0);
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    }
    let (a, b) = (catmull_rom_weights(0.99999), catmull_rom_weights(0.0));
    assert!(a.iter().zip(b).all(|(a, b)| (a - b).abs() < 1e-3), "{a:?} vs {b:?}");
    assert!(catmull_rom_weights(f32::NAN).iter().all(|v| v.is_nan()), "no panic, no made-up blend");
}

#[test]
#[cfg_attr(target_family = "wasm", ignore = "temporary files: WASI has no temporary directory")]
fn a_pfnn_file_round_trips_and_records_its_kind() {
    let mut p = MannParameters::random(MannConfig::paper_pfnn(16), 5);
    p.info.schema = "mann-2018".into();
    let dir = tempfile::tempdir().unwrap();
    for precision in [Precision::F32, Precision::F16] {
        let path = dir.path().join(format!("pfnn-{precision}.safetensors"));
        save_safetensors(&p, &path, precision).unwrap();
        let back = load_model(&path).unwrap();
        assert_eq!(back.config, p.config);
        assert_eq!(back.config.kind, ModelKind::Pfnn);
        assert!(back.gating.iter().all(|d| d.weight.is_empty() && d.bias.is_empty()));
        if precision == Precision::F32 {
            assert_eq!(back, p);
        }
        // The header says `model: pfnn` and holds no gating tensor or gating metadata.
        let bytes = std::fs::read(&path).unwrap();
        let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header = std::str::from_utf8(&bytes[8..8 + header_len]).unwrap();
        assert!(header.contains(r#""model":"pfnn""#), "{header}");
        assert!(!header.contains("gating"), "{header}");
        let net = Mann::new(&back, precision).unwrap();
        assert_eq!((net.row_inputs(), net.config().outputs), (481, 364));
    }
    // A MANN file says `model: mann`.
    let m = MannParameters::random(MannConfig::paper_io(2, 8), 1);
    let path = dir.path().join("mann.safetensors");
    save_safetensors(&m, &path, Precision::F32).unwrap();
    assert_eq!(load_safetensors(&path).unwrap().config.kind, ModelKind::Mann);
}

/// Rewrites one metadata entry (or removes it, `None`) of a model file.
fn edit_metadata(path: &Path, key: &str, value: Option<&str>) {
    let bytes = std::fs::read(path).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut header: Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let meta = header["__metadata__"].as_object_mut().unwrap();
    match value {
        Some(v) => meta.insert(key.into(), v.into()),
        None => meta.remove(key),
    };
    let text = serde_json::to_vec(&header).unwrap();
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend(text);
    out.extend(&bytes[8 + n..]);
    std::fs::write(path, out).unwrap();
}

#[test]
#[cfg_attr(target_family = "wasm", ignore = "temporary files: WASI has no temporary directory")]
fn the_wrong_kind_of_model_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let pfnn = dir.path().join("pfnn.safetensors");
    save_safetensors(&MannParameters::random(MannConfig::paper_pfnn(8), 2), &pfnn, Precision::F32).unwrap();
    let p = load_model(&pfnn).unwrap();
    let e = p.expect_kind(ModelKind::Mann, &pfnn).unwrap_err();
    assert!(matches!(e, ModelError::WrongKind { expected: ModelKind::Mann, found: ModelKind::Pfnn, .. }));
    let text = e.to_string();
    assert!(text.contains("pfnn.safetensors") && text.contains("PFNN") && text.contains("MANN"), "{text}");
    p.expect_kind(ModelKind::Pfnn, &pfnn).unwrap();

    let mann = dir.path().join("mann.safetensors");
    save_safetensors(&MannParameters::random(MannConfig::paper_io(2, 8), 2), &mann, Precision::F32).unwrap();
    let e = load_model(&mann).unwrap().expect_kind(ModelKind::Pfnn, &mann).unwrap_err().to_string();
    assert!(
        e.contains("mann.safetensors")
            && e.contains("holds a MANN")
            && e.contains("PFNN model (phase function) is needed"),
        "{e}"
    );

    // Gating indices only mean something for a MANN.
    let e = load_model_with(&pfnn, &LoadOptions { gating_indices: Some(vec![0]) }).unwrap_err().to_string();
    assert!(e.contains("pfnn.safetensors") && e.contains("no gating network"), "{e}");

    // A file without `model` is a MANN (every file written before PFNN).
    edit_metadata(&mann, "model", None);
    assert_eq!(load_model(&mann).unwrap().config.kind, ModelKind::Mann);
    // An unknown kind names both known ones.
    edit_metadata(&mann, "model", Some("rnn"));
    let e = load_model(&mann).unwrap_err().to_string();
    assert!(e.contains("mann.safetensors") && e.contains("rnn") && e.contains("mann or pfnn"), "{e}");
    // A MANN file relabelled PFNN has gating metadata and tensors a PFNN has not.
    edit_metadata(&mann, "model", Some("pfnn"));
    let e = load_model(&mann).unwrap_err().to_string();
    assert!(e.contains("mann.safetensors") && e.contains("gating"), "{e}");
    edit_metadata(&mann, "gating_hidden", None);
    edit_metadata(&mann, "gating_indices", None);
    let e = load_model(&mann).unwrap_err().to_string();
    assert!(e.contains("mann.safetensors") && e.contains("experts"), "2 experts are not 4 control points: {e}");
    // A PFNN file relabelled MANN lacks the gating network.
    edit_metadata(&pfnn, "model", Some("mann"));
    assert!(load_model(&pfnn).unwrap_err().to_string().contains("gating"));
}

#[test]
fn pfnn_rows_carry_the_phase() {
    let p = MannParameters::random(MannConfig::pfnn(6, 3, 5), 9);
    let net = Mann::new(&p, Precision::F32).unwrap();
    let mut s = net.scratch();
    let (mut y, mut g) = (vec![0.0; 3], vec![0.0; 4]);
    // A row of features only is one value short.
    let e = net.evaluate(&[0.1; 6], &mut y, &mut g, &mut s).unwrap_err();
    assert_eq!((e.buffer, e.expected, e.found), ("input", 7, 6));
    // The phase chooses the blend: on control point 2 the output is that expert's alone.
    let mut row = vec![0.3; 7];
    row[6] = 0.5;
    net.evaluate(&row, &mut y, &mut g, &mut s).unwrap();
    assert_eq!(g, catmull_rom_weights(0.5).to_vec());
    assert!((g[2] - 1.0).abs() < 1e-6);
    let mut only2 = p.clone();
    for e in &mut only2.experts {
        let n = e.weight.len() / 4;
        let w2 = e.weight[2 * n..3 * n].to_vec();
        let b2 = e.bias[2 * e.outputs..3 * e.outputs].to_vec();
        for k in 0..4 {
            e.weight[k * n..(k + 1) * n].copy_from_slice(&w2);
            e.bias[k * e.outputs..(k + 1) * e.outputs].copy_from_slice(&b2);
        }
    }
    // Four copies of expert 2: the coefficients sum to one, so every phase
    // gives expert 2's output, which the phase 0.5 above gave.
    let same = Mann::new(&only2, Precision::F32).unwrap();
    let mut y2 = vec![0.0; 3];
    for phase in [0.1, 0.5, 0.8] {
        row[6] = phase;
        same.evaluate(&row, &mut y2, &mut g, &mut same.scratch()).unwrap();
        assert!(y.iter().zip(&y2).all(|(a, b)| (a - b).abs() < 1e-5), "phase {phase}: {y:?} vs {y2:?}");
    }
}
