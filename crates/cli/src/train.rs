//! `mann train`: trains a MANN (or, with `--model pfnn`, a PFNN) on a
//! `mann dataset` folder.
//!
//! After every epoch the model, a resumable checkpoint
//! (`MODEL.checkpoint.safetensors`), the loss curve (`MODEL.loss.csv`,
//! `MODEL.loss.png`) are written atomically beside the model; Ctrl-C stops
//! after the current batch and writes them too, so `--resume` continues
//! exactly where training stopped.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args as ClapArgs;
use indicatif::{ProgressBar, ProgressStyle};
use mann_core::{ModelKind, PFNN_CONTROL_POINTS};
use mann_train::{AdamWrConfig, Dataset, Progress, TrainConfig, Trainer, companion, write_loss_png};

#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Dataset folder written by `mann dataset`.
    pub dataset: PathBuf,
    /// Network: `mann` (experts blended by a gating network) or `pfnn`
    /// (4 control points blended by the phase; needs a dataset with phase.f32).
    #[arg(long, default_value = "mann")]
    pub model: ModelKind,
    /// Number of experts K [default: 8; a PFNN has 4 control points].
    #[arg(long)]
    pub experts: Option<usize>,
    /// Hidden width H of the motion prediction network.
    #[arg(long, default_value_t = 512)]
    pub hidden: usize,
    /// Epochs in all (with --resume: the total to reach).
    #[arg(long, default_value_t = 150)]
    pub epochs: usize,
    /// Output model file (.safetensors).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Threads sharing each batch (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue from MODEL.checkpoint.safetensors.
    #[arg(long)]
    pub resume: bool,
    /// Train a fixed number of batches and print the throughput as JSON; writes nothing.
    #[arg(long)]
    pub bench: bool,
    /// Batches timed by --bench (after 5 warm-up batches).
    #[arg(long, default_value_t = 100)]
    pub bench_batches: usize,
    #[arg(long, default_value_t = 32)]
    pub batch_size: usize,
    #[arg(long, default_value_t = 1e-4)]
    pub learning_rate: f32,
    /// Normalised weight decay (scaled by √(1/(batches per epoch · cycle length))).
    #[arg(long, default_value_t = 2.5e-3)]
    pub weight_decay: f32,
    /// Dropout keep probability.
    #[arg(long, default_value_t = 0.7)]
    pub keep_prob: f32,
    /// Length in epochs of the first warm-restart cycle.
    #[arg(long, default_value_t = 10.0)]
    pub first_cycle: f32,
    /// Growth of each following cycle.
    #[arg(long, default_value_t = 2.0)]
    pub cycle_mult: f32,
    /// Share of rows held out as whole clips for validation.
    #[arg(long, default_value_t = 0.1)]
    pub validation: f64,
    #[arg(long, default_value_t = 1234)]
    pub seed: u64,
    /// Loss weight of the four paws' position and velocity outputs (24 of
    /// the 363; the others weigh 1). The validation loss stays unweighted.
    #[arg(long, default_value_t = 1.0)]
    pub paw_weight: f32,
    /// Standard deviation of Gaussian noise added to the normalised inputs of training rows.
    #[arg(long, default_value_t = 0.0)]
    pub input_noise: f32,
}

/// Output weights with `paw` on the paws' position and velocity values
/// (empty when `paw` is 1: the plain loss).
fn paw_weights(paw: f32) -> Vec<f32> {
    if paw == 1.0 {
        return Vec::new();
    }
    let paws = motion::skeleton::mann::PAWS;
    motion::features::output_names()
        .iter()
        .map(|n| {
            let paw_value = n.group == "joint" && paws.contains(&n.item) && matches!(n.field, "position" | "velocity");
            if paw_value { paw } else { 1.0 }
        })
        .collect()
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

pub fn run(a: Args) -> anyhow::Result<()> {
    let (data, manifest) = Dataset::load(&a.dataset)?;
    // The trainer is generic; this command trains the controller's network.
    let (schema, i, o) = (motion::features::SCHEMA, motion::features::INPUT_DIM, motion::features::OUTPUT_DIM);
    if manifest.schema != schema || (manifest.input_dim, manifest.output_dim) != (i, o) {
        bail!(
            "{}: schema {:?} with {} → {} values a row; `mann train` trains {schema:?} ({i} → {o})",
            a.dataset.join("manifest.json").display(),
            manifest.schema,
            manifest.input_dim,
            manifest.output_dim
        );
    }
    let experts = match (a.model, a.experts) {
        (ModelKind::Mann, k) => k.unwrap_or(8),
        (ModelKind::Pfnn, None) => PFNN_CONTROL_POINTS,
        (ModelKind::Pfnn, Some(k)) if k == PFNN_CONTROL_POINTS => k,
        (ModelKind::Pfnn, Some(k)) => {
            bail!("--experts {k}: a PFNN has {PFNN_CONTROL_POINTS} control points (leave --experts out)")
        }
    };
    if a.model == ModelKind::Pfnn && data.phase.is_none() {
        bail!(
            "{}: this dataset has no phase (no phase.f32 beside input.f32), and a PFNN trains on it; \
             build the dataset again with `mann dataset CLIPS… -o {}`, which writes phase.f32, or train a MANN \
             (--model mann)",
            a.dataset.display(),
            a.dataset.display()
        );
    }
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let checkpoint = companion(&a.output, ".checkpoint.safetensors");
    let config = TrainConfig {
        model: a.model,
        experts,
        hidden: a.hidden,
        epochs: a.epochs,
        batch_size: a.batch_size,
        keep_prob: a.keep_prob,
        optimizer: AdamWrConfig {
            learning_rate: a.learning_rate,
            weight_decay: a.weight_decay,
            first_cycle_epochs: a.first_cycle,
            cycle_mult: a.cycle_mult,
            ..Default::default()
        },
        validation_fraction: a.validation,
        seed: a.seed,
        output_weights: paw_weights(a.paw_weight),
        input_noise: a.input_noise,
        ..Default::default()
    };
    let mut trainer = if a.resume {
        let mut t = Trainer::resume_as(&checkpoint, &data, a.model)
            .with_context(|| format!("resuming from {}", checkpoint.display()))?;
        t.set_epochs(a.epochs);
        tracing::info!("resuming at epoch {} of {}", t.epochs_done(), a.epochs);
        t
    } else {
        let mut t = Trainer::new(config, &data)?;
        let joints =
            if manifest.schema == motion::features::SCHEMA { motion::Skeleton::mann().names.clone() } else { vec![] };
        t.set_model_info(&manifest.schema, joints);
        t
    };
    trainer.set_threads(threads)?;
    ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst)).context("installing the Ctrl-C handler")?;

    if a.bench {
        let never = AtomicBool::new(false);
        trainer.train(Some(5), &never, |_| {}, |_| Ok(()))?;
        let start = Instant::now();
        let before = trainer.epochs_done();
        trainer.train(Some(a.bench_batches), &never, |_| {}, |_| Ok(()))?;
        if trainer.epochs_done() != before {
            tracing::warn!("the benchmark crossed an epoch boundary; its time includes a validation pass");
        }
        let seconds = start.elapsed().as_secs_f64();
        let v = serde_json::json!({
            "samples_per_s": (a.bench_batches * a.batch_size) as f64 / seconds,
            "batches": a.bench_batches,
            "batch_size": a.batch_size,
            "model": a.model.to_string(),
            "experts": experts,
            "hidden": a.hidden,
            "threads": trainer.threads(),
            "seconds": seconds,
        });
        println!("{v}");
        return Ok(());
    }

    if let Some(dir) = a.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create the folder", dir.display()))?;
    }
    if trainer.epochs_done() >= a.epochs {
        bail!("{} already has {} epochs; ask for more with --epochs", checkpoint.display(), trainer.epochs_done());
    }
    tracing::info!(
        "training a {} of {} experts × {} hidden on {} rows ({} validation rows from {} held-out clips), {} threads",
        a.model.describe(),
        experts,
        a.hidden,
        trainer.train_rows(),
        trainer.validation_rows(),
        trainer.validation_clips().len(),
        trainer.threads()
    );
    let batches_per_epoch = trainer.train_rows().div_ceil(a.batch_size) as u64;
    let bar = ProgressBar::new(batches_per_epoch * (a.epochs - trainer.epochs_done()) as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {percent}% epoch {prefix} {msg} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    // The loss of always predicting the training mean, on the validation
    // rows: what "the model learned something" is measured against.
    let baseline = (trainer.validation_rows() > 0).then(|| trainer.mean_predictor_loss(trainer.validation_rows_list()));
    if let Some(b) = baseline {
        tracing::info!("validation loss of predicting the mean: {b:.4}");
    }
    let start = Instant::now();
    // Provenance names files, not the machine's folders: the model is shipped.
    let command = portable_command(std::env::args().skip(1));
    let dataset = file_name(&a.dataset);
    let output = a.output.clone();
    let save = |t: &Trainer| -> Result<(), mann_train::TrainError> {
        let last = t.history().last();
        let mut prov = serde_json::Map::new();
        prov.insert("dataset".into(), dataset.clone().into());
        prov.insert("train_rows".into(), t.train_rows().into());
        prov.insert("validation_rows".into(), t.validation_rows().into());
        prov.insert("validation_clips".into(), t.validation_clips().into());
        prov.insert("epochs".into(), t.epochs_done().into());
        prov.insert("settings".into(), serde_json::to_value(t.config()).unwrap_or_default());
        prov.insert("train_loss".into(), last.map(|r| r.train_loss).into());
        prov.insert("validation_loss".into(), last.and_then(|r| r.validation_loss).into());
        prov.insert("validation_loss_of_mean".into(), baseline.into());
        prov.insert("wall_time_s".into(), t.history().iter().map(|r| r.seconds).sum::<f64>().into());
        prov.insert("command".into(), command.clone().into());
        t.save_model(&output, prov)?;
        t.save_checkpoint(&companion(&output, ".checkpoint.safetensors"))?;
        mann_core::io::write_atomically(&companion(&output, ".loss.csv"), t.loss_csv().as_bytes())?;
        write_loss_png(t.history(), &companion(&output, ".loss.png"))?;
        Ok(())
    };
    let finished = trainer.train(
        None,
        &INTERRUPTED,
        |p| match p {
            Progress::Batch { epoch, loss, samples_per_s, .. } => {
                bar.set_prefix(format!("{}/{}", epoch + 1, a.epochs));
                bar.set_message(format!("loss {loss:.4} · {samples_per_s:.0} samples/s"));
                bar.inc(8.min(batches_per_epoch));
            }
            Progress::Epoch(r) => {
                let v = r.validation_loss.map(|v| format!(", validation {v:.4}")).unwrap_or_default();
                bar.suspend(|| {
                    tracing::info!("epoch {}: train {:.4}{v} ({:.0} samples/s)", r.epoch, r.train_loss, r.samples_per_s)
                });
            }
        },
        save,
    )?;
    bar.finish_and_clear();
    if !finished {
        save(&trainer)?;
        eprintln!(
            "interrupted: checkpoint written to {} — continue with the same command and --resume",
            checkpoint.display()
        );
        std::process::exit(130);
    }
    eprintln!(
        "trained {} epochs in {:.0} s → {} (loss curve: {})",
        a.epochs,
        start.elapsed().as_secs_f64(),
        a.output.display(),
        companion(&a.output, ".loss.png").display()
    );
    Ok(())
}

/// The last component of `path` (of its absolute form for `.` or `..`).
pub fn file_name(path: &std::path::Path) -> String {
    let name = |p: &std::path::Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
    name(path)
        .or_else(|| path.canonicalize().ok().as_deref().and_then(name))
        .unwrap_or_else(|| path.display().to_string())
}

/// `mann train …` with every argument that is a path (has a `/`) cut to its
/// file name, so that the command in a shipped model reveals no folders.
pub fn portable_command(args: impl IntoIterator<Item = String>) -> String {
    let portable = |arg: &str| -> String {
        match arg.split_once('=') {
            Some((key, value)) if key.starts_with("--") && value.contains('/') => {
                format!("{key}={}", file_name(std::path::Path::new(value)))
            }
            _ if arg.contains('/') => file_name(std::path::Path::new(arg)),
            _ => arg.to_string(),
        }
    };
    std::iter::once("mann".to_string()).chain(args.into_iter().map(|a| portable(&a))).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_recorded_command_names_no_folders() {
        let args = [
            "train",
            "/home/me/data/ds",
            "-o",
            "/tmp/x/dog.safetensors",
            "--epochs",
            "3",
            "--output=out/m.safetensors",
        ];
        let c = portable_command(args.map(String::from));
        assert_eq!(c, "mann train ds -o dog.safetensors --epochs 3 --output=m.safetensors");
        assert_eq!(file_name(std::path::Path::new("a/b/")), "b");
    }

    #[test]
    fn the_paw_weight_lands_on_the_paws_position_and_velocity_only() {
        assert!(paw_weights(1.0).is_empty(), "weight 1 is the plain loss");
        let w = paw_weights(3.0);
        let names = motion::features::output_names();
        assert_eq!(w.len(), names.len());
        assert_eq!(w.iter().filter(|&&v| v == 3.0).count(), 24, "4 paws × (position, velocity) × 3");
        for (n, v) in names.iter().zip(&w) {
            let s = n.to_string();
            let paw = (s.contains("HandSite]") || s.contains("FootSite]"))
                && (s.contains(".position.") || s.contains(".velocity."));
            assert_eq!(*v == 3.0, paw, "{s}");
        }
    }
}
