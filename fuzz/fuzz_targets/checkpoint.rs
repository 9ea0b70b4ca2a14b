//! Checkpoint bytes → resumed trainer (on a fixed tiny dataset) → two batches.
#![no_main]
use std::sync::atomic::AtomicBool;

use libfuzzer_sys::fuzz_target;
use mann_train::{ClipRows, Dataset, Trainer};

fuzz_target!(|data: &[u8]| {
    let n = 12;
    let x: Vec<f32> = (0..n * 4).map(|i| (i as f32 * 0.37).sin()).collect();
    let y: Vec<f32> = (0..n * 3).map(|i| (i as f32 * 0.11).sin()).collect();
    let clips = vec![ClipRows { name: "a".into(), rows: 0..5 }, ClipRows { name: "b".into(), rows: 5..12 }];
    let d = Dataset { inputs: 4, outputs: 3, x, y, clips, phase: None };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.checkpoint.safetensors");
    std::fs::write(&path, data).unwrap();
    if let Ok(mut t) = Trainer::resume(&path, &d) {
        let never = AtomicBool::new(false);
        let _ = t.train(Some(2), &never, |_| {}, |_| Ok(()));
    }
});
