//! `mann`: the project's command line. Each subcommand lives in its own
//! module with an `Args` struct (clap derive) and a `run(args)` function.

use clap::{Parser, Subcommand};

mod animation;
mod assets;
mod bench;
mod crowd;
mod dataset;
mod eval;
mod eval_setup;
mod export_onnx;
mod labels;
mod make_dog;
mod model;
mod output;
mod render;
mod rollout;
mod silhouette;
mod stances;
mod synth;
mod terrain;
mod terrain_eval;
mod train;

#[derive(Parser)]
#[command(name = "mann", version, about = "Mode-Adaptive Neural Networks for quadruped motion control")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print a model's sizes and metadata.
    Info(model::InfoArgs),
    /// Convert an original AI4Animation parameter folder to a project model file.
    #[command(name = "import-ai4animation")]
    ImportAi4animation(model::ImportArgs),
    /// Write a model again with its expert weights in f32 or f16.
    Convert(model::ConvertArgs),
    /// Evaluate a model on raw float32 input rows.
    Predict(model::PredictArgs),
    /// Write a MANN or PFNN model as one standard ONNX graph (for game engines and ONNX runtimes).
    #[command(name = "export-onnx")]
    ExportOnnx(export_onnx::Args),
    /// Time the per-frame network evaluation.
    Bench(bench::BenchArgs),
    /// Generate the synthetic dog motion corpus (BVH clips with action labels).
    Synth(synth::SynthArgs),
    /// Train a MANN on a dataset folder (resumable, interruptible).
    Train(train::Args),
    /// Label a clip's actions automatically (seconds, frames, share per action).
    Labels(labels::Args),
    /// Build MANN training rows (schema mann-2018) from clips.
    Dataset(dataset::Args),
    /// Render a character offscreen to a PNG (bind pose or a rollout's pose) or an animated GIF of a rollout.
    Render(render::Args),
    /// Compare a character's silhouette with a reference character's in the same poses (IoU per view).
    Silhouette(silhouette::Args),
    /// Generate the project's skinned dog model (glTF 2.0).
    #[command(name = "make-dog")]
    MakeDog(make_dog::Args),
    /// Drive the dog headless with a control script; one CSV row per 60 Hz frame.
    Rollout(rollout::Args),
    /// Measure a model in the character loop (slip, speed, poses, stability, expert use; on a terrain with --terrain).
    Eval(eval::Args),
    /// Run a crowd of dogs headless at 60 Hz (one batch evaluation per frame): frame times and soak checks.
    Crowd(crowd::Args),
    /// Write a built-in terrain (hills, steps) as a 16-bit PNG heightmap.
    Terrain(terrain::Args),
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .init();
    // A bad MANN_KERNEL stops every command before any work.
    mann_core::cpu::kernel_from_env()?;
    match Cli::parse().command {
        Command::Info(a) => model::info(a),
        Command::ImportAi4animation(a) => model::import(a),
        Command::Convert(a) => model::convert(a),
        Command::Predict(a) => model::predict(a),
        Command::ExportOnnx(a) => export_onnx::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Train(a) => train::run(a),
        Command::Labels(a) => labels::run(a),
        Command::Dataset(a) => dataset::run(a),
        Command::Render(a) => render::run(a),
        Command::Silhouette(a) => silhouette::run(a),
        Command::MakeDog(a) => make_dog::run(a),
        Command::Rollout(a) => rollout::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Terrain(a) => terrain::run(a),
        Command::Crowd(a) => crowd::run(a),
    }
}
