//! Training throughput on random rows of the paper's sizes:
//! `cargo run --release -p mann-train --example train_speed -- [experts] [hidden] [batches] [threads] [general]`
//! (`general`: the general update instead of the fused AVX-512 one).
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use mann_train::{ClipRows, Dataset, Rng, TrainConfig, Trainer};

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let (experts, hidden, batches) =
        (*args.first().unwrap_or(&8), *args.get(1).unwrap_or(&512), *args.get(2).unwrap_or(&60));
    let rows = 8192;
    let mut rng = Rng::new(1);
    let x: Vec<f32> = (0..rows * 480).map(|_| rng.uniform()).collect();
    let y: Vec<f32> = (0..rows * 363).map(|_| rng.uniform()).collect();
    let clips = (0..8).map(|i| ClipRows { name: format!("c{i}"), rows: i * 1024..(i + 1) * 1024 }).collect();
    let data = Dataset { inputs: 480, outputs: 363, x, y, clips, phase: None };
    let cfg = TrainConfig { experts, hidden, epochs: 1000, validation_fraction: 0.0, ..Default::default() };
    let mut t = Trainer::new(cfg, &data).unwrap();
    t.set_threads(*args.get(3).unwrap_or(&2)).unwrap();
    let fused = t.set_fused_update(!std::env::args().any(|a| a == "general"));
    let stop = AtomicBool::new(false);
    t.train(Some(5), &stop, |_| {}, |_| Ok(())).unwrap();
    let start = Instant::now();
    t.train(Some(batches), &stop, |_| {}, |_| Ok(())).unwrap();
    let s = start.elapsed().as_secs_f64();
    println!(
        "{{\"experts\":{experts},\"hidden\":{hidden},\"fused\":{fused},\"samples_per_s\":{:.1}}}",
        (batches * 32) as f64 / s
    );
}
