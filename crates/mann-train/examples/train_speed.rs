//! Training throughput on random rows of the paper's sizes:
//! `cargo run --release -p mann-train --example train_speed -- [experts] [hidden] [batches] [threads] [general]`
//! (`general`: the general update instead of the fused AVX-512 one), or
//! `... -- 4 [hidden] [batches] [threads] pfnn-vs-mann`: a PFNN and a MANN of
//! 4 experts at the same size, in rounds of `batches` alternated 6 times, so
//! that a busy machine slows both alike.
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use mann_core::ModelKind;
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
    let phase: Vec<f32> = (0..rows).flat_map(|r| [(r as f32 * 0.02).fract(), 0.02]).collect();
    let data = Dataset { inputs: 480, outputs: 363, x, y, clips, phase: Some(phase) };
    if std::env::args().any(|a| a == "pfnn-vs-mann") {
        return pfnn_vs_mann(&data, hidden, batches, *args.get(3).unwrap_or(&2));
    }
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

fn pfnn_vs_mann(data: &Dataset, hidden: usize, batches: usize, threads: usize) {
    let stop = AtomicBool::new(false);
    let mut trainers: Vec<Trainer> = [ModelKind::Pfnn, ModelKind::Mann]
        .into_iter()
        .map(|model| {
            let cfg =
                TrainConfig { model, experts: 4, hidden, epochs: 1000, validation_fraction: 0.0, ..Default::default() };
            let mut t = Trainer::new(cfg, data).unwrap();
            t.set_threads(threads).unwrap();
            t.train(Some(5), &stop, |_| {}, |_| Ok(())).unwrap();
            t
        })
        .collect();
    let mut rates = vec![vec![]; 2];
    for _ in 0..6 {
        for (t, r) in trainers.iter_mut().zip(&mut rates) {
            let start = Instant::now();
            t.train(Some(batches), &stop, |_| {}, |_| Ok(())).unwrap();
            r.push((batches * 32) as f64 / start.elapsed().as_secs_f64());
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (p, m) = (median(&mut rates[0]), median(&mut rates[1]));
    println!(
        "{{\"hidden\":{hidden},\"threads\":{threads},\"pfnn_samples_per_s\":{p:.1},\"mann4_samples_per_s\":{m:.1},\"pfnn_over_mann4\":{:.3}}}",
        p / m
    );
}
