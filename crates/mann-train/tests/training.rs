//! The training loop on a small learnable problem: it learns, it resumes
//! exactly, and interruption leaves a checkpoint to continue from.

use std::sync::atomic::{AtomicBool, Ordering};

use mann_core::{Mann, Precision};
use mann_train::{ClipRows, Dataset, Rng, TrainConfig, Trainer};

/// Rows whose outputs are a fixed smooth function of the inputs, in 6 clips.
fn toy() -> Dataset {
    let (i, o, n) = (12, 5, 600);
    let mut rng = Rng::new(3);
    let mut x = Vec::with_capacity(n * i);
    let mut y = Vec::with_capacity(n * o);
    for _ in 0..n {
        let row: Vec<f32> = (0..i).map(|_| rng.uniform() * 2.0 - 1.0).collect();
        for k in 0..o {
            y.push((row[k] * 2.0).sin() + row[(k + 3) % i] * row[(k + 5) % i] + 0.5 * row[11]);
        }
        x.extend(row);
    }
    let clips = (0..6).map(|c| ClipRows { name: format!("clip{c}"), rows: c * 100..(c + 1) * 100 }).collect();
    Dataset { inputs: i, outputs: o, x, y, clips, phase: None }
}

fn config(epochs: usize) -> TrainConfig {
    TrainConfig {
        model: mann_core::ModelKind::Mann,
        experts: 3,
        hidden: 24,
        gating_hidden: 8,
        gating_indices: vec![0, 1, 11],
        epochs,
        batch_size: 16,
        keep_prob: 0.9,
        optimizer: mann_train::AdamWrConfig { learning_rate: 3e-3, ..Default::default() },
        validation_fraction: 0.2,
        seed: 9,
        output_weights: vec![],
        input_noise: 0.0,
    }
}

#[test]
fn training_beats_predicting_the_mean_on_held_out_clips() {
    let data = toy();
    let mut t = Trainer::new(config(12), &data).unwrap();
    assert_eq!(t.validation_rows(), 200, "two whole clips held out");
    let baseline = t.mean_predictor_loss(t.validation_rows_list());
    let stop = AtomicBool::new(false);
    let before = t.validation_loss().unwrap();
    assert!(t.train(None, &stop, |_| {}, |_| Ok(())).unwrap());
    let after = t.validation_loss().unwrap();
    assert_eq!(t.history().len(), 12);
    assert!(after < 0.5 * baseline && after < 0.5 * before, "validation {before} → {after}, mean predictor {baseline}");
    // The trained parameters evaluate identically in the runtime.
    let net = Mann::new(t.params(), Precision::F32).unwrap();
    let (mut y, mut g) = (vec![0.0; 5], vec![0.0; 3]);
    net.evaluate(&data.x[..12], &mut y, &mut g, &mut net.scratch()).unwrap();
    assert!(y.iter().all(|v| v.is_finite()));
}

#[test]
fn resuming_a_checkpoint_continues_exactly() {
    let data = toy();
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("m.checkpoint.safetensors");
    let stop = AtomicBool::new(false);

    let mut straight = Trainer::new(config(3), &data).unwrap();
    straight.train(None, &stop, |_| {}, |_| Ok(())).unwrap();

    // Stop mid-epoch (after 30 batches: epoch 1 has 25), checkpoint, resume.
    let mut first = Trainer::new(config(3), &data).unwrap();
    assert!(!first.train(Some(30), &stop, |_| {}, |_| Ok(())).unwrap());
    first.save_checkpoint(&ckpt).unwrap();
    let mut resumed = Trainer::resume(&ckpt, &data).unwrap();
    assert_eq!(resumed.epochs_done(), 1);
    assert!(resumed.train(None, &stop, |_| {}, |_| Ok(())).unwrap());
    assert_eq!(resumed.params(), straight.params(), "same parameters as training without a stop");
    assert_eq!(resumed.history().len(), 3);

    // A checkpoint of other data is refused.
    let mut other = toy();
    other.outputs = 4;
    other.y.truncate(600 * 4);
    assert!(Trainer::resume(&ckpt, &other).is_err());
    std::fs::write(&ckpt, b"garbage").unwrap();
    let e = Trainer::resume(&ckpt, &data).err().unwrap().to_string();
    assert!(e.contains("m.checkpoint.safetensors"), "{e}");
}

#[test]
fn interruption_stops_after_the_current_batch() {
    let data = toy();
    let mut t = Trainer::new(config(5), &data).unwrap();
    let stop = AtomicBool::new(false);
    let mut batches = 0;
    let done = t
        .train(
            None,
            &stop,
            |p| {
                if let mann_train::Progress::Batch { .. } = p {
                    batches += 1;
                    stop.store(true, Ordering::SeqCst);
                }
            },
            |_| Ok(()),
        )
        .unwrap();
    assert!(!done);
    assert_eq!(batches, 1, "stopped at the first check after the flag was set");
    assert_eq!(t.epochs_done(), 0);
}

#[test]
fn two_threads_give_the_same_model_as_one() {
    let data = toy();
    let stop = AtomicBool::new(false);
    let mut a = Trainer::new(config(2), &data).unwrap();
    a.train(None, &stop, |_| {}, |_| Ok(())).unwrap();
    let mut b = Trainer::new(config(2), &data).unwrap();
    b.set_threads(2).unwrap();
    b.train(None, &stop, |_| {}, |_| Ok(())).unwrap();
    let (pa, pb) = (a.params(), b.params());
    // Summation order differs, so equal up to rounding.
    for (x, y) in pa.experts[0].weight.iter().zip(&pb.experts[0].weight) {
        assert!((x - y).abs() < 1e-4, "{x} vs {y}");
    }
    let (va, vb) = (a.validation_loss().unwrap(), b.validation_loss().unwrap());
    assert!((va - vb).abs() < 1e-3 * va.max(1e-3), "{va} vs {vb}");
}

#[test]
fn fused_expert_update_matches_the_general_one() {
    let data = toy();
    let stop = AtomicBool::new(false);
    // 23 hidden units and 3 experts: 69 rows per expert layer (a partial
    // block and tile), 12 and 23 columns (masked vectors); a batch of 15
    // splits unevenly over threads, and the epoch ends on a partial batch.
    let cfg = TrainConfig { hidden: 23, batch_size: 15, ..config(2) };
    for threads in [1, 2, 3] {
        let mut general = Trainer::new(cfg.clone(), &data).unwrap();
        general.set_threads(threads).unwrap();
        assert!(!general.set_fused_update(false));
        general.train(None, &stop, |_| {}, |_| Ok(())).unwrap();
        let mut fused = Trainer::new(cfg.clone(), &data).unwrap();
        fused.set_threads(threads).unwrap();
        if !fused.set_fused_update(true) {
            eprintln!("skipped: this CPU has no AVX-512, so the fused update never runs");
            return;
        }
        fused.train(None, &stop, |_| {}, |_| Ok(())).unwrap();
        let (pa, pb) = (general.params(), fused.params());
        let mut moved = 0.0f32;
        for (name, (a, b)) in
            mann_core::MannParameters::TRAINABLE_NAMES.iter().zip(pa.trainable().into_iter().zip(pb.trainable()))
        {
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-4, "{threads} threads, {name}: {x} vs {y}");
            }
        }
        let init = Trainer::new(cfg.clone(), &data).unwrap();
        for (a, b) in init.params().experts[1].weight.iter().zip(&pb.experts[1].weight) {
            moved = moved.max((a - b).abs());
        }
        assert!(moved > 1e-3, "the fused update moved the expert weights ({moved})");
        let (va, vb) = (general.validation_loss().unwrap(), fused.validation_loss().unwrap());
        assert!((va - vb).abs() < 1e-3 * va.max(1e-3), "{threads} threads: {va} vs {vb}");
    }
}

/// Mean squared error of output `dim` on the validation rows, in units of
/// that output's variance (the runtime network, denormalised outputs).
fn held_out_error(t: &Trainer, data: &Dataset, dim: usize) -> f32 {
    let net = Mann::new(t.params(), Precision::F32).unwrap();
    let (mut y, mut g, mut s) = (vec![0.0; data.outputs], vec![0.0; 3], net.scratch());
    let rows = t.validation_rows_list();
    let std = t.params().y_std[dim];
    let mut sum = 0.0;
    for &r in rows {
        net.evaluate(&data.x[r * data.inputs..(r + 1) * data.inputs], &mut y, &mut g, &mut s).unwrap();
        sum += ((y[dim] - data.y[r * data.outputs + dim]) / std).powi(2);
    }
    sum / rows.len() as f32
}

#[test]
fn output_weights_decide_which_outputs_are_learnt() {
    let data = toy();
    let stop = AtomicBool::new(false);
    let train = |weights: Vec<f32>| {
        let mut t = Trainer::new(TrainConfig { output_weights: weights, ..config(8) }, &data).unwrap();
        t.train(None, &stop, |_| {}, |_| Ok(())).unwrap();
        t
    };
    let plain = train(vec![]);
    let ignored = train(vec![1.0, 1.0, 1.0, 1.0, 0.0]);
    let (learnt, unlearnt) = (held_out_error(&plain, &data, 4), held_out_error(&ignored, &data, 4));
    assert!(learnt < 0.5, "output 4 is learnt with weight 1 ({learnt})");
    assert!(unlearnt > 2.0 * learnt, "weight 0 leaves output 4 unlearnt ({unlearnt} vs {learnt})");
    assert!(held_out_error(&ignored, &data, 0) < 0.5, "the other outputs are still learnt");
    // The validation loss stays the plain mean squared error over all outputs.
    assert!(ignored.validation_loss().unwrap() > plain.validation_loss().unwrap());
    // A weight per output, or none.
    let e = Trainer::new(TrainConfig { output_weights: vec![1.0; 4], ..config(1) }, &data).err().unwrap();
    assert!(e.to_string().contains("4 output weights for 5"), "{e}");
    assert!(Trainer::new(TrainConfig { output_weights: vec![0.0; 5], ..config(1) }, &data).is_err());
    assert!(Trainer::new(TrainConfig { output_weights: vec![f32::NAN; 5], ..config(1) }, &data).is_err());
}

#[test]
fn input_noise_is_reproducible_and_survives_a_resume() {
    let data = toy();
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("n.checkpoint.safetensors");
    let stop = AtomicBool::new(false);
    let noisy = || TrainConfig { input_noise: 0.3, ..config(3) };
    let mut clean = Trainer::new(config(3), &data).unwrap();
    clean.train(None, &stop, |_| {}, |_| Ok(())).unwrap();
    let mut straight = Trainer::new(noisy(), &data).unwrap();
    straight.train(None, &stop, |_| {}, |_| Ok(())).unwrap();
    assert_ne!(straight.params(), clean.params(), "noise changes what is learnt");
    let mut first = Trainer::new(noisy(), &data).unwrap();
    assert!(!first.train(Some(30), &stop, |_| {}, |_| Ok(())).unwrap());
    first.save_checkpoint(&ckpt).unwrap();
    let mut resumed = Trainer::resume(&ckpt, &data).unwrap();
    resumed.train(None, &stop, |_| {}, |_| Ok(())).unwrap();
    assert_eq!(resumed.params(), straight.params(), "the same noise after a resume");
    assert!(Trainer::new(TrainConfig { input_noise: -1.0, ..config(1) }, &data).is_err());
}
