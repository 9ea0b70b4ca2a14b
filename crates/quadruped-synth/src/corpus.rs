//! A corpus on disk: takes cut into clips, each written as BVH with its
//! `<clip>.labels.csv` and `<clip>.phase.csv` (ground-truth gait phase), in parallel, atomically (temp file, then rename),
//! and a mode-mix report.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use motion::{Action, BvhExport, BvhImport, write_bvh};
use rayon::prelude::*;
use serde::Serialize;
use thiserror::Error;
use tracing::info;

use crate::quality::{QualityReport, measure};
use crate::rng::Rng;
use crate::take::{ModeMix, Take, TakeConfig};

#[derive(Debug, Error)]
pub enum SynthError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("cannot start {threads} worker threads: {message}")]
    Threads { threads: usize, message: String },
    #[error("invalid corpus request: {0}")]
    Invalid(String),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorpusConfig {
    pub minutes: f32,
    pub seed: u64,
    /// Length of each clip (an independent take).
    pub clip_seconds: f32,
    pub threads: usize,
    pub mix: ModeMix,
    /// Also measure quality (slip, penetration, phases, label agreement) per clip.
    pub measure: bool,
}

impl Default for CorpusConfig {
    fn default() -> Self {
        CorpusConfig {
            minutes: 60.0,
            seed: 1,
            clip_seconds: 120.0,
            threads: 2,
            mix: ModeMix::default(),
            measure: false,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct ClipSummary {
    pub name: String,
    pub frames: usize,
    pub seed: u64,
    pub mode_mix: [f32; 6],
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quality: Option<QualityReport>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CorpusReport {
    pub seed: u64,
    pub fps: f32,
    pub frames: usize,
    pub seconds: f32,
    /// Ground-truth share per action over the corpus, by action name.
    pub mode_mix: Vec<(String, f32)>,
    pub clips: Vec<ClipSummary>,
}

/// The seed of clip `index` of a corpus.
pub fn clip_seed(seed: u64, index: usize) -> u64 {
    Rng::derive(seed, index as u64).next_u64()
}

/// The labels file text: `frame,idle,move,jump,sit,stand,lie`, one row per frame.
pub fn labels_csv(take: &Take) -> String {
    let mut s = String::with_capacity(take.frames() * 48);
    s.push_str(motion::labels::LABELS_CSV_HEADER);
    s.push('\n');
    for (f, w) in take.labels.iter().enumerate() {
        // Blending can leave -1e-7 or 1 + 1e-7; a weight file must not say
        // "-0.000000" or "1.000001".
        let w = w.map(|v| v.clamp(0.0, 1.0));
        let _ = writeln!(s, "{f},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}", w[0], w[1], w[2], w[3], w[4], w[5]);
    }
    s
}

fn write_atomic(path: &Path, text: &str) -> Result<(), SynthError> {
    let tmp = path.with_extension(format!("{}.tmp", path.extension().and_then(|e| e.to_str()).unwrap_or("")));
    std::fs::write(&tmp, text).map_err(|source| SynthError::Io { path: tmp.clone(), source })?;
    std::fs::rename(&tmp, path).map_err(|source| SynthError::Io { path: path.to_path_buf(), source })
}

/// Generate and write a corpus into `dir`; `progress(seconds)` is called as
/// each clip is done. Deterministic for a seed whatever the thread count.
pub fn write_corpus(
    config: &CorpusConfig,
    dir: &Path,
    progress: &(dyn Fn(f32) + Sync),
) -> Result<CorpusReport, SynthError> {
    if !(config.minutes.is_finite() && config.minutes > 0.0) {
        return Err(SynthError::Invalid(format!("minutes must be positive, got {}", config.minutes)));
    }
    if !(config.clip_seconds.is_finite() && config.clip_seconds >= 1.0) {
        return Err(SynthError::Invalid(format!("clip length must be at least 1 s, got {}", config.clip_seconds)));
    }
    std::fs::create_dir_all(dir).map_err(|source| SynthError::Io { path: dir.to_path_buf(), source })?;
    let total_s = config.minutes * 60.0;
    let count = (total_s / config.clip_seconds).ceil().max(1.0) as usize;
    let threads = config.threads.max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| SynthError::Threads { threads, message: e.to_string() })?;
    info!(clips = count, seconds = total_s, threads, "generating corpus");
    let export = BvhExport::inverse_of(&BvhImport::mann_dog());
    let clips: Result<Vec<ClipSummary>, SynthError> = pool.install(|| {
        (0..count)
            .into_par_iter()
            .map(|i| {
                let seconds = (total_s - i as f32 * config.clip_seconds).min(config.clip_seconds);
                let seed = clip_seed(config.seed, i);
                let take = Take::generate(seed, &TakeConfig { seconds, mix: config.mix });
                let name = format!("synth_{:04}", i);
                write_atomic(&dir.join(format!("{name}.bvh")), &write_bvh(&take.clip, &export))?;
                write_atomic(&dir.join(format!("{name}.labels.csv")), &labels_csv(&take))?;
                write_atomic(&dir.join(format!("{name}.phase.csv")), &take.phase_file().to_csv())?;
                let quality = config.measure.then(|| measure(&take));
                progress(seconds);
                Ok(ClipSummary { name, frames: take.frames(), seed, mode_mix: take.mode_mix(), quality })
            })
            .collect()
    });
    let clips = clips?;
    let frames: usize = clips.iter().map(|c| c.frames).sum();
    let mut mix = [0.0f32; 6];
    for c in &clips {
        for (m, s) in mix.iter_mut().zip(c.mode_mix) {
            *m += s * c.frames as f32 / frames.max(1) as f32;
        }
    }
    let report = CorpusReport {
        seed: config.seed,
        fps: motion::MANN_FPS,
        frames,
        seconds: frames as f32 / motion::MANN_FPS,
        mode_mix: Action::ALL.iter().map(|a| (a.name().to_string(), mix[a.index()])).collect(),
        clips,
    };
    let json = serde_json::to_string_pretty(&report).map_err(|e| SynthError::Invalid(e.to_string()))?;
    write_atomic(&dir.join("report.json"), &json)?;
    Ok(report)
}
