//! Loading the network for the app: where it comes from is `mann_builtin`'s
//! one lookup (flag → environment → built-in copy); this adds the runtime
//! network, its threads and what the Network panel says about it.

use std::path::PathBuf;

use anyhow::Context as _;
use mann_core::ModelKind;

use crate::platform;

/// A loaded network and where it came from (for the Network panel).
pub struct LoadedModel {
    pub mann: mann_core::Mann,
    /// The first expert layer in its editable form (the runtime network
    /// keeps its weights packed): what the Network weights view blends.
    pub first_layer: mann_core::ExpertParams,
    pub path: PathBuf,
    pub name: String,
    pub file_bytes: u64,
}

/// [`load_model_as`] with the f32 expert weights kept in f32.
#[cfg(test)]
pub fn load_model_from(source: &mann_builtin::Source) -> anyhow::Result<LoadedModel> {
    load_model_as(source, mann_core::Precision::F32)
}

/// A project safetensors file or an AI4Animation parameter folder, as `--model` names it.
#[cfg(test)]
pub fn load_model(path: &std::path::Path) -> anyhow::Result<LoadedModel> {
    let source = mann_builtin::Source::Flag { asset: mann_builtin::Asset::Model, path: path.to_path_buf() };
    load_model_from(&source)
}

/// Loads the model from where the command line, the environment or the
/// built-in copy says (`mann_builtin`'s one lookup), the expert weights
/// stored in `precision` (`--precision f16`: half the bytes to stream per step).
pub fn load_model_as(source: &mann_builtin::Source, precision: mann_core::Precision) -> anyhow::Result<LoadedModel> {
    // A missing path says whether the flag or the environment named it.
    source.check_exists()?;
    let (params, what) = match source.path() {
        Some(path) => {
            let params =
                mann_builtin::load_model(source).with_context(|| format!("loading model {}", path.display()))?;
            (params, path.display().to_string())
        }
        None => (mann_builtin::load_model(source)?, format!("the {source}")),
    };
    build(params, &what, source.name(), source.short_name(), source.bytes_len(), precision)
}

/// A model file's bytes that did not come from a path (a file dropped on
/// the web page), named `name` in errors and panels.
pub fn load_model_bytes(name: &str, bytes: &[u8], precision: mann_core::Precision) -> anyhow::Result<LoadedModel> {
    let path = PathBuf::from(name);
    let params =
        mann_core::io::load_safetensors_from_bytes(bytes, &path).with_context(|| format!("loading model {name}"))?;
    build(params, name, path, name.to_string(), bytes.len() as u64, precision)
}

fn build(
    params: mann_core::MannParameters,
    what: &str,
    path: PathBuf,
    name: String,
    file_bytes: u64,
    precision: mann_core::Precision,
) -> anyhow::Result<LoadedModel> {
    let mut mann =
        mann_core::Mann::new(&params, precision).with_context(|| format!("building the network of {what}"))?;
    // The user's dog steps on every core when it is not in a crowd's batch.
    mann.set_threads(platform::network_threads()).context("starting the network's threads")?;
    let [first_layer, _, _] = params.experts;
    Ok(LoadedModel { mann, first_layer, path, name, file_bytes })
}

/// What the Network panel shows about the model.
#[derive(Clone, Debug)]
pub struct ModelSummary {
    pub name: String,
    pub path: PathBuf,
    pub file_bytes: u64,
    /// MANN or PFNN.
    pub kind: ModelKind,
    pub experts: usize,
    pub hidden: usize,
    pub inputs: usize,
    pub outputs: usize,
    pub expert_weight_bytes: usize,
}

impl ModelSummary {
    pub fn of(model: &LoadedModel) -> ModelSummary {
        let c = model.mann.config();
        ModelSummary {
            name: model.name.clone(),
            path: model.path.clone(),
            file_bytes: model.file_bytes,
            kind: c.kind,
            experts: c.experts,
            hidden: c.hidden,
            inputs: c.inputs,
            outputs: c.outputs,
            expert_weight_bytes: model.mann.expert_weight_bytes(),
        }
    }
}
