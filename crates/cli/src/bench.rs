//! `mann bench`: times the per-frame network evaluation after warm-up and
//! compares one character with the time to stream its expert weights once.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::bail;
use clap::Args;
use mann_core::bench::{simd_kernel_name, stream_sum};
use mann_core::{CrowdEvaluator, Mann, MannConfig, MannParameters, Precision};

use crate::model::{GatingIndexArgs, load};

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Model file or AI4Animation folder (else a random model of --experts/--hidden).
    pub model: Option<PathBuf>,
    /// Experts of the random model (the paper's 480 → H → H → 363 network).
    #[arg(long, conflicts_with = "model")]
    pub experts: Option<usize>,
    /// Hidden width of the random model.
    #[arg(long, conflicts_with = "model")]
    pub hidden: Option<usize>,
    /// Characters evaluated per step.
    #[arg(long, default_value_t = 1)]
    pub batch: usize,
    /// Threads (a batch is split between them).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Storage precision of the expert weights (arithmetic is f32).
    #[arg(long, default_value = "f32")]
    pub precision: Precision,
    /// Timed steps (after a warm-up of a tenth as many, at least 20).
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gating: GatingIndexArgs,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    if a.batch == 0 || a.threads == 0 || a.steps == 0 {
        bail!("--batch, --threads and --steps must be at least 1");
    }
    let params = match &a.model {
        Some(path) => load(path, &a.gating)?,
        None => {
            let config = MannConfig::paper_io(a.experts.unwrap_or(8), a.hidden.unwrap_or(512));
            MannParameters::random(config, 7)
        }
    };
    let net = Mann::new(&params, a.precision)?;
    let c = net.config().clone();
    let n = a.batch;
    // Inputs drawn around the normalisation means, like real frames.
    let x: Vec<f32> = (0..n * c.inputs)
        .map(|i| params.x_mean[i % c.inputs] + params.x_std[i % c.inputs] * ((i as f32 * 0.618).fract() - 0.5))
        .collect();
    let mut y = vec![0.0; n * c.outputs];
    let mut g = vec![0.0; n * c.experts];
    let mut crowd = CrowdEvaluator::new(&net, n, a.threads)?;
    let warmup = (a.steps / 10).max(20);
    let mut times = Vec::with_capacity(a.steps);
    for i in 0..warmup + a.steps {
        let t = Instant::now();
        crowd.evaluate(&net, &x, &mut y, &mut g)?;
        let dt = t.elapsed().as_secs_f64() * 1e6;
        if i >= warmup {
            times.push(dt);
        }
    }
    std::hint::black_box(&y);
    let med = median(&mut times);
    let (p10, p90) = (percentile(&times, 0.1), percentile(&times, 0.9));
    let mean = times.iter().sum::<f64>() / times.len() as f64;

    // The floor: reading as many bytes as the expert weights hold, once.
    let bytes = net.expert_weight_bytes();
    let buf: Vec<f32> = (0..bytes / 4).map(|i| i as f32 * 1e-9).collect();
    let mut floor = Vec::with_capacity(a.steps.min(500));
    for i in 0..warmup + a.steps.min(500) {
        let t = Instant::now();
        std::hint::black_box(stream_sum(std::hint::black_box(&buf)));
        if i >= warmup {
            floor.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    let floor_us = median(&mut floor);
    let flops = 2.0 * c.expert_parameter_count() as f64 * n as f64;
    let f16_error = (a.precision == Precision::F16).then(|| half_precision_error(&params, &net)).transpose()?;
    let mut report = serde_json::json!({
        "median_us_per_step": med,
        "p10_us_per_step": p10,
        "p90_us_per_step": p90,
        "mean_us_per_step": mean,
        "us_per_character": med / n as f64,
        "batch": n,
        "experts": c.experts,
        "hidden": c.hidden,
        "inputs": c.inputs,
        "outputs": c.outputs,
        "threads": crowd.threads(),
        "precision": a.precision.to_string(),
        "kernel": simd_kernel_name(),
        "steps": a.steps,
        "expert_weight_bytes": bytes,
        "weight_stream_floor_us": floor_us,
        "ratio_to_stream_floor": med / floor_us,
        "stream_gb_per_s": bytes as f64 / floor_us * 1e-3,
        "gflop_per_s": flops / med * 1e-3,
    });
    if let Some((max, rms)) = f16_error {
        report["f16_max_error_in_output_std"] = max.into();
        report["f16_rms_error_in_output_std"] = rms.into();
    }
    if a.json {
        println!("{report}");
    } else {
        println!(
            "{} experts, {} hidden, {} → {}; batch {n}, {} thread(s), {} weights, {} kernel",
            c.experts,
            c.hidden,
            c.inputs,
            c.outputs,
            crowd.threads(),
            a.precision,
            simd_kernel_name()
        );
        println!("per step: median {med:.1} µs (p10 {p10:.1}, p90 {p90:.1}, mean {mean:.1}) over {} steps", a.steps);
        println!("per character: {:.1} µs, {:.1} GFLOP/s", med / n as f64, flops / med * 1e-3);
        println!(
            "weight-streaming floor ({:.1} MB once): {floor_us:.1} µs ({:.1} GB/s); step/floor = {:.2}",
            bytes as f64 * 1e-6,
            bytes as f64 / floor_us * 1e-3,
            med / floor_us
        );
        if let Some((max, rms)) = f16_error {
            println!("f16 against f32 weights: max error {max:.2e}, rms {rms:.2e} (in output standard deviations)");
        }
    }
    Ok(())
}

/// Output error of f16 weight storage against f32 on 64 inputs, in units of
/// each output's standard deviation: (max, rms).
fn half_precision_error(params: &MannParameters, half: &Mann) -> anyhow::Result<(f64, f64)> {
    let full = Mann::new(params, Precision::F32)?;
    let c = full.config();
    let n = 64;
    let x: Vec<f32> = (0..n * c.inputs)
        .map(|i| params.x_mean[i % c.inputs] + params.x_std[i % c.inputs] * ((i as f32 * 0.377).fract() * 2.0 - 1.0))
        .collect();
    let (mut y32, mut y16, mut g) = (vec![0.0; n * c.outputs], vec![0.0; n * c.outputs], vec![0.0; n * c.experts]);
    full.evaluate_batch(&x, &mut y32, &mut g, &mut full.batch_scratch(n))?;
    half.evaluate_batch(&x, &mut y16, &mut g, &mut half.batch_scratch(n))?;
    let (mut max, mut sq) = (0.0f64, 0.0f64);
    for (i, (a, b)) in y32.iter().zip(&y16).enumerate() {
        let s = params.y_std[i % c.outputs];
        let e = ((a - b) / if s == 0.0 { 1.0 } else { s }).abs() as f64;
        max = max.max(e);
        sq += e * e;
    }
    Ok((max, (sq / y32.len() as f64).sqrt()))
}
