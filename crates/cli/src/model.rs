//! `mann info`, `mann import-ai4animation`, `mann predict`.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;
use mann_core::{Mann, MannParameters, Precision, io};

/// Which input dimensions feed the gating network, for AI4Animation folders
/// whose gating network does not have the paper's 19 inputs.
#[derive(Args, Debug, Clone, Default)]
pub struct GatingIndexArgs {
    /// Comma-separated input indices read by the gating network (AI4Animation folders only).
    #[arg(long, value_delimiter = ',')]
    pub gating_indices: Option<Vec<usize>>,
}

/// Loads a project model file or an AI4Animation folder.
pub fn load(path: &Path, gating: &GatingIndexArgs) -> anyhow::Result<MannParameters> {
    Ok(io::load_model_with(path, &io::LoadOptions { gating_indices: gating.gating_indices.clone() })?)
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Model file (.safetensors) or AI4Animation parameter folder.
    pub model: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gating: GatingIndexArgs,
}

pub fn info(a: InfoArgs) -> anyhow::Result<()> {
    let p = load(&a.model, &a.gating)?;
    let c = &p.config;
    let floats = c.expert_parameter_count();
    if a.json {
        let v = serde_json::json!({
            "path": a.model.display().to_string(),
            "experts": c.experts,
            "hidden": c.hidden,
            "inputs": c.inputs,
            "outputs": c.outputs,
            "gating_hidden": c.gating_hidden,
            "gating_indices": c.gating_indices,
            "schema": p.info.schema,
            "joint_names": p.info.joint_names,
            "provenance": p.info.provenance,
            "expert_parameters": floats,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("model:          {}", a.model.display());
        println!("network:        {} → {} → {} → {} ({} experts)", c.inputs, c.hidden, c.hidden, c.outputs, c.experts);
        println!(
            "gating:         {} → {} → {} → {} over inputs {:?}",
            c.gating_inputs(),
            c.gating_hidden,
            c.gating_hidden,
            c.experts,
            c.gating_indices
        );
        println!("expert params:  {floats} ({:.1} MB as f32)", floats as f64 * 4e-6);
        println!("schema:         {}", if p.info.schema.is_empty() { "(none)" } else { &p.info.schema });
        println!("joints:         {}", p.info.joint_names.len());
        for (k, v) in &p.info.provenance {
            println!("provenance.{k}: {v}");
        }
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct ImportArgs {
    /// AI4Animation `trained/` parameter folder.
    pub dir: PathBuf,
    /// Output model file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Store expert weights as f16 (halves the file).
    #[arg(long, default_value = "f32")]
    pub precision: Precision,
    #[command(flatten)]
    pub gating: GatingIndexArgs,
}

pub fn import(a: ImportArgs) -> anyhow::Result<()> {
    if !a.dir.is_dir() {
        bail!("{}: not a folder (expected an AI4Animation parameter folder)", a.dir.display());
    }
    let p = load(&a.dir, &a.gating)?;
    io::save_safetensors(&p, &a.output, a.precision)?;
    tracing::info!(
        "wrote {} ({} experts, {} hidden, {} → {})",
        a.output.display(),
        p.config.experts,
        p.config.hidden,
        p.config.inputs,
        p.config.outputs
    );
    Ok(())
}

#[derive(Args, Debug)]
pub struct PredictArgs {
    /// Model file (.safetensors) or AI4Animation parameter folder.
    pub model: PathBuf,
    /// Input rows: raw little-endian float32, row-major, N × inputs.
    #[arg(long)]
    pub input: PathBuf,
    /// Output rows: raw little-endian float32, N × outputs.
    #[arg(long)]
    pub output: PathBuf,
    /// Also write the gating weights: raw little-endian float32, N × experts.
    #[arg(long = "gating", value_name = "W.bin")]
    pub gating_out: Option<PathBuf>,
    /// Storage precision of the expert weights during evaluation.
    #[arg(long, default_value = "f32")]
    pub precision: Precision,
    #[command(flatten)]
    pub gating: GatingIndexArgs,
}

pub fn predict(a: PredictArgs) -> anyhow::Result<()> {
    let p = load(&a.model, &a.gating)?;
    let net = Mann::new(&p, a.precision)?;
    let c = net.config();
    let bytes = std::fs::read(&a.input).with_context(|| format!("{}: cannot read", a.input.display()))?;
    if bytes.len() % (4 * c.inputs) != 0 {
        bail!(
            "{}: {} bytes is not a whole number of rows of {} float32 inputs",
            a.input.display(),
            bytes.len(),
            c.inputs
        );
    }
    let x: Vec<f32> = bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    let n = x.len() / c.inputs;
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        bail!("{}: row {}, column {} is not a finite number", a.input.display(), i / c.inputs, i % c.inputs);
    }
    let mut y = vec![0.0; n * c.outputs];
    let mut g = vec![0.0; n * c.experts];
    // Rows are evaluated in chunks so memory stays bounded for long files.
    const CHUNK: usize = 256;
    let mut scratch = net.batch_scratch(CHUNK);
    for ((xs, ys), gs) in
        x.chunks(CHUNK * c.inputs).zip(y.chunks_mut(CHUNK * c.outputs)).zip(g.chunks_mut(CHUNK * c.experts))
    {
        net.evaluate_batch(xs, ys, gs, &mut scratch)?;
    }
    write_f32(&a.output, &y)?;
    if let Some(path) = &a.gating_out {
        write_f32(path, &g)?;
    }
    tracing::info!("predicted {n} rows → {}", a.output.display());
    Ok(())
}

fn write_f32(path: &Path, v: &[f32]) -> anyhow::Result<()> {
    let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
    io::write_atomically(path, &bytes)?;
    Ok(())
}
