//! `mann info`, `mann import-ai4animation`, `mann predict`.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;
use mann_core::{Mann, MannParameters, ModelKind, Precision, io};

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
    /// Model file (.safetensors) or AI4Animation parameter folder [default: $MANN_MODEL, else the built-in dog model].
    pub model: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gating: GatingIndexArgs,
}

/// The kernel a run here uses and why, e.g.
/// `kernel:         avx2 (avx2+fma+f16c; CPU: avx2+fma+f16c; MANN_KERNEL unset)`.
pub fn kernel_line() -> String {
    let k = mann_core::Kernel::detect();
    let forced = match mann_core::cpu::kernel_from_env() {
        Ok(Some(_)) => format!("forced by {}", mann_core::cpu::KERNEL_ENV),
        _ => format!("{} unset", mann_core::cpu::KERNEL_ENV),
    };
    format!("kernel:         {k} ({}; CPU: {}; {forced})", k.instructions(), mann_core::cpu::Features::detect().names())
}

pub fn info(a: InfoArgs) -> anyhow::Result<()> {
    let source = crate::assets::model_source(a.model.as_deref());
    let options = io::LoadOptions { gating_indices: a.gating.gating_indices.clone() };
    let p = mann_builtin::load_model_with(&source, &options)?;
    let c = &p.config;
    let floats = c.expert_parameter_count();
    if a.json {
        let v = serde_json::json!({
            "path": source.path().map(|p| p.display().to_string()),
            "source": source.to_string(),
            "model": c.kind.to_string(),
            "control_points": (c.kind == ModelKind::Pfnn).then_some(c.experts),
            "row_inputs": c.row_inputs(),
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
            "kernel": mann_core::Kernel::detect().name(),
            "kernel_instructions": mann_core::Kernel::detect().instructions(),
            "cpu_features": mann_core::cpu::Features::detect().names(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("model:          {source}");
        println!("kind:           {}", c.kind.describe());
        match c.kind {
            ModelKind::Mann => {
                println!(
                    "network:        {} → {} → {} → {} ({} experts)",
                    c.inputs, c.hidden, c.hidden, c.outputs, c.experts
                );
                println!(
                    "gating:         {} → {} → {} → {} over inputs {:?}",
                    c.gating_inputs(),
                    c.gating_hidden,
                    c.gating_hidden,
                    c.experts,
                    c.gating_indices
                );
            }
            ModelKind::Pfnn => {
                println!(
                    "network:        {} + phase → {} → {} → {} ({} control points)",
                    c.inputs, c.hidden, c.hidden, c.outputs, c.experts
                );
                println!(
                    "phase:          input {} (in [0, 1)), increment output {}; cubic Catmull-Rom over the {} control points",
                    c.inputs,
                    c.outputs - 1,
                    c.experts
                );
            }
        }
        println!("expert params:  {floats} ({:.1} MB as f32)", floats as f64 * 4e-6);
        println!("{}", kernel_line());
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
pub struct ConvertArgs {
    /// Model file (.safetensors) or AI4Animation parameter folder
    /// [default: $MANN_MODEL, else the built-in model].
    pub model: Option<PathBuf>,
    /// Output model file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Storage of the expert weights: f32, or f16 (half the file; the web
    /// page fetches the built-in model so).
    #[arg(long)]
    pub precision: Precision,
}

/// Writes a model again with its expert weights stored in another precision.
pub fn convert(a: ConvertArgs) -> anyhow::Result<()> {
    let source = crate::assets::model_source(a.model.as_deref());
    let p = mann_builtin::load_model(&source)?;
    io::save_safetensors(&p, &a.output, a.precision)?;
    let bytes = std::fs::metadata(&a.output).map(|m| m.len()).unwrap_or(0);
    tracing::info!(
        "wrote {} ({} experts in {}, {bytes} bytes) from the {source}",
        a.output.display(),
        p.config.experts,
        a.precision
    );
    Ok(())
}

#[derive(Args, Debug)]
pub struct PredictArgs {
    /// Model file (.safetensors) or AI4Animation parameter folder.
    pub model: PathBuf,
    /// Input rows: raw little-endian float32, row-major, N × inputs (a PFNN: N × (inputs + 1), the phase last).
    #[arg(long)]
    pub input: PathBuf,
    /// Output rows: raw little-endian float32, N × outputs.
    #[arg(long)]
    pub output: PathBuf,
    /// Also write the gating weights (a PFNN: the Catmull-Rom coefficients): raw little-endian float32, N × experts.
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
    // A PFNN's rows end with the phase.
    let ri = c.row_inputs();
    let bytes = read_limited(&a.input, MAX_ROWS_BYTES)?;
    let x = parse_rows(&bytes, ri, &a.input)?;
    drop(bytes);
    let n = x.len() / ri;
    let mut y = vec![0.0; n * c.outputs];
    let mut g = vec![0.0; n * c.experts];
    // Rows are evaluated in chunks so memory stays bounded for long files.
    const CHUNK: usize = 256;
    let mut scratch = net.batch_scratch(CHUNK);
    for ((xs, ys), gs) in x.chunks(CHUNK * ri).zip(y.chunks_mut(CHUNK * c.outputs)).zip(g.chunks_mut(CHUNK * c.experts))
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

/// Largest raw row file `mann predict` reads: 256 MiB, about 140 000 rows
/// of the paper's 480 inputs.
pub const MAX_ROWS_BYTES: u64 = 256 << 20;

/// A whole file of at most `max` bytes; reading stops at the limit.
pub fn read_limited(path: &Path, max: u64) -> anyhow::Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(max + 1).read_to_end(&mut bytes))
        .with_context(|| format!("{}: cannot read", path.display()))?;
    if bytes.len() as u64 > max {
        bail!("{}: larger than {max} bytes, the most this file may have", path.display());
    }
    Ok(bytes)
}

/// Raw little-endian float32 rows of `dims` values, all finite.
pub fn parse_rows(bytes: &[u8], dims: usize, file: &Path) -> anyhow::Result<Vec<f32>> {
    Ok(io::rows_from_le(bytes, dims, file)?)
}

fn write_f32(path: &Path, v: &[f32]) -> anyhow::Result<()> {
    let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
    io::write_atomically(path, &bytes)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mann_tests::mutate::{Rng, mutate_bytes, run_cases};

    #[test]
    fn raw_row_mutations_never_panic() {
        // Seed: three rows of 5 values, as `mann predict` reads them.
        let seed: Vec<u8> = (0..15).flat_map(|i| (i as f32 * 0.25 - 1.0).to_le_bytes()).collect();
        assert_eq!(parse_rows(&seed, 5, Path::new("x.bin")).unwrap().len(), 15);
        let mut rng = Rng::new(21);
        let cases: Vec<Vec<u8>> = (0..3000).map(|_| mutate_bytes(&mut rng, &seed, &[])).collect();
        let (ok, total) = run_cases("raw rows", cases, std::time::Duration::from_secs(2), |c| {
            parse_rows(c, 5, Path::new("x.bin")).is_ok()
        });
        assert!(ok > 0 && ok < total, "{ok} of {total}");
        assert!(parse_rows(&seed, 0, Path::new("x.bin")).is_err());
        let e = read_limited(Path::new("/dev/zero"), 1 << 20).unwrap_err().to_string();
        assert!(e.contains("/dev/zero") && e.contains("larger than"), "{e}");
    }
}
