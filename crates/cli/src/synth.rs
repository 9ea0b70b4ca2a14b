//! `mann synth`: generate the procedural dog's training corpus (BVH clips
//! with `<clip>.labels.csv` and `<clip>.phase.csv`) and report its mode mix
//! and quality.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use quadruped_synth::{CorpusConfig, write_corpus};

use crate::stances;

#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Minutes of motion to generate.
    #[arg(long, default_value_t = 60.0)]
    pub minutes: f32,
    /// Seed: the same seed gives the same corpus.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (created if missing).
    #[arg(short = 'o', long = "out")]
    pub out: PathBuf,
    /// Worker threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Seconds per clip (each clip is an independent take).
    #[arg(long, default_value_t = 120.0)]
    pub clip_seconds: f32,
    /// Also measure quality: paw slip and penetration, bone lengths, footfall
    /// phases per gait, agreement with `motion`'s automatic labeller, and
    /// foot contact from positions alone per gait and paw (as `mann eval`).
    #[arg(long)]
    pub report: bool,
}

pub fn run(a: SynthArgs) -> anyhow::Result<()> {
    if a.threads == 0 {
        bail!("--threads must be at least 1");
    }
    let config = CorpusConfig {
        minutes: a.minutes,
        seed: a.seed,
        clip_seconds: a.clip_seconds,
        threads: a.threads,
        measure: a.report,
        ..Default::default()
    };
    let total_ms = (a.minutes.max(0.0) * 60_000.0) as u64;
    let bar = ProgressBar::new(total_ms.max(1));
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {percent}% of motion ({eta} left)")
            .context("progress bar template")?,
    );
    let done = AtomicU64::new(0);
    let started = Instant::now();
    let report = write_corpus(&config, &a.out, &|seconds| {
        let d = done.fetch_add((seconds * 1000.0) as u64, Ordering::Relaxed) + (seconds * 1000.0) as u64;
        bar.set_position(d);
    })
    .with_context(|| format!("writing the corpus to {}", a.out.display()))?;
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f32();
    println!(
        "{} clips, {:.1} min of motion in {:.1} s ({} frames at 60 Hz) -> {}",
        report.clips.len(),
        report.seconds / 60.0,
        elapsed,
        report.frames,
        a.out.display()
    );
    println!("mode mix (ground truth):");
    for (name, share) in &report.mode_mix {
        println!("  {name:<6} {:5.1} %  {:8.1} s", share * 100.0, share * report.seconds);
    }
    if a.report {
        print_quality(&report, elapsed);
        print_stances(&config);
    }
    Ok(())
}

fn print_quality(report: &quadruped_synth::CorpusReport, elapsed_s: f32) {
    let qs: Vec<_> = report.clips.iter().filter_map(|c| c.quality.as_ref()).collect();
    if qs.is_empty() {
        return;
    }
    let frames: usize = qs.iter().map(|q| q.frames).sum::<usize>().max(1);
    let weighted = |f: &dyn Fn(&quadruped_synth::QualityReport) -> f32| {
        qs.iter().map(|q| f(q) * q.frames as f32).sum::<f32>() / frames as f32
    };
    println!("quality:");
    println!("  paw speed in contact   {:.3} cm/s mean", weighted(&|q| q.contact_paw_speed_cm_s));
    println!(
        "  deepest paw            {:.3} cm below the ground",
        qs.iter().map(|q| q.max_penetration_cm).fold(0.0, f32::max)
    );
    println!("  bone length error      {:.2e} m max", qs.iter().map(|q| q.bone_length_error_m).fold(0.0, f32::max));
    println!("  labeller agreement     {:.1} % of frames", weighted(&|q| q.label_agreement) * 100.0);
    println!("  generation speed       {:.0}x real time", report.seconds / elapsed_s.max(1e-3));
    println!("  footfalls (touchdown phase in the left-hind stride: LF RF LH RH; duty; stride Hz; speed;");
    println!("             canter in the right-lead form: trailing hind 0, diagonal, leading fore):");
    for gait in ["walk", "pace", "trot", "canter"] {
        let stats: Vec<_> = qs.iter().filter_map(|q| q.gaits.get(gait)).collect();
        let strides: usize = stats.iter().map(|s| s.strides).sum();
        if strides == 0 {
            continue;
        }
        let w = |f: &dyn Fn(&quadruped_synth::quality::GaitStats) -> f32| {
            stats.iter().map(|s| f(s) * s.strides as f32).sum::<f32>() / strides as f32
        };
        let phase = |p: usize| {
            quadruped_synth::quality::circular_mean(
                stats.iter().flat_map(|s| std::iter::repeat_n(s.phase_offsets[p], s.strides)),
            )
        };
        println!(
            "    {gait:<6} {strides:5} strides  {:.2} {:.2} {:.2} {:.2}  duty {:.2}  {:.2} Hz  {:.2} m/s",
            phase(0),
            phase(1),
            phase(2),
            phase(3),
            w(&|s| s.duty_factor),
            w(&|s| s.stride_hz),
            w(&|s| s.speed_mps)
        );
    }
}

/// Foot contact from joint positions alone (`motion::stances`), per gait and
/// paw: the corpus' column of `mann eval`'s table. The takes are generated
/// again (the same seeds), which costs about as long as writing them.
fn print_stances(config: &CorpusConfig) {
    let started = Instant::now();
    let table = stances::corpus_table(config).to_json();
    println!(
        "  foot contact from positions alone (steady gait segments after {} s of settling; a paw is low within 5 mm of \
         its 15th-percentile height, a stance is >= 4 low frames; touchdown/lift-off travel: horizontal path within that \
         band before/after the stance; {:.1} s):",
        stances::SETTLE_S,
        started.elapsed().as_secs_f32()
    );
    println!();
    print!("{}", stances::markdown(&[("corpus", &table)]));
}
