//! `mann bench`: times the per-frame network evaluation after warm-up and
//! compares one character with the time to stream its expert weights once
//! (on one thread, and on the threads it runs on), and a batch with the FMA
//! peak of the threads it runs on; `--compare` alternates matrix kernels in
//! one run. One character on several threads has its layers split between
//! them (`CrowdEvaluator`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::bail;
use clap::Args;
use mann_core::bench::{fma_peak_flops, simd_kernel_name, stream_sum};
use mann_core::{CrowdEvaluator, Kernel, Mann, MannConfig, MannParameters, ModelKind, PFNN_CONTROL_POINTS, Precision};

use crate::model::{GatingIndexArgs, load};

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Model file or AI4Animation folder (else a random model of --experts/--hidden).
    pub model: Option<PathBuf>,
    /// Kind of the random model: `mann`, or `pfnn` (4 control points blended
    /// by the phase, 480 + phase → H → H → 363 + phase increment).
    #[arg(long, default_value = "mann", conflicts_with = "model")]
    pub model_kind: ModelKind,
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
    /// Matrix kernel: avx512, avx2 or portable (default: the best this CPU has;
    /// simd128 exists only in wasm32 builds).
    #[arg(long, conflicts_with = "compare")]
    pub kernel: Option<Kernel>,
    /// Alternate the given kernels (comma-separated; none: every kernel this
    /// CPU has) step by step in one run and report each, so that a busy
    /// machine slows all of them alike.
    #[arg(long, num_args = 0..=1, value_delimiter = ',')]
    pub compare: Option<Vec<Kernel>>,
    /// Print one JSON object (with `--compare`, one entry per kernel under `kernels`).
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

/// The FMA peak of `threads` threads running the probe at once, in FLOP/s,
/// on the widest registers this CPU has.
fn fma_peak(threads: usize) -> Option<f64> {
    let widest = Kernel::detect();
    std::thread::scope(|s| {
        let probes: Vec<_> = (0..threads).map(|_| s.spawn(move || fma_peak_flops(widest))).collect();
        probes.into_iter().map(|p| p.join().ok().flatten()).sum()
    })
}

/// Timings of one kernel: medians and spread in µs per step.
struct Timing {
    kernel: Kernel,
    times: Vec<f64>,
}

impl Timing {
    fn median(&mut self) -> f64 {
        median(&mut self.times)
    }
}

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    if a.batch == 0 || a.threads == 0 || a.steps == 0 {
        bail!("--batch, --threads and --steps must be at least 1");
    }
    let kernels: Vec<Kernel> = match (&a.compare, a.kernel) {
        (Some(list), _) if list.is_empty() => Kernel::ALL.into_iter().filter(|k| k.is_available()).collect(),
        (Some(list), _) => list.clone(),
        (None, Some(k)) => vec![k],
        (None, None) => vec![Kernel::detect()],
    };
    if let Some(k) = kernels.iter().find(|k| !k.is_available()) {
        let here: Vec<&str> = Kernel::ALL.into_iter().filter(|k| k.is_available()).map(Kernel::name).collect();
        let why =
            if k.is_supported() { "MANN_KERNEL caps the kernels below it" } else { "this CPU lacks its instructions" };
        bail!("--kernel/--compare: the `{k}` kernel cannot run here ({why}; available: {})", here.join(", "));
    }
    let params = match &a.model {
        Some(path) => load(path, &a.gating)?,
        None => {
            let hidden = a.hidden.unwrap_or(512);
            let config = match (a.model_kind, a.experts) {
                (ModelKind::Mann, k) => MannConfig::paper_io(k.unwrap_or(8), hidden),
                (ModelKind::Pfnn, None) => MannConfig::paper_pfnn(hidden),
                (ModelKind::Pfnn, Some(k)) if k == PFNN_CONTROL_POINTS => MannConfig::paper_pfnn(hidden),
                (ModelKind::Pfnn, Some(k)) => bail!("--experts {k}: a PFNN has {PFNN_CONTROL_POINTS} control points"),
            };
            MannParameters::random(config, 7)
        }
    };
    let mut net = Mann::new(&params, a.precision)?;
    let c = net.config().clone();
    let n = a.batch;
    let x = bench_rows(&params, n, 0.618, 0.5);
    let mut y = vec![0.0; n * c.outputs];
    let mut g = vec![0.0; n * c.experts];
    let mut crowd = CrowdEvaluator::new(&net, n, a.threads)?;
    // One character on several threads: the network's own threads, as the
    // app, `mann rollout` and `mann eval` step their dog.
    let single = n == 1 && a.threads > 1;
    if single {
        net.set_threads(a.threads)?;
    }
    let mut scratch = net.scratch();
    let warmup = (a.steps / 10).max(20);
    // With several kernels, steps alternate between them, so that a machine
    // shared with other work slows each of them alike.
    let mut timings: Vec<Timing> =
        kernels.iter().map(|&kernel| Timing { kernel, times: Vec::with_capacity(a.steps) }).collect();
    for i in 0..(warmup + a.steps) * kernels.len() {
        let timing = &mut timings[i % kernels.len()];
        net.set_kernel(timing.kernel)?;
        let t = Instant::now();
        if single {
            net.evaluate(&x, &mut y, &mut g, &mut scratch)?;
        } else {
            crowd.evaluate(&net, &x, &mut y, &mut g)?;
        }
        let dt = t.elapsed().as_secs_f64() * 1e6;
        if i >= warmup * kernels.len() {
            timing.times.push(dt);
        }
    }
    std::hint::black_box(&y);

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
    // The floor of the threads the step runs on: the same bytes cut into
    // one band per thread, all read at once on the evaluator's own threads
    // (several cores pull more bytes per second than one).
    let threads_floor_us = if crowd.threads() > 1 {
        let per = buf.len().div_ceil(crowd.threads());
        let mut bands: Vec<&[f32]> = buf.chunks(per).collect();
        let mut times = Vec::with_capacity(a.steps.min(500));
        for i in 0..warmup + a.steps.min(500) {
            let t = Instant::now();
            crowd.for_each_chunk(&mut bands, &|_, chunk| {
                for band in chunk.iter() {
                    std::hint::black_box(stream_sum(std::hint::black_box(band)));
                }
            });
            if i >= warmup {
                times.push(t.elapsed().as_secs_f64() * 1e6);
            }
        }
        median(&mut times)
    } else {
        floor_us
    };
    let peak = fma_peak(crowd.threads());
    let flops = 2.0 * c.expert_parameter_count() as f64 * n as f64;
    let f16_error = (a.precision == Precision::F16).then(|| half_precision_error(&params, &net)).transpose()?;
    let avx2_us = timings.iter_mut().find(|t| t.kernel == Kernel::Avx2).map(Timing::median);
    let per_kernel: Vec<serde_json::Value> = timings
        .iter_mut()
        .map(|t| {
            let med = t.median();
            let (p10, p90) = (percentile(&t.times, 0.1), percentile(&t.times, 0.9));
            let mean = t.times.iter().sum::<f64>() / t.times.len() as f64;
            let gflops = flops / med * 1e-3;
            serde_json::json!({
                "kernel": t.kernel.name(),
                "median_us_per_step": med,
                "p10_us_per_step": p10,
                "p90_us_per_step": p90,
                "mean_us_per_step": mean,
                "ms_per_frame": med * 1e-3,
                "us_per_character": med / n as f64,
                "ratio_to_stream_floor": med / floor_us,
                "ratio_to_threads_stream_floor": med / threads_floor_us,
                "gflop_per_s": gflops,
                "ratio_to_fma_peak": peak.map(|p| gflops * 1e9 / p),
                "speedup_over_avx2": avx2_us.map(|a| a / med),
            })
        })
        .collect();
    let mut report = serde_json::json!({
        "model": c.kind.to_string(),
        "batch": n,
        "experts": c.experts,
        "hidden": c.hidden,
        "inputs": c.inputs,
        "outputs": c.outputs,
        "threads": crowd.threads(),
        "precision": a.precision.to_string(),
        "simd": simd_kernel_name(),
        "steps": a.steps,
        "flop_per_step": flops,
        "expert_weight_bytes": bytes,
        "weight_stream_floor_us": floor_us,
        "stream_gb_per_s": bytes as f64 / floor_us * 1e-3,
        "weight_stream_floor_threads_us": threads_floor_us,
        "threads_stream_gb_per_s": bytes as f64 / threads_floor_us * 1e-3,
        "fma_peak_gflop_per_s": peak.map(|p| p * 1e-9),
    });
    if let Some((max, rms)) = f16_error {
        report["f16_max_error_in_output_std"] = max.into();
        report["f16_rms_error_in_output_std"] = rms.into();
    }
    if a.compare.is_some() {
        report["kernels"] = per_kernel.clone().into();
    } else if let (Some(fields), serde_json::Value::Object(k)) = (report.as_object_mut(), &per_kernel[0]) {
        fields.extend(k.clone());
    }
    if a.json {
        println!("{report}");
        return Ok(());
    }
    println!(
        "{}: {} experts, {} hidden, {} → {}; batch {n}, {} thread(s), {} weights; this CPU: {}",
        c.kind.describe(),
        c.experts,
        c.hidden,
        c.inputs,
        c.outputs,
        crowd.threads(),
        a.precision,
        simd_kernel_name()
    );
    match peak {
        Some(p) => println!("FMA peak (probe on {} thread(s) at once): {:.1} GFLOP/s", crowd.threads(), p * 1e-9),
        None => println!("FMA peak: not measured (no vector kernel)"),
    }
    for k in &per_kernel {
        let f = |key: &str| k[key].as_f64().unwrap_or(f64::NAN);
        println!(
            "{:>8}: {:.3} ms per step (p10 {:.3}, p90 {:.3}, mean {:.3}) over {} steps; {:.1} µs per character, \
             {:.1} GFLOP/s{}{}",
            k["kernel"].as_str().unwrap_or("?"),
            f("median_us_per_step") * 1e-3,
            f("p10_us_per_step") * 1e-3,
            f("p90_us_per_step") * 1e-3,
            f("mean_us_per_step") * 1e-3,
            a.steps,
            f("us_per_character"),
            f("gflop_per_s"),
            k["ratio_to_fma_peak"].as_f64().map(|r| format!(" = {:.0} % of peak", r * 100.0)).unwrap_or_default(),
            k["speedup_over_avx2"]
                .as_f64()
                .filter(|_| k["kernel"] != "avx2")
                .map(|r| format!(", {r:.2}× avx2"))
                .unwrap_or_default(),
        );
    }
    println!(
        "weight-streaming floor ({:.1} MB once), 1 thread: {floor_us:.1} µs ({:.1} GB/s); step/floor = {:.2}",
        bytes as f64 * 1e-6,
        bytes as f64 / floor_us * 1e-3,
        per_kernel[0]["ratio_to_stream_floor"].as_f64().unwrap_or(f64::NAN)
    );
    if crowd.threads() > 1 {
        println!(
            "weight-streaming floor, {} threads at once: {threads_floor_us:.1} µs ({:.1} GB/s); step/floor = {:.2}",
            crowd.threads(),
            bytes as f64 / threads_floor_us * 1e-3,
            per_kernel[0]["ratio_to_threads_stream_floor"].as_f64().unwrap_or(f64::NAN)
        );
    }
    if let Some((max, rms)) = f16_error {
        println!("f16 against f32 weights: max error {max:.2e}, rms {rms:.2e} (in output standard deviations)");
    }
    Ok(())
}

/// `n` input rows drawn around the normalisation means, like real frames
/// (`step` varies them, within ±`spread` standard deviations); a PFNN's
/// rows end with phases spread over the cycle.
fn bench_rows(params: &MannParameters, n: usize, step: f32, spread: f32) -> Vec<f32> {
    let c = &params.config;
    let mut x = Vec::with_capacity(n * c.row_inputs());
    for r in 0..n {
        for j in 0..c.inputs {
            let i = r * c.inputs + j;
            x.push(params.x_mean[j] + params.x_std[j] * ((i as f32 * step).fract() * 2.0 - 1.0) * spread);
        }
        if c.kind == ModelKind::Pfnn {
            x.push((r as f32 * 0.618_034 + 0.1).fract());
        }
    }
    x
}

/// Output error of f16 weight storage against f32 on 64 inputs, in units of
/// each output's standard deviation: (max, rms).
fn half_precision_error(params: &MannParameters, half: &Mann) -> anyhow::Result<(f64, f64)> {
    let full = Mann::new(params, Precision::F32)?;
    let c = full.config();
    let n = 64;
    let x = bench_rows(params, n, 0.377, 1.0);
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        bench: BenchArgs,
    }

    fn args(extra: &[&str]) -> BenchArgs {
        let base = ["mann", "--experts", "2", "--hidden", "16", "--batch", "5", "--threads", "2", "--steps", "6"];
        Cli::try_parse_from(base.iter().chain(extra)).unwrap().bench
    }

    #[test]
    fn compare_lists_and_kernels_parse() {
        assert_eq!(args(&["--compare"]).compare, Some(vec![]));
        assert_eq!(args(&["--compare", "avx2,portable"]).compare, Some(vec![Kernel::Avx2, Kernel::Portable]));
        assert_eq!(args(&["--kernel", "portable"]).kernel, Some(Kernel::Portable));
        assert!(Cli::try_parse_from(["mann", "--kernel", "sse"]).is_err());
        assert!(Cli::try_parse_from(["mann", "--kernel", "avx2", "--compare"]).is_err());
    }

    #[test]
    fn every_kernel_here_runs_in_one_comparison() {
        run(args(&["--compare", "--json"])).unwrap();
        // A PFNN (4 control points), its rows carrying the phase.
        let base = ["mann", "--model-kind", "pfnn", "--hidden", "16", "--batch", "5", "--threads", "2", "--steps", "6"];
        run(Cli::try_parse_from(base.iter().chain(&["--compare", "--json"])).unwrap().bench).unwrap();
        run(Cli::try_parse_from(base.iter().chain(&["--precision", "f16"])).unwrap().bench).unwrap();
        let e = run(args(&["--model-kind", "pfnn"])).unwrap_err().to_string();
        assert!(e.contains("--experts 2") && e.contains("4 control points"), "{e}");
        run(args(&["--kernel", "portable", "--precision", "f16"])).unwrap();
    }

    #[test]
    fn a_kernel_this_cpu_lacks_is_a_clear_error() {
        if let Some(k) = Kernel::ALL.into_iter().find(|k| !k.is_available()) {
            let e = run(args(&["--kernel", k.name()])).unwrap_err().to_string();
            assert!(e.contains(k.name()), "{e}");
        }
    }
}
