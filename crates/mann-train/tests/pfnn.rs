//! Training a PFNN: the phase picks the blend, the phase increment is the
//! last target, and a dataset without phase is a clear error.

use std::sync::atomic::AtomicBool;

use mann_core::{Mann, ModelError, ModelKind, Precision};
use mann_train::network::{MaskView, Workspace, forward};
use mann_train::{ClipRows, Dataset, Rng, TrainConfig, TrainError, Trainer};

/// Rows whose outputs depend on the phase as much as on the features (a
/// cyclic motion), in 6 clips; the phase advances by an increment that one
/// feature sets (a speed, say).
fn toy() -> Dataset {
    let (i, o, n) = (10, 4, 600);
    let mut rng = Rng::new(7);
    let (mut x, mut y, mut phase) = (vec![], vec![], vec![]);
    for _ in 0..6 {
        let mut p = rng.uniform();
        for _ in 0..n / 6 {
            let row: Vec<f32> = (0..i).map(|_| rng.uniform() * 2.0 - 1.0).collect();
            let step = 0.02 + 0.01 * row[9];
            let (s, co) = ((p * std::f32::consts::TAU).sin(), (p * std::f32::consts::TAU).cos());
            for k in 0..o {
                y.push(s * row[k] + co * row[k + 4] + 0.3 * row[(k + 2) % i]);
            }
            x.extend(row);
            phase.extend([p, step]);
            p = (p + step).fract();
        }
    }
    let clips = (0..6).map(|c| ClipRows { name: format!("clip{c}"), rows: c * 100..(c + 1) * 100 }).collect();
    Dataset { inputs: i, outputs: o, x, y, clips, phase: Some(phase) }
}

fn config(epochs: usize) -> TrainConfig {
    TrainConfig {
        model: ModelKind::Pfnn,
        experts: 4,
        hidden: 24,
        epochs,
        batch_size: 16,
        keep_prob: 0.9,
        optimizer: mann_train::AdamWrConfig { learning_rate: 3e-3, ..Default::default() },
        validation_fraction: 0.2,
        seed: 5,
        ..Default::default()
    }
}

#[test]
fn a_pfnn_learns_and_runs_like_it_trained() {
    let data = toy();
    let mut t = Trainer::new(config(10), &data).unwrap();
    let c = t.params().config.clone();
    assert_eq!((c.kind, c.experts, c.inputs, c.outputs), (ModelKind::Pfnn, 4, 10, 5), "the increment is an output");
    assert!(t.params().gating.iter().all(|d| d.weight.is_empty()), "no gating network");
    let baseline = t.mean_predictor_loss(t.validation_rows_list());
    let before = t.validation_loss().unwrap();
    assert!(t.train(None, &AtomicBool::new(false), |_| {}, |_| Ok(())).unwrap());
    let after = t.validation_loss().unwrap();
    let first = t.history()[0].train_loss;
    let last = t.history().last().unwrap().train_loss;
    assert!(last < 0.6 * first, "training loss {first} → {last}");
    assert!(after < 0.5 * baseline && after < 0.5 * before, "validation {before} → {after}, mean predictor {baseline}");

    // The runtime, fed the raw row with its phase appended, predicts what the
    // trainer's network does on the normalised row: the same phase placement,
    // coefficients and de-normalised increment.
    let p = t.params();
    let net = Mann::new(p, Precision::F32).unwrap();
    assert_eq!(net.row_inputs(), 11);
    let phase = data.phase.as_ref().unwrap();
    let mut ws = Workspace::new(&p.config, 1);
    for r in [0, 137, 599] {
        let raw = &data.x[r * 10..(r + 1) * 10];
        let mut row = raw.to_vec();
        row.push(phase[2 * r]);
        let (mut y, mut g) = (vec![0.0; 5], vec![0.0; 4]);
        net.evaluate(&row, &mut y, &mut g, &mut net.scratch()).unwrap();
        assert_eq!(g, mann_core::catmull_rom_weights(phase[2 * r]).to_vec());
        let mut xn: Vec<f32> = raw.iter().zip(&p.x_mean).zip(&p.x_std).map(|((x, m), s)| (x - m) / s).collect();
        xn.push(phase[2 * r]);
        forward(p, &xn, 1, &MaskView::default(), &mut ws);
        for (k, (&a, &b)) in y.iter().zip(ws.prediction()).enumerate() {
            let b = b * p.y_std[k] + p.y_mean[k];
            assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()), "row {r}, output {k}: {a} vs {b}");
        }
    }
    // The predicted increments follow the feature that sets them (0.01 … 0.03
    // cycles a frame, spread 0.0058): much better than their mean would.
    let mut sq = 0.0f32;
    for r in 0..600 {
        let mut row = data.x[r * 10..(r + 1) * 10].to_vec();
        row.push(phase[2 * r]);
        let (mut y, mut g) = (vec![0.0; 5], vec![0.0; 4]);
        net.evaluate(&row, &mut y, &mut g, &mut net.scratch()).unwrap();
        sq += (y[4] - phase[2 * r + 1]).powi(2);
    }
    let rms = (sq / 600.0).sqrt();
    assert!(rms < 0.4 * 0.0058, "increment rms error {rms}");
}

#[test]
fn a_pfnn_checkpoint_resumes_exactly_and_only_as_a_pfnn() {
    let data = toy();
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("p.checkpoint.safetensors");
    let stop = AtomicBool::new(false);
    let mut straight = Trainer::new(config(2), &data).unwrap();
    straight.train(None, &stop, |_| {}, |_| Ok(())).unwrap();
    let mut first = Trainer::new(config(2), &data).unwrap();
    assert!(!first.train(Some(35), &stop, |_| {}, |_| Ok(())).unwrap());
    first.save_checkpoint(&ckpt).unwrap();
    let mut resumed = Trainer::resume_as(&ckpt, &data, ModelKind::Pfnn).unwrap();
    assert!(resumed.train(None, &stop, |_| {}, |_| Ok(())).unwrap());
    assert_eq!(resumed.params(), straight.params(), "same parameters as training without a stop");

    let e = Trainer::resume_as(&ckpt, &data, ModelKind::Mann).err().expect("a PFNN checkpoint resumed as a MANN");
    assert!(matches!(&e, TrainError::Model(ModelError::WrongKind { found: ModelKind::Pfnn, .. })), "{e}");
    let text = e.to_string();
    assert!(text.contains("p.checkpoint.safetensors") && text.contains("PFNN") && text.contains("MANN"), "{text}");

    // The model file it writes is a PFNN file.
    let model = dir.path().join("p.safetensors");
    resumed.save_model(&model, Default::default()).unwrap();
    assert_eq!(mann_core::io::load_model(&model).unwrap().config.kind, ModelKind::Pfnn);
}

#[test]
fn a_dataset_without_phase_says_how_to_make_one() {
    let mut data = toy();
    data.phase = None;
    let e = Trainer::new(config(1), &data).err().expect("no phase").to_string();
    assert!(e.contains("phase.f32") && e.contains("mann dataset"), "{e}");
    // A MANN trains on it as before.
    let mann =
        TrainConfig { model: ModelKind::Mann, experts: 2, gating_hidden: 4, gating_indices: vec![0, 1], ..config(1) };
    Trainer::new(mann, &data).unwrap();
}

#[test]
fn bad_phase_rows_and_settings_are_named() {
    let mut data = toy();
    data.phase.as_mut().unwrap()[2 * 42] = 1.0;
    let e = Trainer::new(config(1), &data).err().unwrap().to_string();
    assert!(e.contains("row 42") && e.contains("[0, 1)"), "{e}");
    let mut data = toy();
    data.phase.as_mut().unwrap().pop();
    assert!(Trainer::new(config(1), &data).err().unwrap().to_string().contains("expected 2 a row"));
    let e = Trainer::new(TrainConfig { experts: 8, ..config(1) }, &toy()).err().unwrap().to_string();
    assert!(e.contains("4 control points"), "{e}");
}
