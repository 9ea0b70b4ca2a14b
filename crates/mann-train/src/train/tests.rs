//! The loop's guards against a diverged epoch and a checkpoint whose loop
//! state does not fit the dataset (they reach into the trainer's state).

use std::sync::atomic::AtomicBool;

use super::*;
use crate::TrainError;
use crate::dataset::ClipRows;

fn toy() -> Dataset {
    let n = 40;
    let x: Vec<f32> = (0..n * 3).map(|i| (i as f32 * 0.37).sin()).collect();
    let y: Vec<f32> = (0..n * 2).map(|i| (i as f32 * 0.11).cos()).collect();
    let clips = vec![ClipRows { name: "a".into(), rows: 0..20 }, ClipRows { name: "b".into(), rows: 20..40 }];
    Dataset { inputs: 3, outputs: 2, x, y, clips, phase: None }
}

fn config() -> TrainConfig {
    TrainConfig { epochs: 2, batch_size: 8, ..TrainConfig::tiny() }
}

#[test]
fn an_infinite_validation_loss_stops_training_before_anything_is_saved() {
    let mut t = Trainer::new(config(), &toy()).unwrap();
    // What rows of 1e38 did once they were normalised: held-out targets
    // that no prediction comes near.
    let o = t.params.config.outputs;
    for &r in &t.validation_rows.clone() {
        t.y[r * o..(r + 1) * o].fill(f32::INFINITY);
    }
    let mut saved = 0;
    let never = AtomicBool::new(false);
    let e = t
        .train(
            None,
            &never,
            |_| {},
            |_| {
                saved += 1;
                Ok(())
            },
        )
        .unwrap_err();
    assert!(matches!(e, TrainError::EpochDiverged { epoch: 1, which: "validation", .. }), "{e}");
    assert_eq!(saved, 0, "no model, checkpoint or plot for a diverged epoch");
    assert!(t.history().is_empty());
}

#[test]
fn checkpoint_loop_state_must_fit_the_dataset() {
    let data = toy();
    let mut t = Trainer::new(config(), &data).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.safetensors");
    t.state.batch = 1 << 40;
    t.save_checkpoint(&path).unwrap();
    let e = Trainer::resume(&path, &data).err().expect("a batch far past the epoch");
    assert!(e.to_string().contains("loop state"), "{e}");
    t.state.batch = 0;
    t.state.config.optimizer.cycle_mult = 0.5;
    t.save_checkpoint(&path).unwrap();
    assert!(Trainer::resume(&path, &data).is_err(), "a shrinking cycle");
    // Sizes that would allocate terabytes are checked against the tensors first.
    t.state.config.optimizer.cycle_mult = 2.0;
    t.state.model.hidden = 1 << 20;
    t.state.config.hidden = 1 << 20;
    t.save_checkpoint(&path).unwrap();
    let e = Trainer::resume(&path, &data).err().expect("sizes the tensors do not have");
    assert!(e.to_string().contains("should hold"), "{e}");
    t.state.model.hidden = 1 << 40;
    t.state.config.hidden = 1 << 40;
    t.save_checkpoint(&path).unwrap();
    let e = Trainer::resume(&path, &data).err().expect("sizes whose products overflow");
    assert!(e.to_string().contains("overflow"), "{e}");
}
